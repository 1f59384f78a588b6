#!/usr/bin/env python3
"""
Benchmark: what /tf costs the main job, with and without it in the same run.

Runs ``bringup`` (the square on sigma = 3 cm terrain, real time) twice, each in its own
process: with the state publisher and the odometry's transforms (the default) and with
``--no-tf`` as the baseline, and prints each run's CPU time (user + system of the
process) beside the other, with its /tf message rate.
Run: ``./run.sh bench tf``.
"""
import json
import os
import resource
import subprocess
import sys
import tempfile
import time


def run(extra, out_dir):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    result = subprocess.run([sys.executable, '-m', 'asoc_ros.nodes.bringup', '--sigma-cm', '3',
                             '--seed', '1', '--out-dir', out_dir, *extra],
                            capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise RuntimeError(result.stdout[-2000:] + result.stderr[-2000:])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    return cpu, wall, summary['rms_pct_body']


def main() -> int:
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    with tempfile.TemporaryDirectory() as tmp:
        base_cpu, base_wall, base_rms = run(['--no-tf'], os.path.join(tmp, 'a'))
        tf_cpu, tf_wall, tf_rms = run([], os.path.join(tmp, 'b'))
    print(f'main job without /tf (baseline): {base_cpu:6.2f} s CPU in {base_wall:5.1f} s '
          f'({100 * base_cpu / base_wall:5.1f} % of a core), RMS {base_rms:.2f} %')
    print(f'main job with /tf:               {tf_cpu:6.2f} s CPU in {tf_wall:5.1f} s '
          f'({100 * tf_cpu / tf_wall:5.1f} % of a core), RMS {tf_rms:.2f} %')
    print(f'/tf costs {tf_cpu - base_cpu:+.2f} s CPU ({100 * (tf_cpu / base_cpu - 1):+.1f} %) '
          'for the state publisher (20 Hz), the odometry transforms and the sim '
          'ground truth (100 Hz each)')
    return 0 if base_cpu > 0 and tf_cpu > 0 else 1


if __name__ == '__main__':
    sys.exit(main())
