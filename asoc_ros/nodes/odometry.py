"""
``ros2 run asoc_ros odometry``: dead reckoning fused with absolute position fixes.

Subscribes ``/joint_states`` (wheel speeds, alpha, beta), ``terrain_inclination``
(optional: terrain-compensated kinematics), ``/imu/data`` (optional: its rates and
attitude turn the heading at the yaw's own rate) and ``/position_fix``; publishes ``odom``
(nav_msgs/Odometry: the fused pose in ``map_frame``, the twist in ``base_link``, both with
their covariances), the least-squares slip residual on ``/diagnostics`` and, with
``publish_tf``, REP-105's two transforms on ``/tf``: ``odom -> base_link`` (dead
reckoning: continuous, never jumps) and ``map -> odom`` (what the fixes corrected), so
``map -> base_link`` is the fused estimate on ``odom``.  Both poses carry the IMU's roll
and pitch and the start's height (:mod:`asoc_ros.tilt`), so ``map -> odom`` is planar.
"""

from __future__ import annotations

import math
from typing import Optional

from asoc_ros.control import ControllerConfig
from asoc_ros.geometry import yaw_quaternion
from asoc_ros.node_parameters import OdometryParameters
from asoc_ros.nodes import views
from asoc_ros.nodes.journal import InputJournal
from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import (
    checked, inclination_from_msg, JointStateView, throttled, time_of, transform_message,
    yaw_from_quaternion
)
from asoc_ros.nodes.pairing import PairedTrigger
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.odometry import OdometryEstimator
from asoc_ros.tilt import pose_quaternion
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage


#: Where the (x, y, yaw) covariance goes in a 6 x 6 pose covariance, row-major.
_XY_YAW = np.array([6 * i + j for i in (0, 1, 5) for j in (0, 1, 5)])


class OdometryNode(Node):
    """The odometry.  Keyword arguments go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('odometry', **kwargs)
        self.robot = declare_robot(self)
        params = declare_parameters(self, OdometryParameters)
        self.diag_period = 1.0 / params.diagnostics_rate
        start = (params.initial_x, params.initial_y, params.initial_yaw)
        self.estimator = OdometryEstimator(self.robot, params.estimator, pose=start,
                                           z=params.initial_z)
        self.joints = JointStateView(self.robot.num_modules)
        self._last_stamp: Optional[float] = None
        self._terrain = None
        self._gyro: Optional[tuple] = None  # (rates (3,), stamp) of the last /imu/data
        self._tilt_variance = 1e3  # roll's and pitch's, from /imu/data (unknown without)
        self._imu: Optional[tuple] = None  # (force, attitude, stamp, tilt variance) of the last
        self._imu_stale = False
        self._rates_missing = False  # said once: joint_states without alpha's/beta's rates
        self._pending_fix: Optional[tuple] = None  # a fix stamped after the last joint state
        self._last_diag = -1e9
        self._slip_max = 0.0
        any_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.journal = InputJournal(self, params.publish_input_journal)
        # Each joint state with the IMU sample of its stamp, as the headless trial.
        self.pairing = PairedTrigger(('imu',), self._integrate, self.journal)
        sub = self.journal.subscribe
        sub(Float64MultiArray, 'terrain_inclination', self._on_terrain, any_qos)
        sub(Imu, '/imu/data', self._on_imu, any_qos)
        if params.use_position_fix:
            sub(PoseWithCovarianceStamped, '/position_fix', self._on_fix, any_qos)
        sub(JointState, '/joint_states', self._on_joints, any_qos, trigger=True)
        self.pub_odom = self.create_publisher(Odometry, 'odom', 10)
        self._odom = views.message(Odometry)
        self._pose_covariance = np.diag([0.0, 0.0, 1e3, 1e3, 1e3, 0.0]).ravel()
        self._twist_covariance = np.diag([0.0, 0.0, 1e3, 1e3, 1e3, 0.0]).ravel()
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.pub_tf = self.create_publisher(TFMessage, '/tf', 100) if params.publish_tf else None

    def _on_terrain(self, msg) -> None:
        angles = checked(self, 'terrain_inclination', inclination_from_msg, msg,
                         self.robot.num_modules, ControllerConfig.max_tilt)
        if angles is None:
            return
        beta, gamma = angles
        # Aged in sensor time (joint_states stamps), so replay repeats the decision.
        self._terrain = (gamma, self._last_stamp)

    def _on_imu(self, msg: Imu) -> None:
        stamp = time_of(msg.header.stamp)
        w = msg.angular_velocity
        rates = np.array([w.x, w.y, w.z])
        if np.isfinite(rates).all():
            self._gyro = (rates, stamp)
        a, o = msg.linear_acceleration, msg.orientation
        force = np.array([a.x, a.y, a.z])
        attitude = np.array([o.w, o.x, o.y, o.z])
        # Kept only when usable; a bad sample leaves the previous one, which ages out.
        if np.isfinite(force).all() and np.isfinite(attitude).all() \
                and abs(np.linalg.norm(attitude) - 1.0) < 1e-3:
            variance = max(msg.orientation_covariance[0], msg.orientation_covariance[4])
            # 0 is an unknown covariance (then a degree's), -1 no orientation at all.
            self._imu = (force, attitude, stamp, math.radians(1.0) ** 2 if variance == 0.0
                         else float(variance) if variance > 0.0 else 1e3)
        self.pairing.arrived('imu', stamp)

    def _imu_at(self, stamp: float) -> tuple:
        # The IMU sample only while it is recent in sensor time: a dead IMU must not be
        # integrated for ever (wheels alone then, said once).
        timeout = self.params.imu_timeout
        rates = force = attitude = None
        if self._gyro is not None and abs(stamp - self._gyro[1]) <= timeout:
            rates = self._gyro[0]
        if self._imu is not None and abs(stamp - self._imu[2]) <= timeout:
            force, attitude = self._imu[0], self._imu[1]
        stale = (self._gyro or self._imu) is not None and rates is None
        if stale and not self._imu_stale:
            self.get_logger().warning(f'/imu/data older than imu_timeout = {timeout} s: '
                                      'dead reckoning on the wheels alone until it returns')
        self._imu_stale = stale
        return rates, force, attitude

    def _on_fix(self, msg: PoseWithCovarianceStamped) -> None:
        stamp = time_of(msg.header.stamp)
        if self._last_stamp is not None and stamp > self._last_stamp:
            # Taken after the dead reckoning reaches its time (the next joint state), so
            # the correction lands on the pose of the instant the fix was measured.
            self._pending_fix = (msg, stamp)
            return
        self._correct(msg)

    def _correct(self, msg: PoseWithCovarianceStamped) -> None:
        pose = msg.pose.pose
        cov = np.asarray(msg.pose.covariance).reshape(6, 6)[np.ix_([0, 1, 5], [0, 1, 5])]
        try:
            self.estimator.correct(pose.position.x, pose.position.y,
                                   yaw_from_quaternion(pose.orientation), cov)
        except ValueError as exc:
            throttled(self, 'error', f'ignored position fix: {exc}', 5.0)

    def _take_pending_fix(self, stamp: float) -> None:
        if self._pending_fix is not None and self._pending_fix[1] <= stamp:
            msg, self._pending_fix = self._pending_fix[0], None
            self._correct(msg)

    def _on_joints(self, msg: JointState) -> None:
        self.pairing.trigger(msg, time_of(msg.header.stamp))

    def _integrate(self, msg: JointState, stamp: float) -> None:
        if not checked(self, 'joint_states', self.joints.update, msg, stamp):
            return
        if self._last_stamp is not None and stamp == self._last_stamp:
            return  # the same joint state again (a lockstep sim repeats the first)
        if self._last_stamp is None or stamp < self._last_stamp:
            # First message, or a reset / replayed clock: nothing to integrate yet, but the
            # pose is known (the initial one), so say it: a follower can start on it.
            self._last_stamp = stamp
            self._pending_fix = None
            self._publish(msg.header.stamp)
            return
        dt = stamp - self._last_stamp
        self._last_stamp = stamp
        if dt > 1.0:
            throttled(self, 'warning', f'{dt:.2f} s gap in joint_states: not integrating it', 5.0)
            return
        gamma = None
        if self._terrain is not None and self._terrain[1] is not None and \
                abs(stamp - self._terrain[1]) <= self.params.terrain_timeout:
            gamma = self._terrain[0]
        j = self.joints
        missing = j.alpha_rate is None and self.estimator.config.rolling
        if missing and not self._rates_missing:
            self.get_logger().warning('joint_states has no finite velocity for the alpha and '
                                      'beta joints: the wheels roll in the plane of eq 7 '
                                      'until it has (rolling needs them)')
        self._rates_missing = missing
        try:
            rates, force, attitude = self._imu_at(stamp)
            solution = self.estimator.predict(
                j.wheel_velocity, j.alpha, dt, j.beta, gamma, rates,
                specific_force=force, attitude=attitude, alpha_rate=j.alpha_rate,
                beta_rate=j.beta_rate, wheel_effort=j.wheel_effort)
        except ValueError as exc:
            throttled(self, 'error', f'odometry update failed: {exc}', 5.0)
            return
        # The pose's roll and pitch are this IMU sample's; without one, held and unknown.
        self._tilt_variance = self._imu[3] if attitude is not None else 1e3
        self._take_pending_fix(stamp)
        self._slip_max = max(self._slip_max, solution.slip)
        self._publish(msg.header.stamp)
        if stamp - self._last_diag >= self.diag_period:
            self._last_diag = stamp
            self._publish_diagnostics(msg.header.stamp, solution.slip)

    def _publish(self, stamp) -> None:
        est = self.estimator
        msg = self._odom  # refilled each time: publish() serialises it before it returns
        msg.header.stamp = stamp
        msg.header.frame_id = self.params.map_frame
        msg.child_frame_id = self.params.base_frame
        x, y, yaw = est.pose.tolist()
        h = est.tilt  # z, roll and pitch: the same under map and odom (asoc_ros.tilt)
        position = msg.pose.pose.position
        position.x, position.y, position.z = x, y, h.z
        o = msg.pose.pose.orientation
        o.w, o.x, o.y, o.z = pose_quaternion(yaw, h.roll, h.pitch)
        cov = self._pose_covariance
        cov[_XY_YAW] = est.covariance.ravel()
        cov[21] = cov[28] = self._tilt_variance  # z stays unknown (1e3): held at the start's
        msg.pose.covariance = cov
        vx, vy, omega = est.twist.tolist()
        msg.twist.twist.linear.x, msg.twist.twist.linear.y = vx, vy
        msg.twist.twist.angular.z = omega
        slip = max(est.slip, 1e-3)
        twist_cov = self._twist_covariance
        velocity = est.velocity_covariance()  # the wheels', or the Kalman IMU velocity's
        twist_cov[0], twist_cov[1] = velocity[0]
        twist_cov[6], twist_cov[7] = velocity[1]
        twist_cov[35] = (slip / self.robot.body_radius) ** 2
        msg.twist.covariance = twist_cov
        views.publish(self.pub_odom, msg)
        if self.pub_tf is not None and self.pub_tf.get_subscription_count() > 0:
            p = self.params  # (nobody subscribed: a volatile topic, nobody misses it)
            self.pub_tf.publish(TFMessage(transforms=[
                _planar(p.map_frame, p.odom_frame, est.map_from_odom(), stamp),
                transform_message(p.odom_frame, p.base_frame,
                                  (*est.dead_reckoning[:2].tolist(), h.z), pose_quaternion(
                                      float(est.dead_reckoning[2]), h.roll, h.pitch),
                                  stamp)]))

    def _publish_diagnostics(self, stamp, slip: float) -> None:
        status = DiagnosticStatus()
        status.name = 'asoc_ros: odometry'
        status.hardware_id = 'asoc_robot'
        status.level = DiagnosticStatus.OK if slip < 0.05 else DiagnosticStatus.WARN
        status.message = 'wheels agree with one rigid body' if slip < 0.05 else 'wheel slip'
        status.values = [KeyValue(key='slip_residual_rms_mps', value=f'{slip:.5f}'),
                         KeyValue(key='slip_residual_max_mps', value=f'{self._slip_max:.5f}'),
                         KeyValue(key='pose_std_xy_m',
                                  value=f'{np.sqrt(self.estimator.covariance[0, 0]):.4f}')]
        inertial = self.estimator.inertial
        if inertial is not None:  # what the fixes taught it about the accelerometer
            status.values += [KeyValue(key=f'accel_bias_{axis}_mps2', value=f'{b:.4f}')
                              for axis, b in zip('xy', inertial.bias.tolist())]
        self._slip_max = 0.0
        array = DiagnosticArray()
        array.header.stamp = stamp
        array.status = [status]
        self.pub_diag.publish(array)


def _planar(parent: str, child: str, pose, stamp):
    x, y, yaw = (float(v) for v in pose)
    return transform_message(parent, child, (x, y, 0.0), yaw_quaternion(yaw), stamp)


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros odometry``."""
    return run_node(OdometryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
