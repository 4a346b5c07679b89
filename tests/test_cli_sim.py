"""`topo-nav record grid` and `eval homing` end to end on a tiny grid, and their input errors."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from cli import ExitCode, app

runner = CliRunner(env={"COLUMNS": "250"})  # error boxes keep lines whole


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    out = tmp_path_factory.mktemp("db") / "office3x3"
    r = runner.invoke(app, ["record", "grid", "--world", "two_rooms", "--nx", "3", "--ny", "3",
                            "--spacing", "0.4", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    assert summary["out"] == str(out) and summary["current"] is False
    assert summary["images"] + len(summary["skipped"]) == 9
    assert summary["grid"]["nx"] == 3 and summary["world"]["name"] == "two_rooms"
    return out


def test_record_grid_writes_the_layout(db):
    names = sorted(p.name for p in db.iterdir())
    assert "poses.csv" in names and "meta.json" in names
    pngs = [n for n in names if n.endswith(".png")]
    meta = json.loads((db / "meta.json").read_text())
    assert len(pngs) + len(meta.get("skipped", [])) == 9
    grid = meta["grid"]
    assert grid["nx"] == 3 and grid["ny"] == 3 and grid["spacing"] == pytest.approx(0.4)


def test_eval_homing_json_has_table_one(db, tmp_path):
    r = runner.invoke(app, ["eval", "homing", str(db), "--methods", "ssvs,hsvs",
                            "--outliers", "both", "--out", str(tmp_path), "--json"])
    assert r.exit_code == 0, r.output
    table = json.loads(r.stdout)
    text = json.dumps(table)
    assert "ssvs" in text and "hsvs" in text and "TAAE" in text.upper()
    assert (tmp_path / "table1.md").exists() and (tmp_path / "table1.json").exists()


def test_bad_input(db, tmp_path):
    r = runner.invoke(app, ["record", "grid", "--world", "nowhere", "--out", str(tmp_path / "x")])
    assert r.exit_code == ExitCode.BAD_INPUT
    assert "office" in r.output and "two_rooms" in r.output  # the bundled worlds are listed
    before = sorted(p.name for p in db.iterdir())
    r = runner.invoke(app, ["record", "grid", "--world", "office", "--out", str(db)])
    assert r.exit_code == ExitCode.BAD_INPUT  # a non-empty folder is not overwritten
    assert sorted(p.name for p in db.iterdir()) == before
    empty = tmp_path / "empty"
    empty.mkdir()
    r = runner.invoke(app, ["eval", "homing", str(empty), "--out", str(tmp_path / "o")])
    assert r.exit_code == ExitCode.BAD_INPUT and "empty" in r.output
    r = runner.invoke(app, ["eval", "homing", str(db), "--methods", "nope"])
    assert r.exit_code == ExitCode.BAD_INPUT and "nope" in r.output


@pytest.mark.parametrize(
    ("args", "words"),
    [(["--nx", "0"], "--nx"), (["--ny", "100000"], "--ny"), (["--spacing", "nan"], "--spacing"),
     (["--spacing", "0"], "--spacing"), (["--spacing", "1e9"], "--spacing"),
     (["--people", "1000"], "--people"), (["--world", "random:-3"], "SEED an integer >= 0"),
     (["--nx", "1000", "--ny", "1000"], "--nx x --ny")],
)  # fmt: skip
def test_record_grid_out_of_range_options_exit_2(tmp_path, args, words):
    base = ["record", "grid", "--world", "two_rooms", "--out", str(tmp_path / "db")]
    r = runner.invoke(app, [*base, *args])
    assert r.exit_code == ExitCode.BAD_INPUT, r.output
    assert words in " ".join(r.stderr.split()) and "Traceback" not in r.output
    assert not (tmp_path / "db").exists()


@pytest.mark.parametrize(
    ("floor", "words"),
    [("size = [nan, 3]", "field 'size'"), ("size = [-4, 3]", "field 'size'"),
     ("size = [1e12, 1e12]", "field 'size'"), ("size = [4, 3]\norigin = [inf, 0]", "origin")],
)  # fmt: skip
def test_a_world_file_with_bad_numbers_exits_2_naming_the_field(tmp_path, floor, words):
    world = tmp_path / "w.toml"
    world.write_text(f"[floor]\n{floor}\n")
    r = runner.invoke(app, ["record", "grid", "--world", str(world), "--out", str(tmp_path / "d")])
    assert r.exit_code == ExitCode.BAD_INPUT, r.output
    msg = " ".join(r.stderr.split())
    assert str(world.name) in msg and "[floor]" in msg and words in msg


@pytest.mark.parametrize(
    ("route", "words"),
    [("random:0", "random waypoints"), ("random:100000", "random waypoints"),
     ("nan,1;2,2", "finite")],
)
def test_teach_with_a_bad_route_exits_2(tmp_path, route, words):
    map_path = tmp_path / "m.db"
    r = runner.invoke(app, ["teach", "--world", "two_rooms", "--route", route,
                            "--map", str(map_path)])
    assert r.exit_code == ExitCode.BAD_INPUT, r.output
    assert words in r.stderr and "Traceback" not in r.output


@pytest.mark.slow
def test_teach_then_goto_with_the_camera_thread(tmp_path):
    """A short route taught and repeated through the CLI, the camera rendering in its own
    thread: the JSON carries the verdict on ground truth, and the exit code follows it."""
    map_path = tmp_path / "short.db"
    r = runner.invoke(app, ["teach", "--world", "two_rooms", "--route", "1.5,2.5;3.5,2.6",
                            "--map", str(map_path), "--label-end", "end", "--json"])
    assert r.exit_code == 0, r.output
    traj = tmp_path / "run.csv"
    r = runner.invoke(app, ["goto", "end", "--map", str(map_path), "--camera-thread",
                            "--trajectory", str(traj), "--json"])
    res = json.loads(r.stdout)
    assert r.exit_code == (0 if res["success"] else 1)
    assert res["success"], res["reason"]
    assert res["position_error"] <= 0.25 and res["heading_error_deg"] <= 15.0
    assert res["cycle_rate"] > 0 and res["path_length"] > 1.5
    header = traj.read_text().splitlines()[0].split(",")
    assert header[:10] == ["time", "x", "y", "theta", "target_node", "phase", "matches",
                           "inliers", "v", "omega"]  # fmt: skip
