"""
Pictures of the robot on its terrain with MuJoCo's offscreen renderer (no rclpy).

:class:`Scene` is the MuJoCo model of :mod:`asoc_ros.sim.model` used for drawing only:
a recorded pose and joint state are written into ``qpos`` and forwarded (no physics), a
camera follows the body, and the desired and actual paths are drawn on the ground as
thin capsules.  Offscreen rendering needs an OpenGL backend chosen before ``mujoco`` is
imported: :func:`use_offscreen_gl` picks EGL unless ``MUJOCO_GL`` says otherwise.
"""

from __future__ import annotations

import os
from typing import Mapping, Optional, Sequence

from asoc_ros.robot_description import RobotDescription
from asoc_ros.terrain import Terrain, TerrainConfig
import numpy as np


def use_offscreen_gl() -> str:
    """Choose MuJoCo's GL backend (EGL, headless) unless the caller chose one; return it."""
    return os.environ.setdefault('MUJOCO_GL', 'egl')


def terrain_from_triangles(points: np.ndarray) -> Terrain:
    """
    Return the height-field terrain whose triangles (the sim's marker) have these corners.

    :param points: (3T, 3) corners, as ``Terrain.triangles().reshape(-1, 3)``.
    :raises ValueError: when the corners do not lie on one square grid.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    xs, ys = np.unique(points[:, 0].round(9)), np.unique(points[:, 1].round(9))
    if xs.size < 2 or ys.size < 2:
        raise ValueError('terrain marker holds no grid')
    spacing = float(xs[1] - xs[0])
    if not (np.allclose(np.diff(xs), spacing) and np.allclose(np.diff(ys), spacing)):
        raise ValueError('terrain marker corners are not on a square grid')
    heights = np.full((ys.size, xs.size), np.nan)
    heights[np.searchsorted(ys, points[:, 1].round(9)),
            np.searchsorted(xs, points[:, 0].round(9))] = points[:, 2]
    if np.isnan(heights).any():
        raise ValueError('terrain marker leaves grid nodes without a height')
    config = TerrainConfig(spacing=spacing, size=spacing * (xs.size - 1),
                           center_x=float(xs.mean()), center_y=float(ys.mean()))
    return Terrain(config, heights)


class Scene:
    """
    The robot on a terrain, posed from recorded states and drawn offscreen.

    :param robot: The robot description.
    :param terrain: The terrain (e.g. :func:`terrain_from_triangles` of a bag's marker).
    :param width: Image width, px.
    :param height: Image height, px.
    """

    def __init__(self, robot: RobotDescription, terrain: Terrain, width: int = 640,
                 height: int = 480) -> None:
        use_offscreen_gl()
        from asoc_ros.sim.model import build_spec, hfield_data, SimConfig
        import mujoco
        self._mj = mujoco
        self.model = build_spec(robot, SimConfig(), terrain).compile()
        self.model.hfield_data[:] = hfield_data(terrain)
        self.model.vis.global_.offwidth = max(width, self.model.vis.global_.offwidth)
        self.model.vis.global_.offheight = max(height, self.model.vis.global_.offheight)
        headlight = self.model.vis.headlight  # brighter than the physics model's default
        headlight.ambient[:], headlight.diffuse[:] = (0.35,) * 3, (0.6,) * 3
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height, width)
        self.camera = mujoco.MjvCamera()
        self.camera.distance, self.camera.elevation, self.camera.azimuth = 3.2, -28.0, 135.0
        self._base = self.model.joint('base').qposadr[0]

    def pose(self, position: Sequence[float], quaternion: Sequence[float],
             joints: Mapping[str, float]) -> None:
        """Place the body (world position, w-x-y-z) and the named joints; no physics."""
        qpos = self.data.qpos
        qpos[self._base:self._base + 3] = position
        qpos[self._base + 3:self._base + 7] = quaternion
        for name, value in joints.items():
            try:
                qpos[self.model.joint(name).qposadr[0]] = value
            except KeyError:
                continue  # a joint this model lacks (a rigid robot's suspension)
        self._mj.mj_forward(self.model, self.data)

    def set_qpos(self, qpos: np.ndarray) -> None:
        """Pose the robot from a ``qpos`` of the same model (a headless trial's world)."""
        self.data.qpos[:] = qpos
        self._mj.mj_forward(self.model, self.data)

    def _polyline(self, xy: np.ndarray, rgba: Sequence[float], width: float,
                  terrain: Terrain) -> None:
        scene = self.renderer.scene
        if len(xy) < 2:
            return
        # Every 5 cm, each point on the ground: a long straight segment would cut through
        # the bumps between its ends.
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
        at = np.linspace(0.0, along[-1], int(min(2000, max(2, along[-1] / 0.05))))
        xy = np.column_stack([np.interp(at, along, xy[:, 0]), np.interp(at, along, xy[:, 1])])
        z = terrain.height(xy[:, 0], xy[:, 1]) + 0.01  # on the ground, not inside it
        points = np.column_stack([xy, z])
        for a, b in zip(points[:-1], points[1:]):
            if scene.ngeom >= scene.maxgeom:
                return
            geom = scene.geoms[scene.ngeom]
            self._mj.mjv_initGeom(geom, self._mj.mjtGeom.mjGEOM_LINE, np.zeros(3),
                                  np.zeros(3), np.eye(3).ravel(), np.asarray(rgba, float))
            self._mj.mjv_connector(geom, self._mj.mjtGeom.mjGEOM_LINE, width, a, b)
            scene.ngeom += 1

    def render(self, terrain: Terrain, desired: Optional[np.ndarray] = None,
               actual: Optional[np.ndarray] = None) -> np.ndarray:
        """Return an (H, W, 3) uint8 frame, the camera on the body, the paths on the ground."""
        self.camera.lookat[:] = self.data.body('chassis').xpos
        self.renderer.update_scene(self.data, self.camera)
        if desired is not None:
            self._polyline(np.asarray(desired, float), (0.1, 0.3, 0.9, 1.0), 4.0, terrain)
        if actual is not None:
            self._polyline(np.asarray(actual, float), (0.9, 0.2, 0.1, 1.0), 4.0, terrain)
        return self.renderer.render()

    def close(self) -> None:
        """Free the GL context."""
        self.renderer.close()
