"""What stamps and headings become on the wire, and the controller's interval (tier 1)."""

from asoc_ros.control import update_interval, UPDATE_INTERVAL_RANGE
from asoc_ros.wire import stamp_parts, stamp_seconds, wire_stamp, wire_yaw
import pytest

pytestmark = pytest.mark.unit


def test_a_stamp_is_held_in_whole_nanoseconds():
    assert stamp_parts(0.0) == (0, 0)
    assert stamp_parts(0.018) == (0, 18_000_000)
    assert stamp_parts(12.5) == (12, 500_000_000)
    # Just below a whole second rounds within the second, never to nanosec = 1e9.
    assert stamp_parts(1.9999999999) == (1, 999_999_999)
    assert stamp_seconds(3, 250_000_000) == 3.25


def test_a_stamp_read_back_is_a_fixed_point_and_within_half_a_nanosecond():
    # The physics stamps of a run: pre-step times of the last substep, 0.008, 0.018, ...
    for k in range(1, 2000):
        raw = k * 0.01 - 0.002
        back = wire_stamp(raw)
        assert abs(back - raw) <= 0.5e-9 + 1e-15
        assert wire_stamp(back) == back


def test_the_wire_rounds_some_stamps_and_some_headings():
    # Why the headless trial passes its values through these: they are not the identity.
    assert any(wire_stamp(k * 0.01 - 0.002) != k * 0.01 - 0.002 for k in range(1, 100))
    headings = [k * 1e-3 - 1.0 for k in range(2000)]
    assert any(wire_yaw(y) != y for y in headings)
    assert all(abs(wire_yaw(y) - y) < 1e-12 for y in headings)


def test_the_update_interval_is_the_stamp_difference_clipped_and_nominal_first():
    assert update_interval(None, 5.0, 0.01) == 0.01
    assert update_interval(0.008, 0.018, 0.01) == 0.018 - 0.008
    assert update_interval(1.0, 1.0, 0.01) == UPDATE_INTERVAL_RANGE[0]  # a stalled clock
    assert update_interval(1.0, 0.5, 0.01) == UPDATE_INTERVAL_RANGE[0]  # a clock gone back
    assert update_interval(1.0, 3.0, 0.01) == UPDATE_INTERVAL_RANGE[1]  # a gap
