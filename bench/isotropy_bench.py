#!/usr/bin/env python3
"""
Benchmark: the Fig. 6 isotropy grid with the closed-form metric.

100 ratios x 100 terrain angles, 1000 alpha samples per cell, beside a batched-SVD
baseline measured in the same run.

Target (issue 2): the whole grid in under 5 s on the 2-core CI machine.
Run: ``./run.sh bench isotropy`` or ``python bench/isotropy_bench.py``.
"""
import sys
import time

from asoc_ros.isotropy import isotropy_grid, robot_jacobian, TERRAIN_MODELS
import numpy as np

RATIOS = np.linspace(1.5, 3.5, 100)
THETAS = np.linspace(0.0, 45.0, 100)
SAMPLES = 1000
TARGET_S = 5.0


def baseline_per_cell(model: str, cells: int = 5) -> float:
    """Seconds per cell with explicit 8x3 Jacobians (vectorised) and batched np.linalg.svd."""
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(cells):
        alpha = rng.uniform(0, 2 * np.pi, (SAMPLES, 4))
        unit = rng.random((SAMPLES, 4, 3))
        beta, gamma = TERRAIN_MODELS[model].sample(unit, np.radians(30.0))
        jac = robot_jacobian(2.2, alpha, beta, gamma)
        sv = np.linalg.svd(jac, compute_uv=False)
        (sv[:, -1] / sv[:, 0]).mean()
    return (time.perf_counter() - start) / cells


def main() -> int:
    cells = len(RATIOS) * len(THETAS)
    print(f'Fig. 6 grid: {len(RATIOS)} ratios x {len(THETAS)} terrain angles x '
          f'{SAMPLES} alpha samples = {cells * SAMPLES:.2e} robot Jacobians')
    ok = True
    for model in TERRAIN_MODELS:
        isotropy_grid(RATIOS[:2], THETAS[:2], model, samples=10)  # warm-up
        start = time.perf_counter()
        grid = isotropy_grid(RATIOS, THETAS, model, samples=SAMPLES)
        elapsed = time.perf_counter() - start
        per_cell = elapsed / cells
        base = baseline_per_cell(model)
        ok &= elapsed < TARGET_S
        print(f'  {model:>15}: {elapsed:6.2f} s  ({per_cell * 1e6:7.1f} us/cell, '
              f'{elapsed / (cells * SAMPLES) * 1e9:5.1f} ns/sample)  '
              f'baseline Jacobian+svd {base * 1e3:5.1f} ms/cell  '
              f'speed-up x{base / per_cell:7.0f}  '
              f'target < {TARGET_S:.0f} s: {"ok" if elapsed < TARGET_S else "MISSED"}  '
              f'(max {grid.max():.3f})')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
