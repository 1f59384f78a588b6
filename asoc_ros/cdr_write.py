"""
Write the graph's hot messages as CDR bytes, the inverse of :mod:`asoc_ros.cdr`.

Publishing an rclpy message converts the Python message into a C struct field by field
(a checked getter each), then serialises the struct: an ``Odometry`` costs about 37 us,
where publishing its bytes costs 8 (``bench views``, 2026-12-24).  The sim and the nodes
publish every step, so they fill views (:func:`blank`: the message's fields as plain
attributes) and publish what :func:`encode` writes here.  The topic's type is the
standard one and the bytes are what rclpy would send (little-endian plain CDR, XCDR1,
padding zeroed), so any subscriber on any host reads the same message;
``test/test_cdr.py`` checks every type against rclpy's serialiser byte for byte.

:func:`encode` takes any object with the message's field names: a view, or an rclpy
message (the tests compare both ways).  A fixed-size array of the wrong length, a value
that is not a number, a count or stamp out of range raises :class:`CdrError` before
anything is sent.
"""

from __future__ import annotations

import struct

from asoc_ros.cdr import CdrError, Stamp, View
import numpy as np

_HEADER = b'\x00\x01\x00\x00'  # little-endian plain CDR, no options


class _Layout:
    """
    One message's layout as a single :class:`struct.Struct`, padding included.

    CDR aligns each primitive to its size, counted from the encapsulation's end, so once
    a message's strings and sequence lengths are known every offset is fixed and the
    whole message packs in one call.  Layouts are cached by what fixes them (strings,
    lengths), which in the graph do not change from one step to the next.
    """

    __slots__ = ('fmt', 'pos')

    def __init__(self) -> None:
        self.fmt, self.pos = ['<4s'], 0  # the encapsulation header, then the message

    def add(self, code: str, size: int, align: int) -> None:
        pad = -self.pos % align
        if pad:
            self.fmt.append(f'{pad}x')
        self.fmt.append(code)
        self.pos += pad + size

    def u32(self, n: int = 1) -> None:
        self.add(f'{n}I', 4 * n, 4)

    def stamp(self) -> None:
        self.add('iI', 8, 4)

    def string(self, data: bytes) -> None:
        """Add a string's length and bytes (``data``: UTF-8 with its terminating NUL)."""
        self.u32()
        self.add(f'{len(data)}s', len(data), 1)

    def doubles(self, n: int) -> None:
        if n:
            self.add(f'{n}d', 8 * n, 8)

    def to_struct(self) -> struct.Struct:
        return struct.Struct(''.join(self.fmt))


_LAYOUTS: dict = {}


def _layout(key: tuple, build) -> struct.Struct:
    found = _LAYOUTS.get(key)
    if found is None:
        if len(_LAYOUTS) >= 256:  # a sender whose strings keep changing: start over
            _LAYOUTS.clear()
        layout = _Layout()
        build(layout)
        found = _LAYOUTS[key] = layout.to_struct()
    return found


def _text(value: str) -> bytes:
    return value.encode() + b'\x00'


def _fixed(values, n: int, field: str):
    if len(values) != n:
        raise CdrError(f'{field} must hold {n} values, got {len(values)}')
    # A numpy array unpacks value by value into numpy scalars, five times slower.
    return values.tolist() if isinstance(values, np.ndarray) else values


def _seq(values):
    return values.tolist() if isinstance(values, np.ndarray) else values


def _odometry(m) -> bytes:
    h, pose, twist = m.header, m.pose, m.twist
    frame, child = _text(h.frame_id), _text(m.child_frame_id)
    s = _layout(('odom', frame, child), lambda lay: (
        lay.stamp(), lay.string(frame), lay.string(child), lay.doubles(7), lay.doubles(36),
        lay.doubles(6), lay.doubles(36)))
    p, q, t = pose.pose.position, pose.pose.orientation, twist.twist
    return s.pack(_HEADER, h.stamp.sec, h.stamp.nanosec, len(frame), frame, len(child), child,
                  p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                  *_fixed(pose.covariance, 36, 'pose.covariance'),
                  t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z,
                  *_fixed(twist.covariance, 36, 'twist.covariance'))


_NAMES: dict = {}


def _joint_state(m) -> bytes:
    h = m.header
    n = len(m.position), len(m.velocity), len(m.effort)
    key = (h.frame_id, tuple(m.name), n)
    found = _NAMES.get(key)  # the names are most of the cost, and they never change
    if found is None:
        frame, texts = _text(h.frame_id), tuple(map(_text, key[1]))

        def build(lay: _Layout) -> None:
            lay.stamp()
            lay.string(frame)
            lay.u32()
            for data in texts:
                lay.string(data)
            for count in n:
                lay.u32()
                lay.doubles(count)

        if len(_NAMES) >= 256:
            _NAMES.clear()
        strings = [v for data in texts for v in (len(data), data)]
        found = _NAMES[key] = (_layout(('joints', frame, texts, n), build),
                               [len(frame), frame, len(texts), *strings])
    s, names = found
    return s.pack(_HEADER, h.stamp.sec, h.stamp.nanosec, *names, n[0], *_seq(m.position),
                  n[1], *_seq(m.velocity), n[2], *_seq(m.effort))


def _imu(m) -> bytes:
    h, q, g, a = m.header, m.orientation, m.angular_velocity, m.linear_acceleration
    frame = _text(h.frame_id)
    s = _layout(('imu', frame), lambda lay: (
        lay.stamp(), lay.string(frame), lay.doubles(13), lay.doubles(12), lay.doubles(12)))
    return s.pack(_HEADER, h.stamp.sec, h.stamp.nanosec, len(frame), frame,
                  q.x, q.y, q.z, q.w,
                  *_fixed(m.orientation_covariance, 9, 'orientation_covariance'),
                  g.x, g.y, g.z,
                  *_fixed(m.angular_velocity_covariance, 9, 'angular_velocity_covariance'),
                  a.x, a.y, a.z,
                  *_fixed(m.linear_acceleration_covariance, 9,
                          'linear_acceleration_covariance'))


def _header_and_two_vectors(h, a, b) -> bytes:
    # WrenchStamped (force, torque) and TwistStamped (linear, angular): the same layout.
    frame = _text(h.frame_id)
    s = _layout(('header, 6d', frame), lambda lay: (
        lay.stamp(), lay.string(frame), lay.doubles(6)))
    return s.pack(_HEADER, h.stamp.sec, h.stamp.nanosec, len(frame), frame,
                  a.x, a.y, a.z, b.x, b.y, b.z)


def _wrench_stamped(m) -> bytes:
    return _header_and_two_vectors(m.header, m.wrench.force, m.wrench.torque)


def _twist_stamped(m) -> bytes:
    return _header_and_two_vectors(m.header, m.twist.linear, m.twist.angular)


def _twist(m) -> bytes:
    s = _layout(('twist',), lambda lay: lay.doubles(6))
    v, w = m.linear, m.angular
    return s.pack(_HEADER, v.x, v.y, v.z, w.x, w.y, w.z)


def _float64_multi_array(m) -> bytes:
    dims = m.layout.dim
    labels = tuple(_text(d.label) for d in dims)
    n = len(m.data)

    def build(lay: _Layout) -> None:
        lay.u32()
        for data in labels:
            lay.string(data)
            lay.u32(2)
        lay.u32()
        lay.u32()
        lay.doubles(n)

    s = _layout(('array', labels, n), build)
    fields = [v for d, data in zip(dims, labels) for v in (len(data), data, d.size, d.stride)]
    return s.pack(_HEADER, len(labels), *fields, m.layout.data_offset, n, *_seq(m.data))


def _clock(m) -> bytes:
    s = _layout(('clock',), lambda lay: lay.stamp())
    return s.pack(_HEADER, m.clock.sec, m.clock.nanosec)


_ENCODERS = {
    'nav_msgs/msg/Odometry': _odometry,
    'sensor_msgs/msg/JointState': _joint_state,
    'sensor_msgs/msg/Imu': _imu,
    'geometry_msgs/msg/WrenchStamped': _wrench_stamped,
    'geometry_msgs/msg/Twist': _twist,
    'geometry_msgs/msg/TwistStamped': _twist_stamped,
    'std_msgs/msg/Float64MultiArray': _float64_multi_array,
    'rosgraph_msgs/msg/Clock': _clock,
}

#: The message types written here, as ``package/msg/Name``.
TYPES = frozenset(_ENCODERS)


def encode(type_name: str, msg) -> bytes:
    """
    Return ``msg`` (a view or an rclpy message of ``type_name``) as CDR bytes.

    :raises CdrError: for a type not written here or a value CDR cannot hold (a fixed
        array of the wrong length, a value that is not a number, a count out of range).
    """
    try:
        encoder = _ENCODERS[type_name]
    except KeyError:
        raise CdrError(f'no CDR writer for {type_name}') from None
    try:
        return encoder(msg)
    except (struct.error, TypeError, UnicodeEncodeError) as exc:
        raise CdrError(f'{type_name}: {exc}') from None


def _vec() -> View:
    return View(x=0.0, y=0.0, z=0.0)


def _quat() -> View:
    return View(x=0.0, y=0.0, z=0.0, w=1.0)


def _header() -> View:
    return View(stamp=Stamp(), frame_id='')


_BLANKS = {
    'nav_msgs/msg/Odometry': lambda: View(
        header=_header(), child_frame_id='',
        pose=View(pose=View(position=_vec(), orientation=_quat()), covariance=np.zeros(36)),
        twist=View(twist=View(linear=_vec(), angular=_vec()), covariance=np.zeros(36))),
    'sensor_msgs/msg/JointState': lambda: View(
        header=_header(), name=[], position=[], velocity=[], effort=[]),
    'sensor_msgs/msg/Imu': lambda: View(
        header=_header(), orientation=_quat(), orientation_covariance=np.zeros(9),
        angular_velocity=_vec(), angular_velocity_covariance=np.zeros(9),
        linear_acceleration=_vec(), linear_acceleration_covariance=np.zeros(9)),
    'geometry_msgs/msg/WrenchStamped': lambda: View(
        header=_header(), wrench=View(force=_vec(), torque=_vec())),
    'geometry_msgs/msg/Twist': lambda: View(linear=_vec(), angular=_vec()),
    'geometry_msgs/msg/TwistStamped': lambda: View(
        header=_header(), twist=View(linear=_vec(), angular=_vec())),
    'std_msgs/msg/Float64MultiArray': lambda: View(
        layout=View(dim=[], data_offset=0), data=[]),
    'rosgraph_msgs/msg/Clock': lambda: View(clock=Stamp()),
}


def blank(type_name: str) -> View:
    """
    Return a view of ``type_name`` holding the message's defaults (zeros, ``w`` = 1).

    What a publisher fills instead of the rclpy message, and hands to :func:`encode`.
    """
    try:
        return _BLANKS[type_name]()
    except KeyError:
        raise CdrError(f'no CDR writer for {type_name}') from None
