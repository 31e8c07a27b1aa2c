"""The floor seen: a grid over one search area that accumulates the camera's footprints,
so a search can say what share of the room's free floor it has shown the camera.

Cells are `cell_m` squares of the map; `free` marks the cells of the room's free floor
(the outline minus keep-out parts), `seen` those a footprint has covered. Polygons are
rasterised by OpenCV with fixed-point vertices (integer arithmetic: the same cells on
every CPU; areas by an even-odd test on the cell centres). No I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import cv2
import numpy as np

SHIFT = 8                    # fractional bits of the rasterised vertices
DEFAULT_CELL_M = 0.05


@dataclass
class SeenGrid:
    """One area's grid: origin (map x, y of cell (0, 0)'s corner), cell size, free and
    seen masks (rows along y, columns along x)."""

    origin: tuple[float, float]
    cell_m: float
    free: np.ndarray                       # bool (rows, cols)
    seen: np.ndarray = field(default=None)  # bool (rows, cols)

    def __post_init__(self) -> None:
        if self.seen is None:
            self.seen = np.zeros_like(self.free)

    @classmethod
    def over(cls, outline: Sequence[tuple[float, float]], keep_outs: Sequence[Sequence[tuple[float, float]]] = (),
             cell_m: float = DEFAULT_CELL_M) -> "SeenGrid":
        """The grid of an area: its outline's bounding box, free where the outline is and no
        keep-out part is (a cell counts as free when its centre is)."""
        xy = np.asarray(outline, dtype=float)
        lo = xy.min(axis=0)
        hi = xy.max(axis=0)
        cols = max(1, int(math.ceil((hi[0] - lo[0]) / cell_m - 1e-9)))
        rows = max(1, int(math.ceil((hi[1] - lo[1]) / cell_m - 1e-9)))
        grid = cls((float(lo[0]), float(lo[1])), cell_m, np.zeros((rows, cols), bool))
        grid.free = grid._raster(outline)
        for part in keep_outs:
            grid.free &= ~grid._raster(part)
        grid.seen = np.zeros_like(grid.free)
        return grid

    def _raster(self, polygon: Sequence[tuple[float, float]]) -> np.ndarray:
        """Cells whose centre lies in `polygon` (map metres; any simple polygon), by the
        even-odd rule on the cell centres."""
        rows, cols = self.free.shape
        xs = self.origin[0] + (np.arange(cols) + 0.5) * self.cell_m
        ys = self.origin[1] + (np.arange(rows) + 0.5) * self.cell_m
        px, py = np.meshgrid(xs, ys)
        inside = np.zeros((rows, cols), bool)
        pts = np.asarray(polygon, dtype=float)
        for (x0, y0), (x1, y1) in zip(pts, np.roll(pts, -1, axis=0)):
            if y0 == y1:
                continue
            crosses = (y0 > py) != (y1 > py)
            inside ^= crosses & (px < x0 + (py - y0) * (x1 - x0) / (y1 - y0))
        return inside

    def _fixed(self, polygon: Sequence[tuple[float, float]], inset: bool = False) -> np.ndarray:
        """Vertices in cell units with SHIFT fractional bits, offset by half a cell so that
        OpenCV's pixel centres are the cells' centres. OpenCV fills every pixel its edge
        touches, up to half a pixel outside: `inset` moves the vertices half a cell toward
        the centroid on each axis, so a cell counts only when its centre is inside (a
        footprint is never counted larger than it is)."""
        xy = (np.asarray(polygon, dtype=float) - np.asarray(self.origin)) / self.cell_m - 0.5
        if inset:
            centre = xy.mean(axis=0)
            xy = xy + 0.5 * np.sign(centre - xy)
        return np.round(xy * (1 << SHIFT)).astype(np.int32)

    def touches(self, polygon: np.ndarray) -> bool:
        """Does the polygon's bounding box meet the grid (cheap test before rasterising)?"""
        lo, hi = polygon.min(axis=0), polygon.max(axis=0)
        x1 = self.origin[0] + self.free.shape[1] * self.cell_m
        y1 = self.origin[1] + self.free.shape[0] * self.cell_m
        return bool(hi[0] >= self.origin[0] and lo[0] <= x1 and hi[1] >= self.origin[1] and lo[1] <= y1)

    def mark(self, footprint: np.ndarray) -> None:
        """Add one convex footprint (4 map corners) to the floor seen."""
        if not self.touches(footprint):
            return
        mask = np.zeros(self.free.shape, np.uint8)
        cv2.fillConvexPoly(mask, self._fixed(footprint, inset=True), 1, lineType=cv2.LINE_8, shift=SHIFT)
        self.seen |= mask.astype(bool)

    @property
    def free_cells(self) -> int:
        return int(self.free.sum())

    def fraction(self) -> float:
        """Share of the free floor seen, 0..1 (1 for an area with no free cell)."""
        free = self.free_cells
        return 1.0 if free == 0 else float((self.seen & self.free).sum()) / free

    def fraction_in(self, polygon: Sequence[tuple[float, float]]) -> float:
        """Share of the free floor inside `polygon` seen (1 when it holds none)."""
        inside = self._raster(polygon) & self.free
        total = int(inside.sum())
        return 1.0 if total == 0 else float((inside & self.seen).sum()) / total

    def unseen_cells(self) -> np.ndarray:
        """(n, 2) map centres of the free cells not seen yet."""
        rows, cols = np.nonzero(self.free & ~self.seen)
        return np.column_stack([self.origin[0] + (cols + 0.5) * self.cell_m,
                                self.origin[1] + (rows + 0.5) * self.cell_m])


def footprint_on_map(corners_body: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    """The (4, 2) body-frame (forward, left) footprint corners on the map, the drone at
    (x, y) with its forward axis at `yaw` (rad, counter-clockwise from east)."""
    c, s = math.cos(yaw), math.sin(yaw)
    f, l = corners_body[:, 0], corners_body[:, 1]
    return np.column_stack([x + c * f - s * l, y + s * f + c * l])
