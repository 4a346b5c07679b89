"""Occupancy-grid functions on hand-made worlds with answers worked out by hand."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sim import grid as gridlib
from sim.worldfile import Box, Cylinder, Floor, Wall, WorldSpec
from topo_nav.errors import InputError, WorldSpecError

RES = 0.1


def _spec(**kw) -> WorldSpec:
    return WorldSpec(name="g", source="g", floor=Floor(size=(4.0, 3.0)), **kw)


def test_box_footprint_area_and_place():
    grid = gridlib.rasterize(_spec(boxes=(Box(center=(1.0, 1.5), size=(0.6, 0.4, 1.0)),)), RES)
    assert grid.shape == (30, 40)
    inner = grid.occupied[1:-1, 1:-1]  # the border ring is always occupied
    # conservative: every cell whose centre is inside, plus at most the ring of cells the edges
    # pass through (the box spans 6 x 4 cell centres, 7 x 5 cells touch its edges)
    assert 6 * 4 <= inner.sum() <= 7 * 5
    xy = grid.centers(*np.nonzero(grid.occupied[1:-1, 1:-1])) + RES  # undo the [1:-1] offset
    assert (np.abs(xy[:, 0] - 1.0) <= 0.3 + RES).all() and (
        np.abs(xy[:, 1] - 1.5) <= 0.2 + RES
    ).all()
    assert grid.free_at([[2.0, 1.5]])[0] and not grid.free_at([[1.0, 1.5]])[0]
    assert not grid.free_at([[-0.5, 1.0]])[0]  # off the floor


def test_yawed_box_and_cylinder_and_wall():
    yawed = Box(center=(2.0, 1.5), size=(1.0, 0.2, 1.0), yaw=math.pi / 2)  # now along y
    grid = gridlib.rasterize(
        _spec(boxes=(yawed,), cylinders=(Cylinder(center=(3.2, 1.5), radius=0.3, height=1.0),)), RES
    )
    assert not grid.free_at([[2.0, 1.9]])[0] and grid.free_at([[2.3, 1.5]])[0]
    inner = grid.occupied[1:-1, 1:-1].sum()
    exact = 1.0 * 0.2 / RES**2 + math.pi * 0.3**2 / RES**2  # 20 + 28 cells
    touched = 11 * 3 + math.pi * (0.3 + RES) ** 2 / RES**2  # with a one-cell ring
    assert exact <= inner <= touched
    wall = gridlib.rasterize(
        _spec(walls=(Wall(start=(0.5, 1.0), end=(3.5, 1.0), thickness=0.2),)), RES
    )
    # a wall is extended by half its thickness at both ends
    assert not wall.free_at([[0.45, 1.0]])[0] and wall.free_at([[0.3, 1.0]])[0]


def test_high_boxes_do_not_block():
    grid = gridlib.rasterize(_spec(boxes=(Box(center=(2.0, 1.5), size=(1, 1, 0.3), z=1.2),)), RES)
    assert grid.occupied[1:-1, 1:-1].sum() == 0


def test_inflate_a_point_by_a_disc():
    occ = np.zeros((41, 41), dtype=bool)
    occ[20, 20] = True
    grown = gridlib.inflate(gridlib.OccupancyGrid(occ, (0.0, 0.0), RES), 0.5)
    # the grid border counts as occupied and grows 5 cells inwards: look inside that
    rows, cols = np.nonzero(grown.occupied[6:35, 6:35])
    d = np.hypot(rows + 6 - 20, cols + 6 - 20) * RES
    assert d.max() <= 0.5 + 1e-9
    assert len(d) == sum(1 for i in range(-5, 6) for j in range(-5, 6) if i * i + j * j <= 25)


def test_bfs_path_is_a_shortest_four_connected_path():
    free = np.ones((10, 12), dtype=bool)
    path = gridlib.bfs_path(free, (1, 1), (7, 9))
    assert path is not None and len(path) == 6 + 8 + 1  # Manhattan distance + 1 cells
    assert (np.abs(np.diff(path, axis=0)).sum(axis=1) == 1).all()
    free[:, 5] = False  # a full wall: no path
    assert gridlib.bfs_path(free, (1, 1), (7, 9)) is None
    assert gridlib.components(free)[0] == 2
    free[4, 5] = True  # a one-cell door
    path = gridlib.bfs_path(free, (1, 1), (7, 9))
    assert path is not None and [4, 5] in path.tolist()


def test_simplify_keeps_only_the_corners():
    occ = np.zeros((30, 30), dtype=bool)
    occ[0:20, 14:16] = True  # a wall from the bottom up to row 20
    g = gridlib.OccupancyGrid(occ, (0.0, 0.0), RES)
    free = ~occ
    cells = gridlib.bfs_path(free, (2, 2), (2, 27))
    pts = g.centers(cells[:, 0], cells[:, 1])
    simple = gridlib.simplify(g, pts)
    assert len(simple) < 6
    assert np.allclose(simple[0], pts[0]) and np.allclose(simple[-1], pts[-1])
    for a, b in itertools.pairwise(simple):
        assert gridlib.segment_is_free(g, a, b)
    assert not gridlib.segment_is_free(g, pts[0], pts[-1])  # straight across the wall


def test_a_grid_of_gigabytes_fails_fast_before_allocating():
    """A 1 km x 1 km floor at 1 cm would be 10^10 cells (10 GB a layer): refused, naming the
    world and the floor size, with no array allocated (tracemalloc peak well under 1 MB)."""
    import tracemalloc

    spec = WorldSpec(name="huge", source="huge.toml", floor=Floor(size=(1000.0, 1000.0)))
    tracemalloc.start()
    try:
        with pytest.raises(WorldSpecError) as err:
            gridlib.rasterize(spec, 0.01)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000, peak
    msg = str(err.value)
    assert msg.startswith("huge.toml: [floor] field 'size'") and "1e+10" in msg
    assert f"{gridlib.MAX_CELLS:,}" in msg


def test_the_largest_allowed_grid_shape_is_accepted_without_allocating():
    spec = WorldSpec(name="big", source="big", floor=Floor(size=(200.0, 200.0)))
    assert gridlib.grid_shape(spec, 0.05) == (4000, 4000)  # exactly MAX_CELLS
    with pytest.raises(WorldSpecError):
        gridlib.grid_shape(spec, 0.0499)


@pytest.mark.parametrize("res", [0.0, -0.1, math.nan, math.inf])
def test_a_bad_resolution_is_an_input_error(res):
    with pytest.raises(InputError, match=r"grid resolution \[m\] to be a number > 0"):
        gridlib.rasterize(_spec(), res)
