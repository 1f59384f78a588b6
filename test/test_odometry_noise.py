"""The odometry's noise model: its covariance grows with the distance and with a skid."""
import math

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.robot_description import RobotDescription
from asoc_ros.skid import SKID_TAU, SkidMonitor
import numpy as np
import pytest

pytestmark = pytest.mark.unit

ROBOT = RobotDescription()
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])  # the IMU's attitude, level, heading 0


def test_the_monitor_sees_the_wheels_accelerate_where_the_imu_does_not():
    dt = 0.01
    gripping, skidding = SkidMonitor(), SkidMonitor()
    for k in range(200):  # 2 s of 2 m/s^2 along x by the wheels
        velocity = (2.0 * k * dt, 0.0)
        grip = gripping.update(velocity, (2.0, 0.0), dt)  # the IMU agrees
        skid = skidding.update(velocity, (0.0, 0.0), dt)  # the IMU says the base is still
    assert grip == pytest.approx(0.0, abs=1e-18)
    assert skid == pytest.approx(4.0, rel=1e-6)  # (2 m/s^2)^2 after 20 time constants
    assert skidding.update((4.0, 0.0), None, dt) == pytest.approx(skid)  # no reading: held
    skidding.reset()
    assert skidding.update((0.0, 0.0), (0.0, 0.0), dt) == 0.0  # no last velocity yet


def test_the_monitor_smooths_over_its_time_constant():
    monitor, dt = SkidMonitor(), 0.001
    monitor.update((0.0, 0.0), (0.0, 0.0), dt)
    steps = int(round(SKID_TAU / dt))
    for _ in range(steps):  # the IMU says 1 m/s^2 in y, the wheels stand
        value = monitor.update((0.0, 0.0), (0.0, 1.0), dt)
    # A first-order low-pass, dt / SKID_TAU per step: near 1 - 1/e after SKID_TAU.
    assert math.sqrt(value) == pytest.approx(1.0 - (1.0 - dt / SKID_TAU) ** steps, rel=1e-9)
    assert abs(math.sqrt(value) - (1.0 - math.exp(-1.0))) < 0.01


def _grown(config: OdometryConfig, imu_x: float) -> float:
    """Return the x variance of 1 m at 1 m/s, the IMU reading ``imu_x`` m/s^2 along x."""
    kin = AsocKinematics(ROBOT)
    alpha, dt = np.zeros(4), 0.01
    wheels = kin.wheel_speeds([1.0, 0.0, 0.0], alpha)
    odom = OdometryEstimator(ROBOT, config)
    before = odom.covariance[0, 0]
    for _ in range(100):
        odom.predict(wheels, alpha, dt, specific_force=np.array([imu_x, 0.0, 9.81]),
                     attitude=LEVEL)
    return odom.covariance[0, 0] - before


def test_the_position_variance_grows_per_metre_and_per_second_of_skid():
    """distance_noise^2 per metre; skid_noise^2 d^2 per second while they disagree."""
    config = OdometryConfig(distance_noise=0.005, skid_noise=0.05)
    grip = _grown(config, 0.0)  # steady 1 m/s, the IMU feels no acceleration
    skid = _grown(config, -3.0)  # the IMU brakes at 3 m/s^2, the wheels do not see it
    assert grip == pytest.approx(0.005 ** 2, abs=1e-9)
    # d rises as 3 (1 - exp(-t / 0.1 s)): its square integrates to 0.85 of 9 over 1 s.
    assert skid - grip == pytest.approx(0.05 ** 2 * 9.0 * 0.85, rel=0.03)
    assert _grown(OdometryConfig(distance_noise=0.005, skid_noise=0.0), -3.0) \
        == pytest.approx(grip, abs=1e-12)


def test_a_nan_imu_reading_is_refused_and_changes_nothing():
    """Bad input: one ValueError, the pose and covariance as they were."""
    odom = OdometryEstimator(ROBOT)
    alpha = np.zeros(4)
    wheels = AsocKinematics(ROBOT).wheel_speeds([1.0, 0.0, 0.0], alpha)
    odom.predict(wheels, alpha, 0.01, specific_force=np.array([0.0, 0.0, 9.81]),
                 attitude=LEVEL)
    pose, covariance = odom.pose.copy(), odom.covariance.copy()
    with pytest.raises(ValueError, match='specific_force'):
        odom.predict(wheels, alpha, 0.01, specific_force=np.array([np.nan, 0.0, 9.81]),
                     attitude=LEVEL)
    np.testing.assert_array_equal(odom.pose, pose)
    np.testing.assert_array_equal(odom.covariance, covariance)


def test_a_negative_skid_noise_is_an_invalid_parameter():
    with pytest.raises(ValueError, match='skid_noise'):
        OdometryConfig(skid_noise=-0.1)
