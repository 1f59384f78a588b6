"""The controller node in-process on a private Context (tier 2)."""
import math
import threading

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.nodes.messages import inclination_to_msg
from asoc_ros.robot_description import JointNames, load_robot_description
from conftest import Spinner, wait_for
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.node

ROBOT = load_robot_description()
ALPHA = np.array([0.2, -0.5, 1.0, 2.5])
BETA = np.array([0.05, -0.1, 0.0, 0.08])


class Rig:
    """Publishes joint states like a robot, sends commands, records wheel setpoints."""

    def __init__(self, context, stamped=False):
        import rclpy
        self.node = rclpy.create_node('rig', context=context)
        self.lock = threading.Lock()
        self.wheels = None
        self.count = 0
        self.publish_joints = True
        self.pub_js = self.node.create_publisher(JointState, '/joint_states', 10)
        # One node cannot publish two types on one topic: pick the one under test.
        self.pub_cmd = self.node.create_publisher(TwistStamped if stamped else Twist,
                                                  'cmd_vel', 10)
        self.pub_inertial = self.node.create_publisher(Twist, 'cmd_vel_inertial', 10)
        self.pub_odom = self.node.create_publisher(Odometry, 'odom', 10)
        self.pub_terrain = self.node.create_publisher(Float64MultiArray, 'terrain_inclination', 10)
        self.node.create_subscription(Float64MultiArray, '/wheel_velocity_controller/commands',
                                      self._on_wheels, 10)
        self.node.create_timer(0.02, self._joints)

    def matched(self):
        """Discovery is per endpoint pair: wait until every publisher has its reader."""
        return all(p.get_subscription_count() > 0 for p in
                   (self.pub_js, self.pub_cmd, self.pub_inertial, self.pub_odom,
                    self.pub_terrain))

    def _joints(self):
        if not self.publish_joints:
            return
        msg = JointState()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.name = JointNames(4).joint_states
        msg.position = [0.0] * 8 + ALPHA.tolist() + BETA.tolist()
        msg.velocity = [0.0] * 16
        msg.effort = [0.0] * 16
        self.pub_js.publish(msg)

    def _on_wheels(self, msg):
        with self.lock:
            self.wheels = np.array(msg.data)
            self.count += 1

    def twist(self, vx, vy, wz, publisher=None):
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
        (publisher or self.pub_cmd).publish(msg)

    def hold(self, seconds, vx, vy, wz, publisher=None):
        """Keep commanding for a while (faster than cmd_vel_timeout)."""
        end = self.node.get_clock().now().nanoseconds * 1e-9 + seconds
        while self.node.get_clock().now().nanoseconds * 1e-9 < end:
            self.twist(vx, vy, wz, publisher)
            wait_for(lambda: False, 0.02)


@pytest.fixture
def rig(ros_context):
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.main import drop_qos_event_handlers
    from rclpy.event_handler import EventHandler
    controller = ControllerNode(context=ros_context)
    # As run_node and bringup run it: without rclpy's QoS-event waitables (each publisher
    # and subscription had some), and it must work and be destroyed cleanly without them.
    entities = len([*controller.publishers, *controller.subscriptions])
    assert drop_qos_event_handlers(controller) >= entities
    assert not any(isinstance(w, EventHandler) for w in controller.waitables)
    rig = Rig(ros_context)
    spinner = Spinner(ros_context, controller, rig.node)
    assert wait_for(lambda: rig.count > 5 and rig.matched(), 10.0)
    yield controller, rig
    spinner.stop()


def expected(twist, gamma=None):
    return AsocKinematics(ROBOT).wheel_speeds(twist, ALPHA, BETA, gamma).reshape(-1)


def test_publishes_eq9_wheel_speeds_for_a_body_twist(rig):
    controller, r = rig
    r.hold(0.5, 0.3, -0.2, 0.1)  # within the acceleration limits after 0.1 s
    np.testing.assert_allclose(r.wheels, expected([0.3, -0.2, 0.1]), atol=1e-9)
    # With terrain data, gamma enters (eq 9).
    gamma = np.full((4, 2), 0.2)
    r.pub_terrain.publish(inclination_to_msg(BETA, gamma))
    r.hold(0.3, 0.3, -0.2, 0.1)
    np.testing.assert_allclose(r.wheels, expected([0.3, -0.2, 0.1], gamma), atol=1e-9)


def test_trigger_cmd_vel_answers_each_command_and_zeros_once_it_expires(ros_context):
    """The lockstep chain's controller: commands on cmd_vel; joint states alone stop."""
    from asoc_ros.nodes.controller import ControllerNode
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('trigger', value='cmd_vel'), Parameter('cmd_vel_timeout', value=0.3)])
    r = Rig(ros_context)
    spinner = Spinner(ros_context, controller, r.node)
    try:
        # No command yet: after cmd_vel_timeout of joint states, zeros (never nothing).
        assert wait_for(lambda: r.count > 0 and r.matched(), 10.0)
        assert np.all(r.wheels == 0.0)
        r.hold(0.5, 0.3, -0.2, 0.1)
        np.testing.assert_allclose(r.wheels, expected([0.3, -0.2, 0.1]), atol=1e-9)
        # A rejected command stops the wheels at once, not cmd_vel_timeout (0.3 s) later.
        r.twist(math.nan, 0.0, 0.0)
        assert wait_for(lambda: controller.rejected == 1 and np.all(r.wheels == 0.0), 0.25)
        r.hold(0.3, 0.3, -0.2, 0.1)
        assert np.any(r.wheels != 0.0)
        # The command stops: the joint states bring the zeros after cmd_vel_timeout.
        assert wait_for(lambda: np.all(r.wheels == 0.0), 3.0)
    finally:
        spinner.stop()


def test_inertial_commands_turn_with_the_odometry_yaw(rig):
    controller, r = rig
    odom = Odometry()
    odom.pose.pose.orientation.z = math.sin(math.pi / 4)
    odom.pose.pose.orientation.w = math.cos(math.pi / 4)  # yaw 90 degrees
    end = r.node.get_clock().now().nanoseconds * 1e-9 + 0.6
    while r.node.get_clock().now().nanoseconds * 1e-9 < end:
        odom.header.stamp = r.node.get_clock().now().to_msg()  # unstamped odom is refused
        r.pub_odom.publish(odom)
        r.twist(0.3, 0.0, 0.0, r.pub_inertial)  # +x in the world is -y in the body
        wait_for(lambda: False, 0.02)
    np.testing.assert_allclose(r.wheels, expected([0.0, -0.3, 0.0]), atol=1e-6)


def test_nan_huge_and_stale_commands_stop_the_wheels(rig):
    controller, r = rig
    r.hold(0.3, 0.3, 0.0, 0.0)
    assert np.any(r.wheels != 0.0)
    for bad in ((math.nan, 0.0, 0.0), (1e6, 0.0, 0.0), (0.0, math.inf, 0.0)):
        r.twist(*bad)
        assert wait_for(lambda: controller.rejected > 0 and np.all(r.wheels == 0.0), 5.0)
        r.hold(0.3, 0.3, 0.0, 0.0)  # and it recovers
        assert np.any(r.wheels != 0.0)
    assert controller.rejected >= 3
    # Stale: stop sending; after cmd_vel_timeout (0.5 s) the wheels go to zero.
    assert wait_for(lambda: np.all(r.wheels == 0.0), 3.0)


def test_stale_joint_states_stop_the_wheels(rig):
    controller, r = rig
    r.hold(0.3, 0.3, 0.0, 0.0)
    assert np.any(r.wheels != 0.0)
    r.publish_joints = False
    stop = threading.Event()

    def keep_commanding():
        while not stop.is_set():
            r.twist(0.3, 0.0, 0.0)
            stop.wait(0.02)
    worker = threading.Thread(target=keep_commanding)
    worker.start()
    try:
        assert wait_for(lambda: np.all(r.wheels == 0.0), 3.0)
    finally:
        stop.set()
        worker.join()


def test_stamped_twist_and_parameter_ranges(ros_context):
    from asoc_ros.nodes.controller import ControllerNode
    from rclpy.exceptions import InvalidParameterValueException
    with pytest.raises(InvalidParameterValueException):
        ControllerNode(context=ros_context,
                       parameter_overrides=[Parameter('cmd_vel_timeout', value=-1.0)])
    controller = ControllerNode(context=ros_context,
                                parameter_overrides=[Parameter('use_stamped_vel', value=True)])
    r = Rig(ros_context, stamped=True)
    spinner = Spinner(ros_context, controller, r.node)
    try:
        assert wait_for(r.matched, 10.0)
        end = r.node.get_clock().now().nanoseconds * 1e-9 + 0.5
        while r.node.get_clock().now().nanoseconds * 1e-9 < end:
            msg = TwistStamped()
            msg.twist.linear.y = 0.2
            r.pub_cmd.publish(msg)
            wait_for(lambda: False, 0.02)
        np.testing.assert_allclose(r.wheels, expected([0.0, 0.2, 0.0]), atol=1e-9)
        # terrain_compensation off at runtime: terrain angles stop entering (flat eq 8).
        result = controller.set_parameters([Parameter('terrain_compensation', value=False)])
        assert result[0].successful
        end = r.node.get_clock().now().nanoseconds * 1e-9 + 0.5
        while r.node.get_clock().now().nanoseconds * 1e-9 < end:
            msg = TwistStamped()
            msg.twist.linear.y = 0.2
            r.pub_cmd.publish(msg)
            r.pub_terrain.publish(inclination_to_msg(BETA, np.full((4, 2), 0.3)))
            wait_for(lambda: False, 0.02)
        flat = AsocKinematics(ROBOT).wheel_speeds([0.0, 0.2, 0.0], ALPHA).reshape(-1)
        np.testing.assert_allclose(r.wheels, flat, atol=1e-9)
        assert not np.allclose(flat, expected([0.0, 0.2, 0.0], np.full((4, 2), 0.3)))
    finally:
        spinner.stop()


def test_config_yaml_holds_the_declared_defaults(ros_context):
    """config/controller.yaml and the node's declared defaults must not drift apart."""
    from asoc_ros.nodes.controller import ControllerNode
    from conftest import REPO
    import yaml

    def flatten(prefix, tree):
        for key, value in tree.items():
            name = f'{prefix}{key}'
            if isinstance(value, dict):
                yield from flatten(name + '.', value)
            else:
                yield name, value

    document = yaml.safe_load((REPO / 'config' / 'controller.yaml').read_text())
    values = dict(flatten('', document['controller']['ros__parameters']))
    node = ControllerNode(context=ros_context)
    try:
        for name, value in values.items():
            assert node.get_parameter(name).value == value, name
    finally:
        node.destroy_node()


def test_launch_file_starts_only_installed_executables():
    import ast

    from conftest import REPO
    from test_colcon_build import console_scripts
    tree = ast.parse((REPO / 'launch' / 'asoc_sim.launch.py').read_text())
    started = {(kws['package'], kws['executable']) for kws in (
        {kw.arg: kw.value.value for kw in node.keywords if isinstance(kw.value, ast.Constant)}
        for node in ast.walk(tree) if isinstance(node, ast.Call)) if 'executable' in kws}
    ours = {exe for package, exe in started if package == 'asoc_ros'}
    assert ours == {'sim', 'controller', 'odometry', 'terrain_estimator', 'path_follower'}
    assert ours <= set(console_scripts())
    # The one other package: robot_state_publisher, in package.xml's exec_depends.
    assert started - {('asoc_ros', exe) for exe in ours} == {
        ('robot_state_publisher', 'robot_state_publisher')}
    assert '<exec_depend>robot_state_publisher</exec_depend>' in (REPO / 'package.xml').read_text()
