"""Random worlds: connected free space, free positions and routes checked against PyBullet.

The checks use PyBullet's own collision queries (a probe cylinder of the robot's radius, rays
along the route segments) and networkx connectivity, not the occupancy grid under test.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pybullet as p
import pytest

from sim.camera import CameraParams
from sim.generate import RandomWorldParams, random_world_spec
from sim.robot import read_geometry
from sim.world import World, resolve_spec
from topo_nav.errors import InputError, WorldSpecError

SEEDS = [0, 1, 2, 3, 4]
SMALL = CameraParams(width=128, height=24)
RADIUS = read_geometry().radius  # the robot's footprint [m]; the grid inflates by 0.25 + 0.025


def _static_bodies(world: World) -> list[int]:
    return [
        b for kind, ids in world.body_ids.items() if kind not in ("floor", "person") for b in ids
    ]


def _probe(world: World) -> int:
    shape = p.createCollisionShape(
        p.GEOM_CYLINDER, radius=RADIUS, height=0.3, physicsClientId=world.client
    )
    return p.createMultiBody(0.0, shape, -1, (0, 0, -10), physicsClientId=world.client)


def _touches(world: World, probe: int, x: float, y: float) -> bool:
    c = world.client
    p.resetBasePositionAndOrientation(probe, (x, y, 0.2), (0, 0, 0, 1), physicsClientId=c)
    return any(
        p.getClosestPoints(probe, b, distance=0.0, physicsClientId=c) for b in _static_bodies(world)
    )


def _segment_blocked(world: World, a, b) -> bool:
    """Rays along the segment at two heights and three lateral offsets (the robot's width)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12)
    starts, ends = [], []
    for z in (0.1, 0.6):
        for off in (-0.9 * RADIUS, 0.0, 0.9 * RADIUS):
            starts.append((*(a + off * n), z))
            ends.append((*(b + off * n), z))
    hits = p.rayTestBatch(starts, ends, physicsClientId=world.client)
    static = set(_static_bodies(world))  # people are not obstacles of the route planner
    return any(h[0] in static for h in hits)


@pytest.fixture(scope="module", params=SEEDS)
def world(request):
    with World.from_spec(f"random:{request.param}", camera=SMALL) as w:
        yield w


def test_free_space_is_one_connected_component(world):
    free = ~world.grid.occupied
    graph = nx.grid_2d_graph(*free.shape)
    graph.remove_nodes_from([tuple(c) for c in np.argwhere(~free)])
    assert graph.number_of_nodes() > 100
    assert nx.number_connected_components(graph) == 1


def test_free_cells_are_collision_free_for_the_robot(world):
    rng = np.random.default_rng(0)
    probe = _probe(world)
    try:
        pts = world.free_positions(150, rng)
        assert all(world.is_free(x, y) for x, y in pts)
        assert not any(_touches(world, probe, x, y) for x, y in pts)
        # and cells the grid calls occupied (inside the floor) often do touch something
        occ = np.argwhere(world.occupancy.occupied[1:-1, 1:-1]) + 1
        pick = occ[rng.integers(len(occ), size=40)]
        centres = world.grid.centers(pick[:, 0], pick[:, 1])
        assert all(_touches(world, probe, x, y) for x, y in centres)
    finally:
        p.removeBody(probe, physicsClientId=world.client)


def test_random_route_waypoints_free_and_segments_clear(world):
    rng = np.random.default_rng(42)
    route = world.random_route(4, rng)
    assert len(route) >= 4
    for x, y in route:
        assert world.is_free(x, y)
    for a, b in itertools.pairwise(route):
        assert not _segment_blocked(world, a, b), (a, b)
    # same generator state, same route
    assert world.random_route(4, np.random.default_rng(42)) == route


def test_places_and_start_are_reachable(world):
    assert world.is_reachable(*world.spec.start[:2])
    assert any(name.startswith("room") for name in world.spec.places)
    for x, y in world.spec.places.values():
        assert world.is_reachable(x, y)


def test_layouts_vary_with_the_seed():
    specs = [random_world_spec(s) for s in range(10)]
    sizes = {spec.floor.size for spec in specs}
    assert len(sizes) == 10
    assert any(any(k.startswith("corridor") for k in s.places) for s in specs)
    assert any(not any(k.startswith("corridor") for k in s.places) for s in specs)
    assert len({len(s.walls) for s in specs}) >= 3
    assert all(s.boxes or s.cylinders for s in specs)


def test_random_people_walk_free_paths():
    spec = random_world_spec(3, RandomWorldParams(n_people=2))
    assert len(spec.people) == 2
    with World(spec, camera=SMALL) as world:
        for person in spec.people:
            for x, y in person.waypoints:
                assert world.is_free(x, y)
            for a, b in zip(person.waypoints[:-1], person.waypoints[1:], strict=True):
                assert not _segment_blocked(world, a, b)
        world.set_time(3.0)
        pano = world.render_panorama(*spec.start)
        assert pano.shape == (24, 128, 3)


def test_plan_path_rejects_blocked_ends(world):
    occ = np.argwhere(world.grid.occupied)
    x, y = world.grid.centers(occ[:1, 0], occ[:1, 1])[0]
    free = world.free_positions(1, 0)[0]
    with pytest.raises(ValueError, match="free"):
        world.plan_path((x, y), free)
    assert math.isfinite(world.plan_path(free, free)[0][0])


@pytest.mark.parametrize("seed", [-1, -3, 1.5, True, "3"])
def test_a_seed_that_is_not_an_integer_ge_0_is_an_input_error(seed):
    with pytest.raises(InputError, match=r"random world seed to be an integer >= 0"):
        random_world_spec(seed)


def test_negative_random_spec_seed_names_the_spec():
    with pytest.raises(WorldSpecError, match=r"'random:-3': expected random:SEED with SEED an "
                       r"integer >= 0, got '-3'"):
        resolve_spec("random:-3")


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [("columns", (3, 2), "min <= max"), ("columns", (0, 2), "an integer in [1, 20]"),
     ("room_size", (math.nan, 4.0), "got nan"), ("room_size", (3.0, 1e6), "(0, 20]"),
     ("door_width", (-1.0, 1.0), "(0, 20]"), ("clutter", (1,), "(min, max) pair"),
     ("corridor_prob", 1.5, "[0, 1]"), ("n_people", -1, "[0, 100]"),
     ("grid_resolution", 0.0, "(0, 20]"), ("robot_radius", math.inf, "(0, 20]")],
)  # fmt: skip
def test_random_world_params_reject_out_of_range_fields(field, value, words):
    with pytest.raises(InputError, match=f"RandomWorldParams.{field}") as err:
        RandomWorldParams(**{field: value})
    assert words in str(err.value)


@pytest.mark.parametrize("n", [0, 1, 1001, 2.0])
def test_random_route_waypoint_count_is_checked(world, n):
    with pytest.raises(InputError, match=r"number of random waypoints to be an integer in "
                       r"\[2, 1000\]"):
        world.random_route(n, 0)


@pytest.mark.parametrize("bad", [(math.nan, 1.0), (1.0, math.inf)])
def test_plan_path_rejects_non_finite_ends(world, bad):
    free = world.free_positions(1, 0)[0]
    with pytest.raises(InputError, match="finite"):
        world.plan_path(bad, free)
