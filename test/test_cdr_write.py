"""The CDR writer against rclpy's own serialiser, byte for byte but the padding (tier 1)."""

import random
import re

from asoc_ros import cdr_write
from asoc_ros.cdr import CdrError, decode, View, view_equals
from asoc_ros.cdr_write import blank, encode, TYPES
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from test_cdr import _floats, _header, MAKERS, NAME

pytestmark = pytest.mark.unit

_SIZE = {'I': 4, 'i': 4, 'd': 8}


def _twist_stamped(rng):
    m = TwistStamped()
    _header(m, rng)
    t = m.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = _floats(rng, 6)
    return m


def _clock(rng):
    return Clock(clock=Time(sec=rng.randrange(-2**31, 2**31), nanosec=rng.randrange(10**9)))


WRITTEN = {**NAME, TwistStamped: 'geometry_msgs/msg/TwistStamped',
           Clock: 'rosgraph_msgs/msg/Clock'}
WRITERS = MAKERS + (_twist_stamped, _clock)


def _encode_with_padding(name, msg):
    """Return the bytes and the offsets of their padding (from the layout's format)."""
    cdr_write._LAYOUTS.clear()
    cdr_write._NAMES.clear()
    data = encode(name, msg)
    (layout,) = cdr_write._LAYOUTS.values()
    pos, padding = 0, set()
    for count, code in re.findall(r'(\d*)([a-zA-Z])', layout.format):
        n = int(count or 1)
        size = n if code in 'sx' else n * _SIZE[code]
        if code == 'x':
            padding.update(range(pos, pos + n))
        pos += size
    assert pos == len(data)
    return data, padding


def test_every_written_type_has_a_generator_here():
    assert {WRITTEN[type(make(random.Random(0)))] for make in WRITERS} == TYPES


@pytest.mark.parametrize('make', WRITERS, ids=lambda f: f.__name__)
def test_the_bytes_are_rclpys_but_for_the_padding_and_read_back_bit_for_bit(make):
    rng = random.Random(11)
    for _ in range(300):
        msg = make(rng)
        name = WRITTEN[type(msg)]
        data, padding = _encode_with_padding(name, msg)
        theirs = serialize_message(msg)
        # rclpy's buffer may run past the message, and its padding bytes are not zeroed.
        assert len(theirs) >= len(data)
        assert all(data[i] == theirs[i] for i in range(len(data)) if i not in padding), msg
        assert all(data[i] == 0 for i in padding)
        assert view_equals(deserialize_message(data, type(msg)), msg), msg
        if name in NAME.values():
            assert view_equals(decode(name, data, stamp=Time), msg)


def test_views_encode_as_their_messages():
    # What the nodes publish: a view (here read from rclpy's bytes) written again.
    rng = random.Random(4)
    for make in MAKERS:
        for _ in range(50):
            msg = make(rng)
            name = NAME[type(msg)]
            view = decode(name, serialize_message(msg), stamp=Time)
            assert view_equals(deserialize_message(encode(name, view), type(msg)), msg)


def test_the_byte_comparison_can_fail():
    # The negative control: one ulp in one covariance shows in the bytes.
    msg = _odometry_like()
    data, padding = _encode_with_padding('nav_msgs/msg/Odometry', msg)
    msg.pose.covariance[7] = np.nextafter(msg.pose.covariance[7], 2.0)
    theirs = serialize_message(msg)
    assert any(data[i] != theirs[i] for i in range(len(data)) if i not in padding)


def _odometry_like():
    m = Odometry(child_frame_id='base_link')
    m.header.frame_id = 'map'
    m.pose.covariance = np.arange(36.0)
    return m


@pytest.mark.parametrize('name', sorted(TYPES))
def test_a_blank_view_is_the_default_message(name):
    msg_type = {v: k for k, v in WRITTEN.items()}[name]
    view = blank(name)
    assert type(view) is View and view_equals(view, msg_type())
    assert view_equals(deserialize_message(encode(name, view), msg_type), msg_type())


def test_what_cdr_cannot_hold_raises_cdr_error_naming_it():
    odom = blank('nav_msgs/msg/Odometry')
    odom.pose.covariance = np.zeros(35)
    with pytest.raises(CdrError, match='pose.covariance'):
        encode('nav_msgs/msg/Odometry', odom)
    joints = blank('sensor_msgs/msg/JointState')
    joints.position = ['a']
    with pytest.raises(CdrError):
        encode('sensor_msgs/msg/JointState', joints)
    clock = blank('rosgraph_msgs/msg/Clock')
    clock.clock.sec = 2**31
    with pytest.raises(CdrError):
        encode('rosgraph_msgs/msg/Clock', clock)
    with pytest.raises(CdrError):
        encode('sensor_msgs/msg/NavSatFix', joints)
    with pytest.raises(CdrError):
        blank('sensor_msgs/msg/NavSatFix')


def test_a_changed_name_is_written_not_the_cached_one():
    # The names' bytes are cached by the names: a renamed joint must not reuse them.
    msg = JointState(name=['a', 'b'], position=[1.0, 2.0])
    first = deserialize_message(encode('sensor_msgs/msg/JointState', msg), JointState)
    msg.name = ['a', 'c']
    second = deserialize_message(encode('sensor_msgs/msg/JointState', msg), JointState)
    assert first.name == ['a', 'b'] and second.name == ['a', 'c']
