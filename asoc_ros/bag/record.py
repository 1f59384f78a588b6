"""
``ros2 run asoc_ros record``: record topics to a rosbag2-compatible MCAP bag.

    record /joint_states /imu/data -o run1      # explicit topics
    record -a --exclude-regex '/ground_truth/.*'  # everything, less some
    record --reindex run1                       # rebuild metadata.yaml after a crash

Subscriptions are raw (the serialized CDR bytes are written as received, no
deserialize/serialize round trip), with the QoS the publishers offer; the offered profile
and the type hash go into the bag.  Ctrl-C or SIGTERM finalises the bag (summary,
metadata.yaml); after a SIGKILL everything up to the last completed chunk stays readable
and ``--reindex`` rebuilds metadata.yaml.
"""

from __future__ import annotations

import argparse
import datetime
import logging
from pathlib import Path
import re
import signal
import sys
import threading
from typing import Optional, Sequence

from asoc_ros.bag.format import BagError, BagWriter, import_message, QosProfile
from asoc_ros.bag.repair import reindex
from asoc_ros.cli import split_ros_args
from asoc_ros.nodes.lean_executor import LeanExecutor
from asoc_ros.nodes.main import drop_qos_event_handlers, freeze_startup_objects, \
    warm_log_callers
import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

#: Topics every ROS node has; recorded only when named explicitly.
IMPLICIT = {'/rosout', '/parameter_events'}


def offered_qos(node: Node, topic: str) -> QosProfile:
    """Return what the publishers of a topic offer (best effort if any of them is)."""
    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        return QosProfile()
    qos = infos[0].qos_profile
    reliability = 'best_effort' if any(
        i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos) else 'reliable'
    latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
    durability = 'transient_local' if latched else 'volatile'
    history = 'keep_all' if qos.history == HistoryPolicy.KEEP_ALL else 'keep_last'
    return QosProfile(reliability, durability, history, max(int(qos.depth), 1))


class RecorderNode(Node):
    """
    Subscribes (raw) to the selected topics and writes them to a :class:`BagWriter`.

    :param writer: The open bag.
    :param topics: Explicit topic names (recorded once they appear).
    :param all_topics: Record every topic (``-a``), except ``exclude`` and /rosout etc.
    :param exclude: Regular expression of topics not to record.
    :param drain_backlog: Each callback takes its subscription's whole backlog (True), or
        only the one message the executor handed it (False: the baseline of
        ``bench record``).
    :param kwargs: Passed to ``rclpy.node.Node``.
    """

    def __init__(self, writer: BagWriter, topics: Sequence[str] = (), all_topics: bool = False,
                 exclude: Optional[str] = None, drain_backlog: bool = True, **kwargs) -> None:
        super().__init__('recorder', **kwargs)
        self.drain_backlog = drain_backlog
        self.writer = writer
        self.wanted = {t if t.startswith('/') else '/' + t for t in topics}
        self.all_topics = all_topics
        self.exclude = re.compile(exclude) if exclude else None
        self._subs: dict[str, object] = {}
        self._refused: set[str] = set()
        #: Topics with a publisher the recorder's subscription has not matched for two
        #: discovery rounds (an incompatible QoS or type): logged once, until it matches.
        self.unmatched: set[str] = set()
        self._suspect: set[str] = set()
        self._lock = threading.Lock()
        self.failed: Optional[str] = None
        # Wall-clock timers: with use_sim_time a paused (or not yet started) sim would
        # stop discovery, and the bag would miss the run's first messages.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.2, self._discover, clock=steady)
        self.create_timer(0.5, self._flush, clock=steady)
        self._discover()

    def _selected(self, topic: str) -> bool:
        if self.exclude is not None and self.exclude.fullmatch(topic):
            return False
        if topic in self.wanted:
            return True
        return self.all_topics and topic not in IMPLICIT

    def _discover(self) -> None:
        self._check_matched()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._refused or not self._selected(topic):
                continue
            type_name = types[0]
            try:
                cls = import_message(type_name)
                qos = offered_qos(self, topic)
                with self._lock:
                    self.writer.add_topic(topic, type_name, qos)
            except BagError as exc:
                self._refused.add(topic)
                self.get_logger().error(f'not recording {topic}: {exc}')
                continue
            # Keep-all: a reader that falls behind makes a reliable writer resend instead
            # of the reader's history dropping the oldest (a keep-last depth would).
            profile = QoSProfile(
                depth=1000, history=(HistoryPolicy.KEEP_ALL if qos.reliability == 'reliable'
                                     else HistoryPolicy.KEEP_LAST),
                reliability=(ReliabilityPolicy.BEST_EFFORT if qos.reliability == 'best_effort'
                             else ReliabilityPolicy.RELIABLE),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL
                            if qos.durability == 'transient_local' else DurabilityPolicy.VOLATILE))
            # Without rclpy's QoS-event handlers: two waitables per topic that every wake
            # puts in the wait set, for a warning _check_matched gives from the graph.
            self._subs[topic] = self.create_subscription(
                cls, topic, lambda data, info, t=topic: self._on_ready(t, data, info),
                profile, raw=True,
                event_callbacks=SubscriptionEventCallbacks(use_default_callbacks=False))
            self.get_logger().info(f'recording {topic} [{type_name}]')

    def _check_matched(self) -> None:
        # A publisher in the graph that the subscription did not match: its QoS or type is
        # incompatible and nothing of it is recorded.  Discovery matches within a round, so
        # only a gap seen in two rounds in a row counts.
        suspect = {topic for topic, sub in self._subs.items()
                   if sub.get_publisher_count() < self.count_publishers(topic)}
        for topic in sorted((suspect & self._suspect) - self.unmatched):
            self.unmatched.add(topic)
            self.get_logger().warning(
                f'{topic}: {self.count_publishers(topic)} publishers, '
                f'{self._subs[topic].get_publisher_count()} matched; the others offer an '
                'incompatible QoS or type and are not recorded')
        self.unmatched &= suspect
        self._suspect = suspect

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        if self.failed:
            return
        clock = self.get_clock()
        # Receive time: the middleware's stamp, not when this callback (or a drained
        # backlog) got to the message; with use_sim_time the sim's clock instead.
        log_time = clock.now().nanoseconds if getattr(clock, 'ros_time_is_active', False) \
            else info.get('received_timestamp') or clock.now().nanoseconds
        publish_time = info.get('source_timestamp') or log_time
        sequence = info.get('publication_sequence_number')
        try:
            with self._lock:
                self.writer.write(topic, data, log_time, publish_time,
                                  sequence if sequence is not None and sequence < 2**63 else None)
        except BagError as exc:
            # Full disk, say: stop writing, keep what is there.  The node's owner says
            # so (record's main prints one line and exits 1).
            self.failed = str(exc)

    def _on_ready(self, topic: str, data: bytes, info: dict) -> None:
        self._on_message(topic, data, info)
        if self.drain_backlog:
            self.drain(topic)

    def drain(self, topic: str) -> int:
        """
        Take every message waiting on a topic's subscription and write it; return how many.

        The executor hands a callback one message per wake-up; taking the topic's whole
        backlog straight from its handle is what lets the recorder keep up with 10 000+
        messages per second.  Only the topic whose callback ran is drained: a graph's
        dozens of topics each get a message or two per wake, and trying every one of them
        cost more than the messages (6 takes per message recorded, measured in a bringup
        run).
        """
        sub, taken = self._subs[topic], 0
        while not self.failed:
            with sub.handle:
                result = sub.handle.take_message(sub.msg_type, True)
            if result is None:
                break
            self._on_message(topic, result[0], result[1])
            taken += 1
        return taken

    def spin(self, executor, should_stop) -> None:
        """Run the recorder until ``should_stop()`` (checked at least every 10 ms)."""
        while not should_stop():
            executor.spin_once(timeout_sec=0.01)

    def _flush(self) -> None:
        with self._lock:
            self.writer.flush()

    @property
    def topics(self) -> list[str]:
        return sorted(self._subs)


def default_name() -> str:
    """rosbag2's default bag name: ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros record``."""
    parser = argparse.ArgumentParser(prog='record', description=__doc__.split('\n')[0])
    parser.add_argument('topics', nargs='*', help='topics to record')
    parser.add_argument('-a', '--all', action='store_true', help='record every topic')
    parser.add_argument('-e', '--exclude-regex', default=None, help='topics not to record')
    parser.add_argument('-o', '--output', type=Path, default=None, help='bag directory')
    parser.add_argument('-b', '--max-bag-size', type=int, default=0,
                        help='split files at this many bytes (0 = never)')
    parser.add_argument('-d', '--max-bag-duration', type=float, default=0.0,
                        help='split files after this many seconds (0 = never)')
    parser.add_argument('--use-sim-time', action='store_true', help='log times from /clock')
    parser.add_argument('--duration', type=float, default=0.0,
                        help='stop after this many seconds of wall time (0 = until Ctrl-C)')
    parser.add_argument('--reindex', type=Path, metavar='BAG', default=None,
                        help='rebuild BAG/metadata.yaml from its MCAP files and exit')
    parser.add_argument('--executor', choices=('lean', 'rclpy'), default='lean',
                        help='lean keeps its wait set (asoc_ros/nodes/lean_executor.py), '
                             "rclpy is rclpy's SingleThreadedExecutor (default lean)")
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    logging.basicConfig(format='record: %(message)s')
    if args.reindex is not None:
        try:
            meta = reindex(args.reindex)
        except (BagError, OSError) as exc:
            print(f'record: {exc}', file=sys.stderr)
            return 2
        info = meta['rosbag2_bagfile_information']
        print(f'reindexed {args.reindex}: {info["message_count"]} messages on '
              f'{len(info["topics_with_message_count"])} topics')
        return 0
    if not args.topics and not args.all:
        parser.error('name topics to record, or -a for all')
    if args.max_bag_size < 0 or args.max_bag_duration < 0 or args.duration < 0:
        parser.error('sizes and durations must be >= 0')
    try:
        re.compile(args.exclude_regex or '')
    except re.error as exc:
        parser.error(f'--exclude-regex: {exc}')
    # SIGINT and SIGTERM set a flag the spin loop checks, instead of rclpy's handlers or a
    # KeyboardInterrupt raised wherever Python happens to be: a write cut in half would
    # leave a message counted but not stored, or a chunk half built.
    stop = threading.Event()
    try:
        rclpy.init(args=['record', *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        print(f'record: cannot start: {str(exc).splitlines()[0]}', file=sys.stderr)
        return 2
    try:
        writer = BagWriter(args.output or Path(default_name()), max_bytes=args.max_bag_size,
                           max_duration_ns=int(args.max_bag_duration * 1e9))
    except BagError as exc:
        print(f'record: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    node = None
    failed: Optional[str] = None
    try:
        node = RecorderNode(writer, args.topics, args.all, args.exclude_regex,
                            parameter_overrides=[rclpy.parameter.Parameter(
                                'use_sim_time', value=args.use_sim_time)])
        # A wake costs the recorder one wait set for all its subscriptions: rclpy's
        # executor builds it anew every time, the lean one keeps it.
        executor = LeanExecutor() if args.executor == 'lean' else SingleThreadedExecutor()
        drop_qos_event_handlers(node)  # its publishers' (/rosout ...), as run_node does
        executor.add_node(node)
        warm_log_callers()
        freeze_startup_objects()
        end = node.get_clock().now().nanoseconds + int(args.duration * 1e9)
        # A write failure (a full disk) ends the recording at once: nothing more can be
        # kept, and a recorder that lingers would only hide it.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
        node.spin(executor, lambda: stop.is_set() or not rclpy.ok() or node.failed is not None
                  or (args.duration > 0 and node.get_clock().now().nanoseconds >= end))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, rclpy.exceptions.ROSInterruptException, RCLError,
            rclpy.exceptions.ParameterException) as exc:
        failed = f'cannot start: {str(exc).splitlines()[0]}'
    finally:
        if node is not None:
            failed = failed or node.failed
            node.destroy_node()
        rclpy.try_shutdown()
    if node is None:
        writer.discard()  # a failed start leaves nothing behind
        print(f'record: {failed}', file=sys.stderr)
        return 1
    try:
        writer.close()
    except BagError as exc:
        failed = failed or str(exc)
    info = writer.metadata()['rosbag2_bagfile_information']
    if failed or writer.failed:
        print(f'record: stopped: {writer.failed or failed}; the {info["message_count"]} '
              f'messages written before are in {writer.path} up to its last complete chunk '
              f'(`record --reindex {writer.path}` makes them readable)', file=sys.stderr)
        return 1
    print(f'record: wrote {info["message_count"]} messages on '
          f'{len(info["topics_with_message_count"])} topics to {writer.path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
