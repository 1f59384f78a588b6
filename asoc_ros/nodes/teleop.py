"""
``ros2 run asoc_ros teleop``: keyboard teleop with teleop_twist_keyboard's layout.

    Moving around:          Holonomic (hold Shift):
       u    i    o             U    I    O
       j    k    l             J    K    L
       m    ,    .             M    <    >

i/, forward/back, j/l turn, u/o/m/. arcs; with Shift the same keys translate (J/L strafe
left/right, U/O/M/> diagonals).  q/z: all speeds +-10 %, w/x: linear only, e/c: angular
only; k or space: stop; Ctrl-C: publish a zero Twist and exit.  The current Twist is
republished at ``repeat_rate`` until ``key_timeout`` passes without a key (then zero), so
the controller's ``cmd_vel_timeout`` never fires while a key is held.
"""

from __future__ import annotations

import select
import sys
import threading
import time
from typing import Optional

from asoc_ros.node_parameters import TeleopParameters
from asoc_ros.nodes.parameters import declare_parameters
from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node

# key -> (x, y, yaw) direction, as teleop_twist_keyboard.
MOVE = {
    'i': (1, 0, 0), 'o': (1, 0, -1), 'j': (0, 0, 1), 'l': (0, 0, -1), 'u': (1, 0, 1),
    ',': (-1, 0, 0), '.': (-1, 0, 1), 'm': (-1, 0, -1),
    'O': (1, -1, 0), 'I': (1, 0, 0), 'J': (0, 1, 0), 'L': (0, -1, 0), 'U': (1, 1, 0),
    '<': (-1, 0, 0), '>': (-1, -1, 0), 'M': (-1, 1, 0),
}
SPEED = {'q': (1.1, 1.1), 'z': (0.9, 0.9), 'w': (1.1, 1.0), 'x': (0.9, 1.0),
         'e': (1.0, 1.1), 'c': (1.0, 0.9)}
STOP = {'k', 'K', ' '}
HELP = __doc__.split('\n\n', 1)[1]


class TeleopState:
    """Pure key handling: maps keys to the Twist to publish (testable without a terminal)."""

    def __init__(self, speed: float = 0.5, turn: float = 1.0) -> None:
        self.speed, self.turn = speed, turn
        self.direction = (0, 0, 0)

    def key(self, k: str) -> bool:
        """Apply one key; returns False for a key that means nothing."""
        if k in MOVE:
            self.direction = MOVE[k]
        elif k in SPEED:
            self.speed *= SPEED[k][0]
            self.turn *= SPEED[k][1]
        elif k in STOP:
            self.direction = (0, 0, 0)
        else:
            return False
        return True

    def twist(self) -> tuple[float, float, float]:
        x, y, yaw = self.direction
        return x * self.speed, y * self.speed, yaw * self.turn


class TeleopNode(Node):
    """Keyboard teleop publishing ``cmd_vel``.  Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('teleop', **kwargs)
        params = declare_parameters(self, TeleopParameters, on_change=self._changed)
        self.state = TeleopState(params.speed, params.turn)
        self.stamped = params.stamped
        rate = params.repeat_rate
        self.pub = self.create_publisher(TwistStamped if self.stamped else Twist, 'cmd_vel', 10)
        self._last_key = time.monotonic()
        self._lock = threading.Lock()
        self.create_timer(1.0 / rate, self._publish)

    def _changed(self, name, value) -> None:
        if name in ('speed', 'turn'):
            setattr(self.state, name, value)

    def press(self, k: str) -> None:
        """Feed one key (the terminal loop calls this; tests may too)."""
        with self._lock:
            if self.state.key(k):
                self._last_key = time.monotonic()
        self._publish()

    def _publish(self, zero: bool = False) -> None:
        with self._lock:
            timeout = self.params.key_timeout
            idle = timeout > 0 and time.monotonic() - self._last_key > timeout
            if idle:
                self.state.direction = (0, 0, 0)
            x, y, yaw = (0.0, 0.0, 0.0) if zero else self.state.twist()
        twist = Twist()
        twist.linear.x, twist.linear.y, twist.angular.z = x, y, yaw
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp = self.get_clock().now().to_msg()
            msg.twist = twist
            self.pub.publish(msg)
        else:
            self.pub.publish(twist)

    def run_keyboard(self, stream=None) -> None:
        """Read keys from the terminal (raw mode) until Ctrl-C, then publishes zero."""
        stream = stream or sys.stdin
        import termios
        import tty
        fd = stream.fileno()
        saved: Optional[list] = None
        try:
            saved = termios.tcgetattr(fd)
            tty.setraw(fd)
            sys.stdout.write(HELP.replace('\n', '\r\n') + '\r\n')
            while True:
                ready, _, _ = select.select([stream], [], [], 0.1)
                if not ready:
                    continue
                k = stream.read(1)
                if k in ('\x03', '\x04'):  # Ctrl-C, Ctrl-D
                    break
                self.press(k)
                x, y, yaw = self.state.twist()
                sys.stdout.write(f'\rspeed {self.state.speed:.2f} turn {self.state.turn:.2f}'
                                 f'  cmd ({x:+.2f}, {y:+.2f}, {yaw:+.2f})   ')
                sys.stdout.flush()
        finally:
            if saved is not None:
                termios.tcsetattr(fd, termios.TCSADRAIN, saved)
            for _ in range(3):
                self._publish(zero=True)
            sys.stdout.write('\r\n')


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros teleop``: spins in the background, keys in front."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init(args=args)
    node = None
    try:
        node = TeleopNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        node.run_keyboard()
    except KeyboardInterrupt:
        pass
    except Exception as exc:  # noqa: BLE001 - a terminal problem, say
        print(f'teleop: {exc}', file=sys.stderr)
        return 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
