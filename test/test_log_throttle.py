"""Throttled logging: one message per key and period, with the count of those it stands for."""
from asoc_ros.log_throttle import Throttle, with_count
from asoc_ros.nodes.messages import checked, throttled
import pytest

pytestmark = pytest.mark.unit


class FakeClock:
    """A steady clock the test sets."""

    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Recorder:
    """Stands in for a node: ``get_logger()`` records what is logged, by severity."""

    def __init__(self):
        self.lines = []

    def get_logger(self):
        return self

    def error(self, text):
        self.lines.append(('error', text))

    def warning(self, text):
        self.lines.append(('warning', text))


def test_one_message_per_period_and_the_count_of_those_suppressed():
    clock = FakeClock()
    throttle = Throttle(clock)
    assert throttle.admit('stale', 2.0) == 0  # the first is always let through
    for _ in range(999):
        clock.t += 0.001
        assert throttle.admit('stale', 2.0) is None
    assert throttle.admit('other', 2.0) == 0  # keys do not suppress each other
    clock.t = 101.999
    assert throttle.admit('stale', 2.0) is None
    clock.t = 102.0
    assert throttle.admit('stale', 2.0) == 1000
    assert throttle.admit('stale', 0.0) == 0  # period 0: every message
    assert with_count('x', 0) == 'x' and '1000 more' in with_count('x', 1000)


def test_throttled_keys_on_the_calling_line_and_checked_on_what():
    node = Recorder()
    for i in range(50):
        throttled(node, 'error', f'first line {i}', 60.0)
        throttled(node, 'warning', f'second line {i}', 60.0)
    assert node.lines == [('error', 'first line 0'), ('warning', 'second line 0')]

    def bad(_):
        raise ValueError('NaN')

    node = Recorder()
    for _ in range(20):
        assert checked(node, 'joint_states', bad, None) is None
        assert checked(node, 'odom', bad, None) is None
    # A flood on one topic must not hide the first error on another (rclpy keys on the
    # calling line, which is the same line in checked for every topic).
    assert node.lines == [('error', 'ignored joint_states: NaN'), ('error', 'ignored odom: NaN')]
    assert checked(node, 'odom', lambda x: x + 1, 1) == 2
