"""The goal's last decimetres by odometry, through views too weak to steer by.

Under low sun the views of a plain room's last keyframes fall to 5-8 inliers while the robot
is still 0.3 m from the goal: too few to steer by (``compare.min_inliers`` 12), and the run
went into re-localization next to its goal, where look-alikes 7 m away matched as well
(plain:3 in low sun, "not localized" 0.73 m off). Yet a few decimetres earlier the robot
saw the node before the goal clearly, and the map's odometry says where the goal lies from
that node.

So while following, the navigator keeps a *fix* (``NavState.fix``, by :func:`keep_fix`): the
odometry pose where the node it homes on was seen nearest (the smallest scale error of a usable
view; the scale error vanishes at the keyframe, the paper's premise), and that keyframe's
heading in the odometry frame (the odometry heading less the view's compass). Only a fix whose
error fell below ``settle_error`` (what the goal stop takes as settled there) counts, and never
one of the goal itself. When the view of the node followed is lost and the goal lies within
:data:`CARRY` of the fix's node along the path, by the map's odometry (one route, one odometry
frame), the robot drives on by its wheels to where the map puts the goal (:func:`toward_goal`),
at the approach speed; a usable view on the way takes over again. There it aligns: by the
odometry heading through lost views, and only a view of the goal that agrees (at least half
``min_inliers``, its compass within the tolerance: ``arrival._weakly_aligned``) confirms the
arrival, then the arrival check and the odometry anchor judge it as any other. No view of the
goal there: the alignment fails, as before.

What it leaves alone: a robot without odometry, a fix from an earlier plan (a re-plan drops it,
and a jumped view fails into one), a goal farther than :data:`CARRY` along the path or over a
loop closure, a cycle whose goal view is usable (it steers), and the rest of the route (a lost
view there coasts and fails as before: only at the goal is there a place the odometry can
end at). After a view that vanished (``anchor.VANISH``: perhaps carried away, and then the
odometry no longer says where the robot is) the drive goes on only through views that still
match weakly, at least half ``min_inliers``: plain:3's last views under low sun fell from 13
inliers to 5, then 6-11; a kidnapped robot's fall to a few random matches. A kidnapping there
that left such views would drive the robot to where the goal would have been, where no view of
the goal agrees with the odometry's heading: the alignment fails, as before.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav import steering
from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.phases import NavContext, NavState, Observation, Phase
from topo_nav.nav.stepkit import Step, act, at_goal, drive_cycles, drive_to, fail, path_cost

__all__ = ["ARRIVED", "CARRY", "goal_place", "heading_off", "keep_fix", "toward_goal"]

#: The goal at most this far [m] from the fix's node (the map's odometry): about two keyframe
#: spacings where the view changes fast, so the odometry's heading error (a degree or two from
#: the compass) moves the end by a few centimetres.
CARRY = 0.6
#: The drive ends this near [m] the place.
ARRIVED = 0.03


def keep_fix(before: NavState, after: NavState, obs: Observation, ctx: NavContext) -> NavState:
    """``after`` with ``fix`` at the odometry pose when ``before`` followed a node other than
    the goal whose view is usable and nearer (by the scale error) than any of that node so far;
    unchanged without odometry, outside ``FOLLOW``, or across a re-plan. The goal's own views
    make no fix: whether the robot is at the goal is what the goal stop, docking and the
    arrival check decide (under low sun plain:3's goal view had a scale error of 0.022 0.3 m
    short of it)."""
    if obs.odometry is None or before.phase is not Phase.FOLLOW or not before.path:
        return after
    if after.path != before.path or after.replans != before.replans:
        return after
    node = before.path[before.k]
    view = obs.views.get(node)
    if node == ctx.goal or view is None or not view.usable:
        return after
    if after.fix is not None and after.fix[0] == node and view.error >= after.fix[4]:
        return after
    x, y, theta = (float(v) for v in obs.odometry)
    compass = steering.heading_now(view.rotation, before.omega, obs.latency,
                                  obs.turned)  # carried to now
    heading = float(wrap_angle(theta - compass))  # the keyframe's, in the odometry frame
    return replace(after, fix=(node, x, y, heading, float(view.error)))


def goal_place(s: NavState, obs: Observation, ctx: NavContext) -> tuple[float, float, float] | None:
    """The goal's pose (x, y, theta) in the robot's odometry frame by the fix, or None: no
    odometry or fix, the fix not near its node (its scale error not below ``settle_error``,
    times the scene's error factor), its node neither the one homed on nor the one before,
    the path from it to the goal longer than :data:`CARRY` or over anything but route edges,
    the goal on another route or without an odometry pose."""
    if obs.odometry is None or s.fix is None or not s.path:
        return None
    node, x, y, heading, error = s.fix
    if error >= ctx.params.goal.settle_error * ctx.scale.error_factor:
        return None  # never near the node: where the robot saw it says little of where it is
    if node not in s.path[max(0, s.k - 1) : s.k + 1]:
        return None
    rest = s.path[s.path.index(node) :]
    if rest[-1] != ctx.goal or path_cost(ctx, rest) > CARRY or any(
        ctx.edge(a, b).get("kind") != "route" for a, b in itertools.pairwise(rest)
    ):
        return None  # farther along the path than straight (a hairpin), or over a closure
    g, n = ctx.graph.nodes[ctx.goal], ctx.graph.nodes[node]
    if g.get("route") is None or g.get("route") != n.get("route"):
        return None
    if any(k not in d for d in (g, n) for k in ("x", "y", "theta")):
        return None
    dx, dy = float(g["x"]) - float(n["x"]), float(g["y"]) - float(n["y"])
    phi = heading - float(n["theta"])  # the map's odometry frame to the robot's
    c, sn = math.cos(phi), math.sin(phi)
    return (x + c * dx - sn * dy, y + sn * dx + c * dy, float(wrap_angle(float(g["theta"]) + phi)))


def heading_off(s: NavState, obs: Observation, ctx: NavContext) -> float | None:
    """The robot's heading less the goal's [rad] by odometry (:func:`goal_place`), or None."""
    place, odo = goal_place(s, obs, ctx), obs.odometry
    if place is None or odo is None:
        return None
    return float(wrap_angle(float(odo[2]) - place[2]))


def _faded(obs: Observation, ctx: NavContext) -> bool:
    """A view of the nodes looked at still matches weakly: at least half ``min_inliers``."""
    weak = 0.5 * ctx.params.compare.min_inliers
    return any(v.inliers >= weak for v in obs.views.values())


def toward_goal(
    s: NavState, obs: Observation, ctx: NavContext, view: ViewComparison
) -> Step | None:
    """One cycle of a lost view while following (``s.lost`` counts it): drive by odometry to
    the goal's place (:func:`goal_place`), and there align; None where the rule does not
    apply (then the view coasts and fails as before). A bump on the way backs off and
    re-plans, near the node homed on (:func:`~topo_nav.nav.stepkit.fail`)."""
    place = goal_place(s, obs, ctx)
    if place is None or s.lost > drive_cycles(ctx, CARRY):
        return None
    goal_view = obs.views.get(ctx.goal)
    if goal_view is not None and goal_view.usable:
        return None  # the goal's own view steers (the node before is passed on its lost view)
    if s.anchor.suspect and not _faded(obs, ctx):
        return None  # the view vanished and stays gone: perhaps carried away, not dimmed
    odo = obs.odometry
    assert odo is not None and s.fix is not None  # goal_place checked both
    if math.hypot(odo[0] - s.fix[1], odo[1] - s.fix[2]) > 2.0 * CARRY:
        return None  # the wheels went elsewhere since the fix
    if obs.collided:
        return fail(s, obs, ctx, f"bumped on the way to node {ctx.goal} by odometry")
    if math.hypot(place[0] - float(odo[0]), place[1] - float(odo[1])) < ARRIVED:
        # there: turn to the goal's heading by the odometry, which a view of the goal confirms
        left = float(wrap_angle(float(odo[2]) - place[2]))
        return replace(at_goal(s, ctx), phase=Phase.ALIGN, turn_left=left, omega=0.0), None
    v, omega = drive_to(ctx, odo, place[0], place[1])
    track = replace(s.track, driven=s.track.driven + max(v, 0.0) * ctx.params.dt)
    return act(s, ctx, "carry", ctx.goal, view, v, omega, track=track)
