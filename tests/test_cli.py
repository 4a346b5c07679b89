"""The ``topo-nav`` command line, driven through typer's CliRunner."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

import topo_nav.paper.study
from cli import EXIT_LIBRARY_ERROR, app
from topo_nav.errors import InputError
from topo_nav.paper.pointworld import Noise
from topo_nav.paper.study import StudyResult

runner = CliRunner()


def test_help_reads_well():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "study" in result.stdout and "Reproduce the paper's simulation study" in result.stdout
    result = runner.invoke(app, ["study", "--help"])
    assert result.exit_code == 0
    for option in ("--out", "--seed", "--envs", "--noise", "--json"):
        assert option in result.stdout, option
    assert "--quick" not in result.stdout  # hidden: a test convenience
    assert "[rad]" in result.stdout  # units survive rich markup


@pytest.fixture(scope="module")
def json_run(tmp_path_factory):
    """One real (quick) study through the CLI, with --json."""
    out = tmp_path_factory.mktemp("cli") / "study"
    args = ["study", "--envs", "2", "--out", str(out), "--quick", "--json", "--seed", "3"]
    return out, runner.invoke(app, args)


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
    assert seen["params"] is None  # no --quick: the documented defaults
    text = result.stdout.replace("\n", " ")
    for needle in ("Fig. 4", "ssvs_norm", "Fig. 6", "(42.1)", "Fig. 7", f"Wrote 8 files to {out}"):
        assert needle in text, needle
    with pytest.raises(json.JSONDecodeError):
        json.loads(result.stdout)


@pytest.mark.parametrize(
    ("args", "option"),
    [(["--envs", "0"], "--envs"), (["--noise", "-1"], "--noise"), (["--seed", "x"], "--seed")],
)
def test_bad_option_value_is_a_clear_usage_error(args, option):
    result = runner.invoke(app, ["study", *args])
    assert result.exit_code != 0
    assert option in result.stderr and "Invalid value" in result.stderr


def test_library_error_is_a_message_and_exit_code_2(monkeypatch, tmp_path):
    def fail(*args, **kwargs):
        raise InputError("expected a seed >= 0, got -3")

    monkeypatch.setattr(topo_nav.paper.study, "run_study", fail)
    result = runner.invoke(app, ["study", "--out", str(tmp_path)])
    assert result.exit_code == EXIT_LIBRARY_ERROR == 2
    assert "error: expected a seed >= 0, got -3" in result.stderr
    assert "Traceback" not in result.output
