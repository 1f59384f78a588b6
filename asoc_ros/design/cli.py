"""
The ``design`` executable: run a design study, resumable, locally or on Ray.

Examples::

    design --ratios 1.5,2.0,2.5 --sigmas-cm 0,3 --seeds 2
    design --ratios 1.5,2.0,2.5 --sigmas-cm 0,3 --seeds 2 --backend ray --json
    design --study config/design_ratio.yaml --workers 2

Results go to ``--store`` (CSV, one row per point, appended as each finishes) and a JSON
summary beside it; running the same command again runs only the points not stored yet.
Ctrl-C (or SIGTERM) starts no new trial and waits for the running ones, which are stored;
a second Ctrl-C abandons them.  Exit status: 0 all points ok, 3 some failed (recorded
with their error), 2 an invalid study, 1 the store cannot be written, 130 interrupted
(what finished is kept).
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Optional, Sequence

from asoc_ros.code_version import code_version
from asoc_ros.design.backends import make_backend
from asoc_ros.design.store import json_safe, ResultStore, StoreError, write_summary
from asoc_ros.design.study import (
    flag_study, load_study, parse_list, RATIO, Study, TrialSettings
)
from asoc_ros.design.summary import cells, markdown, summarise
from tqdm import tqdm

LOG = logging.getLogger('asoc_ros.design')
#: The columns ``--json`` prints (``--json-all`` prints every column).
JSON_COLUMNS = ('key', 'status', RATIO, 'num_modules', 'sigma_cm', 'seed', 'rms_pct_body',
                'contour_rms_pct_body', 'isotropy', 'peak_wheel_speed', 'peak_wheel_torque',
                'contact_fraction', 'slip_rms', 'error')


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='design', description=__doc__.split('\n')[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    what = parser.add_argument_group('the study (a YAML file, or flags for a grid)')
    what.add_argument('--study', type=Path, help='a study YAML (doc/design.md)')
    what.add_argument('--name', default='study', help='study name (flags only)')
    what.add_argument('--ratios', default='', help=f'{RATIO} values, e.g. 1.5,2,2.5')
    what.add_argument('--ratio-holds', choices=('l_offset', 'l_split'), default='l_offset',
                      help='which of the two the ratio keeps (the other is set from it)')
    what.add_argument('--modules', default='', help='num_modules values, e.g. 3,4,6')
    what.add_argument('--sigmas-cm', default='', help='terrain sigma values, cm')
    what.add_argument('--seeds', type=int, default=1, help='seeds per point (0 .. K-1)')
    what.add_argument('--side-m', type=float, default=TrialSettings.side_m,
                      help='side of the square, m')
    what.add_argument('--speed', type=float, default=TrialSettings.speed,
                      help='path speed, m/s')
    what.add_argument('--planner', type=float, default=TrialSettings.planner_acceleration,
                      metavar='A', help="planned follower limit, m/s^2 (0: the paper's)")
    how = parser.add_argument_group('how it runs')
    how.add_argument('--backend', choices=('local', 'ray', 'inline'), default='local')
    how.add_argument('--workers', type=int, default=0,
                     help='local processes, or CPUs of a local Ray runtime (0: cores)')
    how.add_argument('--address', default=None,
                     help='ray: auto or HOST:PORT of a cluster (default: a local runtime)')
    how.add_argument('--store', type=Path, default=None,
                     help='results CSV (default out/design/<name>.csv)')
    how.add_argument('--retry-failed', action='store_true',
                     help='run again the points stored as failed')
    how.add_argument('--dry-run', action='store_true',
                     help='validate and list the points, run nothing')
    out = parser.add_argument_group('output')
    out.add_argument('--json', action='store_true',
                     help='print the study rows as JSON (main columns)')
    out.add_argument('--json-all', action='store_true', help='--json with every column')
    out.add_argument('--markdown', action='store_true',
                     help='print the per-cell tables as Markdown (doc/design.md)')
    out.add_argument('--plots', type=Path, default=None,
                     help='folder for the plots (default beside the store)')
    out.add_argument('--no-plots', action='store_true')
    return parser


def _study(args, parser) -> Study:
    if args.study is not None:
        if args.ratios or args.modules or args.sigmas_cm:
            parser.error('--study and the grid flags do not mix')
        return load_study(args.study)
    if args.seeds < 1:
        parser.error('--seeds must be >= 1')
    trial = TrialSettings(side_m=args.side_m, speed=args.speed,
                          planner_acceleration=args.planner)
    return flag_study(args.name, parse_list(args.ratios), parse_list(args.modules, int),
                      parse_list(args.sigmas_cm), args.seeds, trial,
                      ratio_holds=args.ratio_holds)


class StopRequest:
    """
    SIGINT and SIGTERM, the first of which asks the study to stop (module docstring).

    The second raises KeyboardInterrupt (abandon the running trials).  Outside the main
    thread (a caller's worker thread) signals stay as they are and nothing is requested.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested = False
        self._previous = {}

    def _handle(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True

    def __enter__(self) -> 'StopRequest':
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def __exit__(self, *exc) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)


def run_study(study: Study, store: ResultStore, backend_name: str, workers: int = 0,
              address: Optional[str] = None, retry_failed: bool = False,
              progress: bool = True) -> tuple[list[dict], dict]:
    """
    Run the study's points not in ``store``; return its rows (in point order) and counts.

    :raises KeyboardInterrupt: after storing what finished (``counts['interrupted']``).
    :raises StoreError: when a row cannot be written (what was written stays).
    """
    points = study.points()
    done = store.done(retry_failed)
    todo = [p.payload() for p in points if p.key not in done]
    counts = {'points': len(points), 'stored_before': len(points) - len(todo), 'ran': 0,
              'failed': 0, 'interrupted': False}
    bar = tqdm(total=len(points), initial=counts['stored_before'], unit='trial',
               disable=not progress, file=sys.stderr, dynamic_ncols=True)

    def record(row):
        store.append(row)
        counts['ran'] += 1
        counts['failed'] += row['status'] != 'ok'
        if row['status'] != 'ok':
            LOG.error('trial failed (%s): %s', row['key'], row['error'])
        bar.set_postfix(done=counts['ran'], failed=counts['failed'], refresh=False)
        bar.update()

    with bar, StopRequest() as stop:
        if todo:
            with make_backend(backend_name, workers, address) as backend:

                def stopping():
                    if stop.requested and not counts['interrupted']:
                        counts['interrupted'] = True
                        LOG.warning('interrupted: waiting for the %d running trial(s) to '
                                    'finish (Ctrl-C again to abandon them)', backend.running)
                    return stop.requested
                try:
                    for row in backend.run(todo, stopping):
                        record(row)
                except KeyboardInterrupt:
                    counts['interrupted'] = True
                    LOG.warning('abandoned the running trials')
    latest = store.done(retry_failed=False)
    rows = [latest[p.key] for p in points if p.key in latest]
    if counts['interrupted']:
        raise KeyboardInterrupt(counts)
    return rows, counts


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros design``."""
    parser = _parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format='[design] %(levelname)s %(message)s',
                        stream=sys.stderr)
    try:
        study = _study(args, parser)
        points = study.points()
    except (OSError, ValueError) as exc:
        LOG.error('invalid study: %s', exc)
        return 2
    store_path = args.store or Path('out/design') / f'{study.name}.csv'
    if args.dry_run:
        for point in points:
            print(f'{point.key}  {point.describe()}')
        print(f'{len(points)} points, code version {code_version()}', file=sys.stderr)
        return 0
    start = time.monotonic()
    status = 0
    store = None
    try:
        store = ResultStore(store_path)
        rows, counts = run_study(study, store, args.backend, args.workers, args.address,
                                 args.retry_failed, progress=not args.json or sys.stderr.isatty())
    except StoreError as exc:
        LOG.error('%s; the rows written before it are kept', exc)
        return 1
    except KeyboardInterrupt as interrupt:
        counts = interrupt.args[0] if interrupt.args else {}
        stored = len(store.done()) if store is not None else 0
        LOG.warning('stopped: %s trial(s) of this run stored in %s (%d rows in all); '
                    'run the same command again to resume', counts.get('ran', '?'),
                    store_path, stored)
        return 130
    summary = summarise(study, rows, counts, args.backend, time.monotonic() - start)
    try:
        write_summary(store_path.with_suffix('.summary.json'), summary)
    except StoreError as exc:
        LOG.error('%s', exc)
        status = 1
    if not args.no_plots and any(r['status'] == 'ok' for r in rows):
        from asoc_ros.design.plots import write_plots
        plots = write_plots(rows, args.plots or store_path.with_suffix(''))
        LOG.info('plots: %s', ', '.join(str(p) for p in plots))
    if args.json or args.json_all:
        print(json.dumps(json_safe(rows, None if args.json_all else JSON_COLUMNS)))
    elif args.markdown:
        print(markdown(cells(rows)))
    else:
        print(json.dumps(summary['best'], indent=1))
    LOG.info('%d points: %d stored before, %d run now (%d failed) in %.1f s -> %s',
             counts['points'], counts['stored_before'], counts['ran'], counts['failed'],
             time.monotonic() - start, store_path)
    if counts['failed'] or any(r['status'] != 'ok' for r in rows):
        status = status or 3
    return status


if __name__ == '__main__':
    sys.exit(main())
