"""
Replay as regression: a recorded run through the same node code, offline.

``replay BAG --offline`` builds the terrain estimator, the odometry and the controller --
the very node classes ``ros2 run`` starts -- on a private context, never spins them, and
calls their subscription callbacks with the recorded messages; what they publish is caught
and compared with what the bag recorded on the same topics.  No DDS timing is involved, so
a run recorded by ``bringup --record`` is reproduced to floating-point noise (in practice
bit for bit).

Order.  Each node's output depends on the order it took its inputs in, which a recorder in
another process cannot see.  The nodes therefore publish ``~/input_journal``
(:class:`asoc_ros.nodes.journal.InputJournal`): after every trigger callback, the DDS
publication sequence number of the last message taken on each input.  The recorder keeps
those numbers in the MCAP ``sequence`` field, so here each node is given exactly the
messages it took, in its order: the non-trigger inputs of an interval in receive order, then
the trigger.  Topics one of these nodes publishes (``terrain_inclination``, ``odom``) are
not taken from the bag but from the reproduced node (a chain: estimator -> odometry ->
controller), and both versions are compared.  A bag without journals is fed in log-time
order instead, with recorded intermediate topics; the report says which mode ran.

Clocks.  The controller also ages its inputs on the steady clock, its watchdog runs on it,
and it checks stamps against its ROS clock.  Its journal holds both clocks at each input's
last take, which the replay gives back to it; a watchdog stop (labelled zeros on the
wheel topic, numbered among the updates) is replayed at its place among the updates, since
it resets the acceleration limit the next updates start from.  A run in which the process
stalled is then reproduced too (before, a CI run with 11 watchdog stops matched 721 of
1 088 commands).

The nodes must start with the bag (``bringup --record`` holds the sim until the recorder
listens), and get the run's parameters (``--ros-args --params-file`` the
``parameters.yaml`` bringup writes).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional, Sequence

from asoc_ros.bag.format import BagError, import_message
from asoc_ros.bag.reader import BagMessage, read_messages
from asoc_ros.bag.regression_report import (  # noqa: F401 - numeric_values: part of the API
    numeric_values, RegressionReport, TopicResult
)
from asoc_ros.nodes.controller import is_watchdog, WHEELS
from asoc_ros.nodes.journal import JournalEntry, parse_journal
from asoc_ros.safety import Clocks
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, UInt64MultiArray

#: The nodes replayed, in dependency order (each only consumes the ones before it).
REGRESSION_NODES = ('terrain_estimator', 'odometry', 'controller')
#: Outputs not compared (text, or a journal of the run itself).
NOT_COMPARED = ('/diagnostics', '/rosout', '/parameter_events')


def _node_class(name: str):
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.odometry import OdometryNode
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    return {'controller': ControllerNode, 'odometry': OdometryNode,
            'terrain_estimator': TerrainEstimatorNode}[name]


def make_node(name: str, context: Context, clocks: Optional[Clocks] = None,
              use_sim_time: bool = False):
    """
    Return one of :data:`REGRESSION_NODES` as a replay runs it.

    No journal of its own, and the controller triggered by joint_states (what a journal
    implies).  ``clocks`` replaces the controller's ROS and steady clocks (offline, nothing
    spins: recorded time).
    """
    overrides = [Parameter('publish_input_journal', value=False),
                 Parameter('use_sim_time', value=use_sim_time)]
    kwargs = {}
    if name == 'odometry':
        # /tf has a second publisher (the state publisher) that sequence numbers cannot
        # tell apart, and the odometry's transforms say what its compared odom says.
        overrides.append(Parameter('publish_tf', value=False))
    if name == 'controller':
        overrides.append(Parameter('trigger', value='joint_states'))
        kwargs['clocks'] = clocks
    return _node_class(name)(context=context, parameter_overrides=overrides, **kwargs)


class _Replayed:
    """One node on the private context: its callbacks by topic, its publications caught."""

    def __init__(self, name: str, context: Context, clocks: Clocks) -> None:
        self.name = name
        self.node = make_node(name, context, clocks)
        self.callbacks: dict[str, list] = {}
        for sub in self.node.subscriptions:
            if sub.topic_name not in ('/clock', '/parameter_events'):
                self.callbacks.setdefault(sub.topic_name, []).append((sub.msg_type, sub.callback))
        self.outputs: dict[str, list] = {}
        for pub in self.node.publishers:
            topic = pub.topic_name
            if topic in NOT_COMPARED:
                continue
            self.outputs[topic] = []
            pub.publish = self._catcher(self.outputs[topic], pub.msg_type)
        self.journal: list[JournalEntry] = []
        self.done = 0
        self.watchdog_stops = 0  # replayed, among the outputs on WHEELS
        self.delivered: dict[str, int] = {}

    @staticmethod
    def _catcher(store: list, msg_type):
        # Caught, never sent, but taken as publish takes it: serialised at the call.  A
        # node may fill one message object again and again (the controller does), so
        # keeping the object would keep only its last contents.  What a node publishes as
        # bytes (asoc_ros/cdr_write.py) is kept as the message the bytes hold.
        def catch(msg) -> None:
            data = msg if isinstance(msg, bytes) else serialize_message(msg)
            store.append(deserialize_message(data, msg_type))
        return catch

    def deliver(self, topic: str, msg) -> None:
        for msg_type, callback in self.callbacks.get(topic, ()):
            callback(msg)


class OfflineReplay:
    """
    Feeds a recorded run through the estimator, odometry and controller node code.

    :param messages: The bag's messages.
    :param ros_args: ROS arguments for the private context (``--ros-args --params-file F``).
    :param nodes: Which of :data:`REGRESSION_NODES` to replay (default: those with a journal
        in the bag, or all three).

    :raises BagError: when the bag cannot be replayed (a journal names a message that is not in
        it, two publishers share a topic, ...).
    """

    def __init__(self, messages: Sequence[BagMessage], ros_args: Sequence[str] = (),
                 nodes: Optional[Sequence[str]] = None) -> None:
        self.notes: list[str] = []
        self.by_topic: dict[str, list[BagMessage]] = {}
        for m in sorted(messages, key=lambda m: m.log_time):
            self.by_topic.setdefault(m.topic, []).append(m)
        # In the order the node published them: a recorder that fell behind logged some late.
        journals = {n: sorted(self.by_topic.get(f'/{n}/input_journal', []),
                              key=lambda m: m.sequence) for n in REGRESSION_NODES}
        self.mode = 'input journals' if any(journals.values()) else 'log order (no journals)'
        if nodes is None:
            nodes = [n for n in REGRESSION_NODES if journals[n]] or list(REGRESSION_NODES)
        unknown = set(nodes) - set(REGRESSION_NODES)
        if unknown:
            raise BagError(f'cannot replay {sorted(unknown)}: only {REGRESSION_NODES}')
        self.context = Context()
        rclpy.init(context=self.context, args=['replay_offline', *ros_args])
        self.replayed: dict[str, _Replayed] = {}
        # The nodes' clocks read what the node's journal says they read when it took the
        # message being delivered; without journaled clocks, its log time (the recorder's
        # receive time, sim time), as close as such a bag gets.
        self.now = 0.0
        self.steady = 0.0
        clocks = Clocks(ros=lambda: self.now, steady=lambda: self.steady)
        try:
            for name in REGRESSION_NODES:
                if name in nodes:
                    self.replayed[name] = _Replayed(name, self.context, clocks)
        except Exception:
            self.close()
            raise
        self.producer = {topic: r for r in self.replayed.values() for topic in r.outputs}
        for name, r in self.replayed.items():
            for m in journals[name]:
                r.journal.append(parse_journal(deserialize_message(m.data, UInt64MultiArray)))
            if journals[name] and journals[name][0].sequence != 1:
                self.notes.append(f'{name}: the bag starts at its computation '
                                  f'#{journals[name][0].sequence}, not #1: its state before '
                                  'is unknown, so its outputs are not expected to match')
        self._by_seq: dict[str, dict[int, BagMessage]] = {}
        self._stops = self._watchdog_stops() if 'controller' in self.replayed else {}

    def _watchdog_stops(self) -> dict[int, int]:
        """Watchdog stops by how many update commands came before them."""
        stops: dict[int, int] = {}
        updates = 0
        for m in sorted(self.by_topic.get(WHEELS, []), key=lambda m: m.sequence):
            if is_watchdog(deserialize_message(m.data, Float64MultiArray)):
                stops[updates] = stops.get(updates, 0) + 1
            else:
                updates += 1
        return stops

    # ------------------------------------------------------------------ inputs

    def _recorded(self, topic: str, seq: int):
        table = self._by_seq.get(topic)
        if table is None:
            table = {}
            for m in self.by_topic.get(topic, []):
                if m.sequence in table:
                    raise BagError(f'{topic}: two messages with sequence {m.sequence} (two '
                                   'publishers?): the journal cannot tell them apart')
                table[m.sequence] = m
            self._by_seq[topic] = table
        m = table.get(seq & 0xFFFFFFFF)
        if m is None:
            raise BagError(f'a journal names message #{seq} of {topic}, which is not in the '
                           'bag (recording started late or lost messages)')
        return m

    def _input(self, topic: str, seq: int):
        """Message ``seq`` of ``topic``: reproduced if one of our nodes publishes it."""
        producer = self.producer.get(topic)
        if producer is None:
            m = self._recorded(topic, seq)
            return m.log_time, deserialize_message(m.data, import_message(m.type_name))
        while len(producer.outputs[topic]) < seq and producer.done < len(producer.journal):
            self._step(producer)
        if len(producer.outputs[topic]) < seq:
            raise BagError(f'{producer.name} reproduced only {len(producer.outputs[topic])} '
                           f'messages on {topic}, a journal names #{seq}')
        return self._recorded(topic, seq).log_time, producer.outputs[topic][seq - 1]

    def _step(self, r: _Replayed) -> None:
        trigger, inputs, steady, ros = r.journal[r.done]
        r.done += 1
        if self._stops:
            self._replay_watchdog(r)
        pending = []
        for topic, seq in inputs:
            for s in range(r.delivered.get(topic, 0) + 1, seq + 1):
                log_time, msg = self._input(topic, s)
                pending.append((log_time, topic, msg))
            r.delivered[topic] = max(seq, r.delivered.get(topic, 0))
        pending.sort(key=lambda item: item[0])
        for log_time, topic, msg in pending:
            self._deliver(r, topic, msg, log_time, steady, ros)
        log_time, msg = self._input(*trigger)
        r.delivered[trigger[0]] = trigger[1]
        self._deliver(r, trigger[0], msg, log_time, steady, ros)

    def _deliver(self, r: _Replayed, topic: str, msg, log_time: int, steady: dict,
                 ros: dict) -> None:
        # Every message on a topic in one interval gets the clocks of the last one taken:
        # the node keeps only the last.  Without journaled clocks (an older bag, or a node
        # that decides on its messages alone): the log time.
        self.now = ros.get(topic, log_time * 1e-9)
        self.steady = steady.get(topic, log_time * 1e-9)
        r.deliver(topic, msg)

    def _replay_watchdog(self, r: _Replayed) -> None:
        """Replay the watchdog stops recorded before the update this step may send."""
        if r.name != 'controller':
            return
        for _ in range(self._stops.pop(len(r.outputs[WHEELS]) - r.watchdog_stops, 0)):
            r.node.watchdog_stop()
            r.watchdog_stops += 1

    # ------------------------------------------------------------------ run

    def run(self) -> RegressionReport:
        """Replays everything and compares; the report says what matched."""
        if self.mode.startswith('input'):
            entries = sorted(((m.log_time, name)
                              for name in self.replayed
                              for m in self.by_topic.get(f'/{name}/input_journal', [])))
            for _, name in entries:
                r = self.replayed[name]
                if r.done < len(r.journal):
                    self._step(r)
        else:
            self.notes.append('no input journals: inputs fed in log-time order, which is '
                              'not the order the nodes took them; small differences expected')
            stream = sorted((m for t, ms in self.by_topic.items() for m in ms
                             if any(t in r.callbacks for r in self.replayed.values())),
                            key=lambda m: m.log_time)
            for m in stream:
                msg = deserialize_message(m.data, import_message(m.type_name))
                self.now = m.log_time * 1e-9
                for r in self.replayed.values():
                    r.deliver(m.topic, msg)
        return self._compare()

    def _compare(self) -> RegressionReport:
        results = []
        for topic, producer in sorted(self.producer.items()):
            recorded = sorted(self.by_topic.get(topic, []), key=lambda m: m.sequence)
            reproduced = producer.outputs[topic]
            if not recorded:
                continue
            journal = self.by_topic.get(f'/{producer.name}/input_journal')
            if journal:
                # A node publishes its outputs, then its journal entry: a recording that
                # ends between the two holds outputs of a computation it has no entry
                # for.  They are the recording's cut, not the node's: not compared.
                last = max(m.publish_time for m in journal)
                cut = [m for m in recorded if m.publish_time > last]
                if cut:
                    recorded = [m for m in recorded if m.publish_time <= last]
                    self.notes.append(f'{topic}: {len(cut)} output(s) published after the '
                                      f'last recorded journal entry of {producer.name} (the '
                                      'recording ended between them) not compared')
            identical, worst = 0, 0.0
            cls = import_message(recorded[0].type_name)
            recorded = [deserialize_message(rec.data, cls) for rec in recorded]
            if topic == WHEELS:  # the watchdog's zeros came from the steady clock, not a message
                watchdog = sum(map(is_watchdog, recorded))
                replayed = sum(map(is_watchdog, reproduced))
                recorded = [m for m in recorded if not is_watchdog(m)]
                reproduced = [m for m in reproduced if not is_watchdog(m)]
                if watchdog:
                    self.notes.append(f'{watchdog} watchdog zero commands in the bag (no '
                                      'joint_states for joint_state_timeout), '
                                      f'{replayed} replayed at their place among the '
                                      'updates (they reset the acceleration limit), not '
                                      'compared')
            for rec_msg, out in zip(recorded, reproduced):
                # Re-serialized, so alignment padding (whatever bytes the C serializer
                # left there) does not count as a difference.
                if serialize_message(out) == serialize_message(rec_msg):
                    identical += 1
                    continue
                a = np.asarray(numeric_values(out))
                b = np.asarray(numeric_values(rec_msg))
                worst = max(worst, float(np.max(np.abs(a - b))) if a.shape == b.shape
                            and a.size else math.inf)
            results.append(TopicResult(topic, len(recorded), len(reproduced), identical, worst))
        return RegressionReport(self.mode, results, self.notes,
                                {name: r.done for name, r in self.replayed.items()})

    def close(self) -> None:
        for r in getattr(self, 'replayed', {}).values():
            r.node.destroy_node()
        self.context.try_shutdown()


def regress(bag: Path | str, ros_args: Sequence[str] = (),
            nodes: Optional[Sequence[str]] = None) -> RegressionReport:
    """
    Offline replay of a bag (see the module docstring).

    :raises BagError: for an unreadable bag, or one that cannot be replayed.
    """
    replay = OfflineReplay(list(read_messages(bag)), ros_args, nodes)
    try:
        return replay.run()
    finally:
        replay.close()
