"""
Headless MuJoCo world of the ASOC robot: the API the sim node and experiments share.

``World.reset(seed, sigma)`` builds (or reuses) the model for a terrain, places the robot
and lets it settle; ``World.step(setpoints)`` holds wheel velocity setpoints for one
control period.  Everything is read through MuJoCo's named accessors
(``data.joint(name)``, ``data.sensor(name)``); the names are resolved to index arrays once
per model so a read is a handful of numpy takes.

Timing: ``mj_step`` computes sensors during its forward pass, before integrating, so
sensor data read after a step belongs to the *pre-step* time.  :class:`Reading` carries
that time as ``stamp``; every value in it is a sensor value, so the whole reading is
consistent at one instant.

The accelerometer is the exception that makes a reading like a real IMU's: its specific
force is the *mean* over the last control period (the body's change of velocity between
two readings over the time between them, minus gravity, in the IMU frame), as an IMU's
filtered or delta-velocity output is.  MuJoCo's accelerometer is instantaneous, and
sampled once per period it aliases the contact and drive vibrations: integrated, it lost
40 % of the body's velocity in the first half second of the square.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

from asoc_ros.geometry import quat_to_matrix, yaw_of, yaw_quaternion
from asoc_ros.robot_description import JointNames, RobotDescription
from asoc_ros.sim.model import build_spec, hfield_data, SimConfig
from asoc_ros.terrain import Terrain, TerrainConfig
import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class Reading:
    """
    One consistent set of sensor values (see the module docstring for ``stamp``).

    Arrays are ordered module by module; wheels with wheel 1 first.
    """

    stamp: float
    wheel_position: np.ndarray      # (2N,) rad
    wheel_velocity: np.ndarray      # (2N,) rad/s
    wheel_effort: np.ndarray        # (2N,) N m
    alpha: np.ndarray               # (N,) rad, caster heading in the body frame
    alpha_rate: np.ndarray          # (N,)
    beta: np.ndarray                # (N,) rad, axle roll
    beta_rate: np.ndarray           # (N,)
    suspension: np.ndarray          # (N,) m (zeros when rigid)
    suspension_rate: np.ndarray     # (N,)
    axle_force: np.ndarray          # (N, 3) N, in the axle frame, load on the axle > 0 in z
    axle_torque: np.ndarray         # (N, 3) N m, in the axle frame
    imu_orientation: np.ndarray     # (4,) w x y z
    imu_angular_velocity: np.ndarray  # (3,) rad/s, body frame
    imu_linear_acceleration: np.ndarray  # (3,) m/s^2, body frame (specific force)
    base_position: np.ndarray       # (3,) ground truth, world
    base_orientation: np.ndarray    # (4,) w x y z, ground truth
    base_linear_velocity: np.ndarray  # (3,) ground truth, world frame
    base_angular_velocity: np.ndarray  # (3,) ground truth, world frame


class World:
    """
    The robot on a rough terrain, stepped at the control period.

    :param robot: The robot description (``config/robot.yaml`` by default).
    :param config: Physics parameters.
    :param terrain: Terrain parameters (its sigma and seed are what ``reset`` changes).
    :param settle_time: Seconds of physics with the wheels braked after placing the robot.
    """

    def __init__(self, robot: Optional[RobotDescription] = None,
                 config: SimConfig = SimConfig(),
                 terrain: TerrainConfig = TerrainConfig(),
                 settle_time: float = 1.0) -> None:
        if robot is None:
            from asoc_ros.robot_description import load_robot_description
            robot = load_robot_description()
        if not math.isfinite(settle_time) or settle_time < 0.0:
            raise ValueError(f'settle_time must be >= 0, got {settle_time}')
        self.robot = robot
        self.config = config
        self.settle_time = settle_time
        self.names = JointNames(robot.num_modules)
        self._terrain_config = terrain
        self.terrain: Optional[Terrain] = None
        self.model: Optional[mujoco.MjModel] = None
        self.data: Optional[mujoco.MjData] = None
        self._setpoints = np.zeros(robot.num_wheels)
        self.reset()

    # ------------------------------------------------------------------ set-up

    def _build(self, terrain_config: TerrainConfig) -> None:
        terrain = Terrain(terrain_config)
        model = build_spec(self.robot, self.config, terrain).compile()
        model.hfield_data[:] = hfield_data(terrain)
        self.terrain, self.model = terrain, model
        self.data = mujoco.MjData(model)
        self._index_sensors()
        self._wheel_geoms = np.array([model.geom(name).id for name in self.names.wheel])
        self._axle_bodies = np.array([model.body(name).id for name in self.names.axle])
        self._wheel_bodies = np.array([model.body(name).id for name in self.names.wheel])
        self._chassis = model.body('chassis').id
        self._wheel_index = {geom: k for k, geom in enumerate(self._wheel_geoms.tolist())}
        self._beta_qpos = np.array([model.joint(j).qposadr[0] for j in self.names.beta])
        self._free_qpos = model.joint('base').qposadr[0]
        self._actuators = np.array([model.actuator(f'{j}_drive').id for j in self.names.wheel])
        self._gravity = np.array(model.opt.gravity)

    def _sensor_index(self, names: list[str]) -> np.ndarray:
        idx = []
        for name in names:
            sensor = self.model.sensor(name)
            idx.extend(range(sensor.adr[0], sensor.adr[0] + sensor.dim[0]))
        return np.array(idx, dtype=int)

    def _index_sensors(self) -> None:
        names = self.names
        suspension = self.robot.suspension_travel > 0.0
        self._idx = {
            'wheel_position': [f'{j}_pos' for j in names.wheel],
            'wheel_velocity': [f'{j}_vel' for j in names.wheel],
            'wheel_effort': [f'{j}_effort' for j in names.wheel],
            'alpha': [f'{j}_pos' for j in names.alpha],
            'alpha_rate': [f'{j}_vel' for j in names.alpha],
            'beta': [f'{j}_pos' for j in names.beta],
            'beta_rate': [f'{j}_vel' for j in names.beta],
            'suspension': [f'{j}_pos' for j in names.suspension] if suspension else [],
            'suspension_rate': [f'{j}_vel' for j in names.suspension] if suspension else [],
            'axle_force': [f'{a}_force' for a in self.names.axle],
            'axle_torque': [f'{a}_torque' for a in self.names.axle],
            'imu_orientation': ['imu_quat'], 'imu_angular_velocity': ['imu_gyro'],
            'imu_linear_acceleration': ['imu_accel'], 'base_position': ['base_pos'],
            'base_orientation': ['base_quat'], 'base_linear_velocity': ['base_linvel'],
            'base_angular_velocity': ['base_angvel'],
        }
        self._idx = {key: self._sensor_index(value) for key, value in self._idx.items()}

    def reset(self, seed: Optional[int] = None, sigma: Optional[float] = None,
              x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> Reading:
        """
        Put the robot at (x, y, yaw) on a (possibly new) terrain and lets it settle.

        :param seed: Terrain seed (unchanged when None).
        :param sigma: Terrain elevation standard deviation in m (unchanged when None).
        :param x: Start position, m.
        :param y: Start position, m.
        :param yaw: Start heading, rad.  The casters start aligned with the body x axis.

        :return: The reading after settling, at time 0.
        """
        for name, value in (('x', x), ('y', y), ('yaw', yaw)):
            if not math.isfinite(value):
                raise ValueError(f'{name} must be finite, got {value}')
        changes = {}
        if seed is not None:
            changes['seed'] = seed
        if sigma is not None:
            changes['sigma'] = sigma
        terrain_config = dataclasses.replace(self._terrain_config, **changes)
        if self.model is None or terrain_config != self._terrain_config:
            self._terrain_config = terrain_config
            self._build(terrain_config)
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        # Clear the highest point under the footprint so no wheel starts inside the ground.
        reach = self.robot.body_radius + self.robot.l_offset + self.robot.wheel_radius
        gx, gy = np.meshgrid(np.linspace(x - reach, x + reach, 25),
                             np.linspace(y - reach, y + reach, 25))
        ground = float(self.terrain.height(gx, gy).max())
        q = self._free_qpos
        data.qpos[q:q + 3] = (x, y, ground + self.robot.wheel_radius + self.robot.h + 0.01)
        data.qpos[q + 3:q + 7] = yaw_quaternion(yaw)
        self._setpoints = np.zeros(self.robot.num_wheels)
        self._mean_acceleration = None  # no period stepped yet: MuJoCo's own reading
        data.ctrl[self._actuators] = 0.0
        settle_steps = int(round(self.settle_time / self.config.timestep))
        if settle_steps:
            mujoco.mj_step(model, data, nstep=settle_steps)
        data.time = 0.0
        mujoco.mj_forward(model, data)
        self._sensor_time = 0.0  # the forward pass's sensors are the state now
        return self.read()

    # ------------------------------------------------------------------ stepping

    @property
    def time(self) -> float:
        """Physics time of the current state, s."""
        return float(self.data.time)

    @property
    def setpoints(self) -> np.ndarray:
        """Wheel velocity setpoints now applied, rad/s (copy)."""
        return self._setpoints.copy()

    def step(self, wheel_setpoints: Optional[np.ndarray] = None) -> float:
        """
        Hold wheel velocity setpoints (rad/s, 2N, module by module) for one period.

        :param wheel_setpoints: New setpoints, or None to keep the current ones.

        :return: The physics time after the step.

        :raises ValueError: on a wrong length or a non-finite value (nothing is applied).
        """
        if wheel_setpoints is not None:
            values = np.asarray(wheel_setpoints, dtype=float).reshape(-1)
            if values.size != self.robot.num_wheels:
                raise ValueError(f'expected {self.robot.num_wheels} wheel setpoints, '
                                 f'got {values.size}')
            if not np.all(np.isfinite(values)):
                raise ValueError('wheel setpoints must be finite')
            self._setpoints = values.copy()
            self.data.ctrl[self._actuators] = values
        velocity = self.data.sensordata[self._idx['base_linear_velocity']]
        before, since = velocity.copy(), self._sensor_time
        mujoco.mj_step(self.model, self.data, nstep=self.config.substeps)
        # Both velocities are sensor values, so their difference over the time between
        # them is exactly the mean acceleration: the period, but 8 ms after a reset, whose
        # forward pass gave the sensors at 0 and the step the last substep's, at 8 ms.
        self._sensor_time = self.time - self.config.timestep
        self._mean_acceleration = (self.data.sensordata[self._idx['base_linear_velocity']]
                                   - before) / (self._sensor_time - since)
        return self.time

    # ------------------------------------------------------------------ reading

    def joint(self, name: str):
        """Return the named joint's MuJoCo accessor (``.qpos``, ``.qvel``)."""
        return self.data.joint(name)

    def sensor(self, name: str):
        """Return the named sensor's MuJoCo accessor (``.data``)."""
        return self.data.sensor(name)

    def read(self) -> Reading:
        """All sensors, stamped with the time they belong to (the pre-step time)."""
        sd = self.data.sensordata
        n = self.robot.num_modules
        values = {key: sd[idx] for key, idx in self._idx.items()}
        if values['suspension'].size == 0:
            values['suspension'] = np.zeros(n)
            values['suspension_rate'] = np.zeros(n)
        # MuJoCo's force/torque sensors give the child's (axle's) interaction with its
        # parent (the link) pointing from child to parent; we report the load the axle
        # carries, which at rest points up (+z) in the axle frame.
        values['axle_force'] = -values['axle_force'].reshape(n, 3)
        values['axle_torque'] = -values['axle_torque'].reshape(n, 3)
        if self._mean_acceleration is not None:
            # The IMU site sits at the chassis origin, where base_linear_velocity is taken.
            rotation = quat_to_matrix(values['imu_orientation'])
            values['imu_linear_acceleration'] = rotation.T @ (self._mean_acceleration
                                                              - self._gravity)
        return Reading(stamp=self._sensor_time, **values)

    def wheel_normal_forces(self) -> np.ndarray:
        """Ground truth: normal contact force on each wheel, N, shape (N, 2)."""
        forces = np.zeros(self.robot.num_wheels)
        data, model = self.data, self.model
        wrench = np.zeros(6)
        for i in range(data.ncon):
            contact = data.contact[i]
            for geom in (contact.geom1, contact.geom2):
                hit = np.nonzero(self._wheel_geoms == geom)[0]
                if hit.size:
                    mujoco.mj_contactForce(model, data, i, wrench)
                    forces[hit[0]] += wrench[0]
        return forces.reshape(self.robot.num_modules, 2)

    def wheel_contact_normals(self) -> np.ndarray:
        """
        Ground truth: unit terrain normal under each wheel (world), shape (N, 2, 3).

        The normal of the contact when the wheel touches, else the terrain triangle
        below the wheel centre.
        """
        return np.array(self._wheel_normals()).reshape(self.robot.num_modules, 2, 3)

    def _wheel_normals(self) -> list:
        # On floats, wheel by wheel: a step's eight lookups and few contacts cost numpy more
        # in calls than in arithmetic (194 -> 40 us for terrain_inclination, 2026-12-18).
        data = self.data
        normal_at = self.terrain.normal_at
        normals = [normal_at(x, y) for x, y, _ in data.xpos[self._wheel_bodies].tolist()]
        if data.ncon:
            # Each contact's geom1, then geom2; the last contact of a wheel wins.  The
            # frame's first row is the contact normal (geom1 to geom2); either way up, the
            # upward one is the terrain's.
            contacts = data.contact
            wheel_of = self._wheel_index
            for g1, g2, frame in zip(contacts.geom1.tolist(), contacts.geom2.tolist(),
                                     contacts.frame[:, :3].tolist()):
                for geom in (g1, g2):
                    wheel = wheel_of.get(geom)
                    if wheel is not None:
                        normals[wheel] = tuple(frame) if frame[2] > 0 else \
                            (-frame[0], -frame[1], -frame[2])
        return normals

    def terrain_inclination(self) -> tuple[np.ndarray, np.ndarray]:
        """
        Ground-truth terrain angles the controller's eq 9 needs.

        :return: ``beta`` (N,): each axle's roll relative to the body (the beta joint), and
        :return: ``gamma`` (N, 2): the angle between each wheel's forward motion on the terrain
        :return: (perpendicular to its axle and to the terrain normal) and the body x-y plane,
        :return: positive when the wheel climbs.
        """
        data = self.data
        beta = data.qpos[self._beta_qpos].copy()
        _, _, bx, _, _, by, _, _, bz = data.xmat[self._chassis].tolist()  # body z
        gamma = []
        for m, (nx, ny, nz) in zip(data.xmat[self._wheel_bodies].tolist(),
                                   self._wheel_normals()):
            ax, ay, az = m[1], m[4], m[7]  # the wheel's y axis: its axle
            fx, fy, fz = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx  # forward
            norm = math.sqrt(fx * fx + fy * fy + fz * fz)
            if not norm > 0.0:  # a wheel on its side: no forward direction (numpy gave NaN)
                gamma.append(math.nan)
                continue
            sine = (fx * bx + fy * by + fz * bz) / norm
            gamma.append(math.asin(min(max(sine, -1.0), 1.0)))
        return beta, np.array(gamma).reshape(self.robot.num_modules, 2)

    def base_pose(self) -> tuple[float, float, float]:
        """Ground truth (x, y, yaw) of the body now."""
        q = self._free_qpos
        qpos = self.data.qpos
        return float(qpos[q]), float(qpos[q + 1]), yaw_of(qpos[q + 3:q + 7])

    def off_terrain(self) -> Optional[str]:
        """
        Why the robot is no longer on the height field (None while it is).

        Off the field's edge (the body centre beyond it: the wheels are over nothing) or
        below the ground (fallen through it) -- either way it would fall for ever.
        """
        q = self._free_qpos
        x, y, z = (float(v) for v in self.data.qpos[q:q + 3])
        terrain = self.terrain
        rx, ry = terrain.half_extent
        cx, cy = terrain.x0 + rx, terrain.y0 + ry
        if not (abs(x - cx) <= rx and abs(y - cy) <= ry):
            return (f'the robot left the terrain at ({x:.2f}, {y:.2f}) m (the field spans '
                    f'+-{rx:.2f} m around ({cx:.2f}, {cy:.2f}))')
        ground = float(self.terrain.height(x, y))
        if z < ground - self.robot.wheel_radius:
            return f'the robot fell through the terrain (z {z:.2f} m, ground {ground:.2f} m)'
        return None
