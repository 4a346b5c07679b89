"""The navigator's parameters, in validated groups.

:class:`NavParams` holds the control period and the time budget, and one group per concern:

- :class:`FollowParams`: steering along the route and when a node counts as passed;
- :class:`GoalParams`: stopping at the goal, docking, the final heading alignment and the
  arrival check;
- :class:`RecoveryParams`: lost views, edge budgets, bumps, re-localization and re-planning;
- :class:`~topo_nav.nav.localize.LocalizeParams` (localization),
  :class:`~topo_nav.nav.keyframe.CompareParams` (how a view is compared with a keyframe) and
  :class:`~topo_nav.homing.drive.DriveParams` (turn-rate limit).

Every group is a frozen dataclass that rejects an out-of-range value where it is made
(:func:`topo_nav.checks.check_fields`, an ``InputError`` naming the field, the range and the
value). Why each default has the value it has -- the measurement that chose it, or "not
measured, a guess" -- is the table "Navigator parameters" in ``docs/teach.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

from topo_nav.checks import (
    ANGLE,
    COUNT,
    FINITE,
    FRACTION,
    NON_NEGATIVE,
    POSITIVE,
    POSITIVE_ANGLE,
    POSITIVE_COUNT,
    POSITIVE_FRACTION,
    checked,
)
from topo_nav.homing.drive import DriveParams
from topo_nav.homing.viewfeatures import VIEW_CONTRAST
from topo_nav.nav.keyframe import CompareParams
from topo_nav.nav.localize import LocalizeParams

__all__ = ["FollowParams", "GoalParams", "NavParams", "RecoveryParams"]


@dataclass(frozen=True)
@checked
class FollowParams:
    """Steering along the route, and when an intermediate node counts as passed.

    Attributes:
        cruise: forward speed between nodes [m/s].
        approach_gain: at the goal (and into a sharp corner), speed per unit of the
            scale-error measure [m/s].
        min_speed: least forward speed of the goal approach [m/s].
        k_heading: turn rate per radian of heading error against the desired heading [1/s].
        k_lateral: desired heading off the taught heading per unit of lateral error [rad].
            The lateral error is about ``y / L`` for an offset ``y`` at ``L`` before the node,
            so the drift closes with a time constant of about ``L / (k_lateral * cruise)``
            (2-4.7 s with the node 0.3-0.7 m ahead). 0.8 with ``max_approach`` 35 deg closed
            it faster, but lost two runs 0.6 and 25 deg reach (``docs/teach.md``, "The
            steering gain, tried and left out").
        max_approach: largest angle to the taught heading the lateral correction asks [rad].
        turn_in_place: above this heading error the robot only turns [rad].
        smoothing: weight of the newest (along, lateral) in their running mean (1 = none);
            also the weight of the newest offset while docking.
        lateral_clip: one cycle's lateral error is clipped to +-this before the running mean
            (a single bad homing vector must not steer).
        corner_angle: where the route turns by more than this at a node [rad] (the compass
            against it and against the next node differ by as much), the robot slows into
            the node as into the goal, ...
        corner_speed: ... down to this speed [m/s].
        pass_along: an intermediate node is passed when the along-route error is below this.
        pass_cycles: ... or when the next node has had more inliers for this many cycles.
        min_node_cycles: cycles on a node before its along-route error can pass it (and
            before the goal can be reached by its along-route error).
        pass_fraction: no node is passed (but for a lost view) before the robot has been
            commanded forward this fraction of the edge into it.
    """

    cruise: Annotated[float, POSITIVE, "m/s"] = 0.25
    approach_gain: Annotated[float, POSITIVE, "m/s per unit of error"] = 2.5
    min_speed: Annotated[float, NON_NEGATIVE, "m/s"] = 0.05
    k_heading: Annotated[float, POSITIVE, "1/s"] = 1.5
    k_lateral: Annotated[float, NON_NEGATIVE, "rad per unit of lateral error"] = 0.6
    max_approach: Annotated[float, ANGLE, "rad"] = math.radians(25.0)
    turn_in_place: Annotated[float, POSITIVE_ANGLE, "rad"] = math.radians(60.0)
    smoothing: Annotated[float, POSITIVE_FRACTION] = 0.3
    lateral_clip: Annotated[float, POSITIVE] = 1.0
    corner_angle: Annotated[float, ANGLE, "rad"] = math.radians(60.0)
    corner_speed: Annotated[float, NON_NEGATIVE, "m/s"] = 0.1
    pass_along: Annotated[float, FINITE] = 0.0
    pass_cycles: Annotated[int, POSITIVE_COUNT] = 2
    min_node_cycles: Annotated[int, COUNT] = 3
    pass_fraction: Annotated[float, FRACTION] = 0.5


@dataclass(frozen=True)
@checked
class GoalParams:
    """Stopping at the goal, docking, the final alignment and the arrival check.

    Attributes:
        goal_merge: an intermediate node less than this before the goal along the path is
            homed on as the goal [m] (a route's end keyframe is often a few centimetres past
            the last one: driven through at cruise speed, office at dim light stopped 0.32 m
            past). Off (0): at 0.15 m, tests/test_routes.py two_rooms_people stopped 2.5 m
            from its goal reporting "reached".
        goal_along: the goal is reached when the along-route error is below this ...
        goal_near_error: ... and the scale-error measure is, or was earlier on this approach,
            below this (within ~0.3 m).
        goal_error: the goal is reached below this scale error.
        settle_error: at the goal, a stalled error below this counts as reached ...
        settle_cycles: ... after this many cycles without improvement (also: docking ends
            after this many creeping cycles without progress).
        dock_offset: docking at the goal ends when the smoothed bearing-parallax offset
            (:attr:`~topo_nav.nav.keyframe.ViewComparison.offset`) is below this (~5 cm).
        dock_time: time budget of docking [s].
        dock_speed: forward or backward speed while docking [m/s].
        heading_tolerance: final heading alignment tolerance [rad].
        align_gain: turn rate per radian of compass error while aligning [1/s].
        check_radius: after aligning at the goal, the view is compared with every node up to
            this far from the goal along the map's edges [m] (loop closures count 0) ...
        check_min_distance: ... and a node more than this [m] from the goal that ...
        check_margin: ... whose scale error times this is below the goal's (and whose inliers
            are more than the goal's: ``arrival.check``) means the robot
            stopped at the wrong place (a look-alike view, a node passed early): re-plan from
            there, ...
        max_checks: ... at most this many times per run.
    """

    goal_along: Annotated[float, FINITE] = 0.0
    goal_merge: Annotated[float, NON_NEGATIVE, "m"] = 0.0
    goal_near_error: Annotated[float, POSITIVE] = 0.07
    goal_error: Annotated[float, POSITIVE] = 0.012
    settle_error: Annotated[float, POSITIVE] = 0.03
    settle_cycles: Annotated[int, POSITIVE_COUNT] = 15
    dock_offset: Annotated[float, POSITIVE, "typical feature distances"] = 0.025
    dock_time: Annotated[float, NON_NEGATIVE, "s"] = 15.0
    dock_speed: Annotated[float, POSITIVE, "m/s"] = 0.05
    check_radius: Annotated[float, NON_NEGATIVE, "m"] = 2.0
    check_min_distance: Annotated[float, NON_NEGATIVE, "m"] = 0.4
    check_margin: Annotated[float, POSITIVE] = 2.0
    max_checks: Annotated[int, COUNT] = 2
    heading_tolerance: Annotated[float, POSITIVE_ANGLE, "rad"] = math.radians(3.0)
    align_gain: Annotated[float, POSITIVE, "1/s"] = 1.5


@dataclass(frozen=True)
@checked
class RecoveryParams:
    """Lost views, edge budgets, bumps, re-localization and re-planning.

    Attributes:
        coast_cycles: cycles a lost robot keeps creeping on its last command at half speed
            before stopping.
        lost_cycles: cycles with too few inliers before re-localizing (also: the final
            alignment fails after this many).
        edge_time_per_m: time budget of an edge per metre of its cost [s/m] ...
        edge_time_min: ... plus this [s] (the budget of the first edge).
        max_replans: re-plans before giving up (each bump by a walking person is one, so
            generous; ``NavParams.max_time`` bounds the run).
        relocalize_attempts: a failed localization is retried this many more times after
            waiting ``relocalize_wait`` [s] (a person in front of the camera moves on).
        relocalize_wait: see ``relocalize_attempts`` [s].
        back_off: distance reversed after a bump ahead, before re-localizing [m].
        yield_bearing: a bump reported farther than this from straight ahead (side or back:
            somebody walked into the robot) only makes it stand still for ``yield_wait`` [s]
            and go on; only a bump ahead fails the edge [rad] -- or the ``max_yields + 1``-th
            such bump on one edge (a contact that stays: the robot rubs along furniture).
        yield_wait: see ``yield_bearing`` [s].
        max_yields: see ``yield_bearing``.
        bump_wait: time waited after backing off [s]; it grows by this much with every bump
            in a row without reaching a new node (a person pacing across the route), up to 3x.
        jump_angle: the view jumped (the robot was carried away: a kidnapping) when the
            compass against the node homed on moves by more than this beyond the turn
            commanded since the last view [rad] ...
        jump_inliers: ... while its inliers fall below this fraction of their running level
            (on a stronger view, when the next view agrees with the jump);
        collapse_fraction: ... or when the inliers stay below this fraction of their running
            level ...
        collapse_cycles: ... for this many views in a row (a person in front of the camera
            hides a sector, not most of the scene). Either way the robot stops and localizes
            globally (not near the node it homed on: it is elsewhere).
        scene_jump_angle: the robot was carried (a kidnapping) when its view, against its
            own last one a control period before, turned by more than this beyond the turn
            of its odometry (of its commands without odometry) [rad]: a glance at the
            robot's own last view, so look-alike places cannot hide it (warehouse:6 was
            carried among identical racks: against the node homed on, its compass moved 28
            deg and it went on to the look-alike of its goal). Between two frames the visual
            compass and the wheels agreed within 0.089 rad in 4,164 frames without a
            kidnapping, and differed by 0.44-2.9 rad at each of 6 kidnappings (docs/teach.md,
            "A kidnapping seen against the robot's own last view").
        static_change: after a bump ahead, less than this fraction of the pixels around the
            bump changed between any two of the pause's snapshots (2 s apart, then at its
            end): a static obstacle, not a person (a robot standing
            after a stop drifts 0.5 % in 2 s in the simulator; a person walking through a
            90 deg sector changes far more: not measured, a guess).
        detour: try one detour round a static obstacle on an edge (else only re-plan) ...
        detour_max_extra: ... unless a taught way round it is at most this much longer than
            the planned path [m] (taught routes are sure, a detour is blind).
        detour_angle: the detour turns this far away from the bump [rad] ...
        detour_side: ... drives this far [m], turns back, ...
        detour_pass: ... and drives this far past the obstacle [m] ...
        detour_speed: ... at this speed [m/s].
        blocked_wait: with no route left round a held edge, stand this long [s] and look
            again before stopping "blocked" (0: stop at once).
        detour_clearance: with a :class:`~topo_nav.nav.robot.FloorView`, a detour side is
            tried only where the free floor seen in the pause leaves this much [m] either side
            of its legs (about the robot's half width); 0: detours are blind.
    """

    coast_cycles: Annotated[int, COUNT] = 3
    lost_cycles: Annotated[int, POSITIVE_COUNT] = 8
    edge_time_per_m: Annotated[float, NON_NEGATIVE, "s/m"] = 20.0
    edge_time_min: Annotated[float, POSITIVE, "s"] = 30.0
    max_replans: Annotated[int, COUNT] = 30
    relocalize_attempts: Annotated[int, COUNT] = 3
    relocalize_wait: Annotated[float, NON_NEGATIVE, "s"] = 3.0
    back_off: Annotated[float, POSITIVE, "m"] = 0.3
    yield_bearing: Annotated[float, ANGLE, "rad"] = math.radians(60.0)
    yield_wait: Annotated[float, NON_NEGATIVE, "s"] = 1.0
    max_yields: Annotated[int, COUNT] = 3
    bump_wait: Annotated[float, NON_NEGATIVE, "s"] = 4.0
    jump_angle: Annotated[float, POSITIVE_ANGLE, "rad"] = 0.7
    jump_inliers: Annotated[float, POSITIVE_FRACTION] = 0.7
    collapse_fraction: Annotated[float, FRACTION] = 0.3
    collapse_cycles: Annotated[int, POSITIVE_COUNT] = 5
    scene_jump_angle: Annotated[float, POSITIVE_ANGLE, "rad"] = 0.35
    static_change: Annotated[float, FRACTION] = 0.05
    detour: bool = True
    detour_max_extra: Annotated[float, NON_NEGATIVE, "m"] = 5.0
    detour_angle: Annotated[float, POSITIVE_ANGLE, "rad"] = math.radians(70.0)
    detour_side: Annotated[float, NON_NEGATIVE, "m"] = 0.6
    detour_pass: Annotated[float, NON_NEGATIVE, "m"] = 1.0
    detour_speed: Annotated[float, POSITIVE, "m/s"] = 0.15
    detour_clearance: Annotated[float, NON_NEGATIVE, "m"] = 0.25
    blocked_wait: Annotated[float, NON_NEGATIVE, "s"] = 8.0


@dataclass(frozen=True)
@checked
class NavParams:
    """Everything the navigator is tuned by: the control period, the budget, the groups.

    Attributes:
        dt: control period [s] (robot time per cycle).
        max_time: total time budget [s] (robot time: the sum of ``dt``).
        match_exposure: before extracting features, when a view's mean grey level is more
            than 25 % off the keyframe's it is compared with (repeats under other light),
            scale its grey levels per sector to the keyframe's thumbnail turned by the node's
            last compass (:func:`~topo_nav.homing.features.exposure_matched_to`), else as a
            whole to its mean (the map's median while localizing;
            :func:`~topo_nav.homing.features.exposure_matched`).
        view_contrast: a view is extracted at this fraction of the keyframes' SIFT contrast
            threshold (:func:`~topo_nav.homing.viewfeatures.view_params`); its faint key points
            are kept when it is dim (:func:`~topo_nav.homing.viewfeatures.dim_view_features`):
            they are the keyframes' own, dimmed under other light.
        follow: steering and node passing.
        goal: goal stop, docking, alignment, arrival check.
        recovery: lost views, bumps, budgets, re-planning.
        compare: how views are compared with keyframes (law, vote threshold, min inliers).
        localize: localization thresholds.
        drive: the turn-rate limit (``omega_max``) of every command.
    """

    dt: Annotated[float, POSITIVE, "s"] = 0.2
    max_time: Annotated[float, POSITIVE, "s"] = 900.0
    match_exposure: bool = True
    view_contrast: Annotated[float, POSITIVE_FRACTION] = VIEW_CONTRAST
    follow: FollowParams = field(default_factory=FollowParams)
    goal: GoalParams = field(default_factory=GoalParams)
    recovery: RecoveryParams = field(default_factory=RecoveryParams)
    compare: CompareParams = field(default_factory=lambda: CompareParams(consensus=True))
    localize: LocalizeParams = field(default_factory=LocalizeParams)
    drive: DriveParams = field(default_factory=lambda: DriveParams(k_v=6.0, v_max=0.35))
