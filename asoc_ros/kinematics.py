"""
ASOC robot kinematics: the paper's eqs 1-9, vectorised over modules (pure numpy).

Longer than 350 lines because eqs 1-9 are one chain (each equation's function is short
and uses the ones before it); the tests check it against geometry built from the D-H
chain, which is easiest to follow in one file.

Conventions (REP-103: x forward, y left, z up, angles counter-clockwise):

* Module n sits at ``zeta_n = 2*pi*(n-1)/N`` on radius r (Table I, joint 1).
* ``alpha_n`` is the caster heading **in the body frame**: the direction of positive
  wheel speed, which is also the direction from the axle midpoint to the alpha axis
  (the alpha axis leads, as the paper says the casters settle "with the alpha axis in
  front").  This is the angle eq 7 needs, because eq 6 gives the link velocity in the
  body frame.  Eqs 1-2 instead measure the joint angle in the module frame 2_n and,
  through the printed ``-(alpha + pi/2)``, clockwise; the D-H joint variable is
  therefore ``alpha_dh = zeta_n - alpha_n`` (see :func:`dh_joint_angle`).
* Wheel 1 of a module is on the right of the rolling direction, wheel 2 on the left.
  Eq 7 (positive V1 - V2 pushes the link to the left of alpha) requires this order;
  eq 4's ``(-1)^m`` would put wheel 1 on the left, so the chain below uses
  ``(-1)^(m+1)``.
* ``beta_n`` rolls the axle about the offset link; beta > 0 lowers wheel 1.
  ``gamma_{n,m}`` is the angle between wheel (n, m)'s forward motion and the body x-y
  plane (Fig. 7).
* Wheel speeds are angular, rad/s, with ``V = R * omega`` (eq 8's text).

Corrections to the printed equations, each proven by a test in
``test/test_kinematics.py``:

* Eq 1 prints the translation (r, 0, 0); a standard D-H link with a = r and
  zeta = 2*pi*(n-1)/N puts the module at r*(cos zeta, sin zeta, 0), as eq 6 also assumes.
* Eq 2 puts frame 3 at +h; the text says the frame is h *below* the body, so d_2 = -h.
* Eq 6 prints the rotational term as ``phi_dot * r * [cos zeta, sin zeta]`` (radial);
  the velocity of a point at r*(cos zeta, sin zeta) on a body yawing at phi_dot is
  ``phi_dot * r * [-sin zeta, cos zeta]`` (tangential).  :func:`link_velocity` uses the
  latter; the rigid-body test fails with the printed form.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

from asoc_ros.robot_description import RobotDescription
import numpy as np
from numpy.typing import ArrayLike

#: Sign of wheel m's offset along the axle (x4) in eq 4, corrected: index 0 is wheel 1.
WHEEL_SIDE = np.array([1.0, -1.0])
#: |beta| and |gamma| at or beyond this are rejected (cos -> 0 makes eq 9 singular).
MAX_TILT = np.radians(85.0)


def module_angles(num_modules: int) -> np.ndarray:
    """Return module placement angles zeta_n = 2*pi*(n-1)/N (Table I, joint 1), shape (N,)."""
    return 2.0 * np.pi * np.arange(num_modules) / num_modules


def _finite(name: str, value: ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return array


def _tilt(name: str, value: Optional[ArrayLike], shape: tuple[int, ...]) -> np.ndarray:
    if value is None:
        return np.zeros(shape)
    array = _finite(name, value)
    if np.any(np.abs(array) >= MAX_TILT):
        raise ValueError(f'|{name}| must be < {np.degrees(MAX_TILT):.0f} deg, got {value!r}')
    try:
        return np.broadcast_to(array, shape)
    except ValueError:
        raise ValueError(f'{name} must have shape {shape}, got {array.shape}') from None


def _floats(value) -> list:
    """Return a flat list of Python floats (the hot paths' cheapest form for a few values)."""
    if isinstance(value, np.ndarray):
        return value.ravel().tolist()
    return value if isinstance(value, list) else [float(v) for v in value]


# --------------------------------------------------------------------------- eqs 1-5

def dh_transform(d: ArrayLike, zeta: ArrayLike, a: ArrayLike, xi: ArrayLike) -> np.ndarray:
    """
    One Denavit-Hartenberg link, ``Rz(zeta) Tz(d) Tx(a) Rx(xi)`` (Table I's columns).

    :param d: Offset along the previous z axis.
    :param zeta: Joint angle about the previous z axis.
    :param a: Length along the new x axis.
    :param xi: Twist about the new x axis.

    :return: Homogeneous transforms of shape ``broadcast(d, zeta, a, xi).shape + (4, 4)``.
    """
    d, zeta, a, xi = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (d, zeta, a, xi)))
    ct, st, ca, sa = np.cos(zeta), np.sin(zeta), np.cos(xi), np.sin(xi)
    out = np.zeros(d.shape + (4, 4))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2], out[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    out[..., 2, 1], out[..., 2, 2], out[..., 2, 3] = sa, ca, d
    out[..., 3, 3] = 1.0
    return out


def dh_joint_angle(zeta: ArrayLike, alpha: ArrayLike) -> np.ndarray:
    """Joint variable of eq 2 (module frame, clockwise) for a body-frame heading alpha."""
    return np.asarray(zeta) - np.asarray(alpha)


@dataclasses.dataclass(frozen=True)
class ModuleChain:
    """
    The D-H chain of every module, each transform mapping child to parent coordinates.

    :ivar body_to_base: T_1^{2_n}, eq 1, shape (N, 4, 4).
    :ivar base_to_link: T_2^{3_n}, eq 2, shape (N, 4, 4).
    :ivar link_to_axle: T_3^{4_n}, eq 3, shape (N, 4, 4).
    :ivar axle_to_wheel: T_4^{5_{n,m}}, eq 4, shape (2, 4, 4) (the same for every module).
    :ivar body_to_wheel: T_1^{5_{n,m}}, eq 5, shape (N, 2, 4, 4).
    """

    body_to_base: np.ndarray
    base_to_link: np.ndarray
    link_to_axle: np.ndarray
    axle_to_wheel: np.ndarray
    body_to_wheel: np.ndarray

    @property
    def body_to_axle(self) -> np.ndarray:
        """T_1^{4_n}: axle-midpoint frames in the body frame, shape (N, 4, 4)."""
        return self.body_to_base @ self.base_to_link @ self.link_to_axle


def module_chain(robot: RobotDescription, alpha: ArrayLike,
                 beta: Optional[ArrayLike] = None) -> ModuleChain:
    """
    Composes Table I / eqs 1-5 for every module (eq 5: T1^5 = T1^2 T2^3 T3^4 T4^5).

    :param robot: The robot description.
    :param alpha: Caster headings in the body frame, shape (N,).
    :param beta: Axle roll angles, shape (N,); zero when None.

    :return: The chain of transforms; see :class:`ModuleChain`.
    """
    n = robot.num_modules
    zeta = module_angles(n)
    alpha = np.broadcast_to(_finite('alpha', alpha), (n,))
    beta = _tilt('beta', beta, (n,))
    t12 = dh_transform(0.0, zeta, robot.body_radius, 0.0)
    t23 = dh_transform(-robot.h, -(dh_joint_angle(zeta, alpha) + np.pi / 2), 0.0, np.pi / 2)
    t34 = dh_transform(robot.l_offset, -beta, 0.0, 0.0)
    t45 = dh_transform(0.0, 0.0, WHEEL_SIDE * robot.l_split / 2.0, 0.0)
    t15 = (t12 @ t23 @ t34)[:, None] @ t45[None]
    return ModuleChain(t12, t23, t34, t45, t15)


# --------------------------------------------------------------------------- eqs 6-9

def link_velocity(robot: RobotDescription, twist: ArrayLike) -> np.ndarray:
    """
    Eq 6 (corrected): planar velocity of every module's alpha axis from the body twist.

    ``x_link_n = x_body + phi_dot * r * [-sin zeta_n, cos zeta_n]``; the paper prints the
    radial ``[cos, sin]``, which is not the velocity of a point on a yawing body.

    :param robot: The robot description.
    :param twist: ``(vx, vy, omega)`` in the body frame, shape (..., 3).

    :return: Link velocities in the body frame, shape (..., N, 2).
    """
    twist = _finite('twist', twist)
    if twist.shape[-1:] != (3,):
        raise ValueError(f'twist must have shape (..., 3), got {twist.shape}')
    zeta = module_angles(robot.num_modules)
    vx, vy, omega = twist[..., 0, None], twist[..., 1, None], twist[..., 2, None]
    r = robot.body_radius
    return np.stack([vx - omega * r * np.sin(zeta), vy + omega * r * np.cos(zeta)], axis=-1)


def module_jacobian(alpha: ArrayLike, l_offset: float, l_split: float,
                    beta: Optional[ArrayLike] = None,
                    gamma: Optional[ArrayLike] = None) -> np.ndarray:
    """
    Eq 7 / eq 9 matrix J with ``x_link = J @ [V1, V2]`` (V: wheel forward speeds).

    With beta the split is the effective ``l_split * cos(beta)`` (Fig. 5); with gamma
    each column is scaled by ``cos(gamma_m)``, the projection of the wheel's velocity onto
    the body x-y plane (Fig. 7).  Eq 9 is the inverse of this matrix.

    :param alpha: Caster headings, any shape S.
    :param l_offset: Offset length.
    :param l_split: Wheel split.
    :param beta: Axle roll, broadcastable to S, or None for flat.
    :param gamma: Wheel inclination, broadcastable to S + (2,), or None for flat.

    :return: Shape S + (2, 2).
    """
    alpha = _finite('alpha', alpha)
    shape = alpha.shape
    beta = _tilt('beta', beta, shape)
    k = l_offset / (l_split * np.cos(beta))
    c, s = np.cos(alpha), np.sin(alpha)
    jac = np.empty(shape + (2, 2))
    jac[..., 0, 0] = 0.5 * c - k * s
    jac[..., 0, 1] = 0.5 * c + k * s
    jac[..., 1, 0] = 0.5 * s + k * c
    jac[..., 1, 1] = 0.5 * s - k * c
    if gamma is not None:
        jac = jac * np.cos(_tilt('gamma', gamma, shape + (2,)))[..., None, :]
    return jac


def module_forward(alpha: ArrayLike, wheel_v: ArrayLike, l_offset: float, l_split: float,
                   beta: Optional[ArrayLike] = None,
                   gamma: Optional[ArrayLike] = None) -> np.ndarray:
    """
    Eq 7 (eq 9 read forwards): link velocity from the two wheels' forward speeds.

    :param alpha: Caster headings, shape S.
    :param wheel_v: Wheel forward speeds ``[V1, V2]`` in m/s, shape S + (2,).
    :param l_offset: Offset length.
    :param l_split: Wheel split.
    :param beta: Axle roll, or None.
    :param gamma: Wheel inclination, shape S + (2,), or None.

    :return: Link velocities, shape S + (2,).
    """
    jac = module_jacobian(alpha, l_offset, l_split, beta, gamma)
    return np.einsum('...ij,...j->...i', jac, _finite('wheel_v', wheel_v))


def _inverse(alpha, x, y, half_split):
    """
    Eq 7/9 inverted in closed form (det = -l_offset / l_split_eff).

    The mean wheel speed is the link velocity along the caster heading g, the difference
    carries its normal part n: ``V_1,2 = g . x_link +- (l_split_eff / 2 l_offset) n . x_link``.
    ``half_split`` is ``l_split_eff / (2 l_offset)``.  Returns shape S + (2,).
    """
    c, s = np.cos(alpha), np.sin(alpha)
    along = c * x + s * y
    across = half_split * (c * y - s * x)
    return np.stack([along + across, along - across], axis=-1)


def module_inverse(alpha: ArrayLike, link_v: ArrayLike, l_offset: float, l_split: float,
                   beta: Optional[ArrayLike] = None,
                   gamma: Optional[ArrayLike] = None) -> np.ndarray:
    """
    Eq 8 (flat) and eq 9 (rough terrain): wheel forward speeds for a link velocity.

    Uses the closed-form inverse: ``det J = -l_offset / (l_split cos beta)``, never zero,
    so an ASOC module can produce any planar link velocity at any alpha (paper §II), and
    ``V_1,2 = g . x_link +- (l_split cos beta / 2 l_offset) n . x_link`` with g the caster
    heading and n its left normal.

    :param alpha: Caster headings, shape S.
    :param link_v: Desired link velocities, shape S + (2,).
    :param l_offset: Offset length.
    :param l_split: Wheel split.
    :param beta: Axle roll, or None.
    :param gamma: Wheel inclination, shape S + (2,), or None.

    :return: ``[V1, V2]`` in m/s, shape S + (2,).
    """
    alpha = _finite('alpha', alpha)
    link_v = _finite('link_v', link_v)
    shape = alpha.shape
    half_split = 0.5 * l_split * np.cos(_tilt('beta', beta, shape)) / l_offset
    wheel_v = _inverse(alpha, link_v[..., 0], link_v[..., 1], half_split)
    if gamma is not None:
        wheel_v = wheel_v / np.cos(_tilt('gamma', gamma, shape + (2,)))
    return wheel_v


def axle_yaw_rate(wheel_v: ArrayLike, l_split: float,
                  beta: Optional[ArrayLike] = None,
                  gamma: Optional[ArrayLike] = None) -> np.ndarray:
    """
    Yaw rate of each axle in the world, ``(V1 cos g1 - V2 cos g2) / (l_split cos beta)``.

    The caster joint rate is ``alpha_dot = axle_yaw_rate - body yaw rate``.
    """
    wheel_v = _finite('wheel_v', wheel_v)
    shape = wheel_v.shape[:-1]
    horizontal = wheel_v * np.cos(_tilt('gamma', gamma, wheel_v.shape))
    return (horizontal[..., 0] - horizontal[..., 1]) / (
        l_split * np.cos(_tilt('beta', beta, shape)))


# --------------------------------------------------------------------------- robot level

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
        alpha = _finite('alpha', alpha)
        if alpha.shape != (n,):
            raise ValueError(f'alpha must have shape ({n},), got {alpha.shape}')
        return (alpha, None if beta is None else _tilt('beta', beta, (n,)),
                None if gamma is None else _tilt('gamma', gamma, (n, 2)))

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
        vx, vy, omega = _floats(twist)
        betas = None if beta is None else _floats(beta)
        gammas = None if gamma is None else _floats(gamma)
        radius, half_split = self.robot.wheel_radius, self._half_split
        out = []
        for i, (a, (arm_x, arm_y)) in enumerate(zip(_floats(alpha), self._arms)):
            x, y = vx + omega * arm_x, vy + omega * arm_y  # eq 6
            c, s = math.cos(a), math.sin(a)
            along = c * x + s * y  # eq 9's closed form, see _inverse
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
                   weights: Optional[ArrayLike] = None) -> OdometrySolution:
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

        :return: The twist and the slip residual; see :class:`OdometrySolution`.
        """
        alpha, beta, gamma = self._angles(alpha, beta, gamma)
        n = self.robot.num_modules
        omega = _finite('wheel_speeds', wheel_speeds)
        if omega.size != 2 * n:
            raise ValueError(f'wheel_speeds must have {2 * n} values, got {omega.size}')
        r = self.robot
        links = module_forward(alpha, omega.reshape(n, 2) * r.wheel_radius,
                               r.l_offset, r.l_split, beta, gamma).reshape(-1)
        twist = self._link_map_pinv @ links
        residual = links - self.link_map @ twist
        slip = float(np.sqrt(np.mean(residual ** 2)))
        prior = np.ones(n)
        if weights is not None:
            prior = _finite('weights', weights).reshape(n)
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
        v = _finite('wheel_speeds', wheel_speeds).reshape(r.num_modules, 2) * r.wheel_radius
        return axle_yaw_rate(v, r.l_split, beta, gamma) - _finite('twist', twist)[2]
