"""
Subscriptions that take their messages as bytes and read them with :mod:`asoc_ros.cdr`.

The graph's per-step topics (joint states, odometry, IMU, wrenches, terrain angles,
commands) cost a node most of its take when rclpy builds the Python message; read from
the bytes the same fields cost a tenth (doc/sim.md, "What taking a message costs").  The
topic, its type and its QoS are unchanged, so the node still matches any publisher of
that type on any host; only how this process turns bytes into fields differs.
"""

from __future__ import annotations

from typing import Callable

from asoc_ros import cdr
from asoc_ros.nodes.messages import throttled
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.serialization import deserialize_message

#: False: every subscription takes rclpy's messages (``bringup --typed-messages``, the
#: benchmarks' baseline).  Read when a subscription is made.
ENABLED = True


def type_name(msg_type) -> str:
    """``package/msg/Name`` of a generated message class."""
    return f'{msg_type.__module__.split(".", 1)[0]}/msg/{msg_type.__name__}'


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
        return node.create_subscription(msg_type, topic, callback, qos)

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
    return node.create_subscription(msg_type, topic, on_bytes, qos, raw=True)
