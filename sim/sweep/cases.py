"""Sweep cases: the TOML cases format parsed into frozen values, and their content keys.

A **case** teaches one map (one or more routes in one world, appended, so loop closure joins
them) and makes its **runs** on it: each a goto with a target, a start, a seed and a condition
(``static``; ``people``: walking people; ``lighting``, ``kidnap``, ``obstacle``, ``camera``: the
conditions of :mod:`sim.conditions`, see :data:`CONDITIONS`).
Format reference, with an example file: ``docs/sweep-cases.md``::

    [[case]]
    id = "office"
    world = "office"
    routes = ["1.5,1.5;4.5,1.6;8.0,1.4;8.5,4.2"]

    [[case.run]]
    name = "end"

    [[case.run]]
    name = "people"
    people = 4
    seed = 100

Every field is checked here, once; a bad one raises :class:`InputError` naming the file, the
case and the field. Keys (:func:`case_key`, :func:`run_key`) hash a case's content (a world
file's bytes included) together with the code version (:func:`code_version`, a hash of the
sources of ``topo_nav/`` and ``sim/`` but the report-only modules), so a resumed sweep skips
exactly the runs whose content and code are unchanged.
"""

from __future__ import annotations

import fnmatch
import functools
import hashlib
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from topo_nav.checks import COUNT, POSITIVE, Range
from topo_nav.errors import InputError, TopoNavError

#: Conditions of a run (the report's column) and what each needs. A run may combine several
#: (people during a kidnapping, say); its ``condition`` names the one it is filed under, by
#: default the first of kidnap, obstacle, lighting, camera, people that it has.
CONDITIONS: dict[str, str] = {
    "static": "the world as taught (no people, lighting, kidnap, obstacles or camera)",
    "people": "walking people during the run (people >= 1)",
    "lighting": "other light than the teach run's (lighting = a preset or field=value)",
    "kidnap": "the robot carried away during the run (kidnap = 'T' or 'T:x,y,theta')",
    "obstacle": "new static cylinders (obstacles = ['x,y,r', ...])",
    "camera": "camera effects (camera = 'gain=..,noise=..,blur=..,drop=..,freeze=..')",
}
#: The run field each condition needs (``static`` needs none of them).
_CONDITION_FIELD = {"people": "people", "lighting": "lighting", "kidnap": "kidnap",
                    "obstacle": "obstacles", "camera": "camera"}  # fmt: skip

SEED = Range(0, 2**32 - 1, integer=True)
PEOPLE = Range(0, 50, integer=True)

#: The labels a case's map has: route i's start ``S{i}`` and end ``E{i}``.
_LABEL = re.compile(r"([SE])(\d+)")

_CASE_KEYS = {"id", "world", "routes", "teach_seed", "family", "expect_fail", "time_limit", "run"}
_RUN_KEYS = {"name", "target", "start", "start_offset", "seed", "people", "condition",
             "expect_fail", "time_limit", "lighting", "kidnap", "obstacles",
             "camera"}  # fmt: skip


@dataclass(frozen=True)
class Start:
    """Where a run starts.

    Attributes:
        kind: ``"first"`` (the pose of the map's first node), ``"pose"`` (``values`` = x [m],
            y [m], theta [rad]) or ``"offset"`` (``values`` = lateral [m], turn [rad] off the
            first node: that far to its left, to its right if the left is not free, and turned,
            as :attr:`sim.runs.RouteCase.start_offset`).
        values: the numbers of ``kind``.
    """

    kind: str = "first"
    values: tuple[float, ...] = ()


@dataclass(frozen=True)
class Run:
    """One repeat run on a case's map.

    Attributes:
        name: unique within the case.
        target: a label (``"E0"``), a node id (``"12"``), or ``"mid:I"`` (the middle node of
            route I); None: the last route's end (``E{n-1}``).
        start: where it starts.
        seed: seed of the people and the odometry noise.
        people: walking people during the run.
        condition: a key of :data:`CONDITIONS`.
        expect_fail: why the run is expected to fail (a known limitation), or None.
        time_limit: wall-clock limit of the run [s], or None for the sweep's.
        lighting: the repeat run's light (:func:`sim.spec.parse_lighting` spec), or None.
        kidnap: kidnappings, each ``"T"`` or ``"T:x,y,theta"``
            (:func:`sim.conditions.parse_kidnap`).
        obstacles: new cylinders, each ``"x,y,r"`` [m].
        camera: camera effects (:func:`sim.conditions.parse_camera` spec), or None.
    """

    name: str
    target: str | None = None
    start: Start = Start()
    seed: int = 0
    people: int = 0
    condition: str = "static"
    expect_fail: str | None = None
    time_limit: float | None = None
    lighting: str | None = None
    kidnap: tuple[str, ...] = ()
    obstacles: tuple[str, ...] = ()
    camera: str | None = None

    def conditions(self):
        """The run's :class:`sim.conditions.Conditions`."""
        from sim.conditions import parse_conditions

        return parse_conditions(self.lighting, self.kidnap, self.obstacles, self.camera)


@dataclass(frozen=True)
class Case:
    """One taught map and the runs on it.

    Attributes:
        id: unique within the sweep.
        world: a world spec (bundled name, TOML world file, ``random:SEED``).
        routes: route specs (``"x,y;x,y"`` [m] or ``"random:N"``), taught in order into one map;
            route ``i`` is labelled ``S{i}`` at its start and ``E{i}`` at its end and taught
            with seed ``teach_seed + i`` (as :func:`sim.runs.run_case`).
        teach_seed: seed of the random routes and of the teach odometry noise.
        runs: the repeat runs.
        family: the world family of the report (bundled name, ``random``, or a file's stem).
        expect_fail: every run of the case is expected to fail, for this reason.
        time_limit: default wall-clock limit of its runs [s], or None.
    """

    id: str
    world: str
    routes: tuple[str, ...]
    teach_seed: int
    runs: tuple[Run, ...]
    family: str
    expect_fail: str | None = None
    time_limit: float | None = None

    def run_expect(self, run: Run) -> str | None:
        """The reason ``run`` is expected to fail (its own, else the case's), or None."""
        return run.expect_fail or self.expect_fail


def family_of(world: str) -> str:
    """The world family of a spec: a bundled name as it is, ``random`` for ``random:SEED`` (and
    ``field``, ``warehouse``, ``plain`` for theirs: :data:`sim.catalog.GENERATORS`), a world
    file's stem."""
    from sim.catalog import family_of as generated  # specs only, no PyBullet

    if world == "random" or generated(world) is not None:
        return world.split(":", 1)[0]
    if world.endswith(".toml"):
        return Path(world).stem
    return world


def condition_of(people: int, lighting: str | None = None, kidnap: Sequence[str] = (),
                 obstacles: Sequence[str] = (), camera: str | None = None) -> str:  # fmt: skip
    """The condition a run has when it does not say: the first of ``kidnap``, ``obstacle``,
    ``lighting``, ``camera``, ``people`` it has, else ``static``."""
    for name, given in (("kidnap", kidnap), ("obstacle", obstacles), ("lighting", lighting),
                        ("camera", camera), ("people", people > 0)):  # fmt: skip
        if given:
            return name
    return "static"


# --------------------------------------------------------------------------- keys


#: Files that only turn records into the report (tables, JUnit, pictures): left out of
#: :func:`code_version`, so a change to them keeps a sweep's results (the report is always
#: written again from the records). ``cli_sweep.py`` is outside ``topo_nav/`` and ``sim/``.
REPORT_ONLY = ("sim/sweep/report.py", "sim/sweep/junit.py", "sim/sweep/plots.py")


@functools.cache
def code_version(root: str | None = None) -> str:
    """A hash of the source files of ``topo_nav/`` and ``sim/`` (``.py``, ``.toml``, ``.urdf``,
    ``.obj``; paths and contents) but :data:`REPORT_ONLY`, 16 hex digits. Computed once per
    process (on the client)."""
    base = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for pkg in ("topo_nav", "sim"):
        files = sorted(p for p in (base / pkg).rglob("*")
                       if p.suffix in (".py", ".toml", ".urdf", ".obj") and p.is_file()
                       and "__pycache__" not in p.parts
                       and p.relative_to(base).as_posix() not in REPORT_ONLY)  # fmt: skip
        for p in files:
            h.update(str(p.relative_to(base)).encode())
            h.update(b"\0")
            h.update(p.read_bytes())
            h.update(b"\0")
    return h.hexdigest()[:16]


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode()).hexdigest()[:20]


def world_digest(world: str) -> str | None:
    """A hash of a world file's bytes, or None for a bundled world (its file is in the code
    version) and for ``random:SEED``, ``field:SEED``, ... (the text says it all).

    Raises:
        InputError: a world file that cannot be read.
    """
    from sim.catalog import bundled_worlds, family_of

    if world == "random" or family_of(world) is not None or world in bundled_worlds():
        return None
    try:
        data = Path(world).read_bytes()
    except OSError as exc:
        raise InputError(f"world {world!r}: cannot read the world file ({exc.strerror})") from None
    return hashlib.sha256(data).hexdigest()[:20]


def teach_content(case: Case) -> dict:
    """What a case's map depends on: world (and a world file's bytes), routes, teach seed."""
    return {"world": case.world, "world_file": world_digest(case.world),
            "routes": list(case.routes), "teach_seed": case.teach_seed}  # fmt: skip


def case_key(case: Case, version: str) -> str:
    """Key of a case's map: its world (a world file's contents too), routes and teach seed,
    and the code version."""
    return _digest({"teach": teach_content(case), "code": version})


def run_key(case: Case, run: Run, version: str) -> str:
    """Key of a run: everything of the run and its case (id, family, expectations included,
    since the record carries them; a world file's contents) and the code version."""
    content = {k: v for k, v in asdict(case).items() if k != "runs"}
    content["world_file"] = world_digest(case.world)
    return _digest({"case": content, "run": asdict(run), "code": version})


# --------------------------------------------------------------------------- parsing


def load_cases(path: str | Path) -> tuple[Case, ...]:
    """Read a TOML cases file.

    Raises:
        InputError: unreadable, not TOML, or a bad field (the message names the file, the case
            and the field).
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except OSError as exc:
        raise InputError(f"{p}: cannot read the cases file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{p}: not a TOML file ({exc})") from None
    return parse_cases(data, source=str(p), base=p.parent)


def parse_cases(data: Mapping[str, Any], source: str = "<cases>",
                base: Path | None = None) -> tuple[Case, ...]:  # fmt: skip
    """Check a parsed cases document (``{"case": [...]}``) and turn it into :class:`Case`
    values; ``base`` resolves relative world files."""
    extra = set(data) - {"case"}
    if extra:
        raise InputError(f"{source}: unknown top-level key(s) {sorted(extra)}; expected [[case]]")
    raw = data.get("case")
    if not isinstance(raw, list) or not raw:
        raise InputError(f"{source}: expected at least one [[case]] table")
    cases = [_parse_case(c, source, k, base) for k, c in enumerate(raw)]
    check_unique(cases, source)
    return tuple(cases)


def check_unique(cases: Sequence[Case], source: str = "<cases>") -> None:
    """Raise :class:`InputError` on two cases with one id."""
    seen: set[str] = set()
    for c in cases:
        if c.id in seen:
            raise InputError(f"{source}: case {c.id!r}: id: used by two cases")
        seen.add(c.id)


def select(cases: Sequence[Case], patterns: Sequence[str]) -> tuple[Case, ...]:
    """The runs named ``CASE/RUN`` that match any of the shell-style ``patterns`` (``"*/dusk"``,
    ``"field3/*"``, ``"office/static"``); a case left without runs is dropped (its map is not
    taught). No pattern: every run.

    Raises:
        InputError: no run matches.
    """
    if not patterns:
        return tuple(cases)
    kept = []
    for case in cases:
        runs = tuple(r for r in case.runs
                     if any(fnmatch.fnmatchcase(f"{case.id}/{r.name}", p) for p in patterns))
        if runs:
            kept.append(replace(case, runs=runs))
    if not kept:
        names = ", ".join(f"{c.id}/{r.name}" for c in cases for r in c.runs[:2])
        raise InputError(f"expected --only patterns matching CASE/RUN names (e.g. {names}, ...), "
                         f"got {', '.join(map(repr, patterns))}: no run matches")
    return tuple(kept)


def _where(source: str, case: str, field: str) -> str:
    return f"{source}: case {case}: {field}"


def _text(value: Any, where: str, pattern: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise InputError(f"{where}: expected {pattern}, got {value!r}")
    return value.strip()


def _number(value: Any, where: str, allowed: Range) -> Any:
    if not allowed.contains(value):
        raise InputError(f"{where}: expected {allowed.describe()}, got {value!r}")
    return value


def _numbers(value: Any, n: int, where: str, what: str) -> tuple[float, ...]:
    items = value.split(",") if isinstance(value, str) else value
    try:
        if not isinstance(items, list | tuple) or len(items) != n:
            raise ValueError
        out = tuple(float(v) for v in items)
        if isinstance(value, list) and any(isinstance(v, bool) for v in value):
            raise ValueError
        if not all(math.isfinite(v) for v in out):
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(f"{where}: expected {what}, got {value!r}") from None
    return out


#: The floor rectangle of a world: (x0, y0, x1, y1) [m].
Bounds = tuple[float, float, float, float]


def _world(value: Any, where: str, base: Path | None) -> tuple[str, Bounds]:
    """The world spec and its floor's extent (from the spec alone: no PyBullet)."""
    from sim.world import resolve_spec  # light: specs only, no PyBullet

    text = _text(value, where, "a world spec (bundled name, world file, random:SEED)")
    if text.endswith(".toml") and base is not None and not Path(text).is_absolute():
        candidate = base / text
        text = str(candidate) if candidate.exists() else text
    try:
        spec = resolve_spec(text)
    except TopoNavError as exc:
        raise InputError(f"{where}: {exc}") from None
    (x0, y0), (sx, sy) = spec.floor.origin, spec.floor.size
    return text, (x0, y0, x0 + sx, y0 + sy)


def _inside(x: float, y: float, floor: Bounds | None) -> bool:
    return floor is None or (floor[0] <= x <= floor[2] and floor[1] <= y <= floor[3])


def _floor_text(floor: Bounds) -> str:
    return f"x in [{floor[0]:g}, {floor[2]:g}], y in [{floor[1]:g}, {floor[3]:g}] (the floor)"


def _route(value: Any, where: str, floor: Bounds | None = None) -> str:
    from sim.runs import parse_route, random_route_size

    text = _text(value, where, "a route 'x,y;x,y' or 'random:N'")
    n = random_route_size(text, where)
    if n is not None:
        _number(n, where + " (N of random:N)", Range(2, 50, integer=True))
        return text
    try:
        points = parse_route(text)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None
    bad = next((k for k, p in enumerate(points) if not all(map(math.isfinite, p))), None)
    if bad is not None:
        raise InputError(f"{where}: route point {bad + 1}: expected finite 'x,y' numbers [m], "
                         f"got {points[bad][0]:g},{points[bad][1]:g}")  # fmt: skip
    out = next((k for k, p in enumerate(points) if not _inside(*p, floor)), None)
    if out is not None:
        raise InputError(f"{where}: route point {out + 1}: expected {_floor_text(floor)}, "
                         f"got {points[out][0]:g},{points[out][1]:g}")  # fmt: skip
    return text


def _limit(value: Any, where: str) -> float | None:
    if value is None:
        return None
    return float(_number(value, where, POSITIVE))


def _parse_case(raw: Any, source: str, index: int, base: Path | None) -> Case:
    label = f"#{index + 1}"
    if not isinstance(raw, dict):
        raise InputError(f"{source}: case {label}: expected a table, got {raw!r}")
    if "id" in raw and isinstance(raw["id"], str):
        label = repr(raw["id"])
    unknown = set(raw) - _CASE_KEYS
    if unknown:
        raise InputError(f"{_where(source, label, sorted(unknown)[0])}: unknown key; expected "
                         f"one of {sorted(_CASE_KEYS)}")  # fmt: skip
    for key in ("id", "world", "routes"):
        if key not in raw:
            raise InputError(f"{_where(source, label, key)}: missing")
    cid = _text(raw["id"], _where(source, label, "id"), "a non-empty string")
    if "/" in cid:
        raise InputError(f"{_where(source, label, 'id')}: expected no '/', got {cid!r}")
    world, floor = _world(raw["world"], _where(source, label, "world"), base)
    routes_raw = raw["routes"]
    if isinstance(routes_raw, str):
        routes_raw = [routes_raw]
    if not isinstance(routes_raw, list) or not routes_raw:
        raise InputError(f"{_where(source, label, 'routes')}: expected a route or a list of "
                         f"routes, got {raw['routes']!r}")  # fmt: skip
    routes = tuple(_route(r, _where(source, label, f"routes[{k}]"), floor)
                   for k, r in enumerate(routes_raw))  # fmt: skip
    teach_seed = _number(raw.get("teach_seed", 0), _where(source, label, "teach_seed"), SEED)
    family = _text(raw.get("family", family_of(world)), _where(source, label, "family"),
                   "a non-empty string")  # fmt: skip
    expect = raw.get("expect_fail")
    if expect is not None:
        expect = _text(expect, _where(source, label, "expect_fail"), "a reason (a string)")
    limit = _limit(raw.get("time_limit"), _where(source, label, "time_limit"))
    runs_raw = raw.get("run", [{"name": "end"}])
    if not isinstance(runs_raw, list) or not runs_raw:
        raise InputError(f"{_where(source, label, 'run')}: expected [[case.run]] tables")
    runs = tuple(_parse_run(r, source, label, k, len(routes), floor)
                 for k, r in enumerate(runs_raw))  # fmt: skip
    names = [r.name for r in runs]
    dup = next((n for n in names if names.count(n) > 1), None)
    if dup is not None:
        raise InputError(f"{_where(source, label, 'run')}: name {dup!r} used by two runs")
    return Case(cid, world, routes, teach_seed, runs, family, expect, limit)


def _parse_run(raw: Any, source: str, case: str, index: int, n_routes: int,
               floor: Bounds | None = None) -> Run:  # fmt: skip
    here = f"run #{index + 1}"
    if not isinstance(raw, dict):
        raise InputError(f"{_where(source, case, here)}: expected a table, got {raw!r}")
    if isinstance(raw.get("name"), str):
        here = f"run {raw['name']!r}"

    def w(key: str) -> str:
        return _where(source, case, f"{here}: {key}")

    unknown = set(raw) - _RUN_KEYS
    if unknown:
        raise InputError(f"{w(sorted(unknown)[0])}: unknown key; expected one of "
                         f"{sorted(_RUN_KEYS)}")  # fmt: skip
    if "name" not in raw:
        raise InputError(f"{w('name')}: missing")
    name = _text(raw["name"], w("name"), "a non-empty string")
    if "/" in name:
        raise InputError(f"{w('name')}: expected no '/', got {name!r}")
    target = raw.get("target")
    if target is not None:
        if isinstance(target, int) and not isinstance(target, bool):
            target = str(_number(target, w("target"), COUNT))
        target = _text(target, w("target"), "a label, a node id or 'mid:I'")
        if target.startswith("mid:"):
            try:
                i = int(target[4:])
            except ValueError:
                raise InputError(f"{w('target')}: expected 'mid:I' with I an integer, got "
                                 f"{target!r}") from None  # fmt: skip
            _number(i, w("target") + " (I of mid:I)", Range(0, n_routes - 1, integer=True))
        elif not target.isdigit():
            label = _LABEL.fullmatch(target)
            if label is None or int(label.group(2)) >= n_routes:
                raise InputError(f"{w('target')}: expected a label S{{i}} or E{{i}} with i in "
                                 f"[0, {n_routes - 1}] (the case's routes), a node id or "
                                 f"'mid:I', got {target!r}")  # fmt: skip
    if "start" in raw and "start_offset" in raw:
        raise InputError(f"{w('start')}: give start or start_offset, not both")
    start = Start()
    if "start" in raw:
        start = Start("pose", _numbers(raw["start"], 3, w("start"),
                                       "'x,y,theta' or [x, y, theta] numbers [m, m, rad]"))
        if not _inside(*start.values[:2], floor):
            raise InputError(f"{w('start')}: expected {_floor_text(floor)}, got "
                             f"{start.values[0]:g},{start.values[1]:g}")  # fmt: skip
    elif "start_offset" in raw:
        start = Start("offset", _numbers(raw["start_offset"], 2, w("start_offset"),
                                         "'lateral,turn' or [lateral, turn] numbers [m, rad]"))
    seed = _number(raw.get("seed", 0), w("seed"), SEED)
    people = _number(raw.get("people", 0), w("people"), PEOPLE)
    given = _run_conditions(raw, w, floor)
    condition = raw.get("condition", condition_of(people, **given))
    if condition not in CONDITIONS:
        raise InputError(f"{w('condition')}: expected one of {sorted(CONDITIONS)}, got "
                         f"{condition!r}")  # fmt: skip
    has = {"people": people > 0, **{k: bool(v) for k, v in given.items()}}
    needs = _CONDITION_FIELD.get(condition)
    if (needs is None and any(has.values())) or (needs is not None and not has[needs]):
        what = {k: raw[k] for k in has if k in raw} or "none of them"
        raise InputError(f"{w('condition')}: {condition!r} with {what}; expected "
                         f"{CONDITIONS[condition]}")  # fmt: skip
    expect = raw.get("expect_fail")
    if expect is not None:
        expect = _text(expect, w("expect_fail"), "a reason (a string)")
    limit = _limit(raw.get("time_limit"), w("time_limit"))
    return Run(name, target, start, seed, people, condition, expect, limit, **given)


def _strings(value: Any, where: str, what: str) -> list[str]:
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, list) or not all(isinstance(v, str) for v in items):
        raise InputError(f"{where}: expected {what} or a list of them, got {value!r}")
    return items


def _run_conditions(raw: Mapping[str, Any], w, floor: Bounds | None) -> dict[str, Any]:
    """The run's ``lighting``, ``kidnap``, ``obstacles`` and ``camera``, checked
    (:mod:`sim.conditions`) and in a canonical form (what the run key hashes)."""
    from sim.conditions import (
        camera_text,
        parse_camera,
        parse_conditions,
        parse_kidnap,
        parse_lighting_spec,
        parse_obstacle,
    )

    out: dict[str, Any] = {"lighting": None, "kidnap": (), "obstacles": (), "camera": None}
    if "lighting" in raw:
        if not isinstance(raw["lighting"], str):
            raise InputError(f"{w('lighting')}: expected a lighting spec (a string), got "
                             f"{raw['lighting']!r}")  # fmt: skip
        out["lighting"] = parse_lighting_spec(raw["lighting"], w("lighting"))
    if "kidnap" in raw:
        items = _strings(raw["kidnap"], w("kidnap"), "'T' or 'T:x,y,theta' [s; m, m, rad]")
        out["kidnap"] = tuple(parse_kidnap(k, w("kidnap")).text() for k in items)
        parse_conditions(kidnap=out["kidnap"], where=w(""))  # times in increasing order
    if "obstacles" in raw:
        obs = [parse_obstacle(o, w("obstacles"))
               for o in _strings(raw["obstacles"], w("obstacles"), "'x,y,r' [m]")]  # fmt: skip
        off = next((o for o in obs if not _inside(o.x, o.y, floor)), None)
        if off is not None:
            raise InputError(f"{w('obstacles')}: expected centres with {_floor_text(floor)}, "
                             f"got {off.text()}")  # fmt: skip
        out["obstacles"] = tuple(o.text() for o in obs)
    if "camera" in raw:
        if not isinstance(raw["camera"], str):
            raise InputError(f"{w('camera')}: expected camera effects 'field=value,...' (a "
                             f"string), got {raw['camera']!r}")  # fmt: skip
        out["camera"] = camera_text(parse_camera(raw["camera"], w("camera")))
        if not out["camera"]:
            raise InputError(f"{w('camera')}: expected at least one effect other than its "
                             f"default, got {raw['camera']!r}")  # fmt: skip
    return out
