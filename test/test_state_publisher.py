"""The state publisher on a private Context: /robot_description, /tf_static, /tf (tier 2)."""
import threading

from asoc_ros.nodes.messages import LATCHED
from asoc_ros.robot_description import JointNames, RobotDescription
from asoc_ros.sim.world import World
from asoc_ros.terrain import TerrainConfig
from asoc_ros.tf_buffer import matrix_of
from asoc_ros.urdf import build_urdf
from builtin_interfaces.msg import Time
from conftest import Spinner, wait_for
from geometry_msgs.msg import TransformStamped
import mujoco
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.node


class Listener:
    """Latched /robot_description and /tf_static, every /tf message, from a late joiner."""

    def __init__(self, context):
        import rclpy
        self.node = rclpy.create_node('listener', context=context)
        self.lock = threading.Lock()
        self.description, self.static, self.tf = None, None, []
        self.node.create_subscription(String, '/robot_description', self._description, LATCHED)
        self.node.create_subscription(TFMessage, '/tf_static', self._static, LATCHED)
        self.node.create_subscription(TFMessage, '/tf', self._tf, 100)
        self.pub = self.node.create_publisher(JointState, '/joint_states', 10)

    def _description(self, msg):
        self.description = msg.data

    def _static(self, msg):
        self.static = msg

    def _tf(self, msg):
        with self.lock:
            self.tf.append(msg)

    def tf_count(self):
        with self.lock:
            return len(self.tf)


def matrix(t: TransformStamped) -> np.ndarray:
    r, p = t.transform.rotation, t.transform.translation
    return matrix_of((p.x, p.y, p.z), (r.w, r.x, r.y, r.z))


def compose(transforms, frame, root='base_link'):
    """Compose ``root`` -> ``frame`` by walking the child -> parent edges of ``transforms``."""
    by_child = {t.child_frame_id: t for t in transforms}
    out = np.eye(4)
    while frame != root:
        t = by_child[frame]
        out = matrix(t) @ out
        frame = t.header.frame_id
    return out


def state_of(world: World, stamp: float) -> JointState:
    r = world.read()
    names = JointNames(world.robot.num_modules)
    msg = JointState()
    msg.header.stamp = Time(sec=int(stamp), nanosec=int(round((stamp % 1) * 1e9)))
    msg.name = names.state_joints(True)
    msg.position = [float(v) for v in np.concatenate(
        [r.wheel_position, r.alpha, r.beta, r.suspension])]
    return msg


def test_description_and_tf_place_every_link_where_mujoco_has_it(ros_context):
    from asoc_ros.nodes.state_publisher import StatePublisherNode
    node = StatePublisherNode(context=ros_context,
                              parameter_overrides=[Parameter('publish_frequency', value=0.0)])
    listener = Listener(ros_context)  # joins after the latched messages went out
    spinner = Spinner(ros_context, node, listener.node)
    try:
        robot = RobotDescription()
        assert wait_for(lambda: listener.description is not None
                        and listener.static is not None, 10.0)
        assert listener.description == build_urdf(robot)
        assert listener.static.transforms == []  # the suspension moves every carriage

        world = World(robot, terrain=TerrainConfig(sigma=0.045, seed=3))
        for _ in range(150):
            world.step(np.tile([4.0, 6.0], robot.num_modules))
        mujoco.mj_forward(world.model, world.data)
        assert wait_for(lambda: listener.pub.get_subscription_count() > 0
                        and node.pub_tf.get_subscription_count() > 0, 10.0)
        listener.pub.publish(state_of(world, 12.5))
        assert wait_for(lambda: listener.tf_count() >= 1, 10.0)
        transforms = listener.tf[0].transforms
        assert len(transforms) == 5 * robot.num_modules
        assert {t.header.stamp.sec for t in transforms} == {12}
        chassis = world.data.body('chassis')
        base = np.eye(4)
        base[:3, :3], base[:3, 3] = chassis.xmat.reshape(3, 3), chassis.xpos
        worst = 0.0
        for name in JointNames(robot.num_modules).wheel:
            body = world.data.body(name)
            expected = np.linalg.inv(base) @ np.append(body.xpos, 1.0)
            worst = max(worst, float(np.linalg.norm(compose(transforms, name)[:, 3] - expected)))
        assert worst < 1e-3, f'{worst * 1e3:.3f} mm'
    finally:
        spinner.stop()
        node.destroy_node()
        listener.node.destroy_node()


def test_rigid_robot_has_static_mounts_and_bad_states_are_ignored(ros_context):
    from asoc_ros.nodes.state_publisher import StatePublisherNode
    node = StatePublisherNode(context=ros_context, parameter_overrides=[
        Parameter('robot.suspension_travel', value=0.0), Parameter('frame_prefix', value='r1/'),
        Parameter('publish_frequency', value=10.0)])
    listener = Listener(ros_context)
    spinner = Spinner(ros_context, node, listener.node)
    try:
        assert wait_for(lambda: listener.static is not None, 10.0)
        assert sorted(t.child_frame_id for t in listener.static.transforms) == [
            f'r1/asoc_{n}_carriage' for n in range(1, 5)]
        assert {t.header.frame_id for t in listener.static.transforms} == {'r1/base_link'}
        assert wait_for(lambda: listener.pub.get_subscription_count() > 0
                        and node.pub_tf.get_subscription_count() > 0, 10.0)
        names = JointNames(4).joint_states

        def send(t, value=0.1):
            msg = JointState(name=names, position=[value] * len(names))
            msg.header.stamp = Time(sec=int(t), nanosec=int(round((t % 1) * 1e9)))
            listener.pub.publish(msg)
        send(1.0, float('nan'))  # logged and dropped; the node keeps going
        send(1.0)
        assert wait_for(lambda: listener.tf_count() == 1, 10.0)
        for k in range(1, 20):  # 19 more within 0.095 s of stamps: throttled at 10 Hz
            send(1.0 + 0.005 * k)
        send(1.2)
        # One publisher, one subscriber, reliable: /tf arrives in the order it was sent, so
        # once the 1.2 s one is here every throttled one would have been too.
        assert wait_for(lambda: listener.tf_count() >= 2
                        and listener.tf[-1].transforms[0].header.stamp.nanosec == 200_000_000,
                        10.0)
        assert listener.tf_count() == 2
        assert all(t.child_frame_id.startswith('r1/') for t in listener.tf[1].transforms)
    finally:
        spinner.stop()
        node.destroy_node()
        listener.node.destroy_node()


def test_tf_is_composed_only_while_someone_subscribes(ros_context):
    from asoc_ros.nodes.state_publisher import StatePublisherNode
    node = StatePublisherNode(context=ros_context,
                              parameter_overrides=[Parameter('publish_frequency', value=0.0)])
    sent = []
    publish = node.pub_tf.publish
    node.pub_tf.publish = lambda msg: (sent.append(msg), publish(msg))
    on_joints = next(s.callback for s in node.subscriptions if s.topic_name == '/joint_states')
    names = JointNames(4).joint_states
    msg = JointState(name=names, position=[0.1] * len(names))
    try:
        on_joints(msg)  # nobody subscribes /tf: nothing is composed
        assert sent == []
        listener = Listener(ros_context)
        assert wait_for(lambda: node.pub_tf.get_subscription_count() > 0, 10.0)
        on_joints(msg)
        assert len(sent) == 1 and len(sent[0].transforms) == len(names)
        listener.node.destroy_node()
        assert wait_for(lambda: node.pub_tf.get_subscription_count() == 0, 10.0)
        on_joints(msg)
        assert len(sent) == 1
    finally:
        node.destroy_node()
