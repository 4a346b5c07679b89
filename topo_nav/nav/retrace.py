"""Going back to where the view was good: the last resort before "not localized".

A robot that loses its view and cannot localize where it stands (a wall a few decimetres away
fills half the panorama; sunlit plain walls show no key points) has one thing left that says
where it saw well: its wheels. Following, the navigator keeps the odometry position where it
saw the node it homed on best (``NavState.good``, by :func:`keep_good`): near the node's place,
or, homing on its next node, where that one's view came up. When a
global localization ends without a node, the robot drives back there by odometry
(``RETRACE``, at the approach speed, turning on the spot first when it points away) and
localizes again -- once a run (:data:`MAX_RETRACES`): a place that loses the view each time
it is driven through would be driven through again.

random3 with an obstacle beside its corner node 4: the robot drove on past the node, 0.35 m
towards the south wall (views against node 4 fall from 87 inliers to 8 over those 0.35 m),
lost the view there, turned a full circle seeing nothing, and the run ended "not localized"
4.4 m from the goal.

Without odometry there is nothing to go back by, and nothing changes. The place is an
odometry position: a kidnapping since would send the robot a displacement, not a place; the
rule is skipped when the place is farther than :data:`FARTHEST` (or nearer than
:data:`NEAREST`, where the robot is already).
"""

from __future__ import annotations

import math
from dataclasses import replace

from topo_nav.nav import phases as ph
from topo_nav.nav.phases import NavContext, NavState, Observation, Phase
from topo_nav.nav.sequence import Belief
from topo_nav.nav.stepkit import Step, act, drive_cycles, drive_to, fail

__all__ = ["ARRIVED", "FARTHEST", "MAX_RETRACES", "NEAREST", "begin", "keep_good", "retrace"]

#: Times in a run the robot goes back.
MAX_RETRACES = 1
#: Nearer than this [m] the robot is where it saw well already ...
NEAREST = 0.15
#: ... farther, the odometry has gone too far (kidnapped, slipped) for the place to be it.
FARTHEST = 3.0
#: The retrace ends this near [m] the place.
ARRIVED = 0.05


def keep_good(before: NavState, after: NavState, obs: Observation) -> NavState:
    """``after`` with ``good`` at the odometry position when ``before`` followed a node and
    its view is usable and the best of that node so far (or of a node followed since)."""
    if obs.odometry is None or before.phase is not Phase.FOLLOW or not before.path:
        return after
    node = before.path[before.k]
    view = obs.views.get(node)
    if view is None or not view.usable:
        return after
    last, inliers = after.good_view
    if node == last and view.inliers < inliers:
        return after
    return replace(after, good=(float(obs.odometry[0]), float(obs.odometry[1])),
                   good_view=(node, view.inliers))  # fmt: skip


def begin(s: NavState, obs: Observation) -> NavState | None:
    """The state going back to ``s.good``, or None (no place, no odometry, already gone back
    :data:`MAX_RETRACES` times, or the place nearer than :data:`NEAREST` or farther than
    :data:`FARTHEST`)."""
    if s.good is None or obs.odometry is None or s.retraced >= MAX_RETRACES:
        return None
    d = math.hypot(s.good[0] - obs.odometry[0], s.good[1] - obs.odometry[1])
    if not NEAREST <= d <= FARTHEST:
        return None
    return replace(s, phase=Phase.RETRACE, retraced=s.retraced + 1, count=0)


def retrace(s: NavState, obs: Observation, ctx: NavContext) -> Step:
    """One cycle driving back to ``s.good`` by odometry; there (or out of cycles, or without
    odometry): localize again, afresh (near the last target first)."""
    if obs.collided:
        return fail(s, obs, ctx, "bumped while going back", near=False)
    odo = obs.odometry
    done = odo is None or s.good is None or s.count >= drive_cycles(ctx, FARTHEST)
    if not done:
        dx, dy = s.good[0] - odo[0], s.good[1] - odo[1]
        done = math.hypot(dx, dy) < ARRIVED
    if done:  # near the node seen there first, as after any failure
        phase = Phase.RELOCALIZE if s.last_target is not None else Phase.LOCALIZE
        return replace(s, phase=phase, attempt=0, count=0, sequence=Belief()), ph.STOP
    v, omega = drive_to(ctx, odo, *s.good)
    return act(s, ctx, "retrace", None, None, v, omega, count=s.count + 1)
