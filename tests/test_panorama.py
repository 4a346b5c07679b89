"""Tests of topo_nav.homing.panorama: angle wrapping, column <-> bearing, ring unwrapping.

Known answers are computed here by hand from the convention in the common brief
(bearing = pi - 2*pi*c/W, screen angle = forward - bearing for a mirrored ring), not by calling
the function under test.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.homing.panorama import (
    RingModel,
    bearing_of_column,
    check_panorama,
    column_of_bearing,
    make_ring_tables,
    make_unwrap_tables,
    radius_of_row,
    remap_to_ring,
    ring_from_panorama,
    unwrap,
    wrap_angle,
)

# --------------------------------------------------------------------------- wrap_angle


def test_wrap_angle_known_values_half_open():
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-3 * math.pi / 2) == pytest.approx(math.pi / 2)
    assert wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi)
    # A value a hair below -pi must not come back as +pi (outside the half-open interval).
    assert wrap_angle(-math.pi - 1e-17) < math.pi
    assert isinstance(wrap_angle(1.0), float)


def test_wrap_angle_vectorised_range_and_periodicity():
    rng = np.random.default_rng(0)
    a = rng.uniform(-50, 50, size=(7, 11))
    w = wrap_angle(a)
    assert w.shape == a.shape
    assert np.all(w >= -math.pi) and np.all(w < math.pi)
    k = np.round((a - w) / (2 * math.pi))
    np.testing.assert_allclose(a - w, 2 * math.pi * k, atol=1e-9)


# --------------------------------------------------------------------------- columns


@pytest.mark.parametrize("width", [1, 7, 360, 1014, 1023])
def test_column_bearing_round_trip(width):
    rng = np.random.default_rng(width)
    cols = rng.uniform(0, width, size=500)
    back = column_of_bearing(bearing_of_column(cols, width), width)
    assert np.all(back >= 0) and np.all(back < width)
    circ = np.abs((back - cols + width / 2) % width - width / 2)
    assert circ.max() < 1e-9 * max(width, 1)
    b = rng.uniform(-math.pi, math.pi, size=500)
    b2 = bearing_of_column(column_of_bearing(b, width), width)
    assert np.abs(wrap_angle(b2 - b)).max() < 1e-12


@pytest.mark.parametrize("width", [8, 1014, 1023])
def test_column_bearing_known_values(width):
    assert bearing_of_column(width / 2, width) == pytest.approx(0.0, abs=1e-12)
    assert bearing_of_column(0, width) == pytest.approx(-math.pi)  # straight back, wrapped
    assert bearing_of_column(width / 4, width) == pytest.approx(math.pi / 2)  # left
    assert bearing_of_column(3 * width / 4, width) == pytest.approx(-math.pi / 2)  # right
    assert column_of_bearing(0.0, width) == pytest.approx(width / 2)
    assert column_of_bearing(math.pi / 2, width) == pytest.approx(width / 4)
    assert column_of_bearing(-math.pi, width) == pytest.approx(0.0)
    assert column_of_bearing(math.pi, width) == pytest.approx(0.0)
    assert isinstance(bearing_of_column(3, width), float)
    assert isinstance(column_of_bearing(0.3, width), float)


def test_rolling_a_panorama_turns_the_robot_counter_clockwise():
    width, k = 360, 25
    pano = np.zeros((10, width), np.uint8)
    pano[:, 100] = 255
    rolled = np.roll(pano, k, axis=1)
    c0 = int(np.argmax(pano[0]))
    c1 = int(np.argmax(rolled[0]))
    delta = wrap_angle(bearing_of_column(c1, width) - bearing_of_column(c0, width))
    assert delta == pytest.approx(-2 * math.pi * k / width)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, "10", None])
def test_width_must_be_positive_int(bad):
    with pytest.raises(InputError, match="positive int"):
        bearing_of_column(1.0, bad)
    with pytest.raises(InputError, match="positive int"):
        column_of_bearing(1.0, bad)


# --------------------------------------------------------------------------- unwrapping

IMAGE_SIZE = (480, 640)


def _smooth_pattern(width, height, channels=0):
    c = np.arange(width)[None, :]
    r = np.arange(height)[:, None]
    base = (
        128
        + 60 * np.sin(2 * np.pi * 3 * c / width) * np.cos(1.5 * np.pi * r / height)
        + 30 * np.cos(2 * np.pi * 5 * c / width + 1.0)
    )
    if channels:
        base = np.stack([base, 255 - base, np.full_like(base, 90.0)], axis=2)
    return np.round(base).astype(np.uint8)


@pytest.mark.parametrize(
    "model",
    [
        RingModel(320.3, 240.7, 50.0, 230.0, forward_angle=0.7),
        RingModel(318.0, 236.0, 60.0, 220.0, forward_angle=-2.0, mirrored=False),
        RingModel(322.0, 241.0, 40.0, 225.0, forward_angle=1.2, outer_on_top=False),
    ],
)
@pytest.mark.parametrize("channels", [0, 3])
def test_unwrap_round_trip(model, channels):
    width, height = 720, 120
    pano = _smooth_pattern(width, height, channels)
    ring = ring_from_panorama(pano, model, IMAGE_SIZE)
    assert ring.shape[:2] == IMAGE_SIZE and ring.dtype == np.uint8
    back = unwrap(ring, make_unwrap_tables(model, width, height, IMAGE_SIZE))
    assert back.shape == pano.shape
    err = np.abs(back.astype(float) - pano.astype(float))[2:-2]
    assert err.mean() < 0.5
    assert err.max() <= 3


def _dot_position_by_hand(model, bearing, radius):
    phi = model.forward_angle - bearing if model.mirrored else model.forward_angle + bearing
    return model.cx + radius * math.cos(phi), model.cy - radius * math.sin(phi)


@pytest.mark.parametrize(
    ("mirrored", "outer_on_top", "bearing", "radius"),
    [
        (True, True, 0.9, 150.0),
        (True, True, -2.5, 90.0),
        (False, True, 0.9, 150.0),
        (True, False, 2.0, 200.0),
        (False, False, -0.3, 120.0),
    ],
)
def test_dot_lands_at_predicted_column_and_row(mirrored, outer_on_top, bearing, radius):
    width, height = 1014, 172
    model = RingModel(
        320.0, 240.0, 50.0, 230.0, math.pi / 2, mirrored=mirrored, outer_on_top=outer_on_top
    )
    x, y = _dot_position_by_hand(model, bearing, radius)
    ring = np.zeros(IMAGE_SIZE, np.uint8)
    shift = 4  # sub-pixel centre for cv2.circle
    centre = (round(x * 2**shift), round(y * 2**shift))
    cv2.circle(ring, centre, 3 * 2**shift, 255, thickness=-1, lineType=cv2.LINE_AA, shift=shift)
    pano = unwrap(ring, make_unwrap_tables(model, width, height, IMAGE_SIZE)).astype(float)
    rows, cols = np.nonzero(pano > 0.5 * pano.max())
    col_pred = ((math.pi - bearing) * width / (2 * math.pi)) % width
    dr = (model.r_outer - model.r_inner) / height
    row_pred = (
        (model.r_outer - radius) / dr - 0.5 if outer_on_top else (radius - model.r_inner) / dr - 0.5
    )
    w = pano[rows, cols]
    assert abs(np.sum(w * cols) / w.sum() - col_pred) <= 1.0
    assert abs(np.sum(w * rows) / w.sum() - row_pred) <= 1.0


@pytest.mark.parametrize(("mirrored", "outer_on_top"), [(True, True), (False, False)])
def test_ring_from_panorama_puts_a_blob_at_the_predicted_place(mirrored, outer_on_top):
    width, height = 720, 120
    model = RingModel(321.0, 239.0, 50.0, 230.0, 0.4, mirrored=mirrored, outer_on_top=outer_on_top)
    col, row = 200.0, 70.0
    cc, rr = np.meshgrid(np.arange(width), np.arange(height))
    blob = 250 * np.exp(-((cc - col) ** 2 + (rr - row) ** 2) / (2 * 2.0**2))
    ring = ring_from_panorama(np.round(blob).astype(np.uint8), model, IMAGE_SIZE).astype(float)
    bearing = math.pi - 2 * math.pi * col / width
    dr = (model.r_outer - model.r_inner) / height
    radius = model.r_outer - (row + 0.5) * dr if outer_on_top else model.r_inner + (row + 0.5) * dr
    x, y = _dot_position_by_hand(model, bearing, radius)
    yy, xx = np.mgrid[0 : IMAGE_SIZE[0], 0 : IMAGE_SIZE[1]]
    assert np.sum(ring * xx) / ring.sum() == pytest.approx(x, abs=0.25)
    assert np.sum(ring * yy) / ring.sum() == pytest.approx(y, abs=0.25)


def test_mirrored_ring_shows_left_on_screen_right():
    # Straight ahead is up on screen; a mirror image puts the robot's left (+pi/2) at +x.
    model = RingModel(320.0, 240.0, 50.0, 230.0, math.pi / 2, mirrored=True)
    pano = np.zeros((50, 400), np.uint8)
    c_left = round(column_of_bearing(math.pi / 2, 400))
    pano[:, c_left - 3 : c_left + 4] = 255
    ring = ring_from_panorama(pano, model, IMAGE_SIZE)
    assert ring[240, 320 + 140] == 255  # screen right of the centre
    assert ring[240, 320 - 140] == 0


def test_ring_outside_annulus_is_zero_inside_is_filled():
    model = RingModel(320.0, 240.0, 60.0, 200.0)
    ring = ring_from_panorama(np.full((100, 600), 200, np.uint8), model, IMAGE_SIZE)
    yy, xx = np.mgrid[0:480, 0:640]
    rad = np.hypot(xx - 320.0, yy - 240.0)
    assert np.all(ring[(rad < 59) | (rad > 201)] == 0)
    assert np.all(ring[(rad > 61) & (rad < 199)] == 200)


def test_radius_of_row_pixel_centres():
    model = RingModel(0.0, 0.0, 100.0, 200.0)
    assert radius_of_row(0, model, 10) == pytest.approx(195.0)
    assert radius_of_row(9, model, 10) == pytest.approx(105.0)
    flipped = RingModel(0.0, 0.0, 100.0, 200.0, outer_on_top=False)
    assert radius_of_row(0, flipped, 10) == pytest.approx(105.0)


def test_tables_shapes_and_reuse():
    model = RingModel(320.0, 240.0, 50.0, 230.0)
    t = make_unwrap_tables(model, 1014, 172, IMAGE_SIZE)
    assert t.map_x.shape == (172, 1014) and t.map_x.dtype == np.float32
    assert t.map_y.dtype == np.float32 and t.source_shape == IMAGE_SIZE
    rt = make_ring_tables(model, 1014, 172, IMAGE_SIZE)
    assert rt.map_x.shape == IMAGE_SIZE and rt.map_x.dtype == np.float32
    pano = _smooth_pattern(1014, 172)
    np.testing.assert_array_equal(
        remap_to_ring(pano, rt), ring_from_panorama(pano, model, IMAGE_SIZE)
    )
    default = make_unwrap_tables(model, 100, 20)
    assert default.source_shape == (471, 551)


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("image", "expected", "got"),
    [
        (np.zeros((480, 640, 4), np.uint8), "(H, W) or (H, W, 3)", "(480, 640, 4)"),
        (np.zeros(640, np.uint8), "(H, W) or (H, W, 3)", "(640,)"),
        (np.zeros((2, 3, 4, 3), np.uint8), "(H, W) or (H, W, 3)", "(2, 3, 4, 3)"),
        (np.zeros((480, 640), np.float32), "uint8", "float32"),
        (np.zeros((0, 640), np.uint8), "non-empty", "(0, 640)"),
        ([[1, 2], [3, 4]], "numpy uint8 array", "list"),
    ],
)
def test_check_panorama_messages(image, expected, got):
    with pytest.raises(InputError) as err:
        check_panorama(image)
    assert expected in str(err.value) and got in str(err.value)
    assert "expected" in str(err.value)


def test_unwrap_rejects_wrong_shape_and_dtype():
    model = RingModel(320.0, 240.0, 50.0, 230.0)
    t = make_unwrap_tables(model, 360, 60, IMAGE_SIZE)
    with pytest.raises(InputError) as err:
        unwrap(np.zeros((240, 320), np.uint8), t)
    assert "(480, 640)" in str(err.value) and "(240, 320)" in str(err.value)
    with pytest.raises(InputError, match="float64"):
        unwrap(np.zeros(IMAGE_SIZE), t)
    with pytest.raises(InputError, match=r"\(480, 640, 4\)"):
        unwrap(np.zeros((*IMAGE_SIZE, 4), np.uint8), t)
    rt = make_ring_tables(model, 360, 60, IMAGE_SIZE)
    with pytest.raises(InputError) as err:
        remap_to_ring(np.zeros((60, 300), np.uint8), rt)
    assert "(60, 360)" in str(err.value) and "(60, 300)" in str(err.value)


def test_ring_model_validation():
    with pytest.raises(InputError, match="r_inner < r_outer"):
        RingModel(0.0, 0.0, 100.0, 50.0)
    with pytest.raises(InputError, match="finite"):
        RingModel(float("nan"), 0.0, 10.0, 50.0)
    with pytest.raises(InputError, match="image_size"):
        make_ring_tables(RingModel(0.0, 0.0, 1.0, 5.0), 10, 5, (480,))
