"""``ros2 run asoc_ros controller``: the Fig. 8 control scheme as a ROS node.

Subscribes ``cmd_vel`` (body frame, REP-103; Twist, or TwistStamped with
``use_stamped_vel``), ``cmd_vel_inertial`` (Twist in the odom frame: the paper's input,
turned into the body frame with the odometry yaw), ``odom``, ``terrain_inclination`` and
``/joint_states``; publishes ``/wheel_velocity_controller/commands`` at ``update_rate``
(the interface of a ros2_control JointGroupVelocityController) and the limited command on
``~/cmd_vel_out``.  Whichever of the two velocity topics spoke last is followed.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from asoc_ros.control import AsocController, AxisLimits, ControllerConfig, inertial_to_body
from asoc_ros.ros_common import (JointStateView, checked, declare, declare_journal,
                                 declare_robot, inclination_from_msg, reject_changes, run_node,
                                 stamp_to_msg, time_of, wheel_joint_names,
                                 yaw_from_quaternion)


class ControllerNode(Node):
    """The controller.  Keyword arguments go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('controller', **kwargs)
        self.robot = declare_robot(self)
        n = self.robot.num_modules
        p = lambda *a, **k: declare(self, *a, **k)  # noqa: E731
        update_rate = p('update_rate', 100.0, 'wheel command rate, Hz', 1.0, 2000.0,
                        read_only=True)
        self.cmd_vel_timeout = p('cmd_vel_timeout', 0.5, 'command age after which the '
                                 'wheels go to zero, s', 0.01, 60.0)
        self.joint_state_timeout = p('joint_state_timeout', 0.2, 'joint_states age after '
                                     'which the wheels go to zero, s', 0.01, 10.0)
        self.terrain_timeout = p('terrain_timeout', 0.5, 'terrain_inclination age after which '
                                 'flat terrain is assumed, s', 0.01, 60.0)
        self.odom_timeout = p('odom_timeout', 0.5, 'odom age after which inertial commands '
                              'are refused, s', 0.01, 60.0)
        self.use_stamped = p('use_stamped_vel', False, 'cmd_vel is TwistStamped', read_only=True)
        trigger = p('trigger', 'timer', "'timer' (update_rate) or 'joint_states' (one command "
                    'per joint state, lowest latency)', read_only=True)
        if trigger not in ('timer', 'joint_states'):
            raise ValueError(f"trigger must be 'timer' or 'joint_states', got {trigger!r}")
        self._on_joint_update = trigger == 'joint_states'
        self.journal = declare_journal(self)
        if self.journal.enabled and not self._on_joint_update:
            raise ValueError('publish_input_journal needs trigger: joint_states (timer '
                             'updates depend on when /clock arrives, which no bag can tell)')
        self.reject_above = p('command_reject_above', 20.0, 'a command component larger than '
                              'this (m/s or rad/s) is absurd: rejected, wheels to zero',
                              0.1, 1e6)
        limits = {}
        for axis, (v, a) in (('linear.x', (3.0, 5.0)), ('linear.y', (3.0, 5.0)),
                             ('angular.z', (3.0, 6.0))):
            limits[axis] = AxisLimits(
                p(f'{axis}.max_velocity', v, f'{axis} velocity limit', 1e-3, 100.0,
                  read_only=True),
                p(f'{axis}.max_acceleration', a, f'{axis} acceleration limit', 1e-3, 1e4,
                  read_only=True))
        config = ControllerConfig(
            linear_x=limits['linear.x'], linear_y=limits['linear.y'],
            angular_z=limits['angular.z'],
            max_wheel_speed=p('max_wheel_speed', 40.0, 'wheel speed saturation, rad/s',
                              0.1, 1000.0, read_only=True),
            terrain_compensation=p('terrain_compensation', True,
                                   'eq 9 with terrain angles (false: flat eq 8)'))
        self.wheel_joints = p('wheel_joints', wheel_joint_names(n),
                              'order of the values in a wheel command', read_only=True)
        if sorted(self.wheel_joints) != sorted(wheel_joint_names(n)):
            raise ValueError(f'wheel_joints must name each of {wheel_joint_names(n)} once')
        self._order = np.array([wheel_joint_names(n).index(j) for j in self.wheel_joints])
        self.controller = AsocController(self.robot, config)
        reject_changes(self, {
            'terrain_compensation': self._set_terrain_compensation,
            'cmd_vel_timeout': lambda v: self._set('cmd_vel_timeout', v),
        })

        self.joints = JointStateView(n)
        self._command: Optional[tuple[str, np.ndarray, float]] = None  # frame, twist, time
        self._yaw: Optional[tuple[float, float]] = None
        self._terrain: Optional[tuple[np.ndarray, np.ndarray, float]] = None
        self._last_update: Optional[float] = None
        self._sensor_time: Optional[float] = None  # joint_states stamp (trigger mode)
        self._warned_flat = False
        self.rejected = 0

        # Best effort subscribers match reliable and best-effort publishers alike.
        any_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        sub = self.journal.subscribe
        if self.use_stamped:
            sub(TwistStamped, 'cmd_vel', lambda m: self._on_twist(m.twist, 'body'), any_qos)
        else:
            sub(Twist, 'cmd_vel', lambda m: self._on_twist(m, 'body'), any_qos)
        sub(Twist, 'cmd_vel_inertial', lambda m: self._on_twist(m, 'inertial'), any_qos)
        sub(Odometry, 'odom', self._on_odom, any_qos)
        sub(Float64MultiArray, 'terrain_inclination', self._on_terrain, any_qos)
        sub(JointState, '/joint_states', self._on_joints, any_qos,
            trigger=self._on_joint_update)
        self.pub_wheels = self.create_publisher(
            Float64MultiArray, '/wheel_velocity_controller/commands', 10)
        self.pub_out = self.create_publisher(TwistStamped, '~/cmd_vel_out', 10)
        if not self._on_joint_update:
            self.create_timer(1.0 / update_rate, self._update)
        self.get_logger().info(f'controller at {update_rate} Hz, terrain compensation '
                               f'{"on" if config.terrain_compensation else "off"}')

    # ------------------------------------------------------------------ parameters

    def _set(self, name, value):
        setattr(self, name, value)
        return None

    def _set_terrain_compensation(self, value):
        self.controller = AsocController(self.robot, dataclasses.replace(
            self.controller.config, terrain_compensation=bool(value)))
        return None

    # ------------------------------------------------------------------ inputs

    def _now(self) -> float:
        # Triggered by joint_states, the controller runs on sensor time (their stamps):
        # its output is then a function of the messages alone, which replay can repeat.
        if self._on_joint_update:
            return -math.inf if self._sensor_time is None else self._sensor_time
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_twist(self, msg: Twist, frame: str) -> None:
        twist = np.array([msg.linear.x, msg.linear.y, msg.angular.z])
        if not np.all(np.isfinite(twist)):
            self._reject(f'non-finite {frame} command {twist.tolist()}')
            return
        if np.max(np.abs(twist)) > self.reject_above:
            self._reject(f'absurd {frame} command {twist.tolist()} '
                         f'(> command_reject_above = {self.reject_above})')
            return
        self._command = (frame, twist, self._now())

    def _reject(self, why: str) -> None:
        self.rejected += 1
        self._command = None  # wheels to zero
        self.get_logger().error(f'rejected {why}: wheels to zero', throttle_duration_sec=1.0)

    def _on_odom(self, msg: Odometry) -> None:
        yaw = yaw_from_quaternion(msg.pose.pose.orientation)
        if math.isfinite(yaw):
            self._yaw = (yaw, self._now())

    def _on_terrain(self, msg: Float64MultiArray) -> None:
        angles = checked(self, 'terrain_inclination', inclination_from_msg, msg,
                         self.robot.num_modules)
        if angles is None:
            return
        beta, gamma = angles
        self._terrain = (beta, gamma, self._now())

    def _on_joints(self, msg: JointState) -> None:
        stamp = time_of(msg.header.stamp) if self._on_joint_update else self._now()
        if not checked(self, 'joint_states', self.joints.update, msg, stamp):
            return
        if self._on_joint_update:
            self._sensor_time = stamp
            self._update()

    # ------------------------------------------------------------------ update

    def _publish(self, wheels: np.ndarray, twist: np.ndarray) -> None:
        self.pub_wheels.publish(Float64MultiArray(data=wheels[self._order].tolist()))
        out = TwistStamped()
        out.header.stamp = (stamp_to_msg(self._sensor_time) if self._on_joint_update
                            else self.get_clock().now().to_msg())
        out.header.frame_id = 'base_link'
        out.twist.linear.x, out.twist.linear.y, out.twist.angular.z = (float(v) for v in twist)
        self.pub_out.publish(out)

    def _stop(self) -> None:
        self.controller.reset()
        self._publish(np.zeros(self.robot.num_wheels), np.zeros(3))

    def _update(self) -> None:
        now = self._now()
        dt = 0.0 if self._last_update is None else now - self._last_update
        if self._last_update is not None and dt < 0.0:
            self.get_logger().info(f'time went back {-dt:.3f} s (sim reset or looped bag): '
                                   'controller reset')
            self.controller.reset()
            dt = 0.0
        elif self._last_update is not None and dt == 0.0:
            return  # the (sim) clock has not moved
        self._last_update = now
        dt = min(max(dt, 1e-4), 0.1)
        joints = self.joints
        if joints.stamp is None or now - joints.stamp > self.joint_state_timeout:
            self.get_logger().warning('no fresh joint_states: wheels to zero',
                                      throttle_duration_sec=5.0)
            self._stop()
            return
        command = self._command
        if command is None or now - command[2] > self.cmd_vel_timeout:
            self._stop()
            return
        frame, twist, _ = command
        if frame == 'inertial':
            if self._yaw is None or now - self._yaw[1] > self.odom_timeout:
                self.get_logger().error('inertial command but no fresh odom: wheels to zero',
                                        throttle_duration_sec=2.0)
                self._stop()
                return
            body = inertial_to_body(twist[:2], self._yaw[0])
            twist = np.array([body[0], body[1], twist[2]])
        beta = gamma = None
        if self.controller.config.terrain_compensation:
            terrain = self._terrain
            if terrain is None or now - terrain[2] > self.terrain_timeout:
                if not self._warned_flat:
                    self.get_logger().warning('no fresh terrain_inclination: assuming flat '
                                              'terrain until it returns')
                    self._warned_flat = True
                beta = joints.beta  # the axle roll is measured anyway
            else:
                self._warned_flat = False
                beta, gamma = joints.beta, terrain[1]
        try:
            out = self.controller.update(twist, joints.alpha, dt, beta, gamma)
        except ValueError as exc:
            self.get_logger().error(f'control update failed: {exc}', throttle_duration_sec=1.0)
            self._stop()
            return
        self._publish(out.wheel_speeds, out.twist)


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros controller``."""
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
