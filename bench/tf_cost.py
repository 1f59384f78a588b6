#!/usr/bin/env python3
"""
Benchmark: what /tf costs the main job, with and without it in the same run.

Runs ``bringup`` (the square on sigma = 3 cm terrain, real time) in its own process, with
the state publisher and the transforms (the default) and with ``--no-tf`` as the baseline,
alternated twice each, and prints the CPU time (user + system of the process) of each.
Run: ``./run.sh bench tf``.
"""
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

REPEATS = 2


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
    runs = {'without /tf (baseline)': [], 'with /tf': []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(REPEATS):  # alternated, so a slow spell of the VM hits both
            runs['without /tf (baseline)'].append(run(['--no-tf'], os.path.join(tmp, f'a{k}')))
            runs['with /tf'].append(run([], os.path.join(tmp, f'b{k}')))
    cpu = {}
    for label, results in runs.items():
        cpus = [r[0] for r in results]
        cpu[label] = sum(cpus) / len(cpus)
        shares = ', '.join(f'{100 * c / w:.0f} %' for c, w, _ in results)
        rms = ', '.join(f'{r[2]:.2f}' for r in results)
        print(f'main job {label:23}: {cpu[label]:6.2f} s CPU mean of {len(cpus)} '
              f'({", ".join(f"{c:.2f}" for c in cpus)}; of a core: {shares}); RMS {rms} %')
    base, tf = cpu['without /tf (baseline)'], cpu['with /tf']
    print(f'/tf costs {tf - base:+.2f} s CPU ({100 * (tf / base - 1):+.1f} %) for the state '
          'publisher (20 Hz), the odometry transforms and the sim ground truth (100 Hz each)')
    return 0 if base > 0 and tf > 0 else 1


if __name__ == '__main__':
    sys.exit(main())
