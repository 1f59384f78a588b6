"""The bag writer's MCAP writer: the same bytes as the ``mcap`` package's Writer (tier 1)."""
import io
import random

from asoc_ros.bag.mcap_writer import McapWriter
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
import pytest

pytestmark = pytest.mark.unit


def write(writer, seed, messages):
    """Feed ``writer`` two schemas, three channels, ``messages`` messages and a metadata."""
    rng = random.Random(seed)
    writer.start(profile='ros2', library='asoc_ros')
    a = writer.register_schema(name='pkg/msg/A', encoding='ros2msg', data=b'float64 x')
    b = writer.register_schema(name='pkg/msg/B', encoding='ros2msg', data=b'string s')
    channels = [writer.register_channel(topic=f'/t{k}', message_encoding='cdr',
                                        schema_id=(a, b)[k % 2], metadata={'k': str(k)})
                for k in range(3)]
    for i in range(messages):
        # Log times a little out of order now and then, as a recorder's backlogs are.
        log_time = 10**18 + i * 10**6 + rng.randrange(-3 * 10**6, 3 * 10**6)
        writer.add_message(channel_id=rng.choice(channels), log_time=log_time,
                           data=rng.randbytes(rng.randrange(0, 600)),
                           publish_time=log_time - 5000, sequence=i)
    writer.add_metadata('rosbag2', {'serialized_metadata': 'x: 1', 'ros_distro': 'jazzy'})
    writer.finish()


@pytest.mark.parametrize('messages', [0, 1, 500, 5000])
def test_the_file_is_byte_for_byte_what_mcaps_writer_writes(messages):
    theirs, ours = io.BytesIO(), io.BytesIO()
    write(Writer(theirs, chunk_size=64 * 1024, compression=CompressionType.ZSTD), 7, messages)
    write(McapWriter(ours, chunk_size=64 * 1024), 7, messages)
    assert len(ours.getvalue()) == len(theirs.getvalue())
    assert ours.getvalue() == theirs.getvalue()


def test_mcaps_reader_finds_every_message_through_the_indexes():
    out = io.BytesIO()
    write(McapWriter(out, chunk_size=16 * 1024), 3, 2000)
    out.seek(0)
    reader = make_reader(out)
    summary = reader.get_summary()
    assert summary.statistics.message_count == 2000
    assert len(summary.chunk_indexes) > 10
    # Read through the chunk and message indexes, in log-time order.
    times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
    assert len(times) == 2000 and times == sorted(times)
    assert sum(summary.statistics.channel_message_counts.values()) == 2000
