"""The odometry anchor: is the place the views call the goal where the wheels went?

Places that look alike defeat every check made of views: in random5 under low sun a robot lost
after ten bumps stood by the north wall, 9.3 m from the goal, and its view matched the goal's
keyframe better than any other node (40 inliers; the nearest rival 30), its compass "aligned"
while it faced the other way. It reported "reached". Wheel odometry, when the robot has it,
tells: the robot stood 1.7 m (straight-line, by odometry) from where it had been localized at
node 5, and the map's odometry puts the goal 8.6 m from node 5.

So the navigator keeps an *anchor*: the node it was first localized at and the odometry pose
there. An arrival is confirmed only when the straight-line distance the odometry went from the
anchor agrees with the one the map's odometry gives from the anchor node to the goal (both on
one route, one odometry frame), within :data:`SLACK` plus :data:`DRIFT` of the odometry path
since (what wheel odometry drifts). The distance, not the vector: the map's frame and the
robot's differ by an unknown rigid motion.

A kidnapping moves the robot without the wheels: the odometry no longer says where it is
relative to the anchor. The navigator cannot tell a kidnapping from a look-alike by views
alone, but it can tell how the view went: carried away, the robot's view of the node it follows
vanishes from one frame to the next (usable, then under :data:`VANISH` of its level), or
its compass jumps; lost among look-alikes, the views fade. After a vanished or jumped view the
next localization is a new anchor -- once (:data:`MAX_RESETS`): a kidnapping is rare, and a
robot whose view jumps again and again is lost among look-alikes, not carried off each time.
In that random5 run the compass jumped four times, each time against a look-alike, and the
last new anchor was the goal's look-alike itself. A new anchor where the old one puts it (one
route, the distances agreeing as for an arrival) is not counted: it is no jump. A robot
without odometry, or a goal on another route than the anchor, is not checked.

Until then the anchor is weighed at every node passed as well (:func:`pass_doubt`): a
kidnapping the views missed shows as nodes passed where the wheels never went. A vanished
view only makes the anchor suspect, since a robot that follows on after it never localizes
again to take a new one.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Literal

from topo_nav.nav.phases import JUMPED, Anchor, NavContext, NavState, Observation, Phase

__all__ = ["DRIFT", "MAX_RESETS", "SLACK", "VANISH", "arrival_doubt", "follow_up", "pass_doubt"]

#: Distance disagreement always allowed [m]: a localization can pick a node a few keyframes
#: from where the robot is and still follow on (the office kidnapped: re-localized at a node
#: 2 m from where it was set down, reached; the odometry said 7.8 m to the goal, the map 5.6);
#: the look-alikes this is for lie farther (random5: 1.7 m against 8.6).
SLACK = 2.5
#: ... plus this fraction of the odometry path driven since the anchor (wheel odometry drifts
#: a few per cent of the distance; bumps and detours slip).
DRIFT = 0.1
#: A view vanished when, unusable right after usable ones, it has less than this fraction of
#: their level (office kidnapped: 26 inliers, then 6).
VANISH = 0.5
#: Times in a run the anchor is let go or taken again (a vanished or jumped view, a pass doubted).
MAX_RESETS = 1


def _moved(a: Anchor, odo: tuple[float, float, float]) -> Anchor:
    x, y = float(odo[0]), float(odo[1])
    step = 0.0 if a.last is None else math.hypot(x - a.last[0], y - a.last[1])
    return replace(a, path=a.path + step, last=(x, y))


def _vanished(before: NavState, obs: Observation, ctx: NavContext) -> bool:
    """The first unusable view of the followed node, under :data:`VANISH` of the level."""
    if before.phase is not Phase.FOLLOW or before.lost or not before.path:
        return False
    view = obs.views.get(before.path[before.k])
    if view is None or view.usable:
        return False
    level = before.track.level
    return level >= ctx.params.compare.min_inliers and view.inliers < VANISH * level


def follow_up(before: NavState, after: NavState, obs: Observation, ctx: NavContext) -> NavState:
    """The anchor after one step from ``before`` to ``after``: the odometry path grows; a view
    that vanished or jumped makes it suspect (while the run's resets last); a localization with
    none, or with a suspect one, takes a new one, a reset unless it lies where the old one puts
    it."""
    if obs.odometry is None:
        return after
    a = _moved(after.anchor, obs.odometry)
    jumped = after.reason != before.reason and after.reason.startswith(JUMPED)
    if a.node is not None and a.resets < MAX_RESETS and (jumped or _vanished(before, obs, ctx)):
        a = replace(a, suspect=True)
    planned = before.phase in (Phase.LOCALIZE, Phase.RELOCALIZE) and after.path and (
        after.phase is Phase.FOLLOW)
    if planned and (a.node is None or a.suspect):
        # a new anchor where the old one puts it is no jump and is not counted: random:22
        # re-localized at its start node after a jump 1.6 s in, and when it was kidnapped at
        # 15 s the reset was spent; it docked at its goal again and again, "not at the goal"
        # by the start's anchor, and gave up 0.04 m from it
        new = after.path[0]
        moved = a.suspect and _gap(a, new, obs.odometry, ctx) != "agrees"
        a = Anchor(new, float(obs.odometry[0]), float(obs.odometry[1]), 0.0,
                   (float(obs.odometry[0]), float(obs.odometry[1])),
                   a.resets + int(moved))  # fmt: skip
    return replace(after, anchor=a)


def _gap(a: Anchor, node: int, odo: tuple[float, float, float] | None,
         ctx: NavContext) -> tuple[float, float] | Literal["agrees"] | None:  # fmt: skip
    """``(went, expected)`` [m] when the odometry ``odo`` from the anchor ``a`` disagrees with
    the map's from the anchor node to ``node``; ``"agrees"`` when they agree; None when nothing
    is checked (no odometry, no anchor, another route, a node without a pose)."""
    if odo is None or a.node is None:
        return None
    g, n = ctx.graph.nodes[node], ctx.graph.nodes[a.node]
    if g.get("route") is None or g.get("route") != n.get("route"):
        return None
    if any(k not in d for d in (g, n) for k in ("x", "y")):
        return None
    expected = math.hypot(g["x"] - n["x"], g["y"] - n["y"])
    went = math.hypot(float(odo[0]) - a.x, float(odo[1]) - a.y)
    if abs(went - expected) <= SLACK + DRIFT * a.path:
        return "agrees"
    return went, expected


def _doubt(s: NavState, node: int, obs: Observation, ctx: NavContext) -> tuple[float, float] | None:
    """``(went, expected)`` [m] when the odometry from the anchor disagrees with the map's from
    the anchor node to ``node``; None when they agree or nothing is checked (no odometry, no
    anchor, another route, a node without a pose)."""
    gap = _gap(s.anchor, node, obs.odometry, ctx)
    return gap if isinstance(gap, tuple) else None


def arrival_doubt(s: NavState, obs: Observation, ctx: NavContext) -> str | None:
    """Why the odometry doubts an arrival at the goal, or None (consistent, or not checked)."""
    d = _doubt(s, ctx.goal, obs, ctx)
    if d is None:
        return None
    return (f"not at the goal: {d[0]:.1f} m from node {s.anchor.node} by odometry, "
            f"{d[1]:.1f} m by the map")  # fmt: skip


def pass_doubt(s: NavState, node: int, obs: Observation, ctx: NavContext) -> NavState | None:
    """The state after passing ``node`` where the wheels never went, or None (consistent, not
    checked, or the anchor already let go :data:`MAX_RESETS` times: then it may itself be a
    look-alike's, and only arrivals are checked against it).

    A kidnapping the views did not notice: random5, carried 2.2 m at 15 s, went on
    "following" nodes 19-25 among look-alikes (12-49 inliers) while it drove north, away
    from them; at node 25 it met the north wall, held the edge and ended "blocked". Now, at
    node 22: 2.2 m from node 1 by odometry, 5.2 m by the map. The anchor is let go, the
    reason set: the caller fails the edge and localizes globally."""
    a = s.anchor
    if a.resets >= MAX_RESETS:
        return None
    d = _doubt(s, node, obs, ctx)
    if d is None:
        return None
    why = f"passed node {node} {d[0]:.1f} m from node {a.node} by odometry, {d[1]:.1f} m by the map"
    return replace(s, anchor=Anchor(resets=a.resets + 1), reason=why)
