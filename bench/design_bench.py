#!/usr/bin/env python3
"""
Benchmark: design-study throughput, 1 and 2 local workers and Ray with 2 CPUs, one run.

The same study (16 points: ratios x sigmas x seeds, on a 1.5 m square, about 0.4 s of one
core each) runs on each backend into a fresh store.  Printed per backend: trials per
second once workers are up and warm (the baseline is 1 local worker), the start-up
(process spawn or Ray runtime, and one warm-up trial per worker), the scaling efficiency
``tps(2) / (2 tps(1))`` and Ray's overhead per trial against the local pool of the same
size.  The stored metrics must be identical across
backends, else the benchmark fails.
Run: ``./run.sh bench design``.
"""
import os
from pathlib import Path
import sys
import tempfile
import time

from asoc_ros.design.backends import make_backend
from asoc_ros.design.store import ResultStore
from asoc_ros.design.study import flag_study, TrialSettings
from asoc_ros.design.trial import METRIC_COLUMNS

os.environ.setdefault('RAY_USAGE_STATS_ENABLED', '0')
STUDY = flag_study('bench', ratios=(1.5, 2.0, 2.5, 3.0), sigmas_cm=(0.0, 3.0), seeds=2,
                   trial=TrialSettings(side_m=1.5))
ROUNDS = 2
#: One trial per worker first, not timed: a worker's first trial imports MuJoCo and the
#: package (about 1.5 s), which is start-up, not throughput.
WARM_UP = flag_study('warm-up', ratios=(2.0,), seeds=2, trial=TrialSettings(side_m=1.5))


def measure(backend_name: str, workers: int, folder: Path) -> dict:
    """Run the study on one backend; return its timings and metric rows."""
    store = ResultStore(folder / f'{backend_name}{workers}.csv')
    payloads = [p.payload() for p in STUDY.points()]
    start = time.perf_counter()
    rows = []
    with make_backend(backend_name, workers) as backend:
        warm = [p.payload() for p in WARM_UP.points()][:workers]
        list(backend.run(warm))
        ready = time.perf_counter()
        for row in backend.run(payloads):
            store.append(row)
            rows.append(row)
        end = time.perf_counter()
    failed = [r for r in rows if r['status'] != 'ok']
    if failed:
        raise SystemExit(f'{backend_name}: {len(failed)} trials failed: {failed[0]["error"]}')
    return {'name': f'{backend_name} x{workers}', 'startup_s': ready - start,
            'tps': len(rows) / (end - ready), 'wall_s': end - start, 'n': len(rows),
            'metrics': {r['key']: tuple(r[m] for m in METRIC_COLUMNS) for r in rows}}


def main() -> int:
    """Run the three backends and print the table."""
    # Interleaved rounds, the best of each backend kept: this VM's speed drifts by 20-30 %
    # over a minute, which one round would read as a scaling effect.
    rounds = []
    for i in range(ROUNDS):
        with tempfile.TemporaryDirectory() as tmp:
            rounds.append([measure(name, workers, Path(tmp))
                           for name, workers in (('local', 1), ('local', 2), ('ray', 2))])
    runs = [max(column, key=lambda r: r['tps']) for column in zip(*rounds)]
    base, pool, ray = runs
    same = all(r['metrics'] == base['metrics'] for column in rounds for r in column)
    print(f'design study: {base["n"]} trials of a 1.5 m square, {os.cpu_count()} cores, '
          f'best of {ROUNDS} interleaved rounds')
    print(f'{"backend":>10} | {"trials/s":>8} | {"vs 1 local":>10} | {"start-up s":>10} | '
          f'{"wall s":>7}')
    for r in runs:
        print(f'{r["name"]:>10} | {r["tps"]:>8.2f} | {r["tps"] / base["tps"]:>9.2f}x | '
              f'{r["startup_s"]:>10.2f} | {r["wall_s"]:>7.2f}')
    print(f'scaling efficiency, 2 local workers: {pool["tps"] / (2 * base["tps"]):.0%} '
          '(1 local worker = 100 %)')
    overhead = 1.0 / ray['tps'] - 1.0 / pool['tps']
    print(f'Ray overhead per trial vs the local pool of 2: {1000 * overhead:+.0f} ms '
          f'({1.0 / pool["tps"] * 1000:.0f} ms per trial locally); start-up '
          f'{ray["startup_s"]:.1f} s vs {pool["startup_s"]:.1f} s')
    print(f'identical metrics on every backend: {"yes" if same else "NO"}')
    return 0 if same else 1


if __name__ == '__main__':
    sys.exit(main())
