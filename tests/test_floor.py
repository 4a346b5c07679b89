"""Free floor from one panorama (topo_nav.nav.floor), on synthetic panoramas.

The panoramas are drawn from the geometry here, independently of the code under test: row r
of a 172-row camera (-30..+30 deg, mount 0.5 m) looks at elevation
``e_r = 30 deg - (r + 0.5) * 60 deg / 172`` and, below the horizon, at the floor
``0.5 / tan(-e_r)`` away; a wall at horizontal distance D hides every row whose floor lies
farther than D, so the free distance in its sectors is D (to a row's spacing).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.nav import floor
from topo_nav.nav.floor import FloorCamera, FreeFloor, free_floor, room

H, W, MOUNT = 172, 1014, 0.5
E = np.radians(30.0) - (np.arange(H) + 0.5) * np.radians(60.0) / H  # row elevations [rad]
FD = np.where(E < 0, MOUNT / np.tan(np.maximum(-E, 1e-9)), np.inf)  # floor distance per row
NEAR = MOUNT / math.tan(math.radians(30.0 - 30.0 / H))  # bottom row: 0.8727 m
BEARING = (math.pi - 2 * math.pi * np.arange(W) / W + math.pi) % (2 * math.pi) - math.pi
CAMERA = FloorCamera.equal_angle(H, -30.0, 30.0, MOUNT)
PALETTE = np.array([[40, 60, 200], [200, 40, 40], [30, 160, 60], [220, 200, 30], [150, 40, 160],
                    [20, 20, 20], [240, 240, 250]], dtype=np.float64)  # fmt: skip


def floor_texture(rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) a mottled brownish-grey floor with pixel noise."""
    mottle = cv2.resize(rng.normal(0.0, 1.0, (H // 8, W // 8)), (W, H),
                        interpolation=cv2.INTER_CUBIC)  # fmt: skip
    base = np.array([130.0, 120.0, 105.0])
    img = base + 12.0 * mottle[:, :, None] + rng.normal(0.0, 3.0, (H, W, 3))
    return img


def wall_texture(rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) walls of random blocks (12 x 20 px) of strong colours."""
    blocks = PALETTE[rng.integers(len(PALETTE), size=(H // 12 + 1, W // 20 + 1))]
    img = np.repeat(np.repeat(blocks, 12, axis=0), 20, axis=1)[:H, :W]
    return img + rng.normal(0.0, 3.0, (H, W, 3))


def scene(walls: list[tuple[float, float, float]], seed: int = 0, gain: float = 1.0,
          noise: float = 0.0) -> np.ndarray:  # fmt: skip
    """A panorama of a floor and walls (bearing_from_deg, bearing_to_deg, distance_m); above the
    horizon everything is wall."""
    rng = np.random.default_rng(seed)
    img = wall_texture(rng)
    floor = floor_texture(rng)
    visible = np.isfinite(FD)[:, None] & np.ones((1, W), bool)  # floor rows, before walls
    for b0, b1, dist in walls:
        cols = (math.radians(b0) <= BEARING) & (math.radians(b1) >= BEARING)
        visible[:, cols] &= (dist >= FD)[:, None]
    img[visible] = floor[visible]
    img = img * gain + rng.normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def sector_values(free: FreeFloor, b0: float, b1: float) -> np.ndarray:
    """Distances of the sectors whose centre is at least 6 deg inside [b0, b1] [deg]."""
    b = np.degrees(free.bearings)
    return free.distance[(b >= b0 + 6.0) & (b <= b1 - 6.0)]


# --------------------------------------------------------------------------- camera


def test_equal_angle_camera_matches_the_simulator_rows():
    assert len(CAMERA.elevations) == H
    np.testing.assert_allclose(CAMERA.elevations, E, atol=1e-12)
    np.testing.assert_allclose(CAMERA.floor_distance()[-1], NEAR, rtol=1e-9)
    assert 0.872 < NEAR < 0.873


def test_camera_rejects_bad_geometry():
    with pytest.raises(InputError, match="decreasing"):
        FloorCamera(tuple(np.sort(E)), MOUNT)
    with pytest.raises(InputError, match="mount_height"):
        FloorCamera(tuple(E), 0.0)
    with pytest.raises(InputError, match="height"):
        FloorCamera.equal_angle(1, -30.0, 30.0, MOUNT)


# --------------------------------------------------------------------------- free_floor


def test_open_floor_is_free_out_to_far():
    free = free_floor(scene([]), CAMERA)
    assert free.bearings.shape == free.distance.shape == (72,)
    assert free.near == pytest.approx(NEAR, rel=1e-9)
    assert 2.8 < free.far <= 3.0
    np.testing.assert_allclose(free.distance, free.far)


@pytest.mark.parametrize("gain, noise", [(1.0, 0.0), (0.5, 0.0), (1.3, 6.0), (0.6, 6.0)])
def test_walls_at_known_distances(gain, noise):
    walls = [(30.0, 90.0, 1.5), (-120.0, -60.0, 2.2), (-25.0, 25.0, 0.6), (120.0, 150.0, 1.0)]
    free = free_floor(scene(walls, seed=1, gain=gain, noise=noise), CAMERA)
    for b0, b1, dist in walls:
        got = sector_values(free, b0, b1)
        assert len(got) >= 3
        if dist < NEAR:  # nearer than the bottom row: no floor at all
            np.testing.assert_array_equal(got, 0.0)
        else:  # to two rows' spacing (0.03 m at 1 m, 0.13 m at 2.2 m) and 5 %
            np.testing.assert_allclose(got, dist, rtol=0.05, atol=0.02)
    # the open bearings stay free
    for b0, b1 in [(-55.0, -30.0), (155.0, 180.0), (95.0, 115.0)]:
        np.testing.assert_allclose(sector_values(free, b0, b1), free.far)


def test_bearings_follow_the_panorama_convention():
    free = free_floor(scene([(-100.0, -80.0, 1.2)]), CAMERA)  # a wall on the right only
    right = free.distance[np.abs(np.degrees(free.bearings) + 90.0) < 5.0]
    left = free.distance[np.abs(np.degrees(free.bearings) - 90.0) < 5.0]
    np.testing.assert_allclose(right, 1.2, rtol=0.05)
    np.testing.assert_allclose(left, free.far)
    b = np.sort(np.degrees(free.bearings))
    np.testing.assert_allclose(np.diff(b), 5.0, atol=1e-9)


def test_isolated_misclassified_pixels_do_not_end_the_floor():
    img = scene([])
    rng = np.random.default_rng(5)
    rows = rng.integers(np.nonzero(np.isfinite(FD))[0][0], H, size=400)
    cols = rng.integers(0, W, size=400)
    img[rows, cols] = (20, 20, 220)
    np.testing.assert_allclose(free_floor(img, CAMERA).distance, free_floor(scene([]),
                                                                                CAMERA).far)


def test_the_reference_sector_is_where_the_floor_is_learned():
    """Floor of another colour in front: learned from behind (default) it is not floor; learned
    from ahead, the floor behind is not."""
    img = scene([])
    front = np.abs(BEARING) < math.radians(100.0)
    img[:, front][np.isfinite(FD)] = (60, 140, 60)
    tmp = img[:, front]
    tmp[np.isfinite(FD)] = (60, 140, 60)
    img[:, front] = tmp
    behind = free_floor(img, CAMERA)
    ahead = free_floor(img, CAMERA, reference=0.0)
    b = np.degrees(behind.bearings)
    assert np.all(behind.distance[np.abs(b) < 90] == 0.0)
    assert np.all(behind.distance[np.abs(b) > 110] == behind.far)
    assert np.all(ahead.distance[np.abs(b) < 90] == ahead.far)
    assert np.all(ahead.distance[np.abs(b) > 110] == 0.0)


def test_grey_panorama_is_accepted():
    img = cv2.cvtColor(scene([(30.0, 90.0, 1.5)], seed=2), cv2.COLOR_RGB2GRAY)
    free = free_floor(img, CAMERA)
    assert free.distance.shape == (72,)
    assert np.all(free.distance[np.abs(np.degrees(free.bearings) + 90.0) < 20.0] == free.far)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((H, W, 3), np.float32), "uint8"),
    (np.zeros((H, W, 4), np.uint8), "shape"),
    (np.zeros((H - 1, W, 3), np.uint8), "172 rows"),
    ([[0, 1]], "numpy"),
])  # fmt: skip
def test_free_floor_rejects_bad_panoramas(bad, match):
    with pytest.raises(InputError, match=match):
        free_floor(bad, CAMERA)


def test_free_floor_rejects_bad_options():
    img = scene([])
    with pytest.raises(InputError, match="sectors"):
        free_floor(img, CAMERA, sectors=0)
    with pytest.raises(InputError, match="reference"):
        free_floor(img, CAMERA, reference=float("nan"))
    with pytest.raises(InputError, match="sees the floor"):
        free_floor(img, CAMERA, max_distance=0.5)
    up = FloorCamera.equal_angle(H, 5.0, 40.0, MOUNT)  # sees no floor at all
    with pytest.raises(InputError, match="sees the floor"):
        free_floor(img, up)


# --------------------------------------------------------------------------- room


def hand_floor() -> FreeFloor:
    """8 sectors every 45 deg: ahead 2.0 m, left 45 deg 1.0 m, left 0, back-left 3, back 3,
    back-right 3, right 0.0 (a wall at the bottom row), right 45 deg 1.5 m."""
    bearings = np.radians([0.0, 45.0, 90.0, 135.0, 180.0, -135.0, -90.0, -45.0])
    distance = np.array([2.0, 1.0, 3.0, 3.0, 3.0, 3.0, 0.0, 1.5])
    return FreeFloor(bearings, distance, near=0.87, far=3.0)


def test_room_by_hand():
    free = hand_floor()
    # 1.2 m ahead, clearance 0.25: the 0 deg ray must be free to the disc's far side, 1.45 m
    # (2.0: yes); the 45 deg rays pass 1.2 sin 45 = 0.85 m from the point: not through it
    assert room(free, [[1.2, 0.0]], 0.25)
    # 1.5 m ahead, clearance 0.5: 2.0 m along 0 deg (2.0: just); 45 deg passes 1.06 m off
    assert room(free, [[1.5, 0.0]], 0.5)
    # 1.8 m ahead, clearance 0.25: 2.05 m along 0 deg, beyond the 2.0 m seen free
    assert not room(free, [[1.8, 0.0]], 0.25)
    # 1.5 m ahead, clearance 1.2: the 45 deg ray passes 1.06 m off, enters the disc and leaves
    # it at 1.06 + sqrt(1.44 - 1.125) = 1.62 m; free only to 1.0: no room
    assert not room(free, [[1.5, 0.0]], 1.2)
    # 0.5 m at 45 deg, clearance 0.1: 0.6 m along 45 deg (1.0: yes)
    assert room(free, [[0.5 * math.cos(math.pi / 4), 0.5 * math.sin(math.pi / 4)]], 0.1)
    # to the right the bottom row sees no floor: something nearer than 0.87 m, taken free to
    # BLIND = 0.7 m: 0.5 m there with clearance 0.1 needs 0.6 (room), 0.7 m needs 0.8 (none)
    assert room(free, [[0.0, -0.5]], 0.1)
    assert not room(free, [[0.0, -0.7]], 0.1)
    # within the clearance: free whatever the floor
    assert room(free, [[0.0, -0.2]], 0.25)
    # far behind, beyond far: floor seen out to far there is enough
    assert room(free, [[-5.0, 0.0]], 0.25)
    # a path is free only when every point is
    assert not room(free, [[1.2, 0.0], [0.0, -0.7]], 0.1)
    assert room(free, np.zeros((0, 2)), 0.25)


def test_a_sector_without_floor_takes_no_room_near_the_robot():
    free = hand_floor()
    # 0.3 m at -100 deg, clearance 0.25: the -90 deg ray (no floor at the bottom row) passes
    # 0.3 sin 10 = 0.052 m off and leaves the disc at 0.295 + sqrt(0.0625 - 0.0027) = 0.54 m,
    # within BLIND (0.7): room. At 0.5 m: 0.49 + 0.235 = 0.73 m: no room
    for d, ok in ((0.3, True), (0.5, False)):
        p = [[d * math.cos(math.radians(-100)), d * math.sin(math.radians(-100))]]
        assert room(free, p, 0.25) is ok
        # taken free to 0.8 m instead, the 0.73 m the 0.5 m point needs is there
        assert room(free, p, 0.25, blind=0.8)
    assert pytest.approx(0.7) == floor.BLIND


def test_room_from_a_panorama_left_blocked_right_free():
    """A door-like gap: a wall at 0.6 m on the left, open on the right; the detour leg is
    turn 70 deg, drive 0.6 m (every 0.1 m), clearance 0.25 m."""
    free = free_floor(scene([(10.0, 150.0, 0.6)], seed=3, noise=4.0), CAMERA)
    s = np.arange(1, 7) * 0.1
    b = math.radians(70.0)
    left = np.stack([s * math.cos(b), s * math.sin(b)], axis=1)
    right = left * [1.0, -1.0]
    assert not room(free, left, 0.25)
    assert room(free, right, 0.25)


def test_room_rejects_bad_input():
    free = hand_floor()
    with pytest.raises(InputError, match=r"\(m, 2\)"):
        room(free, [1.0, 2.0], 0.25)
    with pytest.raises(InputError, match="finite"):
        room(free, [[float("nan"), 0.0]], 0.25)
    with pytest.raises(InputError, match="clearance"):
        room(free, [[1.0, 0.0]], -0.1)


def test_numpy_scalars_are_accepted_and_strings_rejected():
    free = hand_floor()
    assert room(free, [[1.2, 0.0]], np.float32(0.25))
    assert room(free, [[0.0, -0.2]], np.int64(1))
    with pytest.raises(InputError, match="clearance"):
        room(free, [[1.0, 0.0]], "0.25")
    with pytest.raises(InputError, match="reference"):
        free_floor(scene([]), CAMERA, reference="back")
