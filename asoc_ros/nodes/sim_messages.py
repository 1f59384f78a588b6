"""
The sim's readings as the messages a real robot's drivers publish.

One function per message, from a :class:`asoc_ros.sim.world.Reading` or the terrain (no
node state).
"""

from __future__ import annotations

from typing import Sequence

from asoc_ros.geometry import quat_to_matrix, yaw_quaternion
from asoc_ros.sim.world import Reading
from asoc_ros.terrain import Terrain
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import Imu, JointState
from visualization_msgs.msg import Marker


def fill_joint_state(msg: JointState, r: Reading, stamp: Time, order: np.ndarray) -> JointState:
    """
    Fill ``msg`` with reading ``r``.

    Its names are already set: wheels in ``order``, alphas, betas, then the suspension
    joints if the names go on that far (a robot with a suspension).
    """
    msg.header.stamp = stamp
    n = len(r.alpha)
    suspension = len(msg.name) > 4 * n
    zeros = [0.0] * ((3 if suspension else 2) * n)
    position = r.wheel_position[order].tolist() + r.alpha.tolist() + r.beta.tolist()
    velocity = r.wheel_velocity[order].tolist() + r.alpha_rate.tolist() + r.beta_rate.tolist()
    if suspension:
        position += r.suspension.tolist()
        velocity += r.suspension_rate.tolist()
    msg.position, msg.velocity = position, velocity
    msg.effort = r.wheel_effort[order].tolist() + zeros
    return msg


def axle_wrenches(r: Reading, stamp: Time, frames: Sequence[str],
                  out: list[WrenchStamped]) -> list[WrenchStamped]:
    """
    Fill one WrenchStamped per module, in its axle frame: the load the axle carries.

    ``out``: the messages of the last step, filled again (a publisher serialises a message
    when it publishes it, so a sim can reuse its messages: building them cost more than
    filling them), or views of them (:func:`asoc_ros.cdr_write.blank`).
    """
    force, torque = r.axle_force.tolist(), r.axle_torque.tolist()
    for w, frame, f, t in zip(out, frames, force, torque):
        w.header.stamp, w.header.frame_id = stamp, frame
        w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = f
        w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = t
    return out


def imu(r: Reading, stamp: Time, frame: str, std: dict, msg: Imu) -> Imu:
    """
    Fill ``msg`` with the IMU, diagonal covariances from the noise std.

    The std are the orientation's, the gyro's and the accelerometer's.  ``msg``: the last
    step's message or view, filled again (as in :func:`axle_wrenches`).
    """
    msg.header.stamp, msg.header.frame_id = stamp, frame
    o = msg.orientation
    o.w, o.x, o.y, o.z = r.imu_orientation.tolist()
    g, a = r.imu_angular_velocity, r.imu_linear_acceleration
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = g.tolist()
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = a.tolist()
    msg.orientation_covariance = _diagonal3(std['orientation'] ** 2)
    msg.angular_velocity_covariance = _diagonal3(std['gyro'] ** 2)
    msg.linear_acceleration_covariance = _diagonal3(std['accel'] ** 2)
    return msg


def _diagonal3(v: float) -> list[float]:
    return [v, 0.0, 0.0, 0.0, v, 0.0, 0.0, 0.0, v]


def ground_truth_template(msg: Odometry) -> Odometry:
    """Set the covariances of a ground-truth ``msg`` (exact: 1e-9 on the diagonals), once."""
    msg.pose.covariance = np.eye(6).ravel() * 1e-9
    msg.twist.covariance = np.eye(6).ravel() * 1e-9
    return msg


def ground_truth_odom(raw: Reading, stamp: Time, frame: str, child_frame: str,
                      msg: Odometry) -> Odometry:
    """
    Fill ``msg`` with the true pose and twist (twist in the body frame, as Odometry has it).

    ``msg``: from :func:`ground_truth_template`, filled again step after step (as in
    :func:`axle_wrenches`).
    """
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, frame, child_frame
    pos, quat = raw.base_position, raw.base_orientation
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = pos.tolist()
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = \
        quat.tolist()
    rot = quat_to_matrix(quat)
    lin, ang = rot.T @ raw.base_linear_velocity, rot.T @ raw.base_angular_velocity
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = lin.tolist()
    tw.angular.x, tw.angular.y, tw.angular.z = ang.tolist()
    return msg


def position_fix(sample, z: float, stamp: Time, frame: str) -> PoseWithCovarianceStamped:
    """Return a fix ``(x, y, yaw, covariance 3x3)`` from the fix source as the message."""
    x, y, yaw, cov = sample
    msg = PoseWithCovarianceStamped()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = x, y, z
    o = msg.pose.pose.orientation
    o.w, o.x, o.y, o.z = yaw_quaternion(yaw)
    diagonal = [cov[0, 0], cov[1, 1], 1e2, 1e2, 1e2, cov[2, 2]]
    msg.pose.covariance = np.diag(diagonal).ravel().tolist()
    return msg


def terrain_marker(terrain: Terrain, frame: str, stamp: Time) -> Marker:
    """Return the terrain as a TRIANGLE_LIST marker (RViz and Foxglove draw the ground)."""
    msg = Marker()
    msg.header.stamp, msg.header.frame_id = stamp, frame
    msg.ns, msg.id = 'terrain', 0
    msg.type, msg.action = Marker.TRIANGLE_LIST, Marker.ADD
    msg.pose.orientation.w = 1.0
    msg.scale.x = msg.scale.y = msg.scale.z = 1.0
    msg.color.r, msg.color.g, msg.color.b, msg.color.a = 0.55, 0.5, 0.4, 1.0
    msg.points = [Point(x=float(x), y=float(y), z=float(z))
                  for x, y, z in terrain.triangles().reshape(-1, 3)]
    return msg
