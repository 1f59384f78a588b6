"""
Replay over DDS: a recorded run played into freshly started nodes.

Estimator, odometry and controller nodes; their wheel commands are compared with the
recorded ones by stamp.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
import threading
import time
from typing import Sequence

from asoc_ros.bag.format import BagError, import_message
from asoc_ros.bag.player import has_publish_times, PlayerNode, select
from asoc_ros.bag.reader import BagMessage, read_messages
from asoc_ros.bag.regression import make_node, REGRESSION_NODES
from asoc_ros.nodes.controller import is_watchdog, WHEELS
from asoc_ros.nodes.journal import parse_journal
from geometry_msgs.msg import TwistStamped
import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray, UInt64MultiArray
from std_srvs.srv import Trigger

CMD_OUT = '/controller/cmd_vel_out'


@dataclasses.dataclass
class LiveComparison:
    """
    Wheel commands of live nodes fed a replayed bag, against the recorded ones.

    Commands are paired by the joint_states stamp they were computed from (the
    controller's ``~/cmd_vel_out`` carries it).

    :ivar recorded: Wheel commands in the bag.
    :ivar live: Wheel commands the live controller published.
    :ivar compared: Stamps present in both.
    :ivar exact: Compared commands equal to 1e-9 rad/s in every wheel.
    :ivar p50_abs: Median of the per-command largest wheel speed difference, rad/s.
    :ivar p99_abs: Its 99th percentile, rad/s.
    :ivar max_abs: Largest wheel speed difference, rad/s.
    """

    recorded: int
    live: int
    compared: int
    exact: int
    p50_abs: float
    p99_abs: float
    max_abs: float

    def summary(self) -> str:
        return (f'replayed over DDS into live nodes: {self.compared} of {self.recorded} '
                f'recorded wheel commands compared ({self.live} published), {self.exact} '
                f'equal to 1e-9 rad/s; per-command largest |diff| p50 {self.p50_abs:.3g}, '
                f'p99 {self.p99_abs:.3g}, max {self.max_abs:.3g} rad/s')


def commands_by_stamp(cmd_out: Sequence, wheels: Sequence) -> dict[int, np.ndarray]:
    """
    Pair the k-th ``~/cmd_vel_out`` with the k-th wheel command (same update).

    The watchdog's zeros have no ``cmd_vel_out`` and are left out.
    """
    wheels = [w for w in wheels if not is_watchdog(w)]
    return {m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec: np.asarray(w.data)
            for m, w in zip(cmd_out, wheels)}


def compare_commands(recorded: dict[int, np.ndarray],
                     live: dict[int, np.ndarray]) -> LiveComparison:
    """Per stamp, the largest wheel speed difference (see :class:`LiveComparison`)."""
    common = sorted(set(recorded) & set(live))
    diffs = np.array([float(np.max(np.abs(recorded[s] - live[s]))) for s in common])
    return LiveComparison(len(recorded), len(live), len(common),
                          int(np.sum(diffs <= 1e-9)) if common else 0,
                          *((float(np.percentile(diffs, 50)), float(np.percentile(diffs, 99)),
                             float(diffs.max())) if common else (math.inf,) * 3))


def journal_timed(messages: Sequence[BagMessage], timing: str = 'log') -> list[BagMessage]:
    """
    Return the messages, each input re-timed to just before its trigger.

    The trigger is the one the input was first taken with (by the input journals), so a
    player puts every input where the recording's nodes took it rather than where the
    recorder happened to log it (or its publisher sent it).  ``timing`` names the time
    re-timed (:data:`asoc_ros.bag.player.TIMINGS`: ``log_time`` or ``publish_time``).
    Messages no journal names keep their times.
    """
    field = f'{timing}_time'
    by_topic: dict[str, dict[int, BagMessage]] = {}
    for m in messages:
        by_topic.setdefault(m.topic, {})[m.sequence] = m
    before: dict[tuple[str, int], int] = {}  # (topic, seq) -> new time
    for name in REGRESSION_NODES:
        last: dict[str, int] = {}
        for jm in sorted(by_topic.get(f'/{name}/input_journal', {}).values(),
                         key=lambda m: m.sequence):
            trigger, inputs, *_ = parse_journal(deserialize_message(jm.data, UInt64MultiArray))
            trigger_msg = by_topic.get(trigger[0], {}).get(trigger[1])
            if trigger_msg is None:
                continue
            t = getattr(trigger_msg, field) - 1000  # 1 us before the trigger
            for topic, seq in inputs:
                for q in range(last.get(topic, 0) + 1, seq + 1):
                    before[(topic, q)] = min(before.get((topic, q), t), t)
                last[topic] = max(last.get(topic, 0), seq)
    return [dataclasses.replace(m, **{field: before[(m.topic, m.sequence)]})
            if (m.topic, m.sequence) in before else m for m in messages]


def replay_live(bag: Path | str, ros_args: Sequence[str] = (), rate: float = 1.0,
                timeout: float = 300.0, journal_timing: bool = True,
                timing: str = 'auto') -> LiveComparison:
    """
    Replay a bag's sensor and command topics over DDS into fresh nodes.

    Estimator, odometry and controller nodes are started anew (one executor thread each,
    as separate processes would have); their wheel commands are compared with the recorded
    ones.

    Paced by the publish times where the bag has them (``timing`` ``'auto'``, else ``'log'``
    or ``'publish'``; see :class:`asoc_ros.bag.player.PlayerNode`): in a CI run whose
    recorder fell behind, the log times' bursts overflowed the live
    nodes' queues and only 778 of 1 088 recorded commands had a live answer.  With
    ``journal_timing`` each input is played just before the trigger the recording's node
    took it with (:func:`journal_timed`); otherwise at its recorded time.

    :raises BagError: for an unreadable bag, or one without wheel commands.
    """
    messages = list(read_messages(bag))
    by_topic: dict[str, list[BagMessage]] = {}
    for m in messages:
        by_topic.setdefault(m.topic, []).append(m)
    if WHEELS not in by_topic or CMD_OUT not in by_topic:
        raise BagError(f'{bag} has no {WHEELS} and {CMD_OUT} to compare with')

    def decoded(topic):
        ms = sorted(by_topic[topic], key=lambda m: m.sequence)
        cls = import_message(ms[0].type_name)
        return [deserialize_message(m.data, cls) for m in ms]

    recorded = commands_by_stamp(decoded(CMD_OUT), decoded(WHEELS))
    context = Context()
    rclpy.init(context=context, args=['replay_live', *ros_args])
    nodes, executors, threads = [], [], []
    try:
        # Live nodes on sim time with no /clock: their ROS clock stays unset, so they run
        # on the recorded sensor stamps alone (as offline).  The recorder's log times are
        # no clock to check stamps against: they lag whenever the recorder drained a
        # backlog before it took the /clock message that came with it.
        nodes.extend(make_node(name, context, use_sim_time=True) for name in REGRESSION_NODES)
        produced = {p.topic_name for n in nodes for p in n.publishers}
        inputs = sorted({s.topic_name for n in nodes for s in n.subscriptions
                         if s.topic_name not in produced | {'/clock', '/parameter_events'}})
        got: dict[str, list] = {WHEELS: [], CMD_OUT: []}
        probe = rclpy.create_node('replay_live_probe', context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        probe.create_subscription(Float64MultiArray, WHEELS, got[WHEELS].append, qos)
        probe.create_subscription(TwistStamped, CMD_OUT, got[CMD_OUT].append, qos)
        if timing == 'auto':
            timing = 'publish' if has_publish_times(select(messages, topics=inputs)) else 'log'
        played = journal_timed(messages, timing) if journal_timing else messages
        player = PlayerNode(select(played, topics=inputs), rate=rate, start_paused=True,
                            timing=timing, context=context)
        nodes += [probe, player]
        for node in nodes:
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            thread = threading.Thread(target=executor.spin, daemon=True)
            thread.start()
            executors.append(executor)
            threads.append(thread)
        # Every consumer matched on every input, and the probe on the controller's output,
        # before the first message goes out.
        controller = nodes[REGRESSION_NODES.index('controller')]
        consumers = {t: sum(s.topic_name == t for n in nodes[:len(REGRESSION_NODES)]
                            for s in n.subscriptions) for t in inputs}
        publishers = [p for p in player.publishers if p.topic_name in inputs]
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not (
                all(p.get_subscription_count() >= consumers[p.topic_name] for p in publishers)
                and controller.pub_wheels.get_subscription_count() > 0
                and controller.pub_out.get_subscription_count() > 0):
            time.sleep(0.05)
        client = probe.create_client(Trigger, '/replay/resume')
        if not client.wait_for_service(timeout_sec=10.0):
            raise BagError('the player did not offer ~/resume')
        client.call_async(Trigger.Request())
        player.done.wait(timeout=timeout)
        # Until the nodes have said everything: the updates' cmd_vel_out stops growing
        # (the watchdog's zeros, which go on once joint states stop, have none).
        last, deadline = -1, time.monotonic() + 30.0
        while len(got[CMD_OUT]) != last and time.monotonic() < deadline:
            last = len(got[CMD_OUT])
            time.sleep(0.5)
        live = commands_by_stamp(list(got[CMD_OUT]), list(got[WHEELS]))
    finally:
        for executor in executors:
            executor.shutdown(timeout_sec=2.0)
        for thread in threads:
            thread.join(timeout=5.0)
        for node in nodes:
            node.destroy_node()
        context.try_shutdown()
    return compare_commands(recorded, live)
