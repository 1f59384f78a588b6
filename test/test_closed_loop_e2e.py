"""
Tier 3: the installed executables, each in its own process, over DDS on loopback.

sim, controller, odometry and terrain_estimator are started as `ros2 run` would start
them (install/asoc_ros/lib/asoc_ros/<exe> in a sourced environment); this test process
plays teleop, publishing geometry_msgs/Twist on /cmd_vel, and watches /ground_truth/odom.
"""
import math
import subprocess
import threading
import time

from asoc_ros.nodes.messages import yaw_from_quaternion
from conftest import sourced_env, Spinner, wait_for
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.e2e

SIM_TIME = ['-p', 'use_sim_time:=true']


def start(ws, logs, exe, *args):
    """
    Start an installed executable; its output goes to a file.

    A pipe nobody reads would fill up and block the node's logging, freezing it.
    """
    path = ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / exe
    log = open(logs / f'{exe}.log', 'w')
    proc = subprocess.Popen([str(path), '--ros-args', *args], env=sourced_env(ws),
                            stdout=log, stderr=subprocess.STDOUT, text=True)
    proc.log_path = logs / f'{exe}.log'
    proc.log_file = log
    return proc


class Operator:
    """Sends Twist like teleop; records ground truth and the wheel commands."""

    def __init__(self, context):
        import rclpy
        self.node = rclpy.create_node('operator', context=context)
        self.pub = self.node.create_publisher(Twist, '/cmd_vel', 10)
        self.lock = threading.Lock()
        self.pose = None
        self.stamp = None
        self.wheels = None
        self.node.create_subscription(Odometry, '/ground_truth/odom', self._on_truth, 10)
        self.node.create_subscription(Float64MultiArray, '/wheel_velocity_controller/commands',
                                      self._on_wheels, 10)

    def _on_truth(self, msg):
        p = msg.pose.pose
        with self.lock:
            self.pose = np.array([p.position.x, p.position.y, yaw_from_quaternion(p.orientation)])
            self.stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def _on_wheels(self, msg):
        self.wheels = np.array(msg.data)

    def drive(self, vx, vy, wz, sim_seconds, timeout=60.0):
        """Publish the Twist at 20 Hz (wall) until `sim_seconds` of sim time have passed."""
        t0 = self.stamp
        deadline = time.monotonic() + timeout
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
        while self.stamp < t0 + sim_seconds and time.monotonic() < deadline:
            self.pub.publish(msg)
            time.sleep(0.05)
        assert self.stamp >= t0 + sim_seconds, 'sim time did not advance'

    def publish_raw(self, vx, vy, wz):
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
        self.pub.publish(msg)


@pytest.fixture(scope='module')
def graph(colcon_ws, tmp_path_factory):
    logs = tmp_path_factory.mktemp('graph_logs')
    procs = [
        start(colcon_ws, logs, 'sim', '-p', 'real_time_factor:=1.0'),
        start(colcon_ws, logs, 'controller', *SIM_TIME, '-r', 'cmd_vel:=/cmd_vel'),
        start(colcon_ws, logs, 'odometry', *SIM_TIME),
        start(colcon_ws, logs, 'terrain_estimator', *SIM_TIME, '-p', 'source:=ground_truth'),
    ]
    yield procs
    for proc in procs:
        proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        proc.log_file.close()
    for proc in procs:
        out = proc.log_path.read_text()
        assert 'Traceback' not in out, out


@pytest.fixture
def operator(graph, ros_context):
    op = Operator(ros_context)
    spinner = Spinner(ros_context, op.node)
    up = wait_for(lambda: op.pose is not None and op.wheels is not None
                  and op.pub.get_subscription_count() > 0, 60.0)
    if not up:
        logs = {p.log_path.name: p.log_path.read_text()[-2000:] for p in graph}
        pytest.fail(f'graph did not come up; alive: {[p.poll() is None for p in graph]}; '
                    f'logs: {logs}')
    yield op
    op.drive(0.0, 0.0, 0.0, 0.5)  # leave the robot at rest for the next test
    spinner.stop()


def test_pure_lateral_twist_strafes_without_turning(operator):
    start_pose = operator.pose.copy()
    operator.drive(0.0, 0.5, 0.0, 4.0)
    moved = operator.pose - start_pose
    heading = math.atan2(moved[1], moved[0]) - start_pose[2]
    assert moved[1] > 1.2, moved  # about 0.5 m/s for 4 s, less the spin-up
    assert abs(math.degrees(math.atan2(math.sin(heading - math.pi / 2),
                                       math.cos(heading - math.pi / 2)))) < 10.0
    assert abs(math.degrees(moved[2])) < 10.0  # heading drift


def test_pure_yaw_rate_turns_in_place(operator):
    start_pose = operator.pose.copy()
    operator.drive(0.0, 0.0, 0.6, 3.0)
    turned = math.atan2(math.sin(operator.pose[2] - start_pose[2]),
                        math.cos(operator.pose[2] - start_pose[2]))
    assert turned == pytest.approx(0.6 * 3.0, rel=0.35)
    assert np.hypot(*(operator.pose[:2] - start_pose[:2])) < 0.25


def test_controller_survives_nan_huge_and_stale_commands(operator, graph):
    operator.drive(0.3, 0.0, 0.0, 1.0)
    assert np.any(np.abs(operator.wheels) > 0.5)
    for bad in ((math.nan, 0.0, 0.0), (1e9, 0.0, 0.0), (0.0, 0.0, -math.inf)):
        operator.publish_raw(*bad)
        assert wait_for(lambda: np.all(operator.wheels == 0.0), 10.0)
        operator.drive(0.3, 0.0, 0.0, 0.5)
        assert np.any(np.abs(operator.wheels) > 0.5), 'controller did not recover'
    # Stale: stop publishing; the wheels go to zero after cmd_vel_timeout.
    assert wait_for(lambda: np.all(operator.wheels == 0.0), 10.0)
    assert all(proc.poll() is None for proc in graph), 'a node died'


def test_installed_sim_executable_serves_another_process(colcon_ws, ros_context):
    """Tier 3: `ros2 run asoc_ros sim` is install/asoc_ros/lib/asoc_ros/sim."""
    from conftest import TopicWatcher
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'sim'
    # Its topics remapped: the module's graph has a sim of its own on /joint_states and
    # /clock (heard instead, the test once terminated this sim before it had started).
    joints, clock = '/installed/joint_states', '/installed/clock'
    proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'real_time_factor:=2.0',
                             '-r', f'/joint_states:={joints}', '-r', f'/clock:={clock}'],
                            env=sourced_env(colcon_ws), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    watcher = TopicWatcher(ros_context, {joints: JointState, clock: Clock}, name='installed')
    spinner = Spinner(ros_context, watcher.node)

    def sim_time():
        with watcher.lock:
            msg = watcher.last.get(clock)
        return None if msg is None else msg.clock.sec + msg.clock.nanosec * 1e-9

    try:
        assert wait_for(lambda: watcher.count[joints] > 10 and sim_time(), 30.0), \
            watcher.count
        t0 = sim_time()
        assert wait_for(lambda: sim_time() > t0 + 1.0, 10.0)
    finally:
        spinner.stop()
        proc.terminate()
        out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    assert 'Traceback' not in out, out


def test_sim_stopped_the_moment_it_publishes_exits_cleanly(colcon_ws, ros_context):
    """A SIGINT sent on the first message (the sim publishes while still starting up)."""
    import signal

    from conftest import TopicWatcher
    from sensor_msgs.msg import JointState
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'sim'
    for attempt in range(4):
        # Each attempt's joint states on a topic of its own, so the first message counted
        # is surely this process's (not one still in flight from the one before).
        topic = f'/attempt_{attempt}/joint_states'
        watcher = TopicWatcher(ros_context, {topic: JointState}, name=f'watcher_{attempt}')
        spinner = Spinner(ros_context, watcher.node)
        proc = subprocess.Popen([str(exe), '--ros-args', '-p', 'real_time_factor:=0.0',
                                 '-r', f'/joint_states:={topic}'],
                                env=sourced_env(colcon_ws), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        try:
            assert wait_for(lambda: watcher.count[topic] > 0, 30.0)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=20)
            spinner.stop()
            watcher.node.destroy_node()
        assert proc.returncode == 0, (attempt, out)
        assert 'Traceback' not in out, (attempt, out)
