#!/usr/bin/env python3
"""
Benchmark: frames per second of ``render`` (MuJoCo offscreen, EGL), beside a baseline.

The scene the render tool draws (robot posed from a state, camera on the body, the
desired square and a 1000-point driven path as capsules on sigma = 4.5 cm terrain) at
640 x 480, beside the bare ``mujoco.Renderer`` update + render of the same model with no
posing and no paths, in the same run.  Encoding the MP4 is measured separately.
Run: ``./run.sh bench render``.
"""
import math
import os
import sys
import tempfile
import time

from asoc_ros.robot_description import JointNames, RobotDescription
from asoc_ros.sim.scene import Scene, use_offscreen_gl
from asoc_ros.terrain import Terrain, TerrainConfig
import numpy as np

FRAMES = 60


def main() -> int:
    use_offscreen_gl()
    import imageio.v2 as imageio
    import mujoco
    robot = RobotDescription()
    terrain = Terrain(TerrainConfig(sigma=0.045, seed=1))
    start = time.perf_counter()
    scene = Scene(robot, terrain, 640, 480)
    setup = time.perf_counter() - start
    names = JointNames(robot.num_modules)
    square = np.array([[0, 0], [4.5, 0], [4.5, 4.5], [0, 4.5], [0, 0]], dtype=float)
    driven = np.column_stack([np.linspace(0, 4.5, 1000), 0.05 * np.sin(np.arange(1000) / 40)])

    # Baseline: the renderer alone on the same model, size and view (posed once, camera on
    # the body), without posing per frame and without the paths.
    renderer, camera = scene.renderer, scene.camera
    scene.pose((2.0, 0.0, terrain.height(0.0, 0.0) + 0.32), (1, 0, 0, 0), {})
    camera.lookat[:] = scene.data.body('chassis').xpos
    t0 = time.perf_counter()
    for _ in range(FRAMES):
        renderer.update_scene(scene.data, camera)
        renderer.render()
    bare = FRAMES / (time.perf_counter() - t0)

    frames = []
    t0 = time.perf_counter()
    for k in range(FRAMES):
        t = k / 20.0
        joints = {n: 0.3 * math.sin(t) for n in names.alpha}
        joints.update({n: 4.0 * t for n in names.wheel})
        scene.pose((1.5 * t % 4.5, 0.0, terrain.height(0.0, 0.0) + 0.32), (1, 0, 0, 0), joints)
        frames.append(scene.render(terrain, square, driven[: 1 + 16 * k]))
    ours = FRAMES / (time.perf_counter() - t0)

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with imageio.get_writer(os.path.join(tmp, 'b.mp4'), fps=20, codec='libx264',
                                macro_block_size=8, quality=7) as writer:
            for frame in frames:
                writer.append_data(frame)
        encode = FRAMES / (time.perf_counter() - t0)
    differ = float(np.abs(frames[0].astype(float) - frames[-1].astype(float)).mean())
    scene.close()
    gl = os.environ['MUJOCO_GL']
    print(f'scene set-up (model, GL context): {setup:5.2f} s  (MUJOCO_GL={gl}, '
          f'mujoco {mujoco.__version__})')
    print(f'render (pose + paths + draw):     {ours:6.1f} frames/s')
    print(f'baseline bare Renderer:           {bare:6.1f} frames/s  (ours at '
          f'{100 * ours / bare:5.1f} % of it)')
    print(f'MP4 encoding (libx264):           {encode:6.1f} frames/s')
    ok = differ > 1.0 and ours > 0
    print(f'frames differ first to last: {differ:.1f} grey levels -> {"ok" if ok else "BROKEN"}')
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
