"""
The paper's simulation study (§VI, Tables III and IV), headless: no DDS.

Longer than 350 lines by the ``experiments`` command line and its table printing, kept
beside the trial they report on.

Each trial composes the same core objects the ROS nodes use, in the order the ROS graph
runs them every control period: sensors (with the sim node's noise model) ->
terrain angles (ground truth, or the force-sensor estimator) -> odometry (dead
reckoning, fused with 0.5 Hz fixes when absolute position is on) -> path follower
(feed-forward + feedback on the odometry estimate) -> controller (Fig. 8: inertial to
body with the odometry yaw, eq 6, eq 9) -> MuJoCo.

Executable ``experiments``: ``experiments --table 3 --seeds 3 --json``.
"""

from __future__ import annotations

import argparse
from concurrent.futures import as_completed, ProcessPoolExecutor
import dataclasses
import json
import os
from pathlib import Path
import sys
import time
from typing import Callable, Optional, Sequence

from asoc_ros.control import AsocController, Command, ControllerConfig, Frame, update_interval
from asoc_ros.geometry import yaw_of
from asoc_ros.node_parameters import TerrainSource
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.path import (
    FollowerConfig, PathFollower, square, tracking_errors, TrackingErrors, Trajectory
)
from asoc_ros.planning import PlannedFollower, PlannerConfig
from asoc_ros.plots import plot_paths
from asoc_ros.robot_description import load_robot_description, RobotDescription
from asoc_ros.sim.model import SimConfig
from asoc_ros.sim.noise import FixConfig, PositionFixSource, SensorNoise, SensorNoiseConfig
from asoc_ros.sim.world import World
from asoc_ros.terrain import TerrainConfig
from asoc_ros.terrain_estimation import TerrainEstimator
from asoc_ros.wire import wire_stamp, wire_yaw
import numpy as np
from tqdm import tqdm

PAPER_TABLE_III = {0.0: 8.67, 1.5: 8.89, 3.0: 10.48, 4.5: 11.59}
PAPER_TABLE_IV = {(True, True): 6.96, (True, False): 17.71, (False, True): 21.28,
                  (False, False): 86.31}
TABLE_III_SIGMAS_CM = (0.0, 1.5, 3.0, 4.5)
TABLE_IV_SIGMA_CM = 4.5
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
    :ivar imu_yaw: Odometry takes the yaw rate from the IMU (our default); False is the
        paper's "simple dead reckoning" from the wheels alone.
    :ivar planner_acceleration: > 0: the planned follower (:mod:`asoc_ros.planning`) with
        this per-axis limit, m/s^2; 0: the paper's reference and follower.
    :ivar planner_gain: The planned follower's position gain, 1/s (None: its default).
    :ivar perfect_state: The follower and the controller's frame get MuJoCo's true pose
        instead of the odometry estimate (the ablation's "perfect state" row).
    :ivar odometry: ``(field, value)`` pairs over the odometry's defaults, e.g.
        ``(('use_accelerometer', True),)`` (the ablation's IMU rows).
    :ivar accel_bias: Std of the IMU's constant acceleration bias, m/s^2 (the sim's
        ``accel_bias_noise``).
    """

    sigma_cm: float = 0.0
    seed: int = 0
    absolute_position: bool = True
    terrain: bool = True
    terrain_source: TerrainSource = TerrainSource.GROUND_TRUTH
    noise: bool = True
    fix_rate: float = FixConfig.rate
    imu_yaw: bool = True
    planner_acceleration: float = 0.0
    planner_gain: Optional[float] = None
    perfect_state: bool = False
    odometry: tuple = ()
    accel_bias: float = SensorNoiseConfig.accel_bias

    def __post_init__(self) -> None:
        if not isinstance(self.terrain_source, TerrainSource):
            try:
                source = TerrainSource(self.terrain_source)
            except ValueError:
                raise ValueError(f'terrain_source must be one of '
                                 f'{[s.value for s in TerrainSource]}, got '
                                 f'{self.terrain_source!r}') from None
            object.__setattr__(self, 'terrain_source', source)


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
    noise = SensorNoise(config.noise, seed=1000 + config.seed,
                        config=SensorNoiseConfig(accel_bias=config.accel_bias))
    fixes = PositionFixSource(FixConfig(rate=config.fix_rate if config.absolute_position
                                        else 0.0), seed=2000 + config.seed)
    start = world.base_pose()
    odometry = OdometryEstimator(robot, dataclasses.replace(OdometryConfig(
        terrain_compensation=config.terrain, use_gyro=config.imu_yaw), **dict(config.odometry)),
        pose=start)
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
    times, true_xy, est_xy, gamma_err = [], [], [], []
    # What the nodes do with the messages of each step, so that the lockstep graph
    # computes these very numbers (test_lockstep_e2e): times are stamps read back from
    # their messages, intervals are differences of stamps, headings pass through
    # quaternions, and the odometry integrates joint state k with the terrain angles of
    # joint state k - 1 (the terrain estimator answers the same joint state as the
    # odometry node, so its answer comes after).
    t_last = gamma_last = None
    for _ in range(steps):
        reading = noise(world.read())
        t = wire_stamp(reading.stamp)
        true_beta, true_gamma = world.terrain_inclination()
        if config.terrain_source is TerrainSource.FORCE:
            gamma = estimator.update(reading.axle_force, reading.wheel_effort, reading.alpha,
                                     reading.beta, reading.imu_orientation,
                                     dt if t_last is None else t - t_last)
        else:
            gamma = true_gamma
        gamma_err.append(np.abs(gamma - true_gamma).mean())
        beta = reading.beta  # the axle roll joint's encoder
        if t_last is not None:
            odometry.predict(reading.wheel_velocity, reading.alpha, t - t_last, beta,
                             gamma_last, reading.imu_angular_velocity,
                             specific_force=reading.imu_linear_acceleration,
                             attitude=reading.imu_orientation)
        pose = reading.base_position
        # The sim samples its fixes at the raw physics stamp.
        fix = fixes.sample(reading.stamp, float(pose[0]), float(pose[1]),
                           yaw_of(reading.base_orientation))
        if fix is not None:
            odometry.correct(fix[0], fix[1], wire_yaw(fix[2]), fix[3])
        x, y, yaw = ((pose[0], pose[1], yaw_of(reading.base_orientation))
                     if config.perfect_state else odometry.pose)
        state = np.array([x, y, wire_yaw(float(yaw))])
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
    times, true_xy, est_xy = np.array(times), np.array(true_xy), np.array(est_xy)
    metrics = tracking_errors(times, true_xy, trajectory, robot.body_length)
    desired, _ = trajectory.sample(times)
    return TrialResult(config, metrics, times, true_xy, est_xy, desired,
                       float(np.degrees(np.mean(gamma_err))))


# --------------------------------------------------------------------------- tables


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


def table_three(seeds: int, workers: int = 0, progress: bool = True,
                planner_acceleration: float = 0.0, accelerometer: Optional[float] = None):
    """
    Table III: RMS error per sigma (absolute position on, perfect terrain knowledge).

    ``accelerometer``: the odometry's velocity carried by the IMU (``use_accelerometer``),
    whose accelerometer has a bias of this std, m/s^2; None: the wheels'.
    """
    imu = {} if accelerometer is None else {
        'odometry': (('use_accelerometer', True),), 'accel_bias': accelerometer}
    configs = [TrialConfig(sigma_cm=s, seed=k, planner_acceleration=planner_acceleration,
                           **imu)
               for s in TABLE_III_SIGMAS_CM for k in range(seeds)]
    results = run_many(configs, workers, progress)
    rows = []
    for s in TABLE_III_SIGMAS_CM:
        runs = [r for r in results if r.config.sigma_cm == s]
        rms = np.array([r.metrics.rms_pct_body for r in runs])
        contour = np.array([r.metrics.contour_rms_pct_body for r in runs])
        rows.append({'sigma_cm': s, 'rms_pct_body': round(float(rms.mean()), 3),
                     'rms_std': round(float(rms.std()), 3),
                     'contour_rms_pct_body': round(float(contour.mean()), 3),
                     'paper_rms_pct_body': PAPER_TABLE_III[s]})
    return rows, results


def table_four(seeds: int, workers: int = 0, progress: bool = True,
               sigma_cm: float = TABLE_IV_SIGMA_CM, imu_yaw: bool = False):
    """
    Table IV: absolute position yes/no x terrain knowledge yes/no at one sigma.

    By default with the paper's wheel-only dead reckoning (``imu_yaw`` False).
    """
    combos = [(True, True), (True, False), (False, True), (False, False)]
    configs = [TrialConfig(sigma_cm=sigma_cm, seed=k, absolute_position=a, terrain=t,
                           imu_yaw=imu_yaw)
               for a, t in combos for k in range(seeds)]
    results = run_many(configs, workers, progress)
    rows = []
    for a, t in combos:
        runs = [r for r in results if (r.config.absolute_position, r.config.terrain) == (a, t)]
        rms = np.array([r.metrics.rms_pct_body for r in runs])
        rows.append({'absolute_position': a, 'terrain': t, 'sigma_cm': sigma_cm,
                     'imu_yaw': imu_yaw,
                     'rms_pct_body': round(float(rms.mean()), 3),
                     'rms_std': round(float(rms.std()), 3),
                     'contour_rms_pct_body': round(float(np.mean(
                         [r.metrics.contour_rms_pct_body for r in runs])), 3),
                     'paper_rms_pct_body': PAPER_TABLE_IV[(a, t)]})
    return rows, results


def estimator_table(seeds: int, workers: int = 0, progress: bool = True):
    """Compare the force-sensor terrain estimator with ground truth, per sigma (fixes on)."""
    configs = [TrialConfig(sigma_cm=s, seed=k, terrain_source=TerrainSource.FORCE)
               for s in TABLE_III_SIGMAS_CM for k in range(seeds)]
    results = run_many(configs, workers, progress)
    rows = []
    for s in TABLE_III_SIGMAS_CM:
        runs = [r for r in results if r.config.sigma_cm == s]
        rows.append({'sigma_cm': s,
                     'gamma_error_deg': round(float(np.mean(
                         [r.gamma_error_deg for r in runs])), 3),
                     'rms_pct_body': round(float(np.mean(
                         [r.metrics.rms_pct_body for r in runs])), 3)})
    return rows, results


def plot_trials(results: Sequence[TrialResult], labels: Sequence[str], path: Path,
                title: str) -> Path:
    """Top view of desired vs actual paths of trials (like Figs. 10 and 11)."""
    return plot_paths(results[0].desired_xy,
                      [(r.true_xy, f'{label} (RMS {r.metrics.rms_pct_body:.1f} % body)', '-')
                       for r, label in zip(results, labels)], path, title)


def _print_table_three(rows):
    print('Table III: RMS path tracking error (% body), absolute position at 0.5 Hz, '
          'perfect terrain knowledge, odometry yaw from the IMU')
    print(f'{"sigma (cm)":>10} | {"ours: mean ± std":>17} | {"contour RMS":>11} | {"paper":>6}')
    for r in rows:
        print(f'{r["sigma_cm"]:>10.1f} | {r["rms_pct_body"]:>8.2f} ± {r["rms_std"]:<6.2f} | '
              f'{r["contour_rms_pct_body"]:>11.2f} | {r["paper_rms_pct_body"]:>6.2f}')


def _print_table_four(rows):
    odometry = ('odometry yaw from the IMU gyro' if rows[0]['imu_yaw'] else
                "the paper's simple dead reckoning (wheels only)")
    print(f'Table IV: RMS path tracking error (% body) by controller knowledge, '
          f'sigma = {rows[0]["sigma_cm"]} cm, {odometry}')
    print(f'{"controller":>38} | {"ours: mean ± std":>17} | {"contour RMS":>11} | {"paper":>6}')
    for r in rows:
        name = (f'{"Absolute position" if r["absolute_position"] else "No absolute position"}'
                f' {"w/" if r["terrain"] else "w/o"} terrain')
        print(f'{name:>38} | {r["rms_pct_body"]:>8.2f} ± {r["rms_std"]:<6.2f} | '
              f'{r["contour_rms_pct_body"]:>11.2f} | {r["paper_rms_pct_body"]:>6.2f}')
    by = {(r['absolute_position'], r['terrain']): r['rms_pct_body'] for r in rows}
    for absolute, paper in ((False, 75.3), (True, 60.7)):
        ours = 100.0 * (1.0 - by[(absolute, True)] / by[(absolute, False)])
        print(f'terrain knowledge {"with" if absolute else "without"} absolute position: '
              f'{ours:+.1f} % reduction (paper {paper} %)')


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros experiments``."""
    parser = argparse.ArgumentParser(prog='experiments', description=__doc__.split('\n')[0])
    parser.add_argument('--table', choices=('3', '4', 'estimator', 'all'), default='all',
                        help='3, 4, the terrain estimator against ground truth, or all')
    parser.add_argument('--seeds', type=int, default=3, help='terrain seeds per cell')
    parser.add_argument('--json', action='store_true', help='print the table(s) as JSON only')
    parser.add_argument('--workers', type=int, default=0, help='processes (0 = one per core)')
    parser.add_argument('--out-dir', type=Path, default=Path('out/experiments'),
                        help='where the Fig. 10 / 11 PNGs go')
    parser.add_argument('--no-plots', action='store_true')
    parser.add_argument('--planner', type=float, default=0.0, metavar='A',
                        help='Table III with the planned follower, per-axis limit A m/s^2 '
                             '(0: the paper reference and follower)')
    parser.add_argument('--accelerometer', type=float, default=None, metavar='BIAS',
                        help="Table III with the odometry's velocity carried by the IMU "
                             '(use_accelerometer), its accelerometer biased by std BIAS m/s^2')
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error('--seeds must be >= 1')
    start = time.monotonic()
    output = {}
    progress = not args.json or sys.stderr.isatty()
    if args.table in ('3', 'all'):
        rows, results = table_three(args.seeds, args.workers, progress, args.planner,
                                    args.accelerometer)
        output['table_3'] = rows
        if not args.no_plots:
            firsts = [next(r for r in results if r.config.sigma_cm == s)
                      for s in TABLE_III_SIGMAS_CM]
            plot_trials(firsts, [f'sigma {s} cm' for s in TABLE_III_SIGMAS_CM],
                        args.out_dir / 'fig10_square_by_sigma.png',
                        'Square at 1.5 m/s on rough terrain (seed 0), like Fig. 10')
    if args.table in ('4', 'all'):
        rows, results = table_four(args.seeds, args.workers, progress)
        output['table_4'] = rows
        if args.table == 'all':
            output['table_4_imu'], _ = table_four(args.seeds, args.workers, progress,
                                                  imu_yaw=True)
        if not args.no_plots:
            firsts = [next(r for r in results
                           if (r.config.absolute_position, r.config.terrain) == k)
                      for k in PAPER_TABLE_IV]
            labels = [f'{"abs" if a else "no abs"}, {"w/" if t else "w/o"} terrain'
                      for a, t in PAPER_TABLE_IV]
            plot_trials(firsts, labels, args.out_dir / 'fig11_knowledge.png',
                        f'Controller knowledge, sigma {TABLE_IV_SIGMA_CM} cm, like Fig. 11')
    if args.table in ('estimator', 'all'):
        rows, _ = estimator_table(args.seeds, args.workers, progress)
        output['estimator'] = rows
    if args.json:
        if args.table == 'all':
            print(json.dumps(output))
        else:
            print(json.dumps(next(iter(output.values()))))
        return 0
    if 'table_3' in output:
        _print_table_three(output['table_3'])
        if args.planner > 0.0:
            print(f'(planned follower: reference planned with |a| <= {args.planner} m/s^2 '
                  'per axis)')
        print()
    if 'table_4' in output:
        _print_table_four(output['table_4'])
    if 'table_4_imu' in output:
        print()
        _print_table_four(output['table_4_imu'])
    if 'estimator' in output:
        print('\nTerrain estimator (axle force sensors) against ground truth, '
              'absolute position on')
        print(f'{"sigma (cm)":>10} | {"mean |gamma error| (deg)":>24} | '
              f'{"RMS with estimate (% body)":>26}')
        for r in output['estimator']:
            print(f'{r["sigma_cm"]:>10.1f} | {r["gamma_error_deg"]:>24.2f} | '
                  f'{r["rms_pct_body"]:>26.2f}')
    if not args.no_plots:
        print(f'\nFigures in {args.out_dir}/')
    print(f'({time.monotonic() - start:.1f} s, {args.seeds} seed(s) per cell)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
