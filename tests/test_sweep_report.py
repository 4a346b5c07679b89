"""The sweep report on hand-made records: verdicts, the summary by family x condition (numbers
derived by hand), overall figures, the baseline comparison, exit codes, junit.xml, report.md and
the pictures."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest

from sim.sweep.report import (
    EXPECTED,
    UNEXPECTED_PASS,
    build_report,
    compare,
    exit_code,
    load_baseline,
    overall,
    summarize,
    verdict,
    write_report,
)
from topo_nav.errors import InputError


def record(case: str, run: str = "r0", *, family: str = "office", condition: str = "static",
           success: bool = True, status: str = "done", expected_fail: bool = False,
           **fields) -> dict:
    """One run record in the engine's schema (docs/sweep.md); ``fields`` override."""
    done = status == "done"
    base = {
        "id": f"{case}/{run}", "case": case, "run": run, "world": f"{family}-1",
        "family": family, "condition": condition, "target": 5, "seed": 0,
        "people": 2 if condition == "people" else 0, "expected_fail": expected_fail,
        "expect_reason": "known limitation" if expected_fail else None, "status": status,
        "success": success and done, "reason": "reached" if success and done else "lost",
        "position_error": 0.1 if done else None, "heading_error_deg": 2.0 if done else None,
        "spl": 0.9 if done else None, "lateral_rmse": 0.05 if done else None,
        "ndtw": 0.95 if done else None, "replans": 0 if done else None,
        "nodes_visited": 6 if done else None, "sim_time": 30.0 if done else None,
        "path_length": 4.0 if done else None, "shortest": 3.6 if done else None,
        "worker": "tcp://127.0.0.1:40001", "wall_time": 10.0, "teach_wall_time": 20.0,
        "overhead": 0.05, "key": f"k-{case}-{run}", "code_version": "abc123",
        "traceback": None if done else "Traceback (most recent call last):\n  ...\n"
                                       "RuntimeError: boom\n",
        "attempts": 1, "taught_path": [[0, 0], [1, 0], [2, 1]],
        "driven_path": [[0, 0], [1, 0.2], [1.5, 1.4]] if done else [],
    }
    if status == "error":
        base["reason"] = "raised RuntimeError: boom"
    base.update(fields)
    return base


@pytest.fixture
def records():
    """office/static: 3 runs, 2 succeed (position errors 0.1, 0.4, 0.7; SPL 0.9, 0.6, 0.0);
    office/people: 1 error and 1 success; corridor/static: 1 expected failure that fails and
    1 expected failure that succeeds (counted apart)."""
    return [
        record("a", "r0", position_error=0.1, spl=0.9, lateral_rmse=0.02,
               follow_lateral_rmse=0.02),
        record("a", "r1", position_error=0.4, spl=0.6, lateral_rmse=0.08,
               follow_lateral_rmse=0.12),
        record("b", "r0", success=False, position_error=0.7, spl=0.0, lateral_rmse=0.5,
               follow_lateral_rmse=0.3),
        record("c", "r0", condition="people", status="error", worker="tcp://127.0.0.1:40002"),
        record("c", "r1", condition="people", worker="tcp://127.0.0.1:40002"),
        record("d", "r0", family="corridor", success=False, expected_fail=True),
        record("d", "r1", family="corridor", expected_fail=True),
    ]


def _group(summary, family, condition):
    return next(g for g in summary if (g["family"], g["condition"]) == (family, condition))


# --------------------------------------------------------------------------- value


def test_verdicts(records):
    assert [verdict(r) for r in records] == ["passed", "passed", "failed", "error", "passed",
                                             EXPECTED, UNEXPECTED_PASS]
    # an error of a run expected to fail is its expected failure (it did not reach)
    assert verdict(record("e", status="error", expected_fail=True)) == EXPECTED


def test_summary_by_family_and_condition(records):
    summary = summarize(records)
    assert [(g["family"], g["condition"]) for g in summary] == [
        ("corridor", "static"), ("office", "people"), ("office", "static")]
    s = _group(summary, "office", "static")
    assert (s["runs"], s["successes"], s["failures"], s["errors"]) == (3, 2, 1, 0)
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["mean_spl"] == pytest.approx((0.9 + 0.6 + 0.0) / 3)
    assert s["median_position_error"] == pytest.approx(0.4)
    assert s["median_lateral_rmse"] == pytest.approx(0.08)
    assert s["median_follow_lateral_rmse"] == pytest.approx(0.12)
    assert s["off_path"] == 2  # 0.12 and 0.3 are above 0.10 m; 0.02 is not
    p = _group(summary, "office", "people")
    assert (p["runs"], p["successes"], p["errors"], p["success_rate"]) == (2, 1, 1, 0.5)
    assert p["median_position_error"] == pytest.approx(0.1)  # the error has none
    # SPL counts the error as a failed episode, 0 (not left out, which would make it 0.9)
    assert p["mean_spl"] == pytest.approx((0.0 + 0.9) / 2)
    c = _group(summary, "corridor", "static")
    assert (c["runs"], c["success_rate"], c["mean_spl"]) == (0, None, None)
    assert (c["expected_failures"], c["unexpectedly_passed"]) == (1, 1)


def test_overall_figures(records):
    o = overall(records, wall_time=60.0, ran=5, skipped=2)
    assert (o["total"], o["runs"], o["successes"], o["errors"]) == (7, 5, 3, 1)
    assert o["success_rate"] == pytest.approx(3 / 5)
    assert o["runs_per_hour"] == pytest.approx(5 / 60 * 3600)
    assert o["workers"] == {"tcp://127.0.0.1:40001": 5, "tcp://127.0.0.1:40002": 2}
    assert o["overhead_mean"] == pytest.approx(0.05)
    assert o["overhead_fraction"] == pytest.approx(0.05 / 10.0)
    # Dask's compute time, when the records have it, is the runs' own time
    timed = [r | {"compute_time": 8.0, "transfer_time": 0.01} for r in records]
    o = overall(timed)
    assert o["overhead_fraction"] == pytest.approx(0.05 / 8.0)
    assert o["transfer_time_mean"] == pytest.approx(0.01)
    assert overall(records)["ran"] == 7 and overall(records)["runs_per_hour"] is None


def test_exit_code_counts_only_runs_not_expected_to_fail(records):
    assert exit_code(records) == 1  # b failed, c errored
    fine = [r for r in records if verdict(r) not in ("failed", "error")]
    assert exit_code(fine) == 0  # an expected failure and an unexpected pass do not fail it
    assert exit_code([]) == 0


def test_baseline_newly_failing_passing_new_disappeared(records):
    old = [{"id": "a/r0", "success": True}, {"id": "b/r0", "success": True},
           {"id": "c/r1", "success": False}, {"id": "d/r0", "success": True},
           {"id": "gone/r0", "success": True}]
    cmp = compare(records, old)
    assert cmp["newly_failing"] == ["b/r0", "d/r0"]  # d/r0 now expected to fail: still listed
    assert cmp["newly_passing"] == ["c/r1"]
    assert cmp["new"] == ["a/r1", "c/r0", "d/r1"]
    assert cmp["disappeared"] == ["gone/r0"] and cmp["compared"] == 4


def test_a_newly_failing_run_makes_the_exit_one_even_if_expected_to_fail():
    now = [record("a"), record("d", success=False, expected_fail=True)]
    assert exit_code(now) == 0
    cmp = compare(now, [{"id": "d/r0", "success": True}])
    assert cmp["newly_failing"] == ["d/r0"] and exit_code(now, cmp) == 1
    assert exit_code(now, compare(now, [{"id": "d/r0", "success": False}])) == 0


def test_report_json_layout(records):
    rep = build_report(records, suite="smoke", wall_time=60.0, ran=7,
                       baseline=[{"id": "a/r0", "success": False}], created=0.0)
    assert rep["format"] == "topo-nav sweep report" and rep["suite"] == "smoke"
    assert rep["code_version"] == "abc123" and rep["created"] == "1970-01-01T00:00:00Z"
    assert rep["exit_code"] == 1 and rep["baseline"]["newly_passing"] == ["a/r0"]
    assert [e["id"] for e in rep["runs"]] == sorted(r["id"] for r in records)
    err = next(e for e in rep["runs"] if e["id"] == "c/r0")
    assert err["traceback_tail"] == "RuntimeError: boom" and err["verdict"] == "error"
    for e in rep["runs"]:
        assert not {"taught_path", "driven_path", "traceback"} & e.keys()
        assert {"id", "world", "condition", "success", "reason", "position_error",
                "heading_error_deg", "spl", "lateral_rmse", "ndtw", "replans", "worker",
                "wall_time", "overhead", "key"} <= e.keys()
    json.dumps(rep)  # serialisable as is


# --------------------------------------------------------------------------- files


def test_write_report_writes_every_file(records, tmp_path):
    rep = write_report(records, tmp_path / "sweep", suite="smoke", wall_time=60.0)
    names = {"report.json", "report.md", "junit.xml", "success.png", "failures.png"}
    assert set(rep.files) == names and rep.exit_code == 1
    for name in names:
        assert (tmp_path / "sweep" / name).stat().st_size > 0, name
    for png in ("success.png", "failures.png"):
        assert (tmp_path / "sweep" / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads((tmp_path / "sweep" / "report.json").read_text())
    assert data["overall"]["runs"] == 5 and len(data["runs"]) == 7
    assert "runs" not in rep.summary and rep.summary["summary"] == data["summary"]


def test_no_failures_png_when_nothing_failed(tmp_path):
    (tmp_path / "failures.png").write_bytes(b"old")  # from an earlier sweep in the same DIR
    rep = write_report([record("a"), record("d", success=False, expected_fail=True)], tmp_path,
                       suite="smoke")
    assert rep.exit_code == 0 and "failures.png" not in rep.files
    assert not (tmp_path / "failures.png").exists()
    assert (tmp_path / "success.png").stat().st_size > 0


def test_report_md_lists_tables_and_failed_runs(records, tmp_path):
    write_report(records, tmp_path, suite="smoke", plots=False,
                 baseline=[{"id": "a/r0", "success": True}, {"id": "b/r0", "success": True}])
    md = (tmp_path / "report.md").read_text()
    assert "| family | condition | runs | passed | success rate |" in md
    assert "| office | static | 3 | 2 | 67% | 0.50 | 0.400 | 0.080 | 0.120 | 2 | 0 | 0 | 0 |" in md
    assert "## Failed and errored runs (2)" in md
    assert "- `b/r0` failed: lost, 0.700 m from target" in md
    assert "- `c/r0` error: raised RuntimeError: boom (RuntimeError: boom)" in md
    assert "## Unexpectedly passed (1)" in md and "`d/r1`" in md
    assert "**Newly failing** (1): `b/r0`" in md
    assert "| tcp://127.0.0.1:40002 | 2 |" in md
    # a/r1 (0.12) and b/r0 (0.3) follow more than 0.10 m off the taught path; a/r0 (0.02) not
    assert "## Following more than 0.10 m off the taught path (2)" in md
    assert "- `a/r1` passed: following lateral RMSE 0.120 m (whole path 0.080 m)" in md
    assert "`a/r0` passed: following" not in md


def test_junit_parses_and_counts(records, tmp_path):
    write_report(records, tmp_path, suite="smoke", plots=False)
    root = ET.parse(tmp_path / "junit.xml").getroot()
    suite = root.find("testsuite")
    assert root.tag == "testsuites" and suite is not None
    cases = suite.findall("testcase")
    assert len(cases) == 7 == int(suite.get("tests"))
    assert (suite.get("failures"), suite.get("errors"), suite.get("skipped")) == ("1", "1", "1")
    assert sum(c.find("failure") is not None for c in cases) == 1
    assert sum(c.find("error") is not None for c in cases) == 1
    assert sum(c.find("skipped") is not None for c in cases) == 1
    by_name = {c.get("name"): c for c in cases}
    assert by_name["b/r0"].get("classname") == "office.static"
    assert by_name["b/r0"].find("failure").get("message") == "lost"
    assert "RuntimeError: boom" in by_name["c/r0"].find("error").text
    assert by_name["a/r0"].get("time") == "10.000" and len(by_name["a/r0"]) == 0
    assert "unexpectedly passed" in by_name["d/r1"].find("system-out").text


def test_junit_survives_control_characters_and_markup(tmp_path):
    r = record("x<&>", success=False, reason='bad "quote" \x07 <tag>')
    write_report([r], tmp_path, suite="a&b", plots=False)
    case = ET.parse(tmp_path / "junit.xml").getroot().find("testsuite/testcase")
    assert case.get("name") == "x<&>/r0" and case.find("failure").get("message").startswith("bad")


# --------------------------------------------------------------------------- exception


@pytest.mark.parametrize("text", ["not json", "[1, 2]", '{"runs": [{"id": "a"}]}',
                                  '{"summary": []}'])
def test_a_baseline_that_is_not_a_report_is_refused_naming_the_file(tmp_path, text):
    path = tmp_path / "old.json"
    path.write_text(text)
    with pytest.raises(InputError, match=r"old\.json"):
        load_baseline(path)


def test_a_missing_baseline_is_refused_naming_the_file(tmp_path):
    with pytest.raises(InputError, match=r"missing\.json"):
        load_baseline(tmp_path / "missing.json")


def test_a_written_report_is_a_valid_baseline(records, tmp_path):
    write_report(records, tmp_path, suite="smoke", plots=False)
    old = load_baseline(tmp_path / "report.json")
    assert compare(records, old)["newly_failing"] == [] and len(old) == 7


def test_false_successes_and_kidnaps_recovered_by_family_and_condition(tmp_path):
    kid = [{"time": 15.0, "from": [1, 1, 0], "to": [4, 1, 0]}]
    recs = [
        record("a", "k1", condition="kidnap", kidnaps=kid),  # recovered
        record("a", "k2", condition="kidnap", success=False, kidnaps=kid, bumps=1),
        record("a", "k3", condition="kidnap", kidnaps=[]),  # over before 15 s: not kidnapped
        record("a", "d", condition="lighting", success=False, reached=True, false_success=True),
        record("a", "o", condition="obstacle", success=False, bumps=3),
    ]
    rows = {g["condition"]: g for g in summarize(recs)}
    assert (rows["kidnap"]["kidnapped"], rows["kidnap"]["kidnaps_recovered"]) == (2, 1)
    assert rows["kidnap"]["bumps"] == 1 and rows["obstacle"]["bumps"] == 3
    assert rows["lighting"]["false_successes"] == 1 and rows["kidnap"]["false_successes"] == 0
    total = overall(recs)
    assert (total["false_successes"], total["kidnapped"], total["kidnaps_recovered"]) == (1, 2, 1)
    write_report(recs, tmp_path, suite="generalize", plots=False)
    md = (tmp_path / "report.md").read_text()
    assert "false successes" in md and "kidnaps recovered" in md
    assert "FALSE SUCCESS" in md and "kidnapped at 15.0 s" in md
    case = {c.get("name"): c for c in ET.parse(tmp_path / "junit.xml").getroot().iter("testcase")}
    assert case["a/d"].find("failure").get("type") == "false success"
    assert case["a/o"].find("failure").get("type") == "not reached"


def test_a_success_the_navigator_did_not_claim_is_counted_and_listed(tmp_path):
    recs = [
        record("a", "claimed", reached=True),
        record("a", "unclaimed", reason="not at the goal: docking ended", reached=False),
        record("a", "lost", success=False, reached=False),  # a failure, not "unclaimed"
        record("a", "old"),  # a record without "reached" (older engines): not counted
    ]
    assert overall(recs)["unclaimed"] == 1 and summarize(recs)[0]["unclaimed"] == 1
    write_report(recs, tmp_path, suite="smoke", plots=False)
    md = (tmp_path / "report.md").read_text()
    section = md.split("## Passed, not claimed (1)")[1]
    assert "`a/unclaimed` passed: not at the goal" in section and "a/claimed" not in section
    assert "| false successes | unclaimed |" in md
