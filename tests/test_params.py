"""The navigator's parameter groups: defaults build, out-of-range values are refused by name."""

from __future__ import annotations

import math

import pytest

from topo_nav.errors import InputError
from topo_nav.homing.drive import DriveParams
from topo_nav.nav.keyframe import CompareParams
from topo_nav.nav.localize import DescriptorParams, LocalizeParams
from topo_nav.nav.params import FollowParams, GoalParams, NavParams, RecoveryParams
from topo_nav.nav.teach import TeachParams


def test_defaults_and_the_calls_other_code_makes():
    p = NavParams()
    assert (p.dt, p.max_time, p.follow.cruise, p.recovery.lost_cycles) == (0.2, 900.0, 0.25, 8)
    assert NavParams(max_time=200.0).max_time == 200.0
    # cli.py builds it exactly so
    assert NavParams(compare=CompareParams(steer_method="hsvs")).compare.steer_method == "hsvs"
    assert p.drive == DriveParams(k_v=6.0, v_max=0.35)


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: NavParams(dt=0.0), "NavParams.dt to be a number > 0, got 0.0"),
        (lambda: NavParams(max_time=-1.0), "NavParams.max_time to be a number > 0"),
        (lambda: FollowParams(cruise=-0.1), "FollowParams.cruise to be a number > 0, got -0.1"),
        (lambda: FollowParams(smoothing=0.0), "FollowParams.smoothing to be a number in (0, 1]"),
        (lambda: FollowParams(smoothing=1.5), "FollowParams.smoothing"),
        (lambda: FollowParams(pass_cycles=0), "FollowParams.pass_cycles to be an integer >= 1"),
        (lambda: FollowParams(pass_cycles=2.0), "FollowParams.pass_cycles to be an integer"),
        (lambda: FollowParams(max_approach=4.0), "FollowParams.max_approach to be a number in"),
        (lambda: FollowParams(pass_along=math.nan), "FollowParams.pass_along to be a finite"),
        (lambda: FollowParams(pass_fraction=1.5), "FollowParams.pass_fraction"),
        (lambda: GoalParams(goal_error=0.0), "GoalParams.goal_error to be a number > 0, got 0.0"),
        (lambda: GoalParams(heading_tolerance=0.0), "GoalParams.heading_tolerance"),
        (lambda: GoalParams(settle_cycles=0), "GoalParams.settle_cycles to be an integer >= 1"),
        (lambda: GoalParams(dock_time=-1.0), "GoalParams.dock_time to be a number >= 0"),
        (lambda: GoalParams(max_checks=-1), "GoalParams.max_checks to be an integer >= 0"),
        (lambda: RecoveryParams(lost_cycles=0), "RecoveryParams.lost_cycles to be an integer >= 1"),
        (lambda: RecoveryParams(max_replans=True), "RecoveryParams.max_replans"),  # not a bool
        (lambda: RecoveryParams(back_off=0.0), "RecoveryParams.back_off to be a number > 0"),
        (lambda: RecoveryParams(yield_bearing=-0.1), "RecoveryParams.yield_bearing"),
        (lambda: RecoveryParams(bump_wait=math.inf), "RecoveryParams.bump_wait"),
        (lambda: LocalizeParams(shortlist=0), "LocalizeParams.shortlist to be an integer >= 1"),
        (lambda: LocalizeParams(min_confidence=1.5), "LocalizeParams.min_confidence"),
        (lambda: LocalizeParams(outlier_threshold=4.0), "LocalizeParams.outlier_threshold"),
        (lambda: DescriptorParams(bands=0), "DescriptorParams.bands to be an integer >= 1"),
        (lambda: DriveParams(omega_max=0.0), "DriveParams.omega_max to be a number > 0"),
        (lambda: TeachParams(closure_cost=-1.0), "TeachParams.closure_cost to be a number >= 0"),
        (lambda: TeachParams(keyframe_error=0.0), "TeachParams.keyframe_error"),
        (lambda: TeachParams(keyframe_inliers=10), "keyframe_inliers > compare.min_inliers"),
    ],
)
def test_out_of_range_values_are_refused_by_name(make, words):
    with pytest.raises(InputError) as err:
        make()
    assert words in str(err.value)
