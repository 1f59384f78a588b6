"""
``ros2 run asoc_ros state_publisher``: robot_state_publisher's role where it is absent.

* publishes ``/robot_description`` (std_msgs/String, reliable, transient local: a viewer
  that starts later still gets it), the URDF :mod:`asoc_ros.urdf` builds from the
  ``robot.*`` parameters;
* publishes the fixed joints once on ``/tf_static`` (transient local) and, for every
  ``/joint_states`` (at most ``publish_frequency`` per second), the moving joints on
  ``/tf``, stamped with the joint state's stamp -- while anyone subscribes ``/tf``: the
  transforms are nobody's input here, and composing a message nobody takes cost every
  step of the graph (doc/sim.md).

The same topics, QoS and frame names as ``robot_state_publisher`` fed this URDF, so the
launch file can use the real one on a full Jazzy install and nothing downstream notices.
"""

from __future__ import annotations

from typing import Optional

from asoc_ros.node_parameters import StatePublisherParameters
from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import checked, LATCHED, throttled, time_of, transform_message
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.nodes.views import subscribe
from asoc_ros.tf_tree import fixed_transforms, moving_transforms, parse_joints
from asoc_ros.urdf import build_urdf
from geometry_msgs.msg import TransformStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage


class StatePublisherNode(Node):
    """The robot state publisher.  Keyword arguments go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('state_publisher', **kwargs)
        self.robot = declare_robot(self)
        declare_parameters(self, StatePublisherParameters)
        self.urdf = build_urdf(self.robot)
        self.joints = parse_joints(self.urdf)
        self._last_stamp: Optional[float] = None
        # One TransformStamped per moving joint, filled anew for every /tf message: building
        # 16 of them cost 0.76 of the 0.94 ms a joint state took (rclpy serialises at
        # publish, so reusing them is safe).
        self._moving: dict[str, TransformStamped] = {}
        self.pub_description = self.create_publisher(String, '/robot_description', LATCHED)
        self.pub_static = self.create_publisher(TFMessage, '/tf_static', LATCHED)
        self.pub_tf = self.create_publisher(TFMessage, '/tf', 100)
        self.pub_description.publish(String(data=self.urdf))
        stamp = self.get_clock().now().to_msg()
        static = [self._message(joint, xyz, q, stamp)
                  for joint, xyz, q in fixed_transforms(self.joints)]
        self.pub_static.publish(TFMessage(transforms=static))
        subscribe(self, JointState, '/joint_states', self._on_joints,
                  QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        moving = sum(j.kind != 'fixed' for j in self.joints)
        self.get_logger().info(f'robot_description: {len(self.joints)} joints ({moving} on /tf, '
                               f'{len(static)} on /tf_static)')

    def _message(self, joint, xyz, q, stamp) -> TransformStamped:
        prefix = self.params.frame_prefix
        return transform_message(prefix + joint.parent, prefix + joint.child, xyz, q, stamp)

    def _on_joints(self, msg: JointState) -> None:
        if len(msg.position) != len(msg.name):
            throttled(self, 'error', 'ignored joint_states: position and name lengths differ', 5.0)
            return
        if self.pub_tf.get_subscription_count() == 0:
            return  # nobody listens: a volatile topic, so nobody misses anything
        stamp = time_of(msg.header.stamp)
        frequency = self.params.publish_frequency
        if (frequency > 0 and self._last_stamp is not None
                and 0.0 <= stamp - self._last_stamp < 1.0 / frequency):
            return  # throttled; a stamp that went back (a replay, a reset) publishes at once
        transforms = checked(self, 'joint_states', moving_transforms, self.joints,
                             dict(zip(msg.name, msg.position)))
        if transforms is None:
            return
        self._last_stamp = stamp
        self.pub_tf.publish(TFMessage(transforms=[
            self._filled(joint, xyz, q, msg.header.stamp) for joint, xyz, q in transforms]))

    def _filled(self, joint, xyz, q, stamp) -> TransformStamped:
        out = self._moving.get(joint.name)
        if out is None:
            out = self._moving[joint.name] = self._message(joint, xyz, q, stamp)
            return out
        out.header.stamp = stamp
        t, r = out.transform.translation, out.transform.rotation
        t.x, t.y, t.z = float(xyz[0]), float(xyz[1]), float(xyz[2])
        r.w, r.x, r.y, r.z = float(q[0]), float(q[1]), float(q[2]), float(q[3])
        return out


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros state_publisher``."""
    return run_node(StatePublisherNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
