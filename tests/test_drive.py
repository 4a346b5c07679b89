from __future__ import annotations

import math

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.homing.drive import (
    DriveParams,
    Pose,
    arc,
    clip_command,
    drive_command,
    turn_and_drive,
    wheel_speeds,
)


def test_straight_ahead_drives_without_turning():
    v, omega = drive_command([0.2, 0.0], DriveParams(k_v=1.0, v_max=1.0))
    assert v == pytest.approx(0.2) and omega == 0.0


def test_home_to_the_left_turns_left_and_behind_turns_on_the_spot():
    v, omega = drive_command([0.1, 0.1])
    assert v > 0 and omega > 0
    v, omega = drive_command([-1.0, -0.01])  # behind, slightly right
    assert v == 0.0 and omega == pytest.approx(-DriveParams().omega_max)


def test_limits_and_zero():
    p = DriveParams(v_max=0.3)
    assert drive_command([100.0, 0.0], p)[0] == pytest.approx(0.3)
    assert drive_command([0.0, 0.0], p) == (0.0, 0.0)


def test_wheel_speeds_of_a_spin_and_a_straight_line():
    assert wheel_speeds(0.5, 0.0, 0.05, 0.3) == pytest.approx((10.0, 10.0))
    left, right = wheel_speeds(0.0, 1.0, 0.05, 0.3)
    assert left == pytest.approx(-3.0) and right == pytest.approx(3.0)


def test_bad_input():
    with pytest.raises(InputError, match=r"shape \(2,\)"):
        drive_command([1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="finite"):
        drive_command([np.nan, 0.0])
    with pytest.raises(InputError, match="v_max"):
        DriveParams(v_max=-1.0)


def test_turn_and_drive_known_answers():
    # 0.3 rad off: turn at 2 * 0.3 = 0.6 rad/s, drive at 0.25 * cos(0.3)
    assert turn_and_drive(0.3, 0.25, 2.0, math.radians(50)) == pytest.approx(
        (0.25 * math.cos(0.3), 0.6))
    # beyond turn_in_place: only turn, at the limit 1.5 rad/s (2 * 1.0 = 2 is clipped)
    assert turn_and_drive(1.0, 0.25, 2.0, math.radians(50), omega_max=1.5) == (0.0, 1.5)
    # no limit by default: the teach driver's unclipped turn rate
    assert turn_and_drive(-0.5, 0.25, 3.0, 1.0)[1] == pytest.approx(-1.5)
    # never backward, even with a threshold beyond 90 deg
    assert turn_and_drive(2.0, 0.25, 1.0, math.pi)[0] == 0.0


def test_clip_command_and_wheel_speeds_with_a_wheel_limit():
    assert clip_command(9.0, -5.0, 0.5, 2.0) == (0.5, -2.0)
    # v 0.5, omega 2 on wheels of r 0.05 and track 0.32: (0.5 -+ 0.32) / 0.05 = (3.6, 16.4),
    # both scaled by 12 / 16.4 so the faster is at the limit and the curvature stays
    left, right = wheel_speeds(0.5, 2.0, 0.05, 0.32, max_wheel_speed=12.0)
    assert right == pytest.approx(12.0) and left == pytest.approx(3.6 * 12.0 / 16.4)


def test_arc_is_exact_unicycle_motion():
    # a quarter circle of radius 1 from the origin heading +x ends at (1, 1) heading +y
    x, y, th = arc(Pose(0.0, 0.0, 0.0), math.pi / 2, math.pi / 2)
    assert (x, y, th) == pytest.approx((1.0, 1.0, math.pi / 2))
    assert arc((1.0, 2.0, math.pi), 0.5, 0.0) == pytest.approx((0.5, 2.0, math.pi))
    assert isinstance(arc((0.0, 0.0, 0.0), 1.0, 0.0), Pose)
