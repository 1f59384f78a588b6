"""Odometry and terrain-estimator nodes in-process on a private Context (tier 2)."""
import contextlib
import math
from types import SimpleNamespace

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.nodes.messages import inclination_from_msg, inclination_to_msg, yaw_from_quaternion
from asoc_ros.robot_description import JointNames, load_robot_description
from builtin_interfaces.msg import Time
from conftest import Spinner, TopicWatcher, wait_for
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.node

ROBOT = load_robot_description()
NAMES = JointNames(4).joint_states


def joint_state(t, wheel_velocity, alpha, beta=np.zeros(4), effort=np.zeros(8)):
    msg = JointState()
    msg.header.stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
    msg.name = NAMES
    msg.position = [0.0] * 8 + list(alpha) + list(beta)
    msg.velocity = list(wheel_velocity) + [0.0] * 8
    msg.effort = list(effort) + [0.0] * 8
    return msg


def test_odometry_node_integrates_fuses_and_ignores_bad_input(ros_context):
    from asoc_ros.nodes.odometry import OdometryNode
    node = OdometryNode(context=ros_context,
                        parameter_overrides=[Parameter('use_imu', value=False)])
    rec = TopicWatcher(ros_context, {'odom': Odometry, '/diagnostics': DiagnosticArray,
                                     '/tf': TFMessage})
    pub = rec.node.create_publisher(JointState, '/joint_states', 10)
    fix_pub = rec.node.create_publisher(PoseWithCovarianceStamped, '/position_fix', 10)
    spinner = Spinner(ros_context, node, rec.node)
    try:
        assert wait_for(lambda: pub.get_subscription_count() > 0
                        and fix_pub.get_subscription_count() > 0, 10.0)
        alpha = np.zeros(4)
        wheels = AsocKinematics(ROBOT).wheel_speeds([0.5, 0.0, 0.0], alpha).ravel()
        for k in range(101):  # 1 s of joint states at 100 Hz (message time)
            pub.publish(joint_state(1.0 + 0.01 * k, wheels, alpha))
            wait_for(lambda: False, 0.002)
        assert wait_for(lambda: rec.count['odom'] >= 95, 10.0), rec.count
        odom = rec.last['odom']
        assert odom.pose.pose.position.x == pytest.approx(0.5, rel=0.03)
        assert (odom.header.frame_id, odom.child_frame_id) == ('map', 'base_link')
        assert odom.twist.twist.linear.x == pytest.approx(0.5, rel=1e-6)
        assert odom.pose.covariance[0] > 0.0
        diag = rec.last['/diagnostics'].status[0]
        assert any(kv.key == 'slip_residual_rms_mps' for kv in diag.values)
        # Bad input is logged and ignored; the node keeps publishing.
        before = rec.count['odom']
        pub.publish(joint_state(2.02, [math.nan] * 8, alpha))
        pub.publish(joint_state(2.03, wheels, alpha))
        assert wait_for(lambda: rec.count['odom'] > before, 5.0)
        assert math.isfinite(rec.last['odom'].pose.pose.position.x)
        # A fix much more certain than the estimate pulls it nearly all the way (the
        # Kalman gain; the core test checks the weighting itself).
        fix = PoseWithCovarianceStamped()
        fix.pose.pose.position.x = 2.0
        fix.pose.pose.orientation.w = 1.0
        fix.pose.covariance = np.diag([1e-9, 1e-9, 1.0, 1.0, 1.0, 1e-9]).ravel().tolist()
        x_before = rec.last['odom'].pose.pose.position.x
        fix_pub.publish(fix)
        wait_for(lambda: False, 0.2)
        pub.publish(joint_state(2.04, wheels, alpha))
        assert wait_for(lambda: rec.last['odom'].pose.pose.position.x > x_before + 0.5, 5.0)
        assert rec.last['odom'].pose.pose.position.x < 2.01
        # REP-105 on /tf: odom -> base_link kept dead reckoning (no jump at the fix) and
        # map -> odom took the correction, so map -> base_link is the fused odom pose.
        assert wait_for(lambda: rec.last['/tf'].transforms[0].header.stamp.nanosec
                        == rec.last['odom'].header.stamp.nanosec, 5.0)
        map_odom, odom_base = rec.last['/tf'].transforms
        assert (map_odom.header.frame_id, map_odom.child_frame_id) == ('map', 'odom')
        assert (odom_base.header.frame_id, odom_base.child_frame_id) == ('odom', 'base_link')
        assert odom_base.transform.translation.x == pytest.approx(x_before, abs=0.02)
        assert map_odom.transform.translation.x + odom_base.transform.translation.x == \
            pytest.approx(rec.last['odom'].pose.pose.position.x, abs=1e-9)
    finally:
        spinner.stop()


@contextlib.contextmanager
def odometry_with_imu(context, watch=None, **overrides):
    """Yield an odometry node's rig: ``rec`` (odom, ``watch``), ``joints`` and ``imu``."""
    from asoc_ros.nodes.odometry import OdometryNode
    node = OdometryNode(context=context, parameter_overrides=[
        Parameter(name, value=value) for name, value in overrides.items()])
    rec = TopicWatcher(context, {'odom': Odometry, **(watch or {})})
    rig = SimpleNamespace(
        node=node, rec=rec, joints=rec.node.create_publisher(JointState, '/joint_states', 10),
        imu=rec.node.create_publisher(Imu, '/imu/data', 10))
    spinner = Spinner(context, node, rec.node)
    try:
        assert wait_for(lambda: rig.joints.get_subscription_count() > 0
                        and rig.imu.get_subscription_count() > 0, 10.0)
        yield rig
    finally:
        spinner.stop()


def feed(rig, imu, steps, t0=1.0):
    """Publish ``steps`` joint states (wheels still, each after an IMU sample) from ``t0``."""
    for k in range(steps):
        msg = joint_state(t0 + 0.01 * k, np.zeros(8), np.zeros(4))
        imu.header.stamp = msg.header.stamp
        rig.imu.publish(imu)
        wait_for(lambda: False, 0.001)
        rig.joints.publish(msg)
        wait_for(lambda: False, 0.002)


def test_odometry_node_fuses_the_imu_acceleration_when_asked(ros_context):
    """With use_accelerometer, /imu/data's specific force moves the estimate the wheels miss."""
    # The complementary filter: it lets an IMU outweigh clean wheels (the Kalman filter
    # does so only where they slip: test_inertial).
    with odometry_with_imu(ros_context, use_accelerometer=True,
                           accelerometer_filter='complementary') as rig:
        rec = rig.rec
        imu = Imu()
        imu.orientation.w = 1.0
        imu.linear_acceleration.x, imu.linear_acceleration.z = 1.0, 9.81  # 1 m/s^2 ahead
        feed(rig, imu, 51)  # 0.5 s of a skid: the wheels stand, the body accelerates
        assert wait_for(lambda: rec.count['odom'] >= 45, 10.0), rec.count
        odom = rec.last['odom']
        # Wheels alone would say 0; the IMU's 1 m/s^2 gives about 0.4 m/s and 0.1 m.
        speed = odom.twist.twist.linear.x
        assert speed > 0.3 and odom.pose.pose.position.x > 0.05
        # The IMU goes quiet: its last sample ages out (imu_timeout 0.1 s) instead of being
        # integrated for ever, which would reach 0.8 m/s by t = 1.8 s.
        for k in range(51, 81):
            rig.joints.publish(joint_state(1.0 + 0.01 * k, np.zeros(8), np.zeros(4)))
            wait_for(lambda: False, 0.002)
        assert wait_for(lambda: rec.last['odom'].header.stamp.nanosec >= 790_000_000, 10.0)
        assert rec.last['odom'].twist.twist.linear.x < speed


def test_odometry_node_reports_the_kalman_velocitys_covariance(ros_context):
    """The odom's twist covariance: the Kalman IMU velocity's, else the wheels'."""
    from asoc_ros.inertial import InertialConfig
    wheel = InertialConfig().wheel_noise
    with odometry_with_imu(ros_context, use_accelerometer=True) as rig:
        imu = Imu()
        imu.orientation.w, imu.linear_acceleration.z = 1.0, 9.81
        feed(rig, imu, 30)
        assert wait_for(lambda: rig.rec.count['odom'] >= 25, 10.0), rig.rec.count
        cov = np.array(rig.rec.last['odom'].twist.covariance).reshape(6, 6)
        # Not the wheels' slip residual (still wheels: 1e-6), a filter's: it learns from
        # the wheels, and the IMU's bias is unknown at first.
        assert 1e-6 < cov[0, 0] < 1e-2 and 1e-6 < cov[1, 1] < 1e-2
        assert cov[0, 1] == cov[1, 0]
        assert cov[0, 0] != pytest.approx(wheel ** 2, rel=1e-3)  # not the wheels' (below)
    with odometry_with_imu(ros_context) as rig:
        feed(rig, imu, 30)
        assert wait_for(lambda: rig.rec.count['odom'] >= 25, 10.0), rig.rec.count
        cov = np.array(rig.rec.last['odom'].twist.covariance).reshape(6, 6)
        # The wheels' own: their std while they agree, 1.5 cm/s (the slip residual alone
        # said 1 mm/s on flat ground where MuJoCo's velocity was 1-3 cm/s off).
        assert cov[0, 0] == pytest.approx(wheel ** 2) and cov[1, 1] == pytest.approx(wheel ** 2)
        assert cov[0, 1] == 0.0


def test_odometry_node_turns_at_the_gyros_rate_about_the_vertical(ros_context):
    """A tilted IMU turning in place: the heading follows the world-vertical rate."""
    from asoc_ros.geometry import axis_angle_quaternion, quat_to_matrix
    with odometry_with_imu(ros_context) as rig:
        rec = rig.rec
        tilt, rate = math.radians(20.0), 0.5
        q = axis_angle_quaternion((1.0, 0.0, 0.0), tilt)
        gyro = quat_to_matrix(q).T @ np.array([0.0, 0.0, rate])
        imu = Imu()
        imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z = q
        imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = gyro
        imu.linear_acceleration.z = 9.81
        feed(rig, imu, 51)  # 0.5 s of message time
        # Judged on the newest estimate, whichever joint state it answers (best effort: a
        # loaded machine may drop some; the estimate integrates the gap).
        assert wait_for(lambda: rec.last.get('odom') is not None and
                        rec.last['odom'].header.stamp.nanosec >= 400_000_000, 10.0), rec.count
        odom = rec.last['odom']
        elapsed = odom.header.stamp.sec + odom.header.stamp.nanosec * 1e-9 - 1.0
        yaw = yaw_from_quaternion(odom.pose.pose.orientation)
        # rate x elapsed about the vertical; the body z rate alone gives cos(20) = 0.94 of it.
        assert yaw == pytest.approx(rate * elapsed, abs=0.004), (yaw, elapsed)


@pytest.mark.parametrize('wheel_contact', [True, False])
def test_odometry_node_leaves_out_a_wheel_that_drives_nothing(ros_context, wheel_contact):
    """joint_states effort: a wheel spinning in the air (no torque) hardly moves the estimate."""
    # Plain least squares (robust_scale 0), so only the torque shares can leave it out.
    with odometry_with_imu(ros_context, robust_scale=0.0, wheel_contact=wheel_contact) as rig:
        imu = Imu()
        imu.orientation.w, imu.linear_acceleration.z = 1.0, 9.81
        wheels, effort = np.full(8, 5.0), np.ones(8)  # 0.5 m/s ahead, every wheel driving
        wheels[1], effort[1] = 15.0, 0.0  # asoc_1's wheel 2 spins free, off the ground
        for k in range(20):
            msg = joint_state(1.0 + 0.01 * k, wheels, np.zeros(4), effort=effort)
            imu.header.stamp = msg.header.stamp
            rig.imu.publish(imu)
            wait_for(lambda: False, 0.001)
            rig.joints.publish(msg)
            wait_for(lambda: False, 0.002)
        assert wait_for(lambda: rig.rec.count['odom'] >= 15, 10.0), rig.rec.count
        speed = rig.rec.last['odom'].twist.twist.linear.x
        # By the shares: (3 x 0.5 + 0.524) / 4 = 0.506 m/s; half each: (1.5 + 1.0) / 4.
        assert speed == pytest.approx(0.506 if wheel_contact else 0.625, abs=0.002)


def test_terrain_estimator_relays_ground_truth(ros_context):
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    node = TerrainEstimatorNode(context=ros_context,
                                parameter_overrides=[Parameter('source', value='ground_truth')])
    rec = TopicWatcher(ros_context, {'terrain_inclination': Float64MultiArray})
    pub = rec.node.create_publisher(Float64MultiArray, '/ground_truth/terrain_inclination', 10)
    spinner = Spinner(ros_context, node, rec.node)
    try:
        assert wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
        beta, gamma = np.array([0.1, 0.0, -0.1, 0.2]), np.full((4, 2), 0.05)
        pub.publish(inclination_to_msg(beta, gamma))
        assert wait_for(lambda: rec.count['terrain_inclination'] > 0, 5.0)
        got = inclination_from_msg(rec.last['terrain_inclination'], 4)
        np.testing.assert_allclose(got[0], beta)
        np.testing.assert_allclose(got[1], gamma)
    finally:
        spinner.stop()


def test_terrain_estimator_from_axle_forces(ros_context):
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    node = TerrainEstimatorNode(context=ros_context)
    rec = TopicWatcher(ros_context, {'terrain_inclination': Float64MultiArray})
    js = rec.node.create_publisher(JointState, '/joint_states', 10)
    imu = rec.node.create_publisher(Imu, '/imu/data', 10)
    wrenches = [rec.node.create_publisher(WrenchStamped, f'/asoc_{k}/axle_wrench', 10)
                for k in range(1, 5)]
    spinner = Spinner(ros_context, node, rec.node)
    try:
        assert wait_for(lambda: all(p.get_subscription_count() > 0
                                    for p in wrenches + [js, imu]), 10.0)
        gamma = math.radians(12.0)
        normal = 50.0
        # Level body, no traction: the contact force is the normal, tilted by gamma.
        load = np.array([-normal * math.sin(gamma), 0.0, normal * math.cos(gamma)])
        load[2] -= ROBOT.unsprung_mass_per_module * 9.81
        orientation = Imu()
        orientation.orientation.w = 1.0
        for k in range(60):
            t = 1.0 + 0.01 * k
            stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
            imu.publish(orientation)
            for pub in wrenches:
                msg = WrenchStamped()
                msg.header.stamp = stamp
                msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = load.tolist()
                pub.publish(msg)
            wait_for(lambda: False, 0.003)
            js.publish(joint_state(t, np.zeros(8), np.zeros(4)))
            wait_for(lambda: False, 0.003)
        assert wait_for(lambda: rec.count['terrain_inclination'] > 30, 10.0)
        _, est = inclination_from_msg(rec.last['terrain_inclination'], 4)
        np.testing.assert_allclose(est, gamma, atol=math.radians(1.0))
    finally:
        spinner.stop()


def test_joint_states_give_the_odometry_the_casters_and_axles_rates():
    from asoc_ros.nodes.messages import JointStateView
    view = JointStateView(4)
    msg = joint_state(1.0, np.arange(8.0), np.zeros(4))
    msg.velocity = list(np.arange(8.0)) + [0.1, 0.2, 0.3, 0.4, -0.1, -0.2, -0.3, -0.4]
    view.update(msg, 1.0)
    np.testing.assert_array_equal(view.alpha_rate, [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(view.beta_rate, [-0.1, -0.2, -0.3, -0.4])
    # A driver that does not measure a passive joint's rate sends NaN: the wheels are
    # still taken, the rates are not (the odometry then rolls in eq 7's plane).
    msg.velocity[-1] = math.nan
    view.update(msg, 1.01)
    assert view.alpha_rate is None and view.beta_rate is None
    np.testing.assert_array_equal(view.wheel_velocity, np.arange(8.0))


def test_odometry_node_says_once_when_joint_states_lack_the_rates_rolling_needs(ros_context):
    from asoc_ros.nodes.odometry import OdometryNode
    node = OdometryNode(context=ros_context)
    warnings = []
    logger = node.get_logger()
    node.get_logger = lambda: SimpleNamespace(
        warning=lambda text, **kw: warnings.append(text), error=logger.error,
        info=logger.info, debug=logger.debug)
    rec = TopicWatcher(ros_context, {'odom': Odometry})
    pub = rec.node.create_publisher(JointState, '/joint_states', 10)
    spinner = Spinner(ros_context, node, rec.node)
    try:
        assert wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
        for k in range(4):
            msg = joint_state(1.0 + 0.01 * k, np.full(8, 2.0), np.zeros(4))
            msg.velocity = [2.0] * 8 + [math.nan] * 8  # a driver without passive rates
            pub.publish(msg)
        assert wait_for(lambda: rec.count['odom'] >= 4, 10.0), rec.count
        assert math.isfinite(rec.last['odom'].pose.pose.position.x)  # eq 7 carried on
        said = [w for w in warnings if 'alpha and beta joints' in w]
        assert len(said) == 1, warnings
    finally:
        spinner.stop()
