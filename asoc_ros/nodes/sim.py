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
the executor thread only handles commands, services and parameters.  With ``lockstep``
there is no physics thread: the command that answers step k steps the world to k+1 in
the executor, and the sensors go out with ``/joint_states`` last, so that in one process
every node sees all of a step before it computes (:mod:`asoc_ros.sim.lockstep`).  All
stamps are physics time, which ``/clock`` publishes.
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
from asoc_ros.nodes.messages import is_watchdog, stamp_to_msg, throttled
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.nodes.sim_lockstep import LockstepStepping
from asoc_ros.nodes.sim_outputs import SimOutputs
from asoc_ros.nodes.sim_paced import PacedStepping
from asoc_ros.nodes.views import subscribe
from asoc_ros.realtime import AnswerLatency
from asoc_ros.robot_description import JointNames
from asoc_ros.sim.lockstep import LockstepGate
from asoc_ros.sim.noise import PositionFixSource, SensorNoise
from asoc_ros.sim.watchdog import CommandWatchdog
from asoc_ros.sim.world import World
import numpy as np
from rclpy.clock import Clock as RclClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger


class SimNode(LockstepStepping, PacedStepping, Node):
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
        self.fixes = PositionFixSource(params.fixes, seed=params.fix_seed)
        self._lock = threading.Lock()
        self.world = World(self.robot, config, params.terrain)
        self.world.reset(x=params.start_x, y=params.start_y, yaw=params.start_yaw)
        self._command = np.zeros(self.robot.num_wheels)
        self.watchdog = CommandWatchdog(params.command_timeout)
        self._commands_rejected = 0
        self.commands_received = 0  # good wheel commands (not the watchdog's)
        self.joint_states_sent = 0
        self.answered_in_time = 0  # joint states a command followed before the next one
        self.states_before_command = 0  # sent before the first command (not counted above)
        self.answer_latency = AnswerLatency()  # and how long after them it came
        self.joint_states_skipped = 0  # paced: superseded before they were sent
        self._commands_at_send: Optional[int] = None
        self._paused = params.start_paused
        self._steps = 0
        self._period = config.control_period  # of one world.step
        self._announce = True  # the start state is sent before the first step
        self.command_timeouts = 0  # how often the brake fired
        self._off_terrain: Optional[str] = None  # why the robot was stopped, until ~/reset

        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        subscribe(self, Float64MultiArray, '/wheel_velocity_controller/commands',
                  self._on_command, reliable)
        self.out = SimOutputs(self, wheel_joints, self.robot.suspension_travel > 0.0)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(SetBool, '~/pause', self._on_pause)

        self._publish_terrain()
        self._viewer = self._open_viewer() if params.viewer else None
        self._running = True
        self._thread = None
        self.lockstep: Optional[LockstepGate] = None
        self._outbox: list = []  # the last step's messages (lockstep republishes them)
        if params.lockstep:
            self.lockstep = LockstepGate(params.lockstep_timeout)
            self.create_timer(min(0.05, params.lockstep_timeout / 4.0), self._lockstep_poll,
                              clock=RclClock(clock_type=ClockType.STEADY_TIME))
        else:
            self._thread = threading.Thread(target=self._loop, name='sim_physics',
                                            daemon=True)
            self._thread.start()
        pace = ('lockstep' if params.lockstep else
                f'real-time factor {params.real_time_factor} '
                f'({"free-running" if params.real_time_factor == 0 else "paced"})')
        self.get_logger().info(
            f'ASOC robot, {n} modules, terrain sigma {params.terrain.sigma * 100:.1f} cm '
            f'seed {params.terrain.seed}, {pace}, publishing at {publish_rate} Hz')

    # ------------------------------------------------------------------ parameters

    def _changed(self, name, value) -> None:
        # Most runtime parameters are read where they are used (self.params); these feed
        # objects built once.  terrain.* and start_* wait for ~/reset.
        if name == 'real_time_factor':
            self._pace_reset = True
        elif name == 'command_timeout':
            self.watchdog.timeout = float(value)
        elif name == 'lockstep_timeout' and self.lockstep is not None:
            self.lockstep.timeout = float(value)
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
            throttled(
                self, 'warning',
                f'wheel command {float(np.max(np.abs(command))):.3g} rad/s beyond the drive '
                f'limit robot.max_wheel_speed = {limit} rad/s: clamped', 2.0)
            command = np.clip(command, -limit, limit)
        arrived = time.monotonic()  # before the lock: the step holds it, not the graph
        with self._lock:
            if self._off_terrain:
                return  # stopped until ~/reset
            if not is_watchdog(msg):
                if self.commands_received == 0:
                    # The states before the graph's first command (its processes still
                    # discovering one another) are not its misses: said apart.
                    self.states_before_command = max(0, self.joint_states_sent - 1)
                    self.answer_latency.forget_all_but_last()
                self.commands_received += 1
                self.answer_latency.answered(arrived)
            self._command = command
            self.watchdog.feed(self.world.time, time.monotonic())
            # A watchdog's zeros answer no step: they brake, and the wait goes on.
            if self.lockstep is not None and not self._paused and not is_watchdog(msg) \
                    and self.lockstep.command():
                self._advance()

    def _reject(self, why: str) -> None:
        self._commands_rejected += 1
        throttled(self, 'error',
                  f'rejected wheel command ({why}); holding the last good one', 1.0)

    def _on_reset(self, request, response):
        try:
            params = self.params
            sigma, seed = params.terrain.sigma, params.terrain.seed
            start = (params.start_x, params.start_y, params.start_yaw)
            with self._lock:
                self.world.reset(seed=seed, sigma=sigma, x=start[0], y=start[1], yaw=start[2])
                self._command[:] = 0.0
                self.watchdog.disarm()
                self.fixes.reset()
                self._pace_reset = True
                self._announce = True
                if self.lockstep is not None:
                    self.lockstep.restart()  # the poll publishes the new start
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
        self.out.terrain.publish(msgs.terrain_marker(
            self.world.terrain, self.params.map_frame, stamp_to_msg(self.world.time)))

    def _on_pause(self, request, response):
        if not request.data and self._off_terrain:
            response.success = False
            response.message = f'{self._off_terrain}: call ~/reset first'
            return response
        self._paused = bool(request.data)
        self._pace_reset = True
        if self.lockstep is not None and not self._paused:
            self.lockstep.resume()
        response.success = True
        response.message = 'paused' if self._paused else 'running'
        return response

    def _stop_off_terrain(self, why: str) -> None:
        # Called with the lock held: brake, pause, say it once; ~/reset recovers.
        self._command[:] = 0.0
        self.watchdog.disarm()
        self._off_terrain = why
        self._paused = True
        self.get_logger().error(f'{why}: wheels braked and the sim paused; call ~/reset')

    # ------------------------------------------------------------------ outputs

    def _send(self, world: Optional[World]) -> bool:
        # Publishes one step's sensors (world None: the last ones again); False when the
        # context is gone.  A publishing error is logged and the loop goes on.
        outbox = self._compose(world)
        return outbox is not None and self._publish(outbox)

    def _compose(self, world: Optional[World]) -> Optional[list]:
        # Called with the lock held: the step's messages, built from a world no command
        # or reset can change meanwhile ([] when building them failed: nothing stale is
        # sent for them; None when the context is gone).
        if self._viewer is not None and self._viewer.is_running():
            self._viewer.sync()
        if world is None:
            return self._outbox
        try:
            self._outbox = self._messages(world)
        except Exception as exc:  # noqa: BLE001 - the loop must survive
            if not self.context.ok():
                return None
            throttled(self, 'error', f'sensor messages failed: {exc}', 1.0)
            return []
        self.joint_states_sent += 1
        self.answer_latency.sent(time.monotonic())
        if self._commands_at_send is not None \
                and self.commands_received > self._commands_at_send:
            self.answered_in_time += 1
        self._commands_at_send = self.commands_received
        return self._outbox

    def _publish(self, outbox: list) -> bool:
        # Without the lock in the physics loop: a wheel command arriving meanwhile is taken
        # at once instead of waiting for every sensor of the step to be serialised.
        try:
            for pub, msg in outbox:
                pub.publish(msg)
        except Exception as exc:  # noqa: BLE001 - the loop must survive
            if not self.context.ok():
                return False
            throttled(self, 'error', f'publishing failed: {exc}', 1.0)
        if self.lockstep is not None:
            self.lockstep.published()
        return True

    def _messages(self, world: World) -> list:
        raw = world.read()
        pos = raw.base_position
        fix = self.fixes.sample(raw.stamp, float(pos[0]), float(pos[1]),
                                yaw_of(raw.base_orientation))
        return self.out.messages(world, raw, self.noise, fix, self.params, self._order,
                                 joints_last=self.lockstep is not None)

    # ------------------------------------------------------------------ teardown

    @property
    def commands_rejected(self) -> int:
        """How many wheel commands were rejected so far."""
        return self._commands_rejected

    def answer_summary(self) -> Optional[str]:
        """
        Return how well the graph answered the joint states since its first command.

        None before any joint state.  The states sent before it are said apart: in the
        launch file's layout the processes can take a second or more to discover one another.
        """
        if not self.commands_received:
            sent = self.joint_states_sent
            return f'no wheel command came for any of {sent} joint states' if sent else None
        sent = self.joint_states_sent - self.states_before_command
        p50, p99 = self.answer_latency.percentiles((50, 99))
        return (f'{100.0 * self.answered_in_time / max(sent, 1):.1f} % of {sent} joint states '
                'answered by a wheel command before the next one '
                f'({self.joint_states_skipped} skipped, {self.states_before_command} sent '
                f'before the first command); the command came {p50} ms after its joint state '
                f'(median), {p99} ms (99th percentile)')

    def destroy_node(self) -> None:
        self._running = False
        if self._thread is not None and self._thread.is_alive():
            self._thread.join(timeout=5.0)
        summary = self.answer_summary()
        if summary is not None:  # what bringup reports, for a sim of its own process too
            self.get_logger().info(summary)
        if self._viewer is not None:
            self._viewer.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros sim``."""
    return run_node(SimNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
