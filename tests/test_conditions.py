"""Conditions between teach and repeat (sim/conditions.py, sim/effects.py): the specs and their
errors, camera effects on hand-made images (expected values by hand), and in the simulator a
kidnapping (the true pose jumps, odometry does not), an obstacle in the repeat world only, and
the lighting presets (dusk darker, low sun shading the floor from the side)."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from sim.conditions import (
    KIDNAP_MIN_JUMP,
    Conditions,
    Kidnap,
    Obstacle,
    camera_text,
    parse_camera,
    parse_conditions,
    parse_kidnap,
    parse_obstacle,
    repeat_spec,
)
from sim.effects import CameraEffects, EffectsFilter, motion_blur
from topo_nav.errors import InputError

# ---------------------------------------------------------------------------------- specs


def test_good_specs():
    assert parse_kidnap("20") == Kidnap(20.0)
    assert parse_kidnap(" 12.5:4.5,1.6,-1 ") == Kidnap(12.5, (4.5, 1.6, -1.0))
    assert parse_obstacle("3,1.5,0.3") == Obstacle(3.0, 1.5, 0.3)
    e = parse_camera("gain=1.4,noise=6,blur=0.05,drop=0.05,freeze=0.02")
    assert (e.gain, e.noise, e.blur, e.drop, e.freeze, e.freeze_time) == (
        1.4, 6.0, 0.05, 0.05, 0.02, 0.6)
    assert camera_text(e) == "gain=1.4,noise=6,blur=0.05,drop=0.05,freeze=0.02"
    c = parse_conditions("dusk", "20", ["3,1.5,0.3"], "noise=2")
    assert c.to_json() == {"lighting": "dusk", "kidnaps": ["20"], "obstacles": ["3,1.5,0.3"],
                           "camera": "noise=2"}  # fmt: skip
    assert not Conditions().any and c.any


@pytest.mark.parametrize(("kwargs", "words"), [
    ({"lighting": "noon"}, ["--lighting", "preset", "low_sun", "dusk", "'noon'"]),
    ({"lighting": "ambient=-1"}, ["--lighting", "ambient", "-1"]),
    ({"kidnap": "x"}, ["--kidnap", "'T' or 'T:x,y,theta'", "'x'"]),
    ({"kidnap": "0"}, ["--kidnap", "T > 0", "got 0"]),
    ({"kidnap": "5:1,2"}, ["--kidnap", "x,y,theta", "'1,2'"]),
    ({"kidnap": ["9", "5"]}, ["--kidnap", "increasing", "[9.0, 5.0]"]),
    ({"obstacles": ["1,2"]}, ["--obstacle", "'x,y,r'", "'1,2'"]),
    ({"obstacles": ["1,2,nan"]}, ["--obstacle", "'x,y,r'"]),
    ({"obstacles": ["1,2,0"]}, ["--obstacle", "(0, 3]", "got 0"]),
    ({"obstacles": ["1,2,3.5"]}, ["--obstacle", "(0, 3]", "got 3.5"]),
    ({"camera": "gain=20"}, ["--camera", "gain", "[0.1, 10]", "20"]),
    ({"camera": "noise=-1"}, ["--camera", "noise", "-1"]),
    ({"camera": "drop=2"}, ["--camera", "drop", "[0, 1]", "2"]),
    ({"camera": "fog=1"}, ["--camera", "gain, noise, blur, drop, freeze, freeze_time", "'fog=1'"]),
    ({"camera": "blur"}, ["--camera", "field=value", "'blur'"]),
    ({"camera": "blur=fast"}, ["--camera", "blur", "a number", "'fast'"]),
    ({"camera": ""}, ["--camera", "field=value"]),
])  # fmt: skip
def test_bad_specs_say_what_was_expected_and_what_came(kwargs, words):
    with pytest.raises(InputError) as err:
        parse_conditions(**kwargs)
    for w in words:
        assert w in str(err.value), (w, str(err.value))


@pytest.mark.parametrize("option", [["--lighting", "noon"], ["--kidnap", "soon"],
                                    ["--obstacle", "1,2,9"], ["--camera", "gain=0"]])
def test_cli_goto_rejects_a_bad_condition_with_exit_two(tmp_path, option):
    from cli import app

    res = CliRunner().invoke(app, ["goto", "E0", "--map", str(tmp_path / "none.db"), *option])
    assert res.exit_code == 2, res.output
    assert option[0] in res.output


# ---------------------------------------------------------------------------- camera effects


def _flat(value: int, shape=(40, 120, 3)) -> np.ndarray:
    return np.full(shape, value, dtype=np.uint8)


def test_gain_multiplies_an_unsaturated_image():
    rng = np.random.default_rng(1)
    img = rng.integers(20, 120, size=(40, 120, 3)).astype(np.uint8)  # * 1.5 < 255
    out = EffectsFilter(CameraEffects(gain=1.5)).apply(img, 0.0)
    assert out.mean() / img.mean() == pytest.approx(1.5, abs=0.01)
    assert np.abs(out.astype(float) - 1.5 * img).max() <= 0.5 + 1e-9  # rounded, no more


def test_noise_has_the_given_standard_deviation_and_the_seed_fixes_it():
    img = _flat(128, (100, 200, 3))
    a = EffectsFilter(CameraEffects(noise=6.0), seed=3).apply(img, 0.0)
    assert a.astype(float).std() == pytest.approx(6.0, rel=0.03)  # 60 000 samples
    assert a.astype(float).mean() == pytest.approx(128.0, abs=0.1)
    b = EffectsFilter(CameraEffects(noise=6.0), seed=3).apply(img, 0.0)
    c = EffectsFilter(CameraEffects(noise=6.0), seed=4).apply(img, 0.0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_frozen_and_dropped_frames_are_the_previous_one_byte_for_byte():
    first, second = _flat(50), _flat(200)
    frozen = EffectsFilter(CameraEffects(freeze=1.0, freeze_time=1.0))
    out0 = frozen.apply(first, 0.0)
    assert np.array_equal(out0, first)  # nothing to repeat yet
    for t in (0.2, 0.4, 1.6):
        assert frozen.apply(second, t).tobytes() == out0.tobytes()
    dropped = EffectsFilter(CameraEffects(drop=1.0))
    dropped.apply(first, 0.0)
    assert dropped.apply(second, 0.2).tobytes() == first.tobytes()
    assert dropped.dropped == 1


def test_a_freeze_lasts_freeze_time_then_frames_are_fresh():
    # freeze = 1 only decides at the first fresh chance; switch it off after the freeze began
    f = EffectsFilter(CameraEffects(freeze=1.0, freeze_time=0.5))
    f.apply(_flat(10), 0.0)
    assert f.apply(_flat(20), 0.2)[0, 0, 0] == 10  # the freeze starts at 0.2 s, until 0.7 s
    f.effects = CameraEffects(freeze=0.0)
    assert f.apply(_flat(30), 0.6)[0, 0, 0] == 10  # still frozen
    assert f.apply(_flat(40), 0.8)[0, 0, 0] == 40  # over


def test_the_same_frame_asked_twice_draws_nothing_new():
    f = EffectsFilter(CameraEffects(noise=5.0), seed=0)
    a = f.apply(_flat(100), 1.0)
    assert np.array_equal(f.apply(_flat(100), 1.0), a)


def test_motion_blur_is_zero_when_still_and_as_long_as_the_turn_during_the_exposure():
    img = np.zeros((4, 628, 3), dtype=np.uint8)
    img[:, 300] = 250
    still = EffectsFilter(CameraEffects(blur=0.1)).apply(img, 0.0, v=0.0, omega=0.0)
    assert np.array_equal(still, img)
    # 1 rad/s for 0.1 s = 0.1 rad = 0.1 * 628 / (2 pi) = 10.0 px: a box 10 px wide of 250 / 10
    moving = EffectsFilter(CameraEffects(blur=0.1)).apply(img, 0.0, v=0.0, omega=-1.0)
    row = moving[0, :, 0].astype(int)
    assert np.count_nonzero(row) == 10 and set(row[row > 0]) == {25}
    assert np.count_nonzero(motion_blur(img, 0.5)[0, :, 0]) == 1  # below a pixel: nothing


# ----------------------------------------------------------------------------- in the simulator

OFFICE_NODES = [(1.5, 1.5), (3.0, 1.55), (4.5, 1.6), (6.0, 1.5), (8.0, 1.4)]


def _kidnapped(seed: int):
    from sim.conditions import Stage
    from sim.robot import SimRobot
    from sim.world import World

    with World.from_spec("office") as world:
        robot = SimRobot(world, (1.5, 1.5, 0.0), seed=0)
        stage = Stage(robot, Conditions(kidnaps=(Kidnap(0.4),)), OFFICE_NODES, seed)
        robot.set_velocity(0.2, 0.0)
        poses, odom = [], []
        for _ in range(4):
            robot.step(0.2)
            stage.after_step()
            poses.append(robot.ground_truth_pose())
            odom.append(robot.odometry())
        free = world.is_free(*poses[-1][:2])
    return poses, odom, stage, free


def test_a_kidnapping_moves_the_true_pose_not_the_odometry():
    poses, odom, stage, free = _kidnapped(seed=5)
    (k,) = stage.kidnaps
    assert k["time"] == pytest.approx(0.4)
    before, after = poses[0], poses[1]  # after the steps ending at 0.2 s and at 0.4 s
    assert math.hypot(after[0] - before[0], after[1] - before[1]) >= KIDNAP_MIN_JUMP
    assert free
    # near a taught node (0.5 m) and not moving on its own
    assert min(math.hypot(after[0] - x, after[1] - y) for x, y in OFFICE_NODES) <= 0.5 + 1e-9
    # odometry: 0.2 s at <= 0.2 m/s per step, no jump of metres
    steps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(odom)]
    assert max(steps) <= 0.2 * 0.2 + 1e-3
    again, _, stage2, _ = _kidnapped(seed=5)
    assert stage2.kidnaps == stage.kidnaps and again[1] == after
    other = _kidnapped(seed=6)[2].kidnaps[0]["to"]
    assert other != k["to"]


def test_an_explicit_kidnap_pose_goes_there_and_one_in_a_wall_is_refused():
    from sim.conditions import Stage, check_kidnap_poses
    from sim.robot import SimRobot
    from sim.world import World

    with World.from_spec("office") as world:
        with pytest.raises(InputError, match="free pose"):
            # x = 0.02: inside the office's outer wall (sim/worlds/office.toml)
            check_kidnap_poses(world, Conditions(kidnaps=(Kidnap(1.0, (0.02, 4.0, 0.0)),)))
        robot = SimRobot(world, (1.5, 1.5, 0.0), seed=0)
        stage = Stage(robot, Conditions(kidnaps=(Kidnap(0.2, (6.0, 1.5, 1.0)),)), [], 0)
        robot.step(0.2)
        stage.after_step()
        x, y, th = robot.ground_truth_pose()
        assert (x, y, th) == pytest.approx((6.0, 1.5, 1.0), abs=1e-3)
        assert robot.odometry()[:2] == pytest.approx((0.0, 0.0), abs=1e-3)


def test_an_obstacle_is_in_the_repeat_world_only():
    from sim.world import World, resolve_spec

    teach = resolve_spec("office")
    cond = Conditions(obstacles=(Obstacle(3.0, 1.55, 0.3),))
    repeat = repeat_spec(teach, cond, (1.5, 1.5, 0.0), 0.25)
    assert len(repeat.cylinders) == len(teach.cylinders) + 1
    assert repeat.cylinders[-1].height == pytest.approx(1.2)
    with World(teach) as w0, World(repeat) as w1:
        assert w0.is_free(3.0, 1.55) and not w1.is_free(3.0, 1.55)
        assert w1.is_free(3.0, 0.6)  # 0.95 m off: 0.3 + 0.25 robot + grid margin < 0.95
    with pytest.raises(InputError, match="clear of the start pose"):
        repeat_spec(teach, Conditions(obstacles=(Obstacle(1.8, 1.5, 0.2),)), (1.5, 1.5, 0), 0.25)
    with pytest.raises(InputError, match="on the floor"):
        repeat_spec(teach, Conditions(obstacles=(Obstacle(30.0, 1.5, 0.2),)), (1.5, 1.5, 0), 0.25)


def _render(preset: str | None) -> np.ndarray:
    from sim.spec import parse_lighting
    from sim.world import World, resolve_spec

    spec = resolve_spec("office")
    if preset is not None:
        spec = dataclasses.replace(spec, light=parse_lighting(preset, spec.light))
    with World(spec) as w:
        return w.render_panorama(1.5, 1.5, 0.0).astype(np.float64)


def test_dusk_is_darker_and_low_sun_shades_the_floor_from_the_side():
    base, dusk, low = _render(None), _render("dusk"), _render("low_sun")
    sky = (base == 255).all(axis=2)  # the background is not lit
    lit = ~sky
    # Lambert: dusk's ambient + diffuse (0.22 + 0.15) is well under the default's (0.6 + 0.4)
    assert dusk[lit].mean() < 0.6 * base[lit].mean()
    # the floor (the bottom rows) faces up: lit by ambient + diffuse * cos(incidence):
    # default 0.6 + 0.4 * 0.89 = 0.96, low sun 0.32 + 0.85 * 0.17 = 0.46 (times its colour)
    floor = slice(-25, None)
    ratio_floor = low[floor].mean() / base[floor].mean()
    assert ratio_floor < 0.6
    # walls facing the sun get brighter than by default somewhere: not just a dimmer light
    cols = lit[:100].all(axis=0)
    gain = low[:100, cols].mean(axis=(0, 2)) / base[:100, cols].mean(axis=(0, 2))
    assert gain.max() > 1.1 and gain.max() > 1.5 * ratio_floor


@pytest.mark.slow
def test_a_goto_run_under_conditions_records_them(tmp_path):
    from sim.runs import GotoOptions, goto, teach_route

    m = tmp_path / "m.db"
    teach_route("office", "1.5,1.5;4.0,1.6", m, label_start="S0", label_end="E0")
    # carried 1 m on along the route at 4 s (robot time), so the run stays short
    cond = parse_conditions("dim", "4:3.4,1.6,0", ["2.75,0.9,0.15"], "noise=4,drop=0.1")
    res = goto(m, "E0", options=GotoOptions(conditions=cond, seed=2))
    d = res.to_json()
    assert d["conditions"] == {"lighting": "dim", "kidnaps": ["4:3.4,1.6,0"],
                               "obstacles": ["2.75,0.9,0.15"], "camera": "noise=4,drop=0.1"}
    assert res.false_success == (res.reached and not res.success)
    assert res.bumps >= 0
    # 2.5 m at <= 0.25 m/s takes > 4 s: the kidnapping happened, the trail jumps there
    (k,) = res.kidnaps
    assert k["time"] == pytest.approx(4.0, abs=0.21) and k["to"] == [3.4, 1.6, 0.0]
    i = next(i for i, p in enumerate(res.trail) if abs(p[0] - 3.4) < 0.02)
    before = res.trail[i - 1]
    assert math.hypot(3.4 - before[0], 1.6 - before[1]) > 0.5  # no drive does 0.5 m in a step
