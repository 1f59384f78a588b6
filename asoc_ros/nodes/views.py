"""
Messages taken and sent as bytes, read by :mod:`asoc_ros.cdr`, written by ``cdr_write``.

The graph's per-step topics (joint states, odometry, IMU, wrenches, terrain angles,
commands) cost a node most of its take when rclpy builds the Python message, and most of
a publish when rclpy converts it; read from the bytes the same fields cost a tenth, and
written as bytes a third (doc/sim.md, "What taking a message costs").  The topic, its
type and its QoS are unchanged, so the node still matches any publisher or subscriber of
that type on any host; only how this process turns bytes into fields and back differs.
"""

from __future__ import annotations

import copy
from typing import Callable
import warnings

from asoc_ros import cdr, cdr_write
from asoc_ros.cdr import View
from asoc_ros.nodes.messages import inclination_to_msg, throttled
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from rclpy.qos_overriding_options import (InvalidQosOverridesError, QosCallbackResult,
                                          QoSOverridingOptions)
from rclpy.serialization import deserialize_message
from std_msgs.msg import MultiArrayDimension

#: False: every subscription takes rclpy's messages and every node publishes them
#: (``bringup --typed-messages``, the benchmarks' baseline).  Read when a subscription
#: is made, and when a node makes the messages it fills (:func:`message`).
ENABLED = True


_NAMES: dict = {}


def type_name(msg_type) -> str:
    """``package/msg/Name`` of a generated message class."""
    name = _NAMES.get(msg_type)
    if name is None:
        name = _NAMES[msg_type] = \
            f'{msg_type.__module__.split(".", 1)[0]}/msg/{msg_type.__name__}'
    return name


def message(msg_type):
    """
    Return a message of ``msg_type`` to fill and send with :func:`publish`.

    A view (:func:`asoc_ros.cdr_write.blank`) for the types written as bytes, rclpy's
    message with the views off or for any other type.  A node makes it once and fills it
    before each publish (building costs more than filling).
    """
    name = type_name(msg_type)
    return cdr_write.blank(name) if ENABLED and name in cdr_write.TYPES else msg_type()


def inclination(beta, gamma, msg):
    """Fill ``msg`` (from :func:`message`) with the terrain angles, as inclination_to_msg."""
    return inclination_to_msg(beta, gamma, msg,
                              View if type(msg) is View else MultiArrayDimension)


def wire(pub, msg):
    """
    Return what ``pub.publish`` takes for ``msg``: a view's CDR bytes, or the message.

    Written now: a view filled again before it is sent (the sim's outbox) keeps this
    contents.
    """
    if type(msg) is View:
        return cdr_write.encode(type_name(pub.msg_type), msg)
    return msg


def publish(pub, msg) -> None:
    """Publish ``msg`` on ``pub``: a view as its CDR bytes, rclpy's message as it is."""
    pub.publish(wire(pub, msg))


def subscribe(node: Node, msg_type, topic: str, callback: Callable, qos,
              with_info: bool = False):
    """
    ``node.create_subscription``, taking bytes when :mod:`asoc_ros.cdr` reads the type.

    ``callback`` gets a view with the message's fields (or, with ``with_info``, the view
    and the message info, as rclpy passes them).  Bytes the reader refuses (another CDR
    encapsulation) are deserialised by rclpy; bytes nobody can read are logged, once per
    5 s, and dropped.  A message object handed to the callback directly, as the replay
    as regression does, passes through unchanged.
    """
    name = type_name(msg_type)
    if not ENABLED or name not in cdr.TYPES:
        return _create(node, msg_type, topic, callback, qos, raw=False)

    def read(data):
        if not isinstance(data, bytes):
            return data
        try:
            return cdr.decode(name, data, Time)
        except cdr.CdrError:
            pass
        try:
            return deserialize_message(data, msg_type)
        except Exception as exc:  # noqa: B902 - rclpy raises its own error types here
            throttled(node, 'error', f'ignored {topic}: unreadable {name} ({exc})', 5.0,
                      key=('unreadable', topic))
            return None

    if with_info:
        def on_bytes(data, info) -> None:
            msg = read(data)
            if msg is not None:
                callback(msg, info)
    else:
        def on_bytes(data) -> None:
            msg = read(data)
            if msg is not None:
                callback(msg)
    return _create(node, msg_type, topic, on_bytes, qos, raw=True)


def _valid_depth(qos) -> QosCallbackResult:
    result = QosCallbackResult(successful=True)
    if qos.history == HistoryPolicy.KEEP_LAST and qos.depth < 1:
        result.successful, result.reason = False, f'depth {qos.depth} keeps nothing'
    return result


def _create(node: Node, msg_type, topic: str, callback: Callable, qos, raw: bool):
    """
    ``node.create_subscription`` with its QoS open to the ROS 2 overrides.

    ``qos_overrides.<topic>.subscription.{depth,history,reliability}`` (read-only, e.g.
    ``--ros-args -p qos_overrides./joint_states.subscription.depth:=1``), as rclcpp's and
    rclpy's nodes take them.  An invalid one is a :class:`ValueError` naming the topic.
    """
    options = QoSOverridingOptions.with_default_policies(callback=_valid_depth)
    # rclpy writes the overrides into the profile it is given: a node's subscriptions share one.
    qos = copy.copy(qos) if isinstance(qos, QoSProfile) else QoSProfile(depth=qos)
    try:
        with warnings.catch_warnings():
            # rclpy warns of a zero depth before the check above refuses it: one error, once.
            warnings.filterwarnings('ignore', 'A zero depth', UserWarning)
            return node.create_subscription(msg_type, topic, callback, qos, raw=raw,
                                            qos_overriding_options=options)
    except (InvalidQosOverridesError, RuntimeError) as exc:
        if isinstance(exc, RuntimeError) and 'QoS override' not in str(exc):
            raise
        raise ValueError(
            f'invalid qos_overrides for {node.resolve_topic_name(topic)}: {exc}') from exc
