"""
The wheels rolling in 3D: eq 7 with the axles' roll, pitch and yaw (pure numpy).

Eq 7 takes an axle's motion from its wheels' speeds alone, in the body plane.  On rough
terrain the axle also rolls and pitches, and a wheel turning with it moves its centre by
``R`` times that rate without its encoder turning: measured in MuJoCo at sigma 3 cm (seed
0, perfect state, 2026-12-19), an axle centre moved sideways at 11.6 cm/s RMS, correlated
-0.89 with its roll rate.  The odometry's ``rolling`` (the default) fits the body twist to
the link velocities computed here instead (:class:`asoc_ros.twist_fit.TwistFit` on floats);
test/test_rolling.py checks the frames against the D-H chain and the velocities against
MuJoCo's.  A wheel in the air spins with nothing under it; :func:`effort_share` tells the
one on the ground by its drive torque (the odometry's ``wheel_contact``).
"""

from __future__ import annotations

import math
from typing import Optional

from asoc_ros.module_kinematics import finite_array, tilt_array
import numpy as np
from numpy.typing import ArrayLike


def axle_axes(alpha: ArrayLike, beta: Optional[ArrayLike] = None) -> tuple:
    """
    Each axle's axes in the body frame: heading x_a, wheel axis y_a, up z_a, S + (3,) each.

    x_a is alpha's direction in the body plane; beta rolls y_a (towards wheel 2, the left)
    and z_a about it, ``y_a = cos(beta) y_0 + sin(beta) z``, so beta > 0 lowers wheel 1:
    the axle frame of the D-H chain (eq 3; ``test/test_rolling.py`` checks it).
    """
    alpha = finite_array('alpha', alpha)
    beta = tilt_array('beta', beta, alpha.shape)
    c, s, cb, sb = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta)
    zero = np.zeros_like(c)
    return (np.stack([c, s, zero], axis=-1), np.stack([-s * cb, c * cb, sb], axis=-1),
            np.stack([s * sb, -c * sb, cb], axis=-1))


#: A wheel's least share of its axle's motion (an unloaded wheel still turns with it).
MIN_SHARE = 0.025


def effort_share(wheel_effort: ArrayLike) -> np.ndarray:
    """
    Each wheel's share of its axle's rolling, shape (N, 2): its part of the drive torque.

    On rough terrain one wheel of an axle is often off the ground, and its encoder says
    nothing about the ground: measured in MuJoCo at sigma 3 cm (seed 0, 2026-12-20), one
    wheel of an axle was in the air in 30 % of the steps and both in 6 %.  A wheel in the
    air needs only the torque that spins it; the one on the ground carries the traction
    (median |torque| 0.36 against 1.2 N m), but two wheels on the ground share it unevenly
    too.  So each wheel gets ``sqrt|tau| / sum sqrt|tau|`` of its axle, at least
    :data:`MIN_SHARE`, renormalised, and half each when neither drives.  The square root
    is a softer guess than ``|tau|`` itself, which gained as much with the wheels alone but
    made the Kalman IMU velocity worse (doc/paper.md, the ablation; 2026-12-20).
    """
    torque = finite_array('wheel_effort', wheel_effort).reshape(-1, 2).tolist()
    return np.array([axle_shares(t1, t2) for t1, t2 in torque])


def axle_shares(torque_1: float, torque_2: float) -> tuple:
    """Return one axle's two wheel shares from its drive torques (:func:`effort_share`)."""
    return _split(math.sqrt(abs(torque_1)), math.sqrt(abs(torque_2)))


def _split(w1: float, w2: float) -> tuple:
    # Each of two non-negative weights' part of their sum, at least MIN_SHARE, renormalised;
    # half each when both are zero.
    total = w1 + w2
    if not total > 0.0:
        return 0.5, 0.5
    s1, s2 = max(w1 / total, MIN_SHARE), max(w2 / total, MIN_SHARE)
    return s1 / (s1 + s2), s2 / (s1 + s2)


def wheel_loads(axle_force: ArrayLike, l_split: float, wheel_radius: float) -> np.ndarray:
    """
    Each wheel's load from its axle's force sensor, N, shape (N, 2) (wheel 1 on the right).

    The axle hangs on beta, a roll joint about ``x_a`` that carries no torque about it, so
    the ground's forces have no moment about that axis: the lateral force ``F_y``, acting
    ``R`` below the axis, is balanced by the difference of the two loads ``l_split / 2``
    either side of it, ``(N_1 - N_2) l_split / 2 = R F_y``, while ``N_1 + N_2 = F_z``:
    ``N_{1,2} = F_z / 2 +- R F_y / l_split``, at least 0.  ``axle_force`` is the sensor's
    reading in the axle frame (N, 3), the load the axle carries (+z at rest).  The sensor
    also feels the axle's and wheels' own weight and inertia (20 N with both wheels in the
    air, at sigma 4.5 cm), so this is an estimate: test/test_rolling.py measures it
    against MuJoCo's contact forces.
    """
    force = finite_array('axle_force', axle_force).reshape(-1, 3)
    half, lateral = 0.5 * force[:, 2], wheel_radius / l_split * force[:, 1]
    return np.maximum(np.column_stack([half + lateral, half - lateral]), 0.0)


def load_shares(loads: ArrayLike) -> np.ndarray:
    """Return each wheel's share of its axle's rolling (N, 2) as its part of the load."""
    rows = finite_array('loads', loads).reshape(-1, 2).tolist()
    return np.array([_split(max(a, 0.0), max(b, 0.0)) for a, b in rows])


def rolling_link_velocity(alpha: ArrayLike, wheel_omega: ArrayLike, body_rates: ArrayLike,
                          alpha_rate: ArrayLike, beta_rate: ArrayLike, wheel_radius: float,
                          l_offset: float, h: float, beta: Optional[ArrayLike] = None,
                          gamma: Optional[ArrayLike] = None,
                          wheel_share: Optional[ArrayLike] = None,
                          l_split: float = 0.0) -> np.ndarray:
    """
    Eq 7 in 3D: each link's velocity (body x-y) from its wheels rolling without slip.

    Every wheel's centre moves at ``(omega_axle + spin y_a) x R n`` (a wheel rolling
    on the ground, n its contact normal, tilted from z_a by gamma as in Fig. 7), with the
    axle's angular velocity ``omega_axle = omega_body + alpha_dot z + beta_dot x_a`` (the
    gyro and the two joint encoders), and the link, ``l_offset`` ahead of the axle midpoint
    and ``h`` above it, moves with it at ``(omega_body + alpha_dot z) x arm``.  The axle's
    yaw rate is then the gyro's plus alpha's, not the difference of two wheels that may
    slip differently.

    :param alpha: Caster headings, shape (N,).
    :param wheel_omega: Wheel angular speeds, rad/s, shape (N, 2) or (2N,).
    :param body_rates: The body's angular velocity (3,), body frame, rad/s (the gyro).
    :param alpha_rate: alpha_dot per module (N,), rad/s.
    :param beta_rate: beta_dot per module (N,), rad/s.
    :param wheel_radius: R, m.
    :param l_offset: Offset length, m.
    :param h: Height of the alpha joint above the axle, m.
    :param beta: Axle roll (N,), or None.
    :param gamma: Wheel inclination (N, 2), or None.
    :param wheel_share: Each wheel's weight in its axle's midpoint velocity (N, 2), rows
        summing to 1 (:func:`effort_share`), or None for half each.  Each wheel gives the
        midpoint's velocity as its centre's plus the axle's turn about it, so a wheel in
        the air can be left out.
    :param l_split: Wheel split, m (> 0 with ``wheel_share``).

    :return: Link velocities in the body x-y plane, shape (N, 2), m/s.
    """
    alpha = finite_array('alpha', alpha)
    n = alpha.shape[0]
    spin = finite_array('wheel_omega', wheel_omega).reshape(n, 2)
    rates = finite_array('body_rates', body_rates).reshape(3)
    ad = np.broadcast_to(finite_array('alpha_rate', alpha_rate), (n,))
    bd = np.broadcast_to(finite_array('beta_rate', beta_rate), (n,))
    x_a, y_a, z_a = axle_axes(alpha, beta)
    g = tilt_array('gamma', gamma, (n, 2))
    up = np.array([0.0, 0.0, 1.0])
    axle_rate = rates + ad[:, None] * up + bd[:, None] * x_a                     # (N, 3)
    normal = np.cos(g)[..., None] * z_a[:, None] - np.sin(g)[..., None] * x_a[:, None]
    wheel_rate = axle_rate[:, None] + spin[..., None] * y_a[:, None]             # (N, 2, 3)
    centre = np.cross(wheel_rate, wheel_radius * normal)                        # (N, 2, 3)
    if wheel_share is None:
        centre = centre.mean(axis=1)                                            # midpoint
    else:
        if not l_split > 0.0:
            raise ValueError(f'wheel_share needs the wheel split, got l_split = {l_split}')
        share = np.broadcast_to(finite_array('wheel_share', wheel_share), (n, 2))
        # Wheel 1 is on the right (-y_a): the midpoint is at -side * y_a from wheel m.
        side = np.array([-0.5, 0.5]) * l_split
        to_mid = -side[None, :, None] * y_a[:, None, :]
        centre = centre + np.cross(axle_rate[:, None, :], to_mid)
        centre = (share[..., None] * centre).sum(axis=1)
    arm = l_offset * x_a + h * up
    link = centre + np.cross(rates + ad[:, None] * up, arm)
    return link[:, :2]
