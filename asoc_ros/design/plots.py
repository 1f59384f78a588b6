"""
A study's plots (matplotlib, Agg; no rclpy).

- ``ratio.png``: closed-loop RMS against ``l_split / l_offset`` per (N, sigma), beside the
  isotropy against the ratio for the same terrain;
- ``modules.png``: RMS against the number of modules, one line per ratio, per sigma;
- a study varying other axes too has a curve per value of them (summary's ``other_axes``);
- ``pareto.png``: RMS against peak (and RMS) wheel torque of every cell, per sigma, with
  the Pareto front of each panel.

Each point of a curve is a cell's mean over seeds, the bar its standard deviation.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from asoc_ros.design.study import RATIO
from asoc_ros.design.summary import axes_label, cells, other_axes
import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _series(table, x, group):
    out = {}
    for cell in table:
        out.setdefault(tuple(cell[g] for g in group), []).append(cell)
    return {k: sorted(v, key=lambda c: c[x]) for k, v in sorted(out.items())}


def pareto_front(points: np.ndarray) -> np.ndarray:
    """Return the indices of the non-dominated rows of (cost_a, cost_b), by cost_a."""
    order = np.lexsort((points[:, 1], points[:, 0]))
    front, best = [], np.inf
    for i in order:
        if points[i, 1] < best:
            front.append(i)
            best = points[i, 1]
    return np.array(front, dtype=int)


def write_plots(rows: Sequence[dict], folder: Path) -> list[Path]:
    """Write the plots that the study's axes allow; return their paths."""
    plt = _pyplot()
    table = cells(rows)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    others = other_axes(table)
    if len({c[RATIO] for c in table}) > 1:
        fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.5))
        for (n, sigma, *values), series in _series(table, RATIO,
                                                   ('num_modules', 'sigma_cm', *others)).items():
            x = [c[RATIO] for c in series]
            label = f'N={n}, sigma {sigma:g} cm{axes_label(others, values)}'
            left.errorbar(x, [c['rms_pct_body'] for c in series],
                          [c['rms_pct_body_std'] for c in series], marker='o', capsize=3,
                          label=label)
            right.plot(x, [c['isotropy'] for c in series], marker='o', label=label)
        left.set_ylabel('closed-loop RMS tracking error (% body)')
        _log_if_wide(left, [c['rms_pct_body'] for c in table])
        right.set_ylabel('robot isotropy (mean over alpha, this terrain)')
        for ax in (left, right):
            ax.set_xlabel('l_split / l_offset'), ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle('Square path: tracking error and isotropy against the split/offset ratio')
        written.append(_save(plt, fig, folder / 'ratio.png'))
    if len({c['num_modules'] for c in table}) > 1:
        sigmas = sorted({c['sigma_cm'] for c in table})
        fig, axes = plt.subplots(1, len(sigmas), figsize=(5 * len(sigmas), 4.2), squeeze=False)
        for ax, sigma in zip(axes[0], sigmas):
            here = [c for c in table if c['sigma_cm'] == sigma]
            for (ratio, *values), series in _series(here, 'num_modules',
                                                    (RATIO, *others)).items():
                ax.errorbar([c['num_modules'] for c in series],
                            [c['rms_pct_body'] for c in series],
                            [c['rms_pct_body_std'] for c in series], marker='o', capsize=3,
                            label=f'ratio {ratio:g}{axes_label(others, values)}')
            ax.set_title(f'sigma {sigma:g} cm', fontsize=10), ax.grid(alpha=0.3)
            ax.set_xlabel('number of modules N'), ax.legend(fontsize=7)
            ax.set_xticks(sorted({c['num_modules'] for c in here}))
        axes[0][0].set_ylabel('RMS tracking error (% body)')
        for ax, sigma in zip(axes[0], sigmas):
            _log_if_wide(ax, [c['rms_pct_body'] for c in table if c['sigma_cm'] == sigma])
        written.append(_save(plt, fig, folder / 'modules.png'))
    if len(table) > 1:
        written.append(_pareto(plt, table, folder / 'pareto.png'))
    return written


def _log_if_wide(ax, values: Sequence[float]) -> None:
    # One design that fails (a ratio of 1 can drive off at 250 % of the body) would
    # flatten every other curve onto the axis; on a log scale they stay apart.
    positive = [v for v in values if v > 0.0]
    if positive and max(positive) > 10.0 * min(positive):
        ax.set_yscale('log')


def _pareto(plt, table, path: Path) -> Path:
    # One column per sigma (terrain is not a design choice, so fronts are per terrain);
    # the peak torque (top) is often the drive's limit on rough terrain, so the RMS
    # torque (bottom) is drawn too.
    sigmas = sorted({c['sigma_cm'] for c in table})
    fig, axes = plt.subplots(2, len(sigmas), figsize=(5 * len(sigmas), 7.5), squeeze=False,
                             layout='constrained')
    for column, sigma in enumerate(sigmas):
        here = [c for c in table if c['sigma_cm'] == sigma]
        for row, torque in enumerate(('peak_wheel_torque', 'rms_wheel_torque')):
            ax = axes[row][column]
            costs = np.array([[c['rms_pct_body'], c[torque]] for c in here])
            front = pareto_front(costs)
            scatter = ax.scatter(costs[:, 1], costs[:, 0], c=[c[RATIO] for c in here],
                                 s=[12 * c['num_modules'] for c in here], cmap='viridis')
            ax.plot(costs[front, 1], costs[front, 0], 'k--', lw=1, label='Pareto front')
            ax.set_xlabel(f'{torque.replace("_", " ")} (N m)'), ax.grid(alpha=0.3)
            ax.set_title(f'sigma {sigma:g} cm', fontsize=10), ax.legend(fontsize=8)
            if column == 0:
                ax.set_ylabel('RMS tracking error (% body)')
    fig.colorbar(scatter, ax=axes, label='l_split / l_offset (marker size: N)')
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
