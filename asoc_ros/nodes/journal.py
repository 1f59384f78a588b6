"""
Input journals: which input messages each computation of a node took.

Replay as regression (:mod:`asoc_ros.bag.regression`) feeds them back in that order.
"""

from __future__ import annotations

from typing import Callable, NamedTuple, Optional

from asoc_ros.nodes import views
from asoc_ros.safety import Clocks
from rclpy.node import Node
from rclpy.qos import QoSProfile
from std_msgs.msg import MultiArrayDimension, UInt64MultiArray


class InputJournal:
    """
    Says, on ``~/input_journal``, which input messages a node had taken when it ran.

    Replay as regression (:mod:`asoc_ros.bag.regression`) has to feed a node its inputs in
    the order the node took them.  A recorder in another process sees the same samples
    but not that order (two topics arriving together are taken in the executor's order,
    not the wire's).  So the node tells: after every callback of its *trigger* topic (the
    one that makes it compute), it publishes a ``std_msgs/UInt64MultiArray`` whose
    dimensions are labelled ``trigger:<topic>`` or ``input:<topic>`` and whose data are the
    DDS publication sequence numbers of the last message taken on each.  The recorder
    stores the same numbers in the MCAP ``sequence`` field, so an offline replay can give
    the node exactly those messages in that order.  Costs one small message per trigger.

    A node whose decisions also depend on its clocks (the controller ages its inputs on
    the steady clock, so a stalled process stops the wheels, and checks stamps against
    its ROS clock) passes them: each entry then also holds, labelled ``steady:<topic>``
    and ``ros:<topic>``, the two clocks in ns when the last message on each topic was
    taken, which no recorder can see either (its log time is its own clock).

    A node that holds a trigger's computation until another input comes (the odometry
    waits for the IMU sample of its joint state's stamp) calls :meth:`defer` in the
    trigger's callback and :meth:`computed` once it has computed: the entry then comes at
    the computation, with what was taken by then, so a replay gives the node its trigger
    after those inputs.

    :param node: The node.
    :param enabled: Publish the journal (parameter ``publish_input_journal``); when False the
        subscriptions are plain ones.
    :param clocks: The node's clocks, journaled when given.
    """

    TOPIC = '~/input_journal'

    def __init__(self, node: Node, enabled: bool, clocks: Optional[Clocks] = None) -> None:
        self.node = node
        self.enabled = enabled
        self._clocks = clocks
        self._labels: list[str] = []
        self._seq: list[int] = []
        self._steady: list[int] = []  # ns at the last take, per topic
        self._ros: list[int] = []
        self._dims: Optional[list] = None  # the layout, built once per set of topics
        self._trigger_slot = 0
        self._held: Optional[int] = None  # the deferred trigger's sequence number
        self._deferring = False  # the running trigger callback deferred its computation
        self._pub = node.create_publisher(UInt64MultiArray, self.TOPIC, QoSProfile(depth=100)) \
            if enabled else None

    def subscribe(self, msg_type, topic: str, callback: Callable, qos, trigger: bool = False):
        """
        Subscribe (:func:`asoc_ros.nodes.views.subscribe`) and keep the journal.

        With ``trigger``, this topic's callbacks are the node's computations.
        """
        if not self.enabled:
            return views.subscribe(self.node, msg_type, topic, callback, qos)
        slot = len(self._seq)
        if trigger:
            self._trigger_slot = slot
        name = self.node.resolve_topic_name(topic)
        self._labels.append(f'{"trigger" if trigger else "input"}:{name}')
        self._seq.append(0)
        self._steady.append(0)
        self._ros.append(0)
        self._dims = None

        def journaled(msg, info) -> None:
            seq = info.get('publication_sequence_number')
            self._seq[slot] = seq if seq is not None else 0
            if self._clocks is not None:
                self._steady[slot] = max(0, round(self._clocks.steady() * 1e9))
                self._ros[slot] = max(0, round(self._clocks.ros() * 1e9))
            callback(msg)
            if trigger:
                if self._deferring:
                    self._deferring = False
                else:
                    self._publish()

        return views.subscribe(self.node, msg_type, topic, journaled, qos, with_info=True)

    def defer(self) -> None:
        """Say, in the trigger's callback, that its computation comes later."""
        if self.enabled:
            self._held, self._deferring = self._seq[self._trigger_slot], True

    def computed(self) -> None:
        """Publish the entry of the deferred computation that has just run."""
        if not self.enabled or self._held is None:
            return
        slot = self._trigger_slot
        # A later trigger may be in its callback (it flushed this one): its number back after.
        current, self._seq[slot] = self._seq[slot], self._held
        self._publish()
        self._seq[slot], self._held = current, None

    def _publish(self) -> None:
        if self._dims is None:
            labels = list(self._labels)
            if self._clocks is not None:
                topics = [label.split(':', 1)[1] for label in self._labels]
                labels += [f'steady:{t}' for t in topics] + [f'ros:{t}' for t in topics]
            self._dims = [MultiArrayDimension(label=label, size=1, stride=1)
                          for label in labels]
        msg = UInt64MultiArray()
        msg.layout.dim = self._dims  # serialised at publish: sharing the list is safe
        msg.data = self._seq + self._steady + self._ros if self._clocks is not None \
            else list(self._seq)
        self._pub.publish(msg)


class JournalEntry(NamedTuple):
    """
    One ``~/input_journal`` message.

    :ivar trigger: (trigger topic, sequence number).
    :ivar inputs: [(input topic, sequence number of the last message taken), ...].
    :ivar steady: Steady time (s) of the last take per topic, when the node journals it.
    :ivar ros: ROS time (s) of the last take per topic, when the node journals it.
    """

    trigger: tuple[str, int]
    inputs: list[tuple[str, int]]
    steady: dict[str, float]
    ros: dict[str, float]


def parse_journal(msg) -> JournalEntry:
    """
    Return an ``~/input_journal`` message as a :class:`JournalEntry`.

    :raises ValueError: when no dimension is labelled ``trigger:``.
    """
    trigger, inputs, clocks = None, [], {'steady': {}, 'ros': {}}
    for dim, seq in zip(msg.layout.dim, msg.data):
        kind, topic = dim.label.split(':', 1)
        if kind == 'trigger':
            trigger = (topic, int(seq))
        elif kind in clocks:
            clocks[kind][topic] = int(seq) * 1e-9
        else:
            inputs.append((topic, int(seq)))
    if trigger is None:
        raise ValueError('an input journal entry without a trigger topic')
    return JournalEntry(trigger, inputs, clocks['steady'], clocks['ros'])
