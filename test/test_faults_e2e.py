"""
Fault injection on the real graph, every node in its own process (tier 3).

As the launch file starts them: kill -9 of each node, and a sim restarted under a
running controller.

In a module of its own so that no other graph shares the domain with it.
"""
import os
import signal
import subprocess
import sys
import time
from typing import NamedTuple

from conftest import REPO, stray_processes, udp_sockets, wait_for
import pytest

pytestmark = pytest.mark.e2e
SIM_TIME = ['-p', 'use_sim_time:=true']
NODES = {
    'sim': ['asoc_ros.nodes.sim', '--ros-args', '-p', 'real_time_factor:=1.0'],
    'controller': ['asoc_ros.nodes.controller', '--ros-args', *SIM_TIME,
                   '-p', 'trigger:=joint_states'],
    'odometry': ['asoc_ros.nodes.odometry', '--ros-args', *SIM_TIME],
    'terrain_estimator': ['asoc_ros.nodes.terrain_estimator', '--ros-args', *SIM_TIME],
}


class Record(NamedTuple):
    """One line of the observer's file (test/fault_observer.py)."""

    kind: str       # 'c' a wheel command, 'j' a joint state
    wall: float     # CLOCK_MONOTONIC at arrival
    stamp: float    # joint state header stamp (sim time); 0 for commands
    watchdog: bool  # a command sent by the controller's watchdog
    moving: bool    # a command that drives
    peak: float     # max |wheel velocity|, commanded or measured
    top: float      # max commanded (for the timeline)


def parse(line) -> Record:
    word, wall, *rest = line.split()
    if word == 'c':
        watchdog, moving, peak, top = rest
        return Record('c', float(wall), 0.0, watchdog == '1', moving == '1',
                      float(peak), float(top))
    stamp, peak = rest
    return Record('j', float(wall), float(stamp), False, False, float(peak), 0.0)


class Driver:
    """
    Drive and watch from a process of its own (test/fault_observer.py).

    Sends cmd_vel (or cmd_vel_inertial) at 20 Hz; reads back the wheel commands and
    joint states it logged, with their wall arrival times.
    """

    def __init__(self, logs):
        self.path = logs / 'observer.txt'
        self.path.touch()
        with open(logs / 'observer.log', 'w') as log:
            self.proc = subprocess.Popen(
                [sys.executable, str(REPO / 'test' / 'fault_observer.py'), str(self.path)],
                cwd=REPO, stdin=subprocess.PIPE, stdout=log, stderr=subprocess.STDOUT,
                text=True)
        self.file = open(self.path)
        self.commands, self.joints = [], []  # Records, in arrival order
        self.graph = ''

    def order(self, line):
        if self.proc.poll() is not None:
            raise AssertionError(f'the observer died\n{tails(self.path.parent)}')
        self.proc.stdin.write(line + '\n')
        self.proc.stdin.flush()

    def drive(self, twist, inertial=False):
        self.order(f'inertial {int(inertial)}')
        self.order(f'twist {"none" if twist is None else twist}')

    def read(self):
        """Take in the lines the observer wrote since the last call (whole lines only)."""
        while True:
            where = self.file.tell()
            line = self.file.readline()
            if not line.endswith('\n'):
                self.file.seek(where)  # half written: read it whole next time
                return
            if line.startswith('g '):
                self.graph = line.split(maxsplit=2)[2].strip()
            else:
                record = parse(line)
                (self.commands if record.kind == 'c' else self.joints).append(record)

    def commands_since(self, wall):
        self.read()
        return [c for c in self.commands if c.wall >= wall]

    def moving_since(self, wall):
        return [c for c in self.commands_since(wall) if c.moving]

    def newest_stamp(self, wall) -> float:
        self.read()
        assert self.joints, f'the observer got no joint states at all\n{self.why(wall)}'
        return max(j.stamp for j in self.joints)

    def wheel_speed_stamped_after(self, stamp):
        self.read()
        return [j.peak for j in self.joints if j.stamp >= stamp]

    def timeline(self, wall) -> str:
        """Say what arrived from 1 s before ``wall`` on (an assertion's message)."""
        self.graph = '(the observer is dead)'
        if self.proc.poll() is None:
            self.graph = ''
            self.order('graph')
            wait_for(lambda: self.read() or self.graph, 2.0)
        spans = ', '.join(f'{len(r)} {name}, first {r[0].wall - wall:+.3f} s, last '
                          f'{r[-1].wall - wall:+.3f} s' if r else f'no {name}'
                          for name, r in (('joint states', self.joints),
                                          ('commands', self.commands)))
        joints = [(round(j.wall - wall, 3), round(j.stamp, 3), round(j.peak, 2))
                  for j in self.joints if j.wall >= wall - 1.0]
        commands = [(round(c.wall - wall, 3), c.watchdog, round(c.top, 2))
                    for c in self.commands if c.wall >= wall - 1.0]
        return (f'all the test: {spans}\n'
                f'joint states (wall s from then, stamp, max speed), every 5th: '
                f'{joints[::5][:200]}\ncommands (wall, watchdog, max), every 5th: '
                f'{commands[::5][:200]}\n'
                f'now: command publishers, joint state publishers, taken: {self.graph}')

    def why(self, wall) -> str:
        """Return the timeline from ``wall`` and every process's log (a failure's message)."""
        return f'{self.timeline(wall)}\n{participants()}\n{tails(self.path.parent)}'

    def stop(self):
        if self.proc.poll() is None:
            self.proc.stdin.close()  # the observer's order to end
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
        self.file.close()


def moving(command) -> bool:
    """Whether a wheel command drives (the watchdog's zeros never do)."""
    return command.moving


def stopping(command) -> bool:
    return not command.moving


def is_watchdog(command) -> bool:
    return command.watchdog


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


def participants() -> str:
    """
    Say each running process's DDS participant id (a failure's message).

    Read from the RTPS unicast ports it receives on (7400 + 250 domain + 10 + 2 id, and
    + 1 for user data): who can have discovered whom.
    """
    base = 7400 + 250 * int(os.environ['ROS_DOMAIN_ID']) + 10
    found = []
    for pid, command in stray_processes().items():
        ids = sorted({(port - base) // 2 for _, port in udp_sockets(pid)
                      if 0 <= port - base < 500})
        name = 'observer' if 'fault_observer' in command else next(
            (w.rsplit('.', 1)[-1] for w in command.split() if w.startswith('asoc_ros.')),
            command[:60])
        found.append(f'{name} {ids}')
    return 'participant ids: ' + '; '.join(sorted(found))


def tails(logs) -> str:
    """Return the last lines of every node's log (an assertion's message)."""
    # The observer's log holds its threads' stacks, written when the test asked for them.
    return '\n'.join(f'--- {p.name}\n' + '\n'.join(
        p.read_text().splitlines()[-(60 if p.name == 'observer.log' else 8):])
        for p in sorted(logs.glob('*.log')))


def test_killing_any_node_or_restarting_the_sim_never_leaves_the_robot_driving(tmp_path):
    procs = {name: start(name, tmp_path) for name in NODES}
    # The observer starts once the sim is up.  Started with the nodes, its participant,
    # created first, never discovered the sim's in 8 of 91 runs of this test alone (its
    # graph listed no /joint_states publisher for the whole test, while the controller
    # heard the sim and the observer heard the controller; no UDP datagram dropped, with
    # and without shared memory): doc/status.md.  Started after it, 0 of 54.
    sim_log = tmp_path / 'sim_0.log'
    assert wait_for(lambda: 'ASOC robot' in sim_log.read_text(), 60.0), tails(tmp_path)
    driver = Driver(tmp_path)
    try:
        driver.drive(0.3)
        t0 = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(t0)) > 50, 60.0), (
            f'the graph never drove\n{driver.why(t0)}')
        assert wait_for(lambda: driver.read() or driver.joints, 10.0), (
            f'the observer hears no joint states\n{driver.why(t0)}')

        # The terrain estimator dies: flat terrain is assumed, the robot keeps driving.
        procs['terrain_estimator'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(killed + 1.0)) > 20, 10.0), (
            driver.why(killed))

        # The odometry dies under inertial commands: refused after odom_timeout.
        driver.drive(0.3, inertial=True)
        switched = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(switched)) > 20, 10.0), (
            driver.why(switched))
        procs['odometry'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        stopped = lambda: from_first(driver.commands_since(killed), stopping, 20)  # noqa: E731
        assert wait_for(stopped, 10.0), driver.why(killed)
        assert not any(map(moving, stopped())), driver.why(killed)
        driver.drive(0.3)

        # The sim dies (kill -9): no joint states, and the watchdog sends zeros at 10 Hz.
        procs['sim'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        # Judged by order, not by arrival time: on a loaded machine the answers to joint
        # states already on their way arrived here 0.4 s after the kill (1 run in 50).
        watchdog = lambda: from_first(driver.commands_since(killed), is_watchdog, 10)  # noqa: E731
        assert wait_for(watchdog, 5.0), driver.why(killed)
        assert all(c.watchdog and c.peak == 0.0 for c in watchdog()), (
            f'a command after the watchdog took over\n{driver.why(killed)}')

        # The sim restarts (its time starts again at zero) with no command on the wire:
        # nothing from before the restart drives the robot.
        driver.drive(None)
        procs['sim'] = start('sim', tmp_path)
        restarted = time.monotonic()
        updates = lambda: [c for c in driver.commands_since(restarted)  # noqa: E731
                           if not c.watchdog]
        assert wait_for(lambda: len(updates()) > 100, 60.0), (
            f'{len(driver.commands_since(restarted))} commands since the restart, '
            f'{len(updates())} of them updates\n{driver.why(restarted)}')
        assert driver.moving_since(restarted) == [], driver.why(restarted)
        driver.drive(0.3)
        resumed = time.monotonic()
        assert wait_for(lambda: len(driver.moving_since(resumed)) > 20, 10.0), (
            driver.why(resumed))

        # The controller dies while it commands: the sim brakes after command_timeout.
        # Judged in sim time (the stamps): a kill -9'd subscriber once held the sim's
        # publish, and the whole process with it, for 1-3 s (doc/safety.md); the robot in
        # the sim stood still meanwhile, so the brake came 0.5 s of sim time after the
        # last command, but 2-3 s of wall time after it.
        procs['controller'].send_signal(signal.SIGKILL)
        killed = time.monotonic()
        stamp = driver.newest_stamp(killed)
        late = lambda: driver.wheel_speed_stamped_after(stamp + 2.0)  # noqa: E731
        assert wait_for(lambda: len(late()) > 20, 15.0), driver.why(killed)
        assert max(late()) < 0.5, driver.why(killed)  # rad/s: braked
    finally:
        driver.stop()
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
