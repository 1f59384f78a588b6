#!/usr/bin/env python3
"""
Report: what each terrain sigma produces, and how well the wheels keep contact.

For sigma = 0, 1.5, 3.0, 4.5 cm (and 2.2 cm, any value works) over three terrain seeds:
the measured elevation std, the maximum and 99th-percentile triangle inclination (the
paper: "approximately 0, 20, 35, 45 degrees"), and the fraction of time each wheel
carries more than 1 N while the robot drives at 1.2 m/s diagonally across the terrain
with the kinematic controller (ground-truth alpha, beta, gamma), with the default
suspension and with rigid modules (suspension_travel = 0), side by side.
Run: ``./run.sh bench terrain``.
"""
import dataclasses
import sys

from asoc_ros.geometry import yaw_of
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.robot_description import load_robot_description
from asoc_ros.sim.world import World
from asoc_ros.terrain import Terrain, TerrainConfig
import numpy as np

SIGMAS = (0.0, 0.015, 0.022, 0.03, 0.045)
SEEDS = (0, 1, 2)
CONTACT_N = 1.0
SECONDS = 4.0


def contact_fraction(robot, sigma, seed):
    world = World(robot, terrain=TerrainConfig(sigma=sigma, seed=seed))
    kin = AsocKinematics(robot)
    velocity = np.array([1.0, 0.66])  # inertial, m/s
    touching = []
    for _ in range(int(SECONDS / world.config.control_period)):
        reading = world.read()
        yaw = yaw_of(reading.base_orientation)
        c, s = np.cos(yaw), np.sin(yaw)
        body = [c * velocity[0] + s * velocity[1], -s * velocity[0] + c * velocity[1], 0.0]
        beta, gamma = world.terrain_inclination()
        world.step(kin.wheel_speeds(body, reading.alpha, beta, gamma).ravel())
        touching.append(world.wheel_normal_forces().ravel() > CONTACT_N)
    return np.mean(touching, axis=0)


def main() -> int:
    robot = load_robot_description()
    rigid = dataclasses.replace(robot, suspension_travel=0.0)
    print(f'terrain spacing {TerrainConfig().spacing} m, field {TerrainConfig().size} m, '
          f'seeds {SEEDS}; contact = normal force > {CONTACT_N} N over {SECONDS} s at 1.2 m/s')
    print(f'{"sigma":>6} | {"measured":>8} | {"max incl":>8} | {"p99 incl":>8} | '
          f'{"contact, suspension (mean / worst wheel)":>40} | {"contact, rigid":>16}')
    for sigma in SIGMAS:
        stats = [Terrain(TerrainConfig(sigma=sigma, seed=s)).statistics() for s in SEEDS]
        sprung = np.array([contact_fraction(robot, sigma, s) for s in SEEDS])
        stiff = np.array([contact_fraction(rigid, sigma, s) for s in SEEDS])
        print(f'{sigma * 100:4.1f}cm | {np.mean([s["sigma_m"] for s in stats]) * 100:6.2f}cm | '
              f'{np.mean([s["max_inclination_deg"] for s in stats]):6.1f}° | '
              f'{np.mean([s["p99_inclination_deg"] for s in stats]):6.1f}° | '
              f'{sprung.mean():>26.3f} / {sprung.mean(axis=0).min():.3f}    | '
              f'{stiff.mean():.3f} / {stiff.mean(axis=0).min():.3f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
