"""The built-in sweep suites, generated from seeds (no data files).

- ``smoke``: one case in the office, a 2.5 m route taught once, 2 runs (to its end, and to its
  middle from 0.3 m off the start): about 15 s on two workers here (cluster start included),
  for CI.
- ``standard``: the 30 cases of the former ``benchmarks/bench_nav.py`` (20 static, 10 with 4
  people), same worlds, routes, seeds, offsets and people, one run each, so its figures compare
  with bench_nav's (frozen in ``tests/test_sweep_cases.py``); 28 maps, since
  ``office_offset`` and ``two_rooms_offset`` share the maps of ``office`` and ``two_rooms``.
- ``full``: 43 worlds (``random:1`` .. ``random:40`` and the three bundled ones), one map
  each, 5 runs per map (to the end, to the middle, to the end from 0.4 m off and turned 90
  deg, and with 4 people to the end and to the middle): 215 runs.
- ``generalize``: teach under one condition, repeat under others (:mod:`sim.conditions`): 6
  maps x 8 runs (static, people, lighting low_sun, dusk and one more preset, a kidnapping,
  an obstacle with room round it, camera effects), 3 maps of the field, warehouse and plain
  families x 6 and two blocked routes: 69 runs.
- ``generalize-smoke``: its 4 conditions on the smoke suite's short route, for CI.
- ``holdout``: generalize's runs in 6 worlds no threshold was chosen in (``random:11``,
  ``random:12``, ``random:18``, ``field:4``, ``warehouse:4``, ``plain:4``): 42 runs. A change
  tuned on generalize is checked here for what it costs elsewhere.
"""

from __future__ import annotations

import math

from sim.sweep.cases import Case, Run, Start, check_unique, condition_of, family_of, parse_cases
from topo_nav.errors import InputError

OFFICE = "1.5,1.5;4.5,1.6;8.0,1.4;8.5,4.2"
CORRIDOR = "1.0,1.0;10.0,1.0"
CORRIDOR_TURN = "10.0,1.0;19.0,1.0;19.0,5.0"
TWO_ROOMS = "1.5,2.5;6.0,2.6;9.5,2.5"

# (name, world, routes, target, start_offset, seed): bench_nav's STATIC, in its order
_BENCH_STATIC: list[tuple[str, str, tuple[str, ...], str | None, tuple[float, float], int]] = [
    ("office", "office", (OFFICE,), None, (0.0, 0.0), 0),
    ("office_desks", "office", ("1.6,5.0;4.4,4.3;5.6,5.6;8.3,6.5",), None, (0.0, 0.0), 0),
    ("office_back", "office", ("8.5,4.2;8.0,1.4;4.5,1.6",), None, (0.0, 0.0), 0),
    ("corridor", "corridor_loop", (CORRIDOR,), None, (0.0, 0.0), 0),
    ("corridor_turn", "corridor_loop", (CORRIDOR_TURN,), None, (0.0, 0.0), 0),
    ("corridor_north", "corridor_loop", ("1.0,7.0;1.0,13.0;10.0,13.0",), None, (0.0, 0.0), 0),
    ("two_rooms", "two_rooms", (TWO_ROOMS,), None, (0.0, 0.0), 0),
    ("two_rooms_corner", "two_rooms", ("4.8,4.0;6.0,2.6;11.0,0.9",), None, (0.0, 0.0), 0),
    *((f"random{s}", f"random:{s}", ("random:3",), None, (0.0, 0.0), s) for s in range(1, 9)),
    ("office_offset", "office", (OFFICE,), None, (0.5, math.pi / 2), 0),
    ("two_rooms_offset", "two_rooms", (TWO_ROOMS,), None, (0.4, -math.pi / 2), 0),
    ("office_join", "office", ("1.5,1.5;4.5,1.6;8.0,1.4", "4.5,0.8;4.4,4.3;5.6,5.6"), "E1",
     (0.0, 0.0), 0),
    ("corridor_join", "corridor_loop", (CORRIDOR, "10.0,1.0;10.25,6.5"), "E1", (0.0, 0.0), 0),
]  # fmt: skip
#: bench_nav's PEOPLE: these STATIC cases again with 4 people and seed + 100 (teach and run)
_BENCH_PEOPLE = (0, 1, 3, 4, 6, 7, 8, 9, 10, 18)


def _start(offset: tuple[float, float]) -> Start:
    return Start("offset", offset) if any(offset) else Start()


def _case(cid: str, world: str, routes: tuple[str, ...], runs: tuple[Run, ...],
          teach_seed: int) -> Case:  # fmt: skip
    return Case(cid, world, routes, teach_seed, runs, family_of(world))


def smoke() -> tuple[Case, ...]:
    """One office case, a 2.5 m route, two runs."""
    runs = (Run("end"), Run("mid_offset", target="mid:0", start=Start("offset", (0.3, 0.5))))
    return (_case("office_short", "office", ("1.5,1.5;4.0,1.6",), runs, 0),)


def standard() -> tuple[Case, ...]:
    """bench_nav's 30 cases, one case (one map) and one run each."""
    out = []
    for name, world, routes, target, offset, seed in _BENCH_STATIC:
        out.append(_case(name, world, routes, (Run("run", target, _start(offset), seed),), seed))
    for k in _BENCH_PEOPLE:
        name, world, routes, target, offset, seed = _BENCH_STATIC[k]
        s = seed + 100
        run = Run("run", target, _start(offset), s, 4, condition_of(4))
        out.append(_case(name + "_people", world, routes, (run,), s))
    return tuple(out)


def _full_runs(seed: int) -> tuple[Run, ...]:
    return (
        Run("end", seed=seed),
        Run("middle", target="mid:0", seed=seed),
        Run("offset", start=Start("offset", (0.4, math.pi / 2)), seed=seed),
        Run("people", seed=seed + 100, people=4, condition="people"),
        Run("people_middle", target="mid:0", seed=seed + 200, people=4, condition="people"),
    )


def full() -> tuple[Case, ...]:
    """43 worlds x 5 runs: random:1..40 (a random 4-waypoint route each) and the bundled
    worlds (bench_nav's first route in each)."""
    out = [_case(f"random{s}", f"random:{s}", ("random:4",), _full_runs(s), s)
           for s in range(1, 41)]  # fmt: skip
    for world, route in (("office", OFFICE), ("corridor_loop", CORRIDOR_TURN),
                         ("two_rooms", TWO_ROOMS)):  # fmt: skip
        out.append(_case(world, world, (route,), _full_runs(0), 0))
    return tuple(out)


#: The corridor loop both ways round, from its south-west corner to the top of its middle
#: corridor: east then north, and north then east.
LOOP_EAST = "1.0,1.0;10.25,1.0;10.25,12.9"
LOOP_WEST = "1.0,1.0;1.0,12.9;10.25,12.9"

#: The camera effects of the ``generalize`` suite: brighter exposure, noise, motion blur,
#: a frame dropped every 20 and a freeze every 50.
CAMERA = "gain=1.4,noise=6,blur=0.05,drop=0.05,freeze=0.02"
#: generalize's maps: (id, world, routes, a point on the taught path with room to detour round
#: an obstacle there (x, y) [m], the third lighting preset). The random worlds' points lie on
#: their ``random:3`` routes (taught with seed = the world's), at 45 % of the length; random1's
#: at 45 % of the path the runs take to E0 (2.4 m over a loop closure: the route's 45 % point
#: is off it, and the obstacle runs met nothing).
_GENERAL: list[tuple[str, str, tuple[str, ...], tuple[float, float], str]] = [
    ("office", "office", (OFFICE,), (3.0, 1.55), "dim"),
    ("two_rooms", "two_rooms", (TWO_ROOMS,), (3.5, 2.55), "bright"),
    ("corridor", "corridor_loop", (CORRIDOR_TURN,), (14.5, 0.75), "side"),
    ("random1", "random:1", ("random:3",), (3.61, 5.75), "warm"),
    ("random3", "random:3", ("random:3",), (9.4, 1.11), "dim"),
    ("random5", "random:5", ("random:3",), (4.31, 7.99), "side"),
]  # fmt: skip
#: generalize's maps in the new families (sim/families): an outdoor field, a warehouse of
#: identical racks, plain rooms and a corridor of identical doors; ``random:2`` routes (taught
#: with seed = the world's), the detour point at 45 % of the length, 6 runs each (no people,
#: one lighting preset less).
_NEW_FAMILIES: list[tuple[str, str, tuple[float, float]]] = [
    ("field3", "field:3", (4.49, 9.15)),
    ("warehouse2", "warehouse:2", (13.88, 11.56)),
    ("plain3", "plain:3", (16.32, 5.35)),
]  # fmt: skip


def _general_runs(seed: int, detour: tuple[float, float], third: str) -> list[dict]:
    return [
        {"name": "static", "seed": seed},
        {"name": "people", "seed": seed + 100, "people": 4},
        {"name": "low_sun", "seed": seed, "lighting": "low_sun"},
        {"name": "dusk", "seed": seed, "lighting": "dusk"},
        {"name": third, "seed": seed, "lighting": third},
        {"name": "kidnap", "seed": seed, "kidnap": "15"},
        {"name": "obstacle", "seed": seed, "obstacles": f"{detour[0]},{detour[1]},0.25"},
        {"name": "camera", "seed": seed, "camera": CAMERA},
    ]


#: holdout's maps: worlds of every family whose seeds no session tuned on, routes as in
#: generalize (``random:3`` in the random family, ``random:2`` in the others, taught with seed =
#: the world's), the detour point at 45 % of the route's length (random12's at 45 % of the
#: path its runs take to E0, over a loop closure that leaves the route's point aside), the
#: third lighting preset.
_HOLDOUT: list[tuple[str, str, tuple[float, float], str | None]] = [
    ("random11", "random:11", (6.35, 1.52), "warm"),
    ("random12", "random:12", (3.12, 1.48), "side"),
    ("random18", "random:18", (10.84, 1.68), "dim"),
    ("field4", "field:4", (6.9, 17.02), None),
    ("warehouse4", "warehouse:4", (20.48, 18.35), None),
    ("plain4", "plain:4", (12.69, 5.43), None),
]  # fmt: skip


def _family_doc(cid: str, world: str, detour: tuple[float, float], third: str | None) -> dict:
    """A map of ``world`` (seeded by the world's number) and generalize's runs: 8 with a third
    lighting preset, else the 6 without people and the third preset."""
    seed = int(world.split(":")[1])
    runs = _general_runs(seed, detour, third or "dim")
    if third is None:
        runs = [r for r in runs if r["name"] not in ("people", "dim")]
    n = 3 if world.startswith("random:") else 2
    return {"id": cid, "world": world, "routes": [f"random:{n}"], "teach_seed": seed,
            "run": runs}  # fmt: skip


def holdout() -> tuple[Case, ...]:
    """generalize's conditions in 6 worlds never tuned on: 3 random layouts x 8 runs, a field,
    a warehouse and plain rooms x 6 runs (42 runs)."""
    docs = [_family_doc(*row) for row in _HOLDOUT]
    return parse_cases({"case": docs}, source="suite holdout")


def generalize() -> tuple[Case, ...]:
    """Teach in one world, repeat under other conditions: 6 maps (3 bundled worlds, 3 random)
    x 8 runs (static, people, 3 lighting presets, a kidnapping at 15 s, an obstacle on the
    taught path with room round it, camera effects), 3 maps of the new families (field,
    warehouse, plain) x 6 runs (without people and the third preset), an obstacle that blocks
    the office's only route, and a corridor loop taught both ways round with its middle
    corridor blocked."""
    docs = []
    for cid, world, routes, detour, third in _GENERAL:
        seed = int(world.split(":")[1]) if world.startswith("random:") else 0
        docs.append({"id": cid, "world": world, "routes": list(routes), "teach_seed": seed,
                     "run": _general_runs(seed, detour, third)})  # fmt: skip
    docs += [_family_doc(cid, world, detour, None) for cid, world, detour in _NEW_FAMILIES]
    docs[0]["run"].append({
        "name": "blocked", "obstacles": "9.25,3.0,0.6",
        "expect_fail": "the only taught route is blocked: the navigator should stop, 'blocked'"})
    docs.append({"id": "corridor_loop", "world": "corridor_loop",
                 "routes": [LOOP_EAST, LOOP_WEST], "run": [
                     {"name": "static", "target": "E0"},
                     {"name": "blocked", "target": "E0", "obstacles": "10.25,4.0,0.9"}]})
    return parse_cases({"case": docs}, source="suite generalize")



def generalize_smoke() -> tuple[Case, ...]:
    """generalize in little, for CI: the smoke suite's 2.5 m office route under dusk, camera
    effects, a kidnapping at 6 s and an obstacle beside the route."""
    runs = [{"name": "dusk", "lighting": "dusk"}, {"name": "camera", "camera": CAMERA},
            {"name": "kidnap", "kidnap": "6"}, {"name": "obstacle", "obstacles": "2.75,1.2,0.2"}]
    doc = {"id": "office_short", "world": "office", "routes": ["1.5,1.5;4.0,1.6"], "run": runs}
    return parse_cases({"case": [doc]}, source="suite generalize-smoke")


SUITES = {"smoke": smoke, "standard": standard, "full": full, "generalize": generalize,
          "generalize-smoke": generalize_smoke, "holdout": holdout}


def suite(name: str) -> tuple[Case, ...]:
    """A built-in suite by name.

    Raises:
        InputError: not one of :data:`SUITES`.
    """
    if name not in SUITES:
        raise InputError(f"expected a suite name {sorted(SUITES)} or a cases file, got {name!r}")
    cases = SUITES[name]()
    check_unique(cases, f"suite {name}")
    return cases


def load(suite_or_file: str) -> tuple[Case, ...]:
    """A built-in suite's name or a TOML cases file (``sim.sweep.cases.load_cases``)."""
    from pathlib import Path

    from sim.sweep.cases import load_cases

    if suite_or_file in SUITES:
        return suite(suite_or_file)
    if suite_or_file.endswith(".toml") or Path(suite_or_file).exists():
        return load_cases(suite_or_file)
    return suite(suite_or_file)
