#!/usr/bin/env python3
"""
Benchmark: the real-time graph idle and beside a CPU-bound process (issue 11, item 6).

``bringup --rtf 1`` on the same configuration, once on an idle machine and once with
another process spinning on a core, beside the headless trial of the configuration and
``bringup --lockstep`` (the graph's own result, independent of scheduling), all in one
run.  Per row: RMS and its difference from the headless trial, the share of the sim's
joint states a wheel command answered before the next one (the sim's counts, as bringup
reports them), and the share of the path follower's control ticks that got scored.
Target: >= 99 % of joint states answered in time at 100 Hz under load and the RMS within
15 % of headless.  Run: ``./run.sh bench realtime``.
"""
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time

from asoc_ros.experiments import run_trial, TAIL_S, TrialConfig
from asoc_ros.path import square
from asoc_ros.planning import PlannerConfig

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

SIGMA_CM, SEED = 3.0, 0
RUNS = 3


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def bringup(*extra: str) -> dict:
    """Return the follower's report of one bringup run, with its summary and wall time."""
    with tempfile.TemporaryDirectory() as out:
        start = time.monotonic()
        result = subprocess.run(
            [sys.executable, '-m', 'asoc_ros.executables', 'bringup', '--sigma-cm',
             str(SIGMA_CM), '--seed', str(SEED), '--out-dir', out, '--no-tf', *extra],
            capture_output=True, text=True, timeout=600)
        if result.returncode != 0:
            raise RuntimeError(f'bringup {extra} failed:\n{result.stdout}\n{result.stderr}')
        report = json.load(open(os.path.join(out, 'report.json')))
    report['wall_s'] = time.monotonic() - start
    report['summary'] = json.loads(result.stdout.strip().splitlines()[-1])
    return report


def main() -> int:
    planned = PlannerConfig().acceleration
    headless = run_trial(TrialConfig(sigma_cm=SIGMA_CM, seed=SEED,
                                     planner_acceleration=planned)).metrics.rms_pct_body
    ticks = int(round((square().duration + TAIL_S) / 0.01)) + 1  # 100 Hz, both ends
    rows = [('lockstep', [bringup('--lockstep')])]
    rows.append(('real time, idle', [bringup('--rtf', '1.0') for _ in range(RUNS)]))
    stop = multiprocessing.Event()
    hog = multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
    hog.start()
    try:
        rows.append(('real time, one CPU-bound process beside',
                     [bringup('--rtf', '1.0') for _ in range(RUNS)]))
    finally:
        stop.set()
        hog.join(timeout=5)
    print(f'sigma {SIGMA_CM} cm seed {SEED}; headless trial RMS {headless:.3f} % (baseline); '
          f'{RUNS} real-time runs per row')
    print(f'{"graph":<42} {"RMS % (each run)":>24} {"mean vs headless":>17} '
          f'{"answered in time":>22} {"follower ticks":>15}')
    for name, reports in rows:
        rms = [r['ground_truth']['rms_pct_body'] for r in reports]
        scored = [len(r['trace']['t']) / ticks * 100 for r in reports]
        answered = [r['summary']['answered_pct'] for r in reports]
        mean = sum(rms) / len(rms)
        print(f'{name:<42} {" ".join(f"{v:7.3f}" for v in rms):>24} '
              f'{(mean - headless) / headless * 100:+16.1f}% '
              f'{min(answered):13.1f}-{max(answered):.1f}% '
              f'{min(scored):8.1f}-{max(scored):.1f}%')
    return 0


if __name__ == '__main__':
    sys.exit(main())
