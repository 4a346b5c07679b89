"""The steering rules of route following: the command that holds the taught heading and
corrects the lateral error (:func:`follow_command`), the arrival criterion of an intermediate
node (:func:`node_passed`), and the compass carried to now (:func:`heading_now`).

Pure functions of a view comparison, the track's running means and the parameters; the step
functions (:mod:`topo_nav.nav.steps`) call them once per control cycle.
"""

from __future__ import annotations

import math

import numpy as np

from topo_nav.homing.drive import turn_and_drive
from topo_nav.homing.panorama import wrap_angle
from topo_nav.nav.keyframe import ViewComparison
from topo_nav.nav.params import NavParams

__all__ = ["VANISH_LEVEL", "follow_command", "heading_now", "node_passed"]


def follow_command(
    heading: float, lateral: float, speed: float, params: NavParams
) -> tuple[float, float]:
    """Teach-and-repeat steering: hold the taught heading, correct the lateral error.

    The desired heading is the travel direction turned toward the route by
    ``clip(k_lateral * lateral, +-max_approach)``; then the one drive law
    (:func:`~topo_nav.homing.drive.turn_and_drive`): turn at ``k_heading`` times the heading
    error, drive at ``speed * cos(error)``, turn on the spot above ``turn_in_place``.

    Args:
        heading: robot heading relative to the travel direction [rad] (compass).
        lateral: lateral error in the travel frame
            (:attr:`~topo_nav.nav.keyframe.ViewComparison.route_direction`), > 0 = move left.
        speed: forward speed wanted [m/s].
        params: gains and limits.

    Returns:
        ``(v [m/s], omega [rad/s])``.
    """
    f = params.follow
    desired = float(np.clip(f.k_lateral * lateral, -f.max_approach, f.max_approach))
    err = float(wrap_angle(desired - heading))
    return turn_and_drive(err, speed, f.k_heading, f.turn_in_place, params.drive.omega_max)


#: A lost view against a node whose running inlier level is at least this many times
#: ``min_inliers`` has vanished, not faded (:func:`node_passed`).
VANISH_LEVEL = 2.5


def node_passed(
    current: ViewComparison,
    nxt: ViewComparison,
    along: float,
    cycles: int,
    ahead: int,
    params: NavParams,
    driven: float = math.inf,
    min_driven: float = 0.0,
    lost_pass: bool = False,
    min_along: float = 0.0,
    by_inliers: bool = True,
    vanished: bool = False,
) -> tuple[bool, int]:
    """The arrival criterion of an intermediate node: is node ``k`` behind, home on ``k + 1``?

    Node ``k`` is passed when the next node's view is usable and

    - the view against ``k`` is no longer usable (too few inliers), or
    - the next node has had more inliers than ``k`` for ``pass_cycles`` cycles in a row (the
      robot is nearer to it: inliers fall off with the distance to a keyframe), or
    - after ``min_node_cycles`` cycles on ``k``, the smoothed along-route component of the
      direction to ``k`` is below ``pass_along`` (``k`` is abeam or behind), once the robot
      has been commanded ``min_along`` metres forward;

    the last two only once the robot has been commanded ``min_driven`` metres forward while
    homing on ``k`` (the navigator asks for half the edge into ``k``: with poor views both
    rules can fire on noise, and passing nodes faster than the robot moves runs it off the
    route; counting distance, not time, a turn on the spot at a corner does not count).
    A lost view passes at once (unless it ``vanished``: see below), but not twice in a row
    (``lost_pass``: the node before was passed so) before half ``min_driven``: in two_rooms with
    people the views against four nodes in a row were lost one after the other, each next one
    matched by chance, and the robot, passing one a cycle, was 2 m short of the goal homing on
    it (and stopped there, "reached"). Half, not all: a robot cutting a corner crosses the
    corner node's place in less than half an edge. A view that vanished (the first lost one
    after a strong running level) does not pass: that is a glitch, not the robot leaving the
    node's place (random:22 with camera effects: at a corner, turning, the views against node 7
    went 32, 5, 42, 9, 34 inliers, blurred every other frame; on the 9 the robot passed it, cut
    the corner, met a box and re-planned twice). A view that fades from a weak level still
    passes at once (in low sun waiting there shifted every later pass: office gave up after 30
    re-plans).

    Args:
        current: the view against node ``k``.
        nxt: the view against node ``k + 1``.
        along: smoothed along-route component toward ``k`` (:attr:`ViewComparison.route_direction`).
        cycles: control cycles spent homing on ``k``.
        ahead: consecutive earlier cycles in which ``k + 1`` had more inliers.
        params: thresholds.
        driven: distance commanded forward while homing on ``k`` [m] (the sum of ``v * dt``).
        min_driven: distance before the inlier and along rules may pass ``k`` [m].
        lost_pass: node ``k - 1`` was passed on a lost view: so is ``k`` only after half
            ``min_driven``.
        min_along: distance before the along rule may pass ``k`` [m], if more than
            ``min_driven`` (:func:`~topo_nav.nav.stepkit.min_along`: where the parallax is
            weak its along-route sign is noise).
        by_inliers: the inlier rule may pass ``k`` (not across a loop closure: ``k + 1`` is
            ``k``'s place seen from another route, and which of the two matches more says
            nothing about whether the robot is there yet).
        vanished: the view against ``k`` is the first lost one after a running level of at
            least :data:`VANISH_LEVEL` times ``min_inliers``: it does not pass ``k``.

    Returns:
        ``(passed, ahead)`` with the updated count.
    """
    f = params.follow
    if not nxt.usable:
        return False, 0
    if not current.usable:
        return not vanished and (not lost_pass or driven >= 0.5 * min_driven), 0
    ahead = ahead + 1 if nxt.inliers > current.inliers else 0
    if driven < min_driven:
        return False, ahead
    if by_inliers and ahead >= f.pass_cycles:
        return True, ahead
    along_passes = cycles >= f.min_node_cycles and along < f.pass_along
    return along_passes and driven >= min_along, ahead


def heading_now(rotation: float, omega: float, latency: float, turned: float = 0.0) -> float:
    """The compass ``rotation`` [rad] of a frame ``latency`` [s] old carried to now with the
    turn rate ``omega`` [rad/s] commanded since (a camera thread hands over frames one control
    period old; without this the heading loop lags and overshoots in turns), and by
    ``turned`` [rad], the turns commanded over the cycles a stale frame has been repeated
    through (:attr:`~topo_nav.nav.phases.Observation.turned`)."""
    return float(wrap_angle(rotation + turned + omega * latency))
