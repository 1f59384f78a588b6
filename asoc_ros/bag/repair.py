"""
Repairing a damaged bag and rebuilding its ``metadata.yaml`` (``record --reindex``).

:func:`repair` rewrites a damaged file from what :func:`asoc_ros.bag.reader.scan`
recovered, beside the original (``NAME.mcap.repair``), verifies the output by scanning it
again, and only then keeps the original as ``NAME.mcap.damaged`` (never overwriting an
earlier one) and puts the repaired file in its place.  A repair that cannot finish (a full
disk) removes its partial output and leaves the original untouched.  :func:`reindex`
repairs what needs it and rebuilds ``metadata.yaml`` (written atomically), like
``ros2 bag reindex``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

from asoc_ros.bag.format import BagError, QosProfile
from asoc_ros.bag.metadata import build_metadata, FileInfo, TopicInfo, write_metadata
from asoc_ros.bag.reader import log, Scan, scan
from mcap.writer import CompressionType, Writer


def _free_name(path: Path) -> Path:
    """``path``, or ``path.1``, ``path.2``, ...: the first that does not exist."""
    candidate, k = path, 0
    while candidate.exists():
        k += 1
        candidate = path.with_name(f'{path.name}.{k}')
    return candidate


def _write_mcap(out: Path, result: Scan) -> int:
    with open(out, 'wb') as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile='ros2', library='asoc_ros reindex')
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in result.schemas.items()}
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                    schema_ids.get(c.schema_id, 0),
                                                    dict(c.metadata))
                       for cid, c in result.channels.items()}
        count = 0
        for m in result.messages:
            if m.channel_id in channel_ids:
                writer.add_message(channel_ids[m.channel_id], m.log_time, m.data,
                                   m.publish_time, m.sequence)
                count += 1
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    return count


def repair(file: Path, result: Optional[Scan] = None) -> Scan:
    """
    Rewrites a damaged MCAP file as a complete one holding everything readable.

    The output is written beside the original and verified before anything is replaced;
    the original is kept as ``<name>.damaged`` (or ``.damaged.1``, ...).

    :return: The scan of the repaired file.

    :raises BagError: when the repair cannot finish (the original is then untouched).
    """
    file = Path(file)
    result = result or scan(file)
    tmp = file.with_name(file.name + '.repair')
    try:
        written = _write_mcap(tmp, result)
        check = scan(tmp)
        if not check.intact or len(check.messages) != written:
            raise BagError(f'the repaired copy of {file} did not verify')
        os.replace(file, _free_name(file.with_name(file.name + '.damaged')))
        os.replace(tmp, file)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f'cannot repair {file} ({exc.strerror}): the original is untouched; '
                       'free some space and run --reindex again') from exc
    except BagError:
        tmp.unlink(missing_ok=True)
        raise
    return check


def reindex(bag: os.PathLike | str) -> dict:
    """
    Verify every MCAP file of a bag, repair the damaged ones, rebuild the metadata.

    Every chunk is checked, even when the summary is intact; damaged files go through
    :func:`repair` and ``metadata.yaml`` is rebuilt.

    :return: The metadata written.

    :raises BagError: when the directory holds no MCAP file, or a repair cannot finish.
    """
    bag = Path(bag)
    files = sorted(bag.glob('*.mcap'), key=lambda p: (len(p.name), p.name))
    if not files:
        raise BagError(f'{bag} holds no .mcap file to reindex')
    topics: dict[str, TopicInfo] = {}
    file_rows: list[FileInfo] = []
    for file in files:
        try:
            result = scan(file)
        except BagError as exc:
            log.warning(f'{exc}: left out of metadata.yaml')
            continue
        if not result.intact:
            log.warning(result.describe(file) + ': repairing')
            result = repair(file, result)
        for channel in result.channels.values():
            if channel.topic not in topics:
                schema = result.schemas.get(channel.schema_id)
                topics[channel.topic] = TopicInfo(
                    channel.topic, schema.name if schema else '',
                    channel.metadata.get('offered_qos_profiles', QosProfile().to_yaml()),
                    channel.metadata.get('topic_type_hash', ''))
        times = [m.log_time for m in result.messages if m.channel_id in result.channels]
        for m in result.messages:
            channel = result.channels.get(m.channel_id)
            if channel is not None:
                topics[channel.topic].count += 1
        file_rows.append(FileInfo(file.name, min(times) if times else None,
                                  max(times) if times else None, len(times)))
    metadata = build_metadata(list(topics.values()), file_rows)
    try:
        write_metadata(bag, metadata)
    except OSError as exc:
        raise BagError(f'cannot write {bag / "metadata.yaml"} ({exc.strerror}); the .mcap '
                       'files are repaired and readable without it') from exc
    return metadata
