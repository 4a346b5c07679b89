from __future__ import annotations

import numpy as np
import pytest

from topo_nav.errors import InputError
from topo_nav.homing.drive import DriveParams, drive_command, wheel_speeds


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
