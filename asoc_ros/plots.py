"""
Top views of desired vs actual paths (like the paper's Figs. 10 and 11).

For bringup and the headless experiments alike (matplotlib, Agg; no rclpy).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np


def plot_paths(desired: np.ndarray, curves: Sequence[tuple[np.ndarray, str, str]],
               path: Path, title: str) -> Path:
    """
    Write a PNG: the desired path dashed, then each ``(xy, label, style)`` curve.

    :param desired: (T, 2) desired positions.
    :param curves: Actual or estimated paths, (T, 2) each, with a legend label and a
        matplotlib line style ('-' solid, ':' dotted).
    :param path: The PNG to write (its folder is created).
    :param title: Plot title.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(*np.asarray(desired).T, 'k--', lw=1.5, label='desired')
    for xy, label, style in curves:
        ax.plot(*np.asarray(xy).T, style, lw=1.0 if style == ':' else 1.3, label=label)
    ax.set_aspect('equal'), ax.grid(alpha=0.3), ax.legend(loc='center', fontsize=8)
    ax.set_xlabel('x (m)'), ax.set_ylabel('y (m)'), ax.set_title(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
