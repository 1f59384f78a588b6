"""
Fault injection on the controller node as bringup runs it (tier 2).

``use_sim_time`` and ``trigger: joint_states``, fed by a rig that plays the sim (its own
/clock and joint states), so time jumps, future stamps and a dead sim can be staged.
"""
import math
import threading
import time

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.nodes.messages import inclination_to_msg, stamp_to_msg
from asoc_ros.robot_description import JointNames, load_robot_description
from conftest import Spinner, wait_for
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.node
ROBOT = load_robot_description()
ALPHA = np.zeros(4)
BETA = np.zeros(4)


class SimRig:
    """
    Play the sim: /clock and /joint_states at 100 Hz of wall time.

    Sim time advances 0.01 s per tick from ``t``; every wheel command and cmd_vel_out is
    recorded.
    """

    def __init__(self, context):
        import rclpy
        self.node = rclpy.create_node('sim_rig', context=context)
        self.lock = threading.Lock()
        self.t = 10.0
        self.running = True
        self.alpha = ALPHA.copy()
        self.wheels = []  # (wall time, Float64MultiArray)
        self.outs = []    # (wall time, TwistStamped)
        self.pub_clock = self.node.create_publisher(Clock, '/clock', 10)
        self.pub_js = self.node.create_publisher(JointState, '/joint_states', 10)
        self.pub_cmd = self.node.create_publisher(Twist, 'cmd_vel', 10)
        self.pub_inertial = self.node.create_publisher(Twist, 'cmd_vel_inertial', 10)
        self.pub_odom = self.node.create_publisher(Odometry, 'odom', 10)
        self.pub_terrain = self.node.create_publisher(Float64MultiArray, 'terrain_inclination',
                                                      10)
        self.node.create_subscription(Float64MultiArray, '/wheel_velocity_controller/commands',
                                      lambda m: self._keep(self.wheels, m), 100)
        self.node.create_subscription(TwistStamped, '/controller/cmd_vel_out',
                                      lambda m: self._keep(self.outs, m), 100)
        self.node.create_timer(0.01, self._tick)

    def _keep(self, store, msg):
        with self.lock:
            store.append((time.monotonic(), msg))

    def joint_state(self, stamp, alpha=None):
        msg = JointState()
        msg.header.stamp = stamp_to_msg(stamp)
        msg.name = JointNames(4).joint_states
        msg.position = [0.0] * 8 + list(self.alpha if alpha is None else alpha) + BETA.tolist()
        msg.velocity = [0.0] * 16
        msg.effort = [0.0] * 16
        return msg

    def _tick(self):
        with self.lock:
            if not self.running:
                return
            self.t += 0.01
            t = self.t
        self.pub_clock.publish(Clock(clock=stamp_to_msg(t)))
        self.pub_js.publish(self.joint_state(t))

    def twist(self, vx, vy=0.0, wz=0.0, publisher=None):
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = vx, vy, wz
        (publisher or self.pub_cmd).publish(msg)

    def hold(self, seconds, vx, vy=0.0, wz=0.0, publisher=None, before=None):
        """Commands at 50 Hz for ``seconds`` of wall time (``before()`` each time first)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            if before:
                before()
            self.twist(vx, vy, wz, publisher)
            time.sleep(0.02)

    def matched(self):
        return all(p.get_subscription_count() > 0 for p in
                   (self.pub_js, self.pub_cmd, self.pub_inertial, self.pub_odom,
                    self.pub_terrain, self.pub_clock))

    def last_wheels(self):
        with self.lock:
            return np.array(self.wheels[-1][1].data) if self.wheels else None

    def wheels_since(self, wall):
        with self.lock:
            return [m for t, m in self.wheels if t >= wall]

    def outs_since(self, wall):
        with self.lock:
            return [m for t, m in self.outs if t >= wall]


def make_controller(context, **params):
    from asoc_ros.nodes.controller import ControllerNode
    overrides = [Parameter('use_sim_time', value=True),
                 Parameter('trigger', value='joint_states')]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ControllerNode(context=context, parameter_overrides=overrides)


@pytest.fixture
def graph(ros_context):
    controller = make_controller(ros_context)
    rig = SimRig(ros_context)
    spinner = Spinner(ros_context, controller, rig.node)
    assert wait_for(lambda: rig.matched() and len(rig.wheels) > 5, 10.0)
    yield controller, rig
    spinner.stop()


def moving(wheels):
    return wheels is not None and np.any(np.abs(wheels) > 1e-6)


def test_an_expired_command_never_comes_back_after_sim_time_jumps_back(graph):
    controller, rig = graph
    rig.hold(0.6, 0.5)
    assert moving(rig.last_wheels())
    with rig.lock:
        rig.t = 1.0  # ~/reset: sim time starts again near zero
    jumped = time.monotonic()
    # No cmd_vel after the reset: every update computed on the new time line is a stop.
    assert wait_for(lambda: len([m for m in rig.outs_since(jumped)
                                 if m.header.stamp.sec < 5]) > 50, 10.0)
    after = [m for m in rig.outs_since(jumped) if m.header.stamp.sec < 5]
    assert all(m.twist.linear.x == 0.0 for m in after)
    assert not moving(rig.last_wheels())


def test_a_future_stamped_joint_state_moves_no_clock(graph):
    controller, rig = graph
    with rig.lock:
        rig.running = False  # the rig's own joint states pause, so ours comes alone
        t = rig.t
    for _ in range(10):  # interleaved, so commands arrive after a 1e9 stamp whatever the order
        rig.pub_js.publish(rig.joint_state(1e9))
        rig.twist(0.5)
        time.sleep(0.01)
    with rig.lock:
        rig.running = True
    last_cmd = time.monotonic()
    # Normal joint states, no cmd_vel: the wheels stop within cmd_vel_timeout (0.5 s).
    assert wait_for(lambda: not moving(rig.last_wheels()) and
                    len(rig.wheels_since(last_cmd + 0.6)) > 20, 5.0)
    assert not any(moving(np.array(m.data)) for m in rig.wheels_since(last_cmd + 0.6))
    assert controller._sensor_time < t + 100.0  # the 1e9 stamp never became "now"


def test_a_dead_sim_gets_zero_commands_from_the_watchdog(graph):
    from asoc_ros.nodes.controller import is_watchdog
    controller, rig = graph
    rig.hold(0.5, 0.4)
    assert moving(rig.last_wheels())
    with rig.lock:
        rig.running = False  # kill -9 of the sim: no /clock, no joint_states
    died = time.monotonic()
    assert wait_for(lambda: len(rig.wheels_since(died + 0.3)) >= 5, 5.0)
    late = rig.wheels_since(died + 0.3)  # joint_state_timeout 0.2 s + one watchdog period
    assert all(is_watchdog(m) and not moving(np.array(m.data)) for m in late)
    rate = (len(rig.wheels_since(died + 0.3)) - 1) / (time.monotonic() - died - 0.3)
    assert 3.0 < rate < 30.0  # a low rate (10 Hz), not a flood
    with rig.lock:
        rig.running = True  # the sim is back: normal updates resume
    back = time.monotonic()
    rig.hold(0.5, 0.4)
    assert any(moving(np.array(m.data)) and not is_watchdog(m) for m in rig.wheels_since(back))


def test_bad_odometry_quaternions_are_refused_and_near_unit_ones_normalised(graph):
    controller, rig = graph

    def odom(scale):
        def publish():
            msg = Odometry()
            msg.header.stamp = stamp_to_msg(rig.t)
            msg.pose.pose.orientation.z = scale * math.sin(math.pi / 4)
            msg.pose.pose.orientation.w = scale * math.cos(math.pi / 4)  # yaw 90 degrees
            rig.pub_odom.publish(msg)
        return publish
    kin = AsocKinematics(ROBOT)
    rig.hold(0.6, 0.3, publisher=rig.pub_inertial, before=odom(1.02))
    np.testing.assert_allclose(rig.last_wheels(), kin.wheel_speeds([0.0, -0.3, 0.0], ALPHA)
                               .reshape(-1), atol=1e-6)
    for scale in (3.0, 0.0, math.nan):
        rig.hold(0.8, 0.3, publisher=rig.pub_inertial, before=odom(scale))
        assert not moving(rig.last_wheels()), scale  # no valid odom: inertial refused


def test_joint_positions_beyond_physics_and_unstandable_terrain_are_faults(graph):
    controller, rig = graph
    kin = AsocKinematics(ROBOT)
    flat = kin.wheel_speeds([0.3, 0.0, 0.0], ALPHA).reshape(-1)
    rig.hold(0.5, 0.3, before=lambda: rig.pub_terrain.publish(
        inclination_to_msg(BETA, np.full((4, 2), 1.5))))  # 86 degrees
    np.testing.assert_allclose(rig.last_wheels(), flat, atol=1e-9)  # flat fallback
    rig.alpha = np.full(4, 1e300)
    rig.hold(0.5, 0.3)
    assert not moving(rig.last_wheels())  # every joint state refused: the watchdog stops it


def test_runtime_safety_parameters_take_effect(graph):
    from asoc_ros.nodes.controller import is_watchdog
    controller, rig = graph
    # command_reject_above: a 0.3 m/s command becomes absurd.
    assert controller.set_parameters([Parameter('command_reject_above', value=0.2)])[0].successful
    before = controller.rejected
    rig.hold(0.3, 0.3)
    assert controller.rejected > before and not moving(rig.last_wheels())
    assert controller.set_parameters([Parameter('command_reject_above', value=20.0)])[0].successful
    # cmd_vel_timeout: 0.1 s instead of 0.5 s.
    assert controller.set_parameters([Parameter('cmd_vel_timeout', value=0.1)])[0].successful
    rig.hold(0.4, 0.3)
    stopped = time.monotonic()
    assert wait_for(lambda: not moving(rig.last_wheels()), 2.0)
    assert time.monotonic() - stopped < 0.4  # well before the old 0.5 s
    # joint_state_timeout: 3 s, so a 1 s gap in joint states does not trigger the watchdog.
    assert controller.set_parameters([Parameter('cmd_vel_timeout', value=5.0),
                                      Parameter('joint_state_timeout', value=3.0)])[0].successful
    rig.hold(0.3, 0.3)
    with rig.lock:
        rig.running = False
    gap = time.monotonic()
    time.sleep(1.0)
    assert not any(is_watchdog(m) for m in rig.wheels_since(gap))
    with rig.lock:
        rig.running = True
    # odom_timeout: odom 0.3 s old is fresh with 2 s, stale with the default 0.5 s? Set
    # 0.05 s and send odom only once: inertial commands are refused after 50 ms.
    assert controller.set_parameters([Parameter('odom_timeout', value=0.05)])[0].successful
    msg = Odometry()
    msg.header.stamp = stamp_to_msg(rig.t)
    msg.pose.pose.orientation.w = 1.0
    rig.pub_odom.publish(msg)
    rig.hold(0.4, 0.3, publisher=rig.pub_inertial)
    assert not moving(rig.last_wheels())


def test_every_writable_parameter_of_every_node_is_applied_or_refused(ros_context):
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.odometry import OdometryNode
    from asoc_ros.nodes.path_follower import PathFollowerNode
    from asoc_ros.nodes.sim import SimNode
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    for cls in (ControllerNode, OdometryNode, PathFollowerNode, TerrainEstimatorNode, SimNode):
        node = cls(context=ros_context)
        try:
            names = node.get_parameters_by_prefix('').keys()
            writable = {d.name for d in node.describe_parameters(list(names))
                        if not d.read_only} - {'use_sim_time'}
            assert writable <= node.runtime_parameters, (cls.__name__, writable
                                                         - node.runtime_parameters)
            # A read-only one is refused with a reason, never a silent success.
            read_only = sorted(set(names) - writable - {'use_sim_time'})
            result = node.set_parameters([Parameter(read_only[0],
                                                    value=node.get_parameter(read_only[0]).value)])
            assert not result[0].successful and result[0].reason
        finally:
            node.destroy_node()


def test_joint_states_stamped_far_in_the_past_are_refused(graph):
    from asoc_ros.nodes.controller import is_watchdog
    controller, rig = graph
    rig.hold(0.5, 0.3)
    assert moving(rig.last_wheels())
    with rig.lock:
        rig.running = False  # only stale joint states from now on, with /clock running
    start = time.monotonic()
    while time.monotonic() < start + 1.0:
        with rig.lock:
            rig.t += 0.01
            t = rig.t
        rig.pub_clock.publish(Clock(clock=stamp_to_msg(t)))
        rig.pub_js.publish(rig.joint_state(t - 10.0))  # a replayed or delayed stream
        rig.twist(0.3)
        time.sleep(0.01)
    late = rig.wheels_since(start + 0.4)
    assert late and all(is_watchdog(m) for m in late)  # none was taken as fresh


def test_the_message_helpers_round_as_the_headless_trial_does():
    # The headless trial reproduces the graph bit for bit only if asoc_ros.wire is what
    # the nodes' message helpers do.
    from asoc_ros.geometry import yaw_quaternion
    from asoc_ros.nodes.messages import time_of, yaw_from_quaternion
    from asoc_ros.wire import wire_stamp, wire_yaw
    from geometry_msgs.msg import Quaternion
    for k in range(1, 1500):
        raw = k * 0.01 - 0.002
        assert time_of(stamp_to_msg(raw)) == wire_stamp(raw)
    for yaw in (k * 1e-3 - 1.0 for k in range(2000)):
        w, x, y, z = yaw_quaternion(yaw)
        assert yaw_from_quaternion(Quaternion(w=w, x=x, y=y, z=z)) == wire_yaw(yaw)
