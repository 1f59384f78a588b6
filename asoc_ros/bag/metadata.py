"""rosbag2 ``metadata.yaml`` (version 9): built from topic and file summaries, written
atomically (no rclpy)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import yaml

DISTRO = 'jazzy'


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
    """Writes ``metadata.yaml`` atomically: a crash or a full disk never leaves half a
    file, nor replaces a good one with it.

    Raises:
        OSError: when it cannot be written (the old file, if any, is untouched).
    """
    tmp = bag / 'metadata.yaml.tmp'
    try:
        tmp.write_text(yaml.safe_dump(metadata, sort_keys=False))
        os.replace(tmp, bag / 'metadata.yaml')
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
