"""Pure tests of the rotations the odometry's heading is integrated with."""
import math

from asoc_ros.geometry import (
    heading_rate, quat_to_matrix, quaternion_multiply, rpy_quaternion, yaw_of
)
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def _rocking(t: float) -> np.ndarray:
    """Return the attitude of a body turning at 0.4 rad/s, rolling and pitching by 15 deg."""
    return rpy_quaternion(0.26 * math.sin(7.0 * t), 0.26 * math.sin(5.0 * t + 1.0), 0.4 * t)


def _body_rates(t: float, h: float = 1e-6) -> np.ndarray:
    """Return a gyro's reading at ``t``: the body-frame rates 2 conj(q) dq/dt, by differences."""
    q = _rocking(t)
    dq = (_rocking(t + h) - _rocking(t - h)) / (2.0 * h)
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return 2.0 * quaternion_multiply(conj, dq)[1:]


def test_the_heading_rate_is_the_yaws_own_rate_on_a_rocking_body():
    """
    Integrating :func:`heading_rate` over a bumpy turn follows the yaw of the attitude.

    The negative control is the rate about the world vertical (the z row of the rotation
    times the rates), which the odometry integrated until 2026-12-20: it differs by
    sin(pitch) times the roll rate and drifts on a body that rocks.
    """
    dt, steps = 1e-3, 5000
    heading = vertical = 0.0
    for k in range(steps):
        t = (k + 0.5) * dt  # the midpoint rule
        w, q = _body_rates(t), _rocking(t)
        heading += heading_rate(w, q) * dt
        vertical += float(quat_to_matrix(q)[2] @ w) * dt
    truth = 0.4 * steps * dt
    assert yaw_of(_rocking(steps * dt)) == pytest.approx(truth, abs=1e-9)
    assert heading == pytest.approx(truth, abs=1e-6)
    assert abs(vertical - truth) > 0.05, vertical - truth  # measured: 0.155 rad in 5 s


def test_the_heading_rate_of_a_turn_on_a_slope_and_its_checks():
    """Tilted 20 degrees and turning in place at 0.5 rad/s, the gyro's z reads cos(20)."""
    for roll, pitch in ((math.radians(20.0), 0.0), (0.0, math.radians(20.0)), (0.3, -0.2)):
        attitude = rpy_quaternion(roll, pitch, 1.1)
        gyro = quat_to_matrix(attitude).T @ np.array([0.0, 0.0, 0.5])  # body frame
        assert heading_rate(gyro, attitude) == pytest.approx(0.5)
    # A pure roll or pitch rate does not turn the heading on level ground.
    assert heading_rate([0.3, -0.2, 0.0], rpy_quaternion(0.0, 0.0, 0.7)) == pytest.approx(0.0)
    with pytest.raises(ValueError):  # a pitch of 90 degrees has no heading
        heading_rate([0.0, 0.0, 1.0], rpy_quaternion(0.0, math.pi / 2, 0.0))
