"""
Where a run starts, and the parameters that make a graph run a headless trial (no rclpy).

The odometry is told its start pose, as ``experiments`` tells its trial's and as any
localisation is given an initial pose: the pose the robot settles to on its terrain,
found by a world of its own built from the sim's parameters, never by reaching into a
running sim (the nodes may be on other hosts).  The launch file and the realtime bench
take their per-node parameters from :func:`trial_parameters`, bringup from its two parts
(:func:`sim_parameters`, and :func:`odometry_start` of its sim node's parameters), so
all three run the configuration ``closed_loop.run_trial`` runs for the same seed.
"""

from __future__ import annotations

from asoc_ros.robot_description import RobotDescription
from asoc_ros.sim.world import SimConfig, World
from asoc_ros.terrain import TerrainConfig


def sensor_seeds(seed: int) -> tuple[int, int]:
    """Return trial ``seed``'s sensor noise and position fix seeds (the sim's two)."""
    return 1000 + seed, 2000 + seed


def start_pose(world: World) -> tuple[float, float, float, float]:
    """
    Return the robot's pose now as an odometry is told its start: (x, y, yaw, z).

    x, y and yaw are MuJoCo's (``World.base_pose``), z the base position sensor's height.
    """
    return (*world.base_pose(), float(world.read().base_position[2]))


def settled_start(robot: RobotDescription, physics: SimConfig, terrain: TerrainConfig,
                  x: float = 0.0, y: float = 0.0,
                  yaw: float = 0.0) -> tuple[float, float, float, float]:
    """
    Return where the robot rests after a sim's reset to (x, y, yaw): (x, y, yaw, z).

    :param robot: The robot description.
    :param physics: The sim's physics parameters.
    :param terrain: Its terrain (sigma, seed).
    :param x: The sim's ``start_x``, m,
    :param y: ``start_y``, m, and
    :param yaw: ``start_yaw``, rad.
    """
    world = World(robot, physics, terrain)
    world.reset(x=x, y=y, yaw=yaw)
    return start_pose(world)


def sim_parameters(sigma: float, seed: int) -> dict:
    """Return the sim's parameters for trial ``seed``: its terrain and sensor seeds."""
    noise, fixes = sensor_seeds(seed)
    return {'terrain.sigma': sigma, 'terrain.seed': seed, 'noise_seed': noise,
            'fix_seed': fixes}


def odometry_start(robot: RobotDescription, physics: SimConfig, terrain: TerrainConfig,
                   x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> dict:
    """Return the odometry's ``initial_*`` parameters: :func:`settled_start`'s pose."""
    x0, y0, yaw0, z0 = settled_start(robot, physics, terrain, x, y, yaw)
    return {'initial_x': x0, 'initial_y': y0, 'initial_yaw': yaw0, 'initial_z': z0}


def trial_parameters(robot: RobotDescription, sigma: float, seed: int,
                     physics: SimConfig = SimConfig()) -> dict[str, dict]:
    """
    Return, per node, the parameters that make a graph run trial ``seed``'s configuration.

    The sim's terrain and its sensors' seeds are ``closed_loop.run_trial``'s
    (:func:`sim_parameters`); the odometry starts at the pose the robot settles to from
    the sim's default start, (0, 0, 0) (:func:`odometry_start`).

    :param robot: The robot description.
    :param sigma: Terrain roughness, m.
    :param seed: Terrain seed.
    :param physics: The sim's physics parameters.

    :return: ``{'sim': {...}, 'odometry': {...}}``, parameter name to value.
    """
    return {'sim': sim_parameters(sigma, seed),
            'odometry': odometry_start(robot, physics, TerrainConfig(sigma=sigma, seed=seed))}
