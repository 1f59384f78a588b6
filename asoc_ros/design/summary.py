"""
A study's JSON summary: what ran, and the best settings by mean over seeds (no rclpy).

Points that differ only in ``seed`` form a cell; a cell's figures are means over its
seeds.  ``best`` answers the design question per (``num_modules``, ``sigma_cm``): the
``l_split_over_l_offset`` of the lowest mean closed-loop RMS, and the one of the highest
mean isotropy, among the ratios the study ran.  A study that varies more (``friction``,
``fix_noise``, ...) gets that answer, and a Markdown table, per value of the others.
"""

from __future__ import annotations

from collections import defaultdict
import math
from typing import Sequence

from asoc_ros.code_version import code_version
from asoc_ros.design.study import RATIO, Study
from asoc_ros.design.trial import METRIC_COLUMNS, PARAMETER_COLUMNS
import numpy as np

#: What a cell is grouped by: every parameter but the seed.
CELL_COLUMNS = tuple(c for c in PARAMETER_COLUMNS if c != 'seed')
#: What one table (and one ``best`` entry) spans: its rows, columns and sigma.
TABLE_AXES = frozenset({RATIO, 'num_modules', 'sigma_cm'})


def other_axes(table: Sequence[dict]) -> list[str]:
    """Return the cell columns besides ratio, modules and sigma that vary across ``table``."""
    varied = [c for c in CELL_COLUMNS if c not in TABLE_AXES
              and len({cell[c] for cell in table}) > 1]
    # l_split or l_offset follows the ratio; only if both moved is either an axis of its own.
    derived = [c for c in varied if c in ('l_split', 'l_offset')]
    rest = [c for c in varied if c not in derived]
    keys = {(tuple(cell[c] for c in rest), cell['sigma_cm'], cell[RATIO], cell['num_modules'])
            for cell in table}
    return rest + derived if len(keys) < len(table) else rest


def axes_label(columns: Sequence[str], values: Sequence) -> str:
    """Return ``', friction = 0.5, ...'``: the other axes' values of a table or a curve."""
    return ''.join(f', {c} = {v if isinstance(v, bool) else format(v, "g")}'
                   for c, v in zip(columns, values))


def cells(rows: Sequence[dict]) -> list[dict]:
    """Return one row per cell: its parameters, ``seeds`` and the metric means and stds."""
    groups = defaultdict(list)
    for row in rows:
        if row['status'] == 'ok':
            groups[tuple(row[c] for c in CELL_COLUMNS)].append(row)
    out = []
    for key, members in groups.items():
        cell = dict(zip(CELL_COLUMNS, key))
        cell['seeds'] = len(members)
        for metric in METRIC_COLUMNS:
            values = np.array([m[metric] for m in members], dtype=float)
            values = values[np.isfinite(values)]
            cell[metric] = float(values.mean()) if values.size else math.nan
            cell[f'{metric}_std'] = float(values.std()) if values.size else math.nan
        out.append(cell)
    return sorted(out, key=lambda c: tuple(c[k] for k in CELL_COLUMNS))


def best_ratios(table: Sequence[dict]) -> list[dict]:
    """
    Return per (num_modules, sigma_cm) the ratio of least RMS and of most isotropy.

    ``isotropy_best_ratio`` is the fine-grid isotropy optimum for the terrain met, averaged
    over the group's cells.
    """
    others = other_axes(table)
    groups = defaultdict(list)
    for cell in table:
        groups[(tuple(cell[c] for c in others), cell['num_modules'], cell['sigma_cm'])].append(
            cell)
    out = []
    for (values, modules, sigma), members in sorted(groups.items()):
        if len({m[RATIO] for m in members}) < 2:
            continue
        rms = min(members, key=lambda m: m['rms_pct_body'])
        iso = max(members, key=lambda m: m['isotropy'])
        out.append({**dict(zip(others, values)), 'num_modules': modules, 'sigma_cm': sigma,
                    'ratio_min_rms': rms[RATIO], 'min_rms_pct_body': round(rms['rms_pct_body'], 3),
                    'ratio_max_isotropy': iso[RATIO], 'max_isotropy': round(iso['isotropy'], 4),
                    'isotropy_best_ratio': round(float(np.mean(
                        [m['isotropy_best_ratio'] for m in members])), 3),
                    'seeds': min(m['seeds'] for m in members)})
    return out


def summarise(study: Study, rows: Sequence[dict], counts: dict, backend: str,
              elapsed_s: float) -> dict:
    """Return the JSON summary of a finished study."""
    table = cells(rows)
    failed = [r for r in rows if r['status'] != 'ok']
    return {'study': study.name, 'code_version': code_version(), 'backend': backend,
            'elapsed_s': round(elapsed_s, 2), **{k: v for k, v in counts.items()
                                                 if k != 'interrupted'},
            'ok': len(rows) - len(failed), 'failed_points': [
                {'key': r['key'], 'error': r['error']} for r in failed],
            'best': best_ratios(table), 'cells': table}


def markdown(table: Sequence[dict]) -> str:
    """
    Return the cells as Markdown tables, one per sigma (``design --markdown``).

    Rows are ratios, columns the numbers of modules: RMS mean ± std over seeds, then the
    isotropy; the least RMS and the most isotropy of each column in bold.  A study varying
    other axes too has a table per sigma and value of the others (:func:`other_axes`).
    """
    out = []
    others = other_axes(table)
    for values, sigma in sorted({(tuple(c[k] for k in others), c['sigma_cm']) for c in table}):
        here = [c for c in table if c['sigma_cm'] == sigma
                and tuple(c[k] for k in others) == values]
        modules = sorted({c['num_modules'] for c in here})
        ratios = sorted({c[RATIO] for c in here})
        by = {(c[RATIO], c['num_modules']): c for c in here}
        best_rms = {n: min((c for c in here if c['num_modules'] == n),
                           key=lambda c: c['rms_pct_body']) for n in modules}
        best_iso = {n: max((c for c in here if c['num_modules'] == n),
                           key=lambda c: c['isotropy']) for n in modules}
        seeds = min(c['seeds'] for c in here)
        out.append(f'sigma = {sigma:g} cm{axes_label(others, values)} ({seeds} seeds per cell; '
                   'RMS tracking error in % of the body, mean ± std; isotropy)\n')
        out.append('| l_split / l_offset | ' + ' | '.join(
            f'N = {n}: RMS | N = {n}: isotropy' for n in modules) + ' |')
        out.append('|---' * (1 + 2 * len(modules)) + '|')
        for ratio in ratios:
            cells_ = []
            for n in modules:
                c = by.get((ratio, n))
                if c is None:
                    cells_ += ['', '']
                    continue
                rms = f'{c["rms_pct_body"]:.2f} ± {c["rms_pct_body_std"]:.2f}'
                iso = f'{c["isotropy"]:.3f}'
                cells_ += [f'**{rms}**' if c is best_rms[n] else rms,
                           f'**{iso}**' if c is best_iso[n] else iso]
            out.append(f'| {ratio:g} | ' + ' | '.join(cells_) + ' |')
        optimum = ', '.join(f'N = {n}: ' + format(np.mean(
            [c['isotropy_best_ratio'] for c in here if c['num_modules'] == n]), '.2f')
            for n in modules)
        out.append(f'\nIsotropy optimum on the 0.01 grid for the terrain angles met: {optimum}.')
        out.append('')
    return '\n'.join(out)
