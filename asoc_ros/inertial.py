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
from typing import Optional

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
    :ivar wheel_noise: Std of the wheels' velocity while they agree with one rigid motion, m/s.
    :ivar slip_scale: RMS slip residual, m/s, at which the wheels' variance doubles.
    :ivar slip_tau: Time over which that RMS is taken, s: on rough terrain the wheels are
        wrong for long stretches in which single steps look clean.
    """

    accel_noise: float = param(0.005, 'unmodelled acceleration, m/s^2 per sqrt(Hz)',
                               1e-6, 100.0)
    bias_std: float = param(0.1, "prior std of the accelerometer's horizontal bias, m/s^2",
                            1e-6, 10.0)
    bias_walk: float = param(0.002, 'random walk of that bias, m/s^2 per sqrt(s)', 0.0, 10.0)
    wheel_noise: float = param(0.03, "std of the wheels' velocity without slip, m/s",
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


def _rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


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

    @property
    def position(self) -> np.ndarray:
        return self.state[:2]

    @property
    def velocity(self) -> np.ndarray:
        return self.state[2:4]

    @property
    def bias(self) -> np.ndarray:
        return self.state[4:6]

    def predict(self, acceleration: Optional[np.ndarray], yaw: float, dt: float) -> None:
        """
        Integrate one interval.

        :param acceleration: The measured acceleration in the world's horizontal plane,
            bias included (specific force rotated by the IMU's attitude, plus gravity), m/s^2;
            None without an IMU reading (the velocity is then the wheels').
        :param yaw: The IMU's heading over the interval (rotates the bias), rad.
        :param dt: Interval, s.
        """
        rot = _rotation(yaw)
        s, p = self.state, self.covariance
        noise = self.config.accel_noise
        if acceleration is None:
            a, noise = np.zeros(2), NO_IMU_ACCEL_NOISE
        else:
            a = np.asarray(acceleration, float)[:2] - rot @ s[4:6]
        s[:2] += s[2:4] * dt + 0.5 * a * dt * dt
        s[2:4] += a * dt
        f = np.eye(6)
        f[0:2, 2:4] = dt * np.eye(2)
        f[0:2, 4:6] = -0.5 * dt * dt * rot
        f[2:4, 4:6] = -dt * rot
        q = np.zeros(6)
        qa = noise ** 2 * dt
        q[0:2] = qa * dt * dt / 3.0
        q[2:4] = qa
        q[4:6] = self.config.bias_walk ** 2 * dt
        p = f @ p @ f.T
        p[np.diag_indices(6)] += q
        self.covariance = 0.5 * (p + p.T)

    def wheels(self, velocity: np.ndarray, slip: float, dt: float) -> None:
        """Fuse the wheels' world velocity (m/s) with their slip residual (m/s) over ``dt``."""
        cfg = self.config
        k = min(1.0, dt / cfg.slip_tau)
        self.slip_square += k * (slip * slip - self.slip_square)
        r = cfg.wheel_noise ** 2 * (1.0 + self.slip_square / cfg.slip_scale ** 2)
        p = self.covariance
        innovation = np.asarray(velocity, float) - self.state[2:4]
        gain = p[:, 2:4] @ np.linalg.inv(p[2:4, 2:4] + r * np.eye(2))
        self.state += gain @ innovation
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
