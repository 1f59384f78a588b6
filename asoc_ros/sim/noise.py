"""
Seeded sensor noise for the emulated robot (pure numpy; MuJoCo has none of its own).

Shared by the ``sim`` node and the headless experiments, so both see the same sensors.
"""

from __future__ import annotations

import dataclasses
import math

from asoc_ros.params import param
from asoc_ros.sim.world import Reading
import mujoco
import numpy as np


def _small_rotation(q, angles):
    """Quaternion q (w x y z) perturbed by a small rotation vector."""
    half = 0.5 * np.asarray(angles)
    dq = np.array([1.0, *half])
    dq /= np.linalg.norm(dq)
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(q, dtype=float), dq)
    return out


@dataclasses.dataclass(frozen=True)
class SensorNoiseConfig:
    """The emulated sensors' noise (the sim node's parameters, and the experiments')."""

    encoder_ticks: int = param(4096, 'encoder counts per revolution', 16, 2 ** 24)
    wheel_velocity: float = param(0.01, 'wheel velocity std, rad/s', 0.0, 10.0,
                                  name='wheel_velocity_noise')
    force: float = param(0.5, 'axle force std, N', 0.0, 100.0, name='force_noise')
    torque: float = param(0.02, 'axle torque std, N m', 0.0, 10.0, name='torque_noise')
    gyro: float = param(0.002, 'IMU angular velocity std, rad/s', 0.0, 1.0, name='gyro_noise')
    accel: float = param(0.02, 'IMU acceleration std, m/s^2', 0.0, 10.0, name='accel_noise')
    accel_bias: float = param(0.0, 'std of a constant IMU acceleration bias per run, m/s^2 '
                              '(a MEMS IMU has about 0.05)', 0.0, 10.0,
                              name='accel_bias_noise')
    orientation: float = param(0.001, 'IMU orientation std, rad', 0.0, 1.0,
                               name='orientation_noise')


@dataclasses.dataclass(frozen=True)
class FixConfig:
    """The paper's absolute position updates (0.5 Hz)."""

    rate: float = param(0.5, 'absolute position fix rate, Hz (0 = off)', 0.0, 100.0,
                        runtime=True, name='fix_rate')
    position_noise: float = param(0.02, 'position fix std, m', 0.0, 10.0, runtime=True,
                                  name='fix_position_noise')
    yaw_noise: float = param(0.01, 'position fix yaw std, rad', 0.0, 3.0, runtime=True,
                             name='fix_yaw_noise')


class SensorNoise:
    """
    Seeded sensor noise (numpy; MuJoCo has no seeded noise of its own).

    :param enabled: False returns every reading unchanged.
    :param seed: Generator seed.
    :param config: The noise levels.
    """

    def __init__(self, enabled: bool, seed: int,
                 config: SensorNoiseConfig = SensorNoiseConfig()) -> None:
        self.enabled = enabled
        self.rng = np.random.default_rng(seed)
        self.tick = 2.0 * math.pi / config.encoder_ticks
        self.std = {'wheel_velocity': config.wheel_velocity, 'force': config.force,
                    'torque': config.torque, 'gyro': config.gyro, 'accel': config.accel,
                    'orientation': config.orientation}
        # Drawn from a generator of its own, so a zero bias leaves every other draw as it
        # was.
        self.accel_bias = np.random.default_rng([seed, 1]).normal(0.0, config.accel_bias, 3)

    def __call__(self, r: Reading) -> Reading:
        if not self.enabled:
            return r
        s, tick = self.std, self.tick
        nw, nf, nt = r.wheel_velocity.size, r.axle_force.size, r.axle_torque.size
        # One draw a step, split in the order of the six it replaces, with the same numbers
        # (normal(0, s, n) is s times the next n standard normals; the test checks it):
        # numpy's per-call cost made the six most of this function's time.
        z = self.rng.standard_normal(nw + nf + nt + 9)
        k = nw + nf + nt
        return Reading(
            stamp=r.stamp,
            wheel_position=np.round(r.wheel_position / tick) * tick,
            wheel_velocity=r.wheel_velocity + s['wheel_velocity'] * z[:nw].reshape(
                r.wheel_velocity.shape),
            wheel_effort=r.wheel_effort,
            alpha=np.round(r.alpha / tick) * tick, alpha_rate=r.alpha_rate,
            beta=np.round(r.beta / tick) * tick, beta_rate=r.beta_rate,
            suspension=r.suspension, suspension_rate=r.suspension_rate,
            axle_force=r.axle_force + s['force'] * z[nw:nw + nf].reshape(r.axle_force.shape),
            axle_torque=r.axle_torque + s['torque'] * z[nw + nf:k].reshape(
                r.axle_torque.shape),
            imu_orientation=_small_rotation(r.imu_orientation, s['orientation'] * z[k:k + 3]),
            imu_angular_velocity=r.imu_angular_velocity + s['gyro'] * z[k + 3:k + 6],
            imu_linear_acceleration=(r.imu_linear_acceleration + self.accel_bias
                                     + s['accel'] * z[k + 6:]),
            base_position=r.base_position, base_orientation=r.base_orientation,
            base_linear_velocity=r.base_linear_velocity,
            base_angular_velocity=r.base_angular_velocity)


class PositionFixSource:
    """
    The paper's absolute position updates: a noisy pose at ``rate`` Hz (0 = none).

    :param config: Rate (Hz, paper 0.5; 0 = none) and noise.
    :param seed: Generator seed.
    """

    def __init__(self, config: FixConfig = FixConfig(), seed: int = 0) -> None:
        if not (config.rate >= 0.0 and config.position_noise >= 0.0
                and config.yaw_noise >= 0.0):
            raise ValueError('rate and noise must be >= 0')
        self.rate = config.rate
        self.position_noise, self.yaw_noise = config.position_noise, config.yaw_noise
        self.rng = np.random.default_rng(seed)
        self.next_time = 0.0

    def reset(self) -> None:
        self.next_time = 0.0

    def sample(self, stamp: float, x: float, y: float, yaw: float):
        """Return a fix ``(x, y, yaw, covariance 3x3)`` when one is due at ``stamp``, else None."""
        if self.rate <= 0.0 or stamp < self.next_time:
            return None
        self.next_time = stamp + 1.0 / self.rate
        sp, sy = self.position_noise, self.yaw_noise
        fx, fy = x + self.rng.normal(0.0, sp), y + self.rng.normal(0.0, sp)
        fyaw = yaw + self.rng.normal(0.0, sy)
        cov = np.diag([max(sp, 1e-3) ** 2, max(sp, 1e-3) ** 2, max(sy, 1e-3) ** 2])
        return fx, fy, math.atan2(math.sin(fyaw), math.cos(fyaw)), cov
