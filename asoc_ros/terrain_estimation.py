"""
Terrain inclination from the axle force/torque sensors (pure numpy, no rclpy).

The paper suggests estimating terrain inclination "via axle-mounted force sensors (to
measure wheel-terrain interaction normal force direction)".  The force an axle carries is
the wheels' contact force less the weight of the axle and wheels.  The contact force is
the normal force N along the terrain normal plus the traction T along the wheels'
forward direction; T is known from the drive torques (T = sum(tau) / R).  In the axle
frame's x-z plane (x = caster heading, z normal to the axle) the contact force is the
vector (T, N) rotated by the inclination, so

    gamma' = atan2(C_z, C_x) - atan2(N, T),   N = sqrt(C_x^2 + C_z^2 - T^2).

gamma' is measured from the axle's x axis, which lies in the body plane; the angle to
the body x-y plane is ``asin(sin gamma' cos beta)``.  One sensor per axle sees the sum of
both wheels, so both wheels of a module get the module's estimate.  beta itself is the
axle roll joint, read from the joint encoders.
"""

from __future__ import annotations

import dataclasses
import math

from asoc_ros.geometry import quat_to_matrix
from asoc_ros.params import param
from asoc_ros.robot_description import RobotDescription
import numpy as np

GRAVITY = 9.81


@dataclasses.dataclass(frozen=True)
class TerrainEstimatorConfig:
    """
    Parameters of the force-sensor terrain estimator.

    :ivar time_constant: First-order low-pass on the estimate, s (0 = none).
    :ivar min_normal_force: Below this contact force (N) a module is taken as airborne and
        its estimate is held.
    :ivar max_angle: Estimates are clipped to +-this, rad.
    """

    time_constant: float = param(0.05, 'low-pass time constant, s', 0.0, 10.0)
    min_normal_force: float = param(3.0, 'below this a module is airborne, N', 0.0, 1e4)
    max_angle: float = math.radians(60.0)

    def __post_init__(self) -> None:
        if not (self.time_constant >= 0.0 and self.min_normal_force >= 0.0
                and 0.0 < self.max_angle < math.pi / 2):
            raise ValueError('time_constant >= 0, min_normal_force >= 0, 0 < max_angle < 90 deg')


class TerrainEstimator:
    """
    Per-module wheel inclination gamma from axle wrenches, wheel torques and the IMU.

    :param robot: The robot description (masses below the sensors, wheel radius).
    :param config: Filter options.
    """

    def __init__(self, robot: RobotDescription,
                 config: TerrainEstimatorConfig = TerrainEstimatorConfig()) -> None:
        self.robot = robot
        self.config = config
        self.gamma = np.zeros((robot.num_modules, 2))
        self.normal_force = np.zeros(robot.num_modules)

    def reset(self) -> None:
        self.gamma[:] = 0.0

    def update(self, axle_force: np.ndarray, wheel_effort: np.ndarray, alpha: np.ndarray,
               beta: np.ndarray, body_orientation, dt: float) -> np.ndarray:
        """
        One estimate.

        :param axle_force: Load each axle carries, in its axle frame, shape (N, 3), N.
        :param wheel_effort: Drive torques (2N,), N m.
        :param alpha: Caster headings (N,), rad.
        :param beta: Axle roll (N,), rad.
        :param body_orientation: Body quaternion w-x-y-z (IMU), for the gravity direction.
        :param dt: Time since the last update, s.

        :return: gamma, shape (N, 2), rad (a copy).

        :raises ValueError: on wrong shapes or non-finite values (the estimate is kept).
        """
        n = self.robot.num_modules
        force = np.asarray(axle_force, dtype=float)
        effort = np.asarray(wheel_effort, dtype=float).reshape(-1)
        alpha = np.asarray(alpha, dtype=float)
        beta = np.asarray(beta, dtype=float)
        quat = np.asarray(body_orientation, dtype=float)
        if force.shape != (n, 3) or effort.size != 2 * n or alpha.shape != (n,) \
                or beta.shape != (n,) or quat.shape != (4,):
            raise ValueError('terrain estimator input has the wrong shape')
        if not all(np.all(np.isfinite(a)) for a in (force, effort, alpha, beta, quat)) \
                or not dt > 0.0:
            raise ValueError('terrain estimator input must be finite with dt > 0')
        body = quat_to_matrix(quat / np.linalg.norm(quat))
        gravity_body = body.T @ np.array([0.0, 0.0, -GRAVITY])
        ca, sa, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
        # Axle axes in the body frame: x = heading, y = Rx(beta) of the left normal, z.
        x_ax = np.stack([ca, sa, np.zeros(n)], -1)
        y_ax = np.stack([-sa * cb, ca * cb, sb * np.ones(n)], -1)
        z_ax = np.stack([sa * sb, -ca * sb, cb], -1)
        g_axle = np.stack([x_ax @ gravity_body, y_ax @ gravity_body, z_ax @ gravity_body], -1)
        contact = force - self.robot.unsprung_mass_per_module * g_axle
        traction = effort.reshape(n, 2).sum(axis=1) / self.robot.wheel_radius
        cx, cz = contact[:, 0], contact[:, 2]
        magnitude2 = cx ** 2 + cz ** 2
        normal = np.sqrt(np.maximum(magnitude2 - traction ** 2, 0.0))
        self.normal_force = normal
        incl = np.arctan2(cz, cx) - np.arctan2(normal, traction)
        incl = np.arcsin(np.clip(np.sin(incl) * cb, -1.0, 1.0))
        incl = np.clip(incl, -self.config.max_angle, self.config.max_angle)
        loaded = normal > self.config.min_normal_force
        tc = self.config.time_constant
        weight = 1.0 if tc == 0.0 else dt / (tc + dt)
        new = self.gamma[:, 0] + weight * (incl - self.gamma[:, 0])
        self.gamma[loaded] = new[loaded, None]
        return self.gamma.copy()
