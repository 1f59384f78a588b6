#!/usr/bin/env python3
"""
Benchmark: what the odometry's IMU velocity costs and buys.

1. Cost: ``OdometryEstimator.predict`` for one joint state (4 modules, terrain angles, the
   IMU's rates, force and attitude), mean and p99 microseconds per call, for the wheels'
   velocity (the default, the baseline) and the Kalman IMU velocity
   (``use_accelerometer``, ``asoc_ros/inertial.py``), in the same run.
2. Accuracy: the planned follower's headless square (``closed_loop.run_trial``) on
   sigma = 0 and 4.5 cm, seeds 0-2, with the sim's accelerometer biased by 0.05 m/s^2:
   the RMS tracking error and the estimate's mean distance from MuJoCo's base, wheels
   against Kalman.  (The ablation has all sigmas with 5 seeds: doc/paper.md.)
Run: ``./run.sh bench odometry``.
"""
import sys

from _timing import call_times
from asoc_ros.ablation import KALMAN
from asoc_ros.closed_loop import run_many, TrialConfig
from asoc_ros.odometry import OdometryConfig, OdometryEstimator
from asoc_ros.robot_description import load_robot_description
import numpy as np

ROBOT = load_robot_description()
VARIANTS = (('wheels (default)', ()), ('Kalman IMU velocity', KALMAN))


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

    def call():
        estimator.predict(speeds, alpha, 0.01, beta, gamma, rates, specific_force=force,
                          attitude=attitude)
    return call_times(call, calls)


def accuracy(seeds: int = 3, sigmas=(0.0, 4.5)):
    configs = [TrialConfig(sigma_cm=s, seed=k, planner_acceleration=5.0, odometry=odometry,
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


def main() -> int:
    print('odometry predict, one joint state (4 modules, IMU), microseconds per call:')
    costs = {name: predict_times(odometry) for name, odometry in VARIANTS}
    base = costs[VARIANTS[0][0]][0]
    for name, (mean, p99) in costs.items():
        print(f'  {name:>22}: mean {mean:6.1f}  p99 {p99:6.1f}  ({mean / base:.2f}x)')
    print('\nheadless square, planned follower, accelerometer bias 0.05 m/s^2, seeds 0-2:')
    table = accuracy()
    ok = True
    for s in (0.0, 4.5):
        (w_rms, w_off), (k_rms, k_off) = (table[name, s] for name, _ in VARIANTS)
        print(f"  sigma {s:3.1f} cm: RMS {k_rms:5.2f} % against the wheels' {w_rms:5.2f} % "
              f'({100 * (k_rms / w_rms - 1):+.1f} %); estimate off by {k_off:.1f} cm '
              f'against {w_off:.1f} cm')
        ok = ok and k_rms > 0.0 and w_rms > 0.0
    # What the filter is for: rough terrain, where the wheels slide.
    better = table[VARIANTS[1][0], 4.5][0] < table[VARIANTS[0][0], 4.5][0]
    print(f'  the Kalman IMU velocity tracks better at 4.5 cm: {"yes" if better else "NO"}')
    return 0 if ok and better else 1


if __name__ == '__main__':
    sys.exit(main())
