"""Large halls and warehouses: ``warehouse:SEED`` -> a :class:`~sim.spec.WorldSpec`.

A hall (25-40 m by 15-30 m, walls 6-9 m high, far away) with long rows of identical shelving
(one box per rack section, all of one size and one texture: places look alike) along x,
aisles of one width (at least 1.6 m: the robot's 0.25 m inflation and the planner's 0.2 m
margin on both sides leave more than half a metre to drive in) between them, cross aisles
every few sections, and clear main aisles along the walls. Dock doors on the walls are the
features far away that tell one end of the hall from the other. Free space is connected by
construction (checked). The same seed gives the same spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim.families.common import FreeSpace, check_pairs, check_seed
from sim.spec import Box, Floor, Light, Material, ProceduralTexture, Wall, WorldSpec
from topo_nav.checks import Range
from topo_nav.errors import InputError


@dataclass(frozen=True)
class WarehouseParams:
    """Knobs of the warehouse generator (lengths [m], each a (min, max) range drawn from).

    Attributes:
        hall_x, hall_y: the hall's sides.
        aisle: width of the aisles between rack rows (>= 1.5).
        rack_depth: depth of a rack row.
        rack_height: height of the racks.
        section: length of one rack section.
        block: rack sections between two cross aisles.
        cross_aisle: width of a cross aisle.
        main_aisle: width of the clear aisles along the walls.
        wall_height: height of the hall's walls.
    """

    hall_x: tuple[float, float] = (25.0, 40.0)
    hall_y: tuple[float, float] = (15.0, 30.0)
    aisle: tuple[float, float] = (1.6, 2.6)
    rack_depth: tuple[float, float] = (0.9, 1.2)
    rack_height: tuple[float, float] = (2.4, 4.0)
    section: tuple[float, float] = (2.4, 3.0)
    block: tuple[int, int] = (3, 6)
    cross_aisle: tuple[float, float] = (2.0, 3.0)
    main_aisle: tuple[float, float] = (2.5, 4.0)
    wall_height: tuple[float, float] = (6.0, 9.0)

    def __post_init__(self) -> None:
        length = Range(0.1, 100.0)
        check_pairs(self, hall_x=Range(10.0, 150.0), hall_y=Range(10.0, 150.0),
                    aisle=Range(1.5, 10.0), rack_depth=length, rack_height=length,
                    section=length, block=Range(1, 50, integer=True), cross_aisle=Range(1.5, 10.0),
                    main_aisle=Range(1.5, 20.0), wall_height=length)  # fmt: skip


def warehouse_world_spec(seed: int, params: WarehouseParams = WarehouseParams()) -> WorldSpec:
    """A hall of identical rack rows whose free space (inflated by the robot radius) is connected.

    Args:
        seed: the seed (an integer >= 0); the same seed gives the same spec.
        params: layout knobs.

    Returns:
        The spec, named ``warehouse:SEED``, with places ``dock`` (the middle of the south main
        aisle, also the start, facing north), ``aisle{i}_w`` and ``aisle{i}_e`` (both ends of
        every aisle, 1 = the south main aisle) and ``cross{j}`` (cross aisles at mid-hall).

    Raises:
        InputError: a seed that is not an integer >= 0, or a hall too small for one rack row.
    """
    seed = check_seed("warehouse", seed)
    rng = np.random.default_rng(seed)
    label = f"warehouse:{seed}"
    uni = lambda lo_hi: float(rng.uniform(*lo_hi))  # noqa: E731
    sx, sy = uni(params.hall_x), uni(params.hall_y)
    aisle, depth, height = uni(params.aisle), uni(params.rack_depth), uni(params.rack_height)
    section, cross = uni(params.section), uni(params.cross_aisle)
    block = int(rng.integers(params.block[0], params.block[1] + 1))
    main = uni(params.main_aisle)
    wall_h = uni(params.wall_height)

    rows = math.floor((sy - 2 * main + aisle) / (depth + aisle))
    if rows < 1:
        raise InputError(f"{label}: a hall {sy:.1f} m deep has no room for a rack row")
    main_y = (sy - rows * depth - (rows - 1) * aisle) / 2  # main aisles take the rest
    # sections along x: blocks of `block` sections separated by cross aisles
    width = sx - 2 * main
    per_block = block * section
    blocks = math.floor((width + cross) / (per_block + cross))
    if blocks < 2:  # shorter blocks, so that there is a cross aisle
        block = max(1, math.floor((width - cross) / 2 / section))
        per_block, blocks = block * section, 2
    main_x = (sx - blocks * per_block - (blocks - 1) * cross) / 2
    if main_x < 1.5:
        raise InputError(f"{label}: a hall {sx:.1f} m long has no room for a rack block")

    rack = Material((1.0, 1.0, 1.0), ProceduralTexture(
        "stripes", int(rng.integers(1 << 30)), section, 128,
        ((0.85, 0.45, 0.12), (0.15, 0.25, 0.55))))  # one texture for every section  # fmt: skip
    boxes: list[Box] = []
    row_y = [main_y + k * (depth + aisle) + depth / 2 for k in range(rows)]
    block_x = [main_x + b * (per_block + cross) for b in range(blocks)]
    for y in row_y:
        for x0 in block_x:
            for s in range(block):
                boxes.append(Box((x0 + (s + 0.5) * section, y), (section, depth, height),
                                 material=rack))  # fmt: skip

    walls = []
    corners = [(0.0, 0.0), (sx, 0.0), (sx, sy), (0.0, sy)]
    for k in range(4):
        tex = ProceduralTexture("noise", int(rng.integers(1 << 30)), uni((3.0, 5.0)), 256,
                                ((0.7, 0.7, 0.68), (0.45, 0.46, 0.48)))
        walls.append(Wall(corners[k], corners[(k + 1) % 4], wall_h, 0.2,
                          Material((1.0, 1.0, 1.0), tex)))
    # dock doors: dark panels flush on the south and north walls, a few per wall
    door_mat = Material((0.3, 0.33, 0.38), ProceduralTexture(
        "stripes", int(rng.integers(1 << 30)), 1.0, 64, ((0.35, 0.38, 0.42), (0.25, 0.27, 0.3))))
    for y, sign in ((0.1, 1.0), (sy - 0.1, -1.0)):
        for _ in range(int(rng.integers(1, 4))):
            w = uni((3.0, 4.5))
            x = uni((w / 2 + 1.0, sx - w / 2 - 1.0))
            boxes.append(Box((x, y + sign * 0.03), (w, 0.06, uni((3.5, 4.5))), material=door_mat))
    floor_tex = ProceduralTexture("mottle", int(rng.integers(1 << 30)), uni((1.5, 2.5)), 256,
                                  ((0.6, 0.6, 0.58), (0.42, 0.42, 0.4)))
    light = Light(direction=(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), 1.0),
                  ambient=uni((0.55, 0.65)), diffuse=uni((0.3, 0.4)))  # fmt: skip
    spec = WorldSpec(name=label, source=label,
                     floor=Floor((sx, sy), material=Material((1.0, 1.0, 1.0), floor_tex)),
                     walls=tuple(walls), boxes=tuple(boxes), light=light)  # fmt: skip

    free = FreeSpace.of(spec)
    aisle_y = [main_y / 2] + [y + depth / 2 + aisle / 2 for y in row_y[:-1]] + [sy - main_y / 2]
    places = {"dock": free.nearest(sx / 2, main_y / 2)}
    for i, y in enumerate(aisle_y, start=1):
        places[f"aisle{i}_w"] = free.nearest(main_x / 2, y)
        places[f"aisle{i}_e"] = free.nearest(sx - main_x / 2, y)
    mid = aisle_y[len(aisle_y) // 2]
    for j, x0 in enumerate(block_x[1:], start=1):
        places[f"cross{j}"] = free.nearest(x0 - cross / 2, mid)
    if not free.connected(places.values()):
        raise InputError(f"{label}: the free space is not connected (a bug of the generator)")
    return replace(
        spec, places=places, start=(*places["dock"], math.pi / 2),
        description=(f"warehouse hall {sx:.0f} m x {sy:.0f} m: {rows} rack rows of {blocks} x "
                     f"{block} sections, aisles {aisle:.1f} m, cross aisles {cross:.1f} m"),
    )  # fmt: skip
