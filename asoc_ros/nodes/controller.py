"""
``ros2 run asoc_ros controller``: the Fig. 8 control scheme as a ROS node.

Subscribes ``cmd_vel`` (body frame, REP-103; Twist, or TwistStamped with
``use_stamped_vel``), ``cmd_vel_inertial`` (Twist in the odom frame: the paper's input,
turned into the body frame with the odometry yaw), ``odom``, ``terrain_inclination`` and
``/joint_states``; publishes ``/wheel_velocity_controller/commands`` at ``update_rate``,
per joint state or per velocity command (``trigger``; the interface of a ros2_control
JointGroupVelocityController) and the limited command on
``~/cmd_vel_out``.  Whichever of the two velocity topics spoke last is followed.
"""

from __future__ import annotations

import array
import math
import time
from typing import Optional

from asoc_ros.control import AsocController, Command, Frame, update_interval
from asoc_ros.node_parameters import ControllerParameters, Trigger
from asoc_ros.nodes import views
from asoc_ros.nodes.journal import InputJournal
from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import (  # noqa: F401 - is_watchdog: for the bag tools
    checked, inclination_from_msg, is_watchdog, JointStateView, stamp_to_msg, throttled,
    time_of, WATCHDOG_LABEL, wheel_joint_names, yaw_from_quaternion
)
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.safety import Clocks, Freshness, stamp_error
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

#: The wheel command topic (a ros2_control JointGroupVelocityController's).
WHEELS = '/wheel_velocity_controller/commands'


class ControllerNode(Node):
    """
    The controller.

    :param clocks: The ROS and steady clocks inputs are aged with (default: the node's
        clock and ``time.monotonic``); an offline replay injects recorded time.
    :param kwargs: Passed to ``rclpy.node.Node``.
    """

    def __init__(self, clocks: Optional[Clocks] = None, **kwargs) -> None:
        super().__init__('controller', **kwargs)
        self.robot = declare_robot(self)
        n = self.robot.num_modules
        params = declare_parameters(self, ControllerParameters, on_change=self._changed,
                                    derived={'wheel_joints': wheel_joint_names(n)})
        self._on_joint_update = params.trigger is Trigger.JOINT_STATES
        self._on_cmd_vel = params.trigger is Trigger.CMD_VEL
        self._sensor_clock = self._on_joint_update or self._on_cmd_vel
        self.clocks = clocks or Clocks(ros=lambda: self.get_clock().now().nanoseconds * 1e-9,
                                       steady=time.monotonic)
        # With the clocks: they decide whether an input is fresh, as its stamp does.
        self.journal = InputJournal(self, params.publish_input_journal, self.clocks)
        if self.journal.enabled and not self._on_joint_update:
            raise ValueError('publish_input_journal needs trigger: joint_states (timer '
                             'updates depend on when /clock arrives, which no bag can tell)')
        self.wheel_joints = list(params.wheel_joints)
        if sorted(self.wheel_joints) != sorted(wheel_joint_names(n)):
            raise ValueError(f'wheel_joints must name each of {wheel_joint_names(n)} once')
        self._order = np.array([wheel_joint_names(n).index(j) for j in self.wheel_joints])
        self.controller = AsocController(self.robot, params.control)
        self.inputs = Freshness(params.time_jump_threshold)
        self.joints = JointStateView(n)
        self._last_update: Optional[float] = None
        self._sensor_time: Optional[float] = None  # joint_states stamp (sensor clock)
        self._quiet_since: Optional[float] = None  # cmd_vel trigger: first stamp without one
        self._joints_arrived: Optional[float] = None  # steady time of the last joint state
        self._starved = False  # the watchdog is sending zeros
        self._joints_seen = False
        self._warned_flat = False
        self.rejected = 0

        # Best effort subscribers match reliable and best-effort publishers alike.
        any_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        sub = self.journal.subscribe
        if params.use_stamped_vel:
            sub(TwistStamped, 'cmd_vel', self._on_stamped_twist, any_qos)
        else:
            sub(Twist, 'cmd_vel', lambda m: self._on_twist(m, Frame.BODY), any_qos)
        sub(Twist, 'cmd_vel_inertial', lambda m: self._on_twist(m, Frame.INERTIAL), any_qos)
        sub(Odometry, 'odom', self._on_odom, any_qos)
        sub(Float64MultiArray, 'terrain_inclination', self._on_terrain, any_qos)
        sub(JointState, '/joint_states', self._on_joints, any_qos,
            trigger=self._on_joint_update)
        self.pub_wheels = self.create_publisher(Float64MultiArray, WHEELS, 10)
        self.pub_out = self.create_publisher(TwistStamped, '~/cmd_vel_out', 10)
        # Filled and sent every update: building them anew costs more than the control law
        # (rclpy serialises on publish, so reusing them is safe).
        self._wheels_msg = views.message(Float64MultiArray)
        self._out_msg = views.message(TwistStamped)
        self._out_msg.header.frame_id = 'base_link'
        if params.trigger is Trigger.TIMER:
            self.create_timer(1.0 / params.update_rate, self._update)
        # The watchdog runs on the steady clock: a dead, paused or reset sim stops /clock
        # and /joint_states together, and a ros2_control velocity controller would hold
        # the last command for ever.  Zeros at a low rate until joint states return.
        self.create_timer(1.0 / params.watchdog_rate, self.watchdog,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'controller on {params.trigger.value}'
            f'{f" at {params.update_rate} Hz" if not self._sensor_clock else ""}, terrain '
            f'compensation {"on" if params.control.terrain_compensation else "off"}')

    # ------------------------------------------------------------------ parameters

    def _changed(self, name, value) -> None:
        if name == 'terrain_compensation':  # the control law's own configuration
            self.controller = AsocController(self.robot, self.params.control)

    # ------------------------------------------------------------------ time

    def _now(self) -> float:
        # Triggered by joint_states (or cmd_vel), the controller runs on sensor time (their
        # stamps): its output is then a function of the messages alone, which replay (and
        # lockstep) can repeat.
        if self._sensor_clock:
            return 0.0 if self._sensor_time is None else self._sensor_time
        return self.clocks.ros()

    def _stamp_ok(self, what: str, stamp) -> bool:
        """Refuses a message whose stamp is far from the node clock (throttled error)."""
        error = stamp_error(time_of(stamp), self.clocks.ros(), self.params.stamp_tolerance)
        if error:
            throttled(self, 'error', f'ignored {what}: {error}', 2.0)
            return False
        return True

    def _observe_time(self, now: float) -> None:
        jump = self.inputs.observe(now)
        if jump is not None:
            self.get_logger().warning(
                f'time jumped {"back" if jump < 0 else "forward"} {abs(jump):.3f} s (sim '
                'reset, restart or looped bag): every input cleared, wheels stopped until '
                'fresh commands arrive')
            self.controller.reset()
            self._last_update = None

    # ------------------------------------------------------------------ inputs

    def _on_stamped_twist(self, msg: TwistStamped) -> None:
        if msg.header.stamp.sec or msg.header.stamp.nanosec:  # zero: "unstamped"
            if not self._stamp_ok('cmd_vel', msg.header.stamp):
                return
        self._on_twist(msg.twist, Frame.BODY)

    def _on_twist(self, msg: Twist, frame: Frame) -> None:
        values = [msg.linear.x, msg.linear.y, msg.angular.z]
        if not all(map(math.isfinite, values)):
            self._reject(f'non-finite {frame.value} command {values}')
            return
        if max(map(abs, values)) > self.params.command_reject_above:
            self._reject(f'absurd {frame.value} command {values} '
                         f'(> command_reject_above = {self.params.command_reject_above})')
            return
        self.inputs.put('command', Command(frame, np.array(values)), self._now(),
                        self.clocks.steady())
        if self._on_cmd_vel and self._joints_seen:
            self._update()

    def _reject(self, why: str) -> None:
        self.rejected += 1
        self.inputs.drop('command')  # wheels to zero
        throttled(self, 'error', f'rejected {why}: wheels to zero', 1.0)
        if self._on_cmd_vel and self._joints_seen:
            self._stop()  # at once: no joint state has to come first

    def _on_odom(self, msg: Odometry) -> None:
        if not self._stamp_ok('odom', msg.header.stamp):
            return
        yaw = checked(self, 'odom', yaw_from_quaternion, msg.pose.pose.orientation)
        if yaw is not None:
            self.inputs.put('odom', yaw, self._now(), self.clocks.steady())

    def _on_terrain(self, msg: Float64MultiArray) -> None:
        angles = checked(self, 'terrain_inclination', inclination_from_msg, msg,
                         self.robot.num_modules, self.controller.config.max_tilt)
        if angles is None:
            return
        self.inputs.put('terrain', angles[1], self._now(), self.clocks.steady())

    def _on_joints(self, msg: JointState) -> None:
        if not self._stamp_ok('joint_states', msg.header.stamp):
            return
        stamp = time_of(msg.header.stamp)
        if not checked(self, 'joint_states', self.joints.update, msg, stamp):
            return
        self._joints_arrived = self.clocks.steady()
        if self._sensor_clock:
            self._observe_time(stamp)
            self._sensor_time = stamp
        self.inputs.put('joints', True, self._now(), self._joints_arrived)
        if self._starved:
            self._starved = False
            self.get_logger().info('joint_states are back' if self._joints_seen
                                   else 'joint_states arrived')
        self._joints_seen = True
        if self._on_joint_update or (self._on_cmd_vel and self._velocity_quiet(stamp)):
            self._update()  # with trigger cmd_vel: the zeros of an expired command

    def _velocity_quiet(self, stamp: float) -> bool:
        # trigger cmd_vel: has the velocity command expired (or, with none since the start
        # or a time jump, been missing for cmd_vel_timeout)?  Then joint states send zeros.
        timeout = self.params.cmd_vel_timeout
        if self.inputs.fresh('command', stamp, self.clocks.steady(), timeout) is not None:
            self._quiet_since = None
            return False
        if self.inputs.stamped('command') is not None:
            return True
        if self._quiet_since is None or stamp < self._quiet_since:
            self._quiet_since = stamp
        return stamp - self._quiet_since > timeout

    # ------------------------------------------------------------------ update

    def _publish(self, wheels: np.ndarray, twist: np.ndarray) -> None:
        # An array.array is taken as it is; a list is checked value by value in Python.
        self._wheels_msg.data = array.array('d', wheels[self._order].tobytes())
        views.publish(self.pub_wheels, self._wheels_msg)
        out = self._out_msg
        out.header.stamp = (stamp_to_msg(self._sensor_time) if self._sensor_clock
                            and self._sensor_time is not None
                            else self.get_clock().now().to_msg())
        out.twist.linear.x, out.twist.linear.y, out.twist.angular.z = twist.tolist()
        views.publish(self.pub_out, out)

    def _stop(self) -> None:
        self.controller.reset()
        self._publish(np.zeros(self.robot.num_wheels), np.zeros(3))

    def watchdog_stop(self) -> None:
        """
        Send the watchdog's zero wheel command and forget the last command.

        Only the wheel command: it is what stops the base.  Labelled, so a replay can tell
        these (driven by the steady clock, not by any message) from the updates, and call
        this at the same place among them: the reset changes what the next update sends.
        """
        self.controller.reset()
        msg = Float64MultiArray(data=[0.0] * self.robot.num_wheels)
        msg.layout.dim = [MultiArrayDimension(label=WATCHDOG_LABEL, size=self.robot.num_wheels,
                                              stride=self.robot.num_wheels)]
        self.pub_wheels.publish(msg)

    def watchdog(self) -> None:
        """Zero wheel commands while no joint_states arrived for joint_state_timeout."""
        arrived = self._joints_arrived
        timeout = self.params.joint_state_timeout
        if arrived is not None and self.clocks.steady() - arrived <= timeout:
            return
        if not self._starved:
            self._starved = True
            if arrived is None:
                self.get_logger().warning('no joint_states yet: wheel commands are zero')
            else:
                self.get_logger().error(
                    f'no joint_states for {timeout} s (sim or drivers dead, paused or '
                    'reset): sending zero wheel commands until they return')
        self.watchdog_stop()

    def _update(self) -> None:
        now = self._now()
        if not self._sensor_clock:
            self._observe_time(now)
        if self._last_update is not None and now == self._last_update:
            return  # the (sim) clock has not moved: one command per joint state at most
        dt = update_interval(self._last_update, now, 1.0 / self.params.update_rate)
        self._last_update = now
        steady = self.clocks.steady()
        fresh = lambda name, timeout: self.inputs.fresh(name, now, steady, timeout)  # noqa: E731
        if fresh('joints', self.params.joint_state_timeout) is None:
            return  # the watchdog sends the zeros (and says so)
        command = fresh('command', self.params.cmd_vel_timeout)
        if command is None:
            self._stop()
            return
        yaw = fresh('odom', self.params.odom_timeout)
        if command.frame is Frame.INERTIAL and yaw is None:
            throttled(self, 'error', 'inertial command but no fresh odom: wheels to zero', 2.0)
            self._stop()
            return
        joints = self.joints
        beta = gamma = None
        if self.controller.config.terrain_compensation:
            beta = joints.beta  # the axle roll is measured anyway
            gamma = fresh('terrain', self.params.terrain_timeout)
            if gamma is None and not self._warned_flat:
                self.get_logger().warning('no fresh terrain_inclination: assuming flat '
                                          'terrain until it returns')
            self._warned_flat = gamma is None
        try:
            out = self.controller.command(command, joints.alpha, dt, yaw, beta, gamma)
        except ValueError as exc:
            throttled(self, 'error', f'control update failed: {exc}', 1.0)
            self._stop()
            return
        self._publish(out.wheel_speeds, out.twist)


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros controller``."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
