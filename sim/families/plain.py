"""Poorly textured rooms off a long repetitive corridor: ``plain:SEED`` -> a
:class:`~sim.spec.WorldSpec`.

One generator makes both: a long straight corridor (24-40 m) lined on both sides by rooms of one
width, so the doors repeat at a fixed pitch. Every door has the same frame (two jambs and a
lintel, one colour); some doors are open (a doorway into a room), the others closed (a door
leaf on the wall). Walls are flat colours with no texture (one colour for the corridor, one per
room), the floor a faint low-contrast texture; a few posters (small textured panels above the
robot's clearance) are the only rich texture, most rooms have none or one. Every open room is a
dead end off the corridor, so the free space is connected by construction (checked); the rooms
behind closed doors are marked occupied (a 2 cm slab on their floor, hidden by their walls).
The same seed gives the same spec.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sim.families.common import FreeSpace, check_pairs, check_seed
from sim.spec import Box, Floor, Light, Material, ProceduralTexture, Wall, WorldSpec
from topo_nav.checks import Range
from topo_nav.errors import InputError

_T = 0.1  # wall thickness [m]
_DOOR_H = 2.05  # [m]
_JAMB = (0.08, 0.16)  # jamb width along the wall, depth across it [m]


@dataclass(frozen=True)
class PlainParams:
    """Knobs of the plain generator (lengths [m], each a (min, max) range drawn from).

    Attributes:
        corridor_length: length of the corridor.
        corridor_width: its width.
        room_width: width of every room along the corridor (the door pitch).
        room_depth: depth of the rooms.
        door_width: width of every doorway (between the jambs).
        wall_height: height of all walls.
        open_doors: fraction of the doors that are open.
        posters: posters per room.
    """

    corridor_length: tuple[float, float] = (24.0, 40.0)
    corridor_width: tuple[float, float] = (1.8, 2.4)
    room_width: tuple[float, float] = (3.5, 5.0)
    room_depth: tuple[float, float] = (3.5, 5.0)
    door_width: tuple[float, float] = (0.95, 1.15)
    wall_height: tuple[float, float] = (2.5, 2.8)
    open_doors: tuple[float, float] = (0.3, 0.6)
    posters: tuple[int, int] = (0, 2)

    def __post_init__(self) -> None:
        length = Range(1.0, 100.0)
        check_pairs(self, corridor_length=Range(6.0, 150.0), corridor_width=Range(1.2, 10.0),
                    room_width=Range(2.0, 20.0), room_depth=Range(2.0, 20.0),
                    door_width=Range(0.8, 2.0), wall_height=length,
                    open_doors=Range(0.0, 1.0), posters=Range(0, 10, integer=True))  # fmt: skip


def _pastel(rng: np.random.Generator) -> tuple[float, float, float]:
    base = rng.uniform(0.72, 0.92)
    return tuple(float(np.clip(base + v, 0.0, 1.0)) for v in rng.uniform(-0.08, 0.08, 3))  # type: ignore[return-value]


def plain_world_spec(seed: int, params: PlainParams = PlainParams()) -> WorldSpec:
    """A corridor of identical doors with plain rooms off it; free space connected.

    Args:
        seed: the seed (an integer >= 0); the same seed gives the same spec.
        params: layout knobs.

    Returns:
        The spec, named ``plain:SEED``, with places ``corridor_w``, ``corridor_mid``,
        ``corridor_e`` (the start is ``corridor_w``, facing east), ``door{k}`` (in the corridor
        in front of the k-th open door, west to east, south side first) and ``room{k}`` (the
        middle of the room behind it).

    Raises:
        InputError: a seed that is not an integer >= 0.
    """
    seed = check_seed("plain", seed)
    rng = np.random.default_rng(seed)
    label = f"plain:{seed}"
    uni = lambda lo_hi: float(rng.uniform(*lo_hi))  # noqa: E731
    room_w = uni(params.room_width)
    n_rooms = max(2, round(uni(params.corridor_length) / room_w))
    length = n_rooms * room_w
    cw, depth, h = uni(params.corridor_width), uni(params.room_depth), uni(params.wall_height)
    door_w = uni(params.door_width)
    door_at = uni((0.3, 0.7)) * (room_w - door_w - 0.6) + 0.3 + door_w / 2  # in each module
    y0, y1 = depth, depth + cw  # the corridor's walls
    sy = 2 * depth + cw

    corridor_mat = Material(_pastel(rng))
    frame_mat = Material(tuple(float(v) for v in rng.uniform(0.25, 0.45, 3)))  # type: ignore[arg-type]
    leaf_mat = Material(tuple(float(v) for v in rng.uniform(0.45, 0.7, 3)))  # type: ignore[arg-type]
    walls: list[Wall] = []
    boxes: list[Box] = []
    wall = lambda a, b, m: walls.append(Wall(a, b, h, _T, m))  # noqa: E731

    open_frac = uni(params.open_doors)
    doors = []  # (x, side) of the open doors; side -1 south, +1 north
    for side, yw in ((-1, y0), (1, y1)):
        is_open = rng.random(n_rooms) < open_frac
        if not is_open.any():
            is_open[int(rng.integers(n_rooms))] = True
        x_prev = 0.0
        for k in range(n_rooms):
            xc = k * room_w + door_at
            a, b = xc - door_w / 2 - _JAMB[0], xc + door_w / 2 + _JAMB[0]
            if is_open[k]:
                wall((x_prev, yw), (a, yw), corridor_mat)
                x_prev = b
                doors.append((xc, side, k))
                for xj in (a + _JAMB[0] / 2, b - _JAMB[0] / 2):  # jambs, across the wall
                    boxes.append(Box((xj, yw), (_JAMB[0], _JAMB[1], _DOOR_H), material=frame_mat))
                boxes.append(Box((xc, yw), (b - a, _JAMB[1], 0.12), z=_DOOR_H,
                                 material=frame_mat))  # lintel, above the clearance
            else:  # a closed door: its leaf and frame on the corridor side of the wall
                yl = yw - side * (_T / 2 + 0.02)
                boxes.append(Box((xc, yl), (door_w, 0.04, _DOOR_H - 0.02), material=leaf_mat))
                for xj in (a + _JAMB[0] / 2, b - _JAMB[0] / 2):
                    boxes.append(Box((xj, yl), (_JAMB[0], 0.05, _DOOR_H), material=frame_mat))
                boxes.append(Box((xc, yl), (b - a, 0.05, 0.12), z=_DOOR_H, material=frame_mat))
        wall((x_prev, yw), (length, yw), corridor_mat)
    wall((0.0, y0), (0.0, y1), corridor_mat)
    wall((length, y0), (length, y1), corridor_mat)

    # rooms: outer walls and the walls between them, one flat colour each
    for side, (ya, yb) in ((-1, (0.0, y0)), (1, (y1, sy))):
        yo = ya if side < 0 else yb  # the outer wall
        is_open = [any(d[1] == side and d[2] == k for d in doors) for k in range(n_rooms)]
        for k in range(n_rooms):
            m = Material(_pastel(rng))
            # walls nobody sees are left out: those of closed rooms, but for the ones they
            # share with an open room
            if is_open[k]:
                wall((k * room_w, yo), ((k + 1) * room_w, yo), m)
            if k == 0 and is_open[k]:
                wall((0.0, ya), (0.0, yb), m)
            if is_open[k] or (k + 1 < n_rooms and is_open[k + 1]):
                wall(((k + 1) * room_w, ya), ((k + 1) * room_w, yb), m)
            if not is_open[k]:
                # a closed room: nobody drives in; a 2 cm slab marks it occupied in the grid
                boxes.append(Box(((k + 0.5) * room_w, (ya + yb) / 2),
                                 (room_w - _T, yb - ya - _T, 0.02), material=m))
                continue
            for _ in range(int(rng.integers(params.posters[0], params.posters[1] + 1))):
                pw, ph = uni((0.45, 0.9)), uni((0.55, 0.9))
                tex = ProceduralTexture(str(rng.choice(["noise", "stripes", "bricks"])),
                                        int(rng.integers(1 << 30)), max(pw, ph), 128)
                xp = uni((k * room_w + pw / 2 + 0.3, (k + 1) * room_w - pw / 2 - 0.3))
                yp = yo - side * (_T / 2 + 0.015)
                boxes.append(Box((xp, yp), (pw, 0.03, ph), z=uni((1.1, 1.5)),
                                 material=Material((1.0, 1.0, 1.0), tex)))
    for _ in range(int(rng.integers(0, 3))):  # a few posters in the corridor
        pw = uni((0.5, 0.9))
        side = int(rng.choice([-1, 1]))
        yw = y0 if side < 0 else y1
        x = uni((pw, length - pw))
        if any(abs(x - k * room_w - door_at) < door_w / 2 + pw / 2 + 0.2 for k in range(n_rooms)):
            continue  # not over a door
        tex = ProceduralTexture("noise", int(rng.integers(1 << 30)), pw, 128)
        boxes.append(Box((x, yw - side * (_T / 2 + 0.015)), (pw, 0.03, uni((0.6, 0.9))),
                         z=uni((1.1, 1.4)), material=Material((1.0, 1.0, 1.0), tex)))

    grey = rng.uniform(0.5, 0.62)
    floor_tex = ProceduralTexture("mottle", int(rng.integers(1 << 30)), 2.0, 128,
                                  ((grey, grey, grey * 0.96), (grey - 0.06,) * 3))
    light = Light(direction=(float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.4, 0.4)), 1.0),
                  ambient=uni((0.55, 0.65)), diffuse=uni((0.3, 0.4)))  # fmt: skip
    spec = WorldSpec(name=label, source=label,
                     floor=Floor((length, sy), material=Material((1.0, 1.0, 1.0), floor_tex)),
                     walls=tuple(walls), boxes=tuple(boxes), light=light)  # fmt: skip

    free = FreeSpace.of(spec)
    yc = (y0 + y1) / 2
    places = {"corridor_w": free.nearest(1.0, yc), "corridor_mid": free.nearest(length / 2, yc),
              "corridor_e": free.nearest(length - 1.0, yc)}  # fmt: skip
    doors.sort(key=lambda d: (d[1], d[0]))
    for i, (xc, side, k) in enumerate(doors, start=1):
        places[f"door{i}"] = free.nearest(xc, yc)
        room_y = depth / 2 if side < 0 else sy - depth / 2
        places[f"room{i}"] = free.nearest((k + 0.5) * room_w, room_y)
    if not free.connected(places.values()):
        raise InputError(f"{label}: the free space is not connected (a bug of the generator)")
    return replace(
        spec, places=places, start=(*places["corridor_w"], 0.0),
        description=(f"corridor {length:.0f} m x {cw:.1f} m, {2 * n_rooms} rooms of "
                     f"{room_w:.1f} m x {depth:.1f} m, {len(doors)} open doors; plain walls"),
    )  # fmt: skip
