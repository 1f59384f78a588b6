"""
The isotropy study's figures and its executable (paper §IV: Figs. 3, 4, 6 and Table II).

The metric and Table II are :mod:`asoc_ros.isotropy`; this draws and prints them.
Executable ``isotropy``: ``isotropy --json --model axle_roll``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import time
from typing import Optional, Sequence

from asoc_ros.isotropy import (
    DEFAULT_MODEL, DEFAULT_SAMPLES, DEFAULT_SEED, isotropy_grid, PAPER_TABLE_II, table_two,
    TERRAIN_MODELS
)
import numpy as np


def write_figures(out_dir: Path, model: str, samples: int, seed: int,
                  num_modules: int = 4) -> list[Path]:
    """Write Fig. 3, 4 and 6 analogues as PNG files and returns their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    # Fig. 3: average isotropy over l_split x l_offset, both normalised by body length.
    fig3_n = 40
    split = np.linspace(0.02, 0.5, fig3_n)
    offset = np.linspace(0.02, 0.5, fig3_n)
    ratio_grid = split[None, :] / offset[:, None]
    unique, inverse = np.unique(np.round(ratio_grid, 6), return_inverse=True)
    flat = isotropy_grid(unique, [0.0], model, samples, seed, num_modules)[0]
    iso = flat[inverse].reshape(ratio_grid.shape)
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(split, offset, iso, levels=np.linspace(0, 1, 21), cmap='viridis')
    ax.plot(split, split / 2, 'w--', lw=1, label='l_split / l_offset = 2')
    ax.set_xlim(split[0], split[-1]), ax.set_ylim(offset[0], offset[-1])
    ax.set_xlabel('l_split / body length'), ax.set_ylabel('l_offset / body length')
    ax.set_title(f'Average isotropy, {num_modules} ASOCs, flat terrain (Fig. 3)')
    fig.colorbar(cs, ax=ax, label='average isotropy'), ax.legend(loc='upper left')
    paths.append(out_dir / 'fig3_isotropy_split_offset.png')
    fig.savefig(paths[-1], dpi=110), plt.close(fig)

    # Fig. 4: the same cells against the ratio alone: one curve.
    fig, ax = plt.subplots(figsize=(6, 4))
    mask = (ratio_grid > 0.2) & (ratio_grid < 8)
    ax.scatter(ratio_grid[mask], iso[mask], s=4, c=split[None, :].repeat(fig3_n, 0)[mask],
               cmap='plasma', label='every (l_split, l_offset) cell')
    curve = np.geomspace(0.2, 8, 300)
    ax.plot(curve, isotropy_grid(curve, [0.0], model, samples, seed, num_modules)[0], 'k-',
            lw=1, label='robot level, by ratio')
    ax.plot(curve, np.minimum(2 / curve, curve / 2), 'g:', label='module level min(2/rho, rho/2)')
    ax.set_xscale('log'), ax.minorticks_off()
    ax.set_xticks([0.25, 0.5, 1, 2, 4, 8], ['0.25', '0.5', '1', '2', '4', '8'])
    ax.set_xlabel('l_split / l_offset'), ax.set_ylabel('average isotropy')
    ax.set_title('Isotropy depends on the ratio only (Fig. 4)'), ax.legend(fontsize=8)
    paths.append(out_dir / 'fig4_isotropy_vs_ratio.png')
    fig.savefig(paths[-1], dpi=110), plt.close(fig)

    # Fig. 6: contour over ratio x terrain angle, with the optimum ratio traced.
    ratios = np.linspace(1.5, 3.5, 81)
    thetas = np.linspace(0, 45, 46)
    grid = isotropy_grid(ratios, thetas, model, samples, seed, num_modules)
    fig, ax = plt.subplots(figsize=(6, 5))
    cs = ax.contourf(ratios, thetas, grid, levels=20, cmap='viridis')
    ax.plot(ratios[grid.argmax(1)], thetas, 'r.-', ms=3, label='optimum ratio')
    ax.set_xlabel('l_split / l_offset'), ax.set_ylabel('maximum terrain angle (deg)')
    ax.set_title(f'Average isotropy on rough terrain (Fig. 6), model {model}', fontsize=9)
    fig.colorbar(cs, ax=ax, label='average isotropy'), ax.legend()
    paths.append(out_dir / f'fig6_isotropy_terrain_{model}.png')
    fig.savefig(paths[-1], dpi=110), plt.close(fig)
    return paths


# --------------------------------------------------------------------------- CLI


def _format_table(rows_by_model: dict[str, list[dict]]) -> str:
    lines = ['Table II: maximum average isotropy (optimum l_split/l_offset), robot level',
             f'{"terrain":>10} | {"paper":>14} | ' + ' | '.join(f'{m:>16}' for m in rows_by_model)]
    lines.append('-' * len(lines[1]))
    for i, (theta, iso, ratio) in enumerate(PAPER_TABLE_II):
        label = 'flat' if theta == 0 else f'0-{theta:.0f} deg'
        cells = [f'{rows[i]["max_isotropy"]:.3f} ({rows[i]["optimum_ratio"]:.2f})'
                 for rows in rows_by_model.values()]
        lines.append(f'{label:>10} | {iso:.3f} ({ratio:.2f})  | '
                     + ' | '.join(f'{c:>16}' for c in cells))
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros isotropy``: prints Table II, writes the figures."""
    parser = argparse.ArgumentParser(
        prog='isotropy', description='Isotropy analysis of an ASOC robot (paper §IV).')
    parser.add_argument('--json', action='store_true',
                        help='print Table II of --model as JSON and nothing else')
    parser.add_argument('--model', default=None, choices=sorted(TERRAIN_MODELS),
                        help=f'terrain model (default: all for the report, '
                             f'{DEFAULT_MODEL} for --json and the figures)')
    parser.add_argument('--level', default='robot', choices=('robot', 'module'))
    parser.add_argument('--samples', type=int, default=DEFAULT_SAMPLES,
                        help='alpha/terrain samples per cell (default %(default)s)')
    parser.add_argument('--seed', type=int, default=DEFAULT_SEED)
    parser.add_argument('--out-dir', type=Path, default=None,
                        help='write Fig. 3, 4, 6 PNGs here (default out/isotropy; '
                             'none with --json unless given)')
    parser.add_argument('--no-plots', action='store_true', help='skip the PNG figures')
    parser.add_argument('--robot', type=Path, default=None,
                        help='robot description YAML (default: the package config/robot.yaml)')
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error('--samples must be >= 1')

    from asoc_ros.robot_description import load_robot_description
    try:
        robot = load_robot_description(args.robot)
    except (OSError, ValueError) as exc:
        print(f'isotropy: {exc}', file=sys.stderr)
        return 2

    model = args.model or DEFAULT_MODEL
    if args.json:
        rows = table_two(model, args.samples, args.seed, args.level,
                         num_modules=robot.num_modules)
        print(json.dumps(rows))
        if args.out_dir is not None and not args.no_plots:
            write_figures(args.out_dir, model, args.samples, args.seed, robot.num_modules)
        return 0

    start = time.perf_counter()
    ratio = robot.split_offset_ratio
    flat = isotropy_grid([ratio], [0.0], model, args.samples, args.seed, robot.num_modules)
    print(f'Robot: N={robot.num_modules}, l_split={robot.l_split} m, '
          f'l_offset={robot.l_offset} m, ratio {ratio:.2f}; metric sigma_min/sigma_max of '
          f'(vx, vy, r*omega) -> wheel speeds, averaged over {args.samples} alpha samples')
    print(f'Average isotropy on flat terrain: {flat[0, 0]:.4f}\n')
    models = [args.model] if args.model else list(TERRAIN_MODELS)
    rows_by_model = {m: table_two(m, args.samples, args.seed, args.level,
                                  num_modules=robot.num_modules) for m in models}
    print(_format_table(rows_by_model))
    print('\nTerrain models:')
    for m in models:
        print(f'  {m:>15}: {TERRAIN_MODELS[m].description}')
    if not args.no_plots:
        paths = write_figures(args.out_dir or Path('out/isotropy'), model, args.samples,
                              args.seed, robot.num_modules)
        print('\nFigures: ' + ', '.join(str(p) for p in paths))
    print(f'({time.perf_counter() - start:.1f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
