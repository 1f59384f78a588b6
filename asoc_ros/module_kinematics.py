"""
One ASOC module's kinematics: the paper's eqs 1-9, vectorised over modules (pure numpy).

Eqs 1-5 are the D-H chain from the body to each wheel, eqs 6-9 the velocities along it;
:mod:`asoc_ros.kinematics` stacks them into the robot-level maps.  The tests
(``test/test_kinematics.py``) check both against geometry built from the D-H chain.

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


def finite_array(name: str, value: ArrayLike) -> np.ndarray:
    """Return ``value`` as a float array; ValueError naming ``name`` if any is not finite."""
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return array


def tilt_array(name: str, value: Optional[ArrayLike], shape: tuple[int, ...]) -> np.ndarray:
    """Return a beta or gamma broadcast to ``shape`` (zeros for None), checked < MAX_TILT."""
    if value is None:
        return np.zeros(shape)
    array = finite_array(name, value)
    if np.any(np.abs(array) >= MAX_TILT):
        raise ValueError(f'|{name}| must be < {np.degrees(MAX_TILT):.0f} deg, got {value!r}')
    try:
        return np.broadcast_to(array, shape)
    except ValueError:
        raise ValueError(f'{name} must have shape {shape}, got {array.shape}') from None


def float_list(value) -> list:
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
    alpha = np.broadcast_to(finite_array('alpha', alpha), (n,))
    beta = tilt_array('beta', beta, (n,))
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
    twist = finite_array('twist', twist)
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
    alpha = finite_array('alpha', alpha)
    shape = alpha.shape
    beta = tilt_array('beta', beta, shape)
    k = l_offset / (l_split * np.cos(beta))
    c, s = np.cos(alpha), np.sin(alpha)
    jac = np.empty(shape + (2, 2))
    jac[..., 0, 0] = 0.5 * c - k * s
    jac[..., 0, 1] = 0.5 * c + k * s
    jac[..., 1, 0] = 0.5 * s + k * c
    jac[..., 1, 1] = 0.5 * s - k * c
    if gamma is not None:
        jac = jac * np.cos(tilt_array('gamma', gamma, shape + (2,)))[..., None, :]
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
    return np.einsum('...ij,...j->...i', jac, finite_array('wheel_v', wheel_v))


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
    alpha = finite_array('alpha', alpha)
    link_v = finite_array('link_v', link_v)
    shape = alpha.shape
    half_split = 0.5 * l_split * np.cos(tilt_array('beta', beta, shape)) / l_offset
    wheel_v = _inverse(alpha, link_v[..., 0], link_v[..., 1], half_split)
    if gamma is not None:
        wheel_v = wheel_v / np.cos(tilt_array('gamma', gamma, shape + (2,)))
    return wheel_v


def axle_yaw_rate(wheel_v: ArrayLike, l_split: float,
                  beta: Optional[ArrayLike] = None,
                  gamma: Optional[ArrayLike] = None) -> np.ndarray:
    """
    Yaw rate of each axle in the world, ``(V1 cos g1 - V2 cos g2) / (l_split cos beta)``.

    The caster joint rate is ``alpha_dot = axle_yaw_rate - body yaw rate``.
    """
    wheel_v = finite_array('wheel_v', wheel_v)
    shape = wheel_v.shape[:-1]
    horizontal = wheel_v * np.cos(tilt_array('gamma', gamma, wheel_v.shape))
    return (horizontal[..., 0] - horizontal[..., 1]) / (
        l_split * np.cos(tilt_array('beta', beta, shape)))
