"""
The robot as URDF, built from the one robot description (no rclpy, no second source).

Executable ``urdf`` prints it, as ``xacro`` would; ``urdf --write`` regenerates the
installed ``urdf/asoc_robot.urdf`` (a test checks the file is what this module builds).
Links and joints follow the MuJoCo model of :mod:`asoc_ros.sim.model` body for body, so
forward kinematics of this URDF at the sim's joint states gives MuJoCo's poses:

``base_link`` (the chassis) -> ``asoc_<n>_carriage`` (joint ``asoc_<n>_suspension``,
prismatic along z, or fixed ``asoc_<n>_mount`` on a rigid robot) -> ``asoc_<n>_link``
(``asoc_<n>_alpha``, the caster axis, continuous about z; the offset link) ->
``asoc_<n>_axle`` (``asoc_<n>_beta``, axle roll about x, l_offset behind and h below the
alpha axis: Table I) -> ``asoc_<n>_wheel_<m>`` (continuous about y, l_split / 2 to the
right for wheel 1 and to the left for wheel 2).  Joint names are those on
``/joint_states``.  Only the wheels collide (spheres of radius R, as in MuJoCo); the
body, links and axles are visuals.  The masses add up to ``robot.mass``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys
from typing import Optional, Sequence
from xml.dom import minidom
import xml.etree.ElementTree as ET

from asoc_ros.robot_description import (
    BODY_THICKNESS, JointNames, load_robot_description, RobotDescription)

#: Where the generated file lives in the source tree (installed to share/asoc_ros/urdf/).
URDF_FILE = Path(__file__).resolve().parent.parent / 'urdf' / 'asoc_robot.urdf'
BASE_LINK = 'base_link'
#: Inertia given to the small carriage and link bodies (as the MuJoCo model does), kg m^2.
SMALL_INERTIA = 1e-4
LINK_RADIUS, AXLE_RADIUS = 0.012, 0.01


def _xyz(values: Sequence[float]) -> str:
    return ' '.join(f'{v:.9g}' for v in values)


def _inertial(link: ET.Element, mass: float, diagonal: Sequence[float],
              com: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
    inertial = ET.SubElement(link, 'inertial')
    ET.SubElement(inertial, 'origin', xyz=_xyz(com), rpy='0 0 0')
    ET.SubElement(inertial, 'mass', value=f'{mass:.9g}')
    ixx, iyy, izz = diagonal
    ET.SubElement(inertial, 'inertia', ixx=f'{ixx:.9g}', ixy='0', ixz='0', iyy=f'{iyy:.9g}',
                  iyz='0', izz=f'{izz:.9g}')


def _shape(link: ET.Element, kind: str, geometry: tuple[str, dict],
           xyz: Sequence[float] = (0.0, 0.0, 0.0), rpy: Sequence[float] = (0.0, 0.0, 0.0),
           material: Optional[str] = None) -> None:
    element = ET.SubElement(link, kind)
    ET.SubElement(element, 'origin', xyz=_xyz(xyz), rpy=_xyz(rpy))
    shape = ET.SubElement(element, 'geometry')
    ET.SubElement(shape, geometry[0], {k: v if isinstance(v, str) else f'{v:.9g}'
                                       for k, v in geometry[1].items()})
    if material:
        ET.SubElement(element, 'material', name=material)


def _joint(robot: ET.Element, name: str, kind: str, parent: str, child: str,
           xyz: Sequence[float] = (0.0, 0.0, 0.0), axis: Optional[Sequence[float]] = None,
           limit: Optional[dict] = None) -> None:
    joint = ET.SubElement(robot, 'joint', name=name, type=kind)
    ET.SubElement(joint, 'parent', link=parent)
    ET.SubElement(joint, 'child', link=child)
    ET.SubElement(joint, 'origin', xyz=_xyz(xyz), rpy='0 0 0')
    if axis is not None:
        ET.SubElement(joint, 'axis', xyz=_xyz(axis))
    if limit is not None:
        ET.SubElement(joint, 'limit', {k: f'{v:.9g}' for k, v in limit.items()})


def build_urdf(robot: RobotDescription) -> str:
    """Return the URDF text of ``robot`` (see the module docstring for the tree)."""
    names = JointNames(robot.num_modules)
    side, lo, h, ls = robot.body_length, robot.l_offset, robot.h, robot.l_split
    rad = robot.wheel_radius
    root = ET.Element('robot', name='asoc_robot')
    for name, rgba in (('body', '0.3 0.4 0.7 1'), ('frame', '0.6 0.6 0.65 1'),
                       ('tyre', '0.15 0.15 0.15 1')):
        ET.SubElement(ET.SubElement(root, 'material', name=name), 'color', rgba=rgba)

    base = ET.SubElement(root, 'link', name=BASE_LINK)
    t = BODY_THICKNESS
    m = robot.body_mass
    _inertial(base, m, (m * (side ** 2 + t ** 2) / 12, m * (side ** 2 + t ** 2) / 12,
                        m * 2 * side ** 2 / 12))
    _shape(base, 'visual', ('box', {'size': _xyz((side, side, t))}), material='body')

    small = (SMALL_INERTIA,) * 3
    wheel_i = 0.5 * robot.wheel_mass * rad ** 2
    wheel_lat = 0.25 * robot.wheel_mass * rad ** 2
    axle_i = robot.axle_mass * ls ** 2 / 12
    along_y = (math.pi / 2, 0.0, 0.0)  # a URDF cylinder's axis is z; turn it onto y
    for n in range(1, robot.num_modules + 1):
        p = names.module(n)
        zeta = 2.0 * math.pi * (n - 1) / robot.num_modules
        mount = (robot.body_radius * math.cos(zeta), robot.body_radius * math.sin(zeta), 0.0)

        carriage = ET.SubElement(root, 'link', name=f'{p}_carriage')
        _inertial(carriage, robot.link_mass * 0.5, small)
        if robot.suspension_travel > 0.0:
            _joint(root, f'{p}_suspension', 'prismatic', BASE_LINK, f'{p}_carriage', mount,
                   axis=(0, 0, 1), limit={'lower': -robot.suspension_travel,
                                          'upper': robot.suspension_travel,
                                          'effort': 0.0, 'velocity': 10.0})
        else:
            _joint(root, f'{p}_mount', 'fixed', BASE_LINK, f'{p}_carriage', mount)

        link = ET.SubElement(root, 'link', name=f'{p}_link')
        _inertial(link, robot.link_mass * 0.5, small, com=(-lo / 2, 0.0, -h / 2))
        _shape(link, 'visual', ('cylinder', {'radius': LINK_RADIUS, 'length': h}),
               xyz=(0.0, 0.0, -h / 2), material='frame')
        _shape(link, 'visual', ('cylinder', {'radius': LINK_RADIUS, 'length': lo}),
               xyz=(-lo / 2, 0.0, -h), rpy=(0.0, math.pi / 2, 0.0), material='frame')
        _joint(root, f'{p}_alpha', 'continuous', f'{p}_carriage', f'{p}_link', axis=(0, 0, 1))

        axle = ET.SubElement(root, 'link', name=f'{p}_axle')
        _inertial(axle, robot.axle_mass, (axle_i, SMALL_INERTIA, axle_i))
        _shape(axle, 'visual', ('cylinder', {'radius': AXLE_RADIUS, 'length': ls}),
               rpy=along_y, material='frame')
        limit = math.radians(robot.beta_limit_deg)
        _joint(root, f'{p}_beta', 'revolute', f'{p}_link', f'{p}_axle', (-lo, 0.0, -h),
               axis=(1, 0, 0), limit={'lower': -limit, 'upper': limit, 'effort': 0.0,
                                      'velocity': 10.0})

        for m, sign in ((1, -1.0), (2, 1.0)):  # wheel 1 on the right (-y of the heading)
            wheel = ET.SubElement(root, 'link', name=f'{p}_wheel_{m}')
            _inertial(wheel, robot.wheel_mass, (wheel_lat, wheel_i, wheel_lat))
            _shape(wheel, 'visual', ('cylinder', {'radius': 0.98 * rad,
                                                  'length': robot.wheel_width}),
                   rpy=along_y, material='tyre')
            _shape(wheel, 'collision', ('sphere', {'radius': rad}))
            _joint(root, f'{p}_wheel_{m}', 'continuous', f'{p}_axle', f'{p}_wheel_{m}',
                   (0.0, sign * ls / 2, 0.0), axis=(0, 1, 0))
    text = minidom.parseString(ET.tostring(root)).toprettyxml(indent='  ')
    header = ('<!-- Generated by asoc_ros.urdf from config/robot.yaml '
              '(`ros2 run asoc_ros urdf`); edit the robot description, not this. -->\n')
    return text.replace('?>\n', '?>\n' + header, 1)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the URDF of a robot description; ``--write`` regenerates urdf/asoc_robot.urdf."""
    parser = argparse.ArgumentParser(prog='urdf', description=__doc__.strip().split('\n')[0])
    parser.add_argument('--robot', type=Path, default=None,
                        help='robot description YAML (default: the installed robot.yaml)')
    parser.add_argument('-o', '--output', type=Path, default=None, help='write here')
    parser.add_argument('--write', action='store_true',
                        help=f'regenerate {URDF_FILE.relative_to(URDF_FILE.parent.parent)}')
    args = parser.parse_args(argv)
    try:
        text = build_urdf(load_robot_description(args.robot))
    except (OSError, ValueError) as exc:
        print(f'urdf: {exc}', file=sys.stderr)
        return 1
    out = URDF_FILE if args.write else args.output
    if out is None:
        sys.stdout.write(text)
    else:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
