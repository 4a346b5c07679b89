"""Random indoor worlds: ``random:SEED`` -> a :class:`~sim.worldfile.WorldSpec`.

The layout is a grid of cells (columns of random widths, rows of random heights). A row or a
column may be a corridor (narrow; its cells open into each other with no wall between them);
other neighbouring cells are separated by walls. Doors are cut along a random spanning tree of
the cells plus a few extra edges (loops), so the rooms are always connected. Rooms get clutter --
desks, shelves against walls, crates, bins, pillars -- each item kept only if the free space,
inflated by the robot radius, stays one 4-connected component and the door approaches stay
clear. Walls, floor and clutter get procedural textures from a pool drawn from the seed.
The same seed always gives the same spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim import grid as gridlib
from sim.people import MAX_PEOPLE, walker
from sim.spec import (
    Box,
    Cylinder,
    Floor,
    Light,
    Material,
    Person,
    ProceduralTexture,
    Wall,
    WorldSpec,
)
from sim.textures import KINDS
from topo_nav.checks import (
    COUNT,
    FRACTION,
    Range,
    check_fields,
    check_value,
)
from topo_nav.errors import InputError


@dataclass(frozen=True)
class RandomWorldParams:
    """Knobs of the random layout generator (lengths in [m]).

    Attributes:
        columns: (min, max) number of cell columns.
        rows: (min, max) number of cell rows.
        room_size: (min, max) side of a room cell.
        corridor_width: (min, max) width of a corridor row or column.
        corridor_prob: probability that a row (or a column) is a corridor.
        door_width: (min, max) width of a door opening.
        extra_door_prob: probability of a door on an edge the spanning tree did not need.
        clutter: (min, max) clutter items tried per room.
        wall_height: height of the walls.
        n_people: number of people walking back and forth along random paths.
        robot_radius: radius the connectivity check inflates obstacles by.
        grid_resolution: cell of the connectivity grid.
    """

    columns: tuple[int, int] = (2, 4)
    rows: tuple[int, int] = (1, 3)
    room_size: tuple[float, float] = (3.5, 6.0)
    corridor_width: tuple[float, float] = (1.8, 2.4)
    corridor_prob: float = 0.3
    door_width: tuple[float, float] = (0.9, 1.4)
    extra_door_prob: float = 0.3
    clutter: tuple[int, int] = (1, 5)
    wall_height: float = 2.5
    n_people: int = 0
    robot_radius: float = 0.25
    grid_resolution: float = 0.05

    def __post_init__(self) -> None:
        from sim.families.common import check_pairs

        check_pairs(self, **_PAIRS)
        check_fields(self, corridor_prob=FRACTION, extra_door_prob=FRACTION, wall_height=_SIZE,
                     robot_radius=_SIZE, grid_resolution=_SIZE,
                     n_people=Range(0, MAX_PEOPLE, integer=True))


_SIZE = Range(0.0, 20.0, lo_open=True)  # [m]
_PAIRS = {
    "columns": Range(1, 20, integer=True),
    "rows": Range(1, 20, integer=True),
    "room_size": _SIZE,
    "corridor_width": _SIZE,
    "door_width": _SIZE,
    "clutter": Range(0, 50, integer=True),
}

_WALL_T = 0.1
_DOOR_MARGIN = 0.6  # [m] between a door and the end of its wall
_DOOR_CLEAR = 1.0  # [m] kept free of clutter in front of and behind a door


def _find(parent: list[int], a: int) -> int:
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


def _layout_sizes(rng, lo_hi_n, lo_hi_size, corridor_width, prob, allow_corridor):
    n = int(rng.integers(lo_hi_n[0], lo_hi_n[1] + 1))
    corridor = [bool(allow_corridor and n >= 2 and rng.random() < prob) for _ in range(n)]
    if all(corridor):
        corridor[int(rng.integers(n))] = False
    sizes = [
        float(rng.uniform(*corridor_width)) if c else float(rng.uniform(*lo_hi_size))
        for c in corridor
    ]
    return sizes, corridor


def _segments_with_door(a, b, door, rng, lo_hi) -> tuple[list, tuple | None]:
    """Split the wall a-b around a door; returns (wall segments, (door centre, direction))."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    length = float(np.linalg.norm(b - a))
    if not door:
        return [(tuple(a), tuple(b))], None
    width = float(rng.uniform(*lo_hi))
    width = min(width, length - 2 * _DOOR_MARGIN)
    if width < 0.8:
        return [(tuple(a), tuple(b))], None
    d = (b - a) / length
    s0 = float(rng.uniform(_DOOR_MARGIN, length - _DOOR_MARGIN - width))
    p0, p1 = a + d * s0, a + d * (s0 + width)
    return [(tuple(a), tuple(p0)), (tuple(p1), tuple(b))], (tuple((p0 + p1) / 2), tuple(d), width)


def _material(rng, pool: list[ProceduralTexture]) -> Material:
    return Material(color=(1.0, 1.0, 1.0), texture=pool[int(rng.integers(len(pool)))])


def _free_components(spec: WorldSpec, params: RandomWorldParams, door_zones) -> tuple[int, bool]:
    occ = gridlib.rasterize(spec, params.grid_resolution)
    inflated = gridlib.inflate(occ, params.robot_radius + params.grid_resolution / 2)
    free = ~inflated.occupied
    n, _ = gridlib.components(free)
    doors_clear = all(inflated.free_at([c])[0] for c in door_zones)
    return n, doors_clear


def _clutter_item(rng, room, pool, wall_height):
    """One clutter item inside room (x0, y0, x1, y1): a Box or Cylinder."""
    x0, y0, x1, y1 = room
    kind = rng.choice(["desk", "shelf", "crate", "bin", "pillar"], p=[0.3, 0.25, 0.2, 0.15, 0.1])
    inner = _WALL_T / 2 + 0.02
    if kind in ("bin", "pillar"):
        r = float(rng.uniform(0.15, 0.25) if kind == "bin" else rng.uniform(0.15, 0.3))
        h = float(rng.uniform(0.4, 0.9)) if kind == "bin" else wall_height
        cx = float(rng.uniform(x0 + inner + r, x1 - inner - r))
        cy = float(rng.uniform(y0 + inner + r, y1 - inner - r))
        return Cylinder(center=(cx, cy), radius=r, height=h, material=_material(rng, pool))
    if kind == "shelf":
        length, depth = float(rng.uniform(0.8, 1.6)), float(rng.uniform(0.3, 0.45))
        h = float(rng.uniform(1.2, 2.0))
        side = int(rng.integers(4))  # against the left, right, bottom or top wall
        if side < 2:
            cx = x0 + inner + depth / 2 if side == 0 else x1 - inner - depth / 2
            cy = float(rng.uniform(y0 + inner + length / 2, y1 - inner - length / 2))
            size = (depth, length, h)
        else:
            cy = y0 + inner + depth / 2 if side == 2 else y1 - inner - depth / 2
            cx = float(rng.uniform(x0 + inner + length / 2, x1 - inner - length / 2))
            size = (length, depth, h)
        return Box(center=(cx, cy), size=size, material=_material(rng, pool))
    if kind == "desk":
        size = (float(rng.uniform(1.0, 1.6)), float(rng.uniform(0.6, 0.8)), 0.75)
        yaw = float(rng.choice([0.0, math.pi / 2]) + rng.normal(0.0, 0.05))
    else:
        s = float(rng.uniform(0.4, 0.8))
        size, yaw = (s, s * float(rng.uniform(0.7, 1.0)), s), float(rng.uniform(0, math.pi))
    reach = math.hypot(size[0], size[1]) / 2
    cx = float(rng.uniform(x0 + inner + reach, x1 - inner - reach))
    cy = float(rng.uniform(y0 + inner + reach, y1 - inner - reach))
    return Box(center=(cx, cy), size=size, yaw=yaw, material=_material(rng, pool))


@dataclass(frozen=True)
class _Layout:
    spec: WorldSpec  # floor, walls, light
    rooms: list[tuple[float, float, float, float]]  # (x0, y0, x1, y1) of the room cells
    corridors: list[tuple[float, float]]  # centres of the corridor cells
    door_zones: list[tuple[float, float]]  # points in front of and behind every door
    pool: list[ProceduralTexture]
    cells: tuple[int, int]  # (columns, rows)


def _structure(rng: np.random.Generator, params: RandomWorldParams, label: str) -> _Layout:
    """Cells, corridors, walls and doors (no clutter)."""
    widths, col_corr = _layout_sizes(
        rng, params.columns, params.room_size, params.corridor_width, params.corridor_prob, True
    )
    heights, row_corr = _layout_sizes(
        rng, params.rows, params.room_size, params.corridor_width, params.corridor_prob, True
    )
    xs = np.concatenate([[0.0], np.cumsum(widths)])
    ys = np.concatenate([[0.0], np.cumsum(heights)])
    nc, nr = len(widths), len(heights)

    def cid(i: int, j: int) -> int:
        return j * nc + i

    # Edges between neighbouring cells: open (corridor), door, or plain wall.
    edges = [("v", i, j) for i in range(1, nc) for j in range(nr)]  # wall at x = xs[i], row j
    edges += [("h", i, j) for i in range(nc) for j in range(1, nr)]  # wall at y = ys[j], col i
    parent = list(range(nc * nr))
    state: dict[tuple, str] = {}
    for e in edges:
        kind, i, j = e
        a, b = (cid(i - 1, j), cid(i, j)) if kind == "v" else (cid(i, j - 1), cid(i, j))
        if (kind == "v" and row_corr[j]) or (kind == "h" and col_corr[i]):
            state[e] = "open"
            parent[_find(parent, a)] = _find(parent, b)
    for k in rng.permutation(len(edges)):
        e = edges[int(k)]
        if e in state:
            continue
        kind, i, j = e
        a, b = (cid(i - 1, j), cid(i, j)) if kind == "v" else (cid(i, j - 1), cid(i, j))
        if _find(parent, a) != _find(parent, b):
            state[e] = "door"
            parent[_find(parent, a)] = _find(parent, b)
        else:
            state[e] = "door" if rng.random() < params.extra_door_prob else "wall"

    pool = [
        ProceduralTexture(
            kind=str(rng.choice(KINDS[:4], p=[0.4, 0.15, 0.15, 0.3])),  # not mottle
            seed=int(rng.integers(1 << 30)),
            scale=float(rng.uniform(1.0, 2.5)),
        )
        for _ in range(8)
    ]
    walls: list[Wall] = []
    door_zones: list[tuple[float, float]] = []

    def add_wall(a, b, door) -> None:
        segs, info = _segments_with_door(a, b, door, rng, params.door_width)
        for s0, s1 in segs:
            if math.dist(s0, s1) > 1e-6:
                walls.append(
                    Wall(start=s0, end=s1, height=params.wall_height, thickness=_WALL_T,
                         material=_material(rng, pool))
                )  # fmt: skip
        if info is not None:
            c, d, _ = info
            n = np.array([-d[1], d[0]])
            door_zones.extend([tuple(np.asarray(c) + n * 0.5), tuple(np.asarray(c) - n * 0.5)])

    for i in range(nc + 1):
        for j in range(nr):
            e = ("v", i, j)
            if state.get(e) != "open":
                add_wall((xs[i], ys[j]), (xs[i], ys[j + 1]), state.get(e) == "door")
    for j in range(nr + 1):
        for i in range(nc):
            e = ("h", i, j)
            if state.get(e) != "open":
                add_wall((xs[i], ys[j]), (xs[i + 1], ys[j]), state.get(e) == "door")

    floor_tex = ProceduralTexture(
        kind="noise",  # a checker floor aliases the rotation vote (4-fold symmetric matches)
        seed=int(rng.integers(1 << 30)),
        scale=float(rng.uniform(1.0, 2.0)),
    )
    floor = Floor(
        size=(float(xs[-1]), float(ys[-1])), material=Material((1.0, 1.0, 1.0), floor_tex)
    )
    light = Light(
        direction=(float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-0.5, 0.5)), 1.0),
        ambient=float(rng.uniform(0.5, 0.7)),
        diffuse=float(rng.uniform(0.3, 0.45)),
    )
    rooms = [
        (float(xs[i]), float(ys[j]), float(xs[i + 1]), float(ys[j + 1]))
        for j in range(nr) for i in range(nc) if not (row_corr[j] or col_corr[i])
    ]  # fmt: skip
    corridors = [
        (float(xs[i] + xs[i + 1]) / 2, float(ys[j] + ys[j + 1]) / 2)
        for j in range(nr) for i in range(nc) if row_corr[j] or col_corr[i]
    ]  # fmt: skip
    spec = WorldSpec(name=label, source=label, floor=floor, walls=tuple(walls), light=light)
    return _Layout(spec, rooms, corridors, door_zones, pool, (nc, nr))


def random_world_spec(seed: int, params: RandomWorldParams = RandomWorldParams()) -> WorldSpec:
    """A random indoor world whose free space (inflated by the robot radius) is connected.

    The walls and doors are regenerated (from the same generator, so still deterministic) if
    their free space is not one component with every door approach free -- the door margins
    make that rare (never in seeds 0-199) -- and each clutter item is kept only if it keeps it so.

    Args:
        seed: the seed; the same seed gives the same world.
        params: layout knobs.

    Returns:
        The spec, named ``random:SEED``, with a start pose and places ``room1``, ``room2``, ...
        (and ``corridor1``, ...) at free cells nearest the cell centres.

    Raises:
        InputError: a seed that is not an integer >= 0, or no connected layout in 20
            attempts.
    """
    if isinstance(seed, np.integer):
        seed = int(seed)
    check_value("random world seed", seed, COUNT)
    rng = np.random.default_rng(int(seed))
    label = f"random:{seed}"
    for _ in range(20):
        layout = _structure(rng, params, label)
        n_comp, doors_clear = _free_components(layout.spec, params, layout.door_zones)
        if n_comp == 1 and doors_clear:
            break
    else:
        raise InputError(f"{label}: no connected layout in 20 attempts with {params}")
    spec, rooms, door_zones, pool = layout.spec, layout.rooms, layout.door_zones, layout.pool
    nc, nr = layout.cells

    boxes: list[Box] = []
    cylinders: list[Cylinder] = []
    for room in rooms:
        for _ in range(int(rng.integers(params.clutter[0], params.clutter[1] + 1))):
            item = _clutter_item(rng, room, pool, params.wall_height)
            if isinstance(item, Box):
                trial = replace(spec, boxes=(*boxes, item), cylinders=tuple(cylinders))
            else:
                trial = replace(spec, boxes=tuple(boxes), cylinders=(*cylinders, item))
            n_comp, doors_clear = _free_components(trial, params, door_zones)
            if n_comp == 1 and doors_clear:
                (boxes if isinstance(item, Box) else cylinders).append(item)  # type: ignore[arg-type]
    spec = replace(spec, boxes=tuple(boxes), cylinders=tuple(cylinders))

    occ = gridlib.rasterize(spec, params.grid_resolution)
    inflated = gridlib.inflate(occ, params.robot_radius + params.grid_resolution / 2)
    free = ~inflated.occupied
    rows, cols = np.nonzero(free)
    free_xy = inflated.centers(rows, cols)

    def nearest_free(x: float, y: float) -> tuple[float, float]:
        k = int(np.argmin((free_xy[:, 0] - x) ** 2 + (free_xy[:, 1] - y) ** 2))
        return float(free_xy[k, 0]), float(free_xy[k, 1])

    places: dict[str, tuple[float, float]] = {}
    for k, (x0, y0, x1, y1) in enumerate(rooms, start=1):
        places[f"room{k}"] = nearest_free((x0 + x1) / 2, (y0 + y1) / 2)
    for k, (x, y) in enumerate(layout.corridors, start=1):
        places[f"corridor{k}"] = nearest_free(x, y)
    k0 = int(rng.integers(len(free_xy)))
    start = (float(free_xy[k0, 0]), float(free_xy[k0, 1]), float(rng.uniform(-math.pi, math.pi)))

    people: list[Person] = []
    for _ in range(20 * params.n_people):
        if len(people) == params.n_people:
            break
        a, b = rng.integers(len(free_xy), size=2)
        ca, cb = (int(rows[a]), int(cols[a])), (int(rows[b]), int(cols[b]))
        path = gridlib.bfs_path(free, ca, cb)
        if path is None or len(path) < 20:  # at least a metre of walk
            continue
        pts = gridlib.simplify(inflated, inflated.centers(path[:, 0], path[:, 1]))
        people.append(walker(pts, rng, 5.0, lambda: _material(rng, pool)))
    return replace(
        spec,
        start=start,
        places=places,
        people=tuple(people),
        description=f"random layout, {nc} x {nr} cells",
    )
