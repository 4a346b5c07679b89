"""World lifetime, determinism, independence of two worlds, people, bundled worlds."""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from sim import grid as gridlib
from sim.camera import CameraParams
from sim.people import person_pose
from sim.world import World, bundled_worlds
from topo_nav.errors import InputError, WorldSpecError

SMALL = CameraParams(width=256, height=48)


def _bodies(world: World) -> list[tuple]:
    c = world.client
    out = []
    for kind, ids in sorted(world.body_ids.items()):
        for b in ids:
            pos, orn = p.getBasePositionAndOrientation(b, physicsClientId=c)
            out.append((kind, tuple(np.round(pos, 9)), tuple(np.round(orn, 9))))
    return out


def test_same_seed_same_world_and_bit_identical_panorama():
    with (
        World.from_spec("random:11", camera=SMALL) as a,
        World.from_spec("random:11", camera=SMALL) as b,
    ):
        assert a.spec == b.spec
        assert _bodies(a) == _bodies(b)
        x, y, th = a.spec.start
        pa, pb = a.render_panorama(x, y, th), b.render_panorama(x, y, th)
        assert pa.dtype == np.uint8 and np.array_equal(pa, pb)
        assert np.array_equal(a.grid.occupied, b.grid.occupied)


def test_different_seeds_differ():
    with (
        World.from_spec("random:11", camera=SMALL) as a,
        World.from_spec("random:12", camera=SMALL) as b,
    ):
        assert a.spec != b.spec
        assert _bodies(a) != _bodies(b)
        x, y, th = a.spec.start
        if b.is_free(x, y):
            assert not np.array_equal(a.render_panorama(x, y, th), b.render_panorama(x, y, th))


def test_two_worlds_alive_at_once_render_independently():
    office = World.from_spec("office", camera=SMALL)
    rooms = World.from_spec("two_rooms", camera=SMALL)
    try:
        assert office.client != rooms.client
        pose = (1.5, 1.5, 0.3)  # free in both
        before = office.render_panorama(*pose)
        other = rooms.render_panorama(*pose)
        assert not np.array_equal(before, other)
        # changing one world leaves the other alone
        p.resetBasePositionAndOrientation(
            rooms.body_ids["box"][0], (1.5, 2.5, 0.5), (0, 0, 0, 1), physicsClientId=rooms.client
        )
        assert not np.array_equal(other, rooms.render_panorama(*pose))
        assert np.array_equal(before, office.render_panorama(*pose))
        rooms.close()
        assert np.array_equal(before, office.render_panorama(*pose))
    finally:
        office.close()
        rooms.close()


def test_context_manager_disconnects():
    with World.from_spec("two_rooms", camera=SMALL) as world:
        client = world.client
        assert p.isConnected(physicsClientId=client)
    assert world.closed
    assert not p.isConnected(physicsClientId=client)
    with pytest.raises(InputError, match="closed"):
        world.render_panorama(1.0, 1.0, 0.0)
    world.close()  # idempotent


def test_person_pose_known_answers():
    wp = [(0.0, 0.0), (4.0, 0.0), (4.0, 3.0)]
    assert person_pose(wp, 1.0, 2.0) == pytest.approx((2.0, 0.0, 0.0))
    x, y, yaw = person_pose(wp, 1.0, 5.5)  # 4 m along x, then 1.5 m up
    assert (x, y, yaw) == pytest.approx((4.0, 1.5, math.pi / 2))
    # pingpong: total 14 m; at 9 m walked it is 2 m back from the far end down to (4, 1)
    assert person_pose(wp, 1.0, 9.0)[:2] == pytest.approx((4.0, 1.0))
    # loop: the closing edge from (4, 3) back to (0, 0) is 5 m; at 9.5 m it is halfway down it
    assert person_pose(wp, 1.0, 9.5, mode="loop")[:2] == pytest.approx((2.0, 1.5))
    assert person_pose(wp, 2.0, 1.0, offset=1.0)[:2] == pytest.approx((3.0, 0.0))
    assert person_pose(wp, 1.0, 12.0)[:2] == person_pose(wp, 1.0, 26.0)[:2]  # period 14 s


def test_people_move_deterministically_with_time():
    with World.from_spec("corridor_loop", camera=SMALL) as world:
        body = world.body_ids["person"][0]
        person = world.spec.people[0]

        def where() -> tuple[float, float]:
            pos = p.getBasePositionAndOrientation(body, physicsClientId=world.client)[0]
            return pos[0], pos[1]

        world.set_time(10.0)
        expect = person_pose(
            person.waypoints, person.speed, 10.0, mode="loop", offset=person.offset
        )
        assert where() == pytest.approx(expect[:2])
        world.step(0.5)
        world.step(0.25)
        assert world.time == pytest.approx(10.75)
        expect = person_pose(
            person.waypoints, person.speed, 10.75, mode="loop", offset=person.offset
        )
        assert where() == pytest.approx(expect[:2], abs=1e-9)
        # steps that are not multiples of the physics step still keep the total time
        for _ in range(7):
            world.step(0.013)
        assert abs(world.time - (10.75 + 7 * 0.013)) <= world.time_step / 2 + 1e-12


@pytest.mark.parametrize("name", bundled_worlds())
def test_bundled_worlds_connected_with_reachable_start_and_places(name):
    with World.from_spec(name, camera=SMALL) as world:
        n, _ = gridlib.components(~world.grid.occupied)
        assert n == 1
        assert world.is_reachable(*world.spec.start[:2])
        assert len(world.spec.places) >= 3
        for place, (x, y) in world.spec.places.items():
            assert world.is_reachable(x, y), place
        pano = world.render_panorama(*world.spec.start)
        assert pano.std() > 20  # textured, not blank


def test_too_large_a_grid_fails_before_pybullet_connects(monkeypatch, tmp_path):
    """The world file is valid (a 200 m floor), but its grid at 1 cm would need 4e8 cells: the
    World refuses before connecting PyBullet or building a body."""
    import sim.world

    def no_connect(*args, **kwargs):
        raise AssertionError("PyBullet connected before the grid size was checked")

    monkeypatch.setattr(sim.world.p, "connect", no_connect)
    path = tmp_path / "hall.toml"
    path.write_text("[floor]\nsize = [200, 200]\n", encoding="utf-8")
    with pytest.raises(WorldSpecError, match=r"hall\.toml: \[floor\] field 'size'.*4e\+08"):
        World.from_spec(str(path), grid_resolution=0.01)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"grid_resolution": 0.0}, "grid resolution"), ({"grid_resolution": math.nan},
     "grid resolution"), ({"robot_radius": -0.1}, "robot_radius"),
     ({"time_step": 0.0}, "time_step")],
)  # fmt: skip
def test_bad_world_numbers_name_the_parameter(kwargs, field):
    with pytest.raises(InputError, match=field):
        World.from_spec("two_rooms", **kwargs)
