"""The IMU-carried velocity's Kalman filter (asoc_ros.inertial), alone and in the odometry."""
import math

from asoc_ros.inertial import InertialConfig, InertialFilter
from asoc_ros.odometry import AccelerometerFilter, OdometryConfig, OdometryEstimator
from asoc_ros.robot_description import RobotDescription
import numpy as np
import pytest

pytestmark = pytest.mark.unit

DT = 0.01
FIX_COVARIANCE = np.diag([0.02 ** 2, 0.02 ** 2])


def _rotation(yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize('yaw', [0.0, 1.0])
def test_the_fixes_learn_a_bias_the_wheels_never_see(yaw):
    """At rest, no wheel data, a 0.05 m/s^2 bias in the IMU's x: 0.5 Hz fixes find it."""
    bias = np.array([0.05, -0.02])  # in the IMU's frame, rotated to the world by yaw
    measured = _rotation(yaw) @ bias
    with_fixes, without = InertialFilter(), InertialFilter()
    worst_before_a_fix = 0.0
    for k in range(1, 3001):  # 30 s
        for f in (with_fixes, without):
            f.predict(measured, yaw, DT)
        if k % 200 == 0:
            if k > 1000:
                worst_before_a_fix = max(worst_before_a_fix,
                                         float(np.linalg.norm(with_fixes.position)))
            with_fixes.fix((0.0, 0.0), FIX_COVARIANCE)
    np.testing.assert_allclose(with_fixes.bias, bias, atol=0.005)
    assert worst_before_a_fix < 0.02  # once learnt, 2 s between fixes drift under 2 cm
    # Negative control: without fixes the bias is double-integrated (1/2 b t^2 = 24 m).
    assert np.linalg.norm(without.position) > 10.0
    np.testing.assert_allclose(without.bias, 0.0)


def test_clean_wheels_hold_the_velocity_slipping_ones_give_it_to_the_imu():
    """The wheels say 0.3 m/s, the IMU says the base stands: who wins depends on the slip."""
    clean, slipping = InertialFilter(), InertialFilter()
    for _ in range(30):  # 0.3 s
        for f, slip in ((clean, 0.0), (slipping, 0.04)):
            f.predict(np.zeros(2), 0.0, DT)
            f.wheels(np.array([0.3, 0.0]), slip, DT)
    # Flat ground: the wheels are right, the IMU is only noise and bias.
    assert clean.velocity[0] > 0.25
    # Rough ground, an RMS slip of 4 cm/s (a wheel on sigma = 3 cm terrain slips at about
    # 8, doc/status.md): 40 times slip_scale, the wheels' std 0.6 m/s with wheel_noise
    # 1.5 cm/s.  The wheels slide, the IMU carries the velocity (a slide that lasts seconds
    # still wins in the end: white noise is the model).
    assert slipping.velocity[0] < 0.1
    assert abs(clean.velocity[1]) < 1e-9 and abs(slipping.velocity[1]) < 1e-9


def test_without_imu_readings_the_wheels_carry_the_velocity():
    f = InertialFilter()
    for _ in range(50):
        f.predict(None, 0.0, DT)
        f.wheels(np.array([1.0, -0.5]), 0.0, DT)
    np.testing.assert_allclose(f.velocity, [1.0, -0.5], atol=1e-3)


def test_the_covariance_stays_symmetric_and_positive_definite():
    rng = np.random.default_rng(3)
    f = InertialFilter(InertialConfig(bias_walk=0.0))
    for k in range(2000):
        f.predict(rng.normal(0.0, 1.0, 2), rng.uniform(-3, 3), DT)
        f.wheels(rng.normal(0.0, 1.0, 2), abs(rng.normal(0.0, 0.05)), DT)
        if k % 50 == 0:
            f.fix(rng.normal(0.0, 1.0, 2), FIX_COVARIANCE)
        assert np.array_equal(f.covariance, f.covariance.T)
    assert np.linalg.eigvalsh(f.covariance).min() > 0.0
    assert np.isfinite(f.state).all()


def _estimators():
    robot = RobotDescription()
    kalman = OdometryEstimator(robot, OdometryConfig(use_accelerometer=True))
    assert kalman.config.accelerometer_filter is AccelerometerFilter.KALMAN
    return robot, kalman, OdometryEstimator(robot)


def test_the_odometry_falls_back_to_its_wheels_without_an_imu():
    """No specific force: the Kalman odometry dead-reckons as the wheels-only one does."""
    robot, kalman, wheels_only = _estimators()
    speeds = np.full(robot.num_wheels, 1.0 / robot.wheel_radius)  # 1 m/s ahead at alpha 0
    alpha = np.zeros(robot.num_modules)
    for _ in range(100):
        for odometry in (kalman, wheels_only):
            odometry.predict(speeds, alpha, DT, angular_velocity=np.zeros(3))
    assert wheels_only.pose[0] == pytest.approx(1.0, abs=0.02)
    # Its position lags one step (1 cm): it moves on the last velocity before the wheels
    # update it, where an IMU would have said how it changed.
    np.testing.assert_allclose(kalman.pose, wheels_only.pose, atol=0.0105)
    np.testing.assert_allclose(kalman.twist, wheels_only.twist, atol=1e-3)


def test_a_fix_moves_the_kalman_estimate_and_only_map_to_odom():
    robot, kalman, _ = _estimators()
    level, up = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.0, 9.81])
    still, alpha = np.zeros(robot.num_wheels), np.zeros(robot.num_modules)
    for _ in range(100):
        kalman.predict(still, alpha, DT, angular_velocity=np.zeros(3),
                       specific_force=up, attitude=level)
    before = kalman.dead_reckoning.copy()
    kalman.correct(0.3, -0.2, 0.05, np.diag([1e-4, 1e-4, 1e-4]))
    x, y, yaw = kalman.pose
    assert 0.0 < x < 0.3 and -0.2 < y < 0.0 and 0.0 < yaw < 0.05
    np.testing.assert_array_equal(kalman.dead_reckoning, before)  # odom never jumps
    mx, my, myaw = kalman.map_from_odom()
    ox, oy, oyaw = kalman.dead_reckoning
    composed = (mx + math.cos(myaw) * ox - math.sin(myaw) * oy,
                my + math.sin(myaw) * ox + math.cos(myaw) * oy, myaw + oyaw)
    np.testing.assert_allclose(composed, kalman.pose, atol=1e-12)
    np.testing.assert_allclose(kalman.covariance[:2, :2], kalman.inertial.covariance[:2, :2])
    with pytest.raises(ValueError):
        kalman.correct(math.nan, 0.0, 0.0, np.eye(3))
    assert kalman.pose[0] == x


def test_the_kalman_velocity_covariance_is_the_filters_in_the_body_frame():
    robot, kalman, wheels_only = _estimators()
    # The wheels': their std while they agree (inertial.wheel_noise) plus the slip residual.
    wheels_only.slip = 0.04
    wheel = InertialConfig().wheel_noise
    np.testing.assert_allclose(wheels_only.velocity_covariance(),
                               np.eye(2) * (wheel ** 2 + 0.04 ** 2), atol=1e-15)
    kalman.inertial.covariance[2:4, 2:4] = [[4e-4, 1e-4], [1e-4, 1e-4]]  # world frame
    kalman.pose[2] = math.pi / 2  # body x is world y
    np.testing.assert_allclose(kalman.velocity_covariance(), [[1e-4, -1e-4], [-1e-4, 4e-4]],
                               atol=1e-15)
