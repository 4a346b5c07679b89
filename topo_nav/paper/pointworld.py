"""A point-landmark world and a holonomic robot homing in it (the paper's Fig. 4 simulation).

Landmarks are points on the four walls of a rectangular room, each with a physical size
``S_i`` [m]. A robot at pose ``(x, y, theta)`` sees every landmark (an omnidirectional camera,
no occlusion) with the model of ``docs/homing-math.md``:

    bearing  beta_i = wrap(atan2(y_i - y, x_i - x) - theta)      [rad], robot frame
    scale    s_i    = S_i f / l_i                                  (pin-hole, l_i the distance)

Default geometry (chosen so the straight start -> home line is about 40 m, as the paper's
travelled distances of 41.3-42.1 suggest):

- room ``x in [-40, 40]``, ``y in [-30, 30]`` [m] (80 m x 60 m), landmarks on its walls;
- home ``(20, 0)`` heading 0, the reference the paper uses for its error fields;
- start ``(-18, 12)`` heading 0: ``|start - home| = sqrt(38^2 + 12^2) = 39.85`` m.

:func:`simulate_homing` moves a holonomic robot by ``gain * dt * u`` each iteration, ``u`` the
homing vector of :func:`topo_nav.homing.laws.homing_vector` rotated into the world frame. The
heading
is kept fixed for every law (the paper's first, holonomic stage); the rotation the laws need is
the true heading change, the rotation vote, or none.

Trajectory metrics (:func:`path_length`, :func:`mean_abs_curvature`): the travelled distance is
the sum of the step lengths; the mean absolute curvature is the path mean of ``|d phi / ds|``,
``phi`` the heading of the path (of consecutive positions, not of the robot), i.e. the total
absolute turning of the polyline divided by its length [rad/m].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from topo_nav.checks import NON_NEGATIVE, check_fields
from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.laws import METHODS, homing_vector
from topo_nav.homing.outliers import reject_outliers
from topo_nav.homing.panorama import wrap_angle as wrap

Room = tuple[float, float, float, float]
"""``(xmin, xmax, ymin, ymax)`` [m]."""

DEFAULT_ROOM: Room = (-40.0, 40.0, -30.0, 30.0)
DEFAULT_HOME: tuple[float, float, float] = (20.0, 0.0, 0.0)
DEFAULT_START: tuple[float, float, float] = (-18.0, 12.0, 0.0)
DEFAULT_SIZE_RANGE: tuple[float, float] = (0.5, 1.5)

_MIN_DISTANCE = 1e-9  # [m] closer than this a landmark has no defined bearing or scale
_MIN_SEGMENT = 1e-9  # [m] path segments shorter than this carry no heading


def _rng(rng: np.random.Generator | int | None, what: str) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, bool) or not isinstance(rng, int | np.integer):
        raise InputError(f"{what} needs a seed (int) or a numpy.random.Generator, got {rng!r}")
    return np.random.default_rng(int(rng))


def _check_room(room: object) -> Room:
    try:
        xmin, xmax, ymin, ymax = (float(v) for v in room)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(f"expected room = (xmin, xmax, ymin, ymax), got {room!r}") from None
    if not (xmin < xmax and ymin < ymax) or not np.all(np.isfinite([xmin, xmax, ymin, ymax])):
        raise InputError(f"expected a finite room with xmin < xmax and ymin < ymax, got {room!r}")
    return (xmin, xmax, ymin, ymax)


def _check_pose(name: str, pose: object) -> np.ndarray:
    arr = np.asarray(pose, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"expected {name} = finite (x, y, theta), got {np.asarray(pose).tolist()}")
    return arr


@dataclass(frozen=True)
class PointWorld:
    """Point landmarks with physical sizes, on the walls of a room.

    Attributes:
        positions: (N, 2) landmark positions in the world frame [m].
        sizes: (N,) physical sizes ``S_i`` [m], > 0.
        room: ``(xmin, xmax, ymin, ymax)`` of the room the landmarks line [m].
    """

    positions: np.ndarray
    sizes: np.ndarray
    room: Room = DEFAULT_ROOM

    def __post_init__(self) -> None:
        pos = np.asarray(self.positions, dtype=np.float64)
        sizes = np.asarray(self.sizes, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise InputError(f"expected positions of shape (N, 2), got {pos.shape}")
        if sizes.shape != (pos.shape[0],):
            raise InputError(f"expected sizes of shape ({pos.shape[0]},), got {sizes.shape}")
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(sizes))):
            raise InputError("expected finite landmark positions and sizes, got NaN/inf")
        if sizes.size and sizes.min() <= 0:
            raise InputError(f"expected positive landmark sizes, got min {sizes.min():g}")
        pos.setflags(write=False)
        sizes.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "sizes", sizes)
        object.__setattr__(self, "room", _check_room(self.room))

    def __len__(self) -> int:
        return int(self.positions.shape[0])


def make_world(
    rng: np.random.Generator | int,
    n_landmarks: int = 80,
    room: Room = DEFAULT_ROOM,
    size_range: tuple[float, float] = DEFAULT_SIZE_RANGE,
) -> PointWorld:
    """Landmarks uniformly along the walls of ``room``, sizes uniform in ``size_range``.

    Args:
        rng: seed or generator.
        n_landmarks: number of landmarks N, >= 1.
        room: ``(xmin, xmax, ymin, ymax)`` [m].
        size_range: ``(lo, hi)`` of the physical sizes [m], 0 < lo <= hi.

    Returns:
        A :class:`PointWorld`; the same seed gives the same world.
    """
    gen = _rng(rng, "make_world")
    xmin, xmax, ymin, ymax = _check_room(room)
    if int(n_landmarks) != n_landmarks or n_landmarks < 1:
        raise InputError(f"expected n_landmarks >= 1, got {n_landmarks!r}")
    lo, hi = (float(v) for v in size_range)
    if not 0.0 < lo <= hi:
        raise InputError(f"expected size_range with 0 < lo <= hi [m], got {size_range!r}")
    w, h = xmax - xmin, ymax - ymin
    # arc length along the perimeter, counter-clockwise from (xmin, ymin)
    t = gen.uniform(0.0, 2.0 * (w + h), int(n_landmarks))
    x = np.select(
        [t < w, t < w + h, t < 2 * w + h], [xmin + t, xmax, xmax - (t - w - h)], default=xmin
    )
    y = np.select(
        [t < w, t < w + h, t < 2 * w + h],
        [ymin, ymin + (t - w), ymax],
        default=ymax - (t - 2 * w - h),
    )
    sizes = gen.uniform(lo, hi, int(n_landmarks))
    return PointWorld(np.column_stack((x, y)), sizes, (xmin, xmax, ymin, ymax))


@dataclass(frozen=True)
class Noise:
    """Measurement noise of :func:`observe`.

    Attributes:
        bearing_std: standard deviation of additive Gaussian bearing noise [rad], >= 0.
        scale_rel_std: relative scale noise, >= 0: ``s <- s * exp(scale_rel_std * z)``,
            ``z ~ N(0, 1)`` (about ``1 + scale_rel_std * z``, and never negative).
    """

    bearing_std: float = 0.0
    scale_rel_std: float = 0.0

    def __post_init__(self) -> None:
        check_fields(self, bearing_std=NON_NEGATIVE, scale_rel_std=NON_NEGATIVE)

    @property
    def active(self) -> bool:
        """True when any noise is non-zero."""
        return self.bearing_std > 0 or self.scale_rel_std > 0


@dataclass(frozen=True)
class Observation:
    """What the robot sees of every landmark, index-aligned with the world's landmarks.

    Attributes:
        bearings: (N,) bearings in the robot frame [rad], in [-pi, pi).
        scales: (N,) scales ``S_i f / l_i`` [unit of f].
        distances: (N,) true distances ``l_i`` [m] (noise-free).
    """

    bearings: np.ndarray
    scales: np.ndarray
    distances: np.ndarray


def observe(
    world: PointWorld,
    pose: object,
    focal: float = 1.0,
    noise: Noise | None = None,
    rng: np.random.Generator | int | None = None,
) -> Observation:
    """Bearings, scales and distances of every landmark seen from ``pose``.

    Args:
        world: the landmarks.
        pose: ``(x, y, theta)`` [m, m, rad].
        focal: focal length ``f`` of the pin-hole scale model, > 0 [px or any unit].
        noise: measurement noise, or None for none.
        rng: seed or generator; required when ``noise`` is non-zero.

    Returns:
        An :class:`Observation`.

    Raises:
        InputError: a bad pose or focal, or noise without a seed/generator.
        DegenerateInputError: the robot stands on a landmark.
    """
    p = _check_pose("pose", pose)
    if not (np.isfinite(focal) and focal > 0):
        raise InputError(f"expected focal > 0, got {focal!r}")
    delta = world.positions - p[:2]
    dist = np.hypot(delta[:, 0], delta[:, 1])
    if dist.size and dist.min() < _MIN_DISTANCE:
        raise DegenerateInputError(f"pose {p.tolist()} is on a landmark (distance {dist.min():g})")
    bearings = np.arctan2(delta[:, 1], delta[:, 0]) - p[2]
    scales = world.sizes * focal / dist
    if noise is not None and noise.active:
        gen = _rng(rng, "observe with noise")
        bearings = bearings + noise.bearing_std * gen.standard_normal(dist.size)
        scales = scales * np.exp(noise.scale_rel_std * gen.standard_normal(dist.size))
    return Observation(wrap(bearings), scales, dist)


def error_norms(obs: Observation, ref: Observation, rotation: float = 0.0) -> tuple[float, float]:
    """Scale and bearing error norms of an observation against the home observation.

    Args:
        obs: observation now. ref: observation at home.
        rotation: heading change ``theta - theta_home`` removed from the bearing errors [rad].

    Returns:
        ``(|(s - s*) / s*|, |wrap(beta - beta* + rotation)|)``: Euclidean norms over the
        landmarks of the relative scale error [-] and of the bearing error [rad].
    """
    e_s = (obs.scales - ref.scales) / ref.scales
    e_b = wrap(obs.bearings - ref.bearings + rotation)
    return float(np.linalg.norm(e_s)), float(np.linalg.norm(e_b))


def path_length(positions: np.ndarray) -> float:
    """Length of the polyline through ``positions`` ((T, 2) [m]) [m]."""
    pts = np.asarray(positions, dtype=np.float64)[:, :2]
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0


def mean_abs_curvature(positions: np.ndarray) -> float:
    """Path mean of ``|d phi / ds|`` of the polyline through ``positions`` [rad/m].

    ``phi`` is the heading of each segment between consecutive positions; segments shorter than
    1e-9 m are dropped (they carry no heading). The result is the total absolute turning
    ``sum |wrap(phi_k - phi_{k-1})|`` divided by the path length: a straight path gives 0, a
    circle of radius r gives 1/r. 0 for a path of fewer than two segments.

    Args:
        positions: (T, 2) or (T, 3) positions (a third column, the heading, is ignored) [m].
    """
    pts = np.asarray(positions, dtype=np.float64)[:, :2]
    seg = np.diff(pts, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    keep = length >= _MIN_SEGMENT
    seg, length = seg[keep], length[keep]
    if len(seg) < 2:
        return 0.0
    phi = np.arctan2(seg[:, 1], seg[:, 0])
    turning = np.abs(wrap(np.diff(phi)))
    return float(np.sum(turning) / np.sum(length))


@dataclass(frozen=True)
class HomingRun:
    """One simulated homing run.

    Attributes:
        method: the homing law. gain: its gain.
        poses: (T, 3) poses ``(x, y, theta)`` [m, m, rad], the start first; T = iterations + 1.
        scale_errors: (T,) relative scale error norm ``|(s - s*)/s*|`` at each pose [-].
        bearing_errors: (T,) bearing error norm ``|wrap(beta - beta* + dtheta)|`` at each pose,
            the true heading change ``dtheta`` removed [rad].
        distances: (T,) distance to home at each pose [m].
        converged: True when the run ended within ``tol`` of home.
        iterations: number of moves made.
        stop_reason: ``"converged"``, ``"max_iters"`` or ``"degenerate: <message>"`` (the law
            raised :class:`~topo_nav.errors.DegenerateInputError`).
        travelled: path length [m] (:func:`path_length`).
        curvature: mean absolute curvature [rad/m] (:func:`mean_abs_curvature`).
    """

    method: str
    gain: float
    poses: np.ndarray
    scale_errors: np.ndarray
    bearing_errors: np.ndarray
    distances: np.ndarray
    converged: bool
    stop_reason: str
    iterations: int = field(init=False)
    travelled: float = field(init=False)
    curvature: float = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "iterations", int(len(self.poses) - 1))
        object.__setattr__(self, "travelled", path_length(self.poses))
        object.__setattr__(self, "curvature", mean_abs_curvature(self.poses))


def simulate_homing(
    world: PointWorld,
    start_pose: object,
    home_pose: object,
    method: str,
    gain: float,
    *,
    max_iters: int = 1000,
    dt: float = 1.0,
    tol: float = 0.5,
    distances: Literal["unit", "true"] = "unit",
    noise: Noise | None = None,
    rng: np.random.Generator | int | None = None,
    outlier_rejection: bool = False,
    outlier_threshold: float = 1.0,
    rotation_source: Literal["true", "vote"] | None = "true",
    focal: float = 1.0,
    max_speed: float | None = None,
) -> HomingRun:
    """Home a holonomic robot with one law in the point world.

    Each iteration: observe; stop if within ``tol`` of home; compute
    ``u = homing_vector(method, ...)`` against the home observation (taken once, at the start,
    with the same noise model); move by ``gain * dt * u`` rotated into the world frame. The
    heading never changes.

    Args:
        world: the landmarks.
        start_pose: ``(x, y, theta)`` where the robot starts [m, m, rad].
        home_pose: ``(x, y, theta)`` where the home snapshot was taken [m, m, rad].
        method: a name in :data:`topo_nav.homing.laws.METHODS`.
        gain: ``lambda`` > 0, multiplies ``u``.
        max_iters: most moves before giving up, >= 0.
        dt: time step [s], > 0.
        tol: success radius around home [m], > 0.
        distances: ``"unit"`` (the laws assume ``l_i = 1``) or ``"true"`` (they get the true
            distances now and at home).
        noise: measurement noise, or None.
        rng: seed or generator; required with noise. Draws happen in a fixed order, so the same
            seed gives the same run.
        outlier_rejection: drop matches the rotation vote flags before the law sees them.
        outlier_threshold: inlier threshold of the vote [rad].
        rotation_source: where the heading change comes from: ``"true"`` (ground truth, a
            compass), ``"vote"`` (the rotation vote's estimate) or None (not given; ``bovs`` and
            ``alv`` then raise).
        focal: focal length of the scale model (:func:`observe`).
        max_speed: top speed [m/s]: each step is shortened to at most ``max_speed * dt`` [m];
            None for no cap.

    Returns:
        A :class:`HomingRun`.

    Raises:
        InputError: bad arguments (also a law that needs a rotation when ``rotation_source`` is
            None). A :class:`~topo_nav.errors.DegenerateInputError` from the law ends the run
            and is recorded in ``stop_reason``.
    """
    if method not in METHODS:
        raise InputError(f"expected a method in {', '.join(METHODS)}; got {method!r}")
    start = _check_pose("start_pose", start_pose)
    home = _check_pose("home_pose", home_pose)
    for name, v in (("gain", gain), ("dt", dt), ("tol", tol)):
        if not (np.isfinite(v) and v > 0):
            raise InputError(f"expected {name} > 0, got {v!r}")
    if int(max_iters) != max_iters or max_iters < 0:
        raise InputError(f"expected max_iters >= 0, got {max_iters!r}")
    if distances not in ("unit", "true"):
        raise InputError(f"expected distances 'unit' or 'true', got {distances!r}")
    if rotation_source not in ("true", "vote", None):
        raise InputError(
            f"expected rotation_source 'true', 'vote' or None, got {rotation_source!r}"
        )
    if max_speed is not None and not (np.isfinite(max_speed) and max_speed > 0):
        raise InputError(f"expected max_speed > 0 or None, got {max_speed!r}")
    gen = _rng(rng, "simulate_homing with noise") if noise is not None and noise.active else None

    ref = observe(world, home, focal, noise, gen)
    pose = start.copy()
    poses, e_scale, e_bearing, d_home = [], [], [], []
    converged, stop_reason = False, "max_iters"
    for k in range(int(max_iters) + 1):
        obs = observe(world, pose, focal, noise, gen)
        true_rotation = float(wrap(pose[2] - home[2]))
        es, eb = error_norms(obs, ref, true_rotation)
        poses.append(pose.copy())
        e_scale.append(es)
        e_bearing.append(eb)
        d_home.append(float(np.hypot(*(pose[:2] - home[:2]))))
        if d_home[-1] < tol:
            converged, stop_reason = True, "converged"
            break
        if k == max_iters:
            break
        keep = slice(None)
        rotation: float | None = None
        if rotation_source == "true":
            rotation = true_rotation
        if outlier_rejection or rotation_source == "vote":
            try:
                vote = reject_outliers(obs.bearings, ref.bearings, outlier_threshold)
            except DegenerateInputError as err:
                stop_reason = f"degenerate: {err}"
                break
            if rotation_source == "vote":
                rotation = vote.rotation
            if outlier_rejection:
                keep = vote.inliers
        try:
            u = homing_vector(
                method,
                obs.bearings[keep],
                obs.scales[keep],
                ref.bearings[keep],
                ref.scales[keep],
                rotation,
                distances=obs.distances[keep] if distances == "true" else None,
                ref_distances=ref.distances[keep] if distances == "true" else None,
            )
        except DegenerateInputError as err:
            stop_reason = f"degenerate: {err}"
            break
        step = gain * dt * u
        if max_speed is not None:
            norm = float(np.hypot(*step))
            if norm > max_speed * dt:
                step = step * (max_speed * dt / norm)
        c, s = np.cos(pose[2]), np.sin(pose[2])
        pose = pose + np.array([c * step[0] - s * step[1], s * step[0] + c * step[1], 0.0])
    return HomingRun(
        method=method,
        gain=float(gain),
        poses=np.array(poses),
        scale_errors=np.array(e_scale),
        bearing_errors=np.array(e_bearing),
        distances=np.array(d_home),
        converged=converged,
        stop_reason=stop_reason,
    )
