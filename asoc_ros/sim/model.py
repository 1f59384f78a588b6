"""
The MuJoCo model built from the robot description: the paper's ASOC robot on a height field.

There is no XML: :func:`build_spec` builds the model with ``mujoco.MjSpec`` from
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

from asoc_ros.checks import check_numbers
from asoc_ros.params import param
from asoc_ros.robot_description import BODY_THICKNESS, JointNames, RobotDescription
from asoc_ros.terrain import Terrain
import mujoco
import numpy as np

#: Rotation taking a geom's z axis to y (a wheel's cylinder along its axle).
_Z_TO_Y = (math.cos(-math.pi / 4), math.sin(-math.pi / 4), 0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """
    Physics parameters of the emulated robot.

    :ivar timestep: Physics timestep, s.
    :ivar control_period: Period at which wheel setpoints change, s; must be a whole
        multiple of ``timestep``.
    :ivar friction: Coulomb friction coefficient mu between wheels and terrain.
    :ivar kp: Wheel PD velocity loop proportional gain, N m s/rad (paper: 7.3).
    :ivar kd: Wheel PD velocity loop derivative gain, N m s^2/rad (paper: 0.02).
    :ivar torque_limit: Wheel drive torque limit, N m.
    :ivar impratio: Frictional-to-normal constraint impedance ratio (> 1 resists slip).
    :ivar alpha_damping: Viscous damping of the passive caster joints, N m s/rad.
    :ivar beta_damping: Viscous damping of the passive axle roll joints, N m s/rad.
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

    def __post_init__(self) -> None:
        check_numbers(self, positive=('timestep', 'control_period', 'friction', 'kp',
                                      'torque_limit', 'impratio'),
                      nonnegative=('kd', 'alpha_damping', 'beta_damping'))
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


def build_spec(robot: RobotDescription, config: SimConfig, terrain: Terrain) -> mujoco.MjSpec:
    """
    Return the robot on the terrain as a :class:`mujoco.MjSpec` (``.compile()`` gives the model).

    The robot starts at the world origin, its wheels just above the terrain there;
    :class:`~asoc_ros.sim.world.World` places and settles it.
    """
    names = JointNames(robot.num_modules)
    r, h = robot.body_radius, robot.h
    rad = robot.wheel_radius
    lo, ls = robot.l_offset, robot.l_split
    side = robot.body_length
    thickness = BODY_THICKNESS
    radius_x, radius_y = terrain.half_extent
    z_min, z_max = float(terrain.heights.min()), float(terrain.heights.max())
    rows, cols = terrain.heights.shape
    start_z = float(terrain.height(0.0, 0.0)) + rad + h + 0.02
    suspension = robot.suspension_travel > 0.0
    spring_ref = -robot.mass * 9.81 / robot.num_modules / robot.suspension_stiffness \
        if suspension else 0.0
    mu = [config.friction, 0.005, 0.0001]

    spec = mujoco.MjSpec()
    spec.modelname = 'asoc_robot'
    spec.compiler.degree = True
    spec.compiler.autolimits = True
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = config.impratio
    spec.option.gravity = [0.0, 0.0, -9.81]
    wheel = spec.add_default('wheel', spec.default)
    wheel.geom.contype, wheel.geom.conaffinity = 2, 0
    wheel.geom.friction, wheel.geom.condim = mu, 3
    wheel.geom.rgba = [0.2, 0.2, 0.2, 0.3]
    visual = spec.add_default('visual', spec.default)
    visual.geom.contype = visual.geom.conaffinity = 0
    visual.geom.group, visual.geom.mass = 1, 0.0
    visual.geom.rgba = [0.6, 0.6, 0.65, 1.0]
    spec.add_hfield(name='terrain', nrow=rows, ncol=cols,
                    size=[radius_x, radius_y, max(z_max - z_min, 1e-4), 0.1],
                    userdata=hfield_data(terrain).tolist())
    world = spec.worldbody
    world.add_light(pos=[0, 0, 6], dir=[0, 0, -1])
    world.add_geom(name='terrain', type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname='terrain',
                   contype=1, conaffinity=2, pos=[terrain.config.center_x,
                                                  terrain.config.center_y, z_min],
                   friction=mu, rgba=[0.55, 0.5, 0.4, 1.0])
    chassis = world.add_body(name='chassis', pos=[0, 0, start_z], mass=robot.body_mass,
                             ipos=[0, 0, 0],
                             inertia=_box_inertia(robot.body_mass, side, side, thickness),
                             explicitinertial=True)
    chassis.add_freejoint(name='base')
    chassis.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_BOX,
                     size=[side / 2, side / 2, thickness / 2], rgba=[0.3, 0.4, 0.7, 1.0])
    chassis.add_site(name='imu', size=[0.02, 0.005, 0.005])
    small = [1e-4, 1e-4, 1e-4]
    wheel_i = 0.5 * robot.wheel_mass * rad ** 2
    wheel_lat = 0.25 * robot.wheel_mass * rad ** 2
    for n in range(1, robot.num_modules + 1):
        p = names.module(n)
        zeta = 2.0 * math.pi * (n - 1) / robot.num_modules
        carriage = chassis.add_body(name=f'{p}_carriage', pos=[r * math.cos(zeta),
                                                               r * math.sin(zeta), 0],
                                    mass=robot.link_mass * 0.5, inertia=small, ipos=[0, 0, 0],
                                    explicitinertial=True)
        if suspension:
            carriage.add_joint(name=f'{p}_suspension', type=mujoco.mjtJoint.mjJNT_SLIDE,
                               axis=[0, 0, 1], range=[-robot.suspension_travel,
                                                      robot.suspension_travel],
                               limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                               stiffness=robot.suspension_stiffness, springref=spring_ref,
                               damping=robot.suspension_damping)
        link = carriage.add_body(name=f'{p}_link', mass=robot.link_mass * 0.5,
                                 ipos=[-lo / 2, 0, -h / 2], inertia=small,
                                 explicitinertial=True)
        link.add_joint(name=f'{p}_alpha', type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                       damping=config.alpha_damping)
        link.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, -h],
                      size=[0.012, 0, 0])
        link.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[0, 0, -h, -lo, 0, -h], size=[0.012, 0, 0])
        axle_i = robot.axle_mass * ls ** 2 / 12
        axle = link.add_body(name=f'{p}_axle', pos=[-lo, 0, -h], mass=robot.axle_mass,
                             ipos=[0, 0, 0],
                             inertia=[axle_i, 1e-4, axle_i], explicitinertial=True)
        axle.add_joint(name=f'{p}_beta', type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0],
                       range=[-robot.beta_limit_deg, robot.beta_limit_deg],
                       limited=mujoco.mjtLimited.mjLIMITED_TRUE, damping=config.beta_damping)
        axle.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[0, -ls / 2, 0, 0, ls / 2, 0], size=[0.01, 0, 0])
        axle.add_site(name=f'{p}_axle', size=[0.015, 0.005, 0.005])
        for m, sign in ((1, -1.0), (2, 1.0)):  # wheel 1 on the right (-y of the heading)
            w = axle.add_body(name=f'{p}_wheel_{m}', pos=[0, sign * ls / 2, 0], ipos=[0, 0, 0],
                              mass=robot.wheel_mass, inertia=[wheel_lat, wheel_i, wheel_lat],
                              explicitinertial=True)
            w.add_joint(name=f'{p}_wheel_{m}', type=mujoco.mjtJoint.mjJNT_HINGE,
                        axis=[0, 1, 0], armature=config.kd)
            w.add_geom(wheel, name=f'{p}_wheel_{m}', type=mujoco.mjtGeom.mjGEOM_SPHERE,
                       size=[rad, 0, 0])
            w.add_geom(visual, type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[rad * 0.98, robot.wheel_width / 2, 0], quat=_Z_TO_Y,
                       rgba=[0.15, 0.15, 0.15, 1.0])
    for j in names.wheel:
        spec.add_actuator(name=f'{j}_drive', target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gainprm=[config.kp] + [0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                          biasprm=[0, 0, -config.kp] + [0] * 7,
                          forcerange=[-config.torque_limit, config.torque_limit],
                          forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE)
    S, O = mujoco.mjtSensor, mujoco.mjtObj  # noqa: E741 - short names for a long table
    joints = names.wheel + names.alpha + names.beta + (names.suspension if suspension else [])
    for j in joints:
        spec.add_sensor(name=f'{j}_pos', type=S.mjSENS_JOINTPOS, objtype=O.mjOBJ_JOINT, objname=j)
        spec.add_sensor(name=f'{j}_vel', type=S.mjSENS_JOINTVEL, objtype=O.mjOBJ_JOINT, objname=j)
    for j in names.wheel:
        spec.add_sensor(name=f'{j}_effort', type=S.mjSENS_ACTUATORFRC,
                        objtype=O.mjOBJ_ACTUATOR, objname=f'{j}_drive')
    for a in names.axle:
        spec.add_sensor(name=f'{a}_force', type=S.mjSENS_FORCE, objtype=O.mjOBJ_SITE, objname=a)
        spec.add_sensor(name=f'{a}_torque', type=S.mjSENS_TORQUE, objtype=O.mjOBJ_SITE, objname=a)
    for name, kind in (('imu_accel', S.mjSENS_ACCELEROMETER), ('imu_gyro', S.mjSENS_GYRO),
                       ('imu_quat', S.mjSENS_FRAMEQUAT)):
        spec.add_sensor(name=name, type=kind, objtype=O.mjOBJ_SITE, objname='imu')
    for name, kind in (('base_pos', S.mjSENS_FRAMEPOS), ('base_quat', S.mjSENS_FRAMEQUAT),
                       ('base_linvel', S.mjSENS_FRAMELINVEL),
                       ('base_angvel', S.mjSENS_FRAMEANGVEL)):
        spec.add_sensor(name=name, type=kind, objtype=O.mjOBJ_BODY, objname='chassis')
    return spec


def hfield_data(terrain: Terrain) -> np.ndarray:
    """Terrain heights normalised to [0, 1] for ``model.hfield_data`` (row-major)."""
    z = terrain.heights
    span = z.max() - z.min()
    if span <= 0.0:
        return np.zeros(z.size)
    return ((z - z.min()) / span).ravel()
