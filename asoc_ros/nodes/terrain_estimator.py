"""
``ros2 run asoc_ros terrain_estimator``: terrain angles for eq 9.

``source: force`` (default) estimates gamma from the axle force/torque sensors, the drive
torques and the IMU (see :mod:`asoc_ros.terrain_estimation`), with beta from the axle
roll encoders; ``source: ground_truth`` relays ``/ground_truth/terrain_inclination`` (the
paper's "perfect knowledge").  Publishes ``terrain_inclination``
(std_msgs/Float64MultiArray, layout ``beta`` then ``gamma``).
"""

from __future__ import annotations

from typing import Optional

from asoc_ros.node_parameters import TerrainEstimatorParameters, TerrainSource
from asoc_ros.nodes import views
from asoc_ros.nodes.journal import InputJournal
from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import (
    checked, inclination_from_msg, JointStateView, throttled, time_of
)
from asoc_ros.nodes.pairing import PairedTrigger
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.robot_description import JointNames
from asoc_ros.safety import unit_quaternion
from asoc_ros.terrain_estimation import TerrainEstimator
from geometry_msgs.msg import WrenchStamped
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray


class TerrainEstimatorNode(Node):
    """The terrain estimator.  Keyword arguments go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('terrain_estimator', **kwargs)
        self.robot = declare_robot(self)
        n = self.robot.num_modules
        params = declare_parameters(self, TerrainEstimatorParameters)
        self.source = params.source
        self.estimator = TerrainEstimator(self.robot, params.estimator)
        self.joints = JointStateView(n)
        self._wrench: list[Optional[tuple[np.ndarray, float]]] = [None] * n
        self._orientation = np.array([1.0, 0.0, 0.0, 0.0])
        self._last_stamp: Optional[float] = None
        any_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.pub = self.create_publisher(Float64MultiArray, 'terrain_inclination', 10)
        self._out = views.message(Float64MultiArray)  # filled, not built, step after step
        self.journal = InputJournal(self, params.publish_input_journal)
        # Each joint state with the wrenches and IMU sample of its stamp, as the headless
        # trial: at real time they come after it (asoc_ros/nodes/pairing.py).
        self.pairing = PairedTrigger([f'wrench_{k}' for k in range(n)] + ['imu'],
                                     self._estimate, self.journal)
        sub = self.journal.subscribe
        if self.source is TerrainSource.GROUND_TRUTH:
            sub(Float64MultiArray, '/ground_truth/terrain_inclination', self._relay, any_qos,
                trigger=True)
        else:
            for k in range(n):
                sub(WrenchStamped, JointNames(n).wrench_topic(k + 1),
                    lambda m, k=k: self._on_wrench(k, m), any_qos)
            sub(Imu, '/imu/data', self._on_imu, any_qos)
            sub(JointState, '/joint_states', self._on_joints, any_qos, trigger=True)
        self.get_logger().info(f'terrain source: {self.source.value}')

    def _relay(self, msg: Float64MultiArray) -> None:
        try:
            beta, gamma = inclination_from_msg(msg, self.robot.num_modules)
        except ValueError as exc:
            throttled(self, 'error', f'ignored ground truth: {exc}', 5.0)
            return
        # Built again, not passed on: what came in is a view (asoc_ros/nodes/views.py).
        views.publish(self.pub, views.inclination(beta, gamma, self._out))

    def _on_wrench(self, k: int, msg: WrenchStamped) -> None:
        f = msg.wrench.force
        force = np.array([f.x, f.y, f.z])
        stamp = time_of(msg.header.stamp)
        if np.all(np.isfinite(force)):
            self._wrench[k] = (force, stamp)
        self.pairing.arrived(f'wrench_{k}', stamp)

    def _on_imu(self, msg: Imu) -> None:
        q = msg.orientation
        quat = checked(self, 'imu orientation', unit_quaternion, q.w, q.x, q.y, q.z)
        if quat is not None:
            self._orientation = quat
        self.pairing.arrived('imu', time_of(msg.header.stamp))

    def _on_joints(self, msg: JointState) -> None:
        self.pairing.trigger(msg, time_of(msg.header.stamp))

    def _estimate(self, msg: JointState, stamp: float) -> None:
        if not checked(self, 'joint_states', self.joints.update, msg, stamp):
            return
        dt = 0.01 if self._last_stamp is None else stamp - self._last_stamp
        self._last_stamp = stamp
        if dt <= 0.0:
            return
        timeout = self.params.wrench_timeout
        fresh = [w is not None and abs(stamp - w[1]) <= timeout for w in self._wrench]
        if not all(fresh):
            throttled(self, 'warning',
                      'axle wrenches missing or stale: terrain estimate held', 5.0)
            gamma = self.estimator.gamma
        else:
            force = np.stack([w[0] for w in self._wrench])
            j = self.joints
            try:
                gamma = self.estimator.update(force, j.wheel_effort, j.alpha, j.beta,
                                              self._orientation, min(dt, 0.1))
            except ValueError as exc:
                throttled(self, 'error', f'estimate failed: {exc}', 5.0)
                return
        views.publish(self.pub, views.inclination(self.joints.beta, gamma, self._out))


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros terrain_estimator``."""
    return run_node(TerrainEstimatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
