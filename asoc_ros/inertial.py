"""
The IMU carrying the base's velocity, its bias learnt from the fixes (pure numpy, no rclpy).

A linear Kalman filter on ``[px, py, vx, vy, bx, by]``: world position and velocity and
the accelerometer's horizontal bias in the IMU's own frame (where a MEMS bias is constant).
The heading comes from outside (the gyro), so the model is linear in the state:

* predict: the specific force rotated to the world (roll and pitch from the IMU's
  attitude, the estimate's yaw) plus gravity, minus the rotated bias, is integrated;
* the wheels' velocity (eq 9's least squares) is a measurement of ``v`` whose noise grows
  with the RMS of their slip residual over the last ``slip_tau``: on flat ground they
  hold the velocity, on rough terrain, where they slide sideways in ways no single step
  shows, the accelerometer carries it;
* a position fix is a measurement of ``p``; through the covariance it also corrects the
  velocity and the bias, which the wheels alone cannot tell apart from a skid.

Why not the complementary filter of :mod:`asoc_ros.odometry`: it learns the bias from the
wheels, and a skid no wheel registers looks like a bias to it (doc/paper.md, the ablation).
"""

from __future__ import annotations

import dataclasses
import math

from asoc_ros.checks import check_numbers
from asoc_ros.params import param
import numpy as np


@dataclasses.dataclass(frozen=True)
class InertialConfig:
    """
    Noise model of :class:`InertialFilter` (measured choices: doc/paper.md, the ablation).

    :ivar accel_noise: Unmodelled acceleration (the sensor's noise, tilt error times g,
        vibration), m/s^2 per sqrt(Hz).
    :ivar bias_std: Prior std of the horizontal accelerometer bias, m/s^2.
    :ivar bias_walk: Random walk of the bias, m/s^2 per sqrt(s).
    :ivar wheel_noise: Std of the wheels' velocity while they agree with one rigid motion,
        m/s: 0.015 makes the twist covariance honest with the graph's follower (normalised
        error squared 1.10 / 1.67 / 2.03 at sigma = 0 / 3 / 4.5 cm, 2 is honest; 0.30 /
        0.94 / 1.35 with 0.03, chosen with the follower of 2026-12-20; bench odometry,
        2026-12-23).
    :ivar slip_scale: RMS slip residual, m/s, at which the wheels' variance doubles.
    :ivar slip_tau: Time over which that RMS is taken, s: on rough terrain the wheels are
        wrong for long stretches in which single steps look clean.
    """

    accel_noise: float = param(0.005, 'unmodelled acceleration, m/s^2 per sqrt(Hz)',
                               1e-6, 100.0)
    bias_std: float = param(0.1, "prior std of the accelerometer's horizontal bias, m/s^2",
                            1e-6, 10.0)
    bias_walk: float = param(0.002, 'random walk of that bias, m/s^2 per sqrt(s)', 0.0, 10.0)
    wheel_noise: float = param(0.015, "std of the wheels' velocity without slip, m/s",
                               1e-6, 100.0)
    slip_scale: float = param(0.001, "RMS slip residual doubling the wheels' variance, m/s",
                              1e-6, 10.0)
    slip_tau: float = param(0.3, 'time over which that RMS is taken, s', 0.001, 100.0)

    def __post_init__(self) -> None:
        check_numbers(self, positive=('accel_noise', 'bias_std', 'wheel_noise',
                                      'slip_scale', 'slip_tau'), nonnegative=('bias_walk',))


#: Without an IMU reading the velocity is a random walk this loose (m/s^2 per sqrt(Hz)):
#: the wheels then carry it, as in wheel-only odometry.
NO_IMU_ACCEL_NOISE = 100.0


_DIAGONAL = np.diag_indices(6)


class InertialFilter:
    """
    World position, velocity and accelerometer bias (module docstring).

    :param config: The noise model.
    :param position: Initial world (x, y), m.
    """

    def __init__(self, config: InertialConfig = InertialConfig(),
                 position=(0.0, 0.0)) -> None:
        self.config = config
        self.state = np.zeros(6)
        self.state[:2] = position
        self.covariance = np.diag([1e-6, 1e-6, 1e-4, 1e-4,
                                   config.bias_std ** 2, config.bias_std ** 2])
        self.slip_square = 0.0  # the slip residual's mean square over ``slip_tau``
        self._transition = np.eye(6)  # predict's F: its non-constant entries set per call
        self._process = np.zeros(6)

    @property
    def position(self) -> np.ndarray:
        return self.state[:2]

    @property
    def velocity(self) -> np.ndarray:
        return self.state[2:4]

    @property
    def bias(self) -> np.ndarray:
        return self.state[4:6]

    def predict(self, acceleration, yaw: float, dt: float) -> None:
        """
        Integrate one interval.

        :param acceleration: The measured acceleration in the world's horizontal plane,
            bias included (specific force rotated by the IMU's attitude, plus gravity),
            (ax, ay) m/s^2; None without an IMU reading (the velocity is then the wheels').
        :param yaw: The IMU's heading over the interval (rotates the bias), rad.
        :param dt: Interval, s.
        """
        # On floats and a transition matrix kept from call to call: numpy's per-call cost
        # was most of this function's time (the odometry runs it on every joint state).
        c, s_ = math.cos(yaw), math.sin(yaw)
        st = self.state
        bx, by = st[4], st[5]
        noise = self.config.accel_noise
        if acceleration is None:
            ax = ay = 0.0
            noise = NO_IMU_ACCEL_NOISE
        else:
            ax = acceleration[0] - (c * bx - s_ * by)
            ay = acceleration[1] - (s_ * bx + c * by)
        vx, vy = st[2], st[3]
        half = 0.5 * dt * dt
        st[0] += vx * dt + half * ax
        st[1] += vy * dt + half * ay
        st[2] = vx + ax * dt
        st[3] = vy + ay * dt
        f = self._transition
        f[0, 2] = f[1, 3] = dt
        f[0, 4], f[0, 5], f[1, 4], f[1, 5] = -half * c, half * s_, -half * s_, -half * c
        f[2, 4], f[2, 5], f[3, 4], f[3, 5] = -dt * c, dt * s_, -dt * s_, -dt * c
        qa = noise * noise * dt
        q = self._process
        q[0] = q[1] = qa * dt * dt / 3.0
        q[2] = q[3] = qa
        q[4] = q[5] = self.config.bias_walk ** 2 * dt
        p = f @ self.covariance @ f.T
        p[_DIAGONAL] += q
        self.covariance = p

    def wheels(self, velocity, slip: float, dt: float) -> None:
        """Fuse the wheels' world velocity (vx, vy) m/s, their slip residual (m/s), over dt."""
        cfg = self.config
        self.slip_square += min(1.0, dt / cfg.slip_tau) * (slip * slip - self.slip_square)
        r = cfg.wheel_noise ** 2 * (1.0 + self.slip_square / cfg.slip_scale ** 2)
        p = self.covariance
        # The 2 x 2 innovation covariance inverted on floats (symmetric by construction).
        a, b, d = p[2, 2] + r, 0.5 * (p[2, 3] + p[3, 2]), p[3, 3] + r
        det = a * d - b * b
        inverse = np.array([[d / det, -b / det], [-b / det, a / det]])
        gain = p[:, 2:4] @ inverse
        self.state += gain @ np.array([velocity[0] - self.state[2],
                                       velocity[1] - self.state[3]])
        p = p - gain @ p[2:4, :]
        self.covariance = 0.5 * (p + p.T)

    def fix(self, position, covariance: np.ndarray) -> None:
        """Fuse an absolute position (x, y) with its 2 x 2 covariance."""
        p = self.covariance
        innovation = np.asarray(position, float) - self.state[:2]
        s = p[:2, :2] + np.asarray(covariance, float)
        gain = p[:, :2] @ np.linalg.inv(s)
        self.state += gain @ innovation
        p = p - gain @ p[:2, :]
        self.covariance = 0.5 * (p + p.T)
