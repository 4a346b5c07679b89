"""Find a catadioptric camera's ring (centre and radii) from the first images of a log.

The mirror's annulus is the part of a raw ring image that changes as the robot moves; the
camera housing around it and the robot's own reflection in the middle stay still (or are
black). :func:`estimate_ring` therefore takes the per-pixel standard deviation over a few
frames (smoothed over a few pixels, square-rooted to spread its range), splits it in two with
Otsu's threshold (the moving annulus and the still rest) and closes the gaps of the moving
region. The still hole in its middle (the robot's own reflection) is a clean circle: a
least-squares circle fit of its rim gives the centre and the inner radius. The outer radius is
the median over 72 sectors of how far the moving region reaches (a sector whose outer part
happened not to move, a textureless ceiling, falls short; fewer than half may). The result is a
:class:`~topo_nav.homing.panorama.RingModel` for ``teach --ring`` (``docs/bags.md`` shows how
to check it). Pure numpy and OpenCV.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError
from topo_nav.homing.panorama import RingModel

__all__ = ["estimate_ring"]

_SECTORS = 72


def _fit_circle(points: NDArray[np.float64]) -> tuple[float, float, float]:
    """Least-squares circle (cx, cy, r) through (N, 2) points [px], fitted again without the
    points more than 2 px off the first fit (dents of the boundary)."""
    keep = np.ones(len(points), bool)
    for _ in range(2):
        x, y = points[keep, 0], points[keep, 1]
        a = np.c_[2 * x, 2 * y, np.ones(len(x))]
        (cx, cy, c), *_ = np.linalg.lstsq(a, x * x + y * y, rcond=None)
        r = float(np.sqrt(max(c + cx * cx + cy * cy, 0.0)))
        resid = np.abs(np.hypot(points[:, 0] - cx, points[:, 1] - cy) - r)
        if (resid <= 2.0).sum() < 8:
            break
        keep = resid <= 2.0
    return float(cx), float(cy), r


def estimate_ring(images: Sequence[NDArray[np.uint8]]) -> RingModel:
    """The ring of a catadioptric camera from a few raw images taken while moving.

    Args:
        images: at least 2 uint8 images (rows, cols) or (rows, cols, 3) of one size, from a
            moving robot (10-30 frames over half a metre or more).

    Returns:
        The ring (default forward angle and mirroring: straight ahead at the top of the image).

    Raises:
        InputError: fewer than 2 images, mixed sizes, or no moving annulus found.
    """
    if len(images) < 2:
        raise InputError(f"expected at least 2 ring images to find the ring, got {len(images)}")
    shape = images[0].shape
    if any(im.shape != shape for im in images):
        raise InputError(f"expected ring images of one shape {shape}, got "
                         f"{sorted({im.shape for im in images})}")
    grey = np.stack([im if im.ndim == 2 else cv2.cvtColor(im, cv2.COLOR_RGB2GRAY)
                     for im in images]).astype(np.float32)
    k = max(5, round(0.02 * min(shape[:2])) | 1)  # odd, ~2 % of the image
    std = cv2.blur(grey.std(axis=0), (k, k))
    if float(std.max()) <= 0.0:
        raise InputError("expected ring images that change as the robot moves, got identical "
                         "images")
    scaled = np.round(255.0 * np.sqrt(std / std.max())).astype(np.uint8)
    _, mask = cv2.threshold(scaled, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE,
                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * k + 1, 2 * k + 1)))
    contours, hierarchy = cv2.findContours(mask, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    outer = [i for i in range(len(contours)) if hierarchy[0][i][3] < 0]
    if not outer:
        raise InputError("expected a moving annulus in the ring images, found none")
    best = max(outer, key=lambda i: cv2.contourArea(contours[i]))
    (cx, cy), _ = cv2.minEnclosingCircle(contours[best])
    holes = [c for i, c in enumerate(contours) if hierarchy[0][i][3] == best]
    r_inner = 0.0
    if holes:  # the still middle (the robot's reflection): a clean circle, fit it
        hole = max(holes, key=cv2.contourArea).reshape(-1, 2).astype(np.float64)
        if len(hole) >= 8:
            cx, cy, r_inner = _fit_circle(hole)
    region = np.zeros_like(mask)
    cv2.drawContours(region, contours, best, 255, thickness=cv2.FILLED)
    ys, xs = np.nonzero(region)
    radius = np.hypot(xs - cx, ys - cy)
    sector = ((np.arctan2(ys - cy, xs - cx) + np.pi) / (2 * np.pi) * _SECTORS).astype(int)
    reach = np.zeros(_SECTORS)
    np.maximum.at(reach, np.clip(sector, 0, _SECTORS - 1), radius)
    # the outer radius: the median reach over the sectors (a sector whose outer part happened
    # not to move falls short; fewer than half of them may)
    r_outer = float(np.median(reach))
    if r_outer - r_inner < 2.0:
        raise InputError(f"expected an annulus wider than 2 px, found radii "
                         f"{r_inner:.1f}..{r_outer:.1f}")
    return RingModel(cx=float(cx), cy=float(cy), r_inner=r_inner, r_outer=float(r_outer))
