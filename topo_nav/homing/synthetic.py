"""Seeded synthetic panoramas for tests and benchmarks (no simulator, no files).

Every image is seamless across the left/right edge (column W-1 is next to column 0), as a real
360-degree panorama is, so rolling it is an exact rotation of the robot.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError

__all__ = ["blob_field", "circular_blur", "synthetic_panorama"]


def _check_dims(width: int, height: int) -> None:
    for name, v in (("width", width), ("height", height)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v <= 0:
            raise InputError(f"expected a positive int panorama {name}, got {v!r}")


def circular_blur(image: NDArray[np.floating], sigma: float) -> NDArray[np.float64]:
    """Gaussian blur, periodic across columns, reflected at the top and bottom rows.

    Args:
        image: (H, W) float array.
        sigma: standard deviation of the blur [px].

    Returns:
        (H, W) float64 blurred image.
    """
    img = np.asarray(image, dtype=np.float64)
    w = img.shape[1]
    pad = min(w, int(np.ceil(4 * sigma)) + 1)
    ext = np.concatenate([img[:, w - pad :], img, img[:, :pad]], axis=1)
    out = cv2.GaussianBlur(ext, (0, 0), sigmaX=sigma, sigmaY=sigma, borderType=cv2.BORDER_REFLECT)
    return out[:, pad : pad + w]


def blob_field(
    width: int, height: int, column: float, row: float, sigma: float
) -> NDArray[np.float64]:
    """A unit-height Gaussian blob at (column, row), periodic across the panorama seam.

    Args:
        width: panorama width W [px].
        height: panorama height H [px].
        column: blob centre column [px] (pixel-centre convention, any real value, mod W).
        row: blob centre row [px].
        sigma: blob standard deviation [px].

    Returns:
        (H, W) float64 in [0, 1].
    """
    _check_dims(width, height)
    cols = np.arange(width, dtype=np.float64)
    dc = np.mod(cols - column + width / 2.0, width) - width / 2.0
    dr = np.arange(height, dtype=np.float64) - row
    return np.exp(-(dr[:, None] ** 2 + dc[None, :] ** 2) / (2.0 * sigma**2))


def synthetic_panorama(
    width: int = 1014,
    height: int = 172,
    seed: int | np.random.Generator = 0,
    *,
    n_blobs: int = 160,
    n_rects: int = 120,
    colour: bool = False,
) -> NDArray[np.uint8]:
    """A textured, seamless panorama: smoothed noise, Gaussian blobs and rectangles.

    With the defaults (1014 x 172) SIFT with :class:`topo_nav.homing.features.FeatureParams`
    finds several hundred features.

    Args:
        width: panorama width W [px].
        height: panorama height H [px].
        seed: seed or generator; the same seed gives the same image.
        n_blobs: number of bright or dark Gaussian blobs.
        n_rects: number of filled rectangles.
        colour: return (H, W, 3) instead of (H, W).

    Returns:
        uint8 (H, W) or (H, W, 3) panorama.
    """
    _check_dims(width, height)
    rng = np.random.default_rng(seed)
    img = np.zeros((height, width), dtype=np.float64)
    # Multi-scale smoothed noise.
    for sigma, amp in ((1.5, 0.25), (5.0, 0.6), (15.0, 1.0)):
        noise = circular_blur(rng.standard_normal((height, width)), sigma)
        img += amp * noise / (noise.std() + 1e-12)
    # Rectangles, drawn three times so that those across the seam wrap round.
    rects = np.zeros((height, width), dtype=np.float64)
    for _ in range(n_rects):
        x0 = int(rng.integers(0, width))
        y0 = int(rng.integers(-10, height))
        rw = int(rng.integers(4, 60))
        rh = int(rng.integers(4, 50))
        value = float(rng.uniform(-2.5, 2.5))
        for dx in (-width, 0, width):
            cv2.rectangle(rects, (x0 + dx, y0), (x0 + dx + rw, y0 + rh), value, thickness=-1)
    img += circular_blur(rects, 0.7)
    # Gaussian blobs.
    for _ in range(n_blobs):
        c = rng.uniform(0, width)
        r = rng.uniform(0, height)
        s = rng.uniform(1.5, 9.0)
        img += rng.uniform(-3.0, 3.0) * blob_field(width, height, c, r, s)
    lo, hi = np.percentile(img, (0.5, 99.5))
    grey = np.clip((img - lo) / (hi - lo) * 255.0, 0, 255)
    if not colour:
        return np.round(grey).astype(np.uint8)
    tint = circular_blur(rng.standard_normal((height, width, 3)).sum(axis=2), 20.0)
    tint = 40.0 * tint / (tint.std() + 1e-12)
    rgb = np.stack([grey + tint, grey - 0.5 * tint, grey - tint], axis=2)
    return np.round(np.clip(rgb, 0, 255)).astype(np.uint8)
