r"""
rosbag2-compatible MCAP bags: type lookup, QoS and the writer (no rclpy).

Reading, repair and reindex are in :mod:`asoc_ros.bag.reader`.  The writer is our own
because rosbags' ``Writer.write`` cannot store a message's ``publish_time`` nor its
``sequence``, and replay as regression needs both (the input journals name messages by
their DDS publication sequence number).  Its MCAP is :mod:`asoc_ros.bag.mcap_writer`: the
bytes the ``mcap`` package's ``Writer`` writes, with a faster message path.

A bag is a directory ``NAME/`` with ``metadata.yaml`` (rosbag2 version 9) and
``NAME_0.mcap``, ``NAME_1.mcap``, ... written as rosbag2 Jazzy's MCAP storage plugin
writes them: profile ``ros2``; one schema per type (encoding ``ros2msg``: the type's
``.msg`` text, then every dependency as ``"\n" + "=" * 80 + "\nMSG: pkg/Type\n" + text``,
from the installed definitions); channels with message encoding ``cdr`` and metadata
``offered_qos_profiles`` and ``topic_type_hash`` (RIHS01, from the installed
``share/<pkg>/msg/<Type>.json``); ``log_time`` = receive time and ``publish_time`` = send
time in integer nanoseconds; zstd chunks with message indexes and a summary; and a
``rosbag2`` metadata record holding the serialized metadata.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
from pathlib import Path
from typing import Optional

from asoc_ros.bag.mcap_writer import McapWriter
from asoc_ros.bag.metadata import build_metadata, DISTRO, FileInfo, TopicInfo, write_metadata
import yaml

SEPARATOR = '\n' + '=' * 80 + '\n'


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
    """Return the ``ros2msg`` schema text of a type with all its dependencies (rosbag2 layout)."""
    text = _interface_file(type_name, '.msg').read_text()
    description = json.loads(_interface_file(type_name, '.json').read_text())
    deps = [t['type_name'] for t in
            description['type_description_msg']['referenced_type_descriptions']]
    parts = [text.rstrip('\n')]
    for dep in deps:
        package, _, name = dep.split('/')
        text = _interface_file(dep, '.msg').read_text().rstrip('\n')
        parts.append(f'MSG: {package}/{name}\n' + text)
    return SEPARATOR.join(parts) + '\n'


def import_message(type_name: str):
    """
    Return the Python class of ``pkg/msg/Type``.

    :raises BagError: when the package is not installed.
    """
    try:
        package, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise BagError(f'unknown message type {type_name}: its Python package is not '
                       f'installed') from None


def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of a type, from its installed type description."""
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
        """Parse rosbag2's ``offered_qos_profiles`` (v9 names, or older integer enums)."""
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
                   pick('history', 'keep_last'),
                   int(depth) if isinstance(depth, int) and depth > 0 else 10)


# --------------------------------------------------------------------------- writer


class BagWriter:
    """
    Writes a rosbag2 bag directory of MCAP files.

    :param path: The bag directory (must not exist yet; its parent must be writable).
    :param max_bytes: Start a new file once the current one is this big (0 = never).
    :param max_duration_ns: Start a new file after this much log time (0 = never).
    :param chunk_size: MCAP chunk size in bytes (what survives a SIGKILL is whole chunks).

    :raises BagError: when the directory exists or cannot be created.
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
        self.max_bytes, self.max_duration_ns = max_bytes, max_duration_ns
        self.chunk_size = chunk_size
        self.topics: dict[str, TopicInfo] = {}
        self.files: list[FileInfo] = []
        self._writer: Optional[McapWriter] = None
        self._stream = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._file_start: Optional[int] = None
        self.closed = False
        #: Why writing failed (full disk, ...); once set, every write refuses at once.
        self.failed: Optional[str] = None

    def add_topic(self, name: str, type_name: str, qos: QosProfile = QosProfile()) -> None:
        """
        Declare a topic (its type must be installed: definition and hash are needed).

        :raises BagError: for an unknown type.
        """
        if name in self.topics:
            return
        message_definition(type_name)  # fail now, not at the first message
        self.topics[name] = TopicInfo(name, type_name, qos.to_yaml(), type_hash(type_name))
        if self._writer is not None:
            self._register(self.topics[name])

    def _open(self) -> None:
        index = len(self.files)
        file_name = f'{self.path.name}_{index}.mcap'
        try:
            self._stream = open(self.path / file_name, 'wb')
        except OSError as exc:
            raise BagError(f'cannot write {self.path / file_name}: {exc.strerror}') from exc
        self._writer = McapWriter(self._stream, chunk_size=self.chunk_size)
        self._writer.start(profile='ros2', library='asoc_ros')
        self._schemas, self._channels = {}, {}
        self.files.append(FileInfo(file_name))
        self._file_start = None
        for topic in self.topics.values():
            self._register(topic)

    def _register(self, topic: TopicInfo) -> None:
        if topic.type_name not in self._schemas:
            self._schemas[topic.type_name] = self._writer.register_schema(
                name=topic.type_name, encoding='ros2msg',
                data=message_definition(topic.type_name).encode())
        self._channels[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding='cdr', schema_id=self._schemas[topic.type_name],
            metadata={'offered_qos_profiles': topic.qos_yaml,
                      'topic_type_hash': topic.type_hash})

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: Optional[int] = None) -> None:
        """
        Write one serialized (CDR) message.

        ``sequence`` goes into the MCAP message's ``sequence`` field ("a counter assigned by
        the publisher"): the recorder passes the DDS publication sequence number, which
        names the sample the same way in every subscriber (the input journals of
        :mod:`asoc_ros.bag.regression` refer to it).  Default: a per-topic count.

        :raises BagError: for an undeclared topic, after close, or on a write error (disk full).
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
            self._writer.add_message(self._channels[topic], log_time=int(log_time_ns),
                                     data=bytes(data), publish_time=int(publish_time_ns),
                                     sequence=(info.count + 1 if sequence is None
                                               else int(sequence) & 0xFFFFFFFF))
            # Counted once written: metadata.yaml never names a message the file lacks.
            if current.start is None:
                current.start = log_time_ns
            current.end = max(current.end or log_time_ns, log_time_ns)
            current.count += 1
            info.count += 1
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
        return bool(self.max_duration_ns and current.start is not None
                    and log_time_ns - current.start >= self.max_duration_ns)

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

    def discard(self) -> None:
        """Remove the bag directory of a recording that never started (nothing in it)."""
        if self._writer is not None or any(t.count for t in self.topics.values()):
            raise BagError(f'{self.path} holds a recording: not discarding it')
        self.closed = True
        for child in self.path.iterdir():
            child.unlink()
        self.path.rmdir()

    def metadata(self) -> dict:
        """Return the rosbag2 v9 metadata of what was written so far."""
        return build_metadata(list(self.topics.values()), self.files)

    def metadata_yaml(self) -> str:
        return yaml.safe_dump(self.metadata(), sort_keys=False)
