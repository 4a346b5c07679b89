"""Panorama geometry: column <-> bearing, and unwrapping a catadioptric ring image.

The project's one panorama convention
-------------------------------------
A panorama is a cylindrical image of width ``W`` with an equal angle ``2*pi/W`` per column.
Column coordinates are OpenCV pixel-centre ``x`` coordinates (pixel 0's centre is ``x = 0.0``,
so a key point's ``pt[0]`` is a column coordinate directly). A bearing is measured in the robot
frame: 0 is straight ahead, counter-clockwise (to the robot's left) is positive, wrapped to
``[-pi, pi)``::

    bearing_of_column(c, W) = wrap(pi - 2*pi*c/W)
    column_of_bearing(b, W) = ((pi - b) * W / (2*pi)) mod W        in [0, W)

    column:   0          W/4          W/2          3W/4         W (= 0)
              |-----------|------------|------------|------------|
    bearing: -pi        +pi/2          0          -pi/2        -pi
             behind      left        ahead        right       behind

So column ``W/2`` looks straight ahead, column 0 straight back, the left half of the image is
the robot's left and moving right in the image turns clockwise. ``np.roll(pano, k, axis=1)``
(content moves ``k`` columns right) is the robot having turned counter-clockwise by
``2*pi*k/W``: every bearing decreases by ``2*pi*k/W``. Row 0 is the top (highest elevation).

Unwrapping
----------
The paper unwraps its catadioptric image "using a simple polar-coordinate transformation" with a
known image centre and no mirror model. :class:`RingModel` describes that annulus::

              forward_angle (screen angle of "straight ahead")
                    ^
          . - ~ ~ ~ | ~ - .
        .   r_outer |       .          screen angle phi = atan2(-(y - cy), x - cx):
      .     . - ~ ~ + - .     .        counter-clockwise on screen from the +x image axis
     .    .   r_inner   .      .
     .    .     +------>.----  .  +x   mirrored=True:  bearing b appears at phi = forward - b
     .    .   (cx, cy)  .      .       mirrored=False: bearing b appears at phi = forward + b
      .     ' - ~ ~ ~ -'      .
        .                   .          panorama row 0 = r_outer when outer_on_top (default)
          ' - ~ ~ ~ ~ ~ - '

The annulus ``[r_inner, r_outer]`` is cut into ``height`` equal rings; panorama row ``r``
(pixel centre) samples radius ``r_outer - (r + 0.5) * (r_outer - r_inner) / height`` (or the same
measured from ``r_inner`` when ``outer_on_top`` is False). Tables for :func:`cv2.remap` are built
once (:func:`make_unwrap_tables`, :func:`make_ring_tables`); per frame only the remap runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from topo_nav.errors import InputError

TWO_PI = 2.0 * math.pi

__all__ = [
    "RingModel",
    "RingTables",
    "UnwrapTables",
    "bearing_of_column",
    "check_panorama",
    "column_of_bearing",
    "make_ring_tables",
    "make_unwrap_tables",
    "radius_of_row",
    "remap_to_ring",
    "ring_from_panorama",
    "unwrap",
    "wrap_angle",
]


# --------------------------------------------------------------------------- angles, columns


def _out(x: NDArray[np.float64], scalar: bool) -> Any:
    return float(x) if scalar else x


def wrap_angle(a: ArrayLike) -> Any:
    """Wrap angles to ``[-pi, pi)``.

    Args:
        a: angle(s) [rad], a scalar or an array of any shape.

    Returns:
        float for a scalar input, else a float64 array of the same shape, in ``[-pi, pi)``.
    """
    arr = np.asarray(a, dtype=np.float64)
    w = np.mod(arr + math.pi, TWO_PI) - math.pi
    # mod can round up to exactly 2*pi for tiny negative arguments: keep the interval half-open.
    w = np.where(w >= math.pi, w - TWO_PI, w)
    return _out(w, arr.ndim == 0)


def _check_width(width: Any) -> int:
    if isinstance(width, bool) or not isinstance(width, int | np.integer) or width <= 0:
        raise InputError(f"expected a positive int panorama width, got {width!r}")
    return int(width)


def bearing_of_column(col: ArrayLike, width: int) -> Any:
    """Bearing in the robot frame of a panorama column coordinate.

    Args:
        col: column coordinate(s) [px] (pixel-centre convention); any real value, periodic in W.
        width: panorama width W [px], a positive int.

    Returns:
        ``wrap(pi - 2*pi*col/W)`` [rad] in ``[-pi, pi)``; float for a scalar input.
    """
    w = _check_width(width)
    c = np.asarray(col, dtype=np.float64)
    return wrap_angle(math.pi - TWO_PI * c / w)


def column_of_bearing(bearing: ArrayLike, width: int) -> Any:
    """Panorama column coordinate at which a robot-frame bearing appears.

    Args:
        bearing: bearing(s) [rad], counter-clockwise positive, any real value.
        width: panorama width W [px], a positive int.

    Returns:
        ``((pi - bearing) * W / (2*pi)) mod W`` [px] in ``[0, W)``; float for a scalar input.
    """
    w = _check_width(width)
    b = np.asarray(bearing, dtype=np.float64)
    c = np.mod((math.pi - b) * w / TWO_PI, w)
    c = np.where(c >= w, c - w, c)
    return _out(c, b.ndim == 0)


# --------------------------------------------------------------------------- input checks


def check_panorama(image: Any, name: str = "panorama") -> NDArray[np.uint8]:
    """Check that ``image`` is a non-empty uint8 array of shape (H, W) or (H, W, 3).

    Args:
        image: the array to check.
        name: what to call it in the error message.

    Returns:
        The same array (as ``np.ndarray``).

    Raises:
        InputError: naming the expected and the actual shape or dtype.
    """
    if not isinstance(image, np.ndarray):
        raise InputError(f"expected a {name} as a numpy uint8 array, got {type(image).__name__}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise InputError(f"expected a {name} of shape (H, W) or (H, W, 3), got {image.shape}")
    if image.dtype != np.uint8:
        raise InputError(f"expected a {name} of dtype uint8, got {image.dtype}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise InputError(f"expected a non-empty {name} (H, W > 0), got {image.shape}")
    return image


def _check_size(size: Any, what: str) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in size)
    except (TypeError, ValueError):
        raise InputError(f"expected {what} as (height, width), got {size!r}") from None
    if h <= 0 or w <= 0:
        raise InputError(f"expected {what} (height, width) > 0, got {size!r}")
    return h, w


# --------------------------------------------------------------------------- ring model


@dataclass(frozen=True)
class RingModel:
    """Geometry of the annulus in a raw catadioptric image (polar unwrapping, no mirror model).

    Attributes:
        cx: x of the image centre (mirror axis) [px], OpenCV pixel-centre coordinates.
        cy: y of the image centre [px] (y grows downwards on screen).
        r_inner: inner radius of the useful annulus [px], ``0 <= r_inner < r_outer``.
        r_outer: outer radius of the useful annulus [px].
        forward_angle: screen angle [rad] at which the robot's straight-ahead direction appears,
            measured counter-clockwise on screen from the +x image axis, i.e. ``atan2(-dy, dx)``.
        mirrored: True when bearing increases clockwise on screen (a camera looking up into a
            mirror sees a mirror image): bearing b appears at screen angle ``forward_angle - b``;
            False: at ``forward_angle + b``.
        outer_on_top: True puts the outer radius at panorama row 0.
    """

    cx: float
    cy: float
    r_inner: float
    r_outer: float
    forward_angle: float = math.pi / 2
    mirrored: bool = True
    outer_on_top: bool = True

    def __post_init__(self) -> None:
        vals = (self.cx, self.cy, self.r_inner, self.r_outer, self.forward_angle)
        if not all(math.isfinite(float(v)) for v in vals):
            raise InputError(f"expected finite ring model values, got {vals}")
        if not 0.0 <= self.r_inner < self.r_outer:
            raise InputError(
                "expected radii 0 <= r_inner < r_outer, "
                f"got r_inner={self.r_inner}, r_outer={self.r_outer}"
            )

    def screen_angle(self, bearing: ArrayLike) -> NDArray[np.float64]:
        """Screen angle ``atan2(-dy, dx)`` [rad] at which bearing(s) [rad] appear."""
        b = np.asarray(bearing, dtype=np.float64)
        return self.forward_angle - b if self.mirrored else self.forward_angle + b

    def bearing_of_screen_angle(self, phi: ArrayLike) -> NDArray[np.float64]:
        """Robot-frame bearing [rad] (unwrapped) seen at screen angle(s) ``phi`` [rad]."""
        p = np.asarray(phi, dtype=np.float64)
        return self.forward_angle - p if self.mirrored else p - self.forward_angle


def radius_of_row(row: ArrayLike, model: RingModel, height: int) -> Any:
    """Ring radius [px] sampled by panorama row coordinate(s) (pixel-centre convention).

    Args:
        row: row coordinate(s) [px], 0 = top of the panorama.
        model: the ring geometry.
        height: panorama height H [px].

    Returns:
        radius [px]; float for a scalar input.
    """
    h = _check_width(height)
    r = np.asarray(row, dtype=np.float64)
    dr = (model.r_outer - model.r_inner) / h
    rad = model.r_outer - (r + 0.5) * dr if model.outer_on_top else model.r_inner + (r + 0.5) * dr
    return _out(rad, r.ndim == 0)


def _row_of_radius(rad: NDArray[np.float64], model: RingModel, height: int) -> NDArray[np.float64]:
    dr = (model.r_outer - model.r_inner) / height
    if model.outer_on_top:
        return (model.r_outer - rad) / dr - 0.5
    return (rad - model.r_inner) / dr - 0.5


# --------------------------------------------------------------------------- unwrap tables


@dataclass(frozen=True, eq=False)
class UnwrapTables:
    """Look-up tables of :func:`cv2.remap` from a raw ring image to a panorama.

    Attributes:
        map_x: (height, width) float32, source image x [px] for each panorama pixel.
        map_y: (height, width) float32, source image y [px] for each panorama pixel.
        width: panorama width W [px].
        height: panorama height H [px].
        source_shape: (rows, cols) of the raw ring image the tables expect [px].
        model: the ring geometry the tables were built from.
    """

    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    width: int
    height: int
    source_shape: tuple[int, int]
    model: RingModel | None = field(default=None)


def make_unwrap_tables(
    model: RingModel, width: int, height: int, source_shape: tuple[int, int] | None = None
) -> UnwrapTables:
    """Build the remap tables for unwrapping a ring image into a W x H panorama.

    Args:
        model: the ring geometry.
        width: panorama width W [px].
        height: panorama height H [px].
        source_shape: (rows, cols) of the raw ring image [px]; default: the smallest image that
            holds the whole outer circle, ``(ceil(cy + r_outer) + 1, ceil(cx + r_outer) + 1)``.

    Returns:
        The tables; pass them to :func:`unwrap` for every frame.
    """
    w = _check_width(width)
    h = _check_width(height)
    if source_shape is None:
        src = (
            math.ceil(model.cy + model.r_outer) + 1,
            math.ceil(model.cx + model.r_outer) + 1,
        )
    else:
        src = _check_size(source_shape, "source_shape")
    cols = np.arange(w, dtype=np.float64)
    rows = np.arange(h, dtype=np.float64)
    phi = model.screen_angle(bearing_of_column(cols, w))  # (W,)
    rad = radius_of_row(rows, model, h)  # (H,)
    map_x = (model.cx + rad[:, None] * np.cos(phi)[None, :]).astype(np.float32)
    map_y = (model.cy - rad[:, None] * np.sin(phi)[None, :]).astype(np.float32)
    return UnwrapTables(map_x, map_y, w, h, src, model)


def unwrap(ring_image: NDArray[np.uint8], tables: UnwrapTables) -> NDArray[np.uint8]:
    """Unwrap a raw ring image into a panorama (bilinear, pixels outside the image are 0).

    Args:
        ring_image: uint8 (rows, cols) or (rows, cols, 3), of ``tables.source_shape``.
        tables: from :func:`make_unwrap_tables`.

    Returns:
        uint8 panorama (H, W) or (H, W, 3).

    Raises:
        InputError: bad dtype or ndim, or an image shape other than the tables expect.
    """
    check_panorama(ring_image, "ring image")
    if ring_image.shape[:2] != tuple(tables.source_shape):
        raise InputError(
            f"expected a ring image of shape {tuple(tables.source_shape)} (+ optional 3 "
            f"channels) as the unwrap tables were built for, got {ring_image.shape}"
        )
    return _remap_bilinear(ring_image, tables.map_x, tables.map_y)


def _remap_bilinear(
    image: NDArray[np.uint8], map_x: NDArray[np.float32], map_y: NDArray[np.float32]
) -> NDArray[np.uint8]:
    """``image`` sampled at ``(map_x, map_y)`` [px], bilinear, 0 outside the image."""
    return cv2.remap(
        image,
        map_x,
        map_y,
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=0,
    )


# --------------------------------------------------------------------------- ring tables


@dataclass(frozen=True, eq=False)
class RingTables:
    """Look-up tables of :func:`cv2.remap` from a panorama to a raw ring image (the inverse).

    The maps index a panorama extended by one wrapped column (column W = column 0), so that
    bilinear interpolation across the seam is correct. Pixels outside the annulus map outside
    the panorama and come out 0.

    Attributes:
        map_x: (rows, cols) float32, panorama column [px] for each ring-image pixel.
        map_y: (rows, cols) float32, panorama row [px] for each ring-image pixel.
        width: panorama width W [px] the tables expect.
        height: panorama height H [px] the tables expect.
        image_shape: (rows, cols) of the ring image produced [px].
    """

    map_x: NDArray[np.float32]
    map_y: NDArray[np.float32]
    width: int
    height: int
    image_shape: tuple[int, int]


def make_ring_tables(
    model: RingModel, width: int, height: int, image_size: tuple[int, int]
) -> RingTables:
    """Build the remap tables for drawing a W x H panorama as a raw ring image.

    Args:
        model: the ring geometry.
        width: panorama width W [px].
        height: panorama height H [px].
        image_size: (rows, cols) of the ring image to produce [px] -- numpy order, like
            ``ndarray.shape[:2]`` (e.g. ``(480, 640)`` for a 640 x 480 camera).

    Returns:
        The tables; pass them to :func:`remap_to_ring` for every frame.
    """
    w = _check_width(width)
    h = _check_width(height)
    rows_img, cols_img = _check_size(image_size, "image_size")
    yy, xx = np.mgrid[0:rows_img, 0:cols_img].astype(np.float64)
    dx = xx - model.cx
    dy = yy - model.cy
    rad = np.hypot(dx, dy)
    bearing = model.bearing_of_screen_angle(np.arctan2(-dy, dx))
    col = column_of_bearing(bearing, w)
    # Inside the annulus, clamp rows to the outermost pixel centres (no blending with the border).
    row = np.clip(_row_of_radius(rad, model, h), 0.0, h - 1.0)
    outside = (rad < model.r_inner) | (rad > model.r_outer)
    col[outside] = -10.0
    row[outside] = -10.0
    return RingTables(col.astype(np.float32), row.astype(np.float32), w, h, (rows_img, cols_img))


def remap_to_ring(panorama: NDArray[np.uint8], tables: RingTables) -> NDArray[np.uint8]:
    """Draw a panorama as a raw ring image with precomputed tables (bilinear, 0 outside).

    Args:
        panorama: uint8 (H, W) or (H, W, 3) of the size the tables were built for.
        tables: from :func:`make_ring_tables`.

    Returns:
        uint8 ring image of ``tables.image_shape`` (+ 3 channels for a colour panorama).
    """
    check_panorama(panorama)
    if panorama.shape[:2] != (tables.height, tables.width):
        raise InputError(
            f"expected a panorama of shape ({tables.height}, {tables.width}) (+ optional 3 "
            f"channels) as the ring tables were built for, got {panorama.shape}"
        )
    extended = np.concatenate([panorama, panorama[:, :1]], axis=1)
    return _remap_bilinear(extended, tables.map_x, tables.map_y)


def ring_from_panorama(
    panorama: NDArray[np.uint8], model: RingModel, image_size: tuple[int, int]
) -> NDArray[np.uint8]:
    """Draw a panorama as the raw ring image a camera with ``model`` would see.

    Builds the tables each call; for a stream of frames build them once with
    :func:`make_ring_tables` and call :func:`remap_to_ring`.

    Args:
        panorama: uint8 (H, W) or (H, W, 3).
        model: the ring geometry.
        image_size: (rows, cols) of the ring image [px], numpy order.

    Returns:
        uint8 ring image; pixels outside the annulus are 0.
    """
    check_panorama(panorama)
    h, w = panorama.shape[:2]
    return remap_to_ring(panorama, make_ring_tables(model, w, h, image_size))
