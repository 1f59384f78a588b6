"""
One headless closed-loop trial of the square, and many in worker processes (no DDS).

Each trial composes the same core objects the ROS nodes use, in the order the ROS graph
runs them every control period: sensors (with the sim node's noise model) ->
terrain angles (ground truth, or the force-sensor estimator) -> odometry (dead
reckoning, fused with 0.5 Hz fixes when absolute position is on) -> path follower
(feed-forward + feedback on the odometry estimate) -> controller (Fig. 8: inertial to
body with the odometry yaw, eq 6, eq 9) -> MuJoCo.  ``bringup --lockstep`` computes
the same numbers over DDS (doc/sim.md#lockstep).  The paper's tables built from these
trials are :mod:`asoc_ros.experiments`.
"""

from __future__ import annotations

from concurrent.futures import as_completed, ProcessPoolExecutor
import dataclasses
import math
import os
import sys
from typing import Callable, Optional, Sequence

from asoc_ros.control import AsocController, Command, ControllerConfig, Frame, update_interval
from asoc_ros.geometry import wrap_angle, yaw_of
from asoc_ros.node_parameters import TerrainSource
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.path import (
    FollowerConfig, PathFollower, square, tracking_errors, TrackingErrors, Trajectory
)
from asoc_ros.planning import PlannedFollower, PlannerConfig
from asoc_ros.robot_description import load_robot_description, RobotDescription
from asoc_ros.rolling import load_shares, wheel_loads
from asoc_ros.safety import check_tilt
from asoc_ros.sim.model import SimConfig
from asoc_ros.sim.noise import FixConfig, PositionFixSource, SensorNoise, SensorNoiseConfig
from asoc_ros.sim.start import sensor_seeds, start_pose
from asoc_ros.sim.world import World
from asoc_ros.terrain import TerrainConfig
from asoc_ros.terrain_estimation import TerrainEstimator
from asoc_ros.wire import wire_stamp, wire_yaw
import numpy as np
from tqdm import tqdm

#: Time after the path ends that is still simulated (the robot settles on the goal).
TAIL_S = 1.0


@dataclasses.dataclass(frozen=True)
class TrialConfig:
    """
    One closed-loop run.

    :ivar sigma_cm: Terrain roughness, cm.
    :ivar seed: Terrain seed (sensor noise and fixes are seeded from it too).
    :ivar absolute_position: Fuse 0.5 Hz position fixes into the odometry.
    :ivar terrain: Controller and odometry use terrain angles (False: flat assumption).
    :ivar terrain_source: The paper's perfect knowledge (ground truth) or the force-sensor
        estimator, as the terrain_estimator node's ``source``.
    :ivar noise: Sensor noise on.
    :ivar fix_rate: Absolute position rate, Hz.
    :ivar fix_noise: Std of each fix's x and y, m (the sim's ``fix_position_noise``; 0:
        exact fixes, as the paper's absolute position updates read).
    :ivar imu_yaw: Odometry takes the yaw rate from the IMU (our default); False is the
        paper's "simple dead reckoning" from the wheels alone.
    :ivar planner_acceleration: > 0: the planned follower (:mod:`asoc_ros.planning`) with
        this acceleration limit (the friction circle), m/s^2; 0: the paper's reference and
        follower.
    :ivar planner_gain: The planned follower's position gain, 1/s (None: its default).
    :ivar perfect_state: The follower and the controller's frame get MuJoCo's true pose
        instead of the odometry estimate (the ablation's "perfect state" row).
    :ivar odometry: ``(field, value)`` pairs over the odometry's defaults, e.g.
        ``(('use_accelerometer', True),)`` (the ablation's IMU rows).
    :ivar accel_bias: Std of the IMU's constant acceleration bias, m/s^2 (the sim's
        ``accel_bias_noise``).
    :ivar wheel_loads: Each wheel's share of its axle's rolling in the odometry (with
        ``wheel_contact``) from its load instead of its drive torque: ``'axle_wrench'``
        the loads the axle's force sensor implies (:func:`asoc_ros.rolling.wheel_loads`),
        ``'contact'`` MuJoCo's contact forces (an oracle no robot has); the ablation's
        per-wheel contact rows.  None: the torque's.
    """

    sigma_cm: float = 0.0
    seed: int = 0
    absolute_position: bool = True
    terrain: bool = True
    terrain_source: TerrainSource = TerrainSource.GROUND_TRUTH
    noise: bool = True
    fix_rate: float = FixConfig.rate
    fix_noise: float = FixConfig.position_noise
    imu_yaw: bool = True
    planner_acceleration: float = 0.0
    planner_gain: Optional[float] = None
    perfect_state: bool = False
    odometry: tuple = ()
    accel_bias: float = SensorNoiseConfig.accel_bias
    wheel_loads: Optional[str] = None

    def __post_init__(self) -> None:
        if self.wheel_loads not in (None, 'axle_wrench', 'contact'):
            raise ValueError(f"wheel_loads must be None, 'axle_wrench' or 'contact', got "
                             f'{self.wheel_loads!r}')
        if not isinstance(self.terrain_source, TerrainSource):
            try:
                source = TerrainSource(self.terrain_source)
            except ValueError:
                raise ValueError(f'terrain_source must be one of '
                                 f'{[s.value for s in TerrainSource]}, got '
                                 f'{self.terrain_source!r}') from None
            object.__setattr__(self, 'terrain_source', source)


def with_accelerometer(base: TrialConfig, bias: Optional[float]) -> TrialConfig:
    """
    Return ``base`` with the odometry's velocity carried by the IMU (``use_accelerometer``).

    Its accelerometer has a bias of std ``bias``, m/s^2; None: ``base`` (the wheels').
    """
    return base if bias is None else dataclasses.replace(
        base, odometry=(*base.odometry, ('use_accelerometer', True)), accel_bias=bias)


@dataclasses.dataclass
class TrialResult:
    """Metrics and the logged trace of one run."""

    config: TrialConfig
    metrics: TrackingErrors
    times: np.ndarray
    true_xy: np.ndarray
    estimated_xy: np.ndarray
    desired_xy: np.ndarray
    gamma_error_deg: float
    #: The estimate's mean normalised error squared, x-y, yaw and the body velocity, from
    #: the run's second second on: 2, 1 and 2 where its covariances are honest.
    nees: tuple[float, float, float] = (math.nan, math.nan, math.nan)


def run_trial(config: TrialConfig, robot: Optional[RobotDescription] = None,
              trajectory: Optional[Trajectory] = None,
              sim_config: SimConfig = SimConfig(),
              on_step: Optional[Callable[[World, float], None]] = None) -> TrialResult:
    """
    Run one closed-loop trial of the square (or ``trajectory``) and score it.

    ``on_step(world, t)`` is called after every control period (``render --trial`` takes
    its frames there).
    """
    robot = robot or load_robot_description()
    trajectory = trajectory or square()
    world = World(robot, sim_config, TerrainConfig(sigma=config.sigma_cm / 100.0,
                                                   seed=config.seed))
    world.reset(x=float(trajectory.points[0, 0]), y=float(trajectory.points[0, 1]))
    # The sim node's default sensors, seeded per trial.
    noise_seed, fix_seed = sensor_seeds(config.seed)
    noise = SensorNoise(config.noise, seed=noise_seed,
                        config=SensorNoiseConfig(accel_bias=config.accel_bias))
    fixes = PositionFixSource(FixConfig(rate=config.fix_rate if config.absolute_position
                                        else 0.0, position_noise=config.fix_noise),
                              seed=fix_seed)
    *start, z0 = start_pose(world)
    odometry = OdometryEstimator(robot, dataclasses.replace(OdometryConfig(
        terrain_compensation=config.terrain, use_gyro=config.imu_yaw), **dict(config.odometry)),
        pose=start, z=z0)
    controller = AsocController(robot, ControllerConfig(terrain_compensation=config.terrain))
    estimator = TerrainEstimator(robot)
    if config.planner_acceleration > 0.0:
        planner = PlannerConfig(acceleration=config.planner_acceleration)
        if config.planner_gain is not None:
            planner = dataclasses.replace(planner, position_gain=config.planner_gain)
        follower = PlannedFollower(trajectory, planner, FollowerConfig().yaw_gain)
    else:
        follower = PathFollower(trajectory, FollowerConfig())
    dt = sim_config.control_period
    steps = int(round((trajectory.duration + TAIL_S) / dt))
    times, true_xy, est_xy, gamma_err, nees = [], [], [], [], []
    # What the nodes do with the messages of each step, so that the lockstep graph
    # computes these very numbers (test_lockstep_e2e): times are stamps read back from
    # their messages, intervals are differences of stamps, headings pass through
    # quaternions, and the odometry integrates joint state k with the terrain angles of
    # joint state k - 1 (the terrain estimator answers the same joint state as the
    # odometry node, so its answer comes after).
    t_last = gamma_last = accepted = None
    for _ in range(steps):
        reading = noise(world.read())
        t = wire_stamp(reading.stamp)
        true_beta, true_gamma = world.terrain_inclination()
        if config.terrain_source is TerrainSource.FORCE:
            gamma = estimator.update(reading.axle_force, reading.wheel_effort, reading.alpha,
                                     reading.beta, reading.imu_orientation,
                                     dt if t_last is None else t - t_last)
            sent_beta = reading.beta  # what the estimator node publishes beside gamma
        else:
            gamma, sent_beta = true_gamma, true_beta
        # The controller and odometry nodes refuse a terrain_inclination message with an
        # angle beyond max_tilt (a wheel on a terrain edge can report 61 deg) and keep the
        # last one they took; so does the trial, by their check (the lockstep graph
        # computes these numbers).
        try:
            check_tilt(sent_beta, gamma, controller.config.max_tilt)
            accepted = gamma
        except ValueError:
            gamma = accepted
        gamma_err.append(np.abs((0.0 if gamma is None else gamma) - true_gamma).mean())
        beta = reading.beta  # the axle roll joint's encoder
        if t_last is not None:
            odometry.predict(reading.wheel_velocity, reading.alpha, t - t_last, beta,
                             gamma_last, reading.imu_angular_velocity,
                             specific_force=reading.imu_linear_acceleration,
                             attitude=reading.imu_orientation, alpha_rate=reading.alpha_rate,
                             beta_rate=reading.beta_rate, wheel_effort=reading.wheel_effort,
                             wheel_share=_shares(config.wheel_loads, world, reading))
        pose = reading.base_position
        # The sim samples its fixes at the raw physics stamp.
        fix = fixes.sample(reading.stamp, float(pose[0]), float(pose[1]),
                           yaw_of(reading.base_orientation))
        if fix is not None:
            odometry.correct(fix[0], fix[1], wire_yaw(fix[2]), fix[3])
        if config.perfect_state:
            x, y, yaw, tilt = pose[0], pose[1], yaw_of(reading.base_orientation), ()
        else:  # the odometry's quaternion is tilted by its roll and pitch
            (x, y, yaw), tilt = odometry.pose, (odometry.tilt.roll, odometry.tilt.pitch)
        state = np.array([x, y, wire_yaw(float(yaw), *tilt)])
        velocity, omega = follower.command(t, state)
        out = controller.command(Command(Frame.INERTIAL, np.array([*velocity, omega])),
                                 reading.alpha, update_interval(t_last, t, dt),
                                 float(state[2]), beta, gamma)
        world.step(out.wheel_speeds)
        t_last, gamma_last = t, gamma
        if on_step is not None:
            on_step(world, t)
        times.append(t)
        true_xy.append(pose[:2].copy())
        est_xy.append(odometry.pose[:2].copy())
        if t >= 1.0:
            nees.append(_nees(odometry, pose, yaw_of(reading.base_orientation),
                              reading.base_linear_velocity))
    times, true_xy, est_xy = np.array(times), np.array(true_xy), np.array(est_xy)
    metrics = tracking_errors(times, true_xy, trajectory, robot.body_length)
    desired, _ = trajectory.sample(times)
    return TrialResult(config, metrics, times, true_xy, est_xy, desired,
                       float(np.degrees(np.mean(gamma_err))),
                       tuple(float(v) for v in np.mean(nees, axis=0)))


def _shares(loads: Optional[str], world: World, reading) -> Optional[np.ndarray]:
    # TrialConfig.wheel_loads: the wheels' shares from their loads, or None (the torque's).
    if loads is None:
        return None
    robot = world.robot
    return load_shares(wheel_loads(reading.axle_force, robot.l_split, robot.wheel_radius)
                       if loads == 'axle_wrench' else world.wheel_normal_forces())


def _nees(odometry: OdometryEstimator, position, yaw: float, velocity) -> tuple:
    """Return the normalised errors squared against MuJoCo: x-y, yaw, body velocity."""
    x, y, est_yaw = odometry.pose.tolist()
    vx, vy = odometry.twist[:2].tolist()
    c, s = math.cos(yaw), math.sin(yaw)  # MuJoCo's world velocity in the body frame
    cov = odometry.covariance
    return (_quadratic(float(position[0]) - x, float(position[1]) - y, cov[:2, :2]),
            wrap_angle(yaw - est_yaw) ** 2 / float(cov[2, 2]),
            _quadratic(c * velocity[0] + s * velocity[1] - vx,
                       c * velocity[1] - s * velocity[0] - vy,
                       odometry.velocity_covariance()))


def _quadratic(e0: float, e1: float, cov) -> float:
    """Return ``e^T cov^-1 e`` for a 2-vector and a 2 x 2 covariance, on floats."""
    (p00, p01), (_, p11) = cov.tolist()  # every trial step: numpy's solve cost 26 us
    return (p11 * e0 * e0 - 2.0 * p01 * e0 * e1 + p00 * e1 * e1) / (p00 * p11 - p01 * p01)


def _run(config: TrialConfig) -> TrialResult:
    return run_trial(config)


def run_many(configs: Sequence[TrialConfig], workers: int = 0,
             progress: bool = True) -> list[TrialResult]:
    """Run trials in worker processes (``workers`` 0 = one per core) with a progress bar."""
    workers = workers or max(1, min(len(configs), os.cpu_count() or 1))
    results: list[Optional[TrialResult]] = [None] * len(configs)
    bar = tqdm(total=len(configs), unit='trial', disable=not progress, file=sys.stderr)
    with bar:
        if workers == 1:
            for i, config in enumerate(configs):
                results[i] = _run(config)
                bar.update()
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(_run, c): i for i, c in enumerate(configs)}
                for future in as_completed(futures):
                    results[futures[future]] = future.result()
                    bar.update()
    return results  # type: ignore[return-value]
