"""
Rough terrain of the paper's simulation study (§VI), as a pure-numpy model.

"Terrain elevation was modeled as a zero-mean triangularized mesh with elevation points
possessing a standard deviation of sigma."  Elevations are i.i.d. normal at the nodes of
a square grid; every cell is split into two triangles along the diagonal from node
(i, j) to (i+1, j+1), exactly as MuJoCo triangulates a height field, so the heights and
normals computed here are those the simulated wheels touch.

Grid layout follows MuJoCo's hfield: ``heights[row, col]`` with rows along y and columns
along x, row 0 at the lowest y.
"""

from __future__ import annotations

import dataclasses
import math

from asoc_ros.checks import check_numbers
from asoc_ros.params import param
import numpy as np


@dataclasses.dataclass(frozen=True)
class TerrainConfig:
    """
    Parameters of a generated terrain.

    :ivar sigma: Standard deviation of the node elevations, m (0 = flat).
    :ivar spacing: Distance between grid nodes, m.  0.28 m makes sigma = 1.5, 3.0 and 4.5 cm
        give maximum inclinations of about 19, 35 and 46 degrees over the default
        field, the paper's "approximately 20, 35, 45" (README, terrain section).
    :ivar size: Side of the square terrain, m (default 36 cells of 0.28 m: the 4.5 m
        square path with a margin of 2.8 m on every side).
    :ivar center_x: x of the terrain centre in the world, m.
    :ivar center_y: y of the terrain centre in the world, m.
    :ivar seed: Seed of the elevation draw.
    """

    sigma: float = param(0.0, 'terrain elevation std, m (applied on ~/reset)', 0.0, 0.5,
                         runtime=True)
    spacing: float = param(0.28, 'terrain grid spacing, m', 0.02, 2.0)
    size: float = param(10.08, 'terrain side, m', 1.0, 200.0)
    center_x: float = 2.25
    center_y: float = 2.25
    seed: int = param(0, 'terrain seed (applied on ~/reset)', 0, 2 ** 31 - 1, runtime=True)

    def __post_init__(self) -> None:
        check_numbers(self, positive=('spacing', 'size'), nonnegative=('sigma',),
                      finite=('center_x', 'center_y'), prefix='terrain ')
        if self.sigma > 0.5:
            raise ValueError(f'terrain sigma must be in [0, 0.5] m, got {self.sigma}')
        if self.size < 4.0 * self.spacing:
            raise ValueError(f'terrain size must be >= 4 * spacing, got {self.size}')
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f'terrain seed must be a non-negative integer, got {self.seed!r}')

    @property
    def nodes(self) -> int:
        """Nodes along each side."""
        return int(round(self.size / self.spacing)) + 1


class Terrain:
    """
    A triangulated height field.

    :param config: The terrain parameters; the elevations are drawn from ``config.seed``.
    :param heights: Optional explicit heights (rows along y), overriding the draw.
    """

    def __init__(self, config: TerrainConfig, heights: np.ndarray | None = None) -> None:
        self.config = config
        n = config.nodes
        if heights is None:
            rng = np.random.default_rng(config.seed)
            heights = rng.standard_normal((n, n)) * config.sigma
            heights -= heights.mean()  # zero-mean, as the paper states
        heights = np.asarray(heights, dtype=float)
        if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(f'heights must be a 2-D grid, got shape {heights.shape}')
        if not np.all(np.isfinite(heights)):
            raise ValueError('heights must be finite')
        self.heights = heights
        self.spacing = config.spacing
        rows, cols = heights.shape
        self.x0 = config.center_x - (cols - 1) * self.spacing / 2.0
        self.y0 = config.center_y - (rows - 1) * self.spacing / 2.0

    @property
    def half_extent(self) -> tuple[float, float]:
        """(radius_x, radius_y): MuJoCo hfield size[0:2]."""
        rows, cols = self.heights.shape
        return (cols - 1) * self.spacing / 2.0, (rows - 1) * self.spacing / 2.0

    def _locate(self, x, y):
        rows, cols = self.heights.shape
        fx = (np.asarray(x, dtype=float) - self.x0) / self.spacing
        fy = (np.asarray(y, dtype=float) - self.y0) / self.spacing
        j = np.clip(np.floor(fx).astype(int), 0, cols - 2)
        i = np.clip(np.floor(fy).astype(int), 0, rows - 2)
        u = np.clip(fx - j, 0.0, 1.0)
        v = np.clip(fy - i, 0.0, 1.0)
        h = self.heights
        return u, v, h[i, j], h[i, j + 1], h[i + 1, j], h[i + 1, j + 1]

    def height(self, x, y) -> np.ndarray:
        """Terrain height at (x, y) (clamped to the grid's edge outside it)."""
        u, v, h00, h10, h01, h11 = self._locate(x, y)
        lower = h00 + (h10 - h00) * u + (h11 - h10) * v   # triangle u >= v
        upper = h00 + (h01 - h00) * v + (h11 - h01) * u   # triangle v > u
        return np.where(u >= v, lower, upper)

    def normal(self, x, y) -> np.ndarray:
        """Upward unit normal of the triangle under (x, y), shape (..., 3)."""
        u, v, h00, h10, h01, h11 = self._locate(x, y)
        dzdx = np.where(u >= v, h10 - h00, h11 - h01) / self.spacing
        dzdy = np.where(u >= v, h11 - h10, h01 - h00) / self.spacing
        n = np.stack([-dzdx, -dzdy, np.ones_like(dzdx)], axis=-1)
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def normal_at(self, x: float, y: float) -> tuple[float, float, float]:
        """:meth:`normal` of one point on plain floats (the sim's per-wheel lookup)."""
        # Eight lookups a step: numpy's per-call cost is most of normal()'s 60 us.
        rows, cols = self.heights.shape
        fx, fy = (x - self.x0) / self.spacing, (y - self.y0) / self.spacing
        j = min(max(math.floor(fx), 0), cols - 2)
        i = min(max(math.floor(fy), 0), rows - 2)
        u, v = min(max(fx - j, 0.0), 1.0), min(max(fy - i, 0.0), 1.0)
        h = self.heights.item
        h00, h10, h01, h11 = h(i, j), h(i, j + 1), h(i + 1, j), h(i + 1, j + 1)
        if u >= v:
            dzdx, dzdy = (h10 - h00) / self.spacing, (h11 - h10) / self.spacing
        else:
            dzdx, dzdy = (h11 - h01) / self.spacing, (h01 - h00) / self.spacing
        norm = math.sqrt(dzdx * dzdx + dzdy * dzdy + 1.0)
        return -dzdx / norm, -dzdy / norm, 1.0 / norm

    def triangles(self) -> np.ndarray:
        """
        Return every triangle's corners in world coordinates, shape (T, 3, 3).

        Split along the (i, j) - (i+1, j+1) diagonal as MuJoCo does, lower triangles first,
        corners counter-clockwise seen from above (normals up), for drawing the ground.
        """
        rows, cols = self.heights.shape
        x = self.x0 + self.spacing * np.arange(cols)
        y = self.y0 + self.spacing * np.arange(rows)
        gx, gy = np.meshgrid(x, y)
        nodes = np.stack([gx, gy, self.heights], axis=-1)
        p00, p10 = nodes[:-1, :-1], nodes[:-1, 1:]
        p01, p11 = nodes[1:, :-1], nodes[1:, 1:]
        lower = np.stack([p00, p10, p11], axis=-2).reshape(-1, 3, 3)
        upper = np.stack([p00, p11, p01], axis=-2).reshape(-1, 3, 3)
        return np.concatenate([lower, upper])

    def face_inclinations(self) -> np.ndarray:
        """Inclination (rad) of every triangle, shape (2 * (rows-1) * (cols-1),)."""
        h = self.heights
        d = self.spacing
        # Lower triangles (u >= v): gradient (h10 - h00, h11 - h10) / d.
        lower = np.hypot(h[:-1, 1:] - h[:-1, :-1], h[1:, 1:] - h[:-1, 1:]) / d
        # Upper triangles (v > u): gradient (h11 - h01, h01 - h00) / d.
        upper = np.hypot(h[1:, 1:] - h[1:, :-1], h[1:, :-1] - h[:-1, :-1]) / d
        return np.arctan(np.concatenate([lower.ravel(), upper.ravel()]))

    def statistics(self) -> dict[str, float]:
        """Elevation std, and max / 99th-percentile / mean inclination in degrees."""
        incl = np.degrees(self.face_inclinations())
        return {'sigma_m': float(self.heights.std()), 'max_inclination_deg': float(incl.max()),
                'p99_inclination_deg': float(np.percentile(incl, 99)),
                'mean_inclination_deg': float(incl.mean())}
