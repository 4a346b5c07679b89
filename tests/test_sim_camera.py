"""The panoramic camera: markers at known bearings / elevations land where the convention says.

Expected columns and rows come from the convention formulas written out here, not from the
camera's remap tables: column = ((pi - b) * W / (2*pi)) mod W, and equal angle per row from
elevation_max at the top edge to elevation_min at the bottom edge.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from sim.camera import CameraParams, remap_tables, view_layout
from sim.world import World
from sim.worldfile import Box, Cylinder, Floor, Material, WorldSpec
from topo_nav.errors import InputError
from topo_nav.homing.panorama import RingModel, make_unwrap_tables, unwrap

W, H = 512, 64
CAM = CameraParams(width=W, height=H, elevation_min_deg=-40.0, elevation_max_deg=40.0)
POSE = (5.0, 5.0, 0.4)  # camera pose in the world [m, m, rad]
DIST = 3.0  # marker distance [m]


def expected_column(bearing: float) -> float:
    return ((math.pi - bearing) * W / (2 * math.pi)) % W


def expected_row(elevation: float) -> float:
    e_max, e_min = math.radians(CAM.elevation_max_deg), math.radians(CAM.elevation_min_deg)
    return (e_max - elevation) / (e_max - e_min) * H - 0.5


@pytest.fixture(scope="module")
def marker_world():
    """A grey floor, nothing else but a red pole (cylinder) and a red plate (thin box)."""
    red = Material(color=(1.0, 0.0, 0.0))
    spec = WorldSpec(
        name="markers",
        source="test",
        floor=Floor(size=(10.0, 10.0), material=Material(color=(0.3, 0.3, 0.3))),
        cylinders=(Cylinder(center=(50.0, 50.0), radius=0.04, height=3.0, material=red),),
        boxes=(Box(center=(60.0, 60.0), size=(0.01, 0.3, 1.0), material=red),),
    )
    with World(spec, camera=CAM) as world:
        yield world


def _redness(image: np.ndarray) -> np.ndarray:
    im = image.astype(np.float64)
    return np.clip(im[:, :, 0] - 0.5 * (im[:, :, 1] + im[:, :, 2]), 0.0, None)


def _place(world: World, kind: str, bearing: float, z: float = 0.0, yaw: float = 0.0) -> None:
    x, y, th = POSE
    mx, my = x + DIST * math.cos(th + bearing), y + DIST * math.sin(th + bearing)
    body = world.body_ids[kind][0]
    p.resetBasePositionAndOrientation(
        body, (mx, my, z), p.getQuaternionFromEuler((0, 0, yaw)), physicsClientId=world.client
    )


def _circular_centroid(profile: np.ndarray) -> float:
    """Centroid of a periodic profile around its peak, in columns [0, W)."""
    k = int(np.argmax(profile))
    offsets = np.arange(-6, 7)
    idx = (k + offsets) % len(profile)
    weights = profile[idx]
    return (k + float((weights * offsets).sum() / weights.sum())) % len(profile)


# bearings: ahead, the seam (straight back, both sides), the boundaries between the 8 pin-hole
# views (odd multiples of pi/8), the centres of views, and a few arbitrary ones
BEARINGS = [
    0.0,
    math.pi - 0.003,
    -math.pi + 0.004,
    math.pi - 2 * math.pi / W * 0.5,
    math.pi / 8,
    -math.pi / 8,
    3 * math.pi / 8 + 0.002,
    -5 * math.pi / 8,
    7 * math.pi / 8,
    math.pi / 4,
    1.0,
    -2.2,
]


@pytest.mark.parametrize("bearing", BEARINGS)
def test_pole_at_known_bearing_appears_at_predicted_column(marker_world, bearing):
    _place(marker_world, "cylinder", bearing, z=1.5)
    red = _redness(marker_world.render_panorama(*POSE))
    profile = red[H // 4 : 3 * H // 4].sum(axis=0)  # rows around the horizon
    assert profile.max() > 0, "marker not visible"
    col = _circular_centroid(profile)
    err = (col - expected_column(bearing) + W / 2) % W - W / 2
    assert abs(err) <= 1.0, (
        f"bearing {bearing:.4f}: column {col:.2f}, expected {expected_column(bearing):.2f}"
    )


def test_no_systematic_column_bias(marker_world):
    # Each marker is within one column; on average they must also be centred (a half-pixel
    # convention slip between the renderer and the remap shows up here).
    errors = []
    for bearing in BEARINGS:
        _place(marker_world, "cylinder", bearing, z=1.5)
        red = _redness(marker_world.render_panorama(*POSE))
        col = _circular_centroid(red[H // 4 : 3 * H // 4].sum(axis=0))
        errors.append((col - expected_column(bearing) + W / 2) % W - W / 2)
    assert abs(np.mean(errors)) <= 0.25, errors


@pytest.mark.parametrize(
    ("bearing", "elevation"),
    [(0.0, 0.3), (math.pi / 8, 0.5), (-2.0, 0.15), (math.pi - 0.01, 0.6), (1.2, -0.08)],
)
def test_plate_top_edge_appears_at_predicted_row(marker_world, bearing, elevation):
    # A plate facing the camera whose top edge is at the given elevation.
    height = 1.0
    top = CAM.mount_height + DIST * math.tan(elevation)
    _place(marker_world, "box", bearing, z=top - height / 2, yaw=POSE[2] + bearing)
    red = _redness(marker_world.render_panorama(*POSE))
    c = round(expected_column(bearing)) % W
    prof = red[:, [(c - 1) % W, c, (c + 1) % W]].mean(axis=1)
    half = prof.max() / 2
    inside = np.nonzero(prof > half)[0]
    r1 = int(inside.min())
    assert r1 > 0, "plate reaches the top of the panorama"
    edge = r1 - 1 + (half - prof[r1 - 1]) / (prof[r1] - prof[r1 - 1])  # half-crossing [rows]
    edge_centre = edge + 0.5  # the crossing sits half a row above the first covered centre
    assert abs(edge_centre - 0.5 - expected_row(elevation)) <= 1.0


def test_default_size_and_dtype(marker_world):
    pano = marker_world.render_panorama(*POSE, camera=CameraParams())
    assert pano.shape == (172, 1014, 3)
    assert pano.dtype == np.uint8


def test_rotating_the_camera_rolls_the_panorama(marker_world):
    # Turning counter-clockwise by 2*pi*k/W equals np.roll(pano, k, axis=1) (the convention).
    _place(marker_world, "cylinder", 0.7, z=1.5)
    k = 37
    a = marker_world.render_panorama(*POSE)
    b = marker_world.render_panorama(POSE[0], POSE[1], POSE[2] + 2 * math.pi * k / W)
    # content moves k columns right: b looks like np.roll(a, k, axis=1)
    shift = _circular_centroid(_redness(b).sum(axis=0)) - _circular_centroid(
        _redness(a).sum(axis=0)
    )
    assert abs((shift - k + W / 2) % W - W / 2) <= 1.0


def test_remap_tables_stay_inside_their_view():
    for params in (CameraParams(), CAM, CameraParams(n_views=5, view_scale=0.6, height=90)):
        lay = view_layout(params)
        mx, my = remap_tables(params, lay)
        assert mx.shape == my.shape == (params.height, params.width)
        xin = np.mod(mx, lay.width)
        # bilinear interpolation must not read across a view boundary or off the image
        assert xin.min() >= 0.0 and xin.max() <= lay.width - 1
        assert my.min() >= 0.0 and my.max() <= lay.height - 1


def test_ring_image_unwraps_back_to_the_panorama(marker_world):
    _place(marker_world, "cylinder", -0.5, z=1.5)
    model = RingModel(cx=159.5, cy=159.5, r_inner=40.0, r_outer=150.0)
    ring = marker_world.render_ring(*POSE, model, (320, 320))
    assert ring.shape == (320, 320, 3)
    back = unwrap(ring, make_unwrap_tables(model, W, H, (320, 320)))
    pano = marker_world.render_panorama(*POSE)
    col_back = _circular_centroid(_redness(back).sum(axis=0))
    col_pano = _circular_centroid(_redness(pano).sum(axis=0))
    assert abs((col_back - col_pano + W / 2) % W - W / 2) <= 1.5


@pytest.mark.parametrize(
    "kwargs",
    [
        {"width": 0},
        {"height": -3},
        {"n_views": 2},
        {"elevation_min_deg": 10.0, "elevation_max_deg": 5.0},
        {"mount_height": 0.0},
        {"view_scale": float("nan")},
        {"near": 1.0, "far": 0.5},
    ],
)
def test_bad_camera_params_raise(kwargs):
    with pytest.raises(InputError):
        CameraParams(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"width": 0}, "width"), ({"height": 100_000}, "height"), ({"n_views": 2}, "n_views"),
     ({"near": -1.0}, "near"), ({"mount_height": float("nan")}, "mount_height")],
)
def test_camera_params_out_of_range_name_the_field(kwargs, field):
    # a 100,000-px-high panorama would be allocated by the first render: refused up front
    with pytest.raises(InputError, match=rf"CameraParams\.{field}\b"):
        CameraParams(**kwargs)


# --------------------------------------------------------------------------- distance panoramas

WALL_X = 7.0  # [m] the near face of the wall (a 0.2 m thick box centred at x = 7.1)


@pytest.fixture(scope="module")
def wall_world():
    """A floor and one long wall facing the camera, 2 m ahead at x = 7 (camera at x = 5)."""
    spec = WorldSpec(
        name="wall",
        source="test",
        floor=Floor(size=(10.0, 10.0), material=Material(color=(0.3, 0.3, 0.3))),
        boxes=(Box(center=(WALL_X + 0.1, 5.0), size=(0.2, 9.0, 3.0),
                   material=Material(color=(0.8, 0.2, 0.2))),),
    )  # fmt: skip
    with World(spec, camera=CAM) as world:
        yield world


def test_distance_panorama_gives_the_wall_and_floor_distances(wall_world):
    # The camera at (5, 5), heading 0, 2 m from the wall plane x = 7. The ray at bearing b and
    # elevation e meets the wall after 2 / (cos b cos e) m, the floor (0.5 m below the optical
    # centre) after 0.5 / sin(-e) m, whichever is nearer; behind the camera nothing is hit.
    cam = wall_world.panorama_camera(CAM)
    rgb, dist = cam.render_with_depth(wall_world.client, 5.0, 5.0, 0.0, wall_world.spec.light)
    assert dist.shape == (H, W) and dist.dtype == np.float32
    assert np.array_equal(rgb, cam.render(wall_world.client, 5.0, 5.0, 0.0, wall_world.spec.light))
    d_wall = WALL_X - 5.0
    for b in (0.0, 0.35, -0.6, 0.9, math.pi / 8):  # pi/8: the seam between two pin-hole views
        c = round(expected_column(b))
        bc = math.pi - 2 * math.pi * c / W  # the bearing of that column's centre
        for r in (H // 2 - 10, H // 2, H // 2 + 6):
            e = math.radians(CAM.elevation_max_deg) - (r + 0.5) * math.radians(80.0) / H
            want = d_wall / (math.cos(bc) * math.cos(e))
            if e < 0:
                want = min(want, CAM.mount_height / math.sin(-e))
            assert dist[r, c] == pytest.approx(want, abs=0.03), (b, r)
    # the bottom row looks 39.4 deg down: the floor 0.5 / sin(39.4 deg) = 0.79 m away
    e_bottom = math.radians(CAM.elevation_min_deg) + 0.5 * math.radians(80.0) / H
    assert dist[H - 1, W // 2] == pytest.approx(CAM.mount_height / math.sin(-e_bottom), abs=0.02)
    # straight back, above the horizon: nothing within the 10 m floor's far plane
    assert dist[H // 4, 0] == pytest.approx(CAM.far)


def test_record_grid_depth_round_trips_in_millimetres(wall_world, tmp_path):
    from sim.record import record_grid
    from topo_nav.paper.database import load_database

    db = record_grid(wall_world.spec, tmp_path / "db", nx=2, ny=1, spacing=1.0,
                     origin=(4.0, 5.0), camera=CAM, depth=True)  # fmt: skip
    assert db.has_depth and load_database(tmp_path / "db").has_depth
    assert db.metadata["options"]["depth"] is True
    ahead = [db.distance(i, 0)[H // 2, W // 2] for i in (0, 1)]
    assert ahead == [pytest.approx(3.0, abs=0.01), pytest.approx(2.0, abs=0.01)]  # x = 4 and 5
    plain = record_grid(wall_world.spec, tmp_path / "plain", nx=1, ny=1, origin=(4.0, 5.0),
                        camera=CAM)  # fmt: skip
    assert not plain.has_depth and not (tmp_path / "plain" / "depth").exists()
    again = record_grid(wall_world.spec, tmp_path / "db", nx=2, ny=1, spacing=1.0,
                        origin=(4.0, 5.0), camera=CAM, overwrite=True)  # fmt: skip
    assert not again.has_depth and not (tmp_path / "db" / "depth").exists()  # none left stale
