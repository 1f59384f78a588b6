"""MJCF generated from the robot description: the paper's ASOC robot on a height field.

There is no hand-kept XML: :func:`build_mjcf` writes the model from
:class:`~asoc_ros.robot_description.RobotDescription`, :class:`SimConfig` and a
:class:`~asoc_ros.terrain.Terrain`.  Names (used by the named accessors and the ROS
topics): joints ``asoc_<n>_suspension``, ``asoc_<n>_alpha``, ``asoc_<n>_beta``,
``asoc_<n>_wheel_<m>``; actuators ``asoc_<n>_wheel_<m>_drive``; sites
``asoc_<n>_axle`` and ``imu``.

Modelling choices:

* **Wheels** are spheres of radius R: the paper's thin-wheel approximation.  The contact
  point stays below the wheel centre whatever the axle tilt, so there are no cylinder
  edge contacts to chatter on a rolling axle; the hinge about the axle makes the sphere
  roll like a wheel, and friction resists lateral slip.
* **Drives** are the paper's PD velocity loop (Kp, Kd of §VI) as MuJoCo's own affine
  actuator ``tau = Kp (omega_ref - omega)`` with force limit, and the D term on the
  measured speed in its exact equivalent, joint armature ``Kd`` (``-Kd d(omega)/dt``
  is an added inertia).  The D term on the reference is zero between setpoint changes
  (setpoints are held over a control period) and is left out.
* **Contacts**: elliptic friction cone with ``impratio`` > 1 (MuJoCo's advice for
  preventing slip), Coulomb friction ``mu``.
* **Terrain** is an ``hfield`` (a union of triangular prisms, MuJoCo triangulating each
  cell like :class:`~asoc_ros.terrain.Terrain`); a mesh geom would collide as its convex
  hull.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from asoc_ros.checks import check_numbers
from asoc_ros.params import param
from asoc_ros.robot_description import JointNames, RobotDescription
from asoc_ros.terrain import Terrain


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Physics parameters of the emulated robot.

    Attributes:
        timestep: Physics timestep, s.
        control_period: Period at which wheel setpoints change, s; must be a whole
            multiple of ``timestep``.
        friction: Coulomb friction coefficient mu between wheels and terrain.
        kp: Wheel PD velocity loop proportional gain, N m s/rad (paper: 7.3).
        kd: Wheel PD velocity loop derivative gain, N m s^2/rad (paper: 0.02).
        torque_limit: Wheel drive torque limit, N m.
        impratio: Frictional-to-normal constraint impedance ratio (> 1 resists slip).
        alpha_damping: Viscous damping of the passive caster joints, N m s/rad.
        beta_damping: Viscous damping of the passive axle roll joints, N m s/rad.
        beta_limit_deg: Range of the axle roll joints, degrees.
    """

    timestep: float = param(0.002, 'physics timestep, s', 1e-4, 0.01)
    control_period: float = param(0.01, 'setpoint hold period, s (a multiple of timestep)',
                                  1e-4, 0.1)
    friction: float = param(1.0, 'Coulomb friction mu', 0.05, 3.0)
    kp: float = param(7.3, 'wheel PD velocity loop Kp, N m s/rad', 0.01, 1000.0)
    kd: float = param(0.02, 'wheel PD velocity loop Kd, N m s^2/rad', 0.0, 10.0)
    torque_limit: float = param(10.0, 'wheel torque limit, N m', 0.01, 1000.0)
    impratio: float = 10.0
    alpha_damping: float = 0.02
    beta_damping: float = 0.05
    beta_limit_deg: float = 60.0

    def __post_init__(self) -> None:
        check_numbers(self, positive=('timestep', 'control_period', 'friction', 'kp',
                                      'torque_limit', 'impratio', 'beta_limit_deg'),
                      nonnegative=('kd', 'alpha_damping', 'beta_damping'))
        if self.beta_limit_deg >= 85.0:
            raise ValueError('beta_limit_deg must be < 85')
        ratio = self.control_period / self.timestep
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(f'control_period {self.control_period} s must be a whole '
                             f'multiple of timestep {self.timestep} s (ratio {ratio:.6g})')

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period / self.timestep))


def _box_inertia(mass, sx, sy, sz):
    return (mass * (sy ** 2 + sz ** 2) / 12.0, mass * (sx ** 2 + sz ** 2) / 12.0,
            mass * (sx ** 2 + sy ** 2) / 12.0)


def build_mjcf(robot: RobotDescription, config: SimConfig, terrain: Terrain) -> str:
    """MJCF text of the robot on the terrain (hfield data is set after compiling).

    The robot starts at the world origin, its wheels just above the terrain there;
    :class:`~asoc_ros.sim.world.World` places and settles it.
    """
    r, h = robot.body_radius, robot.h
    rad = robot.wheel_radius
    lo, ls = robot.l_offset, robot.l_split
    side = robot.body_length
    thickness = 0.06
    radius_x, radius_y = terrain.half_extent
    z_min, z_max = float(terrain.heights.min()), float(terrain.heights.max())
    elevation = max(z_max - z_min, 1e-4)
    rows, cols = terrain.heights.shape
    start_z = float(terrain.height(0.0, 0.0)) + rad + h + 0.02
    ixx, iyy, izz = _box_inertia(robot.body_mass, side, side, thickness)
    wheel_i = 0.5 * robot.wheel_mass * rad ** 2
    wheel_lat = 0.25 * robot.wheel_mass * rad ** 2
    spring_ref = 0.0
    suspension = robot.suspension_travel > 0.0
    if suspension:
        # Pre-load the spring so it sits mid-travel under the static load.
        load = robot.mass * 9.81 / robot.num_modules
        spring_ref = -load / robot.suspension_stiffness
    mu = config.friction
    modules = []
    for n in range(1, robot.num_modules + 1):
        zeta = 2.0 * math.pi * (n - 1) / robot.num_modules
        x, y = r * math.cos(zeta), r * math.sin(zeta)
        susp = (f'<joint name="asoc_{n}_suspension" type="slide" axis="0 0 1" limited="true" '
                f'range="{-robot.suspension_travel} {robot.suspension_travel}" '
                f'stiffness="{robot.suspension_stiffness}" springref="{spring_ref}" '
                f'damping="{robot.suspension_damping}"/>' if suspension else '')
        wheels = []
        for m, sign in ((1, -1.0), (2, 1.0)):  # wheel 1 on the right (-y of the heading)
            wheels.append(f'''
            <body name="asoc_{n}_wheel_{m}" pos="0 {sign * ls / 2} 0">
              <joint name="asoc_{n}_wheel_{m}" type="hinge" axis="0 1 0" armature="{config.kd}"/>
              <inertial pos="0 0 0" mass="{robot.wheel_mass}" diaginertia="{wheel_lat} {wheel_i} {wheel_lat}"/>
              <geom name="asoc_{n}_wheel_{m}" type="sphere" size="{rad}" class="wheel"/>
              <geom type="cylinder" size="{rad * 0.98} {robot.wheel_width / 2}" zaxis="0 1 0" class="visual" rgba="0.15 0.15 0.15 1"/>
            </body>''')
        modules.append(f'''
      <body name="asoc_{n}_carriage" pos="{x} {y} 0">
        {susp}
        <inertial pos="0 0 0" mass="{robot.link_mass * 0.5}" diaginertia="1e-4 1e-4 1e-4"/>
        <body name="asoc_{n}_link">
          <joint name="asoc_{n}_alpha" type="hinge" axis="0 0 1" damping="{config.alpha_damping}"/>
          <inertial pos="{-lo / 2} 0 {-h / 2}" mass="{robot.link_mass * 0.5}" diaginertia="1e-4 1e-4 1e-4"/>
          <geom type="capsule" fromto="0 0 0 0 0 {-h}" size="0.012" class="visual"/>
          <geom type="capsule" fromto="0 0 {-h} {-lo} 0 {-h}" size="0.012" class="visual"/>
          <body name="asoc_{n}_axle" pos="{-lo} 0 {-h}">
            <joint name="asoc_{n}_beta" type="hinge" axis="1 0 0" limited="true"
                   range="{-config.beta_limit_deg} {config.beta_limit_deg}" damping="{config.beta_damping}"/>
            <inertial pos="0 0 0" mass="{robot.axle_mass}" diaginertia="{robot.axle_mass * ls ** 2 / 12} 1e-4 {robot.axle_mass * ls ** 2 / 12}"/>
            <geom type="capsule" fromto="0 {-ls / 2} 0 0 {ls / 2} 0" size="0.01" class="visual"/>
            <site name="asoc_{n}_axle" pos="0 0 0" size="0.015"/>
            {''.join(wheels)}
          </body>
        </body>
      </body>''')
    return f'''<mujoco model="asoc_robot">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="{config.timestep}" integrator="implicitfast" cone="elliptic"
          impratio="{config.impratio}" gravity="0 0 -9.81"/>
  <default>
    <default class="wheel">
      <geom contype="2" conaffinity="0" friction="{mu} 0.005 0.0001" condim="3" rgba="0.2 0.2 0.2 0.3"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0" rgba="0.6 0.6 0.65 1"/>
    </default>
  </default>
  <asset>
    <hfield name="terrain" nrow="{rows}" ncol="{cols}" size="{radius_x} {radius_y} {elevation} 0.1"/>
  </asset>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="terrain" type="hfield" hfield="terrain" contype="1" conaffinity="2"
          pos="{terrain.config.center_x} {terrain.config.center_y} {z_min}"
          friction="{mu} 0.005 0.0001" rgba="0.55 0.5 0.4 1"/>
    <body name="chassis" pos="0 0 {start_z}">
      <freejoint name="base"/>
      <inertial pos="0 0 0" mass="{robot.body_mass}" diaginertia="{ixx} {iyy} {izz}"/>
      <geom type="box" size="{side / 2} {side / 2} {thickness / 2}" class="visual" rgba="0.3 0.4 0.7 1"/>
      <site name="imu" pos="0 0 0" size="0.02"/>
      {''.join(modules)}
    </body>
  </worldbody>
  <actuator>
    {''.join(f'<general name="{j}_drive" joint="{j}" gainprm="{config.kp}" biastype="affine" biasprm="0 0 {-config.kp}" forcerange="{-config.torque_limit} {config.torque_limit}"/>' for j in JointNames(robot.num_modules).wheel)}
  </actuator>
  <sensor>
    {''.join(f'<jointpos name="{j}_pos" joint="{j}"/><jointvel name="{j}_vel" joint="{j}"/>' for kind in ('wheel', 'alpha', 'beta') for j in getattr(JointNames(robot.num_modules), kind))}
    {''.join(f'<jointpos name="{j}_pos" joint="{j}"/><jointvel name="{j}_vel" joint="{j}"/>' for j in JointNames(robot.num_modules).suspension) if suspension else ''}
    {''.join(f'<actuatorfrc name="{j}_effort" actuator="{j}_drive"/>' for j in JointNames(robot.num_modules).wheel)}
    {''.join(f'<force name="asoc_{n}_axle_force" site="asoc_{n}_axle"/><torque name="asoc_{n}_axle_torque" site="asoc_{n}_axle"/>' for n in range(1, robot.num_modules + 1))}
    <accelerometer name="imu_accel" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <framepos name="base_pos" objtype="body" objname="chassis"/>
    <framequat name="base_quat" objtype="body" objname="chassis"/>
    <framelinvel name="base_linvel" objtype="body" objname="chassis"/>
    <frameangvel name="base_angvel" objtype="body" objname="chassis"/>
  </sensor>
</mujoco>'''


def hfield_data(terrain: Terrain) -> np.ndarray:
    """Terrain heights normalised to [0, 1] for ``model.hfield_data`` (row-major)."""
    z = terrain.heights
    span = z.max() - z.min()
    if span <= 0.0:
        return np.zeros(z.size)
    return ((z - z.min()) / span).ravel()
