"""
Where a study's results go: a CSV file that survives interruption (no rclpy).

One row per finished point, appended and flushed to disk (``fsync``) as it arrives, so
a study killed at any moment keeps every point finished before the kill.  A row cut short
by a kill (no newline at the end of the file) is dropped with a warning when the store
is opened again.  The table loads in pandas (``pandas.read_csv``), spreadsheets or the
standard :mod:`csv` module; :func:`write_summary` writes the JSON summary beside it.

Rows from other studies or other code versions stay in the file and are not reused: a
point is done when a row with its key (which includes the code version) is there.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
from pathlib import Path
from typing import Iterable, Optional, Sequence

from asoc_ros.design.trial import BOOLEAN_COLUMNS, COLUMNS, METRIC_COLUMNS, PARAMETER_COLUMNS

LOG = logging.getLogger('asoc_ros.design')
_NUMERIC = (frozenset(PARAMETER_COLUMNS) | frozenset(METRIC_COLUMNS) | {'wall_s'}) \
    - frozenset(BOOLEAN_COLUMNS)


class StoreError(RuntimeError):
    """The store cannot be read or written (the message says which file and why)."""


def _typed(row: dict) -> dict:
    out = dict(row)
    for name in _NUMERIC & set(row):
        text = row[name]
        if text in ('', None):
            out[name] = math.nan
        else:
            value = float(text)
            out[name] = int(value) if name in ('num_modules', 'seed') else value
    for name in set(BOOLEAN_COLUMNS) & set(row):
        out[name] = row[name] in (True, 'True', 'true', '1')
    return out


class ResultStore:
    """
    A CSV of result rows (:data:`~asoc_ros.design.trial.COLUMNS`), append-only.

    :param path: The CSV file (created with its folder on first write).

    :raises StoreError: when the file's header is not this version's columns.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.rows: list[dict] = []
        self.dropped = 0
        if self.path.exists():
            self._load()

    def _load(self) -> None:
        data = self.path.read_bytes()
        if data and not data.endswith(b'\n'):
            # A write cut short by a kill: the last line is partial.  Drop it now, so the
            # next append starts on a line of its own.
            cut = data.rfind(b'\n') + 1
            LOG.warning('%s: dropped a partial last row (%d bytes) left by an interrupted '
                        'run', self.path, len(data) - cut)
            data = data[:cut]
            self._rewrite(data)
            self.dropped += 1
        reader = csv.DictReader(io.StringIO(data.decode('utf-8', errors='replace')))
        if reader.fieldnames is None:
            return
        if tuple(reader.fieldnames) != COLUMNS:
            raise StoreError(f'{self.path} holds other columns than this version writes '
                             f'({len(reader.fieldnames)} vs {len(COLUMNS)}); '
                             'choose a new --store')
        for number, row in enumerate(reader, start=2):
            try:
                if None in row or any(row[k] is None for k in COLUMNS):
                    raise ValueError('wrong number of fields')
                self.rows.append(_typed(row))
            except ValueError as exc:
                LOG.warning('%s:%d: skipped a damaged row (%s)', self.path, number, exc)
                self.dropped += 1

    def _rewrite(self, data: bytes) -> None:
        tmp = self.path.with_name(self.path.name + '.tmp')
        with open(tmp, 'wb') as stream:
            stream.write(data)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, self.path)

    def done(self, retry_failed: bool = False) -> dict[str, dict]:
        """Return key -> row of every stored point; failed ones too, unless retrying."""
        out = {}
        for row in self.rows:
            if row['status'] == 'ok' or not retry_failed:
                out[row['key']] = row
        return out

    def append(self, row: dict) -> None:
        """
        Write one row to disk now (flushed and fsynced).

        :raises StoreError: when the disk refuses it (full, read-only, ...).
        """
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=COLUMNS, extrasaction='ignore',
                                lineterminator='\n')
        new = not self.path.exists() or self.path.stat().st_size == 0
        if new:
            writer.writeheader()
        writer.writerow({k: ('' if isinstance(v, float) and math.isnan(v) else v)
                         for k, v in row.items()})
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.path, 'a', encoding='utf-8') as stream:
                stream.write(buffer.getvalue())
                stream.flush()
                os.fsync(stream.fileno())
        except OSError as exc:
            raise StoreError(f'cannot write {self.path}: {exc.strerror or exc}') from exc
        self.rows.append(_typed({k: row.get(k, '') for k in COLUMNS}))


def write_summary(path: Path, summary: dict) -> None:
    """
    Write the JSON summary atomically (a reader never sees half a file).

    :raises StoreError: when the disk refuses it.
    """
    tmp = path.with_name(path.name + '.tmp')
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, 'w', encoding='utf-8') as stream:
            json.dump(summary, stream, indent=1, default=_json_default)
            stream.write('\n')
        os.replace(tmp, path)
    except OSError as exc:
        raise StoreError(f'cannot write {path}: {exc.strerror or exc}') from exc


def _json_default(value):
    if hasattr(value, 'item'):
        return value.item()
    raise TypeError(f'not JSON serialisable: {value!r}')


def json_safe(rows: Iterable[dict], columns: Optional[Sequence[str]] = None) -> list[dict]:
    """Return rows with NaN as None (JSON has no NaN), optionally only ``columns``."""
    out = []
    for row in rows:
        keys = columns or list(row)
        out.append({k: (None if isinstance(row.get(k), float) and math.isnan(row[k])
                        else row.get(k)) for k in keys})
    return out
