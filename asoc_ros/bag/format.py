"""rosbag2-compatible MCAP bags: writer, tolerant reader, reindex (no rclpy).

A bag is a directory ``NAME/`` with ``metadata.yaml`` (rosbag2 version 9) and
``NAME_0.mcap``, ``NAME_1.mcap``, ... written as rosbag2 Jazzy's MCAP storage plugin
writes them: profile ``ros2``; one schema per type (encoding ``ros2msg``: the type's
``.msg`` text, then every dependency as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text``,
from the installed definitions); channels with message encoding ``cdr`` and metadata
``offered_qos_profiles`` and ``topic_type_hash`` (RIHS01, from the installed
``share/<pkg>/msg/<Type>.json``); ``log_time`` = receive time and ``publish_time`` = send
time in integer nanoseconds; zstd chunks with message indexes and a summary; and a
``rosbag2`` metadata record holding the serialized metadata.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
from pathlib import Path
from typing import Iterator, Optional, Sequence

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema
from mcap.writer import CompressionType, Writer

SEPARATOR = '\n' + '=' * 80 + '\n'
DISTRO = 'jazzy'


class BagError(Exception):
    """A bag cannot be written or read (the message says why and where)."""


# --------------------------------------------------------------------------- definitions


def _share_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    return [Path(p) / 'share' for p in prefixes]


def _interface_file(type_name: str, suffix: str) -> Path:
    try:
        package, kind, name = type_name.split('/')
    except ValueError:
        raise BagError(f'type {type_name!r} is not of the form pkg/msg/Type') from None
    for share in _share_dirs():
        path = share / package / kind / f'{name}{suffix}'
        if path.is_file():
            return path
    raise BagError(f'unknown message type {type_name}: no {package}/{kind}/{name}{suffix} '
                   f'under AMENT_PREFIX_PATH')


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type with all its dependencies (rosbag2 layout)."""
    text = _interface_file(type_name, '.msg').read_text()
    description = json.loads(_interface_file(type_name, '.json').read_text())
    deps = [t['type_name'] for t in
            description['type_description_msg']['referenced_type_descriptions']]
    parts = [text.rstrip('\n')]
    for dep in deps:
        package, _, name = dep.split('/')
        parts.append(f'MSG: {package}/{name}\n' + _interface_file(dep, '.msg').read_text().rstrip('\n'))
    return SEPARATOR.join(parts) + '\n'


def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of a type, from its installed type description."""
    description = json.loads(_interface_file(type_name, '.json').read_text())
    for entry in description['type_hashes']:
        if entry['type_name'] == type_name:
            return entry['hash_string']
    raise BagError(f'{type_name}: no hash in its type description')


# --------------------------------------------------------------------------- QoS


@dataclasses.dataclass(frozen=True)
class QosProfile:
    """The parts of an offered QoS profile a player needs."""

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history: str = 'keep_last'
    depth: int = 10

    def to_yaml(self) -> str:
        """rosbag2 v9 ``offered_qos_profiles``: a YAML list of one profile."""
        def infinite():  # a fresh dict each time: no YAML anchors in the output
            return {'sec': 9223372036, 'nsec': 854775807}
        return yaml.safe_dump([{
            'history': self.history, 'depth': self.depth, 'reliability': self.reliability,
            'durability': self.durability, 'deadline': infinite(), 'lifespan': infinite(),
            'liveliness': 'automatic', 'liveliness_lease_duration': infinite(),
            'avoid_ros_namespace_conventions': False}], sort_keys=False)

    @classmethod
    def from_yaml(cls, text: str) -> 'QosProfile':
        """Parses rosbag2's ``offered_qos_profiles`` (v9 names, or older integer enums)."""
        try:
            profiles = yaml.safe_load(text) or []
        except yaml.YAMLError:
            return cls()
        if not isinstance(profiles, list) or not profiles or not isinstance(profiles[0], dict):
            return cls()
        p = profiles[0]
        names = {'reliability': {1: 'reliable', 2: 'best_effort'},
                 'durability': {1: 'transient_local', 2: 'volatile'},
                 'history': {1: 'keep_last', 2: 'keep_all'}}

        def pick(key, default):
            value = p.get(key, default)
            return names[key].get(value, default) if isinstance(value, int) else str(value)
        depth = p.get('depth', 10)
        return cls(pick('reliability', 'reliable'), pick('durability', 'volatile'),
                   pick('history', 'keep_last'), int(depth) if isinstance(depth, int) and depth > 0 else 10)


# --------------------------------------------------------------------------- writer


@dataclasses.dataclass
class _Topic:
    name: str
    type_name: str
    qos: QosProfile
    type_hash: str
    count: int = 0


class BagWriter:
    """Writes a rosbag2 bag directory of MCAP files.

    Args:
        path: The bag directory (must not exist yet; its parent must be writable).
        max_bytes: Start a new file once the current one is this big (0 = never).
        max_duration_ns: Start a new file after this much log time (0 = never).
        chunk_size: MCAP chunk size in bytes (what survives a SIGKILL is whole chunks).

    Raises:
        BagError: when the directory exists or cannot be created.
    """

    def __init__(self, path: os.PathLike | str, max_bytes: int = 0, max_duration_ns: int = 0,
                 chunk_size: int = 256 * 1024) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'output {self.path} already exists; choose another -o')
        try:
            self.path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f'cannot create bag directory {self.path}: {exc.strerror}') from exc
        self.max_bytes, self.max_duration_ns, self.chunk_size = max_bytes, max_duration_ns, chunk_size
        self.topics: dict[str, _Topic] = {}
        self.files: list[dict] = []
        self._writer: Optional[Writer] = None
        self._stream = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._file_start: Optional[int] = None
        self.closed = False
        #: Why writing failed (full disk, ...); once set, every write refuses at once.
        self.failed: Optional[str] = None

    def add_topic(self, name: str, type_name: str, qos: QosProfile = QosProfile()) -> None:
        """Declares a topic (its type must be installed: definition and hash are needed).

        Raises:
            BagError: for an unknown type.
        """
        if name in self.topics:
            return
        message_definition(type_name)  # fail now, not at the first message
        self.topics[name] = _Topic(name, type_name, qos, type_hash(type_name))
        if self._writer is not None:
            self._register(self.topics[name])

    def _open(self) -> None:
        index = len(self.files)
        file_name = f'{self.path.name}_{index}.mcap'
        try:
            self._stream = open(self.path / file_name, 'wb')
        except OSError as exc:
            raise BagError(f'cannot write {self.path / file_name}: {exc.strerror}') from exc
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='asoc_ros')
        self._schemas, self._channels = {}, {}
        self.files.append({'path': file_name, 'start': None, 'end': None, 'count': 0})
        self._file_start = None
        for topic in self.topics.values():
            self._register(topic)

    def _register(self, topic: _Topic) -> None:
        if topic.type_name not in self._schemas:
            self._schemas[topic.type_name] = self._writer.register_schema(
                name=topic.type_name, encoding='ros2msg',
                data=message_definition(topic.type_name).encode())
        self._channels[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=self._schemas[topic.type_name],
            metadata={'offered_qos_profiles': topic.qos.to_yaml(),
                      'topic_type_hash': topic.type_hash})

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: Optional[int] = None) -> None:
        """Writes one serialized (CDR) message.

        ``sequence`` goes into the MCAP message's ``sequence`` field ("a counter assigned by
        the publisher"): the recorder passes the DDS publication sequence number, which
        names the sample the same way in every subscriber (the input journals of
        :mod:`asoc_ros.bag.regression` refer to it).  Default: a per-topic count.

        Raises:
            BagError: for an undeclared topic, after close, or on a write error (disk full).
        """
        if self.closed:
            raise BagError('bag is closed')
        if self.failed:
            raise BagError(f'not writing after an earlier failure: {self.failed}')
        info = self.topics.get(topic)
        if info is None:
            raise BagError(f'topic {topic} was not declared')
        try:
            if self._writer is None:
                self._open()
            elif self._split_due(log_time_ns):
                self._close_file()
                self._open()
            current = self.files[-1]
            if current['start'] is None:
                current['start'] = log_time_ns
            current['end'] = max(current['end'] or log_time_ns, log_time_ns)
            current['count'] += 1
            info.count += 1
            self._writer.add_message(self._channels[topic], log_time=int(log_time_ns),
                                     data=bytes(data), publish_time=int(publish_time_ns),
                                     sequence=(info.count if sequence is None
                                               else int(sequence) & 0xFFFFFFFF))
        except OSError as exc:
            self.failed = f'writing {self.path}: {exc.strerror}'
            raise BagError(self.failed) from exc

    def flush(self) -> None:
        """Pushes completed chunks to the OS (what a SIGKILL can no longer take away)."""
        if self._stream is not None and not self._stream.closed:
            try:
                self._stream.flush()
            except OSError as exc:
                self.failed = self.failed or f'writing {self.path}: {exc.strerror}'

    def _split_due(self, log_time_ns: int) -> bool:
        current = self.files[-1]
        if self.max_bytes and self._stream.tell() >= self.max_bytes:
            return True
        return bool(self.max_duration_ns and current['start'] is not None
                    and log_time_ns - current['start'] >= self.max_duration_ns)

    def _close_file(self) -> None:
        self._writer.add_metadata('rosbag2', {'serialized_metadata': self.metadata_yaml(),
                                              'ros_distro': DISTRO})
        self._writer.finish()
        self._stream.close()
        self._writer = None

    def close(self) -> None:
        """Finishes the current file (summary, indexes) and writes ``metadata.yaml``."""
        if self.closed:
            return
        self.closed = True
        try:
            if self._writer is None and not self.files:
                self._open()  # an empty but valid bag
            if self._writer is not None:
                self._close_file()
            write_metadata(self.path, self.metadata())
        except OSError as exc:
            self.failed = self.failed or f'finishing {self.path}: {exc.strerror}'
        if self.failed:
            raise BagError(f'{self.failed}; what reached the disk is kept (`record '
                           f'--reindex {self.path}` makes it readable)')

    def metadata(self) -> dict:
        """The rosbag2 v9 metadata of what was written so far."""
        return build_metadata(
            [(t.name, t.type_name, t.qos.to_yaml(), t.type_hash, t.count)
             for t in self.topics.values()],
            [(f['path'], f['start'], f['end'], f['count']) for f in self.files])

    def metadata_yaml(self) -> str:
        return yaml.safe_dump(self.metadata(), sort_keys=False)


def build_metadata(topics: Sequence[tuple], files: Sequence[tuple]) -> dict:
    """rosbag2 v9 ``metadata.yaml`` content from topic and file summaries.

    Args:
        topics: (name, type, offered_qos_profiles, type hash, count) per topic.
        files: (relative path, first log time ns or None, last log time ns, count).
    """
    starts = [f[1] for f in files if f[1] is not None]
    ends = [f[2] for f in files if f[2] is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(end - start)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(sum(t[4] for t in topics)),
        'topics_with_message_count': [{
            'topic_metadata': {'name': name, 'type': type_name, 'serialization_format': 'cdr',
                               'offered_qos_profiles': qos, 'type_description_hash': thash},
            'message_count': int(count)} for name, type_name, qos, thash, count in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f[0] for f in files],
        'files': [{'path': f[0],
                   'starting_time': {'nanoseconds_since_epoch': int(f[1] or 0)},
                   'duration': {'nanoseconds': int((f[2] or 0) - (f[1] or 0))},
                   'message_count': int(f[3])} for f in files],
        'custom_data': {},
        'ros_distro': DISTRO,
    }}


def write_metadata(bag: Path, metadata: dict) -> None:
    """Writes ``metadata.yaml`` atomically (a crash never leaves half a file)."""
    tmp = bag / 'metadata.yaml.tmp'
    tmp.write_text(yaml.safe_dump(metadata, sort_keys=False))
    os.replace(tmp, bag / 'metadata.yaml')


# --------------------------------------------------------------------------- reading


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


def mcap_files(path: os.PathLike | str) -> list[Path]:
    """The MCAP files of a bag directory (metadata order) or a bare ``.mcap`` file.

    Raises:
        BagError: when the path holds no bag.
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
            if all(f.is_file() for f in files):
                return files
        except (yaml.YAMLError, KeyError, TypeError):
            pass  # fall back to the files themselves
    files = sorted(path.glob('*.mcap'), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f'{path} holds no .mcap file')
    return files


def read_messages(path: os.PathLike | str, tolerant: bool = False) -> Iterator[BagMessage]:
    """Messages of a bag in log-time order per file.

    Args:
        path: Bag directory or ``.mcap`` file.
        tolerant: Read a file front to back and stop quietly at the first damaged record
            (a recorder killed mid-chunk), instead of raising.

    Raises:
        BagError: for a corrupt or non-MCAP file (unless ``tolerant``).
    """
    for file in mcap_files(path):
        yield from _read_file(file, tolerant)


def _read_file(file: Path, tolerant: bool) -> Iterator[BagMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    try:
        with open(file, 'rb') as stream:
            if not tolerant:
                reader = make_reader(stream)
                for schema, channel, message in reader.iter_messages(log_time_order=True):
                    yield _message(schema, channel, message)
                return
            try:
                for record in StreamReader(stream, skip_magic=False).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        channel = channels.get(record.channel_id)
                        if channel is not None:
                            yield _message(schemas.get(channel.schema_id), channel, record)
            except Exception:  # noqa: BLE001 - a cut-off file ends where the damage starts
                return
    except OSError as exc:
        raise BagError(f'cannot read {file}: {exc.strerror}') from exc
    except (McapError, ValueError, EOFError, KeyError) as exc:
        raise BagError(f'{file} is not a readable MCAP file ({exc.__class__.__name__}: {exc}); '
                       f'after a crash try `record --reindex`') from exc


@functools.lru_cache(maxsize=256)
def _qos_of(text: str) -> QosProfile:
    return QosProfile.from_yaml(text)  # parsed once per channel, not once per message


def _message(schema: Optional[Schema], channel: Channel, message: Message) -> BagMessage:
    return BagMessage(channel.topic, schema.name if schema else '', message.data,
                      message.log_time, message.publish_time,
                      _qos_of(channel.metadata.get('offered_qos_profiles', '')),
                      message.sequence)


def _complete(file: Path) -> bool:
    try:
        with open(file, 'rb') as stream:
            return make_reader(stream).get_summary() is not None
    except Exception:  # noqa: BLE001 - any damage means: not complete
        return False


def repair(file: Path) -> int:
    """Rewrites a cut-off MCAP file as a complete one (summary, indexes, end magic).

    Everything readable is kept; the damaged original stays beside it as
    ``<name>.damaged``, so nothing is lost.  Returns the number of messages kept.
    """
    records = []
    with open(file, 'rb') as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, (Schema, Channel, Message)):
                    records.append(record)
        except Exception:  # noqa: BLE001 - the damage: keep what came before
            pass
    damaged = file.with_name(file.name + '.damaged')
    os.replace(file, damaged)
    count = 0
    with open(file, 'wb') as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='asoc_ros reindex')
        schema_ids, channel_ids = {}, {}
        for record in records:
            if isinstance(record, Schema):
                schema_ids[record.id] = writer.register_schema(record.name, record.encoding,
                                                               record.data)
            elif isinstance(record, Channel):
                channel_ids[record.id] = writer.register_channel(
                    record.topic, record.message_encoding, schema_ids.get(record.schema_id, 0),
                    dict(record.metadata))
            elif record.channel_id in channel_ids:
                writer.add_message(channel_ids[record.channel_id], record.log_time,
                                   record.data, record.publish_time, record.sequence)
                count += 1
        writer.finish()
    return count


def reindex(bag: os.PathLike | str) -> dict:
    """Rebuilds ``metadata.yaml`` from the MCAP files, like ``ros2 bag reindex``.

    Reads each file front to back, tolerating a damaged end (everything up to the last
    complete chunk counts); a cut-off file is first rewritten complete (:func:`repair`) so
    every MCAP reader opens it.

    Returns:
        The metadata written.

    Raises:
        BagError: when the directory holds no MCAP file.
    """
    bag = Path(bag)
    files = sorted(bag.glob('*.mcap'), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f'{bag} holds no .mcap file to reindex')
    for file in files:
        if not _complete(file):
            repair(file)
    topics: dict[str, list] = {}
    file_rows = []
    for file in files:
        start = end = None
        count = 0
        schemas: dict[int, Schema] = {}
        channel_topic: dict[int, str] = {}  # channel ids are per file
        with open(file, 'rb') as stream:
            try:
                for record in StreamReader(stream).records:
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channel_topic[record.id] = record.topic
                        if record.topic not in topics:
                            schema = schemas.get(record.schema_id)
                            topics[record.topic] = [
                                record.topic, schema.name if schema else '',
                                record.metadata.get('offered_qos_profiles',
                                                    QosProfile().to_yaml()),
                                record.metadata.get('topic_type_hash', ''), 0]
                    elif isinstance(record, Message):
                        topic = channel_topic.get(record.channel_id)
                        if topic is None:
                            continue
                        topics[topic][4] += 1
                        count += 1
                        start = record.log_time if start is None else min(start, record.log_time)
                        end = record.log_time if end is None else max(end, record.log_time)
            except Exception:  # noqa: BLE001 - a cut-off file ends where the damage starts
                pass
        file_rows.append((file.name, start, end, count))
    metadata = build_metadata([tuple(r) for r in topics.values()], file_rows)
    write_metadata(bag, metadata)
    return metadata
