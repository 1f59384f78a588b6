"""rosbag2-compatible MCAP bags: written here, read back by two independent readers."""
from pathlib import Path
import threading
import time

from asoc_ros.bag import replay as replay_cli
from asoc_ros.bag.format import BagError, BagWriter, QosProfile, SEPARATOR
from asoc_ros.bag.reader import read_messages
from asoc_ros.bag.record import RecorderNode
from asoc_ros.bag.repair import reindex
from conftest import Spinner, wait_for
from geometry_msgs.msg import Twist
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
import yaml

pytestmark = pytest.mark.node


def joint_state(i):
    return JointState(name=['a', 'b'], position=[0.1 * i, 2.0], velocity=[1.0, 2.0],
                      effort=[0.5, 0.25])


def write_sample(path, n=200, **kwargs):
    writer = BagWriter(path, **kwargs)
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    writer.add_topic('/cmd', 'std_msgs/msg/Float64MultiArray',
                     QosProfile(reliability='best_effort', depth=5))
    t0 = 1_700_000_000_000_000_000
    for i in range(n):
        writer.write('/joint_states', serialize_message(joint_state(i)), t0 + i * 10**7,
                     t0 + i * 10**7 - 1000)
        writer.write('/cmd', serialize_message(Float64MultiArray(data=[float(i)] * 8)),
                     t0 + i * 10**7 + 5, t0 + i * 10**7)
    writer.close()
    return writer


def read_both(bag: Path):
    """Count per topic from rosbags (checks hashes vs metadata.yaml) and mcap_ros2."""
    with AnyReader([bag]) as reader:
        # Topics that were subscribed but got no message are listed with count 0.
        counts = {c.topic: c.msgcount for c in reader.connections if c.msgcount}
        types = {c.topic: c.msgtype for c in reader.connections}
        decoded = sum(1 for c, _, raw in reader.messages()
                      if reader.deserialize(raw, c.msgtype) is not None)
    mcap_counts = {}
    for file in sorted(bag.glob('*.mcap')):
        for m in read_ros2_messages(str(file)):
            mcap_counts[m.channel.topic] = mcap_counts.get(m.channel.topic, 0) + 1
    return counts, types, decoded, mcap_counts


def test_written_bag_reads_back_in_rosbags_and_mcap_ros2(tmp_path):
    bag = tmp_path / 'run'
    write_sample(bag)
    counts, types, decoded, mcap_counts = read_both(bag)
    assert counts == mcap_counts == {'/joint_states': 200, '/cmd': 200}
    assert types == {'/joint_states': 'sensor_msgs/msg/JointState',
                     '/cmd': 'std_msgs/msg/Float64MultiArray'}
    assert decoded == 400
    last = list(read_ros2_messages(str(bag / 'run_0.mcap')))[-1].ros_msg
    assert list(last.data) == [199.0] * 8


def test_layout_is_the_one_rosbag2_jazzy_writes(tmp_path):
    bag = tmp_path / 'run'
    write_sample(bag, n=10)
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy' and info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == 20 and info['files'][0]['message_count'] == 20
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    js = topics['/joint_states']['topic_metadata']
    assert js['type_description_hash'].startswith('RIHS01_')
    qos = yaml.safe_load(topics['/cmd']['topic_metadata']['offered_qos_profiles'])
    assert qos[0]['reliability'] == 'best_effort' and qos[0]['depth'] == 5
    with open(bag / 'run_0.mcap', 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert header.profile == 'ros2'
    assert summary is not None and summary.chunk_indexes
    schema = next(s for s in summary.schemas.values() if s.name == 'sensor_msgs/msg/JointState')
    text = schema.data.decode()
    assert schema.encoding == 'ros2msg'
    assert SEPARATOR + 'MSG: std_msgs/Header\n' in text
    assert SEPARATOR + 'MSG: builtin_interfaces/Time\n' in text
    channel = next(c for c in summary.channels.values() if c.topic == '/joint_states')
    assert channel.message_encoding == 'cdr'
    assert channel.metadata['topic_type_hash'] == js['type_description_hash']
    assert 'offered_qos_profiles' in channel.metadata
    assert [m.name for m in metadata] == ['rosbag2']
    assert chunk_compression(summary) == {'zstd'}


def chunk_compression(summary):
    return {c.compression for c in summary.chunk_indexes}


def test_split_by_size_and_duration(tmp_path):
    by_size = write_sample(tmp_path / 'size', n=400, max_bytes=20_000, chunk_size=4096)
    assert len(by_size.files) > 1
    counts, _, decoded, mcap_counts = read_both(tmp_path / 'size')
    assert counts == mcap_counts == {'/joint_states': 400, '/cmd': 400} and decoded == 800
    by_time = write_sample(tmp_path / 'time', n=300, max_duration_ns=10**9)
    assert len(by_time.files) == 3  # 3 s of log time, 1 s per file


def test_clear_errors_for_bad_output_unknown_types_and_corrupt_bags(tmp_path):
    (tmp_path / 'file').write_text('x')
    with pytest.raises(BagError, match='cannot create'):
        BagWriter(tmp_path / 'file' / 'bag')
    with pytest.raises(BagError, match='already exists'):
        BagWriter(tmp_path)
    writer = BagWriter(tmp_path / 'ok')
    with pytest.raises(BagError, match='unknown message type'):
        writer.add_topic('/x', 'no_such_pkg/msg/Nothing')
    with pytest.raises(BagError, match='not declared'):
        writer.write('/y', b'', 0, 0)
    writer.close()
    corrupt = tmp_path / 'corrupt.mcap'
    # Garbage after the magic, the same in every run: its first byte is no Header opcode
    # (os.urandom made it one in 1 of 256 runs, and the file then read as cut off).
    corrupt.write_bytes(b'\x89MCAP0\r\n\xff' + bytes(range(256)) * 2)
    with pytest.raises(BagError, match='not a readable MCAP'):
        list(read_messages(corrupt))
    assert replay_cli.main([str(corrupt)]) == 2
    assert replay_cli.main([str(tmp_path / 'missing')]) == 2


def test_a_cut_off_bag_keeps_its_complete_chunks_and_reindexes(tmp_path, caplog):
    bag = tmp_path / 'run'
    write_sample(bag, n=2000, chunk_size=16_384)
    data = (bag / 'run_0.mcap').read_bytes()
    (bag / 'run_0.mcap').write_bytes(data[: len(data) // 2])  # a SIGKILL mid-write
    (bag / 'metadata.yaml').unlink()
    with caplog.at_level('WARNING', logger='asoc_ros.bag'):
        survivors = list(read_messages(bag))  # what survived, with one warning
    assert 500 < len(survivors) < 4000
    assert len(caplog.records) == 1 and 'cut off' in caplog.records[0].getMessage()
    meta = reindex(bag)['rosbag2_bagfile_information']
    assert meta['message_count'] == len(survivors)
    assert (bag / 'metadata.yaml').is_file()


class Talker:

    def __init__(self, context):
        import rclpy
        self.node = rclpy.create_node('talker', context=context)
        self.js = self.node.create_publisher(JointState, '/joint_states', 10)
        self.cmd = self.node.create_publisher(Twist, '/cmd_vel', 10)


def test_recorder_node_records_what_was_published(ros_context, tmp_path):
    writer = BagWriter(tmp_path / 'rec')
    recorder = RecorderNode(writer, topics=['/joint_states', 'cmd_vel'], context=ros_context)
    talker = Talker(ros_context)
    spinner = Spinner(ros_context, recorder, talker.node)
    try:
        assert wait_for(lambda: talker.js.get_subscription_count() > 0
                        and talker.cmd.get_subscription_count() > 0, 10.0)
        for i in range(300):
            talker.js.publish(joint_state(i))
            if i % 3 == 0:
                talker.cmd.publish(Twist())
            time.sleep(0.002)
        assert wait_for(lambda: writer.topics['/joint_states'].count == 300
                        and writer.topics['/cmd_vel'].count == 100, 10.0)
    finally:
        spinner.stop()
        writer.close()
    counts, types, decoded, mcap_counts = read_both(tmp_path / 'rec')
    assert counts == mcap_counts == {'/joint_states': 300, '/cmd_vel': 100}
    assert types['/cmd_vel'] == 'geometry_msgs/msg/Twist' and decoded == 400
    times = [m.log_time for m in read_messages(tmp_path / 'rec')]
    assert times == sorted(times)


def test_recorder_says_when_a_publisher_it_cannot_match_joins(ros_context, tmp_path):
    """A best-effort publisher on a topic recorded reliably: one warning, none once it goes."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    writer = BagWriter(tmp_path / 'rec')
    talker = Talker(ros_context)
    recorder = RecorderNode(writer, topics=['/joint_states'], context=ros_context)
    other = rclpy.create_node('best_effort_talker', context=ros_context)
    spinner = Spinner(ros_context, recorder)
    try:
        assert wait_for(lambda: talker.js.get_subscription_count() > 0, 10.0)
        assert all(not sub.event_handlers for sub in recorder.subscriptions)
        # Over two discovery rounds (0.2 s each) a matched publisher is never flagged.
        assert not wait_for(lambda: recorder.unmatched, 0.5)
        lossy = other.create_publisher(
            JointState, '/joint_states',
            QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        assert wait_for(lambda: recorder.unmatched == {'/joint_states'}, 10.0)
        other.destroy_publisher(lossy)
        assert wait_for(lambda: recorder.unmatched == set(), 10.0)
    finally:
        spinner.stop()
        other.destroy_node()
        writer.close()


def test_player_publishes_everything_in_order_with_remap(ros_context, tmp_path):
    write_sample(tmp_path / 'run', n=100)
    from asoc_ros.bag.player import PlayerNode, select
    import rclpy
    listener = rclpy.create_node('listener', context=ros_context)
    got = []
    lock = threading.Lock()
    listener.create_subscription(JointState, '/renamed',
                                 lambda m: got.append(m.position[0]), 200)
    messages = select(list(read_messages(tmp_path / 'run')), topics=['/joint_states'])
    spinner = Spinner(ros_context, listener)
    player = None
    try:
        player = PlayerNode(messages, rate=4.0, remap={'/joint_states': '/renamed'},
                            start_paused=True, context=ros_context)
        pub = player._bag_publishers['/joint_states']
        assert wait_for(lambda: pub.get_subscription_count() > 0, 10.0)
        player._paused.clear()
        assert wait_for(player.done.is_set, 20.0)
        with lock:
            assert wait_for(lambda: len(got) == 100, 5.0), len(got)
        np.testing.assert_allclose(got, 0.1 * np.arange(100))
        assert player.published == 100
    finally:
        if player is not None:
            player.destroy_node()
        spinner.stop()


def test_replay_relatches_transient_local_topics_for_late_subscribers(ros_context, tmp_path):
    from asoc_ros.bag.player import PlayerNode
    from asoc_ros.nodes.messages import LATCHED
    from geometry_msgs.msg import TransformStamped
    import rclpy
    from tf2_msgs.msg import TFMessage
    writer = BagWriter(tmp_path / 'latched')
    writer.add_topic('/tf_static', 'tf2_msgs/msg/TFMessage',
                     QosProfile(durability='transient_local', depth=1))
    static = TFMessage(transforms=[TransformStamped(child_frame_id='asoc_1_carriage')])
    static.transforms[0].header.frame_id = 'base_link'
    writer.write('/tf_static', serialize_message(static), 1_700_000_000_000_000_000,
                 1_700_000_000_000_000_000)
    writer.close()
    player = PlayerNode(list(read_messages(tmp_path / 'latched')), context=ros_context)
    listener = rclpy.create_node('late_listener', context=ros_context)
    spinner = Spinner(ros_context, player, listener)
    got = []
    try:
        assert wait_for(player.done.is_set, 20.0)
        # Subscribed after the bag finished playing: only a re-latched topic reaches it.
        listener.create_subscription(TFMessage, '/tf_static', got.append, LATCHED)
        assert wait_for(lambda: got, 10.0)
        assert got[0].transforms[0].child_frame_id == 'asoc_1_carriage'
    finally:
        spinner.stop()
        player.destroy_node()
        listener.destroy_node()


def test_a_full_disk_is_a_clear_error_and_the_recorder_stops_cleanly(tmp_path, monkeypatch):
    import builtins

    import asoc_ros.bag.format as fmt
    real_open = builtins.open

    def full_disk(path, mode='r', *args, **kwargs):
        # Every bag file lands on /dev/full, where each write fails with ENOSPC.
        return real_open('/dev/full', mode, *args, **kwargs) if 'w' in mode and \
            str(path).endswith('.mcap') else real_open(path, mode, *args, **kwargs)
    monkeypatch.setattr(fmt, 'open', full_disk, raising=False)
    writer = BagWriter(tmp_path / 'full', chunk_size=1024)
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    data = serialize_message(joint_state(1))
    with pytest.raises(BagError, match='No space left'):
        for i in range(10_000):
            writer.write('/joint_states', data, i, i)
            writer.flush()

    class Logger:
        errors = []

        def error(self, text, **kwargs):
            self.errors.append(text)
    recorder = RecorderNode.__new__(RecorderNode)  # just its message path, no ROS
    recorder.writer, recorder.failed = writer, None
    recorder._lock = threading.Lock()
    recorder.get_logger = lambda: Logger()
    recorder.get_clock = lambda: type('C', (), {'now': lambda self: type(
        'T', (), {'nanoseconds': 5})()})()
    for _ in range(3):
        recorder._on_message('/joint_states', data, {'source_timestamp': 1})
    assert recorder.failed and 'No space left' in recorder.failed
    assert Logger.errors == []  # the recorder's owner says it, once (record: exit 1)
    with pytest.raises(BagError, match='--reindex'):
        writer.close()  # says what is kept, never a traceback


def test_a_write_cut_short_is_not_counted(tmp_path):
    """
    metadata.yaml never names a message the file lacks.

    An exception inside a write (a signal, a full disk) leaves the counts as they were.
    """
    writer = BagWriter(tmp_path / 'cut')
    writer.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    data = serialize_message(joint_state(1))
    writer.write('/joint_states', data, 1, 1)
    real = writer._writer.add_message

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt  # what SIGINT raises wherever Python happens to be
    writer._writer.add_message = interrupted
    with pytest.raises(KeyboardInterrupt):
        writer.write('/joint_states', data, 2, 2)
    writer._writer.add_message = real
    writer.write('/joint_states', data, 3, 3)
    writer.close()
    info = writer.metadata()['rosbag2_bagfile_information']
    assert info['message_count'] == 2 == len(list(read_messages(tmp_path / 'cut')))
