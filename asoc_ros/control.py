"""
The rough-terrain control law of the paper's Fig. 8 (pure numpy, no rclpy).

desired velocity (inertial or body frame) -> body twist (odometry yaw) -> velocity and
acceleration limits -> eq 6 -> eq 9 with measured alpha and terrain angles -> wheel
speed saturation that scales all 2N setpoints together (the twist direction is kept).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Optional

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.params import nested, param
from asoc_ros.robot_description import RobotDescription
import numpy as np

#: g / sqrt(2), m/s^2: a per-axis acceleration limit at which no command asks the wheels
#: for more than mu g in total (Coulomb mu = 1, the sim's).  At 5 m/s^2 (until 2026-12-23)
#: the limiter cut the planned follower's feedback in every corner (doc/paper.md).
FRICTION_ACCELERATION = 6.9


@dataclasses.dataclass(frozen=True)
class AxisLimits:
    """ros2_controllers-style limits of one twist axis (``max_velocity``, ``max_acceleration``)."""

    max_velocity: float = param(math.inf, 'velocity limit', 1e-3, 100.0)
    max_acceleration: float = param(math.inf, 'acceleration limit', 1e-3, 1e4)

    def __post_init__(self) -> None:
        for name in ('max_velocity', 'max_acceleration'):
            value = getattr(self, name)
            if math.isnan(value) or value <= 0.0:
                raise ValueError(f'{name} must be > 0, got {value}')


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """
    Parameters of :class:`AsocController`.

    :ivar linear_x: Limits on vx (m/s, m/s^2).
    :ivar linear_y: Limits on vy.
    :ivar angular_z: Limits on omega (rad/s, rad/s^2).
    :ivar max_wheel_speed: Wheel angular speed saturation, rad/s.
    :ivar terrain_compensation: Use beta and gamma in eq 9 (False: the flat eq 8).
    :ivar max_tilt: Terrain angles beyond this (rad) are clipped before eq 9, which is
        singular at 90 degrees.
    """

    linear_x: AxisLimits = nested(lambda: AxisLimits(3.0, FRICTION_ACCELERATION), 'linear.x.')
    linear_y: AxisLimits = nested(lambda: AxisLimits(3.0, FRICTION_ACCELERATION), 'linear.y.')
    angular_z: AxisLimits = nested(lambda: AxisLimits(3.0, 6.0), 'angular.z.')
    max_wheel_speed: float = param(40.0, 'wheel speed saturation, rad/s', 0.1, 1000.0)
    terrain_compensation: bool = param(True, 'eq 9 with terrain angles (false: flat eq 8)',
                                       runtime=True, safety=True)
    max_tilt: float = math.radians(60.0)

    def __post_init__(self) -> None:
        if not (self.max_wheel_speed > 0.0):
            raise ValueError(f'max_wheel_speed must be > 0, got {self.max_wheel_speed}')
        if not (0.0 < self.max_tilt < math.radians(85.0)):
            raise ValueError('max_tilt must be in (0, 85) degrees')


def inertial_to_body(velocity_xy: np.ndarray, yaw: float) -> np.ndarray:
    """Rotates an inertial-frame planar velocity into the body frame (Fig. 8's first block)."""
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy = float(velocity_xy[0]), float(velocity_xy[1])
    return np.array([c * vx + s * vy, -s * vx + c * vy])


class Frame(str, enum.Enum):
    """The frame a velocity command is given in."""

    BODY = 'body'          # cmd_vel: teleop, Nav2 (REP-103)
    INERTIAL = 'inertial'  # cmd_vel_inertial: the paper's input, in the odom frame


@dataclasses.dataclass(frozen=True)
class Command:
    """A desired velocity: (vx, vy, omega) in ``frame``."""

    frame: Frame
    twist: np.ndarray

    def body_twist(self, yaw: Optional[float]) -> np.ndarray:
        """
        Return the command in the body frame (Fig. 8's first block).

        An inertial command is turned with the odometry ``yaw``.

        :raises ValueError: for an inertial command without a yaw.
        """
        if self.frame is Frame.BODY:
            return np.asarray(self.twist, dtype=float)
        if yaw is None:
            raise ValueError('an inertial command needs the odometry yaw')
        body = inertial_to_body(self.twist[:2], yaw)
        return np.array([body[0], body[1], float(self.twist[2])])


def body_to_inertial(velocity_xy: np.ndarray, yaw: float) -> np.ndarray:
    """Rotates a body-frame planar velocity into the inertial frame."""
    return inertial_to_body(velocity_xy, -yaw)


@dataclasses.dataclass(frozen=True)
class ControlOutput:
    """
    One controller update.

    :ivar wheel_speeds: Setpoints, rad/s, shape (2N,), module by module, wheel 1 first.
    :ivar twist: The limited body twist actually commanded (after saturation scaling).
    :ivar saturation: Factor (<= 1) all wheel speeds were scaled by.
    """

    wheel_speeds: np.ndarray
    twist: np.ndarray
    saturation: float


#: The controller's update interval is clipped to this range, s: a stalled or jumping
#: clock must not turn the acceleration limit off (0.1 s) or blow it up (1e-4 s).
UPDATE_INTERVAL_RANGE = (1e-4, 0.1)


def update_interval(last: Optional[float], now: float, nominal: float) -> float:
    """
    Return the interval the acceleration limit spans at an update at time ``now``.

    The time since the last update (``last``), clipped to :data:`UPDATE_INTERVAL_RANGE`;
    the first update after a start or a reset is taken as one ``nominal`` period.  The
    controller node and the headless trial both call this, on the same stamps.
    """
    dt = nominal if last is None else now - last
    return min(max(dt, UPDATE_INTERVAL_RANGE[0]), UPDATE_INTERVAL_RANGE[1])


class AsocController:
    """
    Stateful controller: keeps the last commanded twist for acceleration limiting.

    :param robot: The robot description.
    :param config: Limits and options.
    """

    def __init__(self, robot: RobotDescription, config: ControllerConfig = ControllerConfig()):
        self.robot = robot
        self.config = config
        self.kinematics = AsocKinematics(robot)
        self._last = (0.0, 0.0, 0.0)
        self._limits = tuple((axis.max_velocity, axis.max_acceleration) for axis in
                             (config.linear_x, config.linear_y, config.angular_z))

    def reset(self) -> None:
        """Forgets the last command (the robot is at rest)."""
        self._last = (0.0, 0.0, 0.0)

    def limit(self, twist: np.ndarray, dt: float) -> np.ndarray:
        """
        Velocity then acceleration limits per axis, as ros2_controllers' speed limiter.

        :raises ValueError: on a non-finite twist or dt <= 0.
        """
        return np.array(self._limited(twist, dt))

    def _limited(self, twist, dt: float) -> list:
        values = _checked('twist', twist, (3,))
        if not dt > 0.0:
            raise ValueError(f'dt must be > 0, got {dt}')
        out = []
        for v, (v_max, a_max), prev in zip(values, self._limits, self._last):
            v = v_max if v > v_max else -v_max if v < -v_max else v
            dv = a_max * dt
            out.append(prev + dv if v > prev + dv else prev - dv if v < prev - dv else v)
        return out

    def command(self, command: Command, alpha: np.ndarray, dt: float,
                yaw: Optional[float] = None, beta: Optional[np.ndarray] = None,
                gamma: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Run all of Fig. 8 for one control period.

        The command in its frame, then :meth:`update` (the node and the headless experiments
        both call this).

        :raises ValueError: for an inertial command without a yaw, or bad input.
        """
        return self.update(command.body_twist(yaw), alpha, dt, beta, gamma)

    def update(self, twist: np.ndarray, alpha: np.ndarray, dt: float,
               beta: Optional[np.ndarray] = None,
               gamma: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Fig. 8 from the body twist on: limits, eq 6, eq 9, saturation.

        :param twist: Desired body twist (vx, vy, omega).
        :param alpha: Measured caster headings, shape (N,).
        :param dt: Time since the last update, s (for the acceleration limits).
        :param beta: Axle roll per module, or None (flat).
        :param gamma: Wheel inclination, shape (N, 2), or None (flat).

        :return: The setpoints and the twist they realise.
        """
        # Plain Python floats throughout: with four modules each numpy call costs more than
        # the arithmetic it does (issue 11's 20 us budget for this whole update).
        limited = self._limited(twist, dt)
        n = self.robot.num_modules
        alpha = _checked('alpha', alpha, (n,))
        if self.config.terrain_compensation:
            # Clipped to max_tilt (< the kinematics' MAX_TILT), so eq 9 needs no checks.
            tilt = self.config.max_tilt
            if beta is not None:
                beta = [tilt if b > tilt else -tilt if b < -tilt else b
                        for b in _checked('beta', beta, (n,))]
            if gamma is not None:
                gamma = [tilt if g > tilt else -tilt if g < -tilt else g
                         for g in _checked('gamma', gamma, (n, 2))]
        else:
            beta = gamma = None
        wheels = self.kinematics.wheel_speed_list(limited, alpha, beta, gamma)
        peak = max(map(abs, wheels))
        if peak <= self.config.max_wheel_speed:
            self._last = limited
            # + 0.0 turns -0.0 into 0.0: a zero twist through eq 9 gives zeros of either
            # sign, and equal setpoints must be equal bytes (replay compares bytes).
            return ControlOutput(np.array(wheels) + 0.0, np.array(limited), 1.0)
        scale = self.config.max_wheel_speed / peak
        # Scaling every wheel by the same factor scales the twist: direction kept (eqs linear).
        commanded = [v * scale for v in limited]
        self._last = commanded
        return ControlOutput(np.array(wheels) * scale + 0.0, np.array(commanded), scale)


def _checked(name: str, value, shape: tuple) -> list:
    """Return ``value`` as a flat list of floats after checking its shape and finiteness."""
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f'{name} must have shape {shape}, got {array.shape}')
    values = array.reshape(-1).tolist()
    if not all(map(math.isfinite, values)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return values
