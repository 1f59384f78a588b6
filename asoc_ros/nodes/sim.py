"""
``ros2 run asoc_ros sim``: the MuJoCo robot behind the topics a real robot exposes.

Topics follow ros2_control's controllers and broadcasters, so a real robot can take its
place without the controller noticing:

* subscribes ``/wheel_velocity_controller/commands`` (std_msgs/Float64MultiArray, 2N
  wheel angular velocities in rad/s ordered by the ``wheel_joints`` parameter: the
  JointGroupVelocityController convention);
* publishes ``/joint_states``, ``/asoc_<n>/axle_wrench`` (axle frame), ``/imu/data``,
  ``/ground_truth/odom`` (map -> base_link_ground_truth), ``/ground_truth/terrain_inclination``,
  ``/position_fix`` (at ``fix_rate``), ``/clock``, ``/tf`` (``map -> base_link_ground_truth``)
  and ``/terrain_marker`` (the ground as a latched TRIANGLE_LIST marker);
* services ``~/reset`` (std_srvs/Trigger) and ``~/pause`` (std_srvs/SetBool).

Physics runs in its own thread, paced to ``real_time_factor`` (0 = as fast as possible);
the executor thread only handles commands, services and parameters.  All stamps are
physics time, which ``/clock`` publishes.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Optional

from asoc_ros.geometry import yaw_of
from asoc_ros.node_parameters import SimParameters
from asoc_ros.nodes import sim_messages as msgs
from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import (
    inclination_to_msg, LATCHED, stamp_to_msg, transform_message
)
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.robot_description import JointNames
from asoc_ros.sim.noise import PositionFixSource, SensorNoise
from asoc_ros.sim.world import World
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker


class SimNode(Node):
    """The hardware-emulation node.  Keyword arguments go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('sim', **kwargs)
        self.robot = declare_robot(self)
        n = self.robot.num_modules
        self.names = JointNames(n)
        params = declare_parameters(self, SimParameters, on_change=self._changed,
                                    derived={'wheel_joints': list(self.names.wheel)})
        config = params.physics
        wheel_joints = list(params.wheel_joints)
        publish_rate = params.publish_rate

        if sorted(wheel_joints) != sorted(self.names.wheel):
            raise ValueError(f'wheel_joints must name each of {self.names.wheel} once, '
                             f'got {wheel_joints}')
        # command[i] drives model wheel order[i]
        self._order = np.array([self.names.wheel.index(j) for j in wheel_joints])
        steps = (1.0 / publish_rate) / config.control_period
        if abs(steps - round(steps)) > 1e-6 * steps or round(steps) < 1:
            raise ValueError(f'1/publish_rate ({1.0 / publish_rate} s) must be a whole multiple '
                             f'of control_period ({config.control_period} s)')
        self._publish_every = int(round(steps))
        self.noise = SensorNoise(params.noise, params.noise_seed, params.sensors)
        self.fixes = PositionFixSource(params.fixes, seed=params.noise_seed + 1)
        self._lock = threading.Lock()
        self.world = World(self.robot, config, params.terrain)
        self.world.reset(x=params.start_x, y=params.start_y, yaw=params.start_yaw)
        self._command = np.zeros(self.robot.num_wheels)
        self._command_time: Optional[float] = None
        self._commands_rejected = 0
        self._paused = params.start_paused
        self._steps = 0
        self._command_wall: Optional[float] = None
        self.command_timeouts = 0  # how often the brake fired
        self._off_terrain: Optional[str] = None  # why the robot was stopped, until ~/reset

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(Float64MultiArray, '/wheel_velocity_controller/commands',
                                 self._on_command, reliable)
        self.pub_joints = self.create_publisher(JointState, '/joint_states', reliable)
        self.pub_wrench = [
            self.create_publisher(WrenchStamped, self.names.wrench_topic(k), reliable)
            for k in range(1, n + 1)]
        self.pub_imu = self.create_publisher(Imu, '/imu/data', reliable)
        self.pub_odom = self.create_publisher(Odometry, '/ground_truth/odom', reliable)
        self.pub_incl = self.create_publisher(Float64MultiArray,
                                              '/ground_truth/terrain_inclination', reliable)
        self.pub_fix = self.create_publisher(PoseWithCovarianceStamped, '/position_fix', reliable)
        self.pub_clock = self.create_publisher(Clock, '/clock', QoSProfile(depth=1))
        self.pub_tf = self.create_publisher(TFMessage, '/tf', 100)
        self.pub_terrain = self.create_publisher(Marker, '/terrain_marker', LATCHED)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)

        self._publish_terrain()
        self._viewer = self._open_viewer() if params.viewer else None
        self._joint_msg = JointState()
        suspension = self.names.suspension if self.robot.suspension_travel > 0.0 else []
        self._joint_msg.name = (list(wheel_joints) + self.names.alpha + self.names.beta
                                + suspension)
        self._running = True
        self._thread = threading.Thread(target=self._loop, name='sim_physics', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f'ASOC robot, {n} modules, terrain sigma {params.terrain.sigma * 100:.1f} cm '
            f'seed {params.terrain.seed}, real-time factor {params.real_time_factor} '
            f'({"free-running" if params.real_time_factor == 0 else "paced"}), '
            f'publishing at {publish_rate} Hz')

    # ------------------------------------------------------------------ parameters

    def _changed(self, name, value) -> None:
        # Most runtime parameters are read where they are used (self.params); these feed
        # objects built once.  terrain.* and start_* wait for ~/reset.
        if name == 'real_time_factor':
            self._pace_reset = True
        elif name == 'noise':
            self.noise.enabled = bool(value)
        elif name.startswith('fix_'):
            fixes = self.params.fixes
            self.fixes.rate = fixes.rate
            self.fixes.position_noise, self.fixes.yaw_noise = fixes.position_noise, fixes.yaw_noise

    # ------------------------------------------------------------------ inputs

    def _on_command(self, msg: Float64MultiArray) -> None:
        values = np.asarray(msg.data, dtype=float)
        if values.size != self.robot.num_wheels:
            self._reject(f'wrong length: {values.size} values, expected {self.robot.num_wheels} '
                         f'(order: wheel_joints)')
            return
        if not np.all(np.isfinite(values)):
            bad = np.nonzero(~np.isfinite(values))[0].tolist()
            self._reject(f'non-finite values at indices {bad}')
            return
        command = np.empty_like(values)
        command[self._order] = values
        limit = self.robot.max_wheel_speed
        if np.max(np.abs(command)) > limit:
            # What a motor driver does: saturate at the drive's limit, and say so.
            self.get_logger().warning(
                f'wheel command {float(np.max(np.abs(command))):.3g} rad/s beyond the drive '
                f'limit robot.max_wheel_speed = {limit} rad/s: clamped',
                throttle_duration_sec=2.0)
            command = np.clip(command, -limit, limit)
        with self._lock:
            if self._off_terrain:
                return  # stopped until ~/reset
            self._command = command
            self._command_time = self.world.time
            self._command_wall = time.monotonic()

    def _reject(self, why: str) -> None:
        self._commands_rejected += 1
        self.get_logger().error(f'rejected wheel command ({why}); holding the last good one',
                                throttle_duration_sec=1.0)

    def _on_reset(self, request, response):
        try:
            params = self.params
            sigma, seed = params.terrain.sigma, params.terrain.seed
            start = (params.start_x, params.start_y, params.start_yaw)
            with self._lock:
                self.world.reset(seed=seed, sigma=sigma, x=start[0], y=start[1], yaw=start[2])
                self._command[:] = 0.0
                self._command_time = None
                self.fixes.reset()
                self._pace_reset = True
                if self._off_terrain:
                    self.get_logger().info('reset: the robot is back on the terrain')
                    self._paused = False  # it was paused by the fault, not by a user
                self._off_terrain = None
            self._publish_terrain()
            if self._viewer is not None:  # a reset builds a new model: show that one
                self._viewer.close()
                self._viewer = self._open_viewer()
            response.success = True
            response.message = f'reset on terrain sigma {sigma} m seed {seed}'
        except ValueError as exc:
            response.success = False
            response.message = str(exc)
        return response

    def _open_viewer(self):
        if not (os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
            self.get_logger().warning('viewer: no display here (DISPLAY unset), running '
                                      'headless; record the run and use `render` instead')
            return None
        import mujoco.viewer
        return mujoco.viewer.launch_passive(self.world.model, self.world.data)

    def _publish_terrain(self) -> None:
        # Latched: RViz or a recorder that joins later still draws the ground.
        self.pub_terrain.publish(msgs.terrain_marker(
            self.world.terrain, self.params.map_frame, stamp_to_msg(self.world.time)))

    def _on_pause(self, request, response):
        if not request.data and self._off_terrain:
            response.success = False
            response.message = f'{self._off_terrain}: call ~/reset first'
            return response
        self._paused = bool(request.data)
        self._pace_reset = True
        response.success = True
        response.message = 'paused' if self._paused else 'running'
        return response

    # ------------------------------------------------------------------ physics loop

    def _loop(self) -> None:
        self._pace_reset = True
        wall0 = sim0 = 0.0
        while self._running:
            if self._paused:
                time.sleep(0.01)
                continue
            with self._lock:
                world = self.world
                # Expired only when old in sim time *and* in wall time: a free-running sim
                # outruns any controller in sim time, a slow one lags it in wall time.
                if self._command_time is not None and \
                        world.time - self._command_time > self.params.command_timeout and \
                        time.monotonic() - self._command_wall > self.params.command_timeout:
                    self._command[:] = 0.0  # brake every wheel: command timed out
                    self._command_time = None
                    self.command_timeouts += 1
                    self.get_logger().warning(
                        f'no wheel command for {self.params.command_timeout} s: braking',
                        throttle_duration_sec=5.0)
                world.step(self._command)
                self._steps += 1
                off = world.off_terrain()
                if off:
                    self._stop_off_terrain(off)
                    continue
                if self._steps % self._publish_every == 0:
                    if self._viewer is not None and self._viewer.is_running():
                        self._viewer.sync()
                    try:
                        self._publish(world)
                    except Exception as exc:  # noqa: BLE001 - the loop must survive
                        if not self.context.ok():
                            return  # shutting down (Ctrl-C): the context is gone
                        self.get_logger().error(f'publishing failed: {exc}',
                                                throttle_duration_sec=1.0)
            rtf = self.params.real_time_factor
            if rtf > 0.0:
                if self._pace_reset:
                    wall0, sim0, self._pace_reset = time.monotonic(), self.world.time, False
                ahead = (self.world.time - sim0) / rtf - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5:  # cannot keep up: don't try to catch up in a burst
                    self._pace_reset = True

    def _stop_off_terrain(self, why: str) -> None:
        # Called with the lock held: brake, pause, say it once; ~/reset recovers.
        self._command[:] = 0.0
        self._command_time = None
        self._off_terrain = why
        self._paused = True
        self.get_logger().error(f'{why}: wheels braked and the sim paused; call ~/reset')

    def _publish(self, world: World) -> None:
        raw = world.read()
        r = self.noise(raw)
        stamp = stamp_to_msg(r.stamp)
        params = self.params
        self.pub_clock.publish(Clock(clock=stamp))
        self.pub_joints.publish(msgs.fill_joint_state(self._joint_msg, r, stamp, self._order))
        for pub, wrench in zip(self.pub_wrench, msgs.axle_wrenches(r, stamp, self.names.axle)):
            pub.publish(wrench)
        quiet = {'orientation': 1e-6, 'gyro': 1e-6, 'accel': 1e-6}
        std = self.noise.std if self.noise.enabled else quiet
        self.pub_imu.publish(msgs.imu(r, stamp, params.base_frame, std))
        self.pub_odom.publish(msgs.ground_truth_odom(raw, stamp, params.map_frame,
                                                     params.ground_truth_frame))
        if params.publish_ground_truth_tf:
            self.pub_tf.publish(TFMessage(transforms=[transform_message(
                params.map_frame, params.ground_truth_frame, raw.base_position,
                raw.base_orientation, stamp)]))
        self.pub_incl.publish(inclination_to_msg(*world.terrain_inclination()))
        pos = raw.base_position
        sample = self.fixes.sample(r.stamp, float(pos[0]), float(pos[1]),
                                   yaw_of(raw.base_orientation))
        if sample is not None:
            self.pub_fix.publish(msgs.position_fix(sample, float(pos[2]), stamp,
                                                   params.map_frame))

    # ------------------------------------------------------------------ teardown

    @property
    def commands_rejected(self) -> int:
        """How many wheel commands were rejected so far."""
        return self._commands_rejected

    def destroy_node(self) -> None:
        self._running = False
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        if self._viewer is not None:
            self._viewer.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros sim``."""
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
