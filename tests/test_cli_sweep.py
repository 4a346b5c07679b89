"""`topo-nav sweep` through typer's CliRunner with the engine's run_sweep replaced by one that
returns hand-made records (fast): exit codes 0/1/2, --json, the table, the baseline, bad input.
One sweep through the real engine is in the engine's tests."""

from __future__ import annotations

import io
import json
import types
from pathlib import Path

import pytest
from rich.console import Console
from test_sweep_report import record
from typer.testing import CliRunner

from cli import ExitCode, app
from cli_sweep import _sweep_progress

runner = CliRunner(env={"COLUMNS": "250"})  # wide: messages keep their lines whole

CASES = """
[[case]]
id = "a"
world = "office"
routes = "1.5,1.5;4.5,1.6"
teach_seed = 0
run = [{name = "r0"}]
"""


class FakeEngine:
    """Stands in for ``sim.sweep.engine.run_sweep``: records its calls, reports progress once
    and returns ``self.records`` as the outcome."""

    def __init__(self) -> None:
        self.records: list[dict] = [record("a")]
        self.calls: list[tuple] = []

    def __call__(self, cases, out_dir, **options):
        self.calls.append((cases, Path(out_dir), options))
        passed = sum(1 for r in self.records if r["success"])
        progress = types.SimpleNamespace(done=len(self.records), total=len(self.records),
                                         passed=passed, failed=len(self.records) - passed,
                                         errors=0, skipped=0)
        if options.get("progress") is not None:
            options["progress"](progress)
        return types.SimpleNamespace(records=list(self.records), wall_time=12.0,
                                     ran=len(self.records), skipped=0,
                                     scheduler="tcp://127.0.0.1:8786",
                                     workers=sorted({r["worker"] for r in self.records}))


@pytest.fixture
def engine(monkeypatch):
    """The fake engine in place of run_sweep."""
    import sim.sweep.engine as module

    fake = FakeEngine()
    monkeypatch.setattr(module, "run_sweep", fake)
    return fake


@pytest.fixture
def cases_file(tmp_path):
    path = tmp_path / "cases.toml"
    path.write_text(CASES)
    return path


def sweep(*args: str):
    return runner.invoke(app, ["sweep", *map(str, args)])


# --------------------------------------------------------------------------- smoke


def test_help_reads_well():
    result = sweep("--help")
    assert result.exit_code == 0
    text = " ".join(result.stdout.split())
    for option in ("SUITE_OR_FILE", "--out", "--workers", "--scheduler", "--baseline",
                   "--rerun-failed", "--time-limit", "--json", "smoke", "docs/sweep.md"):
        assert option in text, option
    for code in ("0 every run not expected to fail succeeded", "1 a run failed",
                 "2 bad input", "3 an internal error"):
        assert code in text, code
    assert "[s]" in text  # units survive rich markup
    assert "sweep" in runner.invoke(app, ["--help"]).stdout


def test_every_run_passes_exit_zero_and_options_reach_the_engine(engine, cases_file, tmp_path):
    out = tmp_path / "out"
    result = sweep(cases_file, "--out", out, "--workers", "2", "--scheduler", "tcp://h:8786",
                   "--rerun-failed", "--time-limit", "90")
    assert result.exit_code == ExitCode.DONE, result.output
    (cases, out_dir, options), = engine.calls
    assert [c.id for c in cases] == ["a"] and out_dir == out
    assert options["workers"] == 2 and options["scheduler"] == "tcp://h:8786"
    assert options["rerun_failed"] is True and options["time_limit"] == 90.0
    for name in ("report.json", "report.md", "junit.xml", "success.png"):
        assert (out / name).stat().st_size > 0, name
        assert str(out / name) in " ".join(result.stdout.split()) or name == "report.json"
    assert not (out / "failures.png").exists()
    assert "office" in result.stdout and "100%" in result.stdout


def test_json_prints_the_summary(engine, cases_file, tmp_path):
    engine.records = [record("a"), record("b", success=False)]
    result = sweep(cases_file, "--out", tmp_path, "--json")
    assert result.exit_code == ExitCode.NOT_REACHED, result.output
    summary = json.loads(result.stdout)
    assert "runs" not in summary and summary["exit_code"] == 1
    assert summary["overall"]["runs"] == 2 and summary["overall"]["successes"] == 1
    assert summary["summary"][0]["success_rate"] == 0.5
    assert summary["suite"] == str(cases_file) and summary["overall"]["wall_time"] == 12.0
    assert summary["scheduler"] == "tcp://127.0.0.1:8786"
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["summary"] == summary["summary"] and len(on_disk["runs"]) == 2


def test_the_progress_bar_shows_the_live_counts():
    buffer = io.StringIO()
    console = Console(file=buffer, force_terminal=True, width=120)
    with _sweep_progress(console) as progress:
        progress(types.SimpleNamespace(done=17, total=40, passed=12, failed=1, errors=0,
                                       skipped=4))
    text = buffer.getvalue()  # the last frame drawn before the bar is cleared
    assert "17/40" in text and "passed 12 failed 1 errors 0 skipped 4" in text


# --------------------------------------------------------------------------- exit codes


@pytest.mark.parametrize(("runs", "code"), [
    ([record("a"), record("b", success=False)], 1),               # a failure
    ([record("a"), record("b", status="error")], 1),              # an error
    ([record("a"), record("b", success=False, expected_fail=True)], 0),  # expected to fail
    ([record("a"), record("b", expected_fail=True)], 0),          # unexpectedly passed
])  # fmt: skip
def test_exit_code_counts_runs_not_expected_to_fail(engine, cases_file, tmp_path, runs, code):
    engine.records = runs
    result = sweep(cases_file, "--out", tmp_path)
    assert result.exit_code == code, result.output
    assert (tmp_path / "failures.png").exists() == (code == 1)


def test_baseline_newly_failing_is_printed_and_exits_one(engine, cases_file, tmp_path):
    engine.records = [record("a"), record("b"), record("c", success=False, expected_fail=True)]
    assert sweep(cases_file, "--out", tmp_path / "old").exit_code == 0
    engine.records = [record("a", success=False, expected_fail=True), record("b"),
                      record("d")]
    result = sweep(cases_file, "--out", tmp_path / "new", "--baseline",
                   tmp_path / "old" / "report.json")
    assert result.exit_code == ExitCode.NOT_REACHED, result.output  # a/r0 newly fails
    text = " ".join(result.stdout.split())
    assert "newly failing vs baseline (1): a/r0" in text
    assert "new vs baseline (1): d/r0" in text and "disappeared vs baseline (1): c/r0" in text
    data = json.loads((tmp_path / "new" / "report.json").read_text())
    assert data["baseline"]["newly_failing"] == ["a/r0"]
    assert "**Newly failing** (1): `a/r0`" in (tmp_path / "new" / "report.md").read_text()


def test_baseline_newly_passing_only_exits_zero(engine, cases_file, tmp_path):
    engine.records = [record("a", success=False, expected_fail=True)]
    assert sweep(cases_file, "--out", tmp_path / "old").exit_code == 0
    engine.records = [record("a")]
    result = sweep(cases_file, "--out", tmp_path / "new", "--baseline",
                   tmp_path / "old" / "report.json", "--json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["baseline"]["newly_passing"] == ["a/r0"]


# --------------------------------------------------------------------------- bad input


def test_a_bad_baseline_exits_two_naming_it_before_any_run(engine, cases_file, tmp_path):
    bad = tmp_path / "not_a_report.json"
    bad.write_text('{"hello": 1}')
    result = sweep(cases_file, "--out", tmp_path / "out", "--baseline", bad)
    assert result.exit_code == ExitCode.BAD_INPUT
    assert "not_a_report.json" in result.stderr and engine.calls == []
    result = sweep(cases_file, "--out", tmp_path / "out", "--baseline", tmp_path / "gone.json")
    assert result.exit_code == ExitCode.BAD_INPUT and "gone.json" in result.stderr


def test_an_unreadable_cases_file_exits_two_naming_it(engine, tmp_path):
    result = sweep(tmp_path / "missing.toml", "--out", tmp_path / "out")
    assert result.exit_code == ExitCode.BAD_INPUT and "missing.toml" in result.stderr
    bad = tmp_path / "bad.toml"
    bad.write_text("[[case]]\nid = 3\n")
    result = sweep(bad, "--out", tmp_path / "out")
    assert result.exit_code == ExitCode.BAD_INPUT and "bad.toml" in result.stderr
    assert engine.calls == []


def test_an_unknown_suite_exits_two_naming_it(engine, tmp_path):
    result = sweep("smokey", "--out", tmp_path / "out")
    assert result.exit_code == ExitCode.BAD_INPUT, result.output
    assert "smokey" in result.stderr and engine.calls == []


@pytest.mark.parametrize("option", [["--time-limit", "0"], ["--time-limit", "nan"],
                                    ["--time-limit", "-5"], ["--workers", "0"]])
def test_bad_options_exit_two(engine, cases_file, tmp_path, option):
    result = sweep(cases_file, "--out", tmp_path, *option)
    assert result.exit_code == ExitCode.BAD_INPUT and option[0] in result.stderr
    assert engine.calls == []


def test_only_keeps_the_matching_runs_and_drops_cases_left_empty(engine, tmp_path):
    result = sweep("generalize", "--out", tmp_path, "--only", "*/dusk", "--only", "field3/st*")
    assert result.exit_code == ExitCode.DONE, result.output
    (cases, _, _), = engine.calls
    names = sorted(f"{c.id}/{r.name}" for c in cases for r in c.runs)
    # the suite's maps with a dusk run: the 6 of today's worlds and the 3 new families
    expected = sorted([f"{m}/dusk" for m in ("office", "two_rooms", "corridor", "random1",
                                              "random3", "random5", "field3", "warehouse2",
                                              "plain3")] + ["field3/static"])
    assert names == expected
    assert "corridor_loop" not in {c.id for c in cases}  # no run left: not taught


def test_only_matching_nothing_exits_two_naming_the_pattern(engine, tmp_path):
    result = sweep("smoke", "--out", tmp_path, "--only", "nope/*")
    assert result.exit_code == ExitCode.BAD_INPUT
    assert "'nope/*'" in result.output and "CASE/RUN" in result.output
    assert not engine.calls


def test_the_table_shows_false_and_unclaimed_successes(engine, cases_file, tmp_path):
    engine.records = [record("a", reached=True), record("b", reached=False),
                      record("c", success=False, reached=True, false_success=True)]
    result = sweep(cases_file, "--out", tmp_path)
    assert result.exit_code == 1, result.output
    rows = {line.split()[0]: line.split() for line in result.stdout.splitlines() if line.strip()}
    # family office, condition static: 2 of 3 passed; 1 false success, 1 unclaimed success
    assert rows["office"][2:5] == ["2/3", "67%", "1/1"], rows["office"]
    assert rows["all"][1:4] == ["2/3", "67%", "1/1"], rows["all"]
