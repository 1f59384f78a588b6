"""
Fault injection on the real graph, every node in its own process (tier 3).

As the launch file starts them: kill -9 of each node, and a sim restarted under a
running controller.

In a module of its own so that no other graph shares the domain with it.
"""
import signal
import subprocess
import sys
import threading
import time

from asoc_ros.nodes.controller import is_watchdog
from conftest import REPO, Spinner, wait_for
from geometry_msgs.msg import Twist
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.e2e
SIM_TIME = ['-p', 'use_sim_time:=true']
NODES = {
    'sim': ['asoc_ros.nodes.sim', '--ros-args', '-p', 'real_time_factor:=1.0'],
    'controller': ['asoc_ros.nodes.controller', '--ros-args', *SIM_TIME,
                   '-p', 'trigger:=joint_states'],
    'odometry': ['asoc_ros.nodes.odometry', '--ros-args', *SIM_TIME],
    'terrain_estimator': ['asoc_ros.nodes.terrain_estimator', '--ros-args', *SIM_TIME],
}


class Driver:
    """
    Send cmd_vel (or cmd_vel_inertial) at 20 Hz.

    Records wheel commands and joint states with their wall arrival times.
    """

    def __init__(self, context):
        import rclpy
        self.node = rclpy.create_node('fault_driver', context=context)
        self.lock = threading.Lock()
        self.twist = None
        self.inertial = False
        self.commands = []  # (wall, msg)
        self.joints = []    # (wall, wheel velocities)
        self.pub = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self.pub_inertial = self.node.create_publisher(Twist, 'cmd_vel_inertial', 10)
        self.node.create_subscription(Float64MultiArray, '/wheel_velocity_controller/commands',
                                      self._on_command, 100)
        self.node.create_subscription(JointState, '/joint_states', self._on_joints, 100)
        self.node.create_timer(0.05, self._tick)

    def _tick(self):
        if self.twist is not None:
            msg = Twist()
            msg.linear.x = self.twist
            (self.pub_inertial if self.inertial else self.pub).publish(msg)

    def _on_command(self, msg):
        with self.lock:
            self.commands.append((time.monotonic(), msg))

    def _on_joints(self, msg):
        with self.lock:
            stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
            self.joints.append((time.monotonic(), stamp, np.array(msg.velocity[:8])))

    def commands_since(self, wall):
        with self.lock:
            return [m for t, m in self.commands if t >= wall]

    def moving_since(self, wall):
        return [m for m in self.commands_since(wall) if moving(m)]

    def newest_stamp(self) -> float:
        with self.lock:
            return max(s for t, s, v in self.joints)

    def wheel_speed_stamped_after(self, stamp):
        with self.lock:
            return [float(np.max(np.abs(v))) for t, s, v in self.joints if s >= stamp]

    def timeline(self, wall) -> str:
        """Say what arrived from 1 s before ``wall`` on (an assertion's message)."""
        with self.lock:
            joints = [(round(t - wall, 3), round(s, 3), round(float(np.max(np.abs(v))), 2))
                      for t, s, v in self.joints if t >= wall - 1.0]
            commands = [(round(t - wall, 3), is_watchdog(m), round(max(m.data, default=0), 2))
                        for t, m in self.commands if t >= wall - 1.0]
        publishers = [i.node_name for i in self.node.get_publishers_info_by_topic(
            '/wheel_velocity_controller/commands')]
        return (f'joint states (wall s from then, stamp, max speed), every 5th: '
                f'{joints[::5][:200]}\ncommands (wall, watchdog, max), every 5th: '
                f'{commands[::5][:200]}\n'
                f'command publishers now: {publishers}')


def moving(msg) -> bool:
    """Whether a wheel command drives (the watchdog's zeros never do)."""
    return not is_watchdog(msg) and bool(np.any(np.abs(msg.data) > 1e-6))


def stopping(msg) -> bool:
    return not moving(msg)


def from_first(commands, condition, at_least):
    """Return ``commands`` from the first meeting ``condition`` on, once ``at_least`` are."""
    first = next((k for k, m in enumerate(commands) if condition(m)), None)
    return None if first is None or len(commands) - first < at_least else commands[first:]


def start(name, logs):
    """Start a node in its own process, its log to a file of ``logs`` (one per start)."""
    path = logs / f'{name}_{len(list(logs.glob(name + "_*")))}.log'
    with open(path, 'w') as log:
        return subprocess.Popen([sys.executable, '-m', *NODES[name]], cwd=REPO,
                                stdout=log, stderr=subprocess.STDOUT)


def tails(logs) -> str:
    """Return the last lines of every node's log (an assertion's message)."""
    return '\n'.join(f'--- {p.name}\n' + '\n'.join(p.read_text().splitlines()[-8:])
                     for p in sorted(logs.glob('*.log')))


def test_killing_any_node_or_restarting_the_sim_never_leaves_the_robot_driving(
        ros_context, tmp_path):
    procs = {name: start(name, tmp_path) for name in NODES}
    driver = Driver(ros_context)
    spinner = Spinner(ros_context, driver.node)
    try:
        driver.twist = 0.3
        t0 = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(t0)) > 50, 60.0), 'the graph never drove'

        # The terrain estimator dies: flat terrain is assumed, the robot keeps driving.
        procs['terrain_estimator'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(killed + 1.0)) > 20, 10.0), (
            f'{driver.timeline(killed)}\n{tails(tmp_path)}')

        # The odometry dies under inertial commands: refused after odom_timeout.
        driver.inertial = True
        switched = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(switched)) > 20, 10.0), (
            f'{driver.timeline(switched)}\n{tails(tmp_path)}')
        procs['odometry'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        stopped = lambda: from_first(driver.commands_since(killed), stopping, 20)  # noqa: E731
        assert wait_for(stopped, 10.0), f'{driver.timeline(killed)}\n{tails(tmp_path)}'
        assert not any(map(moving, stopped())), driver.timeline(killed)
        driver.inertial = False

        # The sim dies (kill -9): no joint states, and the watchdog sends zeros at 10 Hz.
        procs['sim'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        # Judged by order, not by arrival time: on a loaded machine the answers to joint
        # states already on their way arrived here 0.4 s after the kill (1 run in 50).
        watchdog = lambda: from_first(driver.commands_since(killed), is_watchdog, 10)  # noqa: E731
        assert wait_for(watchdog, 5.0), f'{driver.timeline(killed)}\n{tails(tmp_path)}'
        assert all(is_watchdog(m) and not np.any(m.data) for m in watchdog()), (
            f'a command after the watchdog took over\n{driver.timeline(killed)}')

        # The sim restarts (its time starts again at zero) with no command on the wire:
        # nothing from before the restart drives the robot.
        driver.twist = None
        procs['sim'] = start('sim', tmp_path)
        restarted = time.monotonic()
        # (Once in four CI runs no command but the watchdog's came for 60 s here; not
        # reproduced since: the logs say what the nodes did if it happens again.)
        assert wait_for(lambda: len([m for m in driver.commands_since(restarted)
                                     if not is_watchdog(m)]) > 100, 60.0), (
            f'{len(driver.commands_since(restarted))} commands since the restart, joint '
            f'states {len(driver.joints)}\n{driver.timeline(restarted)}\n{tails(tmp_path)}')
        assert driver.moving_since(restarted) == []
        driver.twist = 0.3
        resumed = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(resumed)) > 20, 10.0), (
            f'{driver.timeline(resumed)}\n{tails(tmp_path)}')

        # The controller dies while it commands: the sim brakes after command_timeout.
        # Judged in sim time (the stamps): a kill -9'd subscriber once held the sim's
        # publish, and the whole process with it, for 1-3 s (doc/safety.md); the robot in
        # the sim stood still meanwhile, so the brake came 0.5 s of sim time after the
        # last command, but 2-3 s of wall time after it.
        procs['controller'].send_signal(signal.SIGKILL)
        killed, stamp = time.monotonic(), driver.newest_stamp()
        late = lambda: driver.wheel_speed_stamped_after(stamp + 2.0)  # noqa: E731
        assert wait_for(lambda: len(late()) > 20, 15.0), (
            f'{driver.timeline(killed)}\n{tails(tmp_path)}')
        assert max(late()) < 0.5, (  # rad/s: braked
            f'{driver.timeline(killed)}\n{tails(tmp_path)}')
    finally:
        spinner.stop()
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
