"""
The transforms a robot state publisher derives from a URDF and joint positions (no rclpy).

What ``robot_state_publisher`` does, for the joint types this package's URDF uses
(fixed, continuous, revolute, prismatic): each joint's parent -> child transform is its
``<origin>`` followed by the joint's motion along or about its ``<axis>``.  Fixed joints
go to ``/tf_static`` once; the others to ``/tf`` with every ``/joint_states``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence
import xml.etree.ElementTree as ET

from asoc_ros.geometry import (
    axis_angle_quaternion, quat_to_matrix, quaternion_multiply, rpy_quaternion
)
import numpy as np

MOVING = ('continuous', 'revolute', 'prismatic')


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    """
    One URDF joint, enough of it to place its child link.

    :ivar origin_xyz: Child joint frame in the parent link, m.
    :ivar origin_quaternion: Its rotation, w-x-y-z (from ``<origin rpy>``).
    :ivar axis: Unit axis in the joint frame.
    """

    name: str
    kind: str
    parent: str
    child: str
    origin_xyz: tuple[float, float, float]
    origin_quaternion: tuple[float, float, float, float]
    axis: tuple[float, float, float]

    def transform(self, position: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the parent -> child transform at joint ``position`` (rad or m).

        :return: Translation (3,) in the parent frame and rotation, w-x-y-z.
        """
        xyz = np.array(self.origin_xyz)
        q = np.array(self.origin_quaternion)
        if self.kind in ('continuous', 'revolute'):
            q = quaternion_multiply(q, axis_angle_quaternion(self.axis, position))
        elif self.kind == 'prismatic':
            # the axis is in the joint frame: rotate it into the parent frame
            xyz = xyz + quat_to_matrix(q) @ (np.array(self.axis) * position)
        return xyz, q


def _floats(text: str, default: str) -> tuple[float, ...]:
    return tuple(float(v) for v in (text or default).split())


def parse_joints(urdf: str) -> list[UrdfJoint]:
    """
    Return every joint of a URDF text, in document order.

    :raises ValueError: for text that is no URDF, or a joint type this tree cannot move.
    """
    try:
        root = ET.fromstring(urdf)
    except ET.ParseError as exc:
        raise ValueError(f'robot_description is not XML: {exc}') from exc
    if root.tag != 'robot':
        raise ValueError(f'robot_description root is <{root.tag}>, not <robot>')
    joints = []
    for element in root.iter('joint'):
        kind = element.get('type')
        if kind not in MOVING + ('fixed',):
            raise ValueError(f'joint {element.get("name")}: type {kind!r} is not supported')
        origin = element.find('origin')
        axis = element.find('axis')
        roll, pitch, yaw = _floats(origin.get('rpy') if origin is not None else None, '0 0 0')
        a = np.array(_floats(axis.get('xyz') if axis is not None else None, '1 0 0'))
        joints.append(UrdfJoint(
            name=element.get('name'), kind=kind,
            parent=element.find('parent').get('link'), child=element.find('child').get('link'),
            origin_xyz=_floats(origin.get('xyz') if origin is not None else None, '0 0 0'),
            origin_quaternion=tuple(rpy_quaternion(roll, pitch, yaw)),
            axis=tuple(a / np.linalg.norm(a))))
    return joints


def moving_transforms(joints: Sequence[UrdfJoint], positions: Mapping[str, float]):
    """
    Return ``(joint, translation, quaternion)`` for each moving joint named in ``positions``.

    Positions of joints the URDF lacks are ignored (as robot_state_publisher does).

    :raises ValueError: for a non-finite position of a URDF joint.
    """
    out = []
    for joint in joints:
        if joint.kind == 'fixed' or joint.name not in positions:
            continue
        position = float(positions[joint.name])
        if not math.isfinite(position):
            raise ValueError(f'joint {joint.name} position is {position}')
        out.append((joint, *joint.transform(position)))
    return out


def fixed_transforms(joints: Sequence[UrdfJoint]):
    """Return ``(joint, translation, quaternion)`` for each fixed joint (for /tf_static)."""
    return [(joint, *joint.transform()) for joint in joints if joint.kind == 'fixed']
