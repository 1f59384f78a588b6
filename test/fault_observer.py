"""
The fault test's driver and observer, a process of its own like every node it watches.

Sends ``cmd_vel`` (or ``cmd_vel_inertial``) at 20 Hz and writes one line per wheel
command and per joint state to a file, with its arrival time on CLOCK_MONOTONIC (the
same clock in every process of this host):

    c <wall> <watchdog 0|1> <moving 0|1> <peak |data|> <max data>
    j <wall> <stamp> <peak |wheel velocity|>
    g <wall> <command publishers, comma-separated> <joint state publishers> <counts>

Told what to do by lines on stdin: ``twist <m/s>``, ``twist none``, ``inertial 0|1``,
``graph`` (write a ``g`` line, and every thread's stack to stderr: where the executor
is, if it stopped taking messages).  Ends when stdin closes.

Why not a node in the pytest process: there, in 2 of 7 CI runs, it heard no
``/joint_states`` for a whole test while it heard the controller (doc/status.md).

Usage: python test/fault_observer.py OUT
"""
import faulthandler
import os
import signal
import sys
import threading
import time

from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import is_watchdog
from geometry_msgs.msg import Twist
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

COMMANDS = '/wheel_velocity_controller/commands'


class Observer(Node):
    """Drive at ``twist`` m/s and log what comes back, one line each, to ``out``."""

    def __init__(self, out):
        super().__init__('fault_driver')
        self.out = out
        self.lock = threading.Lock()
        self.twist = None
        self.inertial = False
        self.counts = {'c': 0, 'j': 0}  # messages taken, per kind (the g line says them)
        self.pub = self.create_publisher(Twist, 'cmd_vel', 10)
        self.pub_inertial = self.create_publisher(Twist, 'cmd_vel_inertial', 10)
        self.create_subscription(Float64MultiArray, COMMANDS, self._on_command, 100)
        self.create_subscription(JointState, '/joint_states', self._on_joints, 100)
        self.create_timer(0.05, self._tick)

    def write(self, line):
        # Flushed per line: the test reads the file while this runs, and a killed
        # observer must not take its last records with it.
        with self.lock:
            self.out.write(line + '\n')
            self.out.flush()

    def graph(self):
        def names(topic):
            return ','.join(i.node_name for i in self.get_publishers_info_by_topic(topic))
        self.write(f'g {time.monotonic():.6f} {names(COMMANDS) or "(none)"} '
                   f'{names("/joint_states") or "(none)"} '
                   f'commands={self.counts["c"]},joint_states={self.counts["j"]}')
        faulthandler.dump_traceback(all_threads=True)

    def _tick(self):
        if self.twist is not None:
            msg = Twist()
            msg.linear.x = self.twist
            (self.pub_inertial if self.inertial else self.pub).publish(msg)

    def _on_command(self, msg):
        self.counts['c'] += 1
        data = np.asarray(msg.data)
        moving = not is_watchdog(msg) and bool(np.any(np.abs(data) > 1e-6))
        peak = float(np.max(np.abs(data))) if data.size else 0.0
        top = float(np.max(data)) if data.size else 0.0
        self.write(f'c {time.monotonic():.6f} {int(is_watchdog(msg))} {int(moving)} '
                   f'{peak:.6g} {top:.6g}')

    def _on_joints(self, msg):
        self.counts['j'] += 1
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        speed = float(np.max(np.abs(msg.velocity[:8]))) if len(msg.velocity) else 0.0
        self.write(f'j {time.monotonic():.6f} {stamp:.9f} {speed:.6g}')


def obey(node, lines):
    """Apply the test's orders, one per line; when stdin closes, stop as SIGTERM does."""
    for line in lines:
        word, _, value = line.strip().partition(' ')
        if word == 'twist':
            node.twist = None if value == 'none' else float(value)
        elif word == 'inertial':
            node.inertial = value == '1'
        elif word == 'graph':
            node.graph()
    os.kill(os.getpid(), signal.SIGTERM)


def main() -> int:
    with open(sys.argv[1], 'w') as out:
        def observer():
            node = Observer(out)
            threading.Thread(target=obey, args=(node, sys.stdin), daemon=True).start()
            return node
        return run_node(observer, [])


if __name__ == '__main__':
    raise SystemExit(main())
