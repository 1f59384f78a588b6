"""
Where the tracking error comes from: the ablation table (executable ``ablation``).

Each row adds one source of error to the one above it, on the paper's square at each
Table III sigma, with the same seeds (no rclpy):

1. the **floor**: the planned reference (|a| <= A, the friction circle) driven perfectly, scored
   against the paper's timed path; no simulation, the same at every sigma;
2. the planned follower on MuJoCo with **perfect state** (the follower and the
   controller's frame get the true pose) and true terrain angles: what execution adds
   (wheel slip and skid, contact, the inner loop's lag);
3. + the **odometry** (wheels, IMU yaw, 0.5 Hz fixes), true terrain: what estimation adds;
   then the same with better fixes, of 1 cm std (an RTK receiver's) and exact (the paper
   gives its updates no noise), instead of the sim's 2 cm: what the fixes' noise costs;
   then the same with each wheel's share of its axle's rolling by its load, as the axle's
   force sensor gives it and as MuJoCo's contacts do (what per-wheel contact is worth);
   the same with the heading turned at the gyro's body z rate instead of the yaw's
   own rate (``gyro_vertical`` off, the odometry before 2026-12-17); the
   same with the IMU's acceleration fused into the velocity
   (``use_accelerometer``): an ideal IMU carrying the velocity, the same IMU with a
   0.05 m/s^2 bias (a MEMS part's), and that bias estimated from the wheels; then the
   Kalman filter of :mod:`asoc_ros.inertial` (the bias learnt from the fixes) with an
   ideal IMU and with the 0.05 m/s^2 bias, and told that the ideal IMU has no bias (what
   learning the bias from the fixes costs);
4. + the **estimated terrain** (axle force sensors) instead of the true angles;

then rows 2-4 again with the paper's follower (corners turned at once).

``ablation --seeds 5 [--json] [--planner A] [--workers N]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from typing import Optional, Sequence

from asoc_ros.closed_loop import run_many, TrialConfig
from asoc_ros.code_version import physics_versions
from asoc_ros.experiments import TABLE_III_SIGMAS_CM
from asoc_ros.inertial import InertialConfig
from asoc_ros.node_parameters import PathFollowerParameters, TerrainSource
from asoc_ros.odometry import AccelerometerFilter
from asoc_ros.params import option_type
from asoc_ros.path import square, tracking_errors
from asoc_ros.planning import plan_reference, PlannerConfig
from asoc_ros.robot_description import load_robot_description
import numpy as np

#: The complementary filter: the IMU carries the velocity, the wheels only pull it back
#: over 10 s, no bias estimate.
INERTIAL = (('use_accelerometer', True),
            ('accelerometer_filter', AccelerometerFilter.COMPLEMENTARY),
            ('wheel_velocity_tau', 10.0), ('accel_bias_tau', 1000.0))
#: The Kalman filter (asoc_ros.inertial): the bias learnt from the fixes.
KALMAN = (('use_accelerometer', True), ('accelerometer_filter', AccelerometerFilter.KALMAN))
#: The Kalman filter told the bias is zero and stays so: what learning it costs.
KNOWN_BIAS = InertialConfig(bias_std=1e-6, bias_walk=0.0)
#: (row name, trial settings over TrialConfig's defaults); 'A' is the planner's limit.
VARIANTS = (
    ('planned, perfect state', {'perfect_state': True}),
    ('planned, + odometry', {}),
    ('planned, + odometry, fixes of 1 cm std (RTK-grade) instead of 2', {'fix_noise': 0.01}),
    ("planned, + odometry, exact fixes (the paper's absolute position updates)",
     {'fix_noise': 0.0}),
    ("planned, + odometry, each wheel's share by its load from the axle force sensor",
     {'wheel_loads': 'axle_wrench'}),
    ("planned, + odometry, each wheel's share by MuJoCo's contact force (an oracle)",
     {'wheel_loads': 'contact'}),
    ('planned, + odometry, heading from the gyro body z rate (gyro_vertical off)',
     {'odometry': (('gyro_vertical', False),)}),
    ('planned, + odometry, IMU velocity: ideal IMU, wheels as weak aid (10 s)',
     {'odometry': INERTIAL}),
    ('planned, + odometry, IMU velocity: the same with a 0.05 m/s^2 accelerometer bias',
     {'odometry': INERTIAL, 'accel_bias': 0.05}),
    ('planned, + odometry, IMU velocity: 0.05 m/s^2 bias, estimated from the wheels',
     {'odometry': (('use_accelerometer', True),
                   ('accelerometer_filter', AccelerometerFilter.COMPLEMENTARY)),
      'accel_bias': 0.05}),
    ('planned, + odometry, IMU velocity, Kalman: ideal IMU', {'odometry': KALMAN}),
    ('planned, + odometry, IMU velocity, Kalman: 0.05 m/s^2 bias, learnt from the fixes',
     {'odometry': KALMAN, 'accel_bias': 0.05}),
    ('planned, + odometry, IMU velocity, Kalman: ideal IMU, known to have no bias',
     {'odometry': KALMAN + (('inertial', KNOWN_BIAS),)}),
    ('planned, + odometry, + estimated terrain', {'terrain_source': TerrainSource.FORCE}),
    ('paper follower, perfect state', {'perfect_state': True, 'planner_acceleration': 0.0}),
    ('paper follower, + odometry', {'planner_acceleration': 0.0}),
    ('paper follower, + odometry, + estimated terrain',
     {'planner_acceleration': 0.0, 'terrain_source': TerrainSource.FORCE}),
)


def floor_pct(acceleration: float, dt: float = 0.01) -> float:
    """Return the RMS (% body) of the planned reference itself against the paper's square."""
    trajectory = square()
    reference = plan_reference(trajectory, acceleration, PlannerConfig().dt)
    times = np.arange(0.0, trajectory.duration + dt / 2, dt)
    xy = np.column_stack([np.interp(times, reference.times, reference.position[:, i])
                          for i in (0, 1)])
    return tracking_errors(times, xy, trajectory,
                           load_robot_description().body_length).rms_pct_body


def ablation_table(seeds: int, workers: int = 0, progress: bool = True,
                   acceleration: float = PlannerConfig().acceleration,
                   sigmas_cm: Sequence[float] = TABLE_III_SIGMAS_CM) -> list[dict]:
    """
    Run the ablation (module docstring); return one row per variant.

    Each row: ``name``, then per sigma ``rms_<sigma>`` and ``std_<sigma>`` (% body, over
    ``seeds`` seeds).
    """
    configs = []
    for _, overrides in VARIANTS:
        values = {'planner_acceleration': acceleration, **overrides}
        configs += [dataclasses.replace(TrialConfig(sigma_cm=s, seed=k), **values)
                    for s in sigmas_cm for k in range(seeds)]
    results = run_many(configs, workers, progress)
    floor = round(floor_pct(acceleration), 3)
    rows = [{'name': f'floor: the plan (a <= {acceleration:g} m/s^2) driven perfectly',
             **{f'rms_{s}': floor for s in sigmas_cm}, **{f'std_{s}': 0.0 for s in sigmas_cm}}]
    for i, (name, _) in enumerate(VARIANTS):
        row = {'name': name}
        mine = results[i * len(sigmas_cm) * seeds:(i + 1) * len(sigmas_cm) * seeds]
        for s in sigmas_cm:
            rms = np.array([r.metrics.rms_pct_body for r in mine if r.config.sigma_cm == s])
            row[f'rms_{s}'] = round(float(rms.mean()), 3)
            row[f'std_{s}'] = round(float(rms.std()), 3)
        rows.append(row)
    return rows


def format_ablation(rows: Sequence[dict], sigmas_cm: Sequence[float] = TABLE_III_SIGMAS_CM,
                    seeds: int = 0) -> str:
    """Return the ablation as a Markdown table (mean ± std over seeds, % body)."""
    lines = [f'Ablation: RMS tracking error (% body), mean ± std over {seeds} seeds',
             '', '| row | ' + ' | '.join(f'σ = {s:g} cm' for s in sigmas_cm) + ' |',
             '|---' * (1 + len(sigmas_cm)) + '|']
    for row in rows:
        lines.append(f'| {row["name"]} | ' + ' | '.join(
            f'{row[f"rms_{s}"]:.2f} ± {row[f"std_{s}"]:.2f}' for s in sigmas_cm) + ' |')
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros ablation``."""
    parser = argparse.ArgumentParser(prog='ablation', description=__doc__.split('\n')[1])
    parser.add_argument('--seeds', type=int, default=5, help='terrain seeds per cell')
    parser.add_argument('--workers', type=int, default=0, help='processes (0 = one per core)')
    parser.add_argument('--planner', default=PlannerConfig().acceleration, metavar='A',
                        type=option_type(PathFollowerParameters, 'planner.acceleration'),
                        help='acceleration limit of the planned rows, m/s^2 (> 0)')
    parser.add_argument('--json', action='store_true', help='print the rows as JSON only')
    args = parser.parse_args(argv)
    if args.seeds < 1 or not args.planner > 0.0:
        parser.error('--seeds must be >= 1 and --planner > 0')
    start = time.monotonic()
    rows = ablation_table(args.seeds, args.workers, not args.json or sys.stderr.isatty(),
                          args.planner)
    if args.json:
        physics = physics_versions()  # each row keeps what its numbers were computed with
        print(json.dumps([dict(row, physics=physics) for row in rows]))
    else:
        print(format_ablation(rows, seeds=args.seeds))
        print(f'({time.monotonic() - start:.1f} s, {physics_versions()})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
