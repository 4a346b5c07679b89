"""`topo-nav map ...`, `teach --from-images` and goto's input errors, through typer's CliRunner."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import cv2
import networkx as nx
import pytest
from typer.testing import CliRunner

from cli import ExitCode, app
from topo_nav.homing.features import extract_features
from topo_nav.homing.synthetic import synthetic_panorama
from topo_nav.nav.map import TopoMap

runner = CliRunner()
W, H = 360, 80


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def log_dir(tmp_path_factory) -> Path:
    """A panorama log: 2 identical views, then 2 views of unrelated places (BGR PNG files)."""
    d = tmp_path_factory.mktemp("log")
    views = [synthetic_panorama(W, H, seed=1, colour=True)] * 2 + [
        synthetic_panorama(W, H, seed=s, colour=True) for s in (2, 3)
    ]
    for k, v in enumerate(views):
        cv2.imwrite(str(d / f"{k:03d}.png"), cv2.cvtColor(v, cv2.COLOR_RGB2BGR))
    with (d / "poses.csv").open("w") as f:
        f.write("file,x,y,theta\n" + "".join(f"{k:03d}.png,{k}.0,0.0,0.0\n" for k in range(4)))
    return d


@pytest.fixture(scope="module")
def taught(log_dir, tmp_path_factory) -> tuple[Path, dict]:
    map_path = tmp_path_factory.mktemp("map") / "log.db"
    r = runner.invoke(app, ["teach", "--map", str(map_path), "--from-images", str(log_dir),
                            "--label-start", "dock", "--label-end", "lab", "--json"])
    assert r.exit_code == 0, r.output
    return map_path, json.loads(r.stdout)


def test_teach_from_images_writes_a_node_per_new_view(taught):
    map_path, summary = taught
    # the repeated first view adds nothing; each unrelated place is a new keyframe
    assert summary["images"] == 4 and len(summary["nodes"]) == 3
    with TopoMap.open(map_path, readonly=True) as m:
        assert m.labels() == {"dock": summary["nodes"][0], "lab": summary["nodes"][-1]}
        assert [n.odom_pose[0] for n in m.nodes()] == [0.0, 2.0, 3.0]
        assert len(m.edges()) == 2


def test_map_info_json_and_table(taught):
    map_path, _ = taught
    r = runner.invoke(app, ["map", "info", str(map_path), "--json"])
    assert r.exit_code == 0, r.output
    info = json.loads(r.stdout)
    assert info["nodes"] == 3 and info["edges"] == 2 and info["labels"]["dock"] == 1
    r = runner.invoke(app, ["map", "info", str(map_path)])
    assert r.exit_code == 0 and "bytes_per_node" in r.stdout


def test_map_show_export_label_json(taught, tmp_path):
    map_path, _ = taught
    png = tmp_path / "g.png"
    r = runner.invoke(app, ["map", "show", str(map_path), "--out", str(png), "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout) == {"map": str(map_path), "wrote": str(png)}
    assert png.stat().st_size > 0
    out = tmp_path / "g.graphml"
    r = runner.invoke(app, ["map", "export", str(map_path), "--out", str(out), "--json"])
    assert r.exit_code == 0 and json.loads(r.stdout)["wrote"] == str(out) and out.is_file()
    TopoMap.open(map_path).close()  # fold the WAL into the file before copying it
    copy = _copy(map_path, tmp_path / "copy.db")
    r = runner.invoke(app, ["map", "label", str(copy), "1", "hall", "--json"])
    assert r.exit_code == 0
    assert json.loads(r.stdout) == {"map": str(copy), "node": 1, "label": "hall"}
    r = runner.invoke(app, ["map", "label", str(copy), "1", "-", "--json"])
    assert json.loads(r.stdout)["label"] is None


def test_map_show_export_label(taught, tmp_path):
    map_path, _ = taught
    png = tmp_path / "m.png"
    assert runner.invoke(app, ["map", "show", str(map_path), "--out", str(png)]).exit_code == 0
    assert cv2.imread(str(png)) is not None
    for name in ("m.graphml", "m.json"):
        r = runner.invoke(app, ["map", "export", str(map_path), "--out", str(tmp_path / name)])
        assert r.exit_code == 0, r.output
    g = nx.read_graphml(tmp_path / "m.graphml")
    assert g.number_of_nodes() == 3 and g.number_of_edges() == 2
    assert len(json.loads((tmp_path / "m.json").read_text())["nodes"]) == 3
    r = runner.invoke(app, ["map", "export", str(map_path), "--out", str(tmp_path / "m.csv")])
    assert r.exit_code == ExitCode.BAD_INPUT and ".graphml or .json" in r.output


def test_map_label_round_trip(log_dir, tmp_path):
    map_path = tmp_path / "l.db"
    assert runner.invoke(app, ["teach", "--map", str(map_path), "--from-images",
                               str(log_dir)]).exit_code == 0
    assert runner.invoke(app, ["map", "label", str(map_path), "2", "kitchen"]).exit_code == 0
    with TopoMap.open(map_path, readonly=True) as m:
        assert m.resolve("kitchen") == 2
    r = runner.invoke(app, ["map", "label", str(map_path), "99", "x"])
    assert r.exit_code == ExitCode.BAD_INPUT


@pytest.mark.parametrize(
    "content", [b"", b"hello, not a map\n", b"SQLite format 3\x00" + b"\0" * 50]
)
def test_bad_map_files_exit_2_and_stay_unchanged(tmp_path, content):
    bad = tmp_path / "bad.db"
    bad.write_bytes(content)
    before = _digest(bad)
    for args in (["map", "info", str(bad)], ["map", "show", str(bad)],
                 ["map", "label", str(bad), "1", "x"], ["goto", "1", "--map", str(bad)]):
        r = runner.invoke(app, args)
        assert r.exit_code == ExitCode.BAD_INPUT, (args, r.output)
        assert "error:" in r.output and str(bad.name) in r.output
    assert _digest(bad) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.db"]


def test_missing_map_is_not_created(tmp_path):
    missing = tmp_path / "none.db"
    r = runner.invoke(app, ["map", "info", str(missing)])
    assert r.exit_code == ExitCode.BAD_INPUT and "no such map" in r.output
    assert not missing.exists()


def test_goto_unknown_target_lists_the_labels(taught):
    map_path, _ = taught
    r = runner.invoke(app, ["goto", "nowhere", "--map", str(map_path), "--world", "office"])
    assert r.exit_code == ExitCode.BAD_INPUT
    assert "dock" in r.output and "lab" in r.output


def test_bad_teach_and_goto_options(tmp_path, taught):
    r = runner.invoke(app, ["teach", "--map", str(tmp_path / "x.db")])
    assert r.exit_code == ExitCode.BAD_INPUT and "--world" in r.output
    r = runner.invoke(app, ["teach", "--map", str(tmp_path / "x.db"), "--world", "office",
                            "--route", "1,2;oops"])
    assert r.exit_code == ExitCode.BAD_INPUT and "x,y" in r.output
    assert not (tmp_path / "x.db").exists()
    r = runner.invoke(app, ["goto", "dock", "--map", str(taught[0]), "--start", "1,2,3,4"])
    assert r.exit_code == ExitCode.BAD_INPUT and "x,y[,theta]" in r.output
    r = runner.invoke(app, ["goto", "dock", "--map", str(taught[0]), "--steer", "compass"])
    assert r.exit_code == ExitCode.BAD_INPUT and "ssvs" in r.output and "'compass'" in r.output
    r = runner.invoke(app, ["teach", "--map", str(tmp_path / "y.db"), "--from-images",
                            str(tmp_path / "no_such_dir")])
    assert r.exit_code == ExitCode.BAD_INPUT and "no_such_dir" in r.output


def test_teach_refuses_to_overwrite_a_map(taught, log_dir):
    map_path, _ = taught
    before = _digest(map_path)
    r = runner.invoke(app, ["teach", "--map", str(map_path), "--from-images", str(log_dir)])
    assert r.exit_code == ExitCode.BAD_INPUT
    assert _digest(map_path) == before


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def test_other_schema_version_and_truncated_maps_exit_2_unchanged(taught, tmp_path):
    import sqlite3

    map_path, _ = taught
    TopoMap.open(map_path).close()  # fold the WAL into the file before copying it
    other = _copy(map_path, tmp_path / "v99.db")
    con = sqlite3.connect(other)
    con.execute("UPDATE meta SET value = '99' WHERE key = 'schema_version'")
    con.commit()
    con.close()
    half = tmp_path / "half.db"
    data = map_path.read_bytes()
    half.write_bytes(data[: len(data) // 2])
    for bad, words in ((other, "schema version 99"), (half, "truncated")):
        before = _digest(bad)
        for args in (["map", "info", str(bad)], ["goto", "1", "--map", str(bad)]):
            r = runner.invoke(app, args)
            assert r.exit_code == ExitCode.BAD_INPUT, (args, r.output)
            assert words in r.output, r.output
        assert _digest(bad) == before



@pytest.fixture(scope="module")
def posed_map(tmp_path_factory) -> Path:
    """A two-node map with ground-truth poses in two_rooms, the last node labelled 'end'."""
    path = tmp_path_factory.mktemp("posed") / "m.db"
    with TopoMap.create(path, {"world": "two_rooms"}) as m:
        for k in range(2):
            pano = synthetic_panorama(W, H, seed=k + 1)
            m.add_node(extract_features(pano), thumbnail=pano, gt_pose=(1.5 + k, 2.5, 0.0),
                       label="end" if k else None)
    return path


def test_goto_with_a_negative_random_seed_exits_2_in_a_real_process(posed_map):
    """The issue's check, as a user runs it: a real process, exit 2, one line naming the seed."""
    r = subprocess.run([sys.executable, "-m", "cli", "goto", "end", "--map", str(posed_map),
                        "--world", "random:-3"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.splitlines() == [
        "error: world 'random:-3': expected random:SEED with SEED an integer >= 0, got '-3'"
    ]
    assert r.stdout == ""


@pytest.mark.parametrize(
    ("args", "words"),
    [(["--start", "nan,1"], "--start"), (["--start", "1,inf,0"], "--start"),
     (["--people", "1000"], "--people"), (["--people", "-1"], "--people"),
     (["--seed", "-1"], "--seed")],
)  # fmt: skip
def test_goto_out_of_range_options_exit_2_naming_the_option(posed_map, args, words):
    r = runner.invoke(app, ["goto", "end", "--map", str(posed_map), *args])
    assert r.exit_code == ExitCode.BAD_INPUT, r.output
    assert words in r.stderr and "Traceback" not in r.output
