"""The CDR views against rclpy's own serialisation, field by field and bit for bit (tier 1)."""

import math
import random

from asoc_ros.cdr import CdrError, decode, Stamp, TYPES, view_equals
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Twist, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

pytestmark = pytest.mark.unit

NAME = {Odometry: 'nav_msgs/msg/Odometry', JointState: 'sensor_msgs/msg/JointState',
        Imu: 'sensor_msgs/msg/Imu', WrenchStamped: 'geometry_msgs/msg/WrenchStamped',
        Twist: 'geometry_msgs/msg/Twist', Float64MultiArray: 'std_msgs/msg/Float64MultiArray'}


def _floats(rng, n):
    return [rng.choice([rng.uniform(-1e3, 1e3), 0.0, -0.0, 1e-300, math.inf, math.nan])
            for _ in range(n)]


def _text(rng):
    # Every length mod 8, so each string leaves the next field at another alignment.
    return ''.join(rng.choice('abcé_/') for _ in range(rng.randrange(0, 12)))


def _header(msg, rng):
    msg.header.stamp = Time(sec=rng.randrange(-2**31, 2**31), nanosec=rng.randrange(10**9))
    msg.header.frame_id = _text(rng)


def _odometry(rng):
    m = Odometry()
    _header(m, rng)
    m.child_frame_id = _text(rng)
    p, t = m.pose.pose, m.twist.twist
    p.position.x, p.position.y, p.position.z = _floats(rng, 3)
    p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w = _floats(rng, 4)
    m.pose.covariance = np.array(_floats(rng, 36))
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = _floats(rng, 6)
    m.twist.covariance = np.array(_floats(rng, 36))
    return m


def _joint_state(rng):
    m = JointState()
    _header(m, rng)
    n = rng.randrange(0, 20)
    m.name = [_text(rng) for _ in range(n)]
    m.position = _floats(rng, rng.choice([n, 0]))
    m.velocity = _floats(rng, rng.choice([n, 0, 1]))
    m.effort = _floats(rng, rng.choice([n, 0]))
    return m


def _imu(rng):
    m = Imu()
    _header(m, rng)
    o = m.orientation
    o.x, o.y, o.z, o.w = _floats(rng, 4)
    for vec in (m.angular_velocity, m.linear_acceleration):
        vec.x, vec.y, vec.z = _floats(rng, 3)
    for cov in ('orientation_covariance', 'angular_velocity_covariance',
                'linear_acceleration_covariance'):
        setattr(m, cov, np.array(_floats(rng, 9)))
    return m


def _wrench(rng):
    m = WrenchStamped()
    _header(m, rng)
    for vec in (m.wrench.force, m.wrench.torque):
        vec.x, vec.y, vec.z = _floats(rng, 3)
    return m


def _twist(rng):
    m = Twist()
    m.linear.x, m.linear.y, m.linear.z, m.angular.x, m.angular.y, m.angular.z = _floats(rng, 6)
    return m


def _multi_array(rng):
    m = Float64MultiArray()
    m.layout.dim = [MultiArrayDimension(label=_text(rng), size=rng.randrange(2**32),
                                        stride=rng.randrange(2**32))
                    for _ in range(rng.randrange(0, 4))]
    m.layout.data_offset = rng.randrange(2**32)
    m.data = _floats(rng, rng.randrange(0, 30))
    return m


MAKERS = (_odometry, _joint_state, _imu, _wrench, _twist, _multi_array)


def test_every_covered_type_has_a_generator_here():
    assert {NAME[type(make(random.Random(0)))] for make in MAKERS} == TYPES


@pytest.mark.parametrize('make', MAKERS, ids=lambda f: f.__name__)
def test_a_view_holds_every_field_of_the_message_bit_for_bit(make):
    rng = random.Random(7)
    for _ in range(300):
        msg = make(rng)
        view = decode(NAME[type(msg)], serialize_message(msg), stamp=Time)
        assert view_equals(view, msg), (view, msg)


def test_view_equals_can_fail():
    # The negative control of the test above: one bit of one field, and a missing field.
    rng = random.Random(3)
    msg = _odometry(rng)
    msg.pose.covariance[35] = 1.0
    view = decode(NAME[Odometry], serialize_message(msg))
    msg.pose.covariance[35] = np.nextafter(1.0, 2.0)
    assert not view_equals(view, msg)
    msg = _joint_state(rng)
    view = decode(NAME[JointState], serialize_message(msg))
    del view.effort
    assert not view_equals(view, msg)


def test_arrays_come_as_rclpy_gives_them():
    js = JointState(name=['a', 'b'], position=[1.0, 2.0], velocity=[3.0, 4.0])
    view = decode(NAME[JointState], serialize_message(js))
    assert type(view.position) is type(js.position) and view.effort.tolist() == []
    odom = decode(NAME[Odometry], serialize_message(Odometry()))
    assert odom.pose.covariance.shape == (36,) and odom.pose.covariance.flags.writeable
    assert isinstance(odom.header.stamp, Stamp)


def test_bytes_not_read_here_raise_cdr_error():
    data = serialize_message(_joint_state(random.Random(5)))
    big_endian = b'\x00\x00' + data[2:]
    for bad in (b'', data[:3], big_endian, data[:12], data[:len(data) // 2]):
        with pytest.raises(CdrError):
            decode(NAME[JointState], bad)
    with pytest.raises(CdrError):
        decode('sensor_msgs/msg/NavSatFix', data)
    latin1 = JointState(name=['x'])
    raw = bytearray(serialize_message(latin1))
    raw[raw.index(b'x\x00')] = 0xff  # a name byte that is not UTF-8
    with pytest.raises(CdrError):
        decode(NAME[JointState], bytes(raw))
