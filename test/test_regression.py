"""
Replay as regression: input journals, re-timing, and the offline harness's errors.

The full round trip (a recorded bringup run reproduced bit for bit offline, and closely
over DDS) is in test_bringup_e2e.py; these are the parts, on small made-up inputs.
"""
import dataclasses
import threading

from asoc_ros.bag.format import BagError, BagWriter, QosProfile
from asoc_ros.bag.live_replay import compare_commands, journal_timed
from asoc_ros.bag.player import has_publish_times
from asoc_ros.bag.reader import BagMessage
from asoc_ros.bag.regression import numeric_values, regress
from asoc_ros.nodes.journal import InputJournal
from conftest import Spinner, wait_for
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, UInt64MultiArray

pytestmark = pytest.mark.node


def journal_msg(entries):
    msg = UInt64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=label, size=1, stride=1) for label, _ in entries]
    msg.data = [seq for _, seq in entries]
    return msg


def bag_message(topic, type_name, msg, log_time, sequence):
    return BagMessage(topic, type_name, serialize_message(msg), log_time, log_time,
                      QosProfile(), sequence)


def test_journal_names_the_publication_sequence_numbers_a_node_took(ros_context):
    import rclpy
    node = rclpy.create_node('journaled', context=ros_context)
    journal = InputJournal(node, enabled=True)
    taken = []
    journal.subscribe(Float64MultiArray, '/jr_input', taken.append, 10)
    journal.subscribe(JointState, '/jr_trigger', taken.append, 10, trigger=True)
    entries, lock = [], threading.Lock()
    probe = rclpy.create_node('probe', context=ros_context)

    def keep(msg):
        with lock:
            entries.append(msg)
    probe.create_subscription(UInt64MultiArray, '/journaled/input_journal', keep, 100)
    pub_in = probe.create_publisher(Float64MultiArray, '/jr_input', 10)
    pub_trig = probe.create_publisher(JointState, '/jr_trigger', 10)
    spinner = Spinner(ros_context, node, probe)
    try:
        assert wait_for(lambda: pub_in.get_subscription_count() and
                        pub_trig.get_subscription_count() and
                        node.count_subscribers('/journaled/input_journal'))
        for _ in range(3):
            pub_in.publish(Float64MultiArray(data=[1.0]))
        assert wait_for(lambda: len(taken) == 3)
        pub_trig.publish(JointState())
        assert wait_for(lambda: len(entries) == 1)
        pub_in.publish(Float64MultiArray(data=[2.0]))
        assert wait_for(lambda: len(taken) == 5)
        pub_trig.publish(JointState())
        assert wait_for(lambda: len(entries) == 2)
    finally:
        spinner.stop()
    labels = [d.label for d in entries[0].layout.dim]
    assert labels == ['input:/jr_input', 'trigger:/jr_trigger']
    assert list(entries[0].data) == [3, 1]  # the third input, the first trigger
    assert list(entries[1].data) == [4, 2]


def test_journal_off_means_plain_subscriptions_and_no_topic(ros_context):
    import rclpy
    node = rclpy.create_node('plain', context=ros_context)
    journal = InputJournal(node, enabled=False)
    sub = journal.subscribe(JointState, '/x', lambda m: None, 10, trigger=True)
    assert sub.topic_name == '/x'
    assert not any(p.topic_name.endswith('input_journal') for p in node.publishers)
    node.destroy_node()


def test_controller_refuses_a_journal_on_the_timer(ros_context):
    from asoc_ros.nodes.controller import ControllerNode
    with pytest.raises(ValueError, match='trigger: joint_states'):
        ControllerNode(context=ros_context, parameter_overrides=[
            Parameter('publish_input_journal', value=True)])


def test_journal_timed_puts_each_input_just_before_the_trigger_that_took_it():
    js = 'sensor_msgs/msg/JointState'
    messages = [
        bag_message('/joint_states', js, JointState(), 100_000, 1),
        bag_message('/joint_states', js, JointState(), 200_000, 2),
        # logged after joint 2, but the controller took it with joint 2
        bag_message('/cmd_vel', 'std_msgs/msg/Float64MultiArray',
                    Float64MultiArray(data=[1.0]), 250_000, 1),
        bag_message('/controller/input_journal', 'std_msgs/msg/UInt64MultiArray',
                    journal_msg([('input:/cmd_vel', 0), ('trigger:/joint_states', 1)]),
                    110_000, 1),
        bag_message('/controller/input_journal', 'std_msgs/msg/UInt64MultiArray',
                    journal_msg([('input:/cmd_vel', 1), ('trigger:/joint_states', 2)]),
                    260_000, 2),
    ]
    timed = {(m.topic, m.sequence): m.log_time for m in journal_timed(messages)}
    assert timed[('/cmd_vel', 1)] == 200_000 - 1000
    assert timed[('/joint_states', 1)] == 100_000  # untouched


def write_bag(path, messages):
    """Write ``BagMessage`` s as they are (times, sequence numbers, QoS) to a new bag."""
    writer = BagWriter(path)
    for m in messages:
        if m.topic not in writer.topics:
            writer.add_topic(m.topic, m.type_name, m.qos)
        writer.write(m.topic, m.data, m.log_time, m.publish_time, m.sequence)
    writer.close()
    return path


def test_a_journal_naming_a_message_missing_from_the_bag_is_a_clear_error(tmp_path):
    write_bag(tmp_path / 'cut', [
        bag_message('/joint_states', 'sensor_msgs/msg/JointState', JointState(), 1000, 7),
        bag_message('/terrain_estimator/input_journal', 'std_msgs/msg/UInt64MultiArray',
                    journal_msg([('trigger:/joint_states', 5)]), 2000, 1)])
    with pytest.raises(BagError, match=r'message #5 of /joint_states, which is not in the bag'):
        regress(tmp_path / 'cut', nodes=['terrain_estimator'])


def test_two_publishers_on_one_topic_cannot_be_told_apart(tmp_path):
    write_bag(tmp_path / 'two', [
        bag_message('/joint_states', 'sensor_msgs/msg/JointState', JointState(), 1000, 1),
        bag_message('/joint_states', 'sensor_msgs/msg/JointState', JointState(), 1500, 1),
        bag_message('/terrain_estimator/input_journal', 'std_msgs/msg/UInt64MultiArray',
                    journal_msg([('trigger:/joint_states', 1)]), 2000, 1)])
    with pytest.raises(BagError, match='two publishers'):
        regress(tmp_path / 'two', nodes=['terrain_estimator'])


def test_numeric_values_flattens_nested_messages_and_skips_text():
    msg = JointState(name=['a', 'b'], position=[1.0, 2.0], velocity=[3.0], effort=[])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 4, 5
    msg.header.frame_id = 'base'
    assert numeric_values(msg) == [4.0, 5.0, 1.0, 2.0, 3.0]


def test_compare_commands_pairs_by_stamp_and_measures_the_gap():
    import numpy as np
    recorded = {1: np.array([1.0, 2.0]), 2: np.array([1.0, 2.0]), 3: np.array([0.0, 0.0])}
    live = {2: np.array([1.0, 2.5]), 3: np.array([0.0, 0.0]), 4: np.array([9.0, 9.0])}
    c = compare_commands(recorded, live)
    assert (c.recorded, c.live, c.compared, c.exact) == (3, 3, 2, 1)
    assert c.max_abs == pytest.approx(0.5)
    assert c.p50_abs == pytest.approx(0.25)


def test_caught_publications_are_snapshots_of_a_reused_message():
    """A node that fills one message object again and again: each publish is kept as sent."""
    from asoc_ros.bag.regression import _Replayed
    from std_msgs.msg import Float64MultiArray
    from asoc_ros.cdr_write import encode
    from asoc_ros.nodes import views
    store = []
    publish = _Replayed._catcher(store, Float64MultiArray)
    msg = Float64MultiArray()
    for value in (1.0, 2.0):
        msg.data = [value, -value]
        publish(msg)
    # A view is published as its bytes (asoc_ros/cdr_write.py): kept as the message.
    view = views.message(Float64MultiArray)
    view.data = [3.0, -3.0]
    publish(encode('std_msgs/msg/Float64MultiArray', view))
    assert [list(m.data) for m in store] == [[1.0, -1.0], [2.0, -2.0], [3.0, -3.0]]
    assert all(type(m) is Float64MultiArray for m in store)


def test_a_player_by_publish_time_undoes_a_recorders_bursts(ros_context):
    from asoc_ros.bag.player import PlayerNode
    js = 'sensor_msgs/msg/JointState'
    # A recorder that fell behind logged three joint states at once, the last two in
    # the order it happened to take them; their publishers sent them 10 ms apart.
    messages = [bag_message('/joint_states', js, JointState(), 500_000_000, seq)
                for seq in (1, 3, 2)]
    messages = [dataclasses.replace(m, publish_time=10_000_000 * m.sequence) for m in messages]
    player = PlayerNode(messages, timing='publish', start_paused=True, context=ros_context)
    try:
        assert [m.sequence for m in player.messages] == [1, 2, 3]
    finally:
        player.destroy_node()
    with pytest.raises(ValueError, match='not with publish timing'):
        PlayerNode(messages, timing='publish', clock_hz=100.0, context=ros_context)
    with pytest.raises(ValueError, match='timing must be one of'):
        PlayerNode(messages, timing='wall', context=ros_context)
    # A message whose publish time is its log time has none of its own: no mixed clocks.
    without = [*messages, bag_message('/joint_states', js, JointState(), 600_000_000, 4)]
    assert has_publish_times(messages) and not has_publish_times(without)
    with pytest.raises(ValueError, match='no publish time of their own'):
        PlayerNode(without, timing='publish', context=ros_context)
    # The journal's re-timing moves the time that is played.
    journal = bag_message('/controller/input_journal', 'std_msgs/msg/UInt64MultiArray',
                          journal_msg([('input:/cmd_vel', 1), ('trigger:/joint_states', 2)]),
                          600_000_000, 1)
    command = dataclasses.replace(bag_message(
        '/cmd_vel', 'std_msgs/msg/Float64MultiArray', Float64MultiArray(data=[1.0]),
        500_000_000, 1), publish_time=25_000_000)
    played = journal_timed([*messages, command, journal], 'publish')
    timed = {(m.topic, m.sequence): m for m in played}
    assert timed[('/cmd_vel', 1)].publish_time == 20_000_000 - 1000
    assert timed[('/cmd_vel', 1)].log_time == 500_000_000
