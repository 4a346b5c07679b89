"""Walking people: where a person is at time t, how one steps round a robot (pure functions of
the path, the speed, t and the robot's position), and random people for a world."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from sim.spec import Material, Person, ProceduralTexture
from topo_nav.checks import COUNT, check_value
from topo_nav.errors import InputError

#: Most people :func:`random_people` adds to a world.
MAX_PEOPLE = 100


def person_pose(
    waypoints: ArrayLike, speed: float, t: float, *, mode: str = "pingpong", offset: float = 0.0
) -> tuple[float, float, float]:
    """Pose of a person walking along a polyline at constant speed.

    Args:
        waypoints: (K, 2) polyline [m], K >= 2.
        speed: walking speed [m/s].
        t: time [s].
        mode: "loop" walks the closed polygon (last waypoint back to the first) round and round;
            "pingpong" walks to the last waypoint and back along the same path.
        offset: distance already walked at t = 0 [m].

    Returns:
        (x [m], y [m], yaw [rad]): position and walking direction.
    """
    pts = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2)
    if mode == "loop":
        pts = np.vstack([pts, pts[:1]])
    elif mode == "pingpong":
        pts = np.vstack([pts, pts[-2::-1]])
    else:
        raise ValueError(f"expected mode 'loop' or 'pingpong', got {mode!r}")
    seg = np.diff(pts, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    total = float(lengths.sum())
    if total <= 0.0:
        return float(pts[0, 0]), float(pts[0, 1]), 0.0
    s = math.fmod(offset + speed * t, total)
    if s < 0:
        s += total
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    k = int(np.searchsorted(cum, s, side="right") - 1)
    k = min(max(k, 0), len(lengths) - 1)
    while lengths[k] == 0.0:  # repeated waypoints: take the next real segment
        k = (k + 1) % len(lengths)
    frac = (s - cum[k]) / lengths[k] if lengths[k] > 0 else 0.0
    frac = min(max(frac, 0.0), 1.0)
    p = pts[k] + frac * seg[k]
    return float(p[0]), float(p[1]), math.atan2(seg[k, 1], seg[k, 0])


def step_aside(
    x: float, y: float, yaw: float, robot: tuple[float, float], clearance: float
) -> tuple[float, float]:
    """Where a person walking through (x, y) with heading ``yaw`` steps to pass a robot at
    ``robot``: sideways (perpendicular to the walk, away from the robot) just enough to keep
    ``clearance`` [m] between the centres; unchanged when the robot is not in the way."""
    dx, dy = x - robot[0], y - robot[1]
    c, s = math.cos(yaw), math.sin(yaw)
    along, lateral = dx * c + dy * s, -dx * s + dy * c
    if abs(along) >= clearance or abs(lateral) >= clearance:
        return x, y
    wanted = math.sqrt(clearance * clearance - along * along)
    if abs(lateral) >= wanted:
        return x, y
    shift = (wanted - abs(lateral)) * (1.0 if lateral >= 0 else -1.0)
    return x - s * shift, y + c * shift


def random_people(
    world, n: int, rng: np.random.Generator, ends: ArrayLike | None = None
) -> tuple[Person, ...]:
    """``n`` people walking back and forth between random free places of ``world``.

    Args:
        world: a :class:`sim.world.World` (its free space and path planner are used).
        n: how many people.
        rng: the Generator (same seed, same people).
        ends: (K, 2) candidate end points of the walks [m]; default 16 random free positions.
            With fewer than 4, random free positions are added.

    Returns:
        Person specs with textured bodies, speeds 0.5-1.0 m/s, ping-pong walks of ~1 m or more.

    Raises:
        InputError: no walking path could be found for a person.
    """
    check_value("the number of people", n, COUNT)
    if n > MAX_PEOPLE:
        raise InputError(f"expected at most {MAX_PEOPLE} people, got {n}")
    kinds = ("noise", "stripes", "checker", "bricks")
    if ends is None:
        ends = world.free_positions(16, rng)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 2)
    if len(ends) < 4:  # a tiny grid: let the people come from elsewhere in the world too
        ends = np.vstack([ends, world.free_positions(8, rng)])
    people = []
    for k in range(n):
        path = None
        for attempt in range(60):
            a, b = rng.choice(len(ends), size=2, replace=False)
            # prefer walks of a metre or more; accept shorter ones after 40 tries
            if attempt < 40 and np.hypot(*(ends[a] - ends[b])) < 1.0:
                continue
            try:
                path = world.plan_path(ends[a], ends[b])
            except InputError:
                continue
            break
        if path is None:
            raise InputError(f"could not find a walking path for person {k} in {world.spec.name}")
        texture = ProceduralTexture(
            kind=kinds[int(rng.integers(len(kinds)))], seed=int(rng.integers(2**31)), scale=0.4
        )
        people.append(walker(path, rng, 20.0, Material(color=(1.0, 1.0, 1.0), texture=texture)))
    return tuple(people)


def walker(
    path: ArrayLike,
    rng: np.random.Generator,
    max_offset: float,
    material: Material | Callable[[], Material],
) -> Person:
    """A person walking ping-pong along ``path`` ((K, 2) [m]) at a random 0.5-1.0 m/s.

    Args:
        path: the waypoints [m].
        rng: draws the speed, then the offset (uniform in [0, ``max_offset``) [m]).
        max_offset: largest distance already walked at time 0 [m].
        material: the appearance, or a function drawing it (called after the speed and the
            offset, so a caller keeps its random stream).
    """
    speed = float(rng.uniform(0.5, 1.0))
    offset = float(rng.uniform(0.0, max_offset))
    return Person(
        waypoints=tuple((float(x), float(y)) for x, y in np.asarray(path).reshape(-1, 2)),
        speed=speed,
        mode="pingpong",
        offset=offset,
        material=material if isinstance(material, Material) else material(),
    )
