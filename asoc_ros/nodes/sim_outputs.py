"""The sim node's publishers, and one step's sensors as (publisher, message) pairs."""

from __future__ import annotations

from typing import Optional, Sequence

from asoc_ros.nodes import sim_messages as msgs
from asoc_ros.nodes import views
from asoc_ros.nodes.messages import LATCHED, stamp_to_msg, transform_message
from asoc_ros.robot_description import JointNames
from asoc_ros.sim.noise import SensorNoise
from asoc_ros.sim.world import World
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

#: IMU covariances with the noise off (a zero would mean "unknown" to robot_localization).
QUIET = {'orientation': 1e-6, 'gyro': 1e-6, 'accel': 1e-6}


class SimOutputs:
    """
    The topics a real robot's drivers publish, created on ``node``.

    :param node: The sim node.
    :param wheel_joints: The wheel joint names in command order.
    :param suspension: The robot has suspension joints (they go into /joint_states).
    """

    def __init__(self, node: Node, wheel_joints: Sequence[str], suspension: bool) -> None:
        names = JointNames(len(wheel_joints) // 2)
        self.names = names
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher
        self.joints = pub(JointState, '/joint_states', reliable)
        self.wrench = [pub(WrenchStamped, names.wrench_topic(k), reliable)
                       for k in range(1, len(wheel_joints) // 2 + 1)]
        self.imu = pub(Imu, '/imu/data', reliable)
        self.odom = pub(Odometry, '/ground_truth/odom', reliable)
        self.incl = pub(Float64MultiArray, '/ground_truth/terrain_inclination', reliable)
        self.fix = pub(PoseWithCovarianceStamped, '/position_fix', reliable)
        self.clock = pub(Clock, '/clock', QoSProfile(depth=1))
        self.tf = pub(TFMessage, '/tf', 100)
        self.terrain = pub(Marker, '/terrain_marker', LATCHED)
        # The per-step messages are filled step after step, not built (building cost more
        # than filling): views written as bytes (asoc_ros.cdr_write: a third of rclpy's
        # cost to publish), or rclpy's messages with the views off (the baseline).
        new = views.message
        self._joint_msg = new(JointState)
        self._joint_msg.name = (list(wheel_joints) + names.alpha + names.beta
                                + (names.suspension if suspension else []))
        self._wrench_msgs = [new(WrenchStamped) for _ in self.wrench]
        self._imu_msg = new(Imu)
        self._odom_msg = msgs.ground_truth_template(new(Odometry))
        self._incl_msg = new(Float64MultiArray)
        self._clock_msg = new(Clock)

    @staticmethod
    def _out(pub, msg) -> tuple:
        # What goes into the outbox: the bytes of a view, written now (the view is filled
        # again next step; lockstep may send this step's outbox twice), or the message.
        return pub, views.wire(pub, msg)

    def messages(self, world: World, raw, noise: SensorNoise, fix: Optional[tuple], params,
                 order: np.ndarray, joints_last: bool) -> list:
        """
        Return one step's messages in publishing order.

        ``/clock`` comes first; ``/joint_states`` (the trigger of odometry and controller)
        first after it for the least latency, or last (``joints_last``, lockstep) so every
        other sensor of the step is in before they compute.
        """
        r = noise(raw)
        stamp = stamp_to_msg(r.stamp)
        out, put = [], self._out
        self._clock_msg.clock = stamp
        out.append(put(self.clock, self._clock_msg))
        joints = put(self.joints, msgs.fill_joint_state(self._joint_msg, r, stamp, order))
        if not joints_last:
            out.append(joints)
        msgs.axle_wrenches(r, stamp, self.names.axle, self._wrench_msgs)
        out += map(put, self.wrench, self._wrench_msgs)
        std = noise.std if noise.enabled else QUIET
        out.append(put(self.imu, msgs.imu(r, stamp, params.base_frame, std, self._imu_msg)))
        out.append(put(self.odom, msgs.ground_truth_odom(
            raw, stamp, params.map_frame, params.ground_truth_frame, self._odom_msg)))
        if params.publish_ground_truth_tf and self.tf.get_subscription_count() > 0:
            out.append((self.tf, TFMessage(transforms=[transform_message(
                params.map_frame, params.ground_truth_frame, raw.base_position,
                raw.base_orientation, stamp)])))
        beta, gamma = world.terrain_inclination()
        out.append(put(self.incl, views.inclination(beta, gamma, self._incl_msg)))
        if fix is not None:
            out.append((self.fix, msgs.position_fix(fix, float(raw.base_position[2]), stamp,
                                                    params.map_frame)))
        if joints_last:
            out.append(joints)
        return out
