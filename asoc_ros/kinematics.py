"""
The robot's kinematics: the body twist and the 2N wheel speeds (eqs 6-9, pure numpy).

:mod:`asoc_ros.module_kinematics` holds one module's equations (the D-H chain of eqs 1-5,
eqs 6-9 and the corrections to the printed ones); this stacks them over the modules:
wheel speeds for a twist (eq 8/9, on floats for the controller's hot path), the twist from
measured wheel speeds by least squares with its slip residual (eq 9 read forwards, the
odometry's), and the caster rates.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

from asoc_ros.module_kinematics import (
    axle_yaw_rate, finite_array, float_list, MAX_TILT, module_angles, module_forward,
    tilt_array
)
from asoc_ros.robot_description import RobotDescription
from asoc_ros.rolling import effort_share, rolling_link_velocity
import numpy as np
from numpy.typing import ArrayLike


@dataclasses.dataclass(frozen=True)
class OdometrySolution:
    """
    Body twist recovered from wheel speeds by least squares.

    :ivar twist: ``(vx, vy, omega)`` in the body frame.
    :ivar residual: Per-module link-velocity residual (measured minus rigid-body fit),
        shape (N, 2), m/s.  Non-zero only when the wheels disagree with one rigid
        body motion: wheel slip, a wrong alpha, or a wrong terrain angle.
    :ivar slip: RMS of the residual over all link velocity components, m/s.
    """

    twist: np.ndarray
    residual: np.ndarray
    slip: float


class AsocKinematics:
    """
    Robot-level maps between the body twist and the 2N wheel angular speeds.

    The body-to-link map of eq 6 is constant, so its pseudo-inverse is computed once and
    every call is a few small numpy operations.

    :param robot: The robot description.
    """

    def __init__(self, robot: RobotDescription) -> None:
        self.robot = robot
        self.zeta = module_angles(robot.num_modules)
        r = robot.body_radius
        # Stacked eq 6: x_links (2N) = A @ twist.
        a = np.zeros((robot.num_modules, 2, 3))
        a[:, 0, 0] = 1.0
        a[:, 1, 1] = 1.0
        a[:, 0, 2] = -r * np.sin(self.zeta)
        a[:, 1, 2] = r * np.cos(self.zeta)
        self.link_map = a.reshape(-1, 3)
        self._link_map_pinv = np.linalg.pinv(self.link_map)
        self._half_split = 0.5 * robot.l_split / robot.l_offset
        # Eq 6's lever arm of each module, as floats for wheel_speed_list.
        self._arms = tuple(zip(a[:, 0, 2].tolist(), a[:, 1, 2].tolist()))

    def _angles(self, alpha, beta, gamma):
        n = self.robot.num_modules
        alpha = finite_array('alpha', alpha)
        if alpha.shape != (n,):
            raise ValueError(f'alpha must have shape ({n},), got {alpha.shape}')
        return (alpha, None if beta is None else tilt_array('beta', beta, (n,)),
                None if gamma is None else tilt_array('gamma', gamma, (n, 2)))

    def wheel_speeds(self, twist: ArrayLike, alpha: ArrayLike,
                     beta: Optional[ArrayLike] = None,
                     gamma: Optional[ArrayLike] = None) -> np.ndarray:
        """
        Eqs 6 and 9: wheel angular speeds (rad/s) that produce a body twist.

        :param twist: ``(vx, vy, omega)`` in the body frame.
        :param alpha: Measured caster headings, shape (N,).
        :param beta: Axle roll per module, shape (N,), or None (flat).
        :param gamma: Wheel inclination, shape (N, 2), or None (flat).

        :return: Shape (N, 2): ``[module][wheel]``, wheel 1 first.
        """
        # The hot path of the controller (about 10 us): a few whole-array checks instead of
        # module_inverse's per-argument ones, then the same closed form on all modules.
        n = self.robot.num_modules
        twist = np.asarray(twist, dtype=float)
        alpha = np.asarray(alpha, dtype=float)
        if twist.shape != (3,):
            raise ValueError(f'twist must have shape (3,), got {twist.shape}')
        if alpha.shape != (n,):
            raise ValueError(f'alpha must have shape ({n},), got {alpha.shape}')
        # One finiteness test for both: a NaN or inf anywhere makes the sum of squares
        # non-finite (so does a component beyond 1e150, which no twist or angle is).
        if not math.isfinite(float(twist @ twist) + float(alpha @ alpha)):
            raise ValueError(f'twist and alpha must be finite, got {twist!r}, {alpha!r}')
        if beta is not None:
            beta = self._checked_tilt('beta', beta, (n,))
        if gamma is not None:
            gamma = self._checked_tilt('gamma', gamma, (n, 2))
        return self.wheel_speeds_checked(twist, alpha, beta, gamma)

    def wheel_speeds_checked(self, twist, alpha, beta=None, gamma=None) -> np.ndarray:
        """
        Return :meth:`wheel_speeds` of arguments the caller has already checked.

        Sequences of floats (or float arrays) of the right shapes, finite, tilts under
        ``MAX_TILT``.
        """
        return np.array(self.wheel_speed_list(twist, alpha, beta, gamma)).reshape(-1, 2)

    def wheel_speed_list(self, twist, alpha, beta=None, gamma=None) -> list:
        """
        Return :meth:`wheel_speeds_checked` as a flat list of 2N floats, wheel 1 first.

        The controller checks (and clips) its inputs once and calls this.
        """
        # Plain floats, module by module: for a handful of modules every numpy call (about
        # 1 us each) costs more than the arithmetic it does.  math.cos and math.sin give
        # numpy's bits on this machine; the test compares this loop with module_inverse.
        vx, vy, omega = float_list(twist)
        betas = None if beta is None else float_list(beta)
        gammas = None if gamma is None else float_list(gamma)
        radius, half_split = self.robot.wheel_radius, self._half_split
        out = []
        for i, (a, (arm_x, arm_y)) in enumerate(zip(float_list(alpha), self._arms)):
            x, y = vx + omega * arm_x, vy + omega * arm_y  # eq 6
            c, s = math.cos(a), math.sin(a)
            along = c * x + s * y  # eq 9's closed form, see module_kinematics._inverse
            across = (half_split if betas is None else half_split * math.cos(betas[i])) * (
                c * y - s * x)
            v1, v2 = along + across, along - across
            if gammas is not None:
                v1, v2 = v1 / math.cos(gammas[2 * i]), v2 / math.cos(gammas[2 * i + 1])
            out += (v1 / radius, v2 / radius)  # division: the same bits as eq 9 by hand
        return out

    @staticmethod
    def _checked_tilt(name, value, shape):
        array = np.asarray(value, dtype=float)
        if array.shape != shape:
            raise ValueError(f'{name} must have shape {shape}, got {array.shape}')
        # One reduction: NaN fails every comparison, so it fails this one too.
        if not np.abs(array).max() < MAX_TILT:
            if not np.isfinite(array).all():
                raise ValueError(f'{name} must be finite, got {value!r}')
            raise ValueError(f'|{name}| must be < {np.degrees(MAX_TILT):.0f} deg, got {value!r}')
        return array

    def body_twist(self, wheel_speeds: ArrayLike, alpha: ArrayLike,
                   beta: Optional[ArrayLike] = None,
                   gamma: Optional[ArrayLike] = None,
                   robust_scale: float = 0.0,
                   weights: Optional[ArrayLike] = None,
                   rates: Optional[tuple] = None,
                   wheel_effort: Optional[ArrayLike] = None,
                   wheel_share: Optional[ArrayLike] = None) -> OdometrySolution:
        """
        Eq 7/9 forwards, then eq 6 inverted by least squares (odometry).

        :param wheel_speeds: Measured wheel angular speeds, shape (N, 2) or (2N,), rad/s.
        :param alpha: Measured caster headings, shape (N,).
        :param beta: Axle roll per module, or None.
        :param gamma: Wheel inclination, shape (N, 2), or None.
        :param robust_scale: 0 for plain least squares; else the residual (m/s) at which a
            module's weight halves in an iteratively re-weighted solution.  ``slip``
            is always the plain least-squares residual.
        :param weights: Prior weight of each module (N,), e.g. from its wheel load; None
            weighs all alike.
        :param rates: ``(body_rates (3,), alpha_rate (N,), beta_rate (N,))``: the links'
            velocities from the wheels rolling in 3D
            (:func:`~asoc_ros.rolling.rolling_link_velocity`), not eq 7's plane.
        :param wheel_effort: With ``rates``: the wheels' drive torques (2N,), N m; each
            wheel counts in its axle's motion by its share of them
            (:func:`~asoc_ros.rolling.effort_share`: a wheel in the air drives nothing).
        :param wheel_share: With ``rates``: each wheel's share of its axle's motion (N, 2),
            rows summing to 1, in place of the torque's (e.g.
            :func:`~asoc_ros.rolling.load_shares`).

        :return: The twist and the slip residual; see :class:`OdometrySolution`.
        """
        alpha, beta, gamma = self._angles(alpha, beta, gamma)
        n = self.robot.num_modules
        omega = finite_array('wheel_speeds', wheel_speeds)
        if omega.size != 2 * n:
            raise ValueError(f'wheel_speeds must have {2 * n} values, got {omega.size}')
        r = self.robot
        if rates is None:
            links = module_forward(alpha, omega.reshape(n, 2) * r.wheel_radius,
                                   r.l_offset, r.l_split, beta, gamma).reshape(-1)
        else:
            share = wheel_share
            if share is None and wheel_effort is not None:
                share = effort_share(wheel_effort)
            links = rolling_link_velocity(alpha, omega, *rates, r.wheel_radius, r.l_offset,
                                          r.h, beta, gamma, share, r.l_split).reshape(-1)
        twist = self._link_map_pinv @ links
        residual = links - self.link_map @ twist
        slip = float(np.sqrt(np.mean(residual ** 2)))
        prior = np.ones(n)
        if weights is not None:
            prior = finite_array('weights', weights).reshape(n)
            if np.any(prior < 0.0) or prior.sum() <= 0.0:
                raise ValueError('weights must be >= 0 and not all zero')
        if (robust_scale > 0.0 and slip > 0.0) or weights is not None:
            # A slipping or airborne module disagrees with the others: re-weight each
            # module by a Cauchy weight of its residual and solve again (two IRLS passes).
            for _ in range(2 if robust_scale > 0.0 else 1):
                norm2 = np.sum(residual.reshape(n, 2) ** 2, axis=1)
                cauchy = 1.0 / (1.0 + norm2 / robust_scale ** 2) if robust_scale > 0 else 1.0
                w = np.repeat(np.maximum(prior * cauchy, 1e-9), 2)
                aw = self.link_map * w[:, None]
                twist = np.linalg.solve(self.link_map.T @ aw, aw.T @ links)
                residual = links - self.link_map @ twist
        return OdometrySolution(twist, residual.reshape(n, 2), slip)

    def alpha_rates(self, twist: ArrayLike, wheel_speeds: ArrayLike,
                    beta: Optional[ArrayLike] = None,
                    gamma: Optional[ArrayLike] = None) -> np.ndarray:
        """Caster joint rates alpha_dot (rad/s) implied by a twist and wheel speeds."""
        r = self.robot
        v = finite_array('wheel_speeds', wheel_speeds).reshape(r.num_modules, 2) * r.wheel_radius
        return axle_yaw_rate(v, r.l_split, beta, gamma) - finite_array('twist', twist)[2]
