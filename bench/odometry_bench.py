#!/usr/bin/env python3
"""
Benchmark: what the odometry's 3D rolling and its IMU velocity cost and buy.

1. Cost: ``OdometryEstimator.predict`` for one joint state (4 modules, terrain angles, the
   IMU's rates, force and attitude, the joints' rates), mean and p99 microseconds per
   call (the least of 3 interleaved rounds), for the wheels in eq 7's plane (``rolling:
   false``, the baseline), the wheels rolling in 3D with half of each axle's motion to
   each wheel (``wheel_contact: false``), the same weighted by each wheel's share of the
   drive torque (the default, ``rolling.effort_share``) and the Kalman IMU velocity
   (``use_accelerometer``, ``asoc_ros/inertial.py``), in the same run.
2. Accuracy: the planned follower's headless square (``closed_loop.run_trial``) on
   sigma = 0, 3 and 4.5 cm, seeds 0-2, with the sim's accelerometer biased by 0.05 m/s^2:
   the RMS tracking error and the estimate's mean distance from MuJoCo's base, each
   against the planar wheels.  (The ablation has all sigmas with 5 seeds: doc/paper.md.)
3. Covariance: the estimate's mean normalised error squared (x-y, 2 where the covariance
   is honest; yaw, 1; the body velocity, 2) with the default noise against the earlier
   one (``distance_noise`` 0.05, the wheels' 0.02 for the gyro's yaw), and how far dead
   reckoning drifts in one fix interval (2 s) without fixes, on the same terrain.
4. Fixes: the estimate's mean distance from MuJoCo's base (and the RMS) at sigma = 3 cm,
   seeds 0-4, with the sim's fixes of 2 cm std (the default, the baseline), 1 cm (an RTK
   receiver's), exact (the paper's absolute position updates, given no noise) and none:
   how much of the estimate's error is the fixes' own.
Run: ``./run.sh bench odometry``.
"""
import sys

from _timing import call_times
from asoc_ros.ablation import KALMAN
from asoc_ros.closed_loop import run_many, TrialConfig
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.planning import PlannerConfig
from asoc_ros.robot_description import load_robot_description
import numpy as np

PLANNED = PlannerConfig().acceleration  # the ROS graph's default plan

ROBOT = load_robot_description()
PLANAR = (('rolling', False),)
HALF = (('wheel_contact', False),)
VARIANTS = (('wheels, eq 7 planar', PLANAR), ('wheels, 3D, half each', HALF),
            ('wheels, 3D (default)', ()), ('Kalman IMU velocity', KALMAN))
SIGMAS = (0.0, 3.0, 4.5)
EARLIER = (('distance_noise', 0.05), ('gyro_yaw_noise', 0.02))


def predict_times(odometry: tuple, calls: int = 5000):
    rng = np.random.default_rng(0)
    n = ROBOT.num_modules
    estimator = OdometryEstimator(ROBOT, OdometryConfig(**dict(odometry)))
    speeds = rng.uniform(2.0, 4.0, 2 * n)
    alpha, beta = rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.2, 0.2, n)
    gamma = rng.uniform(-0.2, 0.2, (n, 2))
    rates, force = np.array([0.01, -0.02, 0.1]), np.array([0.3, -0.1, 9.8])
    attitude = np.array([0.999, 0.02, -0.03, 0.01])
    attitude /= np.linalg.norm(attitude)

    alpha_rate, beta_rate = rng.uniform(-0.5, 0.5, n), rng.uniform(-0.5, 0.5, n)
    effort = rng.uniform(-2.0, 2.0, 2 * n)

    def call():
        estimator.predict(speeds, alpha, 0.01, beta, gamma, rates, specific_force=force,
                          attitude=attitude, alpha_rate=alpha_rate, beta_rate=beta_rate,
                          wheel_effort=effort)
    return call_times(call, calls)


def accuracy(seeds: int = 3, sigmas=SIGMAS):
    configs = [TrialConfig(sigma_cm=s, seed=k, planner_acceleration=PLANNED, odometry=odometry,
                           accel_bias=0.05)
               for _, odometry in VARIANTS for s in sigmas for k in range(seeds)]
    results = iter(run_many(configs, progress=False))
    table = {}
    for name, _ in VARIANTS:
        for s in sigmas:
            runs = [next(results) for _ in range(seeds)]
            rms = np.mean([r.metrics.rms_pct_body for r in runs])
            off = np.mean([np.linalg.norm(r.true_xy - r.estimated_xy, axis=1).mean()
                           for r in runs])
            table[name, s] = (rms, 100.0 * off)
    return table


def consistency(seeds: int = 3, sigmas=SIGMAS, interval: float = 2.0):
    """Return {sigma: (NEES default, NEES earlier, drift RMS over ``interval``, cm)}."""
    rows = (((), True), (EARLIER, True), ((), False))  # default, earlier, no fixes
    configs = [TrialConfig(sigma_cm=s, seed=k, planner_acceleration=PLANNED, odometry=odometry,
                           absolute_position=fixes)
               for odometry, fixes in rows for s in sigmas for k in range(seeds)]
    results = iter(run_many(configs, progress=False))
    runs = {(i, s): [next(results) for _ in range(seeds)]
            for i in range(len(rows)) for s in sigmas}
    table = {}
    for s in sigmas:
        drift = []
        for r in runs[2, s]:  # no fixes: the change of the error over each interval
            lag = int(round(interval / np.median(np.diff(r.times))))
            error = r.true_xy - r.estimated_xy
            drift.append(np.linalg.norm(error[lag:] - error[:-lag], axis=1))
        table[s] = (np.mean([r.nees for r in runs[0, s]], axis=0),
                    np.mean([r.nees for r in runs[1, s]], axis=0),
                    100.0 * float(np.sqrt(np.mean(np.square(np.concatenate(drift))))))
    return table


FIXES = (('2 cm std (default)', {}), ('1 cm std (RTK-grade)', {'fix_noise': 0.01}),
         ("exact (the paper's updates)", {'fix_noise': 0.0}),
         ('none (dead reckoning)', {'absolute_position': False}))


def fix_quality(seeds: int = 5, sigma: float = 3.0):
    """Return {fixes: (mean distance of the estimate from MuJoCo's base, cm; RMS %)}."""
    configs = [TrialConfig(sigma_cm=sigma, seed=k, planner_acceleration=PLANNED, **fixes)
               for _, fixes in FIXES for k in range(seeds)]
    results = iter(run_many(configs, progress=False))
    table = {}
    for name, _ in FIXES:
        runs = [next(results) for _ in range(seeds)]
        table[name] = (100.0 * np.mean([np.linalg.norm(r.true_xy - r.estimated_xy,
                                                       axis=1).mean() for r in runs]),
                       np.mean([r.metrics.rms_pct_body for r in runs]))
    return table


def main() -> int:
    print('odometry predict, one joint state (4 modules, IMU), microseconds per call:')
    # Interleaved rounds, the least mean of each: run one after the other, the variants
    # met different phases of this VM (26 us apart on 2026-12-20 where timeit saw none).
    rounds = [{name: predict_times(odometry) for name, odometry in VARIANTS}
              for _ in range(3)]
    costs = {name: min((r[name] for r in rounds), key=lambda t: t[0]) for name, _ in VARIANTS}
    base = costs[VARIANTS[0][0]][0]
    for name, (mean, p99) in costs.items():
        print(f'  {name:>22}: mean {mean:6.1f}  p99 {p99:6.1f}  ({mean / base:.2f}x)')
    print('\nheadless square, planned follower, accelerometer bias 0.05 m/s^2, seeds 0-2:')
    table = accuracy()
    ok = True
    names = [name for name, _ in VARIANTS]
    for s in SIGMAS:
        p_rms, p_off = table[names[0], s]
        print(f'  sigma {s:3.1f} cm, {names[0]} (baseline): RMS {p_rms:5.2f} %, estimate '
              f'off by {p_off:.1f} cm')
        for name in names[1:]:
            rms, off = table[name, s]
            print(f'  sigma {s:3.1f} cm, {name}: RMS {rms:5.2f} % ({100 * (rms / p_rms - 1):+.1f} '
                  f'%), estimate off by {off:.1f} cm')
            ok = ok and rms > 0.0 and p_rms > 0.0
    # What both are for: rough terrain, where the wheels slide and the axles roll.
    better = {name: table[name, 4.5][0] < table[names[0], 4.5][0] for name in names[1:]}
    for name, yes in better.items():
        print(f'  {name} tracks better than the planar wheels at 4.5 cm: '
              f'{"yes" if yes else "NO"}')
    better = all(better.values())
    print('\ncovariance, seeds 0-2 (normalised error squared: x-y 2, yaw 1, velocity 2 where '
          'honest):')
    honest = True
    for s, (default, earlier, drift) in consistency().items():
        print(f'  sigma {s:3.1f} cm: default x-y {default[0]:.2f}, yaw {default[1]:.2f}, '
              f'velocity {default[2]:.2f}; '
              f'earlier noise (baseline) x-y {earlier[0]:.2f}, yaw {earlier[1]:.2f}; '
              f'dead reckoning drifts {drift:.1f} cm RMS in 2 s without fixes')
        honest = (honest and 0.8 < default[0] < 3.0 and default[1] < 1.5
                  and 0.5 < default[2] < 3.0 and drift > 0.0)
    print(f'  default covariance honest (x-y 0.8-3, yaw under 1.5, velocity 0.5-3) at every '
          f'sigma: '
          f'{"yes" if honest else "NO"}')
    print("\nfixes, sigma 3.0 cm, seeds 0-4 (the estimate's mean distance from MuJoCo's base):")
    fixes = fix_quality()
    names = [name for name, _ in FIXES]
    base_off, base_rms = fixes[names[0]]
    print(f'  {names[0]} (baseline): estimate off by {base_off:.2f} cm, RMS {base_rms:.2f} %')
    for name in names[1:]:
        off, rms = fixes[name]
        print(f'  {name}: estimate off by {off:.2f} cm ({100 * (off / base_off - 1):+.0f} %), '
              f'RMS {rms:.2f} % ({100 * (rms / base_rms - 1):+.1f} %)')
    offs = [fixes[name][0] for name in names]
    # Better fixes, a closer estimate; none, the farthest.
    ordered = 0.0 < offs[2] < offs[1] < offs[0] < offs[3]
    print(f'  the better the fixes, the closer the estimate (exact < 1 cm < 2 cm < none): '
          f'{"yes" if ordered else "NO"}')
    return 0 if ok and better and honest and ordered else 1


if __name__ == '__main__':
    sys.exit(main())
