"""The navigator's state machine: its phases, its state, what it sees and what it commands.

Values only (frozen dataclasses and an enum); the pure step functions over them are in
:mod:`topo_nav.nav.steps`, the loop that looks and acts is :class:`topo_nav.nav.navigate.Navigator`.

Phases (:class:`Phase`) and their transitions:

- ``LOCALIZE``: global appearance-only localization, up to :data:`LOCALIZE_ATTEMPTS` looks;
  between them the robot homes slowly on the best candidate when its view is usable (off the
  route, after a kidnapping, inliers grow as it nears a node), else turns a little.
  Localized -> plan -> ``FOLLOW``; not -> ``RETRACE`` the first time, when there is a place
  to go back to (:mod:`topo_nav.nav.retrace`); else ``WAIT`` while ``relocalize_attempts``
  remain (and time), else ``FAILED`` ("not localized").
- ``RETRACE``: drive by wheel odometry back to where the node followed last was seen best
  -> ``RELOCALIZE`` (``LOCALIZE`` without a last target); a bump fails.
- ``WAIT``: stand still ``relocalize_wait`` (a person in front of the camera moves on) ->
  ``LOCALIZE``.
- ``RELOCALIZE``: after a failure, the node near the last one homed on (within 3 hops) whose
  keyframe matches best, unless the same look's global localization finds one beyond them
  that matches clearly better (a kidnapping whose view faded) -> plan -> ``FOLLOW``, or none
  -> ``LOCALIZE``.
- ``FOLLOW``: home along the planned path node by node (recorded as 'follow', and 'converge' on
  the goal); a node is passed by :func:`~topo_nav.nav.steering.node_passed` or at once across a
  loop closure; a view with too few inliers coasts at half speed for ``coast_cycles`` (recorded
  as 'lost'), ``lost_cycles`` of them fail; a few decimetres from the goal it drives on to the
  goal's place by odometry instead (recorded as 'carry', :mod:`topo_nav.nav.carry`). The goal
  stop -> ``DOCK`` (bearing steering) or ``ALIGN``; a bump from the side -> ``YIELD``; a bump
  ahead or the edge over its budget blocks the edge and fails; out of time fails. A view that
  jumps (the compass moves far beyond the turn commanded while the inliers fall, or on a strong
  view and the next view agrees, or the inliers collapse: the robot was carried away) fails too,
  and localization starts again globally (a stale frame, the same image again, is not judged).
- ``YIELD``: stand still ``yield_wait`` -> ``FOLLOW``.
- ``BACK_OFF``: (after any failure whose last step bumped) reverse ``back_off`` away from the
  bump, the other way once if still touching -> ``PAUSE``.
- ``PAUSE``: stand still ``bump_wait`` x bumps in a row (up to 3x) -> re-plan. After a bump
  ahead on an edge, snapshots of the sector of the bump, 0.2 s and 2.2 s into the pause
  (``SNAPSHOT_CYCLES``) and in its last cycle, tell a static obstacle (nothing changed
  between any two in a row) from a person (who moved):
  a static one holds the edge blocked while the robot localizes near it
  (``stepkit.HELD_NEAR``), and the robot tries one
  ``DETOUR`` round it; a person's edge may be unblocked again when no other way is left.
  With a :class:`~topo_nav.nav.robot.FloorView`, the last snapshot also sees the free floor
  (:mod:`topo_nav.nav.floor`), and the floor seen on the way (:mod:`topo_nav.nav.trail`)
  what stands in the camera's blind zone: a side without room for the detour's legs is not
  tried (``bumps.side_room``), then both at 45 deg (``bumps.first_sides``), and with no room
  on any the robot re-plans at once.
- ``DETOUR``: turn ``detour_angle`` (or 45 deg) away from the bump, drive ``detour_side`` (as far
  aside), turn back, drive
  ``detour_pass``, then home on the same node again; a bump on the way ends the detour, and
  after its back-off and pause the robot tries the other side once, from where the commands
  put it (``bumps.other_side``); a bump there too ends it (and, with the edge held and no
  other route, the run: "blocked").
- ``RECHECK``: no route left round a held edge: before stopping "blocked", stand
  ``blocked_wait`` and compare the view all round at its start and end; something moved (a
  person who stood still through the pause, taken for a static obstacle) -> the held edges are
  let go, once a run, and the robot re-plans; nothing moved -> "blocked".
- ``DOCK``: close the last centimetres by the bearing-parallax offset -> ``ALIGN``.
- ``ALIGN``: turn on the spot by the compass (before a usable view, by the goal's heading by
  odometry where :mod:`topo_nav.nav.carry` knows it) -> ``CHECK``; lost -> fails.
- ``CHECK``: the arrival check: a rival node matching clearly better than the goal (in this
  view, and on average while aligning) fails ("not at the goal"),
  and re-localization starts near it; else ``DONE``.
- ``DONE`` (reached) and ``FAILED`` end the run.

A failure (a value: :func:`topo_nav.nav.steps.fail`, never an exception) stops the robot,
backs off if the last step bumped, then re-plans: ``replans + 1``, give up beyond
``max_replans`` or out of time, else ``RELOCALIZE`` (or ``LOCALIZE`` without a last target, or
after a jump).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import networkx as nx
import numpy as np

from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.floor import FreeFloor
from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.params import NavParams
from topo_nav.nav.scene import SceneScale
from topo_nav.nav.sequence import Belief

__all__ = [
    "LOCALIZE_ATTEMPTS",
    "Command",
    "DetourPlan",
    "Look",
    "NavContext",
    "NavState",
    "Observation",
    "Phase",
    "Seen",
    "Track",
]

#: Global localization looks per round before waiting and retrying.
LOCALIZE_ATTEMPTS = 12
#: Turn rate between failed localization looks [rad/s] (another part of the scene).
LOCALIZE_TURN = 0.5
#: Views in a row whose largest scale error the goal stop on ``goal_error`` weighs: one view
#: can be luck where the features are far (field3 in low sun: 0.0036 at 0.46 m from the goal,
#: a false success; the error per metre there is 0.05). The settling, and the best error
#: that says the robot has been near, weigh pairs too (field:4 in low sun settled on one view
#: of 0.0066, 0.7 m short: a false success; with pairs reached 0.08 m off). The stop behind
#: the goal weighs the view it is on alone: 0.3 m past the office goal the error swings
#: 0.05-0.2 from view to view, and weighing pairs there too the robot stopped 0.80 m past.
GOAL_VIEWS = 2
#: Speed of homing on the best candidate between failed localization looks [m/s].
APPROACH_SPEED = 0.15
#: Hops from the last node homed on within which re-localization looks first.
RELOCALIZE_HOPS = 3
#: Pause cycles at which the first two snapshots of a bump's sector are taken (the third in
#: the pause's last cycle): the robot rolls on
#: ~1 cm in the first cycle after a stop (2.6 % of the sector changes), then stands (0.0-0.4 %
#: per cycle, 0.5 % over 2 s; two_rooms, SimRobot).
SNAPSHOT_CYCLES = (1, 11)
#: Backing-off speed after a bump [m/s].
BACK_OFF_SPEED = 0.15


@dataclass(frozen=True)
class DetourPlan:
    """A detour's legs, blind (by the commands, not the views).

    Attributes:
        side: +1 round the obstacle's left, -1 its right.
        legs: ``(v [m/s], omega [rad/s], cycles)`` each: turn aside, drive, turn back, pass.
    """

    side: float = 1.0
    legs: tuple[tuple[float, float, int], ...] = ()


class Phase(enum.Enum):
    """What the navigator is doing (see the module docstring for the transitions)."""

    LOCALIZE = "localize"
    WAIT = "wait"
    RETRACE = "retrace"
    RELOCALIZE = "relocalize"
    FOLLOW = "follow"
    YIELD = "yield"
    BACK_OFF = "back_off"
    PAUSE = "pause"
    DETOUR = "detour"
    RECHECK = "recheck"
    DOCK = "dock"
    ALIGN = "align"
    CHECK = "check"
    DONE = "done"
    FAILED = "failed"

    @property
    def terminal(self) -> bool:
        """The run is over."""
        return self in (Phase.DONE, Phase.FAILED)


@dataclass(frozen=True)
class Track:
    """Running means of the along-route and lateral errors against the node homed on.

    Attributes:
        along: smoothed along-route component of the direction to the node (inf before the
            first view).
        lateral: smoothed lateral component, > 0 = the route is to the left.
        cycles: views of the node folded in.
        ahead: consecutive cycles in which the next node had more inliers.
        driven: distance commanded forward while homing on this node [m].
        compass: the compass against this node expected now: the last view's, plus the turns
            commanded since [rad]; None before the first view.
        level: running mean of the inliers against this node (0 before the first view).
        collapsed: consecutive views with inliers below ``collapse_fraction`` of ``level``.
        last_error: the scale error of the last view (inf before the first): the goal's stops
            weigh the larger of two views in a row (:data:`GOAL_VIEWS`) ...
        next_error: ... and the last view's error against the next node, which becomes its
            ``last_error`` when the node is passed (inf: none usable).
        suspect: the expected compass before a strong view's compass jumped away from it
            (turned with the commands, like ``compass``), None if the last view did not: a
            second view that agrees with the jump confirms it (:meth:`jumped`).
        lost_pass: the node before was passed on a lost view: this one is not, until the
            robot has driven half as far as the other rules ask
            (:func:`~topo_nav.nav.steering.node_passed`).
        from_pass: homing on this node began where the node before was passed (not at a
            localization or after a detour): the edge's length says how far it is.
        lag: how far short of the node before the robot is estimated to have been when it
            passed it [m] (:func:`~topo_nav.nav.stepkit.carried_lag`): the pass rules of this
            node wait that much longer.
    """

    along: float = math.inf
    lateral: float = 0.0
    cycles: int = 0
    ahead: int = 0
    driven: float = 0.0
    compass: float | None = None
    level: float = 0.0
    collapsed: int = 0
    last_error: float = math.inf
    next_error: float = math.inf
    lost_pass: bool = False
    suspect: float | None = None
    from_pass: bool = False
    lag: float = 0.0

    def next_node(self, lost_pass: bool = False, lag: float = 0.0) -> Track:
        """The track of the next node: the lateral error carries over (same route), and the
        last view's error against it (it was the next node) is its last error; ``lost_pass``:
        this node was passed on a lost view; ``lag``: this far short of it [m]."""
        return Track(lateral=self.lateral, last_error=self.next_error, lost_pass=lost_pass,
                     from_pass=True, lag=lag)  # fmt: skip

    def turned(self, omega: float, dt: float) -> Track:
        """The expected compass after turning at ``omega`` [rad/s] for ``dt`` [s]."""
        if self.compass is None:
            return self
        suspect = None if self.suspect is None else float(wrap_angle(self.suspect + omega * dt))
        return replace(self, compass=float(wrap_angle(self.compass + omega * dt)),
                       suspect=suspect)  # fmt: skip

    def jumped(self, cmp: ViewComparison, params: NavParams) -> tuple[Track, bool]:
        """Fold a usable view into the inlier level and the expected compass; whether the
        view jumped (see :class:`~topo_nav.nav.params.RecoveryParams` ``jump_angle``): the
        robot was carried away.

        A jump on a weak view counts at once. On a strong view (a glitch of the vote must not
        count) it counts when the next view agrees with it: within half ``jump_angle`` of
        the jumped compass and still ``jump_angle`` from the one expected before. random3 was
        kidnapped to a place from which the node it homed on matched better than before (36
        inliers against a level of 22), its compass 2.1 rad off, and drove on into a wall.
        """
        r, w = params.recovery, params.follow.smoothing
        jump = False
        collapsed = 0
        suspect = None
        if self.cycles >= 2 and self.level > 0:
            weak = cmp.inliers < r.jump_inliers * self.level
            turn = abs(float(wrap_angle(cmp.rotation - self.compass))) \
                if self.compass is not None else 0.0
            collapsed = self.collapsed + 1 if cmp.inliers < r.collapse_fraction * self.level \
                else 0
            confirmed = False
            if self.suspect is not None:  # back where it was expected: a glitch, forgotten
                back = abs(float(wrap_angle(cmp.rotation - self.suspect)))
                confirmed = back > r.jump_angle and turn <= 0.5 * r.jump_angle
                suspect = None if back <= 0.5 * r.jump_angle else self.suspect
            elif not weak and turn > r.jump_angle:
                suspect = self.compass
            jump = (weak and turn > r.jump_angle) or collapsed >= r.collapse_cycles or confirmed
        level = float(cmp.inliers) if self.level == 0 else \
            self.level + w * (cmp.inliers - self.level)
        if collapsed:  # a collapse is not the new level until it is a jump
            level = self.level
        return replace(self, compass=float(cmp.rotation), level=level, collapsed=collapsed,
                       suspect=suspect), jump  # fmt: skip

    def update(self, cmp: ViewComparison, backward: bool, weight: float, clip: float) -> Track:
        """Fold in one view (its ``route_direction``, reversed when driving backward)."""
        along, lateral = (float(v) for v in cmp.route_direction * (-1.0 if backward else 1.0))
        lateral = float(np.clip(lateral, -clip, clip))
        mean = along if self.cycles == 0 else self.along + weight * (along - self.along)
        return replace(self, along=mean, lateral=self.lateral + weight * (lateral - self.lateral),
                       cycles=self.cycles + 1)  # fmt: skip


#: How a failure on a jumped view begins (``steps._follow``; the odometry anchor lets go on it).
JUMPED = "the view jumped"


@dataclass(frozen=True)
class Seen:
    """One view of the floor kept on the way (:mod:`topo_nav.nav.trail`).

    Attributes:
        pose: odometry pose of the robot when it was taken (x [m], y [m], theta [rad]).
        floor: the free floor it saw (robot frame then).
    """

    pose: tuple[float, float, float]
    floor: FreeFloor = field(compare=False)


@dataclass(frozen=True)
class Anchor:
    """Where the robot was localized and its odometry there (:mod:`topo_nav.nav.anchor`).

    Attributes:
        node: the node localized at (None: the next localization is a new anchor).
        x, y: the odometry position there [m].
        path: odometry path length since [m].
        last: the last odometry position seen (x, y) [m].
        resets: times the anchor was let go or taken again (at most ``anchor.MAX_RESETS``).
        suspect: a view vanished or jumped since: the next localization takes a new anchor.
    """

    node: int | None = None
    x: float = 0.0
    y: float = 0.0
    path: float = 0.0
    last: tuple[float, float] | None = None
    resets: int = 0
    suspect: bool = False


@dataclass(frozen=True)
class NavState:
    """Everything that changes during a run (replaced, never mutated).

    Attributes:
        phase: what the navigator is doing.
        t: robot time [s] (the sum of the control periods commanded).
        cycles: control cycles run (commands that let ``dt`` pass).
        omega: the turn rate last commanded [rad/s] (carries a late frame's compass to now).
        start_node: the node first localized at.
        visited: nodes reached, in order.
        blocked: edges blocked during this run.
        replans: re-plans so far; checks: arrival checks that found a rival.
        reason: why the run ended, or the last failure.
        last_target: the node last homed on (re-localization looks near it first).
        attempt: localization looks in this round; retries: rounds waited and retried.
        path: the planned path (node ids); k: index of the node homed on.
        track: running means against ``path[k]``.
        lost: consecutive unusable views (following or aligning).
        yields: side bumps waited out on this edge.
        edge_start: when the robot started on the edge into ``path[k]`` [s] ...
        edge_budget: ... and the time it may take [s].
        follow_v: the last forward speed commanded while following [m/s] (coasting halves it).
        best, since: the goal's best scale error on this approach (the larger of two views in a
            row) and cycles since it improved.
        bumps: bumps in a row without reaching a new node.
        count: cycles spent in a timed phase (wait, yield, back-off leg, pause, dock, align).
        view: the view a yield shows in its cycle records.
        goal_level, goal_views: the mean inliers of the goal's usable views while aligning,
            and their number (the arrival check's reference).
        anchor: the odometry anchor of the arrival check (:mod:`topo_nav.nav.anchor`).
        turn_left: while aligning, the heading off the goal's [rad] by the last usable view
            and the turns commanded since (None before the first; before it, or after the
            drive by odometry of :mod:`topo_nav.nav.carry`, the odometry's): a lost view does
            not stop the turn.
        held: edges blocked by a static obstacle (the snapshots of a pause saw no change):
            not unblocked when every way is blocked, but let go past a detour round them or
            when the robot localizes farther than ``stepkit.HELD_NEAR`` from them.
        good: the odometry position (x, y) [m] where the node followed last was seen best
            (None: none yet, or no odometry) ...
        good_view: ... that node and its inliers there ...
        retraced: ... and the times the robot went back to it (``retrace.MAX_RETRACES``).
        fix: where the node homed on was seen nearest in this plan, by odometry: ``(node, x,
            y, heading, error)``, the heading that node's keyframe's in the odometry frame and
            the error the view's scale error (None: none yet, or no odometry): the goal's
            place by odometry through lost views (:mod:`topo_nav.nav.carry`).
        just_held: the edge held last, as driven (from, to), until the next plan: that plan
            starts on its near side (``stepkit.behind_hold``).
        detoured: edges a detour was tried on; detoured_twice: ... on both sides.
        rechecked: the robot looked again before stopping "blocked" (``RECHECK``, once a run).
        detour_plan: the legs of the detour under way (or last).
        detour_pose: where the commands since the detour began put the robot, in the frame it
            had then (x ahead, y left, heading) [m, m, rad]; kept through a bump of the detour
            and its back-off (None otherwise).
        bump_edge: the edge of the last bump ahead (None after any other failure) ...
        bump_at: ... and the bump's bearing in the robot frame [rad] (None: unknown).
        pause_change: the largest change between two of the pause's snapshots in a row (None
            before the second).
        pause_floor: the free floor round the robot seen in the pause's last snapshot (None:
            not yet, or a robot without :class:`~topo_nav.nav.robot.FloorView`): which
            detour side has room (``bumps.side_room``).
        trail: the floor seen on the way, by odometry (:mod:`topo_nav.nav.trail`), and
        trail_t: the robot time of its last floor look (-inf before the first), and
        trail_mark: the odometry pose there (None before the first).
        sign: direction of backing off (-1 backward, +1 forward); leg: 0, or 1 once reversed.
        dock_mean: running mean of the docking offset (keyframe frame), None before the first.
        dock_views: the last docking views' offsets (keyframe frame), newest last: the running
            mean follows their median.
        dock_best, dock_since: its smallest size and cycles of creeping since it improved.
        dock_v: the last docking speed [m/s].
        dock_error: the last docking view's scale error (inf before the first): docking's
            tests weigh two views in a row (the offset's by ``dock_mean``).
        sequence: the looks of this localization so far (:mod:`topo_nav.nav.sequence`);
            fresh at every re-plan.
    """

    phase: Phase = Phase.LOCALIZE
    t: float = 0.0
    cycles: int = 0
    omega: float = 0.0
    start_node: int | None = None
    visited: tuple[int, ...] = ()
    blocked: frozenset[tuple[int, int]] = frozenset()
    replans: int = 0
    checks: int = 0
    reason: str = ""
    last_target: int | None = None
    attempt: int = 0
    retries: int = 0
    path: tuple[int, ...] = ()
    k: int = 0
    track: Track = field(default_factory=Track)
    lost: int = 0
    yields: int = 0
    edge_start: float = 0.0
    edge_budget: float = 0.0
    follow_v: float = 0.0
    best: float = math.inf
    since: int = 0
    bumps: int = 0
    count: int = 0
    view: ViewComparison | None = None
    held: frozenset[tuple[int, int]] = frozenset()
    good: tuple[float, float] | None = None
    good_view: tuple[int, int] = (-1, 0)
    retraced: int = 0
    fix: tuple[int, float, float, float, float] | None = None
    just_held: tuple[int, int] | None = None
    goal_level: float = 0.0
    turn_left: float | None = None
    anchor: Anchor = field(default_factory=Anchor)
    goal_views: int = 0
    detoured: frozenset[tuple[int, int]] = frozenset()
    bump_edge: tuple[int, int] | None = None
    bump_at: float | None = None
    pause_change: float | None = None
    pause_floor: FreeFloor | None = field(default=None, compare=False)
    trail: tuple[Seen, ...] = field(default=(), compare=False)
    trail_t: float = -math.inf
    trail_mark: tuple[float, float, float] | None = None
    sign: float = -1.0
    leg: int = 0
    dock_mean: tuple[float, float] | None = None
    dock_views: tuple[tuple[float, float], ...] = ()
    dock_best: float = math.inf
    dock_since: int = 0
    dock_v: float = 0.0
    detour_plan: DetourPlan = field(default_factory=DetourPlan)
    detour_pose: tuple[float, float, float] | None = None
    detoured_twice: frozenset[tuple[int, int]] = frozenset()
    rechecked: bool = False
    dock_error: float = math.inf
    sequence: Belief = field(default_factory=Belief)

    @property
    def reached(self) -> bool:
        """At the goal, aligned, the arrival check passed."""
        return self.phase is Phase.DONE

    def progress(self) -> tuple[int, int]:
        """(nodes of the current path reached, nodes in it); (0, 0) before a plan."""
        at_goal = self.phase in (Phase.DOCK, Phase.ALIGN, Phase.CHECK, Phase.DONE)
        return (len(self.path) if at_goal else self.k), len(self.path)


@dataclass(frozen=True)
class Look:
    """What the next step needs to see.

    Attributes:
        nodes: keyframes to compare the view with, in order.
        localize: also localize the view globally.
        snapshot: keep this panorama and say how much of the sector around ``sector`` changed
            since the last snapshot (:attr:`Observation.change`).
        sector: bearing of the sector's centre in the robot frame [rad] (None: all round).
        floor: also see where the floor round the robot is free (:attr:`Observation.floor`).
    """

    nodes: tuple[int, ...] = ()
    localize: bool = False
    snapshot: bool = False
    sector: float | None = None
    floor: bool = False


@dataclass(frozen=True)
class Succession:
    """The view against the robot's own last fresh view (not the map's): ``rotation`` (the
    visual compass between the two [rad]), ``inliers``, ``usable`` (at least ``min_inliers``),
    ``turn`` (the wheels' since, by odometry, else as commanded [rad]) and ``age`` [s]."""

    rotation: float
    inliers: int
    usable: bool
    turn: float
    age: float

    @property
    def gap(self) -> float:
        """How far the view turned beyond the wheels [rad], in [0, pi]."""
        return abs(math.remainder(self.rotation - self.turn, math.tau))

    def jumped(self, params: NavParams) -> bool:
        """Carried: ``gap`` over ``scene_jump_angle`` [rad] on usable frames at most
        :data:`SUCCESSION_AGE` apart (:class:`~topo_nav.nav.params.RecoveryParams`)."""
        return self.usable and self.age <= SUCCESSION_AGE and \
            self.gap > params.recovery.scene_jump_angle


#: Frames further apart [s] say nothing of a carrying (the robot backed off unlooking between).
SUCCESSION_AGE = 1.0


@dataclass(frozen=True)
class Observation:
    """What the robot saw and sensed in one cycle (a value; no image).

    Attributes:
        views: the view against each node of the :class:`Look`, in its order.
        localized: the node global localization found (None: not asked, or not localized).
        collided: the bumper fired during the last step (False without a bumper).
        bump_bearing: bearing of the contact in the robot frame [rad] (0 ahead, CCW), None
            without a bump or a bumper that tells.
        latency: age of the frame the views come from [s].
        stale: the panorama is the same image as the last one (a dropped or frozen frame: a
            real sensor's noise makes two frames differ); its views say nothing new.
        turned: the turns commanded since the frame was taken (0 for a fresh frame) [rad]:
            its compass is that much old (field:11 with camera effects: the alignment took a
            repeated frame's compass for the new heading, "reached" 16 deg off).
        change: with a snapshot, the fraction of the sector's pixels that changed since the
            last snapshot (None: no snapshot asked, or none before).
        candidate: a global localization that failed: its best node (its view is in
            ``views``), or None.
        candidates: a global localization's shortlist, ``(node, inliers)`` pairs (the
            evidence of :mod:`topo_nav.nav.sequence`, unless ``stale``); empty when none
            was asked.
        odometry: the robot's odometry pose (x [m], y [m], theta [rad]), None without.
        floor: with a floor look, the free floor along each bearing
            (:func:`topo_nav.nav.floor.free_floor`, learned from behind the robot); None
            without one or without a :class:`~topo_nav.nav.robot.FloorView`.
        succession: a fresh frame against the last (:class:`Succession`); None if stale.
    """

    views: Mapping[int, ViewComparison] = field(default_factory=dict)
    localized: int | None = None
    collided: bool = False
    bump_bearing: float | None = None
    latency: float = 0.0
    stale: bool = False
    turned: float = 0.0
    change: float | None = None
    candidate: int | None = None
    candidates: tuple[tuple[int, int], ...] = ()
    odometry: tuple[float, float, float] | None = None
    floor: FreeFloor | None = field(default=None, compare=False)
    succession: Succession | None = None


@dataclass(frozen=True)
class Command:
    """What the loop does after a step.

    Attributes:
        v, omega: velocity to command [m/s, rad/s].
        wait: let one control period pass (a cycle, recorded); False: only set the velocity
            (the stop before re-planning or after the last localization look).
        label: the cycle's phase name in records ('follow', 'converge', 'lost', ...).
        target: the node homed on, for records.
        view: the view against the target, for records.
    """

    v: float
    omega: float
    wait: bool = True
    label: str = ""
    target: int | None = None
    view: ViewComparison | None = None


#: Stop without letting time pass.
STOP = Command(0.0, 0.0, wait=False)


@dataclass(frozen=True)
class NavContext:
    """What stays fixed during a run: the map's graph, the goal, the parameters.

    Attributes:
        graph: the map's graph (edges with ``cost`` [m] and ``kind``); read only.
        goal: goal node id.
        params: navigation parameters.
        scale: how fast the view changes near the goal: its factors tighten the goal
            thresholds of the scale error and the offset where the features are far
            (:mod:`topo_nav.nav.scene`).
        parallax: ``(a, b) ->`` how well the bearing parallax tells where the robot is along
            the route edge (a, b), in [0, 1] (:func:`topo_nav.nav.scene.parallax_strength`),
            or None where unknown (then the rules are as where it is strong).
    """

    graph: nx.Graph
    goal: int
    params: NavParams = field(default_factory=NavParams)
    scale: SceneScale = field(default_factory=SceneScale)
    parallax: Callable[[int, int], float | None] = field(default=lambda a, b: None)

    def edge(self, a: int, b: int) -> dict[str, Any]:
        """The attributes of edge (a, b)."""
        return self.graph.edges[a, b]
