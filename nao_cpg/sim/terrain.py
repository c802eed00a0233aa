"""Ground for the robot to walk on: flat, incline, step, rough (pybullet shapes; no ROS).

The robot starts at the origin facing +x. ``incline`` and ``step`` begin ``distance_m`` ahead of it;
``rough`` starts ``distance_m`` ahead too, so the robot always starts on flat ground. Flat ground is a
plane; the others are one height field of ``cell_m`` resolution over a square of ``size_m``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from ..fields import bounded, check, check_bounded

KINDS = ("flat", "incline", "step", "rough")
#: sim_node's terrain parameters, and the Terrain field each sets
PARAMETERS = {"terrain": "kind", "terrain_incline_deg": "incline_deg", "terrain_step_height_m": "step_height_m",
              "terrain_distance_m": "distance_m", "terrain_rough_amplitude_m": "rough_amplitude_m", "seed": "seed"}
GROUND_RGB = (0.75, 0.72, 0.65)  # the ground's colour (the GIF's checkerboard is shades of it)


@dataclass(frozen=True)
class Terrain:
    """Terrain parameters.

    kind: flat | incline | step | rough
    incline_deg: slope of ``incline``, positive = uphill along +x, negative = downhill
    step_height_m: height of ``step``, positive = step up, negative = step down
    distance_m: where incline/step/rough begin, ahead of the start (m along +x)
    rough_amplitude_m: peak-to-peak height of ``rough`` ground
    seed: random seed of ``rough`` ground
    cell_m: height-field resolution; size_m: side of the height-field square
    friction: lateral friction coefficient of the ground
    """

    kind: str = "flat"
    incline_deg: float = bounded(4.0, -30.0, 30.0, open_low=True, open_high=True)
    step_height_m: float = bounded(-0.01)
    distance_m: float = bounded(0.3)
    rough_amplitude_m: float = bounded(0.01, 0.0)
    seed: int = bounded(0, 0, integer=True)
    cell_m: float = bounded(0.01, 0.0, open_low=True)
    size_m: float = bounded(6.0, 0.0, open_low=True)
    friction: float = bounded(1.0, 0.0, open_low=True)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown terrain kind {self.kind!r}; choose one of {', '.join(KINDS)}")
        check_bounded(self, "terrain ")
        check(self.size_m > 2 * self.cell_m, f"terrain size_m must be larger than two cells (cell_m {self.cell_m:g})")

    def height(self, x, y=0.0):
        """Ground height (m) at world (x, y), exact for flat/incline/step, interpolated for rough."""
        x = np.asarray(x, float)
        ahead = np.maximum(x - self.distance_m, 0.0)
        if self.kind == "flat":
            return np.zeros_like(x) + 0.0 * np.asarray(y, float)
        if self.kind == "incline":
            return ahead * math.tan(math.radians(self.incline_deg)) + 0.0 * np.asarray(y, float)
        if self.kind == "step":
            return np.where(x >= self.distance_m, self.step_height_m, 0.0) + 0.0 * np.asarray(y, float)
        grid = self._grid()
        n = grid.shape[0]
        half = self.size_m / 2
        gi = np.clip((x + half) / self.cell_m, 0, n - 1.000001)
        gj = np.clip((np.asarray(y, float) + half) / self.cell_m, 0, n - 1.000001)
        i0, j0 = np.floor(gi).astype(int), np.floor(gj).astype(int)
        fi, fj = gi - i0, gj - j0
        return ((1 - fi) * (1 - fj) * grid[i0, j0] + fi * (1 - fj) * grid[i0 + 1, j0]
                + (1 - fi) * fj * grid[i0, j0 + 1] + fi * fj * grid[i0 + 1, j0 + 1])

    def _grid(self) -> np.ndarray:
        """Heights on the grid, indexed [ix, iy] with x = -size/2 + ix*cell (computed once, read-only)."""
        grid = self.__dict__.get("_grid_cache")  # the sim asks for the ground height every tick
        if grid is None:
            grid = self._make_grid()
            grid.setflags(write=False)
            self.__dict__["_grid_cache"] = grid  # frozen dataclass: bypass __setattr__, not a field
        return grid

    def _make_grid(self) -> np.ndarray:
        n = int(round(self.size_m / self.cell_m)) + 1
        xs = -self.size_m / 2 + self.cell_m * np.arange(n)
        if self.kind == "rough":
            rng = np.random.default_rng(self.seed)
            coarse = 0.05  # bumps of ~5 cm, smoothed from a coarse random grid
            m = int(self.size_m / coarse) + 2
            c = rng.uniform(-0.5, 0.5, size=(m, m)) * self.rough_amplitude_m
            ci = (xs + self.size_m / 2) / coarse
            i0 = np.floor(ci).astype(int)
            f = ci - i0
            rows = (1 - f)[:, None] * c[i0] + f[:, None] * c[i0 + 1]
            grid = (1 - f)[None, :] * rows[:, i0] + f[None, :] * rows[:, i0 + 1]
            return np.where(xs[:, None] >= self.distance_m, grid, 0.0)
        return np.repeat(self.height(xs)[:, None], n, axis=1)

    def build(self, client: int) -> int:
        """Create the ground in pybullet client ``client``; returns its body id."""
        if self.kind == "flat":
            shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client)
            body = p.createMultiBody(0, shape, physicsClientId=client)
        else:
            grid = self._grid()
            n = grid.shape[0]
            # pybullet's height field: data[col + row * num_columns], rows along y, columns along x,
            # centred on the body origin, and vertically centred between min and max height.
            data = grid.T.reshape(-1)
            shape = p.createCollisionShape(
                p.GEOM_HEIGHTFIELD, meshScale=[self.cell_m, self.cell_m, 1.0],
                heightfieldData=data.tolist(), numHeightfieldRows=n, numHeightfieldColumns=n,
                physicsClientId=client)
            mid = (grid.max() + grid.min()) / 2
            body = p.createMultiBody(0, shape, basePosition=[0.0, 0.0, mid], physicsClientId=client)
        p.changeDynamics(body, -1, lateralFriction=self.friction, physicsClientId=client)
        p.changeVisualShape(body, -1, rgbaColor=[*GROUND_RGB, 1.0], physicsClientId=client)
        return body
