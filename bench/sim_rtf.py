#!/usr/bin/env python3
"""
Benchmark: real-time factors of the emulated robot, side by side in one run.

* raw ``mj_step`` throughput of the model (the ceiling),
* the headless ``World`` (step + read every control period, as experiments use it),
* the ``sim`` node free-running (real_time_factor 0) with every sensor at 100 Hz,

for terrain sigma = 0 and 4.5 cm.  Targets (issue 3, 2-core machine): headless >= 15x
real time and within 1.5x of raw mj_step; node >= 5x.
Run: ``./run.sh bench sim`` (DDS stays on loopback).
"""
import os
import sys
import time

from asoc_ros.kinematics import AsocKinematics
from asoc_ros.sim.world import World
from asoc_ros.terrain import TerrainConfig
import mujoco
import numpy as np

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))


SIM_SECONDS = 10.0
TWIST = np.array([0.8, 0.4, 0.2])


def _setpoints(world: World) -> np.ndarray:
    reading = world.reset()
    return AsocKinematics(world.robot).wheel_speeds(TWIST, reading.alpha).ravel()


def raw_rtf(world: World) -> float:
    """mj_step alone on the same start state and the same held setpoints as world_rtf."""
    setpoints = _setpoints(world)
    model, data = world.model, world.data
    data.ctrl[world._actuators] = setpoints
    steps = int(SIM_SECONDS / model.opt.timestep)
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return steps * model.opt.timestep / (time.perf_counter() - start)


def world_rtf(world: World) -> float:
    """World.step + World.read every control period, as the experiments run it."""
    setpoints = _setpoints(world)
    periods = int(SIM_SECONDS / world.config.control_period)
    start = time.perf_counter()
    for _ in range(periods):
        world.step(setpoints)
        world.read()
    return periods * world.config.control_period / (time.perf_counter() - start)


def node_rtf(sigma: float) -> float:
    from asoc_ros.nodes.sim import SimNode
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    context = Context()
    rclpy.init(context=context)
    node = SimNode(context=context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('terrain.sigma', value=sigma)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        wall_end = time.monotonic() + 1.0
        while time.monotonic() < wall_end:  # warm up
            executor.spin_once(timeout_sec=0.05)
        t0, w0 = node.world.time, time.monotonic()
        while time.monotonic() < w0 + 4.0:
            executor.spin_once(timeout_sec=0.05)
        return (node.world.time - t0) / (time.monotonic() - w0)
    finally:
        node.destroy_node()
        context.try_shutdown()


def main() -> int:
    ok = True
    print(f'{"sigma":>7} | {"raw mj_step":>12} | {"World":>10} | {"World/raw":>9} | {"node":>8}')
    for sigma in (0.0, 0.045):
        world = World(terrain=TerrainConfig(sigma=sigma, seed=1))
        raw = raw_rtf(world)
        headless = world_rtf(world)
        node = node_rtf(sigma)
        overhead = raw / headless
        ok &= headless >= 15.0 and overhead <= 1.5 and node >= 5.0
        print(f'{sigma * 100:5.1f}cm | {raw:10.1f}x | {headless:8.1f}x | {overhead:8.2f}x | '
              f'{node:6.1f}x')
    print('targets: World >= 15x, World within 1.5x of raw, node >= 5x: '
          f'{"ok" if ok else "MISSED"}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
