"""Triangle meshes with texture coordinates for boxes, cylinders and the floor.

PyBullet's built-in box visual stretches a texture once over each face; these meshes instead
give texture coordinates in metres divided by the tile size, so a texture repeats every
``tile`` metres on every face (or is fitted once per face with ``fit=True``). Pure functions:
they return vertex lists for ``pybullet.createVisualShape(GEOM_MESH, vertices=..., ...)``.

Texture coordinates stay non-negative (TinyRenderer wraps them with ``modf``, which misbehaves
for negative values). Triangles wind counter-clockwise seen from outside.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from topo_nav.errors import InputError

#: Most squares one face is cut into (a 200 m floor in 0.2 m squares).
MAX_SQUARES = 1_000_000


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A triangle mesh.

    Attributes:
        vertices: (V, 3) [m].
        indices: (T*3,) int vertex indices.
        uvs: (V, 2) texture coordinates.
        normals: (V, 3) unit normals.
    """

    vertices: NDArray[np.float64]
    indices: NDArray[np.int64]
    uvs: NDArray[np.float64]
    normals: NDArray[np.float64]

    def as_pybullet(self) -> dict:
        """Keyword arguments for ``pybullet.createVisualShape(pybullet.GEOM_MESH, ...)``."""
        return {
            "vertices": self.vertices.tolist(),
            "indices": [int(i) for i in self.indices],
            "uvs": self.uvs.tolist(),
            "normals": self.normals.tolist(),
        }


def _merge(parts: list[tuple]) -> TriMesh:
    verts, idx, uvs, normals = [], [], [], []
    base = 0
    for v, i, uv, n in parts:
        verts.append(v)
        idx.append(np.asarray(i) + base)
        uvs.append(uv)
        normals.append(n)
        base += len(v)
    return TriMesh(
        np.vstack(verts).astype(np.float64),
        np.concatenate(idx).astype(np.int64),
        np.vstack(uvs).astype(np.float64),
        np.vstack(normals).astype(np.float64),
    )


def _quad(origin, u_axis, v_axis, u_len, v_len, tile, fit, normal, cell=math.inf) -> tuple:
    """A rectangle origin + [0, u_len] u_axis + [0, v_len] v_axis facing ``normal``, cut into
    a grid of squares of at most ``cell`` [m] (small triangles keep TinyRenderer's clipping at
    the camera plane well-behaved)."""
    o, ua, va = np.asarray(origin, float), np.asarray(u_axis, float), np.asarray(v_axis, float)
    if not all(math.isfinite(v) and v > 0 for v in (u_len, v_len)) or not cell > 0:
        raise InputError(f"expected a face of finite sides > 0 [m] and a cell > 0 [m], got "
                         f"{u_len} x {v_len} in cells of {cell}")
    nu = max(1, math.ceil(u_len / cell - 1e-9))
    nv = max(1, math.ceil(v_len / cell - 1e-9))
    if nu * nv > MAX_SQUARES:
        raise InputError(f"expected a face of at most {MAX_SQUARES:,} squares, got a {u_len:g} "
                         f"x {v_len:g} m face cut into {cell:g} m squares ({nu * nv:.3g})")
    us, vs = np.linspace(0.0, u_len, nu + 1), np.linspace(0.0, v_len, nv + 1)
    uu, vv = np.meshgrid(us, vs, indexing="ij")  # (nu+1, nv+1)
    verts = o + uu.reshape(-1, 1) * ua + vv.reshape(-1, 1) * va
    su, sv = (u_len, v_len) if fit else (tile, tile)
    uv = np.column_stack([uu.ravel() / su, vv.ravel() / sv])
    n = np.asarray(normal, float)
    ccw = np.dot(np.cross(ua, va), n) > 0
    tri = []
    for i in range(nu):
        for j in range(nv):
            a, b = i * (nv + 1) + j, (i + 1) * (nv + 1) + j  # (i, j), (i+1, j)
            c, d = b + 1, a + 1  # (i+1, j+1), (i, j+1)
            tri += [a, b, c, a, c, d] if ccw else [a, c, b, a, d, c]
    return verts, tri, uv, np.tile(n, (len(verts), 1))


def box_mesh(size, tile: float = 1.0, fit: bool = False, cell: float = 1.0) -> TriMesh:
    """A box centred on the origin.

    Args:
        size: (sx, sy, sz) [m].
        tile: texture tile side [m].
        fit: one texture per face instead of tiling.
        cell: faces are cut into squares of at most this side [m].

    Returns:
        TriMesh.
    """
    sx, sy, sz = (float(s) for s in size)
    hx, hy, hz = sx / 2, sy / 2, sz / 2
    ex, ey, ez = np.eye(3)
    faces = [
        _quad((-hx, -hy, -hz), ex, ez, sx, sz, tile, fit, -ey, cell),  # y- face
        _quad((hx, hy, -hz), -ex, ez, sx, sz, tile, fit, ey, cell),  # y+ face
        _quad((hx, -hy, -hz), ey, ez, sy, sz, tile, fit, ex, cell),  # x+ face
        _quad((-hx, hy, -hz), -ey, ez, sy, sz, tile, fit, -ex, cell),  # x- face
        _quad((-hx, -hy, hz), ex, ey, sx, sy, tile, fit, ez, cell),  # top
        _quad((-hx, hy, -hz), ex, -ey, sx, sy, tile, fit, -ez, cell),  # bottom
    ]
    return _merge(faces)


def floor_mesh(size, tile: float = 1.0, fit: bool = False, cell: float = 0.5) -> TriMesh:
    """The floor's top face at z = 0, from (0, 0) to ``size``, cut into ~``cell`` m squares.

    Args:
        size: (sx, sy) [m].
        tile: texture tile side [m].
        fit: one texture over the whole floor.
        cell: side of the squares the floor is cut into [m]. Triangles that cross the camera
            plane are clipped by TinyRenderer but shaded wrongly (black or missing wedges at
            the bottom of the views): small squares keep those out of the field of view.
    """
    sx, sy = (float(s) for s in size)
    return _merge([_quad((0, 0, 0), (1, 0, 0), (0, 1, 0), sx, sy, tile, fit, (0, 0, 1), cell)])


def cylinder_mesh(
    radius: float, height: float, tile: float = 1.0, fit: bool = False, segments: int = 24
) -> TriMesh:
    """An upright cylinder centred on the origin (z from -height/2 to +height/2).

    Args:
        radius: [m].
        height: [m].
        tile: texture tile side [m]; the side's u coordinate is the arc length.
        fit: one texture around the side.
        segments: facets around the axis.
    """
    a = np.linspace(0.0, 2 * math.pi, segments + 1)
    circ = 2 * math.pi * radius
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)
    hz = height / 2
    side_v = np.vstack(
        [
            np.column_stack([ring, np.full(len(a), -hz)]),
            np.column_stack([ring, np.full(len(a), hz)]),
        ]
    )
    su, sv = (circ, height) if fit else (tile, tile)
    u = a / (2 * math.pi) * circ / su
    side_uv = np.vstack([np.column_stack([u, np.zeros_like(u)]),
                         np.column_stack([u, np.full_like(u, height / sv)])])  # fmt: skip
    nrm = np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])
    side_n = np.vstack([nrm, nrm])
    m = len(a)
    tri = []
    for k in range(segments):
        b0, b1, t0, t1 = k, k + 1, m + k, m + k + 1
        tri += [b0, b1, t1, b0, t1, t0]
    parts = [(side_v, tri, side_uv, side_n)]
    for z, sign in ((hz, 1.0), (-hz, -1.0)):
        cap_v = np.vstack([[0.0, 0.0, z], np.column_stack([ring[:-1], np.full(segments, z)])])
        cap_uv = (cap_v[:, :2] + radius) / ((2 * radius) if fit else tile)
        cap_n = np.tile([0.0, 0.0, sign], (segments + 1, 1))
        cap_t = []
        for k in range(segments):
            i0, i1 = 1 + k, 1 + (k + 1) % segments
            cap_t += [0, i0, i1] if sign > 0 else [0, i1, i0]
        parts.append((cap_v, cap_t, cap_uv, cap_n))
    return _merge(parts)
