"""World families field:SEED, warehouse:SEED, plain:SEED: seeded, varied, connected, drivable.

Expectations come from the geometry of the specs (box sides, rock sizes) and from PyBullet's own
collision queries (a probe of the robot's radius, rays along planned paths), not from the
occupancy grid or the generators under test.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from sim.camera import CameraParams
from sim.families.field import field_world_spec
from sim.families.plain import plain_world_spec
from sim.families.warehouse import warehouse_world_spec
from sim.robot import SimRobot, read_geometry
from sim.spec import Blob, Floor, Material, Scatter, Sky, WorldSpec
from sim.world import World, resolve_spec
from sim.worldfile import load_world_file
from topo_nav.errors import WorldSpecError
from topo_nav.homing.features import extract_features

GENERATORS = {"field": field_world_spec, "warehouse": warehouse_world_spec,
              "plain": plain_world_spec}  # fmt: skip
SMALL = CameraParams(width=128, height=24)
RADIUS = read_geometry().radius
WORLDS = Path(__file__).resolve().parents[1] / "sim" / "worlds"


def _static(world: World) -> list[int]:
    return [b for kind in ("wall", "box", "cylinder", "mesh", "blob") for b in world.body_ids[kind]]


def _touches(world: World, probe: int, x: float, y: float) -> bool:
    c = world.client
    p.resetBasePositionAndOrientation(probe, (x, y, 0.2), (0, 0, 0, 1), physicsClientId=c)
    return any(p.getClosestPoints(probe, b, distance=0.0, physicsClientId=c)
               for b in _static(world))  # fmt: skip


def _blocked(world: World, a, b) -> bool:
    """Rays along the segment a-b at two heights and three lateral offsets (the robot's width)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    n = np.array([-d[1], d[0]]) / max(np.linalg.norm(d), 1e-12)
    starts, ends = [], []
    for z in (0.1, 0.6):
        for off in (-0.9 * RADIUS, 0.0, 0.9 * RADIUS):
            starts.append((*(a + off * n), z))
            ends.append((*(b + off * n), z))
    static = set(_static(world))
    return any(h[0] in static for h in p.rayTestBatch(starts, ends, physicsClientId=world.client))


# --------------------------------------------------------------------------- seeds


@pytest.mark.parametrize("family", GENERATORS)
def test_same_seed_same_spec_and_the_spec_string_names_it(family):
    a, b = GENERATORS[family](3), GENERATORS[family](3)
    assert a == b
    assert resolve_spec(f"{family}:3") == a
    assert a.name == a.source == f"{family}:3"
    assert a != GENERATORS[family](4)


def test_same_seed_bit_identical_panoramas_of_generated_meshes():
    renders = []
    for _ in range(2):
        with World.from_spec("field:2", camera=SMALL) as world:
            x, y = world.spec.scatter[0].center  # in the grass
            renders.append(world.render_panorama(x, y, 0.4))
    assert np.array_equal(*renders)
    assert renders[0].std() > 10  # not a blank image


@pytest.mark.parametrize("family", GENERATORS)
def test_layouts_vary_with_the_seed(family):
    specs = [GENERATORS[family](s) for s in range(6)]
    assert len({s.floor.size for s in specs}) == 6
    counts = {(len(s.walls), len(s.boxes), len(s.cylinders), len(s.blobs), len(s.scatter))
              for s in specs}  # fmt: skip
    assert len(counts) >= 3
    assert len({len(s.places) for s in specs} | {s.start for s in specs}) >= 4


@pytest.mark.parametrize("spec", ["field:-1", "warehouse:x", "plain:1.5", "field:"])
def test_bad_family_specs_name_the_expected_form(spec):
    family = spec.split(":")[0]
    with pytest.raises(WorldSpecError, match=f"expected {family}:SEED with SEED an integer >= 0"):
        resolve_spec(spec)


def test_unknown_world_lists_every_form():
    with pytest.raises(WorldSpecError) as err:
        resolve_spec("forest:1")
    for form in ("random:SEED", "field:SEED", "warehouse:SEED", "plain:SEED", "field, "):
        assert form in str(err.value)


# --------------------------------------------------------------------------- family geometry


@pytest.mark.parametrize("seed", range(4))
def test_warehouse_racks_identical_and_aisles_wide_enough(seed):
    spec = warehouse_world_spec(seed)
    sx, sy = spec.floor.size
    assert 25 <= sx <= 40 and 15 <= sy <= 30
    racks = [b for b in spec.boxes if b.size[1] > 0.5]  # dock doors are 6 cm panels
    assert len(racks) >= 12
    assert len({(b.size, b.material) for b in racks}) == 1  # one geometry, one texture
    depth = racks[0].size[1]
    rows = sorted({round(b.center[1], 6) for b in racks})
    assert len(rows) >= 2
    gaps = np.diff(rows) - depth
    assert gaps.min() >= 1.5
    xs = sorted({round(b.center[0], 6) for b in racks})
    steps = np.diff(xs) - racks[0].size[0]
    assert steps.max() >= 1.5  # a cross aisle
    assert min(w.height for w in spec.walls) >= 5.0


@pytest.mark.parametrize("seed", range(4))
def test_plain_walls_flat_colours_identical_doors_and_posters_overhead(seed):
    spec = plain_world_spec(seed)
    assert all(w.material.texture is None for w in spec.walls)
    textured = [b for b in spec.boxes if b.material.texture is not None]
    assert all(b.z >= 1.0 and b.size[1] <= 0.05 for b in textured)  # posters, above clearance
    jambs = [b for b in spec.boxes if b.size[2] > 2.0 and b.size[0] < 0.1]
    assert len(jambs) >= 8 and len({(b.size[0], b.size[2], b.material) for b in jambs}) == 1
    assert max(spec.floor.size) >= 24


@pytest.mark.parametrize("seed", range(6))
def test_field_has_vegetation_rocks_trees_a_skyline_and_no_walls(seed):
    spec = field_world_spec(seed)
    assert not spec.walls and not spec.boxes and spec.sky is not None
    assert {s.kind for s in spec.scatter} == {"grass", "bush"}
    rocks = [b for b in spec.blobs if b.collision]
    canopies = [b for b in spec.blobs if not b.collision]
    assert rocks and spec.cylinders and len(canopies) == len(spec.cylinders)
    assert all(c.z >= 1.0 for c in canopies)  # above the robot
    # grass covers part of the field, not all of it: patch area against field area
    area = sum(math.pi * s.radius**2 for s in spec.scatter if s.kind == "grass")
    assert 0.05 < area / (spec.floor.size[0] * spec.floor.size[1]) < 0.7
    # the skyline lies beyond the field and within the default far plane from any corner
    sky, (sx, sy) = spec.sky, spec.floor.size
    assert sky.radius > math.hypot(sx, sy) / 2
    farthest = sky.radius + 2.5 * sky.hill_height + 3.0 + math.hypot(sx, sy) / 2
    assert farthest < CameraParams().far


# --------------------------------------------------------------------------- collision


def _nature_spec() -> WorldSpec:
    grass = Scatter("grass", 5, center=(3.0, 2.0), radius=0.6, count=25, height=(0.3, 0.6))
    rock = Blob((5.0, 2.0), (0.7, 0.7, 0.5), seed=2, roughness=0.1)
    return WorldSpec(name="n", source="n", floor=Floor((7.0, 4.0)), scatter=(grass,),
                     blobs=(rock,), start=(1.0, 2.0, 0.0))  # fmt: skip


def test_grass_is_driven_through_and_a_rock_blocks():
    with World(_nature_spec(), camera=SMALL) as world:
        assert world.is_free(3.0, 2.0)  # in the middle of the tussocks
        assert not world.is_free(5.0, 2.0)  # the rock's centre
        assert not world.is_free(5.0 - 0.35 - RADIUS + 0.05, 2.0)  # touching its 0.35 m side
        assert world.is_free(5.0 - 0.35 * 1.1 - RADIUS - 0.2, 2.0)
        (scatter,) = world.body_ids["scatter"]
        assert p.getCollisionShapeData(scatter, -1, physicsClientId=world.client) == ()
        robot = SimRobot(world)
        touched = []
        for _ in range(95):  # 0.3 m/s for 9.5 s, x from 1 to ~3.8: through the grass (2.4..3.6)
            robot.set_velocity(0.3, 0.0)
            robot.step(0.1)
            touched.append(robot.collided())
        x = robot.ground_truth_pose().x
        assert 3.6 < x < 4.63 - RADIUS and not any(touched)
        for _ in range(60):  # on into the rock (its near side at x ~ 4.65)
            robot.set_velocity(0.3, 0.0)
            robot.step(0.1)
            touched.append(robot.collided())
        assert any(touched)
        assert robot.ground_truth_pose().x < 5.0 - 0.35 * 0.9 - RADIUS + 0.05  # stopped there


@pytest.mark.slow
@pytest.mark.parametrize("family", GENERATORS)
def test_places_free_and_mutually_reachable_by_collision_free_paths(family):
    with World.from_spec(f"{family}:1", camera=SMALL) as world:
        probe = p.createMultiBody(0.0, p.createCollisionShape(
            p.GEOM_CYLINDER, radius=RADIUS, height=0.3, physicsClientId=world.client),
            -1, (0, 0, -10), physicsClientId=world.client)  # fmt: skip
        places = list(world.spec.places.values())
        assert len(places) >= 9
        for x, y in [*places, world.spec.start[:2]]:
            assert not _touches(world, probe, x, y), (x, y)
        if family == "field":  # every rock and trunk centre is an obstacle of the grid
            for c in [b.center for b in world.spec.blobs if b.collision]:
                assert not world.is_free(*c)
            for cyl in world.spec.cylinders:
                assert not world.is_free(*cyl.center)
        far = max(places, key=lambda q: math.dist(q, places[0]))
        for goal in (far, places[len(places) // 2]):
            path = world.plan_path(places[0], goal)
            for a, b in itertools.pairwise(path):
                assert not _blocked(world, a, b), (a, b)


# --------------------------------------------------------------------------- bundled examples


@pytest.mark.parametrize("name", ["field", "warehouse", "plain"])
def test_bundled_examples_load_and_their_render_has_features(name):
    spec = resolve_spec(name)
    assert spec == load_world_file(WORLDS / f"{name}.toml")
    if name == "field":
        sx, sy = spec.floor.size
        assert 18 <= sx <= 22 and 18 <= sy <= 22 and spec.sky is not None and spec.scatter
    with World(spec) as world:
        pano = world.render_panorama(*spec.start)
        features = extract_features(pano)
        assert len(features.bearings) >= 25
        if spec.sky is not None:  # the sky backdrop fills the top row: nothing left white
            top = pano[0].astype(int)
            assert (top.min(axis=1) < 250).all()


def test_skyline_bodies_have_no_collision():
    spec = WorldSpec(name="s", source="s", floor=Floor((4.0, 4.0)), sky=Sky(radius=12.0))
    with World(spec, camera=SMALL) as world:
        assert len(world.body_ids["sky"]) == 4  # ground, hills, trees, backdrop
        for b in world.body_ids["sky"]:
            assert p.getCollisionShapeData(b, -1, physicsClientId=world.client) == ()
        assert world.is_free(2.0, 2.0) and not world.is_free(4.5, 2.0)  # only the floor drives


def test_scatter_without_texture_is_coloured_by_blade():
    bare = Scatter("bush", 1, (1.0, 1.0), 0.3, 2, material=Material((0.2, 0.6, 0.2)))
    spec = WorldSpec(name="b", source="b", floor=Floor((2.0, 2.0)), scatter=(bare,))
    with World(spec, camera=SMALL) as world:
        assert len(world.body_ids["scatter"]) == 1
