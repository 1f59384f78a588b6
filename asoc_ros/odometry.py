"""
Odometry: dead reckoning fused with absolute position fixes (pure numpy, no rclpy).

Dead reckoning from wheel encoders and alpha; the fixes enter through a small extended
Kalman filter.  With ``use_accelerometer`` the IMU carries the velocity where the wheels
slide: :mod:`asoc_ros.inertial` (position, velocity and the accelerometer's bias, the
fixes correcting all three), or the older complementary filter.

The paper (§VI): "Simple dead reckoning was used to estimate vehicle position when in
simulations without absolute position information and to interpolate between updates
for simulations with the information."  Fixes are *fused* (weighted by both
covariances), not copied over the estimate.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Optional

from asoc_ros.checks import check_numbers
from asoc_ros.geometry import heading_rate, horizontal_rows, integrate_planar, wrap_angle
from asoc_ros.inertial import InertialConfig, InertialFilter
from asoc_ros.kinematics import AsocKinematics, OdometrySolution
from asoc_ros.params import nested, param
from asoc_ros.robot_description import RobotDescription
from asoc_ros.skid import SkidMonitor
from asoc_ros.tilt import Tilt
from asoc_ros.twist_fit import TwistFit
import numpy as np


class AccelerometerFilter(str, enum.Enum):
    """How ``use_accelerometer`` fuses the IMU's acceleration into the velocity."""

    COMPLEMENTARY = 'complementary'  # pulled to the wheels, bias learnt from them
    KALMAN = 'kalman'                # asoc_ros.inertial: bias learnt from the fixes


@dataclasses.dataclass(frozen=True)
class OdometryConfig:
    """
    Parameters of :class:`OdometryEstimator`.

    :ivar terrain_compensation: Use beta and gamma in the forward kinematics (eq 9).
    :ivar use_gyro: Take the yaw rate from the IMU instead of the wheels.
    :ivar gyro_vertical: With ``use_gyro``: the heading's rate is the yaw's own, from the
        gyro's rates and the IMU's roll and pitch (:func:`asoc_ros.geometry.heading_rate`),
        not the gyro's body-z rate.
    :ivar rolling: With ``use_gyro`` and the joints' rates: the links' velocities from
        the wheels rolling in 3D with their axles' roll, pitch and yaw
        (:func:`asoc_ros.rolling.rolling_link_velocity`), not eq 7's plane.
    :ivar wheel_contact: With ``rolling``: a wheel's weight in its axle's motion is its
        share of the drive torque (:func:`asoc_ros.rolling.effort_share`), not half.
    :ivar distance_noise: Position drift while the wheels grip, and
    :ivar skid_noise: while they skid (:mod:`asoc_ros.skid`): the variance grows by
        ``distance_noise^2`` per metre and ``skid_noise^2 d^2`` per second, d the wheels'
        world acceleration minus the IMU's, m/s^2 (random walks).
    :ivar use_accelerometer: Fuse the IMU's specific force into the velocity
        (:meth:`OdometryEstimator.predict`): it carries what the wheels miss in a skid.

    The rest as their parameters' descriptions say (doc/parameters.md).
    """

    terrain_compensation: bool = param(True, 'use terrain_inclination in the kinematics')
    use_gyro: bool = param(True, 'take the yaw rate from /imu/data', name='use_imu')
    gyro_vertical: bool = param(True, "with use_imu: the yaw's rate from the gyro's rates "
                                'and the roll and pitch of /imu/data, not its body z rate')
    rolling: bool = param(True, "with use_imu: the wheels' velocities from rolling in 3D "
                          "with their axles' roll, pitch and yaw (the gyro, alpha's and "
                          "beta's joint velocities), not eq 7's plane")
    wheel_contact: bool = param(True, "with rolling: each wheel counts in its axle's motion "
                                "by its share of the axle's drive torque (joint_states "
                                'effort; a wheel in the air drives nothing)')
    robust_scale: float = param(0.1, "residual (m/s) halving a slipping module's weight "
                                '(0 = plain least squares)', 0.0, 10.0)
    # Honest for either follower on any terrain (doc/paper.md, 2026-12-24): one distance
    # noise was too wide where the wheels grip or too narrow where they skid.
    distance_noise: float = param(0.005, 'position drift while the wheels grip, m per '
                                  'sqrt(m) travelled', 0.0, 10.0)
    skid_noise: float = param(0.05, "position drift while the wheels' acceleration "
                              'disagrees with /imu/data, m per sqrt(s) per m/s^2', 0.0, 10.0)
    yaw_noise: float = param(0.02, "the wheels' yaw drift, rad per sqrt(rad turned + m "
                             'travelled)', 0.0, 10.0)
    gyro_yaw_noise: float = param(0.003, "with use_imu: the gyro yaw's drift, rad per "
                                  'sqrt(rad turned + m travelled)', 0.0, 10.0)
    use_accelerometer: bool = param(False, "fuse /imu/data's linear acceleration and "
                                    'attitude into the velocity (slip-aware)')
    wheel_velocity_tau: float = param(1.0, 'time constant of the pull towards the wheel '
                                      'velocity when they do not slip, s', 0.001, 100.0)
    slip_scale: float = param(0.02, "slip residual halving the wheels' pull, m/s", 1e-4, 10.0)
    accelerometer_filter: AccelerometerFilter = param(
        AccelerometerFilter.KALMAN, "with use_accelerometer: 'kalman' (position, velocity "
        "and bias, the fixes correcting all three) or 'complementary' (pulled to the "
        'wheels, bias learnt from them)')
    inertial: InertialConfig = nested(InertialConfig, 'inertial.')
    accel_bias_tau: float = param(2.0, 'time constant of the accelerometer bias estimate, s',
                                  0.01, 1000.0)

    def __post_init__(self) -> None:
        check_numbers(self, nonnegative=('distance_noise', 'skid_noise', 'yaw_noise',
                                         'gyro_yaw_noise', 'robust_scale'))


class OdometryEstimator:
    """
    Planar pose (x, y, yaw) in the odom frame with its covariance, and ``tilt``.

    :param robot: The robot description.
    :param config: Options and noise model.
    :param pose: Initial (x, y, yaw).
    :param z: Height of the base at the start, m (:class:`asoc_ros.tilt.Tilt`).
    """

    def __init__(self, robot: RobotDescription, config: OdometryConfig = OdometryConfig(),
                 pose=(0.0, 0.0, 0.0), z: float = 0.0) -> None:
        self.kinematics = AsocKinematics(robot)
        self._fit = TwistFit(self.kinematics)  # body_twist on floats: the hot path
        self.config = config
        self.reset(pose, z)

    def reset(self, pose=(0.0, 0.0, 0.0), z: float = 0.0) -> None:
        """
        Restart at a known pose with a small covariance.

        ``pose`` is the fused estimate (REP-105's map -> base_link); ``dead_reckoning``
        integrates the same motion without the fixes (odom -> base_link: continuous, it
        never jumps).  Both start at ``pose``.
        """
        self.pose = np.array(pose, dtype=float)
        self.dead_reckoning = np.array(pose, dtype=float)
        self.covariance = np.diag([1e-6, 1e-6, 1e-6])
        self.twist = np.zeros(3)
        self._last_velocity = None  # the body (vx, vy) of the last joint state
        self.slip = 0.0
        self.velocity = np.zeros(2)  # fused, world x-y, m/s (with use_accelerometer)
        self.accel_bias = np.zeros(3)  # learnt accelerometer bias, IMU frame, m/s^2
        self._skid = SkidMonitor()
        self.tilt = Tilt(z)  # roll, pitch and height: the pose's and dead reckoning's
        cfg = self.config
        self.inertial = (InertialFilter(cfg.inertial, self.pose[:2])
                         if cfg.use_accelerometer and
                         cfg.accelerometer_filter is AccelerometerFilter.KALMAN else None)

    def predict(self, wheel_speeds: np.ndarray, alpha: np.ndarray, dt: float,
                beta: Optional[np.ndarray] = None, gamma: Optional[np.ndarray] = None,
                angular_velocity: Optional[np.ndarray] = None,
                weights: Optional[np.ndarray] = None,
                specific_force: Optional[np.ndarray] = None,
                attitude: Optional[np.ndarray] = None,
                alpha_rate: Optional[np.ndarray] = None,
                beta_rate: Optional[np.ndarray] = None,
                wheel_effort: Optional[np.ndarray] = None,
                wheel_share: Optional[np.ndarray] = None) -> OdometrySolution:
        """
        Dead-reckons one interval (trapezoidal rule) and grows the covariance.

        :param wheel_speeds: Measured wheel angular speeds (2N,), rad/s.
        :param alpha: Measured caster headings (N,).
        :param dt: Interval, s (> 0).
        :param beta: Axle roll (N,), and
        :param gamma: wheel inclination (N, 2), used only with terrain compensation.
        :param angular_velocity: The IMU's rates (3,), body frame, rad/s, used when
            ``use_gyro``: the heading turns at their z component, or, with
            ``gyro_vertical`` and ``attitude``, at the yaw's own rate (what that is worth
            on rough terrain: doc/paper.md, the ablation).
        :param weights: Per-module weights (N,), e.g. from the axle loads, or None.
        :param specific_force: IMU linear acceleration (3,), body frame, m/s^2, used
            with ``use_accelerometer`` (with ``attitude``).
        :param attitude: IMU orientation (w, x, y, z); only its roll and pitch are used
            (gravity-referenced), the yaw is the estimate's.
        :param alpha_rate: alpha_dot (N,), rad/s, and
        :param beta_rate: beta_dot (N,), rad/s: with ``rolling``, ``use_gyro`` and
            ``angular_velocity``, the wheels roll in 3D (the axles' rates); without any of
            them, eq 7 in the body plane.
        :param wheel_effort: Drive torques (2N,), N m, for ``wheel_contact``, or
        :param wheel_share: each wheel's share (N, 2) in their place (``rolling.load_shares``).

        The complementary filter integrates the IMU's world acceleration, pulled to the
        wheels' velocity over ``wheel_velocity_tau / (1 + (slip / slip_scale)^2)``: the
        wheels hold it while they agree with one rigid motion, the IMU carries a skid.

        :return: The least-squares body twist and slip residual of this interval.

        :raises ValueError: on bad input (nothing is changed).
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f'dt must be finite and > 0, got {dt}')
        if not self.config.terrain_compensation:
            beta = gamma = None
        rolling = None
        if self.config.rolling and self.config.use_gyro and angular_velocity is not None \
                and alpha_rate is not None and beta_rate is not None:
            rolling = (angular_velocity, alpha_rate, beta_rate)
        contact = rolling is not None and self.config.wheel_contact
        solution = self._fit.body_twist(wheel_speeds, alpha, beta, gamma,
                                        self.config.robust_scale, weights, rolling,
                                        wheel_effort if contact else None,
                                        wheel_share if contact else None)
        vx, vy, omega = solution.twist
        gyro = False  # the yaw from the IMU's rates
        if self.config.use_gyro and angular_velocity is not None:
            rates = np.asarray(angular_velocity, float)
            if rates.shape != (3,) or not np.isfinite(rates).all():
                raise ValueError(f'angular_velocity must be (3,) and finite, got {rates}')
            omega, gyro = float(rates[2]), True
            if self.config.gyro_vertical and attitude is not None:
                q = np.asarray(attitude, float)
                if q.shape != (4,) or not np.isfinite(q).all():
                    raise ValueError(f'attitude must be (4,) and finite, got {q}')
                omega = heading_rate(rates, q)
        imu = self._imu_world(omega, dt, specific_force, attitude)  # checks the IMU's input
        if imu[1] is not None:
            self.tilt.update(attitude)
        c, s = math.cos(imu[0]), math.sin(imu[0])
        skid = self._skid.update((c * vx - s * vy, s * vx + c * vy), imu[2], dt)
        if self.inertial is not None:
            vx, vy = self._inertial_velocity(vx, vy, dt, solution.slip, imu)
        elif self.config.use_accelerometer and imu[1] is not None:
            vx, vy = self._fuse_velocity(vx, vy, dt, solution.slip,
                                         np.asarray(specific_force, dtype=float), imu)
        last, self._last_velocity = self._last_velocity, (vx, vy)
        self.dead_reckoning, _, _ = integrate_planar(self.dead_reckoning, vx, vy, omega, dt, last)
        self.pose, dx, dy = integrate_planar(self.pose, vx, vy, omega, dt, last)
        if self.inertial is not None:
            self.pose[:2] = self.inertial.position
        dist = math.hypot(dx, dy)
        cfg = self.config
        # Random-walk drift: the variance grows with the distance travelled (and turned),
        # as wheel odometry errors do, and with time while the wheels skid.
        q_xy = cfg.distance_noise ** 2 * dist + cfg.skid_noise ** 2 * skid * dt
        turned = abs(omega) * dt + dist
        q_yaw = (cfg.gyro_yaw_noise if gyro else cfg.yaw_noise) ** 2 * turned
        if self.inertial is None:
            jac = np.array([[1.0, 0.0, -dy], [0.0, 1.0, dx], [0.0, 0.0, 1.0]])
            process = np.diag([q_xy, q_xy, q_yaw]) + 1e-12 * np.eye(3)
            self.covariance = jac @ self.covariance @ jac.T + process
        else:  # x, y and their covariance are the filter's; the yaw is given it
            self.covariance[:2, :2] = self.inertial.covariance[:2, :2]
            self.covariance[2, 2] += q_yaw + 1e-12
        self.twist = np.array([vx, vy, omega])
        self.slip = solution.slip
        return solution

    def _imu_world(self, omega, dt, force, attitude):
        """Return the mid yaw, IMU-to-world x and y rows and world acceleration (or None)."""
        yaw = float(self.pose[2]) + 0.5 * omega * dt
        if force is None or attitude is None:
            return yaw, None, None
        force, attitude = _floats(force), _floats(attitude)
        if len(force) != 3 or len(attitude) != 4 or not all(
                math.isfinite(v) for v in (*force, *attitude)):
            raise ValueError('specific_force must be (3,) and attitude (4,), finite')
        w0, w1 = horizontal_rows(attitude, yaw)
        fx, fy, fz = force
        return yaw, (w0, w1), (w0[0] * fx + w0[1] * fy + w0[2] * fz,
                               w1[0] * fx + w1[1] * fy + w1[2] * fz)

    def _inertial_velocity(self, vx, vy, dt, slip, imu):
        f = self.inertial
        yaw, rows, acceleration = imu
        c, s = math.cos(yaw), math.sin(yaw)
        f.predict(acceleration, yaw, dt)  # None: no IMU reading, the wheels carry it
        if rows is None:
            f.wheels((c * vx - s * vy, s * vx + c * vy), slip, dt)
        else:
            (w00, w01, _), (w10, w11, _) = rows
            f.wheels((w00 * vx + w01 * vy, w10 * vx + w11 * vy), slip, dt)
        v0, v1 = float(f.state[2]), float(f.state[3])
        return c * v0 + s * v1, -s * v0 + c * v1

    def _fuse_velocity(self, vx, vy, dt, slip, force, imu):
        yaw, rows, _ = imu
        world = np.array(rows)  # 2 x 3: gravity has no horizontal part
        acceleration = world @ (force - self.accel_bias)
        wheels = world[:, :2] @ np.array([vx, vy])
        predicted = self.velocity + acceleration * dt
        trust = 1.0 / (1.0 + (slip / self.config.slip_scale) ** 2)
        pull = min(1.0, dt / self.config.wheel_velocity_tau * trust)
        error = wheels - predicted
        self.velocity = predicted + pull * error
        # The integral term: a steady disagreement is the accelerometer's bias (or a tilt
        # error's gravity), learnt while the wheels are trusted.
        tau_b = self.config.accel_bias_tau
        self.accel_bias -= (dt * trust / (tau_b * self.config.wheel_velocity_tau)) * (
            world.T @ error)
        c, s = math.cos(yaw), math.sin(yaw)
        return (c * self.velocity[0] + s * self.velocity[1],
                -s * self.velocity[0] + c * self.velocity[1])

    def velocity_covariance(self) -> np.ndarray:
        """
        Return the body-frame (vx, vy) covariance, 2 x 2: the Kalman IMU velocity's own.

        Without it the wheels': ``inertial.wheel_noise`` (their std while they agree with
        one rigid motion) plus the slip residual. The residual alone said 1 mm/s on flat
        ground where MuJoCo's velocity was 1-3 cm/s off (bench odometry).
        """
        if self.inertial is None:
            return np.eye(2) * (self.config.inertial.wheel_noise ** 2 + self.slip ** 2)
        c, s = math.cos(self.pose[2]), math.sin(self.pose[2])
        rot = np.array([[c, -s], [s, c]])  # body -> world
        return rot.T @ self.inertial.covariance[2:4, 2:4] @ rot

    def map_from_odom(self) -> np.ndarray:
        """
        Return REP-105's map -> odom transform (x, y, yaw): fused pose after dead reckoning.

        ``map_from_odom`` composed with ``dead_reckoning`` is ``pose``; it moves only when a
        fix corrects the estimate.
        """
        x, y, yaw = self.pose
        ox, oy, oyaw = self.dead_reckoning
        rot = wrap_angle(yaw - oyaw)
        c, s = math.cos(rot), math.sin(rot)
        return np.array([x - (c * ox - s * oy), y - (s * ox + c * oy), rot])

    def correct(self, x: float, y: float, yaw: float, covariance: np.ndarray) -> None:
        """
        Fuses an absolute pose fix (Kalman update with H = I, yaw innovation wrapped).

        :param x: Fix position, m.
        :param y: Fix position, m.
        :param yaw: Fix heading, rad.
        :param covariance: 3 x 3 covariance of (x, y, yaw).

        :raises ValueError: on non-finite values or a covariance that is not positive definite.
        """
        z = np.array([x, y, yaw], dtype=float)
        r = np.asarray(covariance, dtype=float)
        if not np.all(np.isfinite(z)) or r.shape != (3, 3) or not np.all(np.isfinite(r)):
            raise ValueError('fix must be finite with a 3x3 covariance')
        r = 0.5 * (r + r.T)
        if np.any(np.linalg.eigvalsh(r) <= 0.0):
            raise ValueError('fix covariance must be positive definite')
        innovation = z - self.pose
        innovation[2] = wrap_angle(innovation[2])
        if self.inertial is not None:
            # x, y through the filter (its velocity and bias too); the yaw on its own.
            self.inertial.fix(z[:2], r[:2, :2])
            self.pose[:2] = self.inertial.position
            k = self.covariance[2, 2] / (self.covariance[2, 2] + r[2, 2])
            self.pose[2] = wrap_angle(self.pose[2] + k * innovation[2])
            self.covariance[:2, :2] = self.inertial.covariance[:2, :2]
            self.covariance[2, 2] *= 1.0 - k
            return
        s = self.covariance + r
        gain = self.covariance @ np.linalg.inv(s)
        self.pose = self.pose + gain @ innovation
        self.pose[2] = wrap_angle(self.pose[2])
        ikh = np.eye(3) - gain
        self.covariance = ikh @ self.covariance @ ikh.T + gain @ r @ gain.T


def _floats(values):
    """Return ``values`` as Python floats (numpy's scalars are slow to compute with)."""
    return values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]
