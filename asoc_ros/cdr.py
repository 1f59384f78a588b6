"""
Read the graph's hot messages straight from their CDR bytes, into read-only views.

Taking a message through rclpy builds it twice (a C struct, then the Python message with
a checked setter per field): an ``Odometry`` costs about 110 us, a ``JointState`` 45 us,
where taking the same message as bytes costs 6-8 us (2026-12-24, this machine).  The
nodes subscribe to their per-step topics as bytes and read them here, with
:mod:`struct`, into plain objects that have the message's field names, so a callback
cannot tell the view from the message.  Nothing changes on the wire: the topic's type is
the standard one, and a node on another host (or a recorder) sees the same messages.

Covered: the fields of ``nav_msgs/Odometry``, ``sensor_msgs/JointState``,
``sensor_msgs/Imu``, ``geometry_msgs/WrenchStamped``, ``geometry_msgs/Twist`` and
``std_msgs/Float64MultiArray``, in little-endian plain CDR (XCDR1: what rmw_fastrtps and
rmw_cyclonedds send).  Anything else (another encapsulation, a truncated buffer, a
string that is not UTF-8) raises :class:`CdrError`; the caller then lets rclpy
deserialise the bytes, so an unusual sender costs time, never correctness.  Fixed arrays
come as ``numpy`` arrays and sequences of doubles as ``array.array('d')``, as rclpy
gives them; :func:`view_equals` is what the tests compare views with messages by.
"""

from __future__ import annotations

from array import array
import struct
from types import SimpleNamespace
from typing import Callable

import numpy as np

#: The encapsulation header of little-endian plain CDR (RTPS ``CDR_LE``).
_CDR_LE = b'\x00\x01'

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_DIM_TAIL = struct.Struct('<II')
_D3, _D6, _D7 = struct.Struct('<3d'), struct.Struct('<6d'), struct.Struct('<7d')
_D4_9 = struct.Struct('<4d9d')
_D3_9 = struct.Struct('<3d9d')


class CdrError(ValueError):
    """The bytes are not a message this module reads (the caller deserialises them)."""


#: A view: the message's fields as attributes (C-built, the cheapest object to make).
View = SimpleNamespace


class Stamp:
    """``builtin_interfaces/Time``'s two fields (the default stamp type)."""

    __slots__ = ('sec', 'nanosec')

    def __init__(self, sec: int = 0, nanosec: int = 0) -> None:
        self.sec, self.nanosec = sec, nanosec


class _Reader:
    """A cursor over one CDR buffer; offsets align relative to the encapsulation's end."""

    __slots__ = ('buf', 'pos', 'stamp')

    def __init__(self, buf: bytes, stamp: Callable) -> None:
        if len(buf) < 4 or buf[:2] != _CDR_LE:
            raise CdrError(f'not little-endian plain CDR (header {bytes(buf[:4]).hex()})')
        self.buf, self.pos, self.stamp = buf, 4, stamp

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def unpack(self, fmt: struct.Struct, align: int) -> tuple:
        self.align(align)
        end = self.pos + fmt.size
        if end > len(self.buf):
            raise CdrError('truncated message')
        values = fmt.unpack_from(self.buf, self.pos)
        self.pos = end
        return values

    def u32(self) -> int:
        return self.unpack(_U32, 4)[0]

    def string(self) -> str:
        return self.strings(1)[0]

    def strings(self, count: int) -> list[str]:
        # One loop with locals: a JointState has a name per joint, and this is its cost.
        buf, pos, size, out = self.buf, self.pos, len(self.buf), []
        try:
            for _ in range(count):
                pos += -pos % 4  # pos - 4 and pos align alike at 4
                n = _U32.unpack_from(buf, pos)[0]
                pos += 4
                end = pos + n
                if n == 0 or end > size or buf[end - 1] != 0:
                    raise CdrError('malformed string')
                out.append(buf[pos:end - 1].decode())
                pos = end
        except UnicodeDecodeError as exc:
            raise CdrError(f'string not UTF-8: {exc}') from None
        self.pos = pos
        return out

    def doubles(self) -> array:
        n = self.u32()
        out = array('d')
        if n:
            self.align(8)
            end = self.pos + 8 * n
            if end > len(self.buf):
                raise CdrError('truncated message')
            out.frombytes(self.buf[self.pos:end])  # a little-endian host, as every ROS 2 tier
            self.pos = end
        return out

    def fixed(self, n: int) -> np.ndarray:
        self.align(8)
        end = self.pos + 8 * n
        if end > len(self.buf):
            raise CdrError('truncated message')
        out = np.frombuffer(self.buf, dtype='<f8', count=n, offset=self.pos).copy()
        self.pos = end
        return out

    def header(self) -> View:
        sec, nanosec = self.unpack(_STAMP, 4)
        return View(stamp=self.stamp(sec=sec, nanosec=nanosec), frame_id=self.string())


def _xyz(values) -> View:
    return View(x=values[0], y=values[1], z=values[2])


def _quat(values) -> View:
    return View(x=values[0], y=values[1], z=values[2], w=values[3])


def _odometry(r: _Reader) -> View:
    header, child = r.header(), r.string()
    pose = r.unpack(_D7, 8)
    pose_cov = r.fixed(36)
    twist = r.unpack(_D6, 8)
    twist_cov = r.fixed(36)
    return View(
        header=header, child_frame_id=child,
        pose=View(pose=View(position=_xyz(pose), orientation=_quat(pose[3:])),
                  covariance=pose_cov),
        twist=View(twist=View(linear=_xyz(twist), angular=_xyz(twist[3:])),
                   covariance=twist_cov))


def _joint_state(r: _Reader) -> View:
    header = r.header()
    names = r.strings(r.u32())
    return View(header=header, name=names, position=r.doubles(), velocity=r.doubles(),
                effort=r.doubles())


def _imu(r: _Reader) -> View:
    header = r.header()
    o = r.unpack(_D4_9, 8)
    w = r.unpack(_D3_9, 8)
    a = r.unpack(_D3_9, 8)
    return View(header=header, orientation=_quat(o), orientation_covariance=np.array(o[4:]),
                angular_velocity=_xyz(w), angular_velocity_covariance=np.array(w[3:]),
                linear_acceleration=_xyz(a), linear_acceleration_covariance=np.array(a[3:]))


def _wrench_stamped(r: _Reader) -> View:
    header = r.header()
    w = r.unpack(_D6, 8)
    return View(header=header, wrench=View(force=_xyz(w), torque=_xyz(w[3:])))


def _twist(r: _Reader) -> View:
    t = r.unpack(_D6, 8)
    return View(linear=_xyz(t), angular=_xyz(t[3:]))


def _float64_multi_array(r: _Reader) -> View:
    dims = []
    for _ in range(r.u32()):
        label = r.string()
        size, stride = r.unpack(_DIM_TAIL, 4)
        dims.append(View(label=label, size=size, stride=stride))
    offset = r.u32()
    return View(layout=View(dim=dims, data_offset=offset), data=r.doubles())


_DECODERS = {
    'nav_msgs/msg/Odometry': _odometry,
    'sensor_msgs/msg/JointState': _joint_state,
    'sensor_msgs/msg/Imu': _imu,
    'geometry_msgs/msg/WrenchStamped': _wrench_stamped,
    'geometry_msgs/msg/Twist': _twist,
    'std_msgs/msg/Float64MultiArray': _float64_multi_array,
}

#: The message types this module reads, as ``package/msg/Name``.
TYPES = frozenset(_DECODERS)


def decode(type_name: str, data: bytes, stamp: Callable = Stamp) -> View:
    """
    Read the message of ``type_name`` in ``data`` as a :class:`View`.

    :param type_name: ``package/msg/Name``, one of :data:`TYPES`.
    :param data: Serialised bytes, the encapsulation header first (what a raw take gives).
    :param stamp: Builds each ``header.stamp`` from ``sec=`` and ``nanosec=``; the nodes
        pass ``builtin_interfaces.msg.Time``, so a stamp can go into a message they send.
    :raises CdrError: when the type is not covered or the bytes are not read here.
    """
    try:
        decoder = _DECODERS[type_name]
    except KeyError:
        raise CdrError(f'no CDR reader for {type_name}') from None
    try:
        return decoder(_Reader(data, stamp))
    except struct.error as exc:
        raise CdrError(str(exc)) from None


def view_equals(view, msg) -> bool:
    """
    Return True when every field of ``view`` equals that field of ``msg``, bit for bit.

    Floats are compared as IEEE values, NaN equal to NaN; fields are walked by
    ``msg.get_fields_and_field_types()``, so a field the view lacks fails.
    """
    fields = getattr(msg, 'get_fields_and_field_types', None)
    if fields is None:
        if isinstance(msg, float):
            return isinstance(view, float) and (view == msg or (view != view and msg != msg))
        if isinstance(msg, (list, tuple, array, np.ndarray)):
            if isinstance(msg, np.ndarray) or isinstance(msg, array):
                a, b = np.asarray(view, dtype=float), np.asarray(msg, dtype=float)
                return a.shape == b.shape and a.tobytes() == b.tobytes()
            return len(view) == len(msg) and all(view_equals(v, m) for v, m in zip(view, msg))
        return type(view) is type(msg) and view == msg
    return all(hasattr(view, name) and view_equals(getattr(view, name), getattr(msg, name))
               for name in fields())
