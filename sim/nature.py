"""Meshes of outdoor things generated from a seed: vegetation patches, lumpy blobs, a skyline.

Pure functions over numpy arrays (no PyBullet): each returns a :class:`~sim.shapes.TriMesh` (or
the vertices a footprint or a convex collision hull is made of) for the spec values
:class:`~sim.spec.Scatter`, :class:`~sim.spec.Blob` and :class:`~sim.spec.Sky`. The same value
gives the same mesh, to the bit.

TinyRenderer culls back faces, so blades and leaves are two triangles each, one per side; their
shading normals lean upwards (as grass renderers do), so a blade is not black when the light
comes from above. A blade takes one colour of the material's texture (its three corners share
nearly one texture coordinate), so a patch shows the texture's colour variation blade by blade.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sim.shapes import TriMesh, _merge, _quad
from sim.spec import Blob, Floor, Scatter, Sky

#: Most blades (or leaves) one scatter patch may have: two triangles each.
MAX_BLADES = 20_000

_UP = np.array([0.0, 0.0, 1.0])
_AZIMUTHS, _RINGS = 10, 6  # a blob's facets: azimuth steps and latitude rings (poles included)


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _two_sided(tri: NDArray[np.float64], uv: NDArray[np.float64], lift: float) -> TriMesh:
    """Triangles (N, 3, 3) with texture coordinates (N, 3, 2), each drawn from both sides.

    ``lift`` is added to the up component of the shading normals before normalising.
    """
    n = len(tri)
    normal = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    front = _unit(normal + lift * _UP)
    back = _unit(-normal + lift * _UP)
    verts = np.concatenate([tri, tri[:, ::-1]], axis=0).reshape(-1, 3)
    uvs = np.concatenate([uv, uv[:, ::-1]], axis=0).reshape(-1, 2)
    normals = np.repeat(np.concatenate([front, back], axis=0), 3, axis=0)
    return TriMesh(verts, np.arange(6 * n, dtype=np.int64), uvs, normals)


def scatter_mesh(s: Scatter) -> TriMesh:
    """The triangles of a vegetation patch, in world coordinates (the body sits at the origin).

    Grass: each tussock is ``blades`` narrow blades rising from near its centre and leaning
    outwards by up to its spread. Bush: each bush is ``blades`` wide leaves scattered over a dome
    of its spread and height.
    """
    rng = np.random.default_rng(s.seed)
    r = s.radius * np.sqrt(rng.random(s.count))
    a = rng.uniform(0.0, 2 * math.pi, s.count)
    centers = np.asarray(s.center) + np.column_stack([r * np.cos(a), r * np.sin(a)])
    height = rng.uniform(*s.height, s.count)
    spread = rng.uniform(*s.spread, s.count)
    t = np.repeat(np.arange(s.count), s.blades)  # tussock of each blade
    nb = len(t)
    phi = rng.uniform(0.0, 2 * math.pi, nb)
    out = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(nb)])
    side = np.column_stack([-np.sin(phi), np.cos(phi), np.zeros(nb)])
    base = np.column_stack([centers[t], np.zeros(nb)])
    if s.kind == "grass":
        base = base + out * (spread[t] * 0.35 * np.sqrt(rng.random(nb)))[:, None]
        h = height[t] * rng.uniform(0.55, 1.0, nb)
        lean = spread[t] * rng.uniform(0.3, 1.3, nb)
        width = rng.uniform(0.025, 0.05, nb) * (0.6 + height[t] / max(s.height[1], 1e-9))
        tip = base + out * lean[:, None] + _UP * h[:, None]
        tri = np.stack([base - side * (width / 2)[:, None], base + side * (width / 2)[:, None],
                        tip], axis=1)  # fmt: skip
        lift = 1.2
    else:
        # leaves on a dome: elevation angle up to 80 deg, radius to the bush's spread
        el = np.arcsin(rng.uniform(0.0, 0.98, nb))
        rad = spread[t] * rng.uniform(0.5, 1.0, nb)
        p0 = base + out * (rad * np.cos(el))[:, None] + _UP * (height[t] * np.sin(el))[:, None]
        size = rng.uniform(0.06, 0.14, nb) * (0.5 + spread[t] / max(s.spread[1], 1e-9))
        d1 = _unit(rng.normal(size=(nb, 3)) + out)
        d2 = _unit(np.cross(d1, rng.normal(size=(nb, 3))))
        tri = np.stack([p0, p0 + d1 * size[:, None], p0 + (d1 * 0.5 + d2) * size[:, None]],
                       axis=1)  # fmt: skip
        tri[:, :, 2] = np.maximum(tri[:, :, 2], 0.01)
        lift = 0.8
    uv0 = rng.uniform(0.02, 0.95, (nb, 2))
    uv = uv0[:, None, :] + np.array([[0.0, 0.0], [0.01, 0.0], [0.005, 0.03]])
    return _two_sided(tri, uv, lift)


def blob_points(b: Blob) -> NDArray[np.float64]:
    """(V, 3) vertices of a blob in its own frame: centred on its axis, bottom at z = 0 (the
    body is placed at ``(center, z)`` with its yaw). Also its convex collision hull's points."""
    rng = np.random.default_rng(b.seed)
    el = np.linspace(-math.pi / 2, math.pi / 2, _RINGS)
    az = np.linspace(0.0, 2 * math.pi, _AZIMUTHS, endpoint=False)
    ee, aa = np.meshgrid(el[1:-1], az, indexing="ij")
    dirs = np.column_stack([(np.cos(ee) * np.cos(aa)).ravel(), (np.cos(ee) * np.sin(aa)).ravel(),
                            np.sin(ee).ravel()])  # fmt: skip
    dirs = np.vstack([[0.0, 0.0, -1.0], dirs, [0.0, 0.0, 1.0]])
    f = 1.0 + b.roughness * rng.uniform(-1.0, 1.0, len(dirs))
    p = dirs * f[:, None]
    half = np.asarray(b.size, dtype=np.float64) / 2
    out = p * half
    out[:, 2] = np.maximum(0.0, p[:, 2] * half[2] + half[2])
    return out


def _blob_faces() -> NDArray[np.int64]:
    faces = []
    ring = lambda i, k: 1 + i * _AZIMUTHS + k % _AZIMUTHS  # noqa: E731
    top = 1 + (_RINGS - 2) * _AZIMUTHS
    for k in range(_AZIMUTHS):
        faces.append((0, ring(0, k + 1), ring(0, k)))
        faces.append((top, ring(_RINGS - 3, k), ring(_RINGS - 3, k + 1)))
        for i in range(_RINGS - 3):
            a, b, c, d = ring(i, k), ring(i, k + 1), ring(i + 1, k + 1), ring(i + 1, k)
            faces += [(a, b, c), (a, c, d)]
    return np.asarray(faces, dtype=np.int64)


def blob_mesh(b: Blob, tile: float = 1.0) -> TriMesh:
    """A faceted blob (every face its own normal) in its own frame (:func:`blob_points`).

    Args:
        b: the blob.
        tile: texture tile side [m]: u is the azimuthal arc, v the height.
    """
    v = blob_points(b)
    faces = _blob_faces()
    tri = v[faces]  # (F, 3, 3)
    normal = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
    centroid = tri.mean(axis=1)
    centroid[:, 2] -= b.size[2] / 2
    flip = np.einsum("ij,ij->i", normal, centroid) < 0  # keep the winding outwards
    tri[flip] = tri[flip][:, ::-1]
    normal[flip] = -normal[flip]
    circ = math.pi * (b.size[0] + b.size[1]) / 2
    ang = np.mod(np.arctan2(tri[..., 1], tri[..., 0]), 2 * math.pi)
    uv = np.stack([ang / (2 * math.pi) * circ / tile, tri[..., 2] / tile], axis=-1)
    n = len(tri)
    return TriMesh(tri.reshape(-1, 3), np.arange(3 * n, dtype=np.int64), uv.reshape(-1, 2),
                   np.repeat(normal, 3, axis=0))  # fmt: skip


def _profile(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """A periodic hill profile in [0.15, 1] over ``n`` azimuth steps (a few random harmonics)."""
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    h = np.zeros(n)
    for k in (1, 2, 3, 5, 8, 13):
        h += rng.uniform(0.3, 1.0) / k**0.8 * np.cos(k * a + rng.uniform(0, 2 * math.pi))
    h = (h - h.min()) / max(h.max() - h.min(), 1e-12)
    return 0.15 + 0.85 * h


def _frame(inner, outer, cell: float, tile: float, anchor) -> list[tuple]:
    """Quads (as :func:`sim.shapes._quad` parts) covering rectangle ``outer`` minus ``inner``
    (both (x0, y0, x1, y1)), at z = 0 facing up, the texture tiled every ``tile`` [m] from
    ``anchor`` (x, y), a point below and left of ``outer``."""
    (ix0, iy0, ix1, iy1), (ox0, oy0, ox1, oy1) = inner, outer
    rects = [(ox0, oy0, ox1, iy0), (ox0, iy1, ox1, oy1), (ox0, iy0, ix0, iy1), (ix1, iy0, ox1, iy1)]
    ex, ey = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    parts = []
    for x0, y0, x1, y1 in rects:
        if x1 - x0 > 1e-9 and y1 - y0 > 1e-9:
            q = _quad((x0, y0, 0.0), ex, ey, x1 - x0, y1 - y0, 1.0, False, (0, 0, 1), cell)
            verts, tri, _, nrm = q
            uv = (verts[:, :2] - np.asarray(anchor)) / tile
            parts.append((verts, tri, uv, nrm))
    return parts


def skyline_meshes(sky: Sky, floor: Floor, tile: float = 1.0) -> dict[str, TriMesh]:
    """The skyline round ``floor``, in world coordinates.

    Args:
        sky: the skyline.
        floor: the floor it surrounds.
        tile: the floor's texture tile [m]: the ground goes on with the floor's texture.

    Returns:
        {"ground": the ground from the floor's edge out past the hills (z = -1 cm, cut finely
        near the floor, in the floor's material), "hills": a ring of hills at ``radius`` from
        the floor's centre, "trees": the tree line just in front of them (three-sided cones),
        and "backdrop" (when ``sky_color`` is set): an inward-facing cylinder behind the hills.}
    """
    rng = np.random.default_rng(sky.seed)
    (fx, fy), (sx, sy) = floor.origin, floor.size
    cx, cy = fx + sx / 2, fy + sy / 2
    r = sky.radius
    out: dict[str, TriMesh] = {}

    inner = (fx, fy, fx + sx, fy + sy)
    near = (fx - 3.0, fy - 3.0, fx + sx + 3.0, fy + sy + 3.0)
    far = (cx - r - 2.0, cy - r - 2.0, cx + r + 2.0, cy + r + 2.0)
    far = (*np.minimum(far[:2], near[:2]), *np.maximum(far[2:], near[2:]))
    anchor = (fx - tile * math.ceil((fx - far[0]) / tile),
              fy - tile * math.ceil((fy - far[1]) / tile))  # fmt: skip
    parts = _frame(inner, near, 1.0, tile, anchor) + _frame(near, far, 8.0, tile, anchor)
    ground = _merge(parts)
    ground.vertices[:, 2] = -0.01
    out["ground"] = ground

    n = 128
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    h = sky.hill_height * np.append(prof := _profile(rng, n), prof[0])
    radial = np.column_stack([np.cos(a), np.sin(a)])
    foot = np.column_stack([cx + r * radial[:, 0], cy + r * radial[:, 1], np.full(n + 1, -0.5)])
    back = r + 2.5 * h  # the hills slope back
    crest = np.column_stack([cx + back * radial[:, 0], cy + back * radial[:, 1], h])
    verts = np.vstack([foot, crest])
    tri = []
    for k in range(n):
        b0, b1, t0, t1 = k, k + 1, n + 1 + k, n + 2 + k
        tri += [b0, t1, b1, b0, t0, t1]  # counter-clockwise seen from the centre
    arc = a * r / 6.0
    uv = np.vstack([np.column_stack([arc, np.zeros(n + 1)]), np.column_stack([arc, h / 6.0])])
    slope = _unit(np.column_stack([-radial * h.max(), np.full(n + 1, 2.5 * h.max())]))
    out["hills"] = TriMesh(verts, np.asarray(tri, dtype=np.int64), uv, np.vstack([slope, slope]))

    if sky.trees > 0:
        centres = rng.uniform(0.0, 2 * math.pi, max(1, sky.trees // 8))
        ta = np.mod(rng.choice(centres, sky.trees) + rng.normal(0, 0.12, sky.trees), 2 * math.pi)
        tr = r - rng.uniform(0.5, 4.0, sky.trees)
        th = rng.uniform(*sky.tree_height, sky.trees)
        tw = th * rng.uniform(0.18, 0.3, sky.trees)
        rot = rng.uniform(0.0, 2 * math.pi, sky.trees)
        cones = []
        for x, y, height, w, q in zip(cx + tr * np.cos(ta), cy + tr * np.sin(ta), th, tw, rot,
                                      strict=True):  # fmt: skip
            corner = q + np.arange(3) * 2 * math.pi / 3
            base = [(x + w * math.cos(c), y + w * math.sin(c), -0.2) for c in corner]
            apex = (x, y, height)
            for j in range(3):
                cones.append((base[j], base[(j + 1) % 3], apex))
        tri_v = np.asarray(cones, dtype=np.float64)
        normal = _unit(np.cross(tri_v[:, 1] - tri_v[:, 0], tri_v[:, 2] - tri_v[:, 0]))
        m = len(tri_v)
        out["trees"] = TriMesh(tri_v.reshape(-1, 3), np.arange(3 * m, dtype=np.int64),
                               np.zeros((3 * m, 2)), np.repeat(normal, 3, axis=0))  # fmt: skip

    if sky.sky_color is not None:
        rb = r + 2.5 * sky.hill_height + 3.0
        seg, rows = 64, 4  # small enough triangles: TinyRenderer clips large ones badly
        b = np.linspace(0.0, 2 * math.pi, seg + 1)
        z = np.linspace(-1.0, 0.8 * rb, rows + 1)
        verts = np.array([(cx + rb * math.cos(t), cy + rb * math.sin(t), h)
                          for h in z for t in b])  # fmt: skip
        tri = []
        for i in range(rows):
            for k in range(seg):
                b0, b1 = i * (seg + 1) + k, i * (seg + 1) + k + 1
                t0, t1 = b0 + seg + 1, b1 + seg + 1
                tri += [b0, t1, b1, b0, t0, t1]
        # normals straight up: the light is the same all round (no bright and dark side)
        out["backdrop"] = TriMesh(verts, np.asarray(tri, dtype=np.int64),
                                  np.zeros((len(verts), 2)), np.tile(_UP, (len(verts), 1)))
    return out


def backdrop_reach(sky: Sky, floor: Floor) -> float:
    """Farthest distance [m] from a point of the floor to the skyline (the backdrop if any):
    what the camera's far plane must exceed to see all of it."""
    half_diag = math.hypot(*floor.size) / 2
    behind = 2.5 * sky.hill_height + (3.0 if sky.sky_color is not None else 0.0)
    return sky.radius + behind + half_diag
