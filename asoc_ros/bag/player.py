"""
Play bag messages onto topics with their recorded timing and QoS.

The player node, used by ``replay`` and by the DDS replay of
:mod:`asoc_ros.bag.live_replay`.
"""

from __future__ import annotations

import re
import threading
import time
from typing import Optional, Sequence

from asoc_ros.bag.format import BagError, import_message
from asoc_ros.bag.reader import BagMessage
from asoc_ros.nodes.messages import throttled
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger


def select(messages: Sequence[BagMessage], topics: Sequence[str] = (),
           exclude: Optional[str] = None, start_offset: float = 0.0) -> list[BagMessage]:
    """Filter and time-orders messages (pure, for the player and for offline replay)."""
    pattern = re.compile(exclude) if exclude else None
    keep = [m for m in messages if (not topics or m.topic in topics)
            and not (pattern and pattern.fullmatch(m.topic))]
    keep.sort(key=lambda m: m.log_time)
    if keep and start_offset > 0:
        first = keep[0].log_time + int(start_offset * 1e9)
        keep = [m for m in keep if m.log_time >= first]
    return keep


def wait_until(wall_target: float, stop: Optional[threading.Event] = None) -> bool:
    """
    Wait for ``time.perf_counter()`` to reach ``wall_target``.

    Sleeps in 1 ms steps, then spins (yielding the GIL) for the last 2 ms, since a sleep
    can overshoot by a scheduler tick.  Returns False when ``stop`` was set first.
    """
    while stop is None or not stop.is_set():
        now = time.perf_counter()
        if now >= wall_target:
            return True
        time.sleep(min(wall_target - now, 0.001) if wall_target - now > 0.002 else 0.0)
    return False


#: What a player paces by: the recorder's receive time (rosbag2's default), or each
#: message's publish (send) time.
TIMINGS = ('log', 'publish')


def has_publish_times(messages: Sequence[BagMessage]) -> bool:
    """
    Return True when every message carries a publish time of its own.

    A recorder that got no source timestamp writes the log time there instead (ours does,
    as rosbag2 did before it recorded send times); paced by those, a player would mix the
    sender's clock with the recorder's, which may be sim time.
    """
    return bool(messages) and all(m.publish_time != m.log_time for m in messages)


def timing_error(messages: Sequence[BagMessage], timing: str, clock_hz: float = 0.0) -> str:
    """Return why ``messages`` cannot be played with ``timing`` (and /clock), or ''."""
    if timing not in TIMINGS:
        return f'timing must be one of {TIMINGS}, got {timing!r}'
    if timing == 'publish' and clock_hz > 0:
        return "/clock is the bag's log time: not with publish timing"
    if timing == 'publish' and messages and not has_publish_times(messages):
        return ('some messages have no publish time of their own (the recorder wrote their '
                'log time there): play them by log time')
    return ''


class PlayerNode(Node):
    """
    Publishes bag messages on their (remapped) topics with the recorded timing.

    ``timing='log'`` paces by the time the recorder logged each message, as ``ros2 bag
    play`` does.  A recorder that fell behind (a slow machine, a full queue) logged its
    backlog in bursts, and a burst played back overflows its subscribers' queues.
    ``timing='publish'`` paces by each message's publish time (the DDS source timestamp
    the recorder kept): the publishers' own timing, what the recorded nodes received
    modulo transport.  The two are different clocks (the log time may be sim time), so
    /clock is only offered with the log time.

    :param messages: Messages (see :func:`select`), played in the order of ``timing``.
    :param rate: Playback speed factor (> 0).
    :param loop: Start over at the end.
    :param remap: Topic renames, old -> new.
    :param clock_hz: Publish /clock with bag time at this rate (0 = no clock).
    :param start_paused: Wait for ``~/resume``.
    :param timing: One of :data:`TIMINGS`.
    :param kwargs: Passed to ``rclpy.node.Node``.

    :raises ValueError: for a rate <= 0, an unknown timing, or publish timing with /clock
        or without publish times (:func:`has_publish_times`).
    """

    def __init__(self, messages: Sequence[BagMessage], rate: float = 1.0, loop: bool = False,
                 remap: Optional[dict] = None, clock_hz: float = 0.0,
                 start_paused: bool = False, timing: str = 'log', **kwargs) -> None:
        if not rate > 0:
            raise ValueError(f'rate must be > 0, got {rate}')
        why = timing_error(messages, timing, clock_hz)
        if why:
            raise ValueError(why)
        super().__init__('replay', **kwargs)
        self._time = (lambda m: m.log_time) if timing == 'log' else (lambda m: m.publish_time)
        self.messages = sorted(messages, key=self._time)
        self.rate, self.loop = rate, loop
        self.remap = remap or {}
        self._bag_publishers = {}
        for m in self.messages:
            if m.topic in self._bag_publishers:
                continue
            try:
                cls = import_message(m.type_name)
            except BagError as exc:
                self.get_logger().error(f'not replaying {m.topic}: {exc}')
                self._bag_publishers[m.topic] = None
                continue
            q = m.qos
            profile = QoSProfile(
                depth=q.depth, history=HistoryPolicy.KEEP_LAST,
                reliability=(ReliabilityPolicy.BEST_EFFORT if q.reliability == 'best_effort'
                             else ReliabilityPolicy.RELIABLE),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL if q.durability == 'transient_local'
                            else DurabilityPolicy.VOLATILE))
            self._bag_publishers[m.topic] = self.create_publisher(
                cls, self.remap.get(m.topic, m.topic), profile)
        self.clock_pub = self.create_publisher(Clock, '/clock', 10) if clock_hz > 0 else None
        self.clock_period = 1.0 / clock_hz if clock_hz > 0 else 0.0
        self._paused = threading.Event()
        if start_paused:
            self._paused.set()
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.published = 0
        self.lateness_ns: list[int] = []
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, daemon=True)
        self._thread.start()

    def _on_pause(self, request, response):
        self._paused.set()
        response.success, response.message = True, 'paused'
        return response

    def _on_resume(self, request, response):
        self._paused.clear()
        response.success, response.message = True, 'playing'
        return response

    def _wait_until(self, wall_target: float) -> bool:
        return wait_until(wall_target, self._stop)

    def _play(self) -> None:
        if not self.messages:
            self.done.set()
            return
        while self._paused.is_set() and not self._stop.is_set():
            time.sleep(0.01)
        while not self._stop.is_set():
            bag_start = self._time(self.messages[0])
            wall_start = time.perf_counter()
            next_clock = 0.0
            for m in self.messages:
                offset = (self._time(m) - bag_start) / 1e9 / self.rate
                while self.clock_pub is not None and next_clock <= offset:
                    if not self._wait_until(wall_start + next_clock):
                        return
                    stamp = bag_start + int(next_clock * self.rate * 1e9)
                    clock = Clock()
                    clock.clock.sec, clock.clock.nanosec = divmod(stamp, 1_000_000_000)
                    self.clock_pub.publish(clock)
                    next_clock += self.clock_period
                if not self._wait_until(wall_start + offset):
                    return
                if self._paused.is_set():
                    paused_at = time.perf_counter()
                    while self._paused.is_set() and not self._stop.is_set():
                        time.sleep(0.005)
                    wall_start += time.perf_counter() - paused_at
                pub = self._bag_publishers.get(m.topic)
                if pub is None:
                    continue
                self.lateness_ns.append(int((time.perf_counter() - wall_start - offset) * 1e9))
                try:
                    pub.publish(m.data)
                except Exception as exc:  # noqa: BLE001 - shutting down, or a bad record
                    if not self.context.ok():
                        return
                    throttled(self, 'error', f'cannot publish on {m.topic}: {exc}', 1.0)
                    continue
                self.published += 1
            if not self.loop:
                break
        self.done.set()

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        super().destroy_node()


def parse_remaps(items: Sequence[str]) -> dict:
    """``old:=new`` pairs to a dict (ValueError names a bad one)."""
    out = {}
    for item in items:
        if ':=' not in item:
            raise ValueError(f'--remap takes old:=new, got {item!r}')
        old, new = item.split(':=', 1)
        out[old if old.startswith('/') else '/' + old] = new
    return out
