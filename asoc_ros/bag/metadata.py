"""
rosbag2 ``metadata.yaml`` (version 9), written atomically (no rclpy).

Built from topic and file summaries.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Optional, Sequence

import yaml

DISTRO = 'jazzy'


@dataclasses.dataclass
class TopicInfo:
    """One topic of a bag: what metadata.yaml says of it (the writer counts into it)."""

    name: str
    type_name: str
    qos_yaml: str        # offered_qos_profiles
    type_hash: str       # RIHS01
    count: int = 0


@dataclasses.dataclass
class FileInfo:
    """One MCAP file of a bag: its name, first and last log time (ns), message count."""

    path: str
    start: Optional[int] = None
    end: Optional[int] = None
    count: int = 0


def build_metadata(topics: Sequence[TopicInfo], files: Sequence[FileInfo]) -> dict:
    """rosbag2 v9 ``metadata.yaml`` content from topic and file summaries."""
    starts = [f.start for f in files if f.start is not None]
    ends = [f.end for f in files if f.end is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(end - start)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(sum(t.count for t in topics)),
        'topics_with_message_count': [{
            'topic_metadata': {'name': t.name, 'type': t.type_name, 'serialization_format':
                               'cdr', 'offered_qos_profiles': t.qos_yaml,
                               'type_description_hash': t.type_hash},
            'message_count': int(t.count)} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [{'path': f.path,
                   'starting_time': {'nanoseconds_since_epoch': int(f.start or 0)},
                   'duration': {'nanoseconds': int((f.end or 0) - (f.start or 0))},
                   'message_count': int(f.count)} for f in files],
        'custom_data': {},
        'ros_distro': DISTRO,
    }}


def write_metadata(bag: Path, metadata: dict) -> None:
    """
    Write ``metadata.yaml`` atomically.

    A crash or a full disk never leaves half a file, nor replaces a good one with it.

    :raises OSError: when it cannot be written (the old file, if any, is untouched).
    """
    tmp = bag / 'metadata.yaml.tmp'
    try:
        tmp.write_text(yaml.safe_dump(metadata, sort_keys=False))
        os.replace(tmp, bag / 'metadata.yaml')
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
