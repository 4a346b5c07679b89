"""The ``topo-nav`` command line, driven through typer's CliRunner: help, the study command, and
the one CLI contract (exit codes 0 done, 1 not reached, 2 bad input, 3 internal error)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

import topo_nav.paper.study
from cli import ExitCode, app
from topo_nav.errors import InputError, MapFileError, RobotLost, WorldSpecError
from topo_nav.homing.laws import METHODS
from topo_nav.paper.pointworld import Noise
from topo_nav.paper.study import StudyParams, StudyResult

runner = CliRunner(env={"COLUMNS": "250"})  # wide: help and error boxes keep lines whole


def test_help_reads_well():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "study" in result.stdout and "Reproduce the paper's simulation study" in result.stdout
    text = " ".join(result.stdout.split())
    for code in ("0 done", "1 ran but did not reach", "2 bad input", "3 an internal error"):
        assert code in text, code
    result = runner.invoke(app, ["study", "--help"])
    assert result.exit_code == 0
    for option in ("--out", "--seed", "--envs", "--noise", "--json"):
        assert option in result.stdout, option
    assert "--quick" not in result.stdout  # gone: tests call the library
    assert "[rad]" in result.stdout  # units survive rich markup


def test_the_quick_flag_is_gone():
    result = runner.invoke(app, ["study", "--quick"])
    assert result.exit_code == ExitCode.BAD_INPUT and "--quick" in result.stderr


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    """One real study through the CLI with --json, on coarse grids: run_study is wrapped to add
    small StudyParams (the CLI has no option for them)."""
    out = tmp_path_factory.mktemp("cli") / "study"
    real = topo_nav.paper.study.run_study
    small = StudyParams(grid_cells=8, target_iters=60, max_iters=400)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(topo_nav.paper.study, "run_study",
                   lambda out_dir, **kw: real(out_dir, params=small, **kw))
        result = runner.invoke(app, ["study", "--envs", "2", "--out", str(out), "--json",
                                     "--seed", "3"])
    return out, result


def test_study_json_parses(json_run):
    out, result = json_run
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["seed"] == 3 and summary["n_envs"] == 2
    assert summary == json.loads((out / "study.json").read_text())
    assert (out / "study.md").is_file() and (out / "fig7_outliers.png").is_file()


def test_study_prints_a_summary(json_run, monkeypatch):
    # the study itself is tested in test_study.py; here the CLI's handling of its result
    out, _ = json_run
    summary = json.loads((out / "study.json").read_text())
    seen = {}

    def fake_run_study(out_dir, **kwargs):
        seen.update(kwargs, out_dir=out_dir)
        kwargs["progress"](1, 2, "half")
        return StudyResult(Path(out_dir), (), summary)

    monkeypatch.setattr(topo_nav.paper.study, "run_study", fake_run_study)
    result = runner.invoke(app, ["study", "--envs", "2", "--out", str(out), "--noise", "0.01"])
    assert result.exit_code == 0, result.output
    assert (seen["n_envs"], seen["seed"], seen["out_dir"]) == (2, 0, out)
    assert seen["noise"] == Noise(bearing_std=0.01, scale_rel_std=0.01)
    assert "params" not in seen  # the documented defaults
    text = result.stdout.replace("\n", " ")
    for needle in ("Fig. 4", "ssvs_norm", "Fig. 6", "(42.1)", "Fig. 7", f"Wrote 8 files to {out}"):
        assert needle in text, needle
    with pytest.raises(json.JSONDecodeError):
        json.loads(result.stdout)


@pytest.mark.parametrize(
    ("args", "option"),
    [(["--envs", "0"], "--envs"), (["--noise", "-1"], "--noise"), (["--seed", "x"], "--seed"),
     (["--noise", "nan"], "--noise"), (["--noise", "inf"], "--noise"),
     (["--envs", "1000000000"], "--envs")],
)  # fmt: skip
def test_bad_option_value_is_a_clear_usage_error(args, option):
    result = runner.invoke(app, ["study", *args])
    assert result.exit_code == ExitCode.BAD_INPUT
    assert option in result.stderr and "Invalid value" in result.stderr


def _study_raising(monkeypatch, exc: BaseException):
    def fail(*args, **kwargs):
        raise exc

    monkeypatch.setattr(topo_nav.paper.study, "run_study", fail)


@pytest.mark.parametrize(
    ("exc", "code", "prefix"),
    [
        (InputError("expected a seed >= 0, got -3"), ExitCode.BAD_INPUT, "error:"),
        (WorldSpecError("w.toml: [floor]: field 'size': bad"), ExitCode.BAD_INPUT, "error:"),
        (MapFileError("m.db: not a map"), ExitCode.BAD_INPUT, "error:"),
        (FileNotFoundError(2, "No such file or directory", "/nowhere"), ExitCode.BAD_INPUT,
         "error:"),
        (RobotLost("localization confidence 0.1 < 0.3"), ExitCode.NOT_REACHED, "not reached:"),
    ],
)
def test_library_errors_are_one_message_and_their_exit_code(monkeypatch, tmp_path, exc, code,
                                                            prefix):
    _study_raising(monkeypatch, exc)
    result = runner.invoke(app, ["study", "--out", str(tmp_path)])
    assert result.exit_code == code
    assert result.stderr.strip().splitlines() == [f"{prefix} {exc}"]
    assert result.stdout == "" and "Traceback" not in result.output


def test_an_internal_error_is_one_line_naming_the_traceback_file(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    _study_raising(monkeypatch, RuntimeError("boom\nsecond line"))
    result = runner.invoke(app, ["study", "--out", str(tmp_path / "out")])
    assert result.exit_code == ExitCode.INTERNAL_ERROR == 3
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert "bug in topo-nav" in lines[0] and "RuntimeError: boom second line" in lines[0]
    files = list((tmp_path / "cache" / "topo-nav").glob("crash-*.txt"))
    assert len(files) == 1 and str(files[0]) in lines[0]
    assert re.fullmatch(r"crash-\d{8}-\d{6}-\d+\.txt", files[0].name)
    text = files[0].read_text()
    assert "Traceback (most recent call last)" in text and "RuntimeError: boom" in text
    assert "in fail" in text  # the frame that raised
    assert "Traceback" not in result.output


def test_enum_options_list_their_values_and_reject_typos():
    result = runner.invoke(app, ["goto", "--help"])
    assert result.exit_code == 0
    for law in ("bearings", *METHODS):
        assert law in result.stdout, law
    result = runner.invoke(app, ["goto", "end", "--map", "m.db", "--steer", "compass"])
    assert result.exit_code == ExitCode.BAD_INPUT
    assert "'compass'" in result.stderr and "ssvs_norm" in result.stderr
    result = runner.invoke(app, ["eval", "homing", "--help"])
    text = " ".join(result.stdout.split())
    assert "on" in text and "off" in text and "both" in text
    assert all(law in text for law in METHODS)
    result = runner.invoke(app, ["eval", "homing", "db", "--outliers", "sometimes"])
    assert result.exit_code == ExitCode.BAD_INPUT and "'sometimes'" in result.stderr


@pytest.mark.parametrize("command", [["eval", "homing", "db"], ["eval", "dynamic", "db"]])
def test_methods_typos_are_usage_errors_before_anything_runs(command):
    result = runner.invoke(app, [*command, "--methods", "ssvs,nope"])
    assert result.exit_code == ExitCode.BAD_INPUT
    assert "--methods" in result.stderr and "'nope'" in result.stderr
    assert "hsvs" in result.stderr  # the valid laws are listed


def test_methods_take_a_comma_list_or_repeats(monkeypatch, tmp_path):
    import topo_nav.paper.evaluate

    seen = []

    def fake(databases, methods, outliers, progress=None):
        seen.append((list(methods), outliers))
        raise InputError("stop here")

    monkeypatch.setattr(topo_nav.paper.evaluate, "evaluate_homing", fake)
    for args in (["--methods", "ssvs,hsvs"], ["--methods", "ssvs", "--methods", "hsvs"]):
        r = runner.invoke(app, ["eval", "homing", str(tmp_path), *args, "--outliers", "both"])
        assert r.exit_code == ExitCode.BAD_INPUT and "stop here" in r.stderr
    r = runner.invoke(app, ["eval", "homing", str(tmp_path)])
    assert seen == [(["ssvs", "hsvs"], "both")] * 2 + [(list(METHODS), "on")]


@pytest.mark.parametrize(
    ("value", "words"),
    [("dimm", "dim, bright, side, warm"), ("ambient=-1", "lighting ambient"),
     ("color=1:2:0", "lighting color"), ("direction=0:0:0", "direction"),
     ("ambient=nan", "lighting ambient")],
)  # fmt: skip
def test_lighting_typos_and_ranges_are_usage_errors(tmp_path, value, words):
    r = runner.invoke(app, ["record", "grid", "--world", "office", "--out", str(tmp_path / "db"),
                            "--lighting", value])
    assert r.exit_code == ExitCode.BAD_INPUT
    assert "--lighting" in r.stderr and words in " ".join(r.stderr.split())
    assert not (tmp_path / "db").exists()
    r = runner.invoke(app, ["record", "grid", "--help"])
    assert all(p in r.stdout for p in ("dim", "bright", "side", "warm"))


def test_the_goto_bar_counts_nodes_of_the_path():
    """goto's progress is ``progress(nodes reached, nodes in the path, phase)``: the count column
    reads "node i of n", "?" while no path is known (total 0 becomes unknown)."""
    from rich.progress import Progress

    from cli import _Count

    bar = Progress()
    bar.add_task("goto: follow", total=7, completed=3)
    assert _Count("node").render(bar.tasks[0]).plain == "node 3 of 7"
    assert _Count().render(bar.tasks[0]).plain == "3/7"
    bar.add_task("goto: localize", total=None)  # before the first path: (0, 0, phase)
    assert _Count("node").render(bar.tasks[1]).plain == "node 0 of ?"
