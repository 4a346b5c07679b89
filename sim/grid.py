"""Occupancy grids of a world: rasterise, inflate by the robot radius, connect, plan, simplify.

Pure functions over numpy arrays; no PyBullet. A grid cell ``(i, j)`` (row i, column j) covers
``x in origin_x + [j, j+1) * res`` and ``y in origin_y + [i, i+1) * res``: row index grows with
y. Free-space connectivity is 4-connected (a robot cannot squeeze through the corner where two
occupied cells touch diagonally), and so are planned paths before they are simplified.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.nature import blob_points
from sim.spec import WorldSpec
from topo_nav.checks import POSITIVE, check_value
from topo_nav.errors import WorldSpecError

#: Anything whose bottom is lower than this above the floor blocks the robot [m].
CLEARANCE = 1.0

#: Most cells a grid may have: 16 million, a 200 m x 200 m floor at 5 cm (~16 MB a boolean
#: layer, ~0.2 GB at the peak of rasterising, inflating and labelling).
MAX_CELLS = 16_000_000

_CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=np.uint8)


@dataclass(frozen=True, eq=False)
class OccupancyGrid:
    """A boolean occupancy grid on the floor.

    Attributes:
        occupied: (rows, cols) bool, True where an obstacle (or outside the floor) is.
        origin: (x, y) of the corner of cell (0, 0) [m].
        resolution: cell side [m].
    """

    occupied: NDArray[np.bool_]
    origin: tuple[float, float]
    resolution: float

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape  # type: ignore[return-value]

    def cells(self, xy: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray]:
        """Cells of points.

        Args:
            xy: (N, 2) points [m].

        Returns:
            (rows (N,), cols (N,), inside (N,) bool); rows/cols are clipped into the grid,
            ``inside`` says which points really lie on it.
        """
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        j = np.floor((p[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        i = np.floor((p[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        rows, cols = self.occupied.shape
        inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        return np.clip(i, 0, rows - 1), np.clip(j, 0, cols - 1), inside

    def centers(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.float64]:
        """(N, 2) centres [m] of cells ``(rows[k], cols[k])``."""
        r = np.asarray(rows, dtype=np.float64)
        c = np.asarray(cols, dtype=np.float64)
        return np.stack(
            [self.origin[0] + (c + 0.5) * self.resolution,
             self.origin[1] + (r + 0.5) * self.resolution],
            axis=-1,
        )  # fmt: skip

    def free_at(self, xy: ArrayLike) -> NDArray[np.bool_]:
        """(N,) True where a point lies on the grid in a free cell."""
        i, j, inside = self.cells(xy)
        return inside & ~self.occupied[i, j]


def obj_vertices(path) -> NDArray[np.float64]:
    """(N, 3) vertex positions of an OBJ file (its ``v`` lines)."""
    verts = []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append([float(v) for v in line.split()[1:4]])
    return np.asarray(verts, dtype=np.float64).reshape(-1, 3)


def _rot(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def footprints(spec: WorldSpec, clearance: float = CLEARANCE) -> tuple[list, list]:
    """Floor footprints of the static obstacles that reach below ``clearance``.

    Returns:
        (polygons, circles): polygons as (K, 2) vertex arrays [m]; circles as (x, y, r) [m].
    """
    polys: list[NDArray[np.float64]] = []
    circles: list[tuple[float, float, float]] = []
    for w in spec.walls:
        a, b = np.asarray(w.start), np.asarray(w.end)
        d = (b - a) / np.linalg.norm(b - a)
        a, b = a - d * w.thickness / 2, b + d * w.thickness / 2  # walls overlap at corners
        n = np.array([-d[1], d[0]]) * w.thickness / 2
        polys.append(np.array([a - n, b - n, b + n, a + n]))
    for bx in spec.boxes:
        if bx.z >= clearance:
            continue
        hx, hy = bx.size[0] / 2, bx.size[1] / 2
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        polys.append(corners @ _rot(bx.yaw).T + np.asarray(bx.center))
    for cy in spec.cylinders:
        if cy.z < clearance:
            circles.append((cy.center[0], cy.center[1], cy.radius))
    for m in spec.meshes:
        if not m.collision:
            continue
        v = obj_vertices(m.path) * np.asarray(m.scale)
        v = v[v[:, 2] + m.position[2] < clearance]
        if len(v) < 3:
            continue
        xy = v[:, :2] @ _rot(m.yaw).T + np.asarray(m.position[:2])
        hull = cv2.convexHull(xy.astype(np.float32)).reshape(-1, 2)
        polys.append(hull.astype(np.float64))
    for b in spec.blobs:  # solid blobs (rocks): the hull of their vertices below clearance
        if not b.collision:
            continue
        v = blob_points(b)
        v = v[v[:, 2] + b.z < clearance]
        if len(v) >= 3:
            xy = v[:, :2] @ _rot(b.yaw).T + np.asarray(b.center)
            polys.append(cv2.convexHull(xy.astype(np.float32)).reshape(-1, 2).astype(np.float64))
    return polys, circles


def grid_shape(spec: WorldSpec, resolution: float) -> tuple[int, int]:
    """(rows, cols) of the free-space grid of ``spec`` at ``resolution``, checked before use.

    Raises:
        InputError: ``resolution`` is not a finite number > 0.
        WorldSpecError: the grid would have more than :data:`MAX_CELLS` cells (the message
            names the world, its floor size and the resolution).
    """
    check_value("grid resolution [m]", resolution, POSITIVE)
    sx, sy = spec.floor.size
    cols = max(1, math.ceil(sx / resolution))
    rows = max(1, math.ceil(sy / resolution))
    if rows * cols > MAX_CELLS:
        raise WorldSpecError(
            f"{spec.source}: [floor] field 'size': a {sx:g} m x {sy:g} m floor at a grid cell of "
            f"{resolution:g} m needs {rows * cols:.3g} free-space cells, more than the "
            f"{MAX_CELLS:,} allowed: expected a smaller floor or a coarser grid"
        )
    return rows, cols


def rasterize(spec: WorldSpec, resolution: float = 0.05, clearance: float = CLEARANCE):
    """Occupancy grid of a world's static obstacles over its floor rectangle.

    Conservative: a cell is occupied when an obstacle footprint covers its centre or passes
    within about half a cell of it (polygon edges are drawn as lines, discs are grown by half a
    cell), so thin obstacles are never lost. The floor border cells are occupied too, so nothing
    plans off the floor. Inflate the result by the robot radius plus half a cell.

    Args:
        spec: the world.
        resolution: cell side [m].
        clearance: obstacles whose bottom is below this height block [m].

    Returns:
        OccupancyGrid.

    Raises:
        InputError, WorldSpecError: a bad resolution or too many cells (:func:`grid_shape`),
            checked before anything is allocated.
    """
    ox, oy = spec.floor.origin
    rows, cols = grid_shape(spec, resolution)
    img = np.zeros((rows, cols), dtype=np.uint8)
    polys, circles = footprints(spec, clearance)
    shift = 4  # sub-pixel bits of cv2.fillPoly
    for poly in polys:
        px = (poly - (ox, oy)) / resolution - 0.5  # cell-centre pixel coordinates
        pts = np.round(px * (1 << shift)).astype(np.int32)
        cv2.fillPoly(img, [pts], 1, lineType=cv2.LINE_8, shift=shift)
    if circles:
        yy = oy + (np.arange(rows) + 0.5) * resolution
        xx = ox + (np.arange(cols) + 0.5) * resolution
        for cx, cy, r in circles:
            r = r + resolution / 2
            i0, i1 = np.searchsorted(yy, [cy - r, cy + r])
            j0, j1 = np.searchsorted(xx, [cx - r, cx + r])
            sub = (xx[None, j0:j1] - cx) ** 2 + (yy[i0:i1, None] - cy) ** 2 <= r * r
            img[i0:i1, j0:j1] |= sub.astype(np.uint8)
    img[0, :] = img[-1, :] = 1
    img[:, 0] = img[:, -1] = 1
    return OccupancyGrid(img.astype(bool), (ox, oy), resolution)


def inflate(grid: OccupancyGrid, radius: float) -> OccupancyGrid:
    """Grow the obstacles by ``radius`` [m] (a disc), so free cells are safe robot centres."""
    k = math.ceil(radius / grid.resolution)
    if k <= 0:
        return grid
    yy, xx = np.mgrid[-k : k + 1, -k : k + 1]
    disc = ((xx * xx + yy * yy) * grid.resolution**2 <= radius * radius + 1e-12).astype(np.uint8)
    grown = cv2.dilate(grid.occupied.astype(np.uint8), disc, borderValue=1)
    return OccupancyGrid(grown.astype(bool), grid.origin, grid.resolution)


def components(free: NDArray[np.bool_]) -> tuple[int, NDArray[np.int32]]:
    """4-connected components of the free cells.

    Returns:
        (number of free components, (rows, cols) int32 labels: 0 = occupied, 1.. = component).
    """
    n, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    return n - 1, labels


def bfs_path(free: NDArray[np.bool_], start: tuple[int, int], goal: tuple[int, int]):
    """Shortest 4-connected path of free cells from ``start`` to ``goal`` (row, col).

    A breadth-first wavefront grown from the goal with morphological dilations, then a descent
    from the start.

    Returns:
        (K, 2) int array of cells from start to goal, or None if they are not connected.
    """
    if not (free[start] and free[goal]):
        return None
    dist = np.full(free.shape, -1, dtype=np.int32)
    dist[goal] = 0
    frontier = np.zeros(free.shape, dtype=np.uint8)
    frontier[goal] = 1
    free_u8 = free.astype(np.uint8)
    k = 0
    while dist[start] < 0:
        grown = cv2.dilate(frontier, _CROSS)
        nxt = (grown & free_u8).astype(bool) & (dist < 0)
        if not nxt.any():
            return None
        k += 1
        dist[nxt] = k
        frontier = nxt.astype(np.uint8)
    path = [start]
    i, j = start
    rows, cols = free.shape
    while (i, j) != goal:
        d = dist[i, j]
        for di, dj in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            ni, nj = i + di, j + dj
            if 0 <= ni < rows and 0 <= nj < cols and dist[ni, nj] == d - 1:
                i, j = ni, nj
                break
        path.append((i, j))
    return np.asarray(path, dtype=np.int64)


def segment_is_free(grid: OccupancyGrid, a: ArrayLike, b: ArrayLike) -> bool:
    """True when every point of the segment ``a``-``b`` [m] lies in a free cell of ``grid``."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = math.ceil(np.linalg.norm(b - a) / (grid.resolution / 4)) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    return bool(grid.free_at(a + t * (b - a)).all())


def simplify(grid: OccupancyGrid, points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Drop path points while the straight segments between the kept ones stay free.

    Greedy line-of-sight shortcutting (exponential then binary search for the farthest visible
    point). Consecutive input points must already be joined by free segments.

    Args:
        grid: the (inflated) grid the segments must stay free in.
        points: (K, 2) path [m].

    Returns:
        (M, 2) path [m], M <= K, same first and last point.
    """
    if len(points) <= 2:
        return points
    keep = [0]
    i = 0
    last = len(points) - 1
    while i < last:
        good, step = i + 1, 1
        while good + step <= last and segment_is_free(grid, points[i], points[good + step]):
            good += step
            step *= 2
        lo, hi = good, min(good + step, last + 1)  # good is visible, hi is not (or past end)
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if segment_is_free(grid, points[i], points[mid]):
                lo = mid
            else:
                hi = mid
        keep.append(lo)
        i = lo
    return points[keep]
