"""What the benchmarks share: timing a call (not a benchmark itself; run.sh skips ``_*``)."""
import time

import numpy as np


def call_times(fn, calls: int, warmup: int = 500):
    """Return the mean and p99 microseconds of ``fn()`` over ``calls`` calls after a warm-up."""
    for _ in range(warmup):
        fn()
    samples = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        samples[i] = time.perf_counter_ns() - t0
    return samples.mean() / 1e3, np.percentile(samples, 99) / 1e3
