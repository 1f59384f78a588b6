"""
A chunked, indexed MCAP writer with a fast message path (pure Python, no rclpy).

The file it writes is what ``mcap.writer.Writer`` writes with its defaults (zstd chunks,
message and chunk indexes, schemas, channels and statistics repeated in the summary,
summary offsets, CRCs), and its other records are written by ``mcap.records``.  Only the
message path is its own: ``mcap``'s builds a ``Message`` dataclass and writes it field by
field into a ``BytesIO`` (about 40 us a message here, 85 % of the recorder's write cost,
which left it at 0.6-0.8x rosbags' writer, issue 11 item 7).  Here one ``struct.pack``
makes a message's header, and a chunk is a list of byte strings joined once when full.

What a SIGKILL leaves behind is unchanged: the chunks written so far, whole, each with
its message indexes (``record --reindex`` restores the summary).
"""

from __future__ import annotations

from collections import defaultdict
import struct
from typing import Dict, IO, List, Tuple
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex, Schema,
    Statistics, SummaryOffset
)
from mcap.writer import MCAP0_MAGIC
import zstandard

#: A Message record up to its data: opcode, record length, channel id, sequence,
#: log time, publish time (the MCAP spec's field order, little-endian, unpadded).
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
#: A MessageIndex record up to its entries: opcode, length, channel id, entries' bytes.
_INDEX = struct.Struct('<BQHI')


class McapWriter:
    """
    Write MCAP to ``stream`` (binary, positioned at 0).

    The subset of ``mcap``'s Writer API the bag writer uses.

    :param stream: Where to write.
    :param chunk_size: Close a chunk once its records are this many bytes.
    """

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024) -> None:
        self.stream = stream
        self.chunk_size = chunk_size
        self._schemas: Dict[int, Schema] = {}
        self._channels: Dict[int, Channel] = {}
        self._counts: Dict[int, int] = defaultdict(int)
        self._chunk_indexes: List[ChunkIndex] = []
        self._metadata_indexes: List[MetadataIndex] = []
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._parts: List[bytes] = []  # the records of the open chunk
        self._length = 0
        self._index: Dict[int, List[Tuple[int, int]]] = defaultdict(list)
        self._start = self._end = None

    def _add_record(self, record) -> None:
        data = _encoded(record)
        self._parts.append(data)
        self._length += len(data)

    def start(self, profile: str = '', library: str = '') -> None:
        self.stream.write(MCAP0_MAGIC)
        self._write(Header(profile, library))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._add_record(schema)  # in the chunk, before any message that needs it
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: Dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, schema_id=schema_id,
                          message_encoding=message_encoding, metadata=metadata)
        self._channels[channel.id] = channel
        self._add_record(channel)
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Add one message to the open chunk (the hot path: kept short on purpose)."""
        offset = self._length
        self._parts.append(_MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data),
                                         channel_id, sequence, log_time, publish_time))
        self._parts.append(data)
        self._length = offset + _MESSAGE.size + len(data)
        self._index[channel_id].append((log_time, offset))
        self._counts[channel_id] += 1
        if self._start is None:
            self._start = self._end = log_time
        elif log_time > self._end:
            self._end = log_time
        elif log_time < self._start:
            self._start = log_time
        if self._length > self.chunk_size:
            self._finish_chunk()

    def add_metadata(self, name: str, data: Dict[str, str]) -> None:
        offset = self.stream.tell()
        length = self._write(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def _write(self, record) -> int:
        data = _encoded(record)
        self.stream.write(data)
        return len(data)

    def _finish_chunk(self) -> None:
        if not self._index:
            return  # no message yet: schemas and channels wait for the next chunk
        records = b''.join(self._parts)
        compressed = zstandard.compress(records)
        offset = self.stream.tell()
        length = self._write(Chunk(compression='zstd', data=compressed,
                                   message_start_time=self._start, message_end_time=self._end,
                                   uncompressed_crc=zlib.crc32(records),
                                   uncompressed_size=len(records)))
        index_offsets, at = {}, offset + length
        for channel_id, entries in self._index.items():
            flat = [value for entry in entries for value in entry]
            body = struct.pack(f'<{len(flat)}Q', *flat)
            index_offsets[channel_id] = at
            self.stream.write(_INDEX.pack(Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id,
                                          len(body)))
            self.stream.write(body)
            at += _INDEX.size + len(body)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=self._start, message_end_time=self._end,
            chunk_start_offset=offset, chunk_length=length,
            message_index_offsets=index_offsets, message_index_length=at - offset - length,
            compression='zstd', compressed_size=len(compressed),
            uncompressed_size=len(records)))
        self._new_chunk()

    def finish(self) -> None:
        """Write the last chunk, the summary and the footer (the stream stays open)."""
        self._finish_chunk()
        self._write(DataEnd(0))
        summary_start = self.stream.tell()
        builder, offsets = RecordBuilder(), []
        chunks = self._chunk_indexes
        statistics = Statistics(
            message_count=sum(self._counts.values()), schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=0,
            metadata_count=len(self._metadata_indexes), chunk_count=len(chunks),
            message_start_time=min((c.message_start_time for c in chunks), default=0),
            message_end_time=max((c.message_end_time for c in chunks), default=0),
            channel_message_counts=dict(self._counts))
        groups = ((Opcode.SCHEMA, self._schemas.values()),
                  (Opcode.CHANNEL, self._channels.values()),
                  (Opcode.STATISTICS, [statistics]), (Opcode.CHUNK_INDEX, chunks),
                  (Opcode.ATTACHMENT_INDEX, []), (Opcode.METADATA_INDEX, self._metadata_indexes))
        for opcode, records in groups:
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=builder.count - start))
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        # The footer's CRC covers the summary and the footer's fields before the CRC.
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                     summary_offset_start), zlib.crc32(summary))
        self.stream.write(summary)
        self._write(Footer(summary_start=summary_start,
                           summary_offset_start=summary_offset_start, summary_crc=crc))
        self.stream.write(MCAP0_MAGIC)


def _encoded(record) -> bytes:
    """Return one MCAP record as bytes, as ``mcap.records`` encodes it."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()
