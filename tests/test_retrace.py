"""Going back by odometry to where the view was good (topo_nav.nav.retrace), with made-up
states and views; the map and helpers are those of ``tests/test_steps.py``.

The expected commands are derived from the drive law (turn at k_heading 1.5 x the heading
error, clipped to omega_max 1.5 rad/s; on the spot above turn_in_place 60 deg; else drive at
the approach speed 0.15 m/s x cos(error)).
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest
from test_steps import P, _ctx, _following, _view

from topo_nav.nav import phases as ph
from topo_nav.nav import retrace
from topo_nav.nav.phases import NavState, Observation, Phase, Track
from topo_nav.nav.steps import step


def _odo(x: float, y: float, theta: float = 0.0, **views) -> Observation:
    return Observation({int(k[1:]): v for k, v in views.items()}, odometry=(x, y, theta))


def test_the_good_place_is_where_the_node_followed_was_seen_best():
    s = _following(k=1, track=Track(level=60.0, cycles=5))  # homing on node 2
    s1 = retrace.keep_good(s, s, _odo(1.0, 0.0, v2=_view(50)))
    assert s1.good == (1.0, 0.0) and s1.good_view == (2, 50)
    # a weaker view of the same node further on keeps the place; a stronger one moves it
    s2 = retrace.keep_good(s1, s1, _odo(1.2, 0.0, v2=_view(40)))
    assert s2.good == (1.0, 0.0)
    s3 = retrace.keep_good(s2, s2, _odo(1.3, 0.0, v2=_view(70)))
    assert s3.good == (1.3, 0.0) and s3.good_view == (2, 70)
    # an unusable view never; the next node's first usable view replaces the place, weak
    # as it is (homing on it, the robot is where it was seen)
    assert retrace.keep_good(s3, s3, _odo(1.5, 0.0, v2=_view(5))).good == (1.3, 0.0)
    on3 = replace(s3, k=2)
    assert retrace.keep_good(on3, on3, _odo(1.6, 0.0, v3=_view(20))).good_view == (3, 20)
    # without odometry, or not following: nothing kept
    assert retrace.keep_good(s, s, Observation({2: _view(50)})).good is None
    loc = NavState(phase=Phase.LOCALIZE)
    assert retrace.keep_good(loc, loc, _odo(1.0, 0.0, v2=_view(50))).good is None


def test_a_failed_localization_goes_back_once_when_the_place_is_in_reach():
    ctx = _ctx()
    over = NavState(phase=Phase.LOCALIZE, attempt=ph.LOCALIZE_ATTEMPTS, last_target=2,
                    good=(1.0, 0.0))  # fmt: skip
    # 0.8 m away: back there, once
    s, cmd = step(over, _odo(1.8, 0.0), ctx)
    assert s.phase is Phase.RETRACE and s.retraced == 1 and cmd.v == 0.0
    # gone back already: wait and localize again as before (relocalize_attempts left)
    s2, _ = step(replace(over, retraced=1), _odo(1.8, 0.0), ctx)
    assert s2.phase is Phase.WAIT
    # 0.1 m (< NEAREST 0.15: there already) or 3.5 m (> FARTHEST 3: the odometry went too
    # far for the place to be it) or no odometry: as before
    for obs in (_odo(1.1, 0.0), _odo(4.5, 0.0), Observation()):
        assert step(over, obs, ctx)[0].phase is Phase.WAIT
    # the last retry failed with the place in reach: back there rather than "not localized"
    last = replace(over, retries=P.recovery.relocalize_attempts)
    assert step(last, _odo(1.8, 0.0), ctx)[0].phase is Phase.RETRACE
    assert step(replace(last, retraced=1), _odo(1.8, 0.0), ctx)[0].reason == "not localized"


def test_a_retrace_drives_to_the_place_by_odometry_and_relocalizes_there():
    ctx = _ctx()
    s = NavState(phase=Phase.RETRACE, last_target=2, good=(1.0, 0.0), retraced=1)
    # the place straight behind (heading 0, the place at -x): a turn on the spot (either
    # way) at the clipped 1.5 rad/s (pi > 60 deg), no drive
    s1, cmd = step(s, _odo(2.0, 0.0, 0.0), ctx)
    assert s1.phase is Phase.RETRACE and cmd.v == 0.0 and abs(cmd.omega) == pytest.approx(1.5)
    # facing it 0.2 rad off: drive 0.15 cos(0.2), turn 1.5 x 0.2 (place at bearing -0.2)
    th = math.pi + 0.2
    _, cmd = step(s, _odo(2.0, 0.0, th), ctx)
    assert cmd.v == pytest.approx(0.15 * math.cos(0.2)) and cmd.omega == pytest.approx(-0.3)
    # within ARRIVED 0.05 m: re-localize near the last target
    s2, cmd = step(s, _odo(1.04, 0.0, th), ctx)
    assert s2.phase is Phase.RELOCALIZE and s2.attempt == 0 and cmd.v == 0.0
    # a bump on the way fails the retrace (back off, then localize globally)
    s3, _ = step(s, Observation(collided=True, bump_bearing=0.0, odometry=(2.0, 0.0, th)), ctx)
    assert s3.phase is Phase.BACK_OFF and s3.last_target is None
