"""The offline tf buffer and the URDF joint transforms (tier 1: no rclpy)."""
import math

from asoc_ros.geometry import axis_angle_quaternion
from asoc_ros.robot_description import RobotDescription
from asoc_ros.tf_buffer import matrix_of, TfBuffer, TransformUnavailable
from asoc_ros.tf_tree import fixed_transforms, moving_transforms, parse_joints
from asoc_ros.urdf import build_urdf
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def planar(x, y, yaw):
    return matrix_of((x, y, 0.0), axis_angle_quaternion((0, 0, 1), yaw))


def test_lookup_composes_up_to_the_common_ancestor_at_the_latest_earlier_stamp():
    tf = TfBuffer()
    tf.add('map', 'odom', 0.0, planar(1.0, 0.0, 0.0))
    tf.add('map', 'odom', 5.0, planar(2.0, 0.0, 0.0))
    tf.add('odom', 'base_link', 1.0, planar(0.0, 1.0, math.pi / 2))
    tf.add('base_link', 'wheel', 0.0, matrix_of((0.5, 0.0, -0.2), (1, 0, 0, 0)), static=True)
    at_2 = tf.lookup('map', 'wheel', 2.0)
    np.testing.assert_allclose(at_2[:3, 3], [1.0, 1.5, -0.2], atol=1e-12)  # turned by 90 deg
    np.testing.assert_allclose(tf.lookup('map', 'wheel', 6.0)[:3, 3], [2.0, 1.5, -0.2],
                               atol=1e-12)
    np.testing.assert_allclose(tf.lookup('wheel', 'map', 2.0) @ at_2, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(tf.lookup('base_link', 'wheel', 0.5)[:3, 3], [0.5, 0, -0.2])
    with pytest.raises(TransformUnavailable):
        tf.lookup('map', 'wheel', 0.5)  # odom -> base_link starts at 1 s
    with pytest.raises(ValueError):
        tf.add('elsewhere', 'odom', 1.0, np.eye(4))  # a frame has one parent


def test_urdf_joints_give_the_geometry_of_table_one():
    robot = RobotDescription(suspension_travel=0.0)
    joints = parse_joints(build_urdf(robot))
    fixed = fixed_transforms(joints)
    assert [j.name for j, _, _ in fixed] == [f'asoc_{n}_mount' for n in range(1, 5)]
    np.testing.assert_allclose(fixed[1][1], [0.0, robot.body_radius, 0.0], atol=1e-12)
    moved = {j.name: (xyz, q) for j, xyz, q in moving_transforms(
        joints, {'asoc_1_alpha': math.pi / 2, 'asoc_1_beta': 0.1, 'unknown_joint': 1.0})}
    assert set(moved) == {'asoc_1_alpha', 'asoc_1_beta'}  # unknown names are ignored
    xyz, q = moved['asoc_1_alpha']
    np.testing.assert_allclose(q, axis_angle_quaternion((0, 0, 1), math.pi / 2), atol=1e-12)
    xyz, q = moved['asoc_1_beta']
    np.testing.assert_allclose(xyz, [-robot.l_offset, 0.0, -robot.h], atol=1e-12)
    with pytest.raises(ValueError, match='asoc_2_beta'):
        moving_transforms(joints, {'asoc_2_beta': float('nan')})
    with pytest.raises(ValueError):
        parse_joints('<robot><joint name="j" type="floating"><parent link="a"/>'
                     '<child link="b"/></joint></robot>')
    with pytest.raises(ValueError):
        parse_joints('not xml')


def test_prismatic_suspension_moves_the_carriage_along_z():
    joints = parse_joints(build_urdf(RobotDescription()))
    (joint, xyz, q), = moving_transforms(joints, {'asoc_3_suspension': -0.04})
    np.testing.assert_allclose(xyz, [-0.5, 0.0, -0.04], atol=1e-12)
    np.testing.assert_allclose(q, [1, 0, 0, 0], atol=1e-12)
