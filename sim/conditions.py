"""Conditions between teach and repeat: other light, a kidnapping, new obstacles, camera effects.

One place parses and checks them, for ``topo-nav goto`` (``--lighting``, ``--kidnap``,
``--obstacle``, ``--camera``) and for the sweep's cases (``lighting``, ``kidnap``,
``obstacles``, ``camera``); :class:`Conditions` carries them into :func:`sim.runs.goto`, which
applies them to the repeat world only (the map was taught without them). Formats
(``docs/sweep-cases.md`` has the table):

- lighting: a :func:`sim.spec.parse_lighting` spec (presets ``dim``, ``bright``, ``side``,
  ``warm``, ``low_sun``, ``dusk`` and ``field=value``), e.g. ``"dusk"`` or ``"dim,warm"``;
- kidnap: ``T`` (at robot time T [s], a pose drawn from the run's seed near a taught node,
  >= :data:`KIDNAP_MIN_JUMP` away: :func:`draw_kidnap_pose`) or ``T:x,y,theta``
  [s: m, m, rad] (that pose; it must be free);
- obstacle: ``x,y,r`` [m], a cylinder :data:`OBSTACLE_HEIGHT` high, r in (0, 3];
- camera: ``field=value`` tokens joined by ``,`` of :class:`sim.effects.CameraEffects`, e.g.
  ``"gain=1.4,noise=6,blur=0.05,drop=0.05,freeze=0.02"``.

Pure values here, no PyBullet; a bad spec raises :class:`InputError` naming what was expected
and what came.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from sim.effects import CameraEffects
from topo_nav.errors import InputError

#: A kidnapping carries the robot at least this far [m].
KIDNAP_MIN_JUMP = 2.0
#: The drawn pose lies within this distance of a taught node's recorded position [m].
KIDNAP_NEAR_NODE = 0.5
#: Height of an added obstacle [m]; its largest radius [m].
OBSTACLE_HEIGHT = 1.2
OBSTACLE_MAX_RADIUS = 3.0


@dataclass(frozen=True)
class Kidnap:
    """Carry the robot away at robot time ``time`` [s] to ``pose`` (x [m], y [m], theta [rad]),
    or, when ``pose`` is None, to a pose drawn from the run's seed."""

    time: float
    pose: tuple[float, float, float] | None = None

    def text(self) -> str:
        """The spec this value parses from."""
        if self.pose is None:
            return f"{self.time:g}"
        return f"{self.time:g}:" + ",".join(f"{v:g}" for v in self.pose)


@dataclass(frozen=True)
class Obstacle:
    """A new static cylinder at (x, y) [m] of radius r [m]."""

    x: float
    y: float
    r: float

    def text(self) -> str:
        return f"{self.x:g},{self.y:g},{self.r:g}"


@dataclass(frozen=True)
class Conditions:
    """What differs in a repeat run from its teach run (default: nothing).

    Attributes:
        lighting: a lighting spec (:func:`sim.spec.parse_lighting`), or None for the world's.
        kidnaps: carryings during the run, in time order.
        obstacles: cylinders added to the world.
        camera: camera effects, or None.
    """

    lighting: str | None = None
    kidnaps: tuple[Kidnap, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    camera: CameraEffects | None = None

    def to_json(self) -> dict:
        """The conditions as specs (what ``goto --json`` and the sweep records show)."""
        return {"lighting": self.lighting, "kidnaps": [k.text() for k in self.kidnaps],
                "obstacles": [o.text() for o in self.obstacles],
                "camera": None if self.camera is None else camera_text(self.camera)}  # fmt: skip

    @property
    def any(self) -> bool:
        return bool(self.lighting or self.kidnaps or self.obstacles or self.camera)


def _floats(text: str, n: int, what: str, expected: str) -> tuple[float, ...]:
    parts = [s.strip() for s in str(text).split(",")]
    try:
        if len(parts) != n:
            raise ValueError
        out = tuple(float(s) for s in parts)
        if not all(math.isfinite(v) for v in out):
            raise ValueError
    except ValueError:
        raise InputError(f"{what}: expected {expected}, got {text!r}") from None
    return out


def parse_lighting_spec(text: str | None, what: str = "--lighting") -> str | None:
    """Check a lighting spec against the default light; the spec stripped (None stays None)."""
    from sim.spec import Light, parse_lighting

    if text is None:
        return None
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{what}: expected a lighting preset or field=value, got {text!r}")
    try:
        parse_lighting(text.strip(), Light())
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None
    return text.strip()


def parse_kidnap(text: str, what: str = "--kidnap") -> Kidnap:
    """``T`` or ``T:x,y,theta`` [s; m, m, rad] into a :class:`Kidnap` (T > 0, finite)."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{what}: expected 'T' or 'T:x,y,theta' [s; m, m, rad], got {text!r}")
    head, _, pose_text = text.strip().partition(":")
    (t,) = _floats(head, 1, what, "'T' or 'T:x,y,theta' with T a number of seconds > 0")
    if t <= 0:
        raise InputError(f"{what}: expected a time T > 0 [s], got {t:g}")
    pose = None
    if pose_text:
        pose = _floats(pose_text, 3, what, "'T:x,y,theta' with x,y,theta three numbers "
                                           "[m, m, rad]")  # fmt: skip
    return Kidnap(t, pose)  # type: ignore[arg-type]


def parse_obstacle(text: str, what: str = "--obstacle") -> Obstacle:
    """``x,y,r`` [m] into an :class:`Obstacle` (r in (0, 3])."""
    x, y, r = _floats(text, 3, what, "'x,y,r' three numbers [m]")
    if not 0 < r <= OBSTACLE_MAX_RADIUS:
        raise InputError(f"{what}: expected a radius r in (0, {OBSTACLE_MAX_RADIUS:g}] [m], "
                         f"got {r:g}")  # fmt: skip
    return Obstacle(x, y, r)


_CAMERA_FIELDS = tuple(f.name for f in dataclasses.fields(CameraEffects))


def parse_camera(text: str, what: str = "--camera") -> CameraEffects:
    """``field=value,...`` (fields of :class:`CameraEffects`) into camera effects."""
    if not isinstance(text, str) or not text.strip():
        raise InputError(f"{what}: expected field=value,... with fields "
                         f"{', '.join(_CAMERA_FIELDS)}, got {text!r}")  # fmt: skip
    values: dict[str, float] = {}
    for token in (t.strip() for t in text.split(",") if t.strip()):
        key, eq, value = (s.strip() for s in token.partition("="))
        if not eq or key not in _CAMERA_FIELDS:
            raise InputError(f"{what}: expected field=value with field one of "
                             f"{', '.join(_CAMERA_FIELDS)}, got {token!r}")  # fmt: skip
        try:
            values[key] = float(value)
        except ValueError:
            raise InputError(f"{what}: {key}: expected a number, got {value!r}") from None
    try:
        return CameraEffects(**values)
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None


def camera_text(effects: CameraEffects) -> str:
    """The fields of ``effects`` that differ from the defaults, as a :func:`parse_camera` spec
    (empty when none do)."""
    base = CameraEffects()
    return ",".join(f"{k}={getattr(effects, k):g}" for k in _CAMERA_FIELDS
                    if getattr(effects, k) != getattr(base, k))  # fmt: skip


def parse_conditions(lighting: str | None = None, kidnap: str | Sequence[str] | None = None,
                     obstacles: Sequence[str] = (), camera: str | None = None,
                     where: str = "--") -> Conditions:  # fmt: skip
    """The conditions of the given specs (``where`` prefixes the field names in messages:
    ``"--"`` for the CLI's options, a case's location for the sweep)."""
    kidnaps = [kidnap] if isinstance(kidnap, str) else list(kidnap or ())
    ks = tuple(parse_kidnap(k, f"{where}kidnap") for k in kidnaps)
    if any(b.time <= a.time for a, b in itertools.pairwise(ks)):
        raise InputError(f"{where}kidnap: expected times in increasing order, got "
                         f"{[k.time for k in ks]}")  # fmt: skip
    return Conditions(
        lighting=parse_lighting_spec(lighting, f"{where}lighting"),
        kidnaps=ks,
        obstacles=tuple(parse_obstacle(o, f"{where}obstacle") for o in obstacles),
        camera=None if camera is None else parse_camera(camera, f"{where}camera"),
    )


# --------------------------------------------------------------------------- in the simulator

#: The look of an added obstacle: orange and black stripes, seen from afar.
OBSTACLE_MATERIAL_SEED = 4242


def obstacle_cylinder(o: Obstacle):
    """The :class:`sim.spec.Cylinder` of an added obstacle, 1.2 m high, striped orange."""
    from sim.spec import Cylinder, Material, ProceduralTexture

    texture = ProceduralTexture("stripes", OBSTACLE_MATERIAL_SEED, scale=0.5,
                                colors=((1.0, 0.5, 0.05), (0.1, 0.1, 0.1)))  # fmt: skip
    return Cylinder((o.x, o.y), o.r, OBSTACLE_HEIGHT, material=Material((1.0, 1.0, 1.0), texture))


def repeat_spec(spec, conditions: Conditions, start: Sequence[float], robot_radius: float):
    """The world spec of the repeat run: ``spec`` under the conditions' light, with their
    obstacles.

    Raises:
        InputError: an obstacle's centre off the floor, or one over the start pose (within
            its radius plus the robot's ``robot_radius`` [m]).
    """
    from sim.spec import parse_lighting

    (x0, y0), (sx, sy) = spec.floor.origin, spec.floor.size
    for o in conditions.obstacles:
        if not (x0 <= o.x <= x0 + sx and y0 <= o.y <= y0 + sy):
            raise InputError(f"obstacle {o.text()}: expected its centre on the floor, x in "
                             f"[{x0:g}, {x0 + sx:g}], y in [{y0:g}, {y0 + sy:g}]")  # fmt: skip
        gap = math.hypot(o.x - start[0], o.y - start[1])
        if gap < o.r + robot_radius:
            raise InputError(f"obstacle {o.text()}: expected it clear of the start pose "
                             f"({start[0]:.2f}, {start[1]:.2f}), at least r + "
                             f"{robot_radius:g} m away, got {gap:.2f} m")  # fmt: skip
    changes: dict = {}
    if conditions.lighting:
        changes["light"] = parse_lighting(conditions.lighting, spec.light)
    if conditions.obstacles:
        changes["cylinders"] = tuple(spec.cylinders) + tuple(
            obstacle_cylinder(o) for o in conditions.obstacles)
    return dataclasses.replace(spec, **changes) if changes else spec


def draw_kidnap_pose(world, nodes_xy: Sequence[Sequence[float]], here: Sequence[float],
                     rng, tries: int = 200) -> tuple[float, float, float]:  # fmt: skip
    """A pose near a random taught node (within :data:`KIDNAP_NEAR_NODE`, random heading),
    reachable in ``world`` and at least :data:`KIDNAP_MIN_JUMP` from ``here``.

    When ``tries`` draws find none (a short route: every node is near ``here``), the distance
    to the node is doubled, up to 8 times :data:`KIDNAP_NEAR_NODE`.

    Raises:
        InputError: none found even then.
    """
    pts = [tuple(map(float, q[:2])) for q in nodes_xy] or [tuple(map(float, here[:2]))]
    for near in (KIDNAP_NEAR_NODE * 2**k for k in range(4)):
        for _ in range(tries):
            nx, ny = pts[int(rng.integers(len(pts)))]
            rho, phi = near * math.sqrt(rng.random()), rng.uniform(-math.pi, math.pi)
            x, y = nx + rho * math.cos(phi), ny + rho * math.sin(phi)
            th = float(rng.uniform(-math.pi, math.pi))
            if (math.hypot(x - here[0], y - here[1]) >= KIDNAP_MIN_JUMP
                    and world.is_reachable(x, y)):  # fmt: skip
                return (x, y, th)
    raise InputError(f"kidnap: no reachable pose within {8 * KIDNAP_NEAR_NODE:g} m of a taught "
                     f"node and {KIDNAP_MIN_JUMP:g} m from ({here[0]:.2f}, {here[1]:.2f})")


def check_kidnap_poses(world, conditions: Conditions) -> None:
    """Raise :class:`InputError` for an explicit kidnap pose that is not free in ``world``."""
    for k in conditions.kidnaps:
        if k.pose is not None and not world.is_free(k.pose[0], k.pose[1]):
            raise InputError(f"kidnap {k.text()}: expected a free pose, got "
                             f"({k.pose[0]:g}, {k.pose[1]:g}) in an obstacle or off the "
                             f"floor")  # fmt: skip


class Stage:
    """The conditions at work during a run: after every step of ``robot`` (a
    :class:`sim.robot.SimRobot`) it counts bumps (rising edges of ``collided()``) and carries
    the robot away when a kidnapping is due.

    Args:
        robot: the simulated robot.
        conditions: the kidnappings.
        nodes_xy: the taught nodes' recorded positions (where drawn kidnappings go).
        seed: the run's seed (drawn kidnappings).
    """

    def __init__(self, robot, conditions: Conditions, nodes_xy, seed: int = 0) -> None:
        import numpy as np

        self.robot = robot
        self._due = list(conditions.kidnaps)
        self._nodes = list(nodes_xy)
        self._rng = np.random.default_rng([int(seed), 0x4B1D])
        self.bumps = 0
        self._touching = False
        self.kidnaps: list[dict] = []

    def after_step(self) -> None:
        touching = self.robot.collided()
        self.bumps += int(touching and not self._touching)
        self._touching = touching
        t = self.robot.time
        while self._due and t >= self._due[0].time - 1e-9:
            k = self._due.pop(0)
            here = self.robot.ground_truth_pose()
            to = k.pose or draw_kidnap_pose(self.robot.world, self._nodes, here, self._rng)
            self.robot.teleport(to)
            self._touching = False
            self.kidnaps.append({"time": round(t, 3), "from": [round(v, 4) for v in here],
                                 "to": [round(v, 4) for v in to]})  # fmt: skip
