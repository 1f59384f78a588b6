#!/usr/bin/env python3
"""
Benchmark: the graph in lockstep beside the headless trial and the real-time graph.

For each configuration (terrain sigma, seed) in one run:

* ``bringup --lockstep`` three times: RMS of each (the same to the last digit when the
  run is deterministic), wall time and real-time factor;
* the headless trial of the same configuration (``experiments``' run_trial, the same
  seeds): RMS, the lockstep's relative difference to it, and whether the two are the
  same float to the last bit (``bits``);
* ``bringup --lockstep --executor rclpy`` three times, each run alternated with one of
  the lean runs above (this VM's speed drifts within minutes): the same graph on rclpy's
  own SingleThreadedExecutor instead of bringup's lean one, the executor's baseline: the
  same RMS to the last bit, and its real-time factor beside the lean one's;
* ``bringup --lockstep --typed-messages`` three times, alternated the same way: every
  message taken and published as rclpy builds it instead of read from its bytes and
  written as bytes (asoc_ros/nodes/views.py), their baseline: the same RMS to the last
  bit;
* ``bringup`` in real time once (the baseline: the graph as it runs today);
* sigma 3 cm, seed 0, with the main job's sensors (the paper's: exact fixes, the Kalman
  IMU velocity) and with the sim's own 2 cm fixes and the wheels alone
  (``--no-accelerometer --fix-noise 0.02``): headless, lockstep, and real time in both
  orders twice, where the odometry must pair each joint state with the IMU sample of its
  stamp (the sim publishes ``/joint_states`` first at real time; paired with the previous
  step's sample the Kalman IMU velocity tracked 14.6 % against 3.3 % headless,
  2026-12-24).

Every headless trial is the one bringup's options name
(:func:`asoc_ros.nodes.bringup_options.trial_config`).

Targets (issue 11, item 5): lockstep identical in 3 runs, within 1 % relative of the
headless RMS, faster than real time.  Run: ``./run.sh bench lockstep``.
"""
import json
import os
import subprocess
import sys
import tempfile
import time

from asoc_ros.closed_loop import run_trial
from asoc_ros.nodes.bringup_options import parse_args, trial_config

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

CONFIGS = [(0.0, 0), (3.0, 0), (4.5, 1)]
RUNS = 3


def headless(sigma_cm: float, seed: int, *flags: str) -> float:
    """Return the RMS % of the headless trial that ``bringup`` with ``flags`` is."""
    args, _ = parse_args(['--sigma-cm', str(sigma_cm), '--seed', str(seed), *flags])
    return run_trial(trial_config(args)).metrics.rms_pct_body


def bringup(sigma_cm: float, seed: int, *extra: str) -> tuple[float, float, float]:
    """Return (RMS %, wall s, real-time factor) of one bringup run."""
    with tempfile.TemporaryDirectory() as out:
        start = time.monotonic()
        result = subprocess.run(
            [sys.executable, '-m', 'asoc_ros.executables', 'bringup', '--sigma-cm',
             str(sigma_cm), '--seed', str(seed), '--out-dir', out, *extra],
            capture_output=True, text=True, timeout=600)
        wall = time.monotonic() - start
    if result.returncode != 0:
        raise RuntimeError(f'bringup {extra} failed:\n{result.stdout}\n{result.stderr}')
    lines = result.stdout.strip().splitlines()
    rtf = next(float(line.split('(')[1].split('x')[0]) for line in lines
               if 'x real time' in line)
    return json.loads(lines[-1])['rms_pct_body'], wall, rtf


def main() -> int:
    print(f'lockstep vs headless vs real time ({RUNS} lockstep runs per row; RMS % body)')
    print(f'{"sigma":>6} {"seed":>4} | {"lockstep RMS (each run)":>28} {"same":>5} '
          f'{"rtf":>5} | {"headless":>8} {"diff":>7} {"bits":>5} | {"lean rtf":>14} '
          f'{"rclpy exec rtf":>14} {"typed msgs rtf":>14} {"same":>5} | {"real time":>9} '
          f'{"diff":>7}')
    ok = True
    for sigma, seed in CONFIGS:
        runs, plain, typed = [], [], []
        for _ in range(RUNS):
            runs.append(bringup(sigma, seed, '--lockstep'))
            plain.append(bringup(sigma, seed, '--lockstep', '--executor', 'rclpy'))
            typed.append(bringup(sigma, seed, '--lockstep', '--typed-messages'))
        rms = [r[0] for r in runs]
        same = len(set(rms)) == 1
        trial = headless(sigma, seed)
        live, _, _ = bringup(sigma, seed, '--rtf', '1.0')
        diff = (rms[0] - trial) / trial * 100.0
        live_diff = (live - trial) / trial * 100.0
        rtf = min(r[2] for r in runs)
        plain_same = all(p[0] == rms[0] for p in plain + typed)
        print(f'{sigma:6.1f} {seed:4d} | {" ".join(f"{v:8.4f}" for v in rms):>28} '
              f'{"yes" if same else "NO":>5} {rtf:5.2f} | {trial:8.4f} {diff:+6.2f}% '
              f'{"same" if rms[0] == trial else "diff":>5} | '
              f'{"/".join(f"{r[2]:.2f}" for r in runs):>14} '
              f'{"/".join(f"{p[2]:.2f}" for p in plain):>14} '
              f'{"/".join(f"{p[2]:.2f}" for p in typed):>14} '
              f'{"yes" if plain_same else "NO":>5} | {live:9.4f} {live_diff:+6.2f}%')
        ok &= same and abs(diff) <= 1.0 and rtf > 1.0 and plain_same
    print('targets (identical, |diff| <= 1 %, rtf > 1, the same on either executor and '
          'with typed messages):',
          'met' if ok else 'NOT met')
    print()
    close = [sensors("the main job's sensors (exact fixes, the Kalman IMU velocity)", ()),
             sensors('2 cm fixes, the wheels alone',
                     ('--no-accelerometer', '--fix-noise', '0.02'))]
    return 0 if all(close) and ok else 1


def sensors(label: str, flags: tuple) -> bool:
    """Run ``flags`` at real time in both orders beside their headless trial; True if close."""
    sigma, seed = 3.0, 0
    trial = headless(sigma, seed, *flags)
    lockstep = bringup(sigma, seed, '--lockstep', *flags)[0]
    print(f'{label}, sigma {sigma} cm, seed {seed}: headless {trial:.4f} % (the baseline), '
          f'lockstep {lockstep:.4f} % ({"same" if lockstep == trial else "diff"})')
    diffs = {}
    for order in ('chain', 'sensor'):
        live = [bringup(sigma, seed, '--rtf', '1.0', '--order', order, *flags)[0]
                for _ in range(2)]
        diffs[order] = [(r - trial) / trial * 100.0 for r in live]
        print(f'  real time, --order {order}: ' + ', '.join(
            f'{r:.4f} % ({d:+.1f} %)' for r, d in zip(live, diffs[order])))
    # Issue 11's "within 15 % of headless", for the chain: the sensor order answers with
    # the last command, a step's latency, so it is printed, not held to it.
    close = max(diffs['chain']) <= 15.0
    print(f'  real time (chain) within 15 % of headless: {"yes" if close else "NO"}')
    return close and lockstep == trial


if __name__ == '__main__':
    sys.exit(main())
