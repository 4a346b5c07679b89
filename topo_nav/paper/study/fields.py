"""Fields over a grid of the point world: error norms around home (Fig. 4), rotation vote (Fig. 7).

Also :func:`log_fit`, the straight-line fit of ``log(distance)`` against iteration of Fig. 5.
Errors: relative scale error norm ``|(s - s*)/s*|`` [-], bearing error norm
``|wrap(beta - beta*)|`` [rad].
"""

from __future__ import annotations

import math

import numpy as np

from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import wrap_angle as wrap
from topo_nav.paper.pointworld import PointWorld, observe

__all__ = ["error_fields", "grid", "log_fit", "rotation_vote_maps"]


def grid(room: tuple[float, float, float, float], cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres of a square grid over ``room``, ``cells`` across its width.

    Returns:
        ``(xs, ys)``: (nx,) and (ny,) coordinates [m]; the cell size is ``width / cells``.
    """
    xmin, xmax, ymin, ymax = room
    step = (xmax - xmin) / cells
    ny = max(1, round((ymax - ymin) / step))
    xs = xmin + (np.arange(cells) + 0.5) * step
    ys = ymin + (np.arange(ny) + 0.5) * (ymax - ymin) / ny
    return xs, ys


def _grid_views(world: PointWorld, xs: np.ndarray, ys: np.ndarray, theta: float):
    """Bearings (ny, nx, N) [rad] and distances (ny, nx, N) [m] from every grid point."""
    gx, gy = np.meshgrid(xs, ys)
    dx = world.positions[:, 0] - gx[..., None]
    dy = world.positions[:, 1] - gy[..., None]
    return wrap(np.arctan2(dy, dx) - theta), np.hypot(dx, dy)


def error_fields(
    world: PointWorld, home: tuple, xs: np.ndarray, ys: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Scale and bearing error norms at every grid point, heading that of home.

    Returns:
        ``(scale, bearing)``: (ny, nx) relative scale error norm [-] and bearing error norm
        [rad] (the scale ratio ``s/s* = l*/l`` does not depend on the focal length).
    """
    ref = observe(world, home)
    b, d = _grid_views(world, xs, ys, home[2])
    scale = np.linalg.norm(ref.distances / d - 1.0, axis=-1)
    bearing = np.linalg.norm(wrap(b - ref.bearings), axis=-1)
    return scale, bearing


def rotation_vote_maps(
    world: PointWorld,
    home: tuple,
    xs: np.ndarray,
    ys: np.ndarray,
    inlier_ratios: tuple[float, ...],
    thresholds: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 7: how well a pure rotation explains the view from each grid point, heading fixed.

    Returns:
        ``(needed, outliers)``: (len(inlier_ratios), ny, nx) smallest threshold [rad] that makes
        at least that fraction of the landmarks inliers (the ``ceil(ratio * N)``-th smallest
        ``|wrap(d_i - rho)|``, rho the vote peak); (len(thresholds), ny, nx) outlier ratio of
        ``reject_outliers`` at each threshold.
    """
    ref = observe(world, home)
    b, _ = _grid_views(world, xs, ys, home[2])
    n = len(world)
    ks = [max(1, math.ceil(r * n - 1e-9)) - 1 for r in inlier_ratios]
    needed = np.empty((len(inlier_ratios), *b.shape[:2]))
    outliers = np.empty((len(thresholds), *b.shape[:2]))
    for iy, ix in np.ndindex(*b.shape[:2]):
        bi = b[iy, ix]
        rho = -reject_outliers(bi, ref.bearings).rotation
        resid = np.sort(np.abs(wrap(wrap(bi - ref.bearings) - rho)))
        needed[:, iy, ix] = resid[ks]
        for j, tau in enumerate(thresholds):
            outliers[j, iy, ix] = 1.0 - reject_outliers(bi, ref.bearings, tau).inliers.mean()
    return needed, outliers


def log_fit(values: np.ndarray) -> tuple[float, float]:
    """Slope [1/iteration] and R^2 of a least-squares line through ``log(values)``."""
    v = np.asarray(values, dtype=np.float64)
    v = v[v > 0]
    if len(v) < 3:
        return float("nan"), float("nan")
    k = np.arange(len(v), dtype=np.float64)
    y = np.log(v)
    slope, icpt = np.polyfit(k, y, 1)
    ss_res = float(np.sum((y - (slope * k + icpt)) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    return float(slope), (1.0 - ss_res / ss_tot) if ss_tot > 0 else float("nan")
