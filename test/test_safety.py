"""The pure safety rules (asoc_ros.safety), without rclpy (tier 1)."""
import math

from asoc_ros.safety import (
    check_joint_values, check_tilt, Freshness, stamp_error, unit_quaternion, yaw_of_quaternion
)
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def test_an_input_is_fresh_only_while_young_on_both_clocks():
    f = Freshness()
    f.put('cmd', 'go', ros_time=10.0, steady_time=100.0)
    assert f.fresh('cmd', 10.4, 100.4, 0.5) == 'go'
    assert f.fresh('cmd', 10.6, 100.1, 0.5) is None   # old in ROS time (a fast sim)
    assert f.fresh('cmd', 10.1, 100.6, 0.5) is None   # old in steady time (a stalled clock)
    assert f.fresh('cmd', 9.0, 100.1, 0.5) is None    # from the future of the ROS clock
    assert f.fresh('missing', 10.0, 100.0, 0.5) is None


def test_a_time_jump_of_either_sign_clears_every_input():
    for later in (5.0, 12.5):  # back, and forward by more than the threshold
        f = Freshness(jump_threshold=1.0)
        assert f.observe(10.0) is None
        f.put('cmd', 1, 10.0, 0.0)
        f.put('odom', 2, 10.0, 0.0)
        assert f.observe(10.01) is None and f.stamped('cmd') is not None
        assert f.observe(later) == pytest.approx(later - 10.01)
        assert f.stamped('cmd') is None and f.stamped('odom') is None
    with pytest.raises(ValueError):
        Freshness(jump_threshold=0.0)


def test_stamps_far_from_the_clock_are_refused():
    assert stamp_error(10.2, 10.0, 0.5) is None
    assert 'future' in stamp_error(1e9, 10.0, 0.5)
    assert 'past' in stamp_error(2.0, 10.0, 0.5)
    assert 'non-finite' in stamp_error(math.nan, 10.0, 0.5)
    assert stamp_error(1e9, 0.0, 0.5) is None  # the clock has not started: nothing to compare


def test_quaternions_are_checked_then_normalised():
    half = math.pi / 4
    assert yaw_of_quaternion(1.02 * math.cos(half), 0, 0, 1.02 * math.sin(half)) == \
        pytest.approx(math.pi / 2)
    np.testing.assert_allclose(np.linalg.norm(unit_quaternion(1.03, 0, 0, 0)), 1.0)
    for bad in ((3 * math.cos(half), 0, 0, 3 * math.sin(half)), (0, 0, 0, 0),
                (math.nan, 0, 0, 1)):
        with pytest.raises(ValueError):
            yaw_of_quaternion(*bad)
    with pytest.raises(ValueError, match='non-finite'):
        unit_quaternion(1.0, math.inf, 0.0, 0.0)


def test_a_quaternion_is_normalised_to_the_bit_as_numpy_does():
    """Replay and lockstep compare bits: the float check must round as ``q / norm(q)``."""
    from asoc_ros.geometry import yaw_of
    rng = np.random.default_rng(3)
    for _ in range(5000):
        q = rng.normal(size=4)
        q *= (1.0 + 1e-3 * rng.normal()) / np.linalg.norm(q)
        expected = q / np.linalg.norm(q)
        assert unit_quaternion(*q).tolist() == expected.tolist()
        assert yaw_of_quaternion(*q) == yaw_of(expected)


def test_joint_values_and_terrain_angles_beyond_physics_are_faults():
    check_joint_values(alpha=np.array([0.1, 50.0]), beta=np.array([0.3]))
    with pytest.raises(ValueError, match='alpha'):
        check_joint_values(alpha=np.array([1e300]))
    with pytest.raises(ValueError, match='beta'):
        check_joint_values(beta=np.array([2.0]))
    with pytest.raises(ValueError, match='non-finite'):
        check_joint_values(wheel_velocity=np.array([math.inf]))
    check_tilt(np.zeros(4), np.full((4, 2), 0.5), math.radians(60))
    with pytest.raises(ValueError, match='sensor fault'):
        check_tilt(np.zeros(4), np.full((4, 2), 1.5), math.radians(60))
