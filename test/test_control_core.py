"""Pure tests of the control law, odometry, terrain estimator and path follower."""
import math

from asoc_ros.control import (
    AsocController, AxisLimits, body_to_inertial, ControllerConfig, inertial_to_body
)
from asoc_ros.geometry import wrap_angle
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.odometry import AccelerometerFilter, OdometryConfig, OdometryEstimator
from asoc_ros.path import PathFollower, square, tracking_errors, Trajectory
from asoc_ros.robot_description import RobotDescription
from asoc_ros.terrain_estimation import TerrainEstimator
import numpy as np
import pytest

pytestmark = pytest.mark.unit

ROBOT = RobotDescription()


def test_inertial_body_rotation_round_trip():
    v = np.array([1.0, 0.5])
    for yaw in (0.0, 0.7, -2.5):
        np.testing.assert_allclose(body_to_inertial(inertial_to_body(v, yaw), yaw), v)
    np.testing.assert_allclose(inertial_to_body([1.0, 0.0], math.pi / 2), [0.0, -1.0], atol=1e-12)


def test_controller_output_is_eq9_of_the_limited_twist():
    ctrl = AsocController(ROBOT)
    alpha = np.array([0.1, 1.0, -2.0, 3.0])
    beta = np.array([0.1, -0.2, 0.0, 0.3])
    gamma = np.full((4, 2), 0.2)
    out = ctrl.update([0.01, 0.02, 0.0], alpha, 0.01, beta, gamma)
    expected = AsocKinematics(ROBOT).wheel_speeds([0.01, 0.02, 0.0], alpha, beta, gamma)
    np.testing.assert_allclose(out.wheel_speeds, expected.ravel())
    flat = AsocController(ROBOT, ControllerConfig(terrain_compensation=False))
    out_flat = flat.update([0.01, 0.02, 0.0], alpha, 0.01, beta, gamma)
    np.testing.assert_allclose(out_flat.wheel_speeds,
                               AsocKinematics(ROBOT).wheel_speeds([0.01, 0.02, 0], alpha).ravel())


def test_velocity_and_acceleration_limits():
    config = ControllerConfig(linear_x=AxisLimits(1.0, 2.0), linear_y=AxisLimits(1.0, 2.0),
                              angular_z=AxisLimits(0.5, 1.0))
    ctrl = AsocController(ROBOT, config)
    out = ctrl.update([10.0, -10.0, 5.0], np.zeros(4), 0.1)
    np.testing.assert_allclose(out.twist, [0.2, -0.2, 0.1])  # a * dt from rest
    for _ in range(20):
        out = ctrl.update([10.0, -10.0, 5.0], np.zeros(4), 0.1)
    np.testing.assert_allclose(out.twist, [1.0, -1.0, 0.5])  # velocity caps
    with pytest.raises(ValueError):
        ctrl.update([np.nan, 0, 0], np.zeros(4), 0.1)
    with pytest.raises(ValueError):
        AxisLimits(max_velocity=-1.0)


def test_wheel_saturation_scales_all_wheels_and_keeps_the_direction():
    config = ControllerConfig(linear_x=AxisLimits(100, 1e9), linear_y=AxisLimits(100, 1e9),
                              angular_z=AxisLimits(100, 1e9), max_wheel_speed=10.0)
    ctrl = AsocController(ROBOT, config)
    alpha = np.array([0.3, -0.4, 2.0, 1.0])
    out = ctrl.update([5.0, 2.0, 1.0], alpha, 0.01)
    assert np.max(np.abs(out.wheel_speeds)) == pytest.approx(10.0)
    assert out.saturation < 1.0
    np.testing.assert_allclose(out.twist / np.linalg.norm(out.twist),
                               np.array([5.0, 2.0, 1.0]) / np.linalg.norm([5.0, 2.0, 1.0]))
    back = AsocKinematics(ROBOT).body_twist(out.wheel_speeds, alpha).twist
    np.testing.assert_allclose(back, out.twist, atol=1e-12)


def test_dead_reckoning_integrates_a_circle():
    odom = OdometryEstimator(ROBOT)
    kin = AsocKinematics(ROBOT)
    alpha = np.full(4, 0.5)
    twist = np.array([1.0, 0.0, 1.0])  # a circle of radius 1 m
    wheels = kin.wheel_speeds(twist, alpha)
    for _ in range(int(2 * math.pi / 0.001)):
        odom.predict(wheels, alpha, 0.001)
    assert np.hypot(*odom.pose[:2]) < 0.01
    assert odom.covariance[0, 0] > 1e-5


def test_dead_reckoning_is_exact_for_a_velocity_that_grows_linearly():
    """Each joint state is the velocity at its instant: a step is the mean of its two ends."""
    odom = OdometryEstimator(ROBOT)
    kin = AsocKinematics(ROBOT)
    alpha, a, dt = np.zeros(4), 2.0, 0.01  # 2 m/s^2 along x from rest
    for k in range(151):
        odom.predict(kin.wheel_speeds([a * k * dt, 0.0, 0.0], alpha), alpha, dt)
    t = 150 * dt  # the first call has no start velocity: it moves 0 m at v = 0
    # The end value alone over each interval put it a t dt / 2 = 1.5 cm ahead.
    assert odom.pose[0] == pytest.approx(0.5 * a * t * t, abs=1e-9)
    assert odom.dead_reckoning[0] == pytest.approx(0.5 * a * t * t, abs=1e-9)
    odom.reset()
    odom.predict(kin.wheel_speeds([1.0, 0.0, 0.0], alpha), alpha, dt)
    assert odom.pose[0] == pytest.approx(1.0 * dt)  # after a reset: no start velocity


def test_the_gyro_yaw_drifts_with_the_distance_not_the_wheels_noise_nor_the_rocking():
    """
    With the IMU's yaw: gyro_yaw_noise per sqrt(m), the same while the body rocks.

    The heading integrates the yaw's own rate, so the rocking no longer drifts it (the
    vertical rate did, modelled by a tilt_yaw_noise until 2026-12-20).
    """
    kin = AsocKinematics(ROBOT)
    alpha, dt = np.zeros(4), 0.01
    wheels = kin.wheel_speeds([1.0, 0.0, 0.0], alpha)
    config = OdometryConfig(gyro_yaw_noise=0.003, yaw_noise=0.02)
    grown = {}
    for name, rates in (('wheels', None), ('level', [0.0, 0.0, 0.0]),
                        ('rocking', [0.3, -0.4, 0.0])):  # 0.5 rad/s of roll and pitch
        odom = OdometryEstimator(ROBOT, config)
        before = odom.covariance[2, 2]
        for _ in range(100):  # 1 m in 1 s
            odom.predict(wheels, alpha, dt, angular_velocity=rates)
        grown[name] = odom.covariance[2, 2] - before
    assert grown['wheels'] == pytest.approx(0.02 ** 2 * 1.0, abs=1e-9)
    assert grown['level'] == pytest.approx(0.003 ** 2 * 1.0, abs=1e-9)
    assert grown['rocking'] == pytest.approx(grown['level'], abs=1e-12)


def test_fixes_move_map_to_odom_and_never_the_dead_reckoning():
    """REP-105: odom -> base_link is continuous; map -> odom absorbs the fix corrections."""
    # The drift of 2026-12-23 (0.02 per sqrt(m)): fixes of 1 cm then pull the yaw far.
    odom = OdometryEstimator(ROBOT, OdometryConfig(distance_noise=0.02), pose=(1.0, 2.0, 0.3))
    kin = AsocKinematics(ROBOT)
    alpha = np.full(4, 0.2)
    wheels = kin.wheel_speeds([0.8, 0.2, 0.4], alpha)
    for k in range(300):
        odom.predict(wheels, alpha, 0.01)
        if k % 50 == 49:
            before = odom.dead_reckoning.copy()
            odom.correct(odom.pose[0] + 0.3, odom.pose[1] - 0.2, odom.pose[2] + 0.1,
                         np.diag([1e-4, 1e-4, 1e-4]))
            np.testing.assert_array_equal(odom.dead_reckoning, before)
    mx, my, myaw = odom.map_from_odom()
    assert math.hypot(mx, my) > 0.5 and abs(myaw) > 0.2  # the fixes went somewhere
    ox, oy, oyaw = odom.dead_reckoning
    composed = (mx + math.cos(myaw) * ox - math.sin(myaw) * oy,
                my + math.sin(myaw) * ox + math.cos(myaw) * oy, wrap_angle(myaw + oyaw))
    np.testing.assert_allclose(composed, odom.pose, atol=1e-12)


def test_kalman_fix_pulls_the_estimate_by_the_covariance_ratio():
    odom = OdometryEstimator(ROBOT)
    odom.covariance = np.diag([0.04, 0.04, 0.01])
    odom.correct(1.0, 0.0, 0.0, np.diag([0.04, 0.04, 0.01]))
    assert odom.pose[0] == pytest.approx(0.5)  # equal weights: half way, not a reset
    assert odom.covariance[0, 0] == pytest.approx(0.02)
    odom.correct(0.0, 0.0, math.pi - 0.01, np.diag([1.0, 1.0, 1e-6]))
    assert abs(wrap_angle(odom.pose[2] - (math.pi - 0.01))) < 1e-3
    with pytest.raises(ValueError):
        odom.correct(np.nan, 0.0, 0.0, np.eye(3))
    with pytest.raises(ValueError):
        odom.correct(0.0, 0.0, 0.0, -np.eye(3))


def test_terrain_odometry_corrects_the_slope_projection():
    kin = AsocKinematics(ROBOT)
    alpha = np.zeros(4)
    gamma = np.full((4, 2), np.radians(20))
    wheels = kin.wheel_speeds([1.0, 0.0, 0.0], alpha, None, gamma)  # 1 m/s horizontal
    on = OdometryEstimator(ROBOT, OdometryConfig(terrain_compensation=True))
    off = OdometryEstimator(ROBOT, OdometryConfig(terrain_compensation=False))
    for _ in range(100):
        on.predict(wheels, alpha, 0.01, None, gamma)
        off.predict(wheels, alpha, 0.01, None, gamma)
    assert on.pose[0] == pytest.approx(1.0, rel=1e-9)
    assert off.pose[0] == pytest.approx(1.0 / math.cos(np.radians(20)), rel=1e-9)


def _axle_load(gamma, traction, normal, beta=0.0, alpha=0.0):
    """Return the load an axle would carry on a slope gamma, level body (for the estimator)."""
    contact = np.array([traction * math.cos(gamma) - normal * math.sin(gamma), 0.0,
                        traction * math.sin(gamma) + normal * math.cos(gamma)])
    g_axle = np.array([0.0, -9.81 * math.sin(beta), -9.81 * math.cos(beta)])
    return contact + ROBOT.unsprung_mass_per_module * g_axle


@pytest.mark.parametrize('gamma_deg', [-30.0, -10.0, 0.0, 15.0, 35.0])
@pytest.mark.parametrize('traction', [0.0, 12.0, -8.0])
def test_terrain_estimator_recovers_gamma_from_the_axle_force(gamma_deg, traction):
    est = TerrainEstimator(ROBOT)
    gamma = math.radians(gamma_deg)
    force = np.array([_axle_load(gamma, traction, 50.0)] * 4)
    effort = np.full(8, traction * ROBOT.wheel_radius / 2)
    for _ in range(50):
        out = est.update(force, effort, np.zeros(4), np.zeros(4), [1.0, 0, 0, 0], 0.01)
    np.testing.assert_allclose(out, gamma, atol=1e-3)


def test_terrain_estimator_holds_when_airborne_and_rejects_bad_input():
    est = TerrainEstimator(ROBOT)
    force = np.array([_axle_load(0.3, 0.0, 50.0)] * 4)
    for _ in range(50):
        est.update(force, np.zeros(8), np.zeros(4), np.zeros(4), [1.0, 0, 0, 0], 0.01)
    airborne = np.array([_axle_load(0.0, 0.0, 0.0)] * 4)
    held = est.update(airborne, np.zeros(8), np.zeros(4), np.zeros(4), [1.0, 0, 0, 0], 0.01)
    np.testing.assert_allclose(held, 0.3, atol=1e-3)
    with pytest.raises(ValueError):
        est.update(force[:3], np.zeros(8), np.zeros(4), np.zeros(4), [1.0, 0, 0, 0], 0.01)
    with pytest.raises(ValueError):
        est.update(force * np.nan, np.zeros(8), np.zeros(4), np.zeros(4), [1.0, 0, 0, 0], 0.01)


def test_square_trajectory_and_metrics():
    path = square(4.5, 1.5)
    assert path.duration == pytest.approx(12.0)
    p, v = path.sample(np.array([0.0, 1.0, 3.5, 20.0]))
    np.testing.assert_allclose(p, [[0, 0], [1.5, 0], [4.5, 0.75], [0, 0]])
    np.testing.assert_allclose(v, [[1.5, 0], [1.5, 0], [0, 1.5], [0, 0]])
    t = np.linspace(0, 12, 1201)
    desired, _ = path.sample(t)
    perfect = tracking_errors(t, desired, path, 1.0)
    assert perfect.rms_pct_body == pytest.approx(0.0, abs=1e-9)
    shifted = tracking_errors(t, desired + [0.0, 0.1], path, 1.0)
    assert shifted.rms_pct_body == pytest.approx(10.0)
    assert shifted.contour_rms_pct_body <= 10.0 + 1e-9
    with pytest.raises(ValueError):
        Trajectory([[0, 0]], 1.0)


def test_follower_feeds_forward_and_corrects():
    follower = PathFollower(square())
    v, omega = follower.command(1.0, np.array([1.5, 0.0, 0.0]))
    np.testing.assert_allclose(v, [1.5, 0.0])
    assert omega == 0.0
    v, _ = follower.command(1.0, np.array([1.5, -0.1, 0.0]))
    assert v[1] > 0.0  # pushed back onto the path
    _, omega = follower.command(1.0, np.array([1.5, 0.0, 0.2]))
    assert omega < 0.0


def test_robust_odometry_discounts_a_slipping_module():
    kin = AsocKinematics(ROBOT)
    alpha = np.array([0.3, -0.2, 1.0, 2.0])
    twist = np.array([0.8, 0.3, 0.2])
    wheels = kin.wheel_speeds(twist, alpha)
    wheels[1] *= 2.5  # module 2 spins (airborne or slipping)
    plain = kin.body_twist(wheels, alpha).twist
    robust = kin.body_twist(wheels, alpha, robust_scale=0.1).twist
    assert np.linalg.norm(robust - twist) < 0.5 * np.linalg.norm(plain - twist)


def test_fig8_commands_in_either_frame_go_through_one_function():
    from asoc_ros.control import Command, Frame
    robot = ROBOT
    alpha = np.zeros(4)
    body = AsocController(robot).command(Command(Frame.BODY, np.array([0.0, -0.3, 0.0])),
                                         alpha, 1.0)
    inertial = AsocController(robot).command(
        Command(Frame.INERTIAL, np.array([0.3, 0.0, 0.0])), alpha, 1.0, yaw=math.pi / 2)
    np.testing.assert_allclose(inertial.wheel_speeds, body.wheel_speeds, atol=1e-12)
    with pytest.raises(ValueError, match='yaw'):
        AsocController(robot).command(Command(Frame.INERTIAL, np.zeros(3)), alpha, 0.01)


@pytest.mark.parametrize('bad', [
    {'twist': [0.1, math.nan, 0.0]}, {'twist': [0.1, 0.0]}, {'alpha': np.zeros(3)},
    {'alpha': [0.0, math.inf, 0.0, 0.0]}, {'beta': [0.0, 0.0, math.nan, 0.0]},
    {'beta': [math.inf, 0.0, 0.0, 0.0]}, {'gamma': np.zeros((4, 3))},
    {'gamma': np.full((4, 2), -math.inf)}, {'dt': 0.0}, {'dt': math.nan},
])
def test_the_controller_refuses_bad_input_and_keeps_its_last_command(bad):
    """NaN, inf or a wrong length is a ValueError; the acceleration limit's memory stays."""
    ctrl = AsocController(ROBOT)
    good = {'twist': [0.5, 0.0, 0.0], 'alpha': np.zeros(4), 'dt': 0.01,
            'beta': np.zeros(4), 'gamma': np.zeros((4, 2))}
    first = ctrl.update(**good)
    with pytest.raises(ValueError):
        ctrl.update(**{**good, **bad})
    second = ctrl.update(**good)  # one more acceleration step from the first command
    step = ctrl.config.linear_x.max_acceleration * good['dt']
    assert second.twist[0] == pytest.approx(first.twist[0] + step)
    # Angles beyond max_tilt are clipped to it, not refused (a steep slope is real).
    steep = ctrl.update(**{**good, 'beta': np.full(4, 1.5)})
    np.testing.assert_array_equal(
        steep.wheel_speeds, ctrl.kinematics.wheel_speeds(
            steep.twist, good['alpha'], np.full(4, ctrl.config.max_tilt), good['gamma']
        ).reshape(-1))


def test_a_zero_twist_gives_positive_zeros_so_equal_commands_are_equal_bytes():
    alpha = np.array([0.82, -1.38, -2.75, -2.9])
    beta = np.array([0.1, -0.2, 0.05, -0.1])
    gamma = np.array([[0.1, -0.2], [0.2, 0.1], [-0.1, -0.05], [0.15, -0.1]])
    raw = AsocKinematics(ROBOT).wheel_speeds(np.zeros(3), alpha, beta, gamma).reshape(-1)
    assert np.signbit(raw).any()  # eq 9 on a slope gives -0.0 for some wheels
    out = AsocController(ROBOT).update(np.zeros(3), alpha, 0.01, beta, gamma)
    assert np.all(out.wheel_speeds == 0.0) and not np.signbit(out.wheel_speeds).any()


def test_imu_velocity_carries_a_skid_the_wheels_miss_and_learns_the_bias():
    robot = RobotDescription()
    dt, level = 0.01, np.array([1.0, 0.0, 0.0, 0.0])
    still = np.zeros(robot.num_wheels)
    alpha = np.zeros(robot.num_modules)
    up = np.array([0.0, 0.0, 9.81])  # specific force at rest, level
    fused = OdometryEstimator(robot, OdometryConfig(
        use_accelerometer=True, accelerometer_filter=AccelerometerFilter.COMPLEMENTARY))
    wheels_only = OdometryEstimator(robot)
    # One second of 1 m/s^2 along x that the wheels do not register (a skid).
    for _ in range(100):
        for odometry in (fused, wheels_only):
            odometry.predict(still, alpha, dt, angular_velocity=np.zeros(3),
                             specific_force=up + [1.0, 0.0, 0.0], attitude=level)
    # The wheels pull it back with time constant tau (and the bias estimate takes a
    # little of the skid for bias): at most tau (1 - e^(-1/tau)) after one second.
    tau = OdometryConfig().wheel_velocity_tau
    assert 0.5 < fused.velocity[0] <= tau * (1.0 - math.exp(-1.0 / tau))
    assert fused.pose[0] > 0.3 and wheels_only.pose[0] == 0.0
    # A constant bias with the wheels at rest is learnt, and the drift it caused stops.
    bias = np.array([0.05, -0.03, 0.0])
    for _ in range(6000):
        fused.predict(still, alpha, dt, angular_velocity=np.zeros(3), specific_force=up + bias,
                      attitude=level)
    np.testing.assert_allclose(fused.accel_bias[:2], bias[:2], atol=0.005)
    assert abs(fused.velocity[0]) < 0.01
    with pytest.raises(ValueError):
        fused.predict(still, alpha, dt, specific_force=[0.0, np.nan, 9.8], attitude=level)


def test_a_tilted_gyro_turns_the_heading_at_the_yaws_rate():
    """A turn in place at 0.5 rad/s on a 20 degree slope: the gyro's z reads cos(20) of it."""
    from asoc_ros.geometry import axis_angle_quaternion, heading_rate, quat_to_matrix
    robot = RobotDescription()
    dt, rate, tilt = 0.01, 0.5, math.radians(20.0)
    attitude = axis_angle_quaternion((1.0, 0.0, 0.0), tilt)  # rolled, heading 0
    gyro = quat_to_matrix(attitude).T @ np.array([0.0, 0.0, rate])  # body-frame reading
    assert gyro[2] == pytest.approx(rate * math.cos(tilt))
    assert heading_rate(gyro, attitude) == pytest.approx(rate)
    still, alpha = np.zeros(robot.num_wheels), np.zeros(robot.num_modules)
    vertical = OdometryEstimator(robot)
    body_z = OdometryEstimator(robot, OdometryConfig(gyro_vertical=False))
    for _ in range(100):  # one second
        for odometry in (vertical, body_z):
            odometry.predict(still, alpha, dt, angular_velocity=gyro, attitude=attitude)
    assert vertical.pose[2] == pytest.approx(rate, rel=1e-9)
    assert body_z.pose[2] == pytest.approx(rate * math.cos(tilt), rel=1e-9)
    # Without the attitude there is no vertical to take: the body z rate, as before.
    alone = OdometryEstimator(robot)
    alone.predict(still, alpha, 1.0, angular_velocity=gyro)
    assert alone.pose[2] == pytest.approx(rate * math.cos(tilt))
    with pytest.raises(ValueError):
        vertical.predict(still, alpha, dt, angular_velocity=[0.0, math.nan, 0.1],
                         attitude=attitude)
