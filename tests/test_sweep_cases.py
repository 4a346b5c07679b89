"""Sweep cases (sim/sweep/cases.py) and built-in suites (sim/sweep/suites.py): parsing, every
bad field, the content keys, and the suites' sizes (counted, not run)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import pytest

from sim.sweep.cases import (
    Case,
    Run,
    Start,
    case_key,
    code_version,
    family_of,
    load_cases,
    parse_cases,
    run_key,
)
from sim.sweep.suites import full, load, smoke, standard, suite
from topo_nav.errors import InputError

GOOD = """
[[case]]
id = "office"
world = "office"
routes = ["1.5,1.5;4.5,1.6", "4.5,0.8;4.4,4.3"]
teach_seed = 3
expect_fail = "the join is flaky"

[[case.run]]
name = "end"

[[case.run]]
name = "people"
target = "mid:1"
people = 4
seed = 100
start_offset = [0.5, 1.5708]

[[case.run]]
name = "pose"
target = 3
start = "1.5,1.6,0.1"
time_limit = 60

[[case]]
id = "rnd"
world = "random:7"
routes = "random:3"
"""


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "cases.toml"
    p.write_text(text)
    return p


def test_good_file(tmp_path):
    office, rnd = load_cases(_write(tmp_path, GOOD))
    assert office.routes == ("1.5,1.5;4.5,1.6", "4.5,0.8;4.4,4.3")
    assert office.teach_seed == 3
    assert office.family == "office"
    assert [r.name for r in office.runs] == ["end", "people", "pose"]
    end, people, pose = office.runs
    assert end == Run("end")
    assert people.condition == "people" and people.people == 4 and people.seed == 100
    assert people.start == Start("offset", (0.5, 1.5708))
    assert people.target == "mid:1"
    assert pose.target == "3" and pose.start == Start("pose", (1.5, 1.6, 0.1))
    assert pose.time_limit == 60.0
    assert office.run_expect(end) == "the join is flaky"
    # defaults: one run "end", seed 0, family "random" of random:SEED
    assert rnd.family == "random" and rnd.routes == ("random:3",) and rnd.teach_seed == 0
    assert rnd.runs == (Run("end"),)


def test_family_of():
    assert family_of("office") == "office"
    assert family_of("random:12") == "random"
    assert family_of("worlds/my_lab.toml") == "my_lab"
    assert [family_of(w) for w in ("field:3", "warehouse:0", "plain:12")] == [
        "field", "warehouse", "plain"]


def test_world_file_relative_to_the_cases_file(tmp_path):
    shutil.copytree(Path(__file__).resolve().parents[1] / "sim" / "worlds", tmp_path / "w")
    (tmp_path / "w" / "office.toml").rename(tmp_path / "w" / "lab.toml")
    (case,) = load_cases(_write(tmp_path, 'case = [{id = "a", world = "w/lab.toml", '
                                          'routes = "1.5,1.5;3,1.5"}]\n'))
    assert case.world == str(tmp_path / "w" / "lab.toml")
    assert case.family == "lab"


BAD = [
    # (replace this text of a one-case file, with this, the field the message must name)
    ('world = "office"', 'world = "no_such_world"', "world"),
    ('world = "office"', "world = 3", "world"),
    ('routes = "1.5,1.5;3,1.5"', 'routes = "1.5,1.5"', "routes[0]"),
    ('routes = "1.5,1.5;3,1.5"', 'routes = "random:x"', "routes[0]"),
    ('routes = "1.5,1.5;3,1.5"', 'routes = "random:1"', "routes[0]"),
    ('routes = "1.5,1.5;3,1.5"', "routes = []", "routes"),
    ('id = "c1"', 'id = ""', "id"),
    ('id = "c1"', 'id = "a/b"', "id"),
    ('teach_seed = 0', "teach_seed = -1", "teach_seed"),
    ('teach_seed = 0', "teach_seed = 1.5", "teach_seed"),
    ('teach_seed = 0', 'teach_seed = 0\ncolour = "red"', "colour"),
    ('teach_seed = 0', "teach_seed = 0\ntime_limit = 0", "time_limit"),
    ('teach_seed = 0', "teach_seed = 0\nexpect_fail = 1", "expect_fail"),
    ('name = "r1"', "name = 1", "name"),
    ('name = "r1"', 'name = "r1"\npeople = -1', "people"),
    ('name = "r1"', 'name = "r1"\npeople = 2\ncondition = "static"', "condition"),
    ('name = "r1"', 'name = "r1"\ncondition = "people"', "condition"),
    ('name = "r1"', 'name = "r1"\ncondition = "fog"', "condition"),
    ('name = "r1"', 'name = "r1"\nseed = true', "seed"),
    ('name = "r1"', 'name = "r1"\nstart = "1,2"', "start"),
    ('name = "r1"', 'name = "r1"\nstart = [1, 2, "x"]', "start"),
    ('name = "r1"', 'name = "r1"\nstart_offset = [0.5]', "start_offset"),
    ('name = "r1"', 'name = "r1"\nstart = "1,2,3"\nstart_offset = "0,1"', "start"),
    ('name = "r1"', 'name = "r1"\ntarget = "mid:3"', "target"),
    ('name = "r1"', 'name = "r1"\ntarget = -2', "target"),
    ('name = "r1"', 'name = "r1"\nspeed = 2', "speed"),
    ('name = "r1"', 'name = "r1"\ntime_limit = -5', "time_limit"),
    ('name = "r1"', 'name = "r1"\nexpect_fail = ""', "expect_fail"),
    # the conditions between teach and repeat (sim/conditions.py)
    ('name = "r1"', 'name = "r1"\nlighting = "noon"', "lighting"),
    ('name = "r1"', 'name = "r1"\nlighting = 3', "lighting"),
    ('name = "r1"', 'name = "r1"\nlighting = "ambient=-1"', "lighting"),
    ('name = "r1"', 'name = "r1"\nkidnap = "soon"', "kidnap"),
    ('name = "r1"', 'name = "r1"\nkidnap = "-3"', "kidnap"),
    ('name = "r1"', 'name = "r1"\nkidnap = "10:1,2"', "kidnap"),
    ('name = "r1"', 'name = "r1"\nkidnap = ["20", "10"]', "kidnap"),
    ('name = "r1"', 'name = "r1"\nkidnap = 10', "kidnap"),
    ('name = "r1"', 'name = "r1"\nobstacles = "3,1.5"', "obstacles"),
    ('name = "r1"', 'name = "r1"\nobstacles = "3,1.5,0"', "obstacles"),
    ('name = "r1"', 'name = "r1"\nobstacles = "3,1.5,3.5"', "obstacles"),
    ('name = "r1"', 'name = "r1"\nobstacles = ["30,1.5,0.3"]', "obstacles"),
    ('name = "r1"', 'name = "r1"\ncamera = "gain=20"', "camera"),
    ('name = "r1"', 'name = "r1"\ncamera = "fog=1"', "camera"),
    ('name = "r1"', 'name = "r1"\ncamera = "noise=x"', "camera"),
    ('name = "r1"', 'name = "r1"\ncamera = "gain=1"', "camera"),
    ('name = "r1"', 'name = "r1"\ncamera = "drop=1.5"', "camera"),
    ('name = "r1"', 'name = "r1"\ncondition = "kidnap"', "condition"),
    ('name = "r1"', 'name = "r1"\nlighting = "dusk"\ncondition = "static"', "condition"),
    ('name = "r1"', 'name = "r1"\nlighting = "dusk"\ncondition = "camera"', "condition"),
    # values that parse but would fail (exit 1) only when the task runs
    ('routes = "1.5,1.5;3,1.5"', 'routes = "1.5,1.5;nan,1.5"', "routes[0]"),
    ('routes = "1.5,1.5;3,1.5"', 'routes = "1.5,1.5;3,inf"', "routes[0]"),
    ('name = "r1"', 'name = "r1"\ntarget = "E5"', "target"),
    ('name = "r1"', 'name = "r1"\ntarget = "S1"', "target"),  # one route: S0 and E0 only
    ('name = "r1"', 'name = "r1"\ntarget = "goal"', "target"),
    ('name = "r1"', 'name = "r1"\nstart = "nan,1.5,0"', "start"),
    ('name = "r1"', 'name = "r1"\nstart = [1.5, inf, 0.0]', "start"),
    # outside the office's floor (10 x 8 m from the origin, sim/worlds/office.toml)
    ('routes = "1.5,1.5;3,1.5"', 'routes = "1.5,1.5;30,1.5"', "routes[0]"),
    ('routes = "1.5,1.5;3,1.5"', 'routes = "-1,1.5;3,1.5"', "routes[0]"),
    ('name = "r1"', 'name = "r1"\nstart = "1.5,9,0"', "start"),
]
ONE = """
[[case]]
id = "c1"
world = "office"
routes = "1.5,1.5;3,1.5"
teach_seed = 0

[[case.run]]
name = "r1"
"""


@pytest.mark.parametrize(("old", "new", "field"), BAD, ids=[f"{b[2]}:{b[1]}" for b in BAD])
def test_bad_field_names_file_case_and_field(tmp_path, old, new, field):
    assert old in ONE
    path = _write(tmp_path, ONE.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_cases(path)
    msg = str(err.value)
    assert str(path) in msg
    assert "case " in msg and ("case 'c1'" in msg or field == "id")
    assert field in msg
    if "run" in new:  # a run's field names the run
        assert "run 'r1'" in msg


def test_the_seed_range_reads_exactly():
    with pytest.raises(InputError, match=r"teach_seed: expected an integer in \[0, 4294967295\]"):
        parse_cases({"case": [{"id": "a", "world": "office", "routes": "1,1;2,2",
                               "teach_seed": 2**32}]})  # fmt: skip


def test_labels_of_every_route_are_good_targets():
    cases = parse_cases({"case": [{"id": "a", "world": "office",
                                   "routes": ["1.5,1.5;3,1.5", "3,1.5;4.5,1.6"],
                                   "run": [{"name": n, "target": n}
                                           for n in ("S0", "E0", "S1", "E1", "7")]}]})  # fmt: skip
    assert [r.target for r in cases[0].runs] == ["S0", "E0", "S1", "E1", "7"]


def test_bad_documents(tmp_path):
    for text, what in [("x = 1\n", "unknown top-level"), ("", "at least one"),
                       ("[[case]\n", "not a TOML"),
                       (ONE + ONE, "used by two cases"),
                       (ONE + '[[case.run]]\nname = "r1"\n', "used by two runs")]:  # fmt: skip
        with pytest.raises(InputError, match=what):
            load_cases(_write(tmp_path, text))
    with pytest.raises(InputError, match="cannot read"):
        load_cases(tmp_path / "missing.toml")
    with pytest.raises(InputError, match="missing"):
        parse_cases({"case": [{"id": "a", "world": "office"}]})


# ---------------------------------------------------------------------------------- keys


def _case(**kw) -> Case:
    base = dict(id="a", world="office", routes=("1.5,1.5;3,1.5",), teach_seed=0,
                runs=(Run("end"),), family="office")  # fmt: skip
    return Case(**(base | kw))


def test_keys_are_stable_and_follow_content():
    v = "0123456789abcdef"
    a = _case()
    assert case_key(a, v) == case_key(_case(), v)
    assert run_key(a, a.runs[0], v) == run_key(_case(), Run("end"), v)
    # the map's key changes with what is taught, and with the code
    assert case_key(_case(teach_seed=1), v) != case_key(a, v)
    assert case_key(_case(routes=("1.5,1.5;3.1,1.5",)), v) != case_key(a, v)
    assert case_key(a, "fedcba9876543210") != case_key(a, v)
    # not with the runs or the id: one map for every set of runs on it
    assert case_key(_case(id="b", runs=(Run("x"),)), v) == case_key(a, v)
    # the run's key changes with anything of the run or its case
    others = (Run("end", seed=1), Run("end", people=1, condition="people"),
              Run("end", start=Start("offset", (0.1, 0.0))), Run("end", target="S0"))
    for other in others:
        assert run_key(a, other, v) != run_key(a, a.runs[0], v)
    assert run_key(_case(expect_fail="known"), Run("end"), v) != run_key(a, a.runs[0], v)
    assert run_key(a, a.runs[0], "fedcba9876543210") != run_key(a, a.runs[0], v)


def test_code_version_hashes_the_sources(tmp_path):
    for pkg in ("topo_nav", "sim"):
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "m.py").write_text("x = 1\n")
    v1 = code_version(str(tmp_path))
    (tmp_path / "sim" / "m.py").write_text("x = 2\n")
    code_version.cache_clear()
    assert code_version(str(tmp_path)) != v1
    code_version.cache_clear()
    assert len(code_version()) == 16


def test_code_version_leaves_out_the_report_only_modules(tmp_path):
    (tmp_path / "topo_nav").mkdir()
    (tmp_path / "sim" / "sweep").mkdir(parents=True)
    for name in ("report.py", "plots.py", "junit.py", "tasks.py"):
        (tmp_path / "sim" / "sweep" / name).write_text("x = 1\n")
    code_version.cache_clear()
    v1 = code_version(str(tmp_path))
    for name in ("report.py", "plots.py", "junit.py"):  # cosmetic: results stay valid
        (tmp_path / "sim" / "sweep" / name).write_text("x = 2\n")
        code_version.cache_clear()
        assert code_version(str(tmp_path)) == v1, name
    (tmp_path / "sim" / "sweep" / "tasks.py").write_text("x = 2\n")  # what a run does
    code_version.cache_clear()
    assert code_version(str(tmp_path)) != v1
    code_version.cache_clear()


def test_keys_follow_a_world_files_contents(tmp_path):
    shutil.copytree(Path(__file__).resolve().parents[1] / "sim" / "worlds", tmp_path / "w")
    world = tmp_path / "w" / "office.toml"
    (case,) = load_cases(_write(tmp_path, 'case = [{id = "a", world = "w/office.toml", '
                                          'routes = "1.5,1.5;3,1.5"}]\n'))
    v = "0123456789abcdef"
    ck, rk = case_key(case, v), run_key(case, case.runs[0], v)
    assert (case_key(case, v), run_key(case, case.runs[0], v)) == (ck, rk)  # stable
    world.write_text(world.read_text() + "\n# edited\n")
    assert case_key(case, v) != ck and run_key(case, case.runs[0], v) != rk
    world.unlink()
    with pytest.raises(InputError, match=r"office\.toml"):
        case_key(case, v)


# -------------------------------------------------------------------------------- suites


def _runs(cases) -> list[tuple[Case, Run]]:
    return [(c, r) for c in cases for r in c.runs]


def test_smoke_suite_is_small():
    cases = smoke()
    assert 1 <= len(_runs(cases)) <= 4
    assert len(cases) == 1  # taught once


def test_standard_suite_has_the_bench_nav_cases():
    cases = standard()
    runs = _runs(cases)
    assert len(runs) >= 30
    assert sum(r.condition == "static" for _, r in runs) == 20
    assert sum(r.condition == "people" and r.people == 4 for _, r in runs) == 10
    by_id = {c.id: c for c in cases}
    office = by_id["office_offset"]
    assert office.runs[0].start == Start("offset", (0.5, math.pi / 2))
    assert by_id["corridor_join"].runs[0].target == "E1"
    assert by_id["random3_people"].teach_seed == 103 and by_id["random3_people"].runs[0].seed == 103


# bench_nav's 30 cases, frozen: copied by hand from ``git show d917afa:benchmarks/bench_nav.py``
# (STATIC and PEOPLE, lines 44-70) before bench_nav was removed. RouteCase defaults there:
# target None, start_offset (0, 0), people 0, seed 0.
# (name, world, routes, target, start_offset, people, seed)
_OFFICE = "1.5,1.5;4.5,1.6;8.0,1.4;8.5,4.2"
_CORRIDOR = "1.0,1.0;10.0,1.0"
_CORRIDOR_TURN = "10.0,1.0;19.0,1.0;19.0,5.0"
_TWO_ROOMS = "1.5,2.5;6.0,2.6;9.5,2.5"
BENCH_STATIC = [
    ("office", "office", (_OFFICE,), None, (0.0, 0.0), 0, 0),
    ("office_desks", "office", ("1.6,5.0;4.4,4.3;5.6,5.6;8.3,6.5",), None, (0.0, 0.0), 0, 0),
    ("office_back", "office", ("8.5,4.2;8.0,1.4;4.5,1.6",), None, (0.0, 0.0), 0, 0),
    ("corridor", "corridor_loop", (_CORRIDOR,), None, (0.0, 0.0), 0, 0),
    ("corridor_turn", "corridor_loop", (_CORRIDOR_TURN,), None, (0.0, 0.0), 0, 0),
    ("corridor_north", "corridor_loop", ("1.0,7.0;1.0,13.0;10.0,13.0",), None, (0.0, 0.0), 0, 0),
    ("two_rooms", "two_rooms", (_TWO_ROOMS,), None, (0.0, 0.0), 0, 0),
    ("two_rooms_corner", "two_rooms", ("4.8,4.0;6.0,2.6;11.0,0.9",), None, (0.0, 0.0), 0, 0),
    ("random1", "random:1", ("random:3",), None, (0.0, 0.0), 0, 1),
    ("random2", "random:2", ("random:3",), None, (0.0, 0.0), 0, 2),
    ("random3", "random:3", ("random:3",), None, (0.0, 0.0), 0, 3),
    ("random4", "random:4", ("random:3",), None, (0.0, 0.0), 0, 4),
    ("random5", "random:5", ("random:3",), None, (0.0, 0.0), 0, 5),
    ("random6", "random:6", ("random:3",), None, (0.0, 0.0), 0, 6),
    ("random7", "random:7", ("random:3",), None, (0.0, 0.0), 0, 7),
    ("random8", "random:8", ("random:3",), None, (0.0, 0.0), 0, 8),
    ("office_offset", "office", (_OFFICE,), None, (0.5, math.pi / 2), 0, 0),
    ("two_rooms_offset", "two_rooms", (_TWO_ROOMS,), None, (0.4, -math.pi / 2), 0, 0),
    ("office_join", "office", ("1.5,1.5;4.5,1.6;8.0,1.4", "4.5,0.8;4.4,4.3;5.6,5.6"), "E1",
     (0.0, 0.0), 0, 0),
    ("corridor_join", "corridor_loop", (_CORRIDOR, "10.0,1.0;10.25,6.5"), "E1", (0.0, 0.0), 0, 0),
]  # fmt: skip
# PEOPLE = STATIC[i] for these i, renamed "<name>_people", 4 people, seed + 100
BENCH_PEOPLE = [
    (n + "_people", w, r, t, o, 4, s + 100)
    for n, w, r, t, o, _, s in (BENCH_STATIC[i] for i in (0, 1, 3, 4, 6, 7, 8, 9, 10, 18))
]


def test_standard_is_bench_navs_30_cases():
    got = standard()
    assert [c.id for c in got] == [b[0] for b in BENCH_STATIC + BENCH_PEOPLE]
    for c, (name, world, routes, target, offset, people, seed) in zip(
            got, BENCH_STATIC + BENCH_PEOPLE, strict=True):  # fmt: skip
        (run,) = c.runs
        # bench_nav's run_case taught route i with seed + i and ran with seed
        assert (c.world, c.routes, c.teach_seed) == (world, routes, seed), name
        assert (run.target, run.people, run.seed) == (target, people, seed), name
        assert run.condition == ("people" if people else "static"), name
        if offset == (0.0, 0.0):
            assert run.start == Start(), name
        else:
            assert run.start == Start("offset", offset), name


def test_the_suites_pass_the_cases_files_checks():
    # every built-in route inside its world's floor, as a cases file would be checked
    for c in standard() + full():
        doc = {"id": c.id, "world": c.world, "routes": list(c.routes), "teach_seed": c.teach_seed}
        assert parse_cases({"case": [doc]})[0].routes == c.routes


def test_full_suite_counts():
    cases = full()
    runs = _runs(cases)
    assert len(runs) >= 200
    assert len({c.world for c in cases}) >= 40
    assert {r.condition for _, r in runs} == {"static", "people"}
    assert any(r.target == "mid:0" for _, r in runs)
    assert any(r.start.kind == "offset" for _, r in runs)


def test_suite_lookup():
    assert load("smoke") == smoke()
    with pytest.raises(InputError, match="suite name"):
        suite("nope")


# ------------------------------------------------------------------------------ conditions


def test_condition_keys_round_trip_and_name_the_condition():
    runs = parse_cases({"case": [{"id": "a", "world": "office", "routes": "1.5,1.5;3,1.5",
                                  "run": [
        {"name": "l", "lighting": " dusk "},
        {"name": "k", "kidnap": "20", "people": 2},
        {"name": "k2", "kidnap": ["10.0", "30:4.5,1.6,1.5"]},
        {"name": "o", "obstacles": ["3,1.5,0.30", "4.0,2,1"]},
        {"name": "c", "camera": "noise=6, gain=1.40"},
        {"name": "p", "people": 3, "lighting": "dim", "condition": "people"},
    ]}]})[0].runs  # fmt: skip
    by = {r.name: r for r in runs}
    assert (by["l"].lighting, by["l"].condition) == ("dusk", "lighting")
    assert (by["k"].kidnap, by["k"].condition, by["k"].people) == (("20",), "kidnap", 2)
    assert by["k2"].kidnap == ("10", "30:4.5,1.6,1.5")
    assert (by["o"].obstacles, by["o"].condition) == (("3,1.5,0.3", "4,2,1"), "obstacle")
    # canonical: the fields in CameraEffects' order, defaults left out
    assert (by["c"].camera, by["c"].condition) == ("gain=1.4,noise=6", "camera")
    assert (by["p"].condition, by["p"].lighting) == ("people", "dim")
    cond = by["k2"].conditions()
    assert [k.time for k in cond.kidnaps] == [10.0, 30.0]
    assert cond.kidnaps[1].pose == (4.5, 1.6, 1.5)
    assert by["c"].conditions().camera.gain == 1.4


def test_each_condition_changes_the_run_key():
    case = _case()
    base = run_key(case, Run("end"), "v1")
    variants = [Run("end", lighting="dusk"), Run("end", kidnap=("20",)),
                Run("end", obstacles=("3,1.5,0.3",)), Run("end", camera="noise=6"),
                Run("end", lighting="dim")]  # fmt: skip
    keys = {run_key(case, r, "v1") for r in variants}
    assert base not in keys and len(keys) == len(variants)


def test_generalize_suites():
    cases = suite("generalize")
    runs = _runs(cases)
    assert 45 <= len(runs) <= 80
    conditions = {r.condition for _, r in runs}
    assert conditions == {"static", "people", "lighting", "kidnap", "obstacle", "camera"}
    lights = {r.lighting for _, r in runs if r.lighting}
    assert {"low_sun", "dusk"} <= lights and len(lights) >= 4
    assert {c.family for c in cases} >= {"office", "two_rooms", "corridor_loop", "random", "field",
                                         "warehouse", "plain"}
    assert any(r.expect_fail and r.obstacles for _, r in runs)  # the blocked only route
    # holdout: the same conditions in worlds of every family that generalize does not use
    held = suite("holdout")
    assert {r.condition for _, r in _runs(held)} == conditions
    assert {c.family for c in held} == {"random", "field", "warehouse", "plain"}
    assert not {c.world for c in held} & {c.world for c in cases}
    small = _runs(suite("generalize-smoke"))
    assert len(small) <= 5 and {r.condition for _, r in small} >= {"kidnap", "obstacle"}


def test_each_obstacle_stands_on_the_route_it_is_meant_to_block():
    # the route the teach run drives (its waypoints, drawn as sim.runs.teach_route draws them
    # from the case's teach seed): the robot driving it meets a cylinder of radius r whose
    # centre is nearer than r plus the robot's radius; one farther off tests nothing.
    # warehouse2's stood 11.7 m away (its obstacle runs "passed" with 0 bumps). Not checked
    # here: that the path a run plans to its goal keeps to that part of the route (random1's
    # and random12's did not, over loop closures; that needs the taught map)
    import numpy as np

    from sim.robot import read_geometry
    from sim.runs import _route_waypoints
    from sim.sweep.metrics import distance_to_polyline
    from sim.world import World, resolve_spec

    robot = read_geometry().radius
    for name in ("generalize", "holdout"):
        for case in suite(name):
            cylinders = {tuple(float(v) for v in o.split(","))
                         for r in case.runs for o in r.obstacles}  # fmt: skip
            if not cylinders:
                continue
            with World(resolve_spec(case.world)) as world:
                route = _route_waypoints(world, case.routes[0],
                                         np.random.default_rng(case.teach_seed))  # fmt: skip
            for x, y, r in cylinders:
                gap = float(distance_to_polyline([(x, y)], route)[0])
                assert gap < r + robot, (name, case.id, (x, y), gap)
