"""The homing laws of Liu, Pradalier and Siegwart (T-RO 2013), plus HSVS and ALV baselines.

Every law maps matched features -- bearings and scales seen now and at home, index-aligned --
to a translational velocity ``u = (u_x, u_y)`` in the **current robot frame** (x forward, y
left). The model and its one sign convention are those of ``docs/homing-math.md`` (shared):

    bearing     beta_i = atan2(y_i - y, x_i - x) - theta            [rad]
    scale       s_i = S_i f / l_i                                    (pin-hole)
    ds_i/dt     = (s_i / l_i) (c_i . u)          c_i = (cos beta_i, sin beta_i)
    dbeta_i/dt  = (sin beta_i u_x - cos beta_i u_y) / l_i - omega

Laws (``method`` names):

- ``ssvs``: the paper's simplified law, ``u = sum_i w_i (s*_i - s_i) c_i`` with constant weights
  ``w_i = 1``. O(n), no matrix, no heading needed.
- ``ssvs_norm``: the same with normalised weights ``w_i = 1 / s*_i`` (scale-free: the result does
  not depend on the image resolution).
  With true distances given, both SSVS variants use the Lyapunov weights
  ``w_i = s_i / (s*_i^2 l_i)`` for which ``E = 1/2 sum((s_i - s*_i)/s*_i)^2`` is non-increasing.
- ``hsvs``: Churchill and Vardy's heuristic, ``u = sum_i sign(s*_i - s_i) c_i``. O(n).
- ``sovs``: scale-only visual servoing, ``u = -L_s^+ e_s`` with ``e_s = s - s*``.
- ``bovs``: bearing-only visual servoing, ``u = -L_b^+ e_b`` with
  ``e_b = wrap(beta - beta* + rotation)``; needs the heading change ``rotation``.
- ``sbvs``: scale and bearing, the full ``2n x 3`` interaction matrix; the bearing error has the
  rotation removed when it is given, otherwise the omega column absorbs small rotations.
- ``alv``: average landmark vector, ``u = mean c_i - mean c*_i`` with the home vectors rotated into
  the current frame; needs ``rotation``.

Interaction matrices are evaluated at the **current** measurements (the classic IBVS choice
``L_e(t)``): it is what a robot has at hand and it keeps the law exact near home. Unknown
distances are taken as 1 (``l_i = l*_i = 1``), as the paper does; pass ``distances`` to use the
true ones. The returned vector is not normalised: its length shrinks with the error, a gain
multiplies it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from topo_nav.errors import DegenerateInputError, InputError
from topo_nav.homing.panorama import wrap_angle

METHODS: tuple[str, ...] = ("ssvs", "ssvs_norm", "hsvs", "sovs", "bovs", "sbvs", "alv")
"""Names accepted by :func:`homing_vector`."""

#: Fewest matches each law needs: the matrix laws need a rank-2 (rank-3 for SBVS) system.
MIN_MATCHES: dict[str, int] = {
    "ssvs": 1,
    "ssvs_norm": 1,
    "hsvs": 1,
    "sovs": 2,
    "bovs": 2,
    "sbvs": 2,
    "alv": 1,
}

_NEEDS_ROTATION = frozenset({"bovs", "alv"})
_RCOND = 1e-10  # singular values below this fraction of the largest count as zero


@dataclass(frozen=True)
class Matches:
    """Matched features, current view against home view, index-aligned.

    Attributes:
        bearings: (n,) bearings now, robot frame [rad].
        scales: (n,) scales now [px], > 0.
        ref_bearings: (n,) bearings at home, home robot frame [rad].
        ref_scales: (n,) scales at home [px], > 0.
        distances: (n,) distances now [m], or None for the unit-distance assumption.
        ref_distances: (n,) distances at home [m], or None.
    """

    bearings: np.ndarray
    scales: np.ndarray
    ref_bearings: np.ndarray
    ref_scales: np.ndarray
    distances: np.ndarray | None = None
    ref_distances: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.bearings.shape[0])


def _as_vector(name: str, value: object, n: int | None) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1:
        raise InputError(f"expected {name} of shape (n,), got {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise InputError(f"expected {name} of shape ({n},) like bearings, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"expected finite {name}, got {int(np.sum(~np.isfinite(arr)))} NaN/inf")
    return arr


def check_matches(
    bearings: object,
    scales: object,
    ref_bearings: object,
    ref_scales: object,
    distances: object = None,
    ref_distances: object = None,
) -> Matches:
    """Validate matched-feature arrays once, at the public edge.

    Raises:
        InputError: a shape differs, a value is NaN/inf, or a scale/distance is not positive.
    """
    b = _as_vector("bearings", bearings, None)
    n = b.shape[0]
    s = _as_vector("scales", scales, n)
    rb = _as_vector("ref_bearings", ref_bearings, n)
    rs = _as_vector("ref_scales", ref_scales, n)
    if n and (s.min() <= 0 or rs.min() <= 0):
        raise InputError(f"expected positive scales, got min {min(s.min(), rs.min()):g}")
    d = rd = None
    if (distances is None) != (ref_distances is None):
        raise InputError("expected both distances and ref_distances, or neither; got one")
    if distances is not None:
        d = _as_vector("distances", distances, n)
        rd = _as_vector("ref_distances", ref_distances, n)
        if n and (d.min() <= 0 or rd.min() <= 0):
            raise InputError(f"expected positive distances, got min {min(d.min(), rd.min()):g}")
    return Matches(b, s, rb, rs, d, rd)


# --- interaction matrices ------------------------------------------------------------------


def scale_interaction(bearings: np.ndarray, scales: np.ndarray, distances=None) -> np.ndarray:
    """Scale rows of the interaction matrix, ``d s / dt = L_s (u_x, u_y, omega)``.

    Args:
        bearings: (n,) [rad]. scales: (n,) [px]. distances: (n,) [m] or None (unit).

    Returns:
        (n, 3) rows ``[(s/l) cos b, (s/l) sin b, 0]``.
    """
    k = scales if distances is None else scales / distances
    return np.column_stack((k * np.cos(bearings), k * np.sin(bearings), np.zeros_like(k)))


def bearing_interaction(bearings: np.ndarray, distances=None) -> np.ndarray:
    """Bearing rows of the interaction matrix, ``d beta / dt = L_b (u_x, u_y, omega)``.

    Returns:
        (n, 3) rows ``[sin b / l, -cos b / l, -1]``.
    """
    inv_l = 1.0 if distances is None else 1.0 / distances
    return np.column_stack(
        (np.sin(bearings) * inv_l, -np.cos(bearings) * inv_l, -np.ones_like(bearings))
    )


def _servo(L: np.ndarray, e: np.ndarray, rank: int, method: str) -> np.ndarray:
    """``-L^+ e`` with a rank check, so a degenerate geometry never yields a wild velocity."""
    sv = np.linalg.svd(L, compute_uv=False)
    if sv.size < rank or sv[0] <= 0 or sv[rank - 1] < _RCOND * sv[0]:
        raise DegenerateInputError(
            f"{method}: interaction matrix has rank < {rank} "
            f"(features at {L.shape[0]} bearings too few or collinear)"
        )
    return -(np.linalg.pinv(L, rcond=_RCOND) @ e)


# --- the laws, on validated Matches ---------------------------------------------------------


def _unit_vectors(bearings: np.ndarray) -> np.ndarray:
    return np.column_stack((np.cos(bearings), np.sin(bearings)))


def _ssvs(m: Matches, rotation, *, normalised: bool) -> np.ndarray:
    if m.distances is not None:
        w = m.scales / (m.ref_scales**2 * m.distances)
    elif normalised:
        w = 1.0 / m.ref_scales
    else:
        w = 1.0
    k = w * (m.ref_scales - m.scales)
    return np.array([k @ np.cos(m.bearings), k @ np.sin(m.bearings)])


def _hsvs(m: Matches, rotation) -> np.ndarray:
    k = np.sign(m.ref_scales - m.scales)
    return np.array([k @ np.cos(m.bearings), k @ np.sin(m.bearings)])


def _sovs(m: Matches, rotation) -> np.ndarray:
    L = scale_interaction(m.bearings, m.scales, m.distances)[:, :2]
    return _servo(L, m.scales - m.ref_scales, 2, "sovs")


def _bearing_error(m: Matches, rotation) -> np.ndarray:
    rot = 0.0 if rotation is None else rotation
    return wrap_angle(m.bearings - m.ref_bearings + rot)


def _bovs(m: Matches, rotation) -> np.ndarray:
    L = bearing_interaction(m.bearings, m.distances)[:, :2]
    return _servo(L, _bearing_error(m, rotation), 2, "bovs")


def sbvs_velocity(m: Matches, rotation=None) -> np.ndarray:
    """SBVS on validated matches: ``(u_x, u_y, omega)`` from the full ``2n x 3`` system.

    When ``rotation`` is known it is removed from the bearing errors and the omega column then
    only corrects the residual; without it, omega absorbs small rotations.
    """
    L = np.vstack(
        (
            scale_interaction(m.bearings, m.scales, m.distances),
            bearing_interaction(m.bearings, m.distances),
        )
    )
    e = np.concatenate((m.scales - m.ref_scales, _bearing_error(m, rotation)))
    return _servo(L, e, 3, "sbvs")


def _sbvs(m: Matches, rotation) -> np.ndarray:
    return sbvs_velocity(m, rotation)[:2]


def _alv(m: Matches, rotation) -> np.ndarray:
    now = _unit_vectors(m.bearings).mean(axis=0)
    home = _unit_vectors(m.ref_bearings - rotation).mean(axis=0)
    return now - home


_LAWS: dict[str, Callable[[Matches, float | None], np.ndarray]] = {
    "ssvs": lambda m, r: _ssvs(m, r, normalised=False),
    "ssvs_norm": lambda m, r: _ssvs(m, r, normalised=True),
    "hsvs": _hsvs,
    "sovs": _sovs,
    "bovs": _bovs,
    "sbvs": _sbvs,
    "alv": _alv,
}


def homing_vector_of(method: str, matches: Matches, rotation: float | None = None) -> np.ndarray:
    """:func:`homing_vector` on already validated :class:`Matches` (no re-checking per call)."""
    law = _LAWS.get(method)
    if law is None:
        raise InputError(f"expected a method in {', '.join(METHODS)}; got {method!r}")
    n = len(matches)
    if n < MIN_MATCHES[method]:
        raise DegenerateInputError(
            f"{method} needs at least {MIN_MATCHES[method]} matches, got {n}"
        )
    if method in _NEEDS_ROTATION and rotation is None:
        raise InputError(
            f"{method} needs the heading change 'rotation' (compass, or the outlier-rejection "
            "vote); got None"
        )
    if rotation is not None and not np.isfinite(rotation):
        raise InputError(f"expected a finite rotation [rad], got {rotation}")
    u = law(matches, rotation)
    if not np.all(np.isfinite(u)):  # pragma: no cover - guarded by the checks above
        raise DegenerateInputError(f"{method} produced a non-finite velocity {u}")
    return u


def homing_vector(
    method: str,
    bearings,
    scales,
    ref_bearings,
    ref_scales,
    rotation: float | None = None,
    *,
    distances=None,
    ref_distances=None,
) -> np.ndarray:
    """Homing velocity from matched features, in the current robot frame.

    Args:
        method: one of :data:`METHODS`.
        bearings: (n,) bearings of the matches now, robot frame [rad].
        scales: (n,) scales now (SIFT key point size) [px].
        ref_bearings: (n,) bearings of the same features at home, home frame [rad].
        ref_scales: (n,) scales at home [px].
        rotation: heading change ``theta - theta_home`` [rad]; needed by ``bovs`` and ``alv``,
            used by ``sbvs`` when given, ignored by the scale laws.
        distances: (n,) true distances now [m], or None for the unit-distance assumption.
        ref_distances: (n,) true distances at home [m], or None.

    Returns:
        (2,) ``u = (u_x, u_y)`` [unit of scale per unit gain], robot frame (x forward, y left).

    Raises:
        InputError: unknown method, bad shapes, NaN/inf, non-positive scales, missing rotation.
        DegenerateInputError: fewer matches than the law needs, or a rank-deficient geometry.
    """
    m = check_matches(bearings, scales, ref_bearings, ref_scales, distances, ref_distances)
    return homing_vector_of(method, m, rotation)
