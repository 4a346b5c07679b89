"""Free floor around the robot from one panorama, and whether a short path has room.

After a bump the robot backs off and tries a blind detour to one side; where neither side has
room (a corridor, a door) both tries bump. :func:`free_floor` estimates, from one panorama, how
far the floor is free along each bearing; :func:`room` checks a path (points in the robot frame)
against it, so the robot only tries a side with room.

Method
------
1. The floor band: rows below the horizon that see the floor out to ``max_distance`` (3 m: the
   59 bottom rows of the default camera, 0.87 m to 2.96 m) may hold a floor's end; rows up to
   the top of an ``OBSTACLE_HEIGHT`` obstacle standing 3 m away are classified (69 rows).
2. Their colour is blurred along the rows only (Gaussian, ``BLUR_SIGMA`` = 4 px: sensor noise of
   6 grey levels drops to ~1.7; no blur down the columns, which moved a wall's foot 1-2 rows
   nearer) and converted to CIE Lab.
3. The floor's appearance is learned in this same frame from the ``reference`` sector (+-20 deg,
   rows out to 1.2 m): mean and covariance of Lab, refitted once without the 10 % farthest
   samples (a little of a wall in the patch does not widen it), plus ``MIN_SIGMA`` squared per
   channel: 3 for L (the floor's large dark and light mottle patches differ in lightness more
   than the few rows behind show), 0.5 for a, b (a plain grey floor next to grey walls differs
   by ~4 units of a or b: a wider floor took those walls for floor).
4. A pixel is floor when its Mahalanobis distance to that model is at most ``THRESHOLD`` = 8;
   a 5-column majority filter removes isolated misclassified pixels.
5. Each column is scanned from the bottom row up: the floor ends at the first non-floor row
   above which at least ``FILL`` = 70 % of the rows an ``OBSTACLE_HEIGHT`` = 0.2 m obstacle
   standing there would fill are non-floor (32 rows at 0.87 m, 11 at 3 m): a wall, box or
   trunk fills them, a dark patch of floor texture rarely does. The free distance is the floor
   distance of the row below (0 when the bottom row is the end, ``far`` when none is). Each
   sector takes the 20 % quantile of its columns' distances (a pole of a few columns still
   counts, one stray column does not).

Measured with benchmarks/study_floor.py (442 poses in five world families, three lights, gain
and noise; truth from rays cast against the collision shapes), with these constants: the
false-no-room rate (no room said, room there) of the 0.6 m detour leg by :func:`room` is <= 1.7
% in every indoor family and condition (0 % in the plain family); the per-sector error where
the floor ends within 2.5 m has a median of 0.014-0.026 m under the worlds' own light and up to
0.09 m at dusk with noise; 3.3-5.7 ms per call at 1014 x 172. A lower THRESHOLD or MIN_SIGMA of
L takes more floor patches for obstacles (false-no-room up to 10 % at THRESHOLD 5); a higher
one takes more walls for floor. Known failures (docs/teach.md, session 22): floors that look
like the walls (the plain family at dusk or with noise: false-room 18-26 % by :func:`room`),
grass (often seen as an obstacle, though passable: field false-no-room 1-6 % by :func:`room`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from topo_nav.errors import InputError
from topo_nav.homing.panorama import check_panorama, wrap_angle

__all__ = ["BLIND", "END_SLACK", "FloorCamera", "FreeFloor", "free_floor", "free_points", "room",
           "seen_discs"]

BLUR_SIGMA = 4.0  # [px] Gaussian blur across (along the rows only) before the colour model
REFERENCE_DISTANCE = 1.2  # [m] floor rows of the reference sector the model is learned from
REFERENCE_HALF_WIDTH = math.radians(20.0)  # [rad] half width of the reference sector
TRIM = 0.1  # fraction of reference samples farthest from the first fit, dropped
MIN_SIGMA = (3.0, 0.5, 0.5)  # [Lab units] least spread of L, a, b of the floor model
THRESHOLD = 8.0  # Mahalanobis distance up to which a pixel is floor
RUN = 3  # least window [rows]
OBSTACLE_HEIGHT = 0.2  # [m] least height of an obstacle: its window of rows above the contact
FILL = 0.7  # fraction of the window that must be non-floor
MAJORITY = (5, 1)  # [px] across, down: majority filter of the non-floor mask
QUANTILE = 0.2  # of the column distances, per sector


def _finite(x: object) -> bool:
    """Whether ``x`` is a finite real number (not a bool)."""
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool) \
        and math.isfinite(x)


@dataclass(frozen=True)
class FloorCamera:
    """The panorama's vertical geometry.

    Attributes:
        elevations: (H,) elevation [rad] of each row's centre, row 0 top (strictly decreasing).
        mount_height: optical centre above the floor [m], > 0.
    """

    elevations: tuple[float, ...]
    mount_height: float

    def __post_init__(self) -> None:
        e = np.asarray(self.elevations, dtype=np.float64)
        if e.ndim != 1 or len(e) < 2 or not np.all(np.isfinite(e)):
            raise InputError(f"expected at least 2 finite row elevations [rad], got {e.shape}")
        if not np.all(np.diff(e) < 0) or not np.all(np.abs(e) < math.pi / 2):
            raise InputError("expected row elevations strictly decreasing in (-pi/2, pi/2) [rad]")
        h = self.mount_height
        if not (_finite(h) and h > 0):
            raise InputError(f"expected a finite mount_height > 0 [m], got {h!r}")

    @classmethod
    def equal_angle(cls, height: int, elevation_min_deg: float, elevation_max_deg: float,
                    mount_height: float) -> FloorCamera:  # fmt: skip
        """Equal angle per row (the simulator's camera): the centre of row ``r`` is at
        ``e_max - (r + 0.5) * (e_max - e_min) / height``."""
        if isinstance(height, bool) or not isinstance(height, int | np.integer) or height < 2:
            raise InputError(f"expected a panorama height >= 2 [rows], got {height!r}")
        lo, hi = math.radians(elevation_min_deg), math.radians(elevation_max_deg)
        e = hi - (np.arange(height) + 0.5) * (hi - lo) / height
        return cls(tuple(float(v) for v in e), float(mount_height))

    def floor_distance(self) -> NDArray[np.float64]:
        """(H,) horizontal distance [m] at which each row sees the floor (inf at or above the
        horizon)."""
        e = -np.asarray(self.elevations)
        with np.errstate(divide="ignore"):
            return np.where(e > 0, self.mount_height / np.tan(np.maximum(e, 1e-12)), np.inf)


@dataclass(frozen=True)
class FreeFloor:
    """Free floor per sector.

    Attributes:
        bearings: (n,) sector centre bearings [rad], robot frame: 0 ahead, CCW (left) positive.
        distance: (n,) free floor [m] from the camera along each bearing: 0.0 where the bottom
            row already isn't floor; ``far`` where floor is seen out to the farthest row checked.
        near: nearest floor distance the camera sees (bottom row) [m].
        far: farthest floor distance checked [m].
    """

    bearings: NDArray
    distance: NDArray
    near: float
    far: float


@dataclass(frozen=True)
class _Band:
    rows: NDArray[np.intp]  # panorama rows classified, top to bottom
    fd: NDArray[np.float64]  # their floor distances [m]
    contact: int  # the last `contact` rows (floor out to max_distance) may hold a floor's end
    window: NDArray[np.intp]  # (contact,) rows from each contact row (bottom first) upward that
    # an obstacle of OBSTACLE_HEIGHT standing there fills


@lru_cache(maxsize=8)  # per camera: free_floor runs once a second while following
def _band(camera: FloorCamera, max_distance: float) -> _Band:
    fd = camera.floor_distance()
    e = np.asarray(camera.elevations)
    contact = np.nonzero(fd <= max_distance)[0]
    if len(contact) < RUN + 1 or contact[-1] != len(fd) - 1:
        raise InputError(f"expected a camera that sees the floor out to {max_distance} m in at "
                         f"least {RUN + 1} rows, got {len(contact)}")  # fmt: skip
    h = camera.mount_height
    top = -np.arctan((h - OBSTACLE_HEIGHT) / fd[contact])  # elevation of the obstacle's top
    first = int(np.searchsorted(-e, -top.max()))  # rows at or below the highest top
    rows = np.arange(min(first, contact[0]), len(fd))
    up_e = e[rows][::-1]  # bottom first, increasing
    k = np.searchsorted(up_e, top[::-1], side="right") - np.arange(len(contact))
    return _Band(rows, fd[rows], len(contact), np.maximum(k, RUN))


def _lab(band: NDArray[np.uint8]) -> NDArray[np.float32]:
    """(R, W, 3) blurred Lab of an RGB band, blurred round the panorama's seam."""
    pad = math.ceil(3 * BLUR_SIGMA)
    wide = np.concatenate([band[:, -pad:], band, band[:, :pad]], axis=1)
    wide = cv2.GaussianBlur(wide.astype(np.float32) / 255.0, (2 * pad + 1, 1), BLUR_SIGMA,
                            borderType=cv2.BORDER_REPLICATE)  # fmt: skip
    return cv2.cvtColor(wide, cv2.COLOR_RGB2Lab)[:, pad:-pad]


def _whiten(x: NDArray[np.float32], m: NDArray[np.float32]) -> NDArray[np.float32]:
    """Squared norm of the affine map ``m`` (3, 4) of each Lab pixel of ``x`` (..., 3)."""
    y = cv2.transform(x.reshape(-1, 1, 3), m)
    return cv2.transform(y * y, np.ones((1, 3), np.float32)).reshape(x.shape[:-1])


def _model(samples: NDArray[np.float32]) -> NDArray[np.float32]:
    """(3, 4) whitening map of the floor's Lab samples (N, 3), trimmed once: a pixel's squared
    Mahalanobis distance to the floor model is the squared norm of its image."""
    x = samples
    for _ in range(2):
        mu = x.mean(axis=0, dtype=np.float64)
        cov = np.cov(x, rowvar=False) + np.diag(np.square(MIN_SIGMA))
        a = np.linalg.inv(np.linalg.cholesky(cov))
        m = np.hstack([a, -(a @ mu)[:, None]]).astype(np.float32)
        d2 = _whiten(x, m)
        x = x[d2 <= np.quantile(d2, 1.0 - TRIM)]
    return m


def _not_floor(lab: NDArray[np.float32], m: NDArray[np.float32]) -> NDArray[np.bool_]:
    bad = (_whiten(lab, m) > THRESHOLD**2).astype(np.float32)
    bad = np.concatenate([bad[:, -2:], bad, bad[:, :2]], axis=1)
    bad = cv2.blur(bad, MAJORITY, borderType=cv2.BORDER_REPLICATE)[:, 2:-2]
    return bad > 0.5


def _column_distance(bad: NDArray[np.bool_], band: _Band, far: float) -> NDArray[np.float64]:
    """(W,) free distance per column from the (R, W) non-floor mask, rows top to bottom: the
    floor ends at the lowest contact row above which an obstacle's window is FILL non-floor."""
    up = bad[::-1].astype(np.int32)  # bottom row first
    c = np.concatenate([np.zeros((1, up.shape[1]), np.int32), np.cumsum(up, axis=0)])
    i = np.arange(band.contact)
    j = np.minimum(i + band.window, len(up))
    ends = (c[j] - c[i] >= FILL * (j - i)[:, None]) & (up[: band.contact] > 0)  # (contact, W)
    first = np.where(ends.any(axis=0), ends.argmax(axis=0), -1)
    fd_up = band.fd[::-1]
    out = np.where(first > 0, fd_up[np.maximum(first - 1, 0)], 0.0)
    return np.where(first < 0, far, out)


def _sectors(col: NDArray, n: int) -> tuple[NDArray, NDArray]:
    w = len(col)
    sector = (np.arange(w) * n) // w
    order = np.lexsort((col, sector))
    start = np.searchsorted(sector[order], np.arange(n))
    count = np.bincount(sector, minlength=n)
    dist = col[order][start + np.floor(QUANTILE * (count - 1)).astype(np.intp)]
    centre = (np.arange(n) + 0.5) * w / n - 0.5
    return np.asarray(wrap_angle(math.pi - 2 * math.pi * centre / w)), dist


def free_floor(panorama: NDArray[np.uint8], camera: FloorCamera, *, reference: float = math.pi,
               sectors: int = 72, max_distance: float = 3.0) -> FreeFloor:  # fmt: skip
    """Free floor distance along each of ``sectors`` bearings, from one panorama.

    Args:
        panorama: (H, W, 3) RGB (or (H, W) grey) uint8 panorama in the project's convention.
        camera: its vertical geometry (H rows).
        reference: bearing [rad] of a sector known to be free floor (the way the robot just
            came, behind it): the floor's appearance is learned from the bottom rows there, in
            this same frame (so it adapts to light and to each world's floor texture).
        sectors: number of equal sectors, 1 <= sectors <= W.
        max_distance: farthest floor distance checked [m] (``far``).

    Raises:
        InputError: a bad panorama, a panorama height other than the camera's, a camera that
            does not see the floor, a bad ``sectors``, ``reference`` or ``max_distance``.
    """
    img = check_panorama(panorama)
    if img.shape[0] != len(camera.elevations):
        raise InputError(f"expected a panorama of {len(camera.elevations)} rows (the camera's), "
                         f"got {img.shape[0]}")  # fmt: skip
    w = img.shape[1]
    if isinstance(sectors, bool) or not isinstance(sectors, int | np.integer) or not (
        1 <= sectors <= w
    ):
        raise InputError(f"expected sectors an int in [1, {w}], got {sectors!r}")
    if not _finite(reference):
        raise InputError(f"expected a finite reference bearing [rad], got {reference!r}")
    if not (_finite(max_distance) and max_distance > 0):
        raise InputError(f"expected a finite max_distance > 0 [m], got {max_distance!r}")
    band = _band(camera, max_distance)
    rows, fd = band.rows, band.fd
    pixels = img[rows] if img.ndim == 3 else np.repeat(img[rows][:, :, None], 3, axis=2)
    lab = _lab(pixels)
    bearing = np.asarray(wrap_angle(math.pi - 2 * math.pi * np.arange(w) / w))
    ref_cols = np.abs(np.asarray(wrap_angle(bearing - reference))) <= REFERENCE_HALF_WIDTH
    ref_rows = fd <= max(REFERENCE_DISTANCE, fd[-RUN - 1])
    samples = lab[ref_rows][:, ref_cols].reshape(-1, 3)
    m = _model(samples)
    far = float(fd[-band.contact])
    col = _column_distance(_not_floor(lab, m), band, far)
    bearings, dist = _sectors(col, int(sectors))
    return FreeFloor(bearings, dist, float(fd[-1]), far)


#: A sector whose bottom row sees no floor has something nearer than ``near`` (0.87 m with the
#: default camera), how near the camera cannot tell: it is taken free out to this far [m]. So
#: the points of a path within about ``BLIND - clearance`` of the robot need nothing of such a
#: sector: the obstacle the robot backed off from (0.55 m ahead of its centre) takes no room
#: from a detour leg turned 70 deg away from it, while a wall beside the leg's end does.
#: Chosen with benchmarks/study_detour_room.py (docs/teach.md, session 22): at 0.4-0.6 m
#: detours that had room were lost, at 0.7 m none of 288 samples' first legs.
BLIND = 0.7


def _discs(free: FreeFloor, points: ArrayLike, clearance: float) -> tuple[NDArray, ...]:
    """The rays of ``free`` through the disc of radius ``clearance`` round each point (m, 2):
    ``(d, cross, entry, exit)``: the points' distances (m,); (m, n) whether sector j's ray
    crosses point i's disc (or is the sector nearest its bearing), and where along the ray it
    enters and leaves the disc (its nearest point when it misses), the exit at most ``far``."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or not np.all(np.isfinite(pts)):
        raise InputError(f"expected finite points of shape (m, 2) [m], got {pts.shape}")
    if not (_finite(clearance) and clearance >= 0):
        raise InputError(f"expected a finite clearance >= 0 [m], got {clearance!r}")
    d = np.hypot(pts[:, 0], pts[:, 1])[:, None]
    off = np.asarray(wrap_angle(free.bearings[None, :] - np.arctan2(pts[:, 1], pts[:, 0])[:, None]))
    along, perp = d * np.cos(off), d * np.abs(np.sin(off))  # (m, n) of each sector's ray
    cross = (perp < clearance) & (along > 0)  # rays through the disc round the point
    cross[np.arange(len(d)), np.argmin(np.abs(off), axis=1)] = True  # and the nearest one
    half = np.sqrt(np.clip(clearance**2 - perp**2, 0.0, None))
    return d[:, 0], cross, along - half, np.minimum(along + half, free.far)


def free_points(free: FreeFloor, points: ArrayLike, clearance: float, *,
                blind: float = BLIND) -> NDArray[np.bool_]:  # fmt: skip
    """(m,) whether each point has free floor (see :func:`room`)."""
    d, cross, _, need = _discs(free, points, clearance)  # each ray free to the disc's far side
    reach = np.where(free.distance > 0, free.distance, blind)[None, :]
    ok = np.all(~cross | (reach >= need - 1e-9), axis=1)
    return ok | (d <= clearance)


#: A floor's end this much short of a disc [m] counts as in it: the end is the row below what
#: stands there (0.02-0.1 m short), and a wall's face at the disc's edge is what would touch.
END_SLACK = 0.1


def seen_discs(free: FreeFloor, points: ArrayLike,
               clearance: float) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:  # fmt: skip
    """``(occupied, free)``, (m,) each: what this view says of the disc of radius
    ``clearance`` round each point (m, 2) [robot frame]. Of the sectors whose ray crosses the
    disc (as in :func:`free_points`), ``free`` when every one is free out to the disc's far
    side (or to ``far``); ``occupied`` when the floor seen along one of them ends within the
    disc, or :data:`END_SLACK` short of it (something stands in it). A ray whose floor ends
    before that (something in front hides the disc) and a sector that sees no floor at its
    bottom row say neither. Points whose disc reaches nearer than ``near`` are neither (the
    camera sees no floor there), and those whose disc reaches beyond ``far`` not free (it
    looked no farther)."""
    d, cross, entry, exit_ = _discs(free, points, clearance)
    reach = np.asarray(free.distance, dtype=np.float64)[None, :]
    ok = reach >= exit_ - 1e-9
    inside = (reach > 0) & (reach >= entry - END_SLACK) & ~ok
    seen = d >= free.near + clearance
    within = d + clearance <= free.far  # free only where the view looked that far
    return seen & np.any(cross & inside, axis=1), seen & within & np.all(~cross | ok, axis=1)


def room(free: FreeFloor, points: ArrayLike, clearance: float, *, blind: float = BLIND) -> bool:
    """Whether each point (m, 2) [x ahead, y left, metres, robot frame] has free floor round it:
    every sector whose ray (from the robot) crosses the disc of radius ``clearance`` round the
    point, and the sector nearest the point's bearing, is free out to the disc's far side
    along it (at most ``free.far``). A sector whose bottom row sees no floor counts as free
    out to ``blind`` [m] (default :data:`BLIND`). Points with ``d <= clearance`` are taken as
    free (the robot is there).

    Returns:
        True when every point has free floor (True for no points).

    Raises:
        InputError: points not finite (m, 2), clearance not finite >= 0.
    """
    return bool(np.all(free_points(free, points, clearance, blind=blind)))
