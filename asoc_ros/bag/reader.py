"""
Reading rosbag2 MCAP bags, damaged ones included: one record scan, repair, reindex.

Every reader here goes through :func:`scan`, which walks an MCAP file record by record
(memory-mapped) and, unlike a plain MCAP reader, survives damage:

* a chunk that fails its CRC or its decompression is skipped, and the messages it held
  are counted (from the summary's statistics, or from the message indexes that follow the
  chunk) and reported as lost; reading goes on with the next chunk;
* a record whose framing is broken (a flipped length) is skipped by searching forward for
  the next chunk that validates;
* a file cut off mid-record (a recorder killed by SIGKILL) ends at its last whole record.

Repair and reindex, which build on this scan, are in :mod:`asoc_ros.bag.repair`.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import logging
import mmap
import os
from pathlib import Path
from typing import Iterator, Optional

from asoc_ros.bag.format import BagError, QosProfile
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Message, MessageIndex, Schema, Statistics
from mcap.stream_reader import breakup_chunk
import yaml

log = logging.getLogger('asoc_ros.bag')

MAGIC = b'\x89MCAP0\r\n'
_KNOWN = {int(op) for op in Opcode}


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One message read back."""

    topic: str
    type_name: str
    data: bytes
    log_time: int
    publish_time: int
    qos: QosProfile
    sequence: int = 0


@dataclasses.dataclass
class Scan:
    """
    What one MCAP file holds, and what of it was damaged.

    :ivar schemas: By id.
    :ivar channels: By id.
    :ivar messages: Every readable message, in log-time order.
    :ivar bad_chunks: Chunks (or records) skipped as damaged.
    :ivar lost: Messages known to be in the damaged parts (a lower bound when
        ``lost_exact`` is False: the file had no summary to count them by).
    :ivar lost_exact: ``lost`` comes from the file's own statistics.
    :ivar truncated: The file ends inside a record.
    :ivar complete: The file ends with a footer (it was finished).
    """

    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[Message]
    bad_chunks: int = 0
    lost: int = 0
    lost_exact: bool = False
    truncated: bool = False
    complete: bool = False

    @property
    def intact(self) -> bool:
        """Finished and undamaged: nothing to repair."""
        return self.complete and not self.bad_chunks and not self.truncated

    def describe(self, file: Path) -> str:
        """One line saying what is wrong and what survived."""
        parts = []
        if self.bad_chunks:
            lost = f'{self.lost}' if self.lost_exact else f'at least {self.lost}'
            parts.append(f'{self.bad_chunks} damaged chunk(s) skipped, {lost} messages lost')
        if self.truncated or not self.complete:
            parts.append('cut off before its end (not finalised)')
        return f'{file}: {"; ".join(parts) or "intact"}; {len(self.messages)} messages readable'


def _chunk_records(body: bytes) -> list:
    """Return the records of a chunk body, after its CRC check (raises on any damage)."""
    chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
    if chunk.compression not in ('', 'zstd', 'lz4'):
        raise ValueError(f'unknown chunk compression {chunk.compression[:16]!r}')
    return breakup_chunk(chunk, validate_crc=True)


def _resync(data, start: int) -> Optional[int]:
    """Offset of the next chunk record at or after ``start`` that validates, or None."""
    pos = start
    while True:
        pos = data.find(bytes([Opcode.CHUNK]), pos)
        if pos < 0 or pos + 9 > len(data):
            return None
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        if 30 <= length <= len(data) - pos - 9:
            try:
                _chunk_records(data[pos + 9:pos + 9 + length])
                return pos
            except Exception:  # noqa: BLE001 - not a chunk here: keep looking
                pass
        pos += 1


def scan(file: Path) -> Scan:
    """
    Read every record of one MCAP file that can be read (see the module docstring).

    :raises BagError: when the file cannot be opened or is not MCAP at all.
    """
    try:
        with open(file, 'rb') as stream:
            size = os.fstat(stream.fileno()).st_size
            if size < len(MAGIC) + 9:
                raise BagError(f'{file} is not a readable MCAP file ({size} bytes)')
            with mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) as data:
                return _scan(data, file)
    except OSError as exc:
        raise BagError(f'cannot read {file}: {exc.strerror}') from exc


def _scan(data, file: Path) -> Scan:
    if data[:len(MAGIC)] != MAGIC or data[len(MAGIC)] != Opcode.HEADER:
        raise BagError(f'{file} is not a readable MCAP file (no MCAP magic and header)')
    result = Scan({}, {}, [])
    statistics: Optional[Statistics] = None
    last_chunk_bad = False
    pos = len(MAGIC)
    while pos < len(data):
        if len(data) - pos < 9:
            result.truncated = True
            break
        op = data[pos]
        length = int.from_bytes(data[pos + 1:pos + 9], 'little')
        end = pos + 9 + length
        if op not in _KNOWN or end > len(data):
            after = _resync(data, pos + 1)
            if after is None:  # the end of a cut-off file (or damage up to it)
                result.truncated = True
                break
            result.bad_chunks += 1
            pos, last_chunk_bad = after, True
            continue
        body = data[pos + 9:end]
        pos = end
        if op == Opcode.FOOTER:
            result.complete = True
            break
        if op == Opcode.CHUNK:
            try:
                records = _chunk_records(body)
            except Exception:  # noqa: BLE001 - CRC, zstd or framing: the chunk is lost
                result.bad_chunks += 1
                last_chunk_bad = True
                continue
            last_chunk_bad = False
            for record in records:
                _keep(result, record)
        elif op == Opcode.MESSAGE_INDEX:
            if last_chunk_bad:  # the index of a lost chunk says how many it held
                result.lost += len(MessageIndex.read(ReadDataStream(io.BytesIO(body))).records)
        elif op == Opcode.STATISTICS:
            statistics = Statistics.read(ReadDataStream(io.BytesIO(body)))
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            _keep(result, (Schema if op == Opcode.SCHEMA else Channel).read(
                ReadDataStream(io.BytesIO(body))))
        elif op == Opcode.MESSAGE:
            result.messages.append(Message.read(ReadDataStream(io.BytesIO(body)), length))
    if statistics is not None and result.bad_chunks:
        result.lost = max(statistics.message_count - len(result.messages), result.lost)
        result.lost_exact = True
    result.messages.sort(key=lambda m: m.log_time)  # stable: ties keep file order
    return result


def _keep(result: Scan, record) -> None:
    if isinstance(record, Schema):
        result.schemas[record.id] = record
    elif isinstance(record, Channel):
        result.channels[record.id] = record
    elif isinstance(record, Message):
        result.messages.append(record)


# --------------------------------------------------------------------------- bags


def mcap_files(path: os.PathLike | str) -> list[Path]:
    """
    Return the MCAP files of a bag directory (metadata order) or a bare ``.mcap`` file.

    A missing, corrupt or incomplete ``metadata.yaml`` is not fatal: the directory's
    ``.mcap`` files are used instead, with a warning.

    :raises BagError: when the path holds no bag.
    """
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagError(f'no bag at {path}')
    meta = path / 'metadata.yaml'
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
            files = [path / f for f in info['relative_file_paths']]
            if files and all(f.is_file() for f in files):
                return files
            log.warning(f'{meta} names files that are not there: using the .mcap files '
                        'in the directory instead')
        except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
            log.warning(f'{meta} is corrupt or incomplete: using the .mcap files in the '
                        'directory instead (`record --reindex` rewrites it)')
    files = sorted(path.glob('*.mcap'), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f'{path} holds no .mcap file')
    return files


@functools.lru_cache(maxsize=256)
def _qos_of(text: str) -> QosProfile:
    return QosProfile.from_yaml(text)  # parsed once per channel, not once per message


def _bag_messages(result: Scan) -> Iterator[BagMessage]:
    for message in result.messages:
        channel = result.channels.get(message.channel_id)
        if channel is None:
            continue
        schema = result.schemas.get(channel.schema_id)
        yield BagMessage(channel.topic, schema.name if schema else '', message.data,
                         message.log_time, message.publish_time,
                         _qos_of(channel.metadata.get('offered_qos_profiles', '')),
                         message.sequence)


def read_messages(path: os.PathLike | str) -> Iterator[BagMessage]:
    """
    Return the messages of a bag, in log-time order per file.

    Damage is skipped and logged (one warning per damaged file saying what was lost).

    :raises BagError: when there is no bag, or a file is not MCAP at all.
    """
    for file in mcap_files(path):
        result = scan(file)
        if not result.intact:
            log.warning(result.describe(file))
        yield from _bag_messages(result)
