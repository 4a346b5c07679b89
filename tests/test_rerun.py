"""Rerun recordings of teach, goto and sweep runs, read back with Rerun's own CLI
(``rerun rrd verify``, ``rerun rrd print``): the entity paths of docs/rerun.md are there and
one row per control cycle is logged, on the run's own timelines."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli import app
from sim.runs import DriverParams
from topo_nav.nav.params import NavParams
from topo_nav.viz.rerun_log import open_recording

runner = CliRunner(env={"COLUMNS": "250"})
RERUN = shutil.which("rerun")  # the CLI that comes with rerun-sdk
pytestmark = pytest.mark.skipif(RERUN is None, reason="the rerun CLI is not on PATH")
ROUTE = "1.5,1.5;2.3,1.5"
CHUNK = re.compile(r"^Chunk\(\S+\) with (\d+) rows \(.*?\) - (\S+) - ", re.MULTILINE)


def rerun_cli(*args: str) -> str:
    out = subprocess.run([RERUN, *args], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout


def rows(rrd: Path) -> dict[str, int]:
    """Rows logged per entity path, from ``rerun rrd print`` (after ``rerun rrd verify``)."""
    rerun_cli("rrd", "verify", str(rrd))
    counts: dict[str, int] = {}
    for n, entity in CHUNK.findall(rerun_cli("rrd", "print", str(rrd))):
        counts[entity] = counts.get(entity, 0) + int(n)
    return counts


@pytest.fixture(scope="module")
def taught(tmp_path_factory):
    d = tmp_path_factory.mktemp("rerun")
    r = runner.invoke(app, ["teach", "--world", "office", "--route", ROUTE, "--map",
                            str(d / "m.db"), "--label-end", "end", "--rerun",
                            str(d / "teach.rrd"), "--json"])
    assert r.exit_code == 0, r.output
    return d, json.loads(r.stdout)


MAP = {"/map/graph", "/map/blocked", "/world/map/nodes", "/world/map/edges",
       "/world/map/blocked", "/world/map/taught_path"}


def test_teach_recording_has_every_frame_and_the_map(taught):
    d, out = taught
    got = rows(d / "teach.rrd")
    # one frame at the start, one per driver period, one at the end
    frames = round(out["sim_time_s"] / DriverParams().dt) + 2
    assert got["/teach/inliers"] == frames and got["/camera/panorama"] == frames
    assert got["/world/truth/position"] == frames and got["/world/odometry/position"] == frames
    assert got["/teach/node"] == len(out["nodes"])
    assert set(got) >= MAP


@pytest.mark.slow
def test_goto_recording_has_one_row_per_cycle(taught):
    d, _ = taught
    rrd = d / "goto.rrd"
    r = runner.invoke(app, ["goto", "end", "--map", str(d / "m.db"), "--rerun", str(rrd),
                            "--json"])
    assert r.exit_code == 0, r.output
    res = json.loads(r.stdout)
    got = rows(rrd)
    cycles = res["cycles"]
    assert cycles == round(res["sim_time"] / NavParams().dt) > 0  # a cycle is one period
    for name in ("v", "omega", "node", "inliers", "matches", "error", "compass", "phase_id"):
        assert got[f"/nav/{name}"] == cycles, name
    assert got["/world/truth/position"] == cycles and got["/world/robot"] == cycles
    looked = got["/camera/panorama"]
    assert 0 < looked <= cycles and got["/camera/panorama/keypoints"] == looked
    assert got["/camera/panorama/inliers"] > 0 and got["/camera/keyframe"] >= 1
    assert got["/world/robot/compass"] > 0 and got["/world/robot/steering"] > 0
    assert got["/world/truth/path"] == 1 and set(got) >= MAP
    # the scalars are on the run's own timelines, robot time and the cycle count, only
    text = rerun_cli("rrd", "print", "-vv", str(rrd))
    block = text[text.index("- /nav/v -"):][:3000]
    assert "index_name: cycle" in block and "index_name: time" in block
    assert "log_time" not in text and "log_tick" not in text
    assert not (d / "goto.rrd.part").exists()


@pytest.mark.slow
def test_sweep_run_writes_its_recording(tmp_path):
    from sim.sweep import suites
    from sim.sweep.tasks import run_repeat, teach_case

    cases = tmp_path / "cases.toml"
    cases.write_text(f'[[case]]\nid = "a"\nworld = "office"\nroutes = "{ROUTE}"\n'
                     'run = [{name = "r0"}]\n')
    (case,) = suites.load(str(cases))
    rec = run_repeat(case, case.runs[0], teach_case(case), rerun_dir=str(tmp_path / "rr"))
    assert rec["status"] == "done", rec["traceback"]
    got = rows(tmp_path / "rr" / "a" / "r0.rrd")
    assert got["/nav/v"] == round(rec["sim_time"] / NavParams().dt)


def test_sweep_cli_passes_the_folder(monkeypatch, tmp_path):
    import sim.sweep.engine as engine

    seen = {}

    def fake(cases, out_dir, **options):
        seen.update(options)
        raise SystemExit(0)

    monkeypatch.setattr(engine, "run_sweep", fake)
    (tmp_path / "c.toml").write_text(f'[[case]]\nid = "a"\nworld = "office"\n'
                                     f'routes = "{ROUTE}"\nrun = [{{name = "r0"}}]\n')
    runner.invoke(app, ["sweep", str(tmp_path / "c.toml"), "--out", str(tmp_path / "o"),
                        "--rerun-dir", str(tmp_path / "rr")])
    assert seen["rerun_dir"] == tmp_path / "rr"


def test_no_recording_when_not_asked():
    assert open_recording(None, spawn=False) is None


def test_bag_teach_recording_has_every_image(tmp_path):
    from test_bags import _panoramas, _write_bag

    bag = _write_bag(tmp_path / "b", "mcap", "png", _panoramas(3))
    r = runner.invoke(app, ["teach", "--from-bag", str(bag), "--image-topic", "/cam", "--map",
                            str(tmp_path / "m.db"), "--rerun", str(tmp_path / "t.rrd")])
    assert r.exit_code == 0, r.output
    got = rows(tmp_path / "t.rrd")
    assert got["/teach/inliers"] == 3 and got["/camera/panorama"] == 3
    assert "/world/odometry/position" not in got  # the bag has no odometry


def test_a_failed_teach_leaves_an_existing_recording_alone(tmp_path):
    old = tmp_path / "t.rrd"
    old.write_bytes(b"old")
    r = runner.invoke(app, ["teach", "--from-bag", str(tmp_path / "none"), "--image-topic",
                            "/cam", "--map", str(tmp_path / "m.db"), "--rerun", str(old)])
    assert r.exit_code == 2 and old.read_bytes() == b"old"
    assert not (tmp_path / "t.rrd.part").exists()
