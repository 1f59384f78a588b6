"""
The odometry's body twist from wheel speeds, in plain floats (eq 7 forwards, eq 6 inverted).

:meth:`asoc_ros.kinematics.AsocKinematics.body_twist` states the fit with numpy and is
the reference ``test/test_twist_fit.py`` compares this with.  For a handful of modules its
forty-odd numpy calls (about 1 us each) cost far more than the arithmetic: it took 308 us
of the odometry's 562 us per joint state in a lockstep run (2026-12-18).  This is the
same least squares written out: eq 6's stacked map ``x_links = A @ twist`` has rows
``[1, 0, ax_n]`` and ``[0, 1, ay_n]`` per module (``(ax_n, ay_n)`` the module's lever arm
``r * (-sin zeta_n, cos zeta_n)``), so the weighted normal equations are a 3 x 3 system
that eliminates to one division for the yaw rate.
"""

from __future__ import annotations

import math

from asoc_ros.kinematics import AsocKinematics, OdometrySolution
from asoc_ros.module_kinematics import MAX_TILT
from asoc_ros.rolling import axle_shares
import numpy as np


def _flat(name: str, value, size: int) -> list:
    # A flat list of floats of the given length, finite (one sum of squares tests them all).
    floats = value.ravel().tolist() if isinstance(value, np.ndarray) else \
        [float(v) for v in np.ravel(value)]
    if len(floats) != size:
        raise ValueError(f'{name} must have {size} values, got {len(floats)}')
    if not math.isfinite(math.fsum(v * v for v in floats)):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return floats


def _tilts(name: str, value, size: int) -> list:
    floats = _flat(name, value, size)
    if not max(abs(v) for v in floats) < MAX_TILT:
        raise ValueError(f'|{name}| must be < {math.degrees(MAX_TILT):.0f} deg, got {value!r}')
    return floats


class TwistFit:
    """
    :meth:`AsocKinematics.body_twist` for one robot, on floats.

    :param kinematics: The robot's kinematics (its lever arms and geometry).
    """

    def __init__(self, kinematics: AsocKinematics) -> None:
        robot = kinematics.robot
        self.n = robot.num_modules
        self._radius = robot.wheel_radius
        self._l_offset, self._l_split, self._h = robot.l_offset, robot.l_split, robot.h
        self._arms = [(float(a[2]), float(b[2]))
                      for a, b in zip(kinematics.link_map[0::2], kinematics.link_map[1::2])]

    def _links(self, omega, alpha, beta, gamma) -> list:
        # Eq 7 (eq 9 read forwards, module_forward): each module's link velocity.
        out = []
        radius, l_offset, l_split = self._radius, self._l_offset, self._l_split
        for i, a in enumerate(alpha):
            u1, u2 = radius * omega[2 * i], radius * omega[2 * i + 1]
            if gamma is not None:  # the wheels' speed projected on the body plane (Fig. 7)
                u1, u2 = u1 * math.cos(gamma[2 * i]), u2 * math.cos(gamma[2 * i + 1])
            k = l_offset / (l_split if beta is None else l_split * math.cos(beta[i]))
            c, s = math.cos(a), math.sin(a)
            mean, diff = 0.5 * (u1 + u2), k * (u1 - u2)
            out.append((c * mean - s * diff, s * mean + c * diff))
        return out

    def _rolling_links(self, omega, alpha, beta, gamma, rates, effort=None,
                       shares=None) -> list:
        # rolling_link_velocity on floats (its docstring gives the model and its reason),
        # each wheel weighted by its given share, or by its part of its axle's drive
        # torque (axle_shares).
        (wx, wy, wz), alpha_rate, beta_rate = rates
        radius, l_offset, h, half = self._radius, self._l_offset, self._h, 0.5 * self._l_split
        out = []
        for i, a in enumerate(alpha):
            if shares is not None:
                s1, s2 = shares[2 * i], shares[2 * i + 1]
            else:
                s1, s2 = (0.5, 0.5) if effort is None else axle_shares(effort[2 * i],
                                                                       effort[2 * i + 1])
            c, s = math.cos(a), math.sin(a)
            cb, sb = (1.0, 0.0) if beta is None else (math.cos(beta[i]), math.sin(beta[i]))
            ya = (-s * cb, c * cb, sb)
            za = (s * sb, -c * sb, cb)
            # The axle's angular velocity: the body's, alpha's about z, beta's about x_a.
            bd = beta_rate[i]
            ox, oy, oz = wx + bd * c, wy + bd * s, wz + alpha_rate[i]
            vx = vy = 0.0
            for k, share in ((0, s1), (1, s2)):
                spin = omega[2 * i + k]
                cg, sg = (1.0, 0.0) if gamma is None else (math.cos(gamma[2 * i + k]),
                                                           math.sin(gamma[2 * i + k]))
                nx, ny, nz = cg * za[0] - sg * c, cg * za[1] - sg * s, cg * za[2]
                px, py, pz = ox + spin * ya[0], oy + spin * ya[1], oz + spin * ya[2]
                vx += share * (py * nz - pz * ny)  # x, y of (wheel rate) x n, times R
                vy += share * (pz * nx - px * nz)
            # Each wheel's midpoint is its centre less the axle's turn about it: with shares
            # s1, s2 that adds (s1 - s2) (l_split / 2) (omega_axle x y_a).
            lean = (s1 - s2) * half
            vx, vy = radius * vx + lean * (oy * ya[2] - oz * ya[1]), \
                radius * vy + lean * (oz * ya[0] - ox * ya[2])
            # The link, l_offset ahead and h above: (omega_body + alpha_dot z) x arm.
            az = wz + alpha_rate[i]
            out.append((vx + wy * h - az * l_offset * s, vy + az * l_offset * c - wx * h))
        return out

    def _solve(self, links, weights) -> tuple:
        # Weighted normal equations of eq 6: rows 1-2 give vx, vy from omega; row 3 omega.
        s = sx = sy = sxx = b0 = b1 = b2 = 0.0
        for w, (ax, ay), (lx, ly) in zip(weights, self._arms, links):
            s += w
            sx += w * ax
            sy += w * ay
            sxx += w * (ax * ax + ay * ay)
            b0 += w * lx
            b1 += w * ly
            b2 += w * (ax * lx + ay * ly)
        # Positive unless all the weight sits on one module (then yaw is unobservable).
        det = sxx - (sx * sx + sy * sy) / s
        if not det > 1e-12 * sxx:
            raise ValueError('the module weights leave the yaw rate unobservable')
        omega = (b2 - (sx * b0 + sy * b1) / s) / det
        return (b0 - sx * omega) / s, (b1 - sy * omega) / s, omega

    def _residual(self, links, twist) -> list:
        vx, vy, omega = twist
        return [(lx - (vx + ax * omega), ly - (vy + ay * omega))
                for (ax, ay), (lx, ly) in zip(self._arms, links)]

    def body_twist(self, wheel_speeds, alpha, beta=None, gamma=None,
                   robust_scale: float = 0.0, weights=None, rates=None,
                   wheel_effort=None, wheel_share=None) -> OdometrySolution:
        """
        Return :meth:`AsocKinematics.body_twist` of the same arguments, to rounding.

        :raises ValueError: on input that method rejects.
        """
        n = self.n
        alpha = _flat('alpha', alpha, n)
        omega = _flat('wheel_speeds', wheel_speeds, 2 * n)
        beta = None if beta is None else _tilts('beta', beta, n)
        gamma = None if gamma is None else _tilts('gamma', gamma, 2 * n)
        prior = [1.0] * n
        if weights is not None:
            prior = _flat('weights', weights, n)
            if min(prior) < 0.0 or sum(prior) <= 0.0:
                raise ValueError('weights must be >= 0 and not all zero')
        if rates is None:
            links = self._links(omega, alpha, beta, gamma)
        else:
            body_rates, alpha_rate, beta_rate = rates
            links = self._rolling_links(omega, alpha, beta, gamma, (
                _flat('body_rates', body_rates, 3), _flat('alpha_rate', alpha_rate, n),
                _flat('beta_rate', beta_rate, n)), None if wheel_effort is None else
                _flat('wheel_effort', wheel_effort, 2 * n), None if wheel_share is None else
                _flat('wheel_share', wheel_share, 2 * n))
        twist = self._solve(links, [1.0] * n)
        residual = self._residual(links, twist)
        slip = math.sqrt(sum(ex * ex + ey * ey for ex, ey in residual) / (2 * n))
        if (robust_scale > 0.0 and slip > 0.0) or weights is not None:
            # A slipping or airborne module disagrees with the others: re-weight each
            # module by a Cauchy weight of its residual and solve again (two IRLS passes).
            for _ in range(2 if robust_scale > 0.0 else 1):
                scale2 = robust_scale * robust_scale
                w = [max(p / (1.0 + (ex * ex + ey * ey) / scale2) if robust_scale > 0.0
                         else p, 1e-9) for p, (ex, ey) in zip(prior, residual)]
                twist = self._solve(links, w)
                residual = self._residual(links, twist)
        return OdometrySolution(np.array(twist), np.array(residual), slip)
