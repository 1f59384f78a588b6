"""
The paper's simulation study (§VI, Tables III and IV), headless: no DDS.

Each cell is a set of closed-loop trials (:mod:`asoc_ros.closed_loop`: the nodes' core
objects in the graph's order), over terrain seeds, scored as the paper scores them.  The
follower is the ROS graph's (the planned reference, ``PlannerConfig``'s limit) unless
``--planner 0`` asks for the paper's reference and follower, the paper's setting.

Executable ``experiments``: ``experiments --table 3 --seeds 3 --json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import sys
import time
from typing import Optional, Sequence

from asoc_ros.closed_loop import run_many, TrialConfig, TrialResult, with_accelerometer
from asoc_ros.code_version import physics_versions
from asoc_ros.node_parameters import PathFollowerParameters, SimParameters, TerrainSource
from asoc_ros.params import option_type
from asoc_ros.planning import PlannerConfig
from asoc_ros.plots import plot_paths
import numpy as np

PAPER_TABLE_III = {0.0: 8.67, 1.5: 8.89, 3.0: 10.48, 4.5: 11.59}
PAPER_TABLE_IV = {(True, True): 6.96, (True, False): 17.71, (False, True): 21.28,
                  (False, False): 86.31}
TABLE_III_SIGMAS_CM = (0.0, 1.5, 3.0, 4.5)
TABLE_IV_SIGMA_CM = 4.5
#: What every row says of the trials it scores, besides the table's own axes: the
#: settings a table's ``base`` trial carries into every cell.
SETTINGS = ('planner_acceleration', 'fix_noise')


def _settings(base: TrialConfig) -> dict:
    return {name: getattr(base, name) for name in SETTINGS}


def table_three(seeds: int, workers: int = 0, progress: bool = True,
                base: TrialConfig = TrialConfig()):
    """
    Table III: RMS error per sigma (absolute position on, perfect terrain knowledge).

    Every cell is ``base`` (its follower, fixes, odometry) at that sigma and seed.
    """
    configs = [dataclasses.replace(base, sigma_cm=s, seed=k)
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
                     **_settings(base), 'paper_rms_pct_body': PAPER_TABLE_III[s]})
    return rows, results


def table_four(seeds: int, workers: int = 0, progress: bool = True,
               sigma_cm: float = TABLE_IV_SIGMA_CM, imu_yaw: bool = False,
               base: TrialConfig = TrialConfig()):
    """
    Table IV: absolute position yes/no x terrain knowledge yes/no at one sigma.

    By default with the paper's wheel-only dead reckoning (``imu_yaw`` False) and follower;
    every cell is ``base`` otherwise.
    """
    combos = [(True, True), (True, False), (False, True), (False, False)]
    configs = [dataclasses.replace(base, sigma_cm=sigma_cm, seed=k, absolute_position=a,
                                   terrain=t, imu_yaw=imu_yaw)
               for a, t in combos for k in range(seeds)]
    results = run_many(configs, workers, progress)
    rows = []
    for a, t in combos:
        runs = [r for r in results if (r.config.absolute_position, r.config.terrain) == (a, t)]
        rms = np.array([r.metrics.rms_pct_body for r in runs])
        rows.append({'absolute_position': a, 'terrain': t, 'sigma_cm': sigma_cm,
                     'imu_yaw': imu_yaw, **_settings(base),
                     'rms_pct_body': round(float(rms.mean()), 3),
                     'rms_std': round(float(rms.std()), 3),
                     'contour_rms_pct_body': round(float(np.mean(
                         [r.metrics.contour_rms_pct_body for r in runs])), 3),
                     'paper_rms_pct_body': PAPER_TABLE_IV[(a, t)]})
    return rows, results


def estimator_table(seeds: int, workers: int = 0, progress: bool = True,
                    base: TrialConfig = TrialConfig()):
    """Compare the force-sensor terrain estimator with ground truth, per sigma (fixes on)."""
    configs = [dataclasses.replace(base, sigma_cm=s, seed=k, terrain_source=TerrainSource.FORCE)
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
    parser.add_argument('--planner', default=PlannerConfig().acceleration, metavar='A',
                        type=option_type(PathFollowerParameters, 'planner.acceleration'),
                        help='every table with the planned follower, |a| <= A '
                        "m/s^2, the ROS graph's default (0: the paper's reference and "
                        "follower, the paper's setting)")
    parser.add_argument('--accelerometer', default=None, metavar='BIAS',
                        type=option_type(SimParameters, 'accel_bias_noise'),
                        help="Table III with the odometry's velocity carried by the IMU "
                             '(use_accelerometer), its accelerometer biased by std BIAS m/s^2')
    parser.add_argument('--fix-noise', default=TrialConfig.fix_noise, metavar='M',
                        type=option_type(SimParameters, 'fix_position_noise'),
                        help='every table with fixes of std M m per axis (default '
                             "%(default)s, the sim's; 0: exact, as the paper's updates)")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error('--seeds must be >= 1')
    base = TrialConfig(planner_acceleration=args.planner, fix_noise=args.fix_noise)
    start = time.monotonic()
    output = {}
    progress = not args.json or sys.stderr.isatty()
    if args.table in ('3', 'all'):
        rows, results = table_three(args.seeds, args.workers, progress,
                                    with_accelerometer(base, args.accelerometer))
        output['table_3'] = rows
        if not args.no_plots:
            firsts = [next(r for r in results if r.config.sigma_cm == s)
                      for s in TABLE_III_SIGMAS_CM]
            plot_trials(firsts, [f'sigma {s} cm' for s in TABLE_III_SIGMAS_CM],
                        args.out_dir / 'fig10_square_by_sigma.png',
                        'Square at 1.5 m/s on rough terrain (seed 0), like Fig. 10')
    if args.table in ('4', 'all'):
        rows, results = table_four(args.seeds, args.workers, progress, base=base)
        output['table_4'] = rows
        if args.table == 'all':
            output['table_4_imu'], _ = table_four(args.seeds, args.workers, progress,
                                                  imu_yaw=True, base=base)
        if not args.no_plots:
            firsts = [next(r for r in results
                           if (r.config.absolute_position, r.config.terrain) == k)
                      for k in PAPER_TABLE_IV]
            labels = [f'{"abs" if a else "no abs"}, {"w/" if t else "w/o"} terrain'
                      for a, t in PAPER_TABLE_IV]
            plot_trials(firsts, labels, args.out_dir / 'fig11_knowledge.png',
                        f'Controller knowledge, sigma {TABLE_IV_SIGMA_CM} cm, like Fig. 11')
    if args.table in ('estimator', 'all'):
        rows, _ = estimator_table(args.seeds, args.workers, progress, base)
        output['estimator'] = rows
    if args.json:
        physics = physics_versions()  # each row keeps what its numbers were computed with
        for rows in output.values():
            for row in rows:
                row['physics'] = physics
        if args.table == 'all':
            print(json.dumps(output))
        else:
            print(json.dumps(next(iter(output.values()))))
        return 0
    graph = " (the ROS graph's default)" if args.planner == PlannerConfig().acceleration else ''
    print(f'Follower: the planned reference, |a| <= {args.planner} m/s^2{graph}'
          if args.planner > 0.0 else "Follower: the paper's reference and follower")
    print(f'Position fixes (where on): 0.5 Hz, {args.fix_noise * 100:g} cm std per axis\n')
    if 'table_3' in output:
        _print_table_three(output['table_3'])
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
    print(f'({time.monotonic() - start:.1f} s, {args.seeds} seed(s) per cell, '
          f'{physics_versions()})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
