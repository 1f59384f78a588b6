"""
Table IV explained: what terrain knowledge buys, per model variant, from a study's store.

``python -m asoc_ros.design.knowledge STORE.csv`` prints, for every combination of the
study's other settings (suspension travel, odometry yaw source, position fixes and their
noise, sigma),
the RMS tracking error with and without terrain knowledge and the reduction knowledge
gives, ``1 - RMS(with) / RMS(without)``: of the means over the seeds (as the paper's
table gives it), and as the mean and std over the seeds of the per-seed (paired)
reductions.  The paper's Table IV (sigma 4.5 cm): -60.7 % with 0.5 Hz
fixes, -75.3 % without.  ``config/studies/table_four_variants.yaml`` is the study.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
import math
from pathlib import Path
import sys
from typing import Optional, Sequence

from asoc_ros.design.store import ResultStore
from asoc_ros.sim.noise import FixConfig
import numpy as np

#: The paper's Table IV reductions from terrain knowledge (fixes on, off), %.
PAPER = {True: 1.0 - 6.96 / 17.71, False: 1.0 - 21.28 / 86.31}
#: What a row of the table is, besides the terrain knowledge and the seed.
ROW = ('suspension_travel', 'imu_yaw', 'absolute_position', 'fix_noise', 'sigma_cm')


def reductions(rows: Sequence[dict]) -> list[dict]:
    """
    Return one entry per ROW combination: RMS with and without knowledge, the reduction.

    Only successful rows count; a seed enters the reduction when both its runs exist.
    """
    pairs: dict = defaultdict(dict)
    for row in rows:
        if row.get('status') != 'ok' or not math.isfinite(row['rms_pct_body']):
            continue
        pairs[tuple(row[c] for c in ROW)][(row['seed'], bool(row['terrain']))] = \
            row['rms_pct_body']
    table = []
    for key in sorted(pairs, key=lambda k: (-k[0], k[1], not k[2], -k[3], k[4])):
        runs = pairs[key]
        seeds = sorted({s for s, _ in runs if (s, True) in runs and (s, False) in runs})
        if not seeds:
            continue
        with_k = np.array([runs[(s, True)] for s in seeds])
        without = np.array([runs[(s, False)] for s in seeds])
        cut = 1.0 - with_k / without
        table.append({**dict(zip(ROW, key)), 'seeds': len(seeds),
                      'rms_with': float(with_k.mean()), 'rms_without': float(without.mean()),
                      'reduction': float(cut.mean()), 'reduction_std': float(cut.std())})
    return table


def markdown(table: Sequence[dict]) -> str:
    """Return the reductions as a markdown table, the paper's beside the sigma 4.5 rows."""
    lines = ['| modules | odometry yaw | fixes | σ (cm) | RMS with terrain | RMS without | '
             'cut of the means | cut per seed | paper (σ 4.5) |',
             '|---|---|---|---|---|---|---|---|---|']
    for r in table:
        paper = (f'{PAPER[bool(r["absolute_position"])] * 100:.1f} %'
                 if r['sigma_cm'] == 4.5 else '')
        lines.append(
            f'| {"rigid" if r["suspension_travel"] == 0 else "suspension"} | '
            f'{"IMU" if r["imu_yaw"] else "wheels"} | '
            f'{_fixes(r)} | {r["sigma_cm"]:g} | '
            f'{r["rms_with"]:.2f} % | {r["rms_without"]:.2f} % | '
            f'{(1.0 - r["rms_with"] / r["rms_without"]) * 100:.1f} % | '
            f'{r["reduction"] * 100:.1f} ± {r["reduction_std"] * 100:.1f} % | {paper} |')
    return '\n'.join(lines)


def _fixes(row: dict) -> str:
    if not row['absolute_position']:
        return 'none'
    noise = row['fix_noise']
    if noise == FixConfig.position_noise:
        return '0.5 Hz'
    return '0.5 Hz, exact' if noise == 0 else f'0.5 Hz, {noise:g} m'


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the knowledge table of a study store."""
    parser = argparse.ArgumentParser(prog='python -m asoc_ros.design.knowledge',
                                     description=__doc__.split('\n')[1])
    parser.add_argument('store', type=Path, help="the study's results CSV")
    args = parser.parse_args(argv)
    table = reductions(ResultStore(args.store).rows)
    if not table:
        print(f'{args.store}: no pair of runs with and without terrain knowledge',
              file=sys.stderr)
        return 1
    print(markdown(table))
    return 0


if __name__ == '__main__':
    sys.exit(main())
