"""
Replay as regression of a run in which the controller's process stalled.

A stall is decided on the steady clock, which no message carries: the watchdog's zeros
(joint states late by more than joint_state_timeout) reset the acceleration limit, and a
command older than cmd_vel_timeout on the steady clock stops the wheels however fresh its
stamp.  And a recorder that fell behind logs messages at its own, later, clock, against
which their stamps look old.  A controller is recorded here offline -- its journal on,
its callbacks called with the sequence numbers a DDS reader would get, its clocks ours --
through two stalls and a lagging recorder, and the offline replay must give every command
bit for bit.  Each mechanism is also taken
out of the bag once, and the replay must then say the run is not reproduced: the checks
above could not pass without it.
"""
import dataclasses

from asoc_ros.bag.format import QosProfile
from asoc_ros.bag.reader import BagMessage
from asoc_ros.bag.regression import regress
from asoc_ros.nodes.controller import ControllerNode, is_watchdog, WHEELS
from asoc_ros.robot_description import JointNames
from asoc_ros.safety import Clocks
from geometry_msgs.msg import Twist
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, UInt64MultiArray
from test_regression import write_bag

pytestmark = pytest.mark.node

STEP_NS = 10_000_000
WATCHDOG_STALL_AT, COMMAND_STALL_AT, STEPS = 40, 70, 110
RECORDER_BEHIND = range(85, 100)  # steps the recorder logged 0.7 s late


def type_name(msg) -> str:
    return f'{type(msg).__module__.split(".")[0]}/msg/{type(msg).__name__}'


class Recording:
    """A journaled controller driven by hand; every message in and out kept as a bag's."""

    def __init__(self, context) -> None:
        self.t_ns, self.steady, self.lag_ns = 0, 1000.0, 0
        clocks = Clocks(ros=lambda: self.t_ns * 1e-9, steady=lambda: self.steady)
        self.node = ControllerNode(context=context, clocks=clocks, parameter_overrides=[
            Parameter('publish_input_journal', value=True),
            Parameter('trigger', value='joint_states')])
        self.subs = {s.topic_name: s for s in self.node.subscriptions}
        self.sequence: dict[str, int] = {}
        self.messages: list[BagMessage] = []
        for pub in self.node.publishers:
            pub.publish = self._recorder(pub)

    def _keep(self, topic: str, msg) -> int:
        seq = self.sequence[topic] = self.sequence.get(topic, 0) + 1
        log_time = self.t_ns + self.lag_ns
        self.messages.append(BagMessage(topic, type_name(msg), serialize_message(msg),
                                        log_time, log_time, QosProfile(), seq))
        return seq

    def _recorder(self, pub):
        def keep(msg):
            if isinstance(msg, bytes):  # a view the node wrote as bytes (cdr_write)
                msg = deserialize_message(msg, pub.msg_type)
            return self._keep(pub.topic_name, msg)
        return keep

    def take(self, topic: str, msg) -> None:
        """Publish the message and have the controller take it at the steady time now."""
        seq = self._keep(topic, msg)
        self.subs[topic].callback(msg, {'publication_sequence_number': seq})

    def joints(self) -> JointState:
        msg = JointState(name=JointNames(4).joint_states, position=[0.0] * 8 + [0.3] * 8,
                         velocity=[0.0] * 16, effort=[0.0] * 16)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.t_ns, 1_000_000_000)
        return msg

    def run(self) -> None:
        command = Twist()
        command.linear.x, command.angular.z = 1.2, 0.4
        for k in range(STEPS):
            self.t_ns = k * STEP_NS
            self.steady += 0.01
            self.lag_ns = 700_000_000 if k in RECORDER_BEHIND else 0
            if k == WATCHDOG_STALL_AT:  # no joint states for 0.31 s: two watchdog stops
                for _ in range(3):  # at 0.11 (not yet), 0.21 and 0.31 s
                    self.steady += 0.1
                    self.node.watchdog()
            self.take('/cmd_vel', command)
            if k == COMMAND_STALL_AT:  # stalled 0.6 s after taking the command: a third
                self.steady += 0.6
                self.node.watchdog()
            self.take('/joint_states', self.joints())


@pytest.fixture
def recorded(ros_context):
    recording = Recording(ros_context)
    recording.run()
    recording.node.destroy_node()
    return recording.messages


def wheels(messages):
    return [deserialize_message(m.data, Float64MultiArray) for m in messages
            if m.topic == WHEELS]


def test_the_recording_holds_both_stalls(recorded):
    commands = wheels(recorded)
    stops = [i for i, m in enumerate(commands) if is_watchdog(m)]
    assert len(stops) == 3, stops
    updates = [m for m in commands if not is_watchdog(m)]
    assert len(updates) == STEPS
    # The command stall: the controller stopped on a command fresh by its stamp.
    assert not any(updates[COMMAND_STALL_AT].data)
    assert any(updates[COMMAND_STALL_AT - 1].data)


def test_a_run_with_stalls_is_reproduced_bit_for_bit(recorded, tmp_path):
    write_bag(tmp_path / 'bag', recorded)
    report = regress(tmp_path / 'bag', nodes=['controller'])
    assert report.ok(0.0), report.summary()
    wheels_result = report.result(WHEELS)
    assert wheels_result.identical == wheels_result.recorded == STEPS, report.summary()
    assert report.result('/controller/cmd_vel_out').identical == STEPS, report.summary()
    assert any('3 watchdog zero commands in the bag' in n and '3 replayed' in n
               for n in report.notes), report.notes


def test_without_the_watchdog_stops_the_replay_fails(recorded, tmp_path):
    kept = [m for m in recorded if not (m.topic == WHEELS and is_watchdog(
        deserialize_message(m.data, Float64MultiArray)))]
    write_bag(tmp_path / 'bag', kept)
    report = regress(tmp_path / 'bag', nodes=['controller'])
    assert not report.ok(0.0), report.summary()
    assert report.result(WHEELS).identical < STEPS - 5, report.summary()


@pytest.mark.parametrize('clock', ['steady', 'ros'])
def test_without_the_journaled_clocks_the_replay_fails(recorded, tmp_path, clock):
    def without(m: BagMessage) -> BagMessage:
        if not m.topic.endswith('/input_journal'):
            return m
        msg = deserialize_message(m.data, UInt64MultiArray)
        keep = [i for i, d in enumerate(msg.layout.dim) if not d.label.startswith(clock + ':')]
        assert len(keep) < len(msg.layout.dim)  # it was there
        data = list(msg.data)
        msg.layout.dim = [msg.layout.dim[i] for i in keep]
        msg.data = [data[i] for i in keep]
        return dataclasses.replace(m, data=serialize_message(msg))
    write_bag(tmp_path / 'bag', [without(m) for m in recorded])
    report = regress(tmp_path / 'bag', nodes=['controller'])
    assert not report.ok(0.0), report.summary()
