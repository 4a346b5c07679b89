"""The sweep report: pure functions over run records (no dask, no pybullet).

A record is one dict per repeat run, as the sweep engine returns it (the keys in
``docs/sweep.md``). From a list of them this module derives

- each run's **verdict** (:func:`verdict`): ``passed``, ``failed``, ``error``, ``expected failure``
  or ``unexpectedly passed`` (a run expected to fail that succeeded);
- the **summary** by world family x condition (:func:`summarize`) and the **overall** figures
  (:func:`overall`): runs, successes, success rate, mean SPL, median final and lateral errors,
  errors, throughput, the workers seen, Dask's overhead;
- the comparison with an earlier report (:func:`compare`, :func:`load_baseline`);
- the **exit code** (:func:`exit_code`): 0 when every run not expected to fail succeeded and no
  run newly fails against the baseline, 1 otherwise;

and writes ``report.json``, ``report.md``, ``junit.xml`` and the pictures (:func:`write_report`).
Expected failures are shown apart: they count neither for nor against the success rate, and an
error of a run expected to fail counts as its expected failure (the run did not reach).
"""

from __future__ import annotations

import json
import statistics
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from topo_nav.errors import InputError

#: Report format written in ``report.json`` (``format``, ``version``) and checked in baselines.
FORMAT = "topo-nav sweep report"
VERSION = 1

#: Record keys that stay in the per-run files ``DIR/runs/<key>.json`` only.
RUN_FILE_ONLY = ("taught_path", "driven_path", "traceback")

PASSED, FAILED, ERROR = "passed", "failed", "error"
EXPECTED, UNEXPECTED_PASS = "expected failure", "unexpectedly passed"
VERDICTS = (PASSED, FAILED, ERROR, EXPECTED, UNEXPECTED_PASS)

Record = dict[str, Any]

#: The issue's bound on a run's lateral RMSE against its taught path [m]; ``off_path`` counts
#: the runs whose following (``follow_lateral_rmse``, the obstacle phases left out) exceeds it.
LATERAL_TARGET = 0.10


def verdict(record: Record) -> str:
    """One of :data:`VERDICTS` for a record (see the module docstring)."""
    if record.get("expected_fail"):
        return UNEXPECTED_PASS if record.get("success") else EXPECTED
    if record.get("status") == "error":
        return ERROR
    return PASSED if record.get("success") else FAILED


def _traceback_tail(text: str | None) -> str | None:
    """The last non-empty line of a traceback (the exception), or None."""
    lines = [ln.strip() for ln in (text or "").splitlines() if ln.strip()]
    return lines[-1] if lines else None


def entry(record: Record) -> Record:
    """A record as ``report.json`` lists it: every key but the paths and the traceback, plus
    ``verdict`` and ``traceback_tail`` (the traceback's last line, the exception)."""
    out = {k: v for k, v in record.items() if k not in RUN_FILE_ONLY}
    out["verdict"] = verdict(record)
    out["traceback_tail"] = _traceback_tail(record.get("traceback"))
    return out


def _mean(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return statistics.fmean(vals) if vals else None


def _median(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return statistics.median(vals) if vals else None


def _spl(record: Record) -> float | None:
    """A run's SPL for the mean: 0 for an error (a crashed episode did not reach), else its
    own (None when it has none)."""
    return 0.0 if record.get("status") == "error" else record.get("spl")


def _counts(entries: Sequence[Record]) -> dict[str, Any]:
    """Runs, successes and the figures over the runs that count (not expected to fail)."""
    counted = [e for e in entries if not e.get("expected_fail")]
    successes = sum(1 for e in counted if e.get("success"))
    return {
        "runs": len(counted),
        "successes": successes,
        "success_rate": successes / len(counted) if counted else None,
        "failures": sum(1 for e in counted if verdict(e) == FAILED),
        "errors": sum(1 for e in counted if verdict(e) == ERROR),
        "mean_spl": _mean(_spl(e) for e in counted),
        "median_position_error": _median(e.get("position_error") for e in counted),
        "median_lateral_rmse": _median(e.get("lateral_rmse") for e in counted),
        "median_follow_lateral_rmse": _median(e.get("follow_lateral_rmse") for e in counted),
        "off_path": sum(1 for e in counted if (e.get("follow_lateral_rmse") or 0) > LATERAL_TARGET),
        "expected_failures": sum(1 for e in entries if verdict(e) == EXPECTED),
        "unexpectedly_passed": sum(1 for e in entries if verdict(e) == UNEXPECTED_PASS),
        **_condition_counts(counted),
    }


def _condition_counts(counted: Sequence[Record]) -> dict[str, Any]:
    """``false_successes`` (the navigator said reached, ground truth disagrees),
    ``unclaimed`` (successes the navigator did not claim: within the tolerances, but it ended
    saying not reached), ``kidnapped`` (runs in which a kidnapping happened),
    ``kidnaps_recovered`` (of those, the successes) and ``bumps`` (their sum), over the runs
    that count."""
    kidnapped = [e for e in counted if e.get("kidnaps")]
    return {
        "false_successes": sum(1 for e in counted if e.get("false_success")),
        "unclaimed": sum(1 for e in counted if _unclaimed(e)),
        "kidnapped": len(kidnapped),
        "kidnaps_recovered": sum(1 for e in kidnapped if e.get("success")),
        "bumps": sum(e.get("bumps") or 0 for e in counted),
    }


def _unclaimed(e: Record) -> bool:
    """A success on ground truth whose navigator ended saying it had not reached the goal."""
    return bool(e.get("success")) and e.get("reached") is False


def summarize(records: Sequence[Record]) -> list[Record]:
    """One row per (world family, condition), sorted: :func:`_counts` with the two names.

    ``runs``, ``successes``, ``success_rate``, ``failures``, ``errors``, ``mean_spl`` (an error
    counts as SPL 0, as a failed episode), the medians (``median_position_error`` [m],
    ``median_lateral_rmse`` and ``median_follow_lateral_rmse`` [m], over the runs that have
    them, i.e. not errors) and ``off_path`` (runs following more than :data:`LATERAL_TARGET`
    off the taught path) count runs not expected to fail; ``expected_failures`` and
    ``unexpectedly_passed`` count the others. ``success_rate`` is None when every run of the
    group is expected to fail.
    """
    groups: dict[tuple[str, str], list[Record]] = {}
    for r in records:
        groups.setdefault((str(r.get("family")), str(r.get("condition"))), []).append(r)
    return [{"family": f, "condition": c, **_counts(rs)} for (f, c), rs in sorted(groups.items())]


def _own_time(record: Record) -> float | None:
    """A run's own time [s]: Dask's compute time of its task, else its wall time."""
    return record.get("compute_time") or record.get("wall_time")


def overall(records: Sequence[Record], *, wall_time: float | None = None, ran: int | None = None,
            skipped: int = 0) -> Record:
    """Figures over the whole sweep.

    Args:
        records: every run of the sweep (those run now and those resumed from DIR).
        wall_time: the sweep's wall time [s] (None: unknown).
        ran: runs executed by this sweep (default: all records less ``skipped``).
        skipped: runs already done in DIR, not run again.

    Returns:
        :func:`_counts` over all runs, and ``ran``, ``skipped``, ``wall_time`` [s],
        ``runs_per_hour`` (runs executed per hour of wall time), ``workers`` (address -> runs
        it did), ``run_time_mean`` [s], ``overhead_mean`` [s] and ``transfer_time_mean`` [s]
        (Dask's scheduling and transfer per run, see ``docs/sweep.md``) and
        ``overhead_fraction`` (total overhead / total own time: the runs' Dask compute time,
        their wall time where that is unknown).
    """
    ran = len(records) - skipped if ran is None else ran
    timed = [r for r in records if r.get("overhead") is not None and _own_time(r)]
    run_time = sum(_own_time(r) for r in timed)
    workers = Counter(str(r["worker"]) for r in records if r.get("worker"))
    return {
        **_counts(records),
        "total": len(records),
        "ran": ran,
        "skipped": skipped,
        "wall_time": wall_time,
        "runs_per_hour": ran / wall_time * 3600.0 if wall_time and ran else None,
        "workers": dict(sorted(workers.items())),
        "run_time_mean": _mean(r.get("wall_time") for r in records),
        "overhead_mean": _mean(r["overhead"] for r in timed),
        "transfer_time_mean": _mean(r.get("transfer_time") for r in timed),
        "overhead_fraction": sum(r["overhead"] for r in timed) / run_time if run_time else None,
    }


# --------------------------------------------------------------------------- the baseline


def load_baseline(path: Path) -> list[Record]:
    """The run entries of an earlier ``report.json``; InputError naming the file if it is not
    one (unreadable, not JSON, or without a ``runs`` list of entries with ``id`` and
    ``success``)."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"--baseline {path}: expected a sweep report.json, could not read it: "
                         f"{err}") from None
    runs = data.get("runs") if isinstance(data, dict) else None
    if (not isinstance(runs, list)
            or not all(isinstance(e, dict) and "id" in e and "success" in e for e in runs)):
        raise InputError(f"--baseline {path}: expected a sweep report.json (a 'runs' list of "
                         "entries with 'id' and 'success'), got something else")
    return runs


def compare(records: Sequence[Record], baseline: Sequence[Record]) -> Record:
    """Runs matched by ``id`` against a baseline's entries.

    Returns:
        ``newly_failing`` (succeeded in the baseline, not now: whether or not it is now
        expected to fail), ``newly_passing`` (did not succeed, does now), ``new`` (not in the
        baseline), ``disappeared`` (only in the baseline): sorted lists of ids; and
        ``compared``, the number of ids in both.
    """
    now = {r["id"]: bool(r.get("success")) for r in records}
    old = {e["id"]: bool(e.get("success")) for e in baseline}
    both = now.keys() & old.keys()
    return {
        "compared": len(both),
        "newly_failing": sorted(i for i in both if old[i] and not now[i]),
        "newly_passing": sorted(i for i in both if now[i] and not old[i]),
        "new": sorted(now.keys() - old.keys()),
        "disappeared": sorted(old.keys() - now.keys()),
    }


def exit_code(records: Sequence[Record], baseline: Record | None = None) -> int:
    """0 when every run not expected to fail succeeded and (with a baseline comparison) no run
    newly fails, else 1. A newly failing run that is now expected to fail still makes it 1:
    marking a regression as expected does not hide it from a baseline comparison."""
    failing = any(verdict(r) in (FAILED, ERROR) for r in records)
    return 1 if failing or (baseline is not None and baseline["newly_failing"]) else 0


# --------------------------------------------------------------------------- report.md

#: The summary table's columns: (heading, key, format).
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("runs", "runs", "d"), ("passed", "successes", "d"), ("success rate", "success_rate", "%"),
    ("mean SPL", "mean_spl", ".2f"), ("median final error [m]", "median_position_error", ".3f"),
    ("median lateral RMSE [m]", "median_lateral_rmse", ".3f"),
    ("median following lateral RMSE [m]", "median_follow_lateral_rmse", ".3f"),
    (f"following lateral RMSE > {LATERAL_TARGET:.2f} m", "off_path", "d"),
    ("errors", "errors", "d"),
    ("expected failures", "expected_failures", "d"),
    ("unexpectedly passed", "unexpectedly_passed", "d"),
    ("false successes", "false_successes", "d"), ("unclaimed", "unclaimed", "d"),
    ("kidnapped", "kidnapped", "d"),
    ("kidnaps recovered", "kidnaps_recovered", "d"), ("bumps", "bumps", "d"),
)


def cell(value: Any, fmt: str) -> str:
    """A table cell: ``-`` for None, a percentage for ``%``, else ``format(value, fmt)``."""
    if value is None:
        return "-"
    return f"{value:.0%}" if fmt == "%" else format(value, fmt)


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    def line(cells: Sequence[str]) -> str:
        return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"

    return [line(header), line(["---"] * len(header)), *(line(r) for r in rows)]


def summary_rows(report: Record) -> list[list[str]]:
    """The summary table's rows: family, condition, then :data:`COLUMNS`; the last row is all."""
    rows = [[g["family"], g["condition"], *(cell(g[k], f) for _, k, f in COLUMNS)]
            for g in report["summary"]]
    return [*rows, ["all", "", *(cell(report["overall"][k], f) for _, k, f in COLUMNS)]]


def _run_line(e: Record) -> str:
    why = e.get("reason") or "-"
    if e.get("verdict") == ERROR or e.get("status") == "error":
        why += f" ({e['traceback_tail']})" if e.get("traceback_tail") else ""
    err = "" if e.get("position_error") is None else f", {e['position_error']:.3f} m from target"
    if e.get("false_success"):
        err += " (FALSE SUCCESS: the navigator said reached)"
    if e.get("kidnaps"):
        err += f", kidnapped at {', '.join(str(k['time']) for k in e['kidnaps'])} s"
    if e.get("bumps"):
        err += f", {e['bumps']} bump(s)"
    expected = f" (expected: {e['expect_reason']})" if e.get("expect_reason") else ""
    return f"- `{e['id']}` {e['verdict']}: {why}{err}{expected}"


def _ids(title: str, ids: Sequence[str]) -> list[str]:
    return [f"**{title}** ({len(ids)}): " + (", ".join(f"`{i}`" for i in ids) or "none"), ""]


def report_markdown(report: Record) -> str:
    """``report.md``: the summary by family x condition, the overall figures, the workers, the
    baseline comparison, the failed, errored and expected-to-fail runs with their reasons, and
    the runs that follow more than :data:`LATERAL_TARGET` off the taught path."""
    o = report["overall"]
    lines = [f"# Sweep {report['suite']}", "",
             f"Code version {report['code_version'] or '-'}, written {report['created']}, "
             f"scheduler {report['scheduler'] or '-'}.", ""]
    lines += _table(["family", "condition", *(h for h, _, _ in COLUMNS)], summary_rows(report))
    rate = "-" if o["runs_per_hour"] is None else f"{o['runs_per_hour']:.0f}"
    wall = "-" if o["wall_time"] is None else f"{o['wall_time']:.1f}"
    frac = "-" if o["overhead_fraction"] is None else f"{o['overhead_fraction']:.2%}"
    lines += ["", f"{o['total']} runs ({o['ran']} run now, {o['skipped']} done before) in "
              f"{wall} s: {rate} runs per hour; Dask overhead {frac} of the run time "
              f"(mean {cell(o['overhead_mean'], '.3f')} s per run of "
              f"{cell(o['run_time_mean'], '.1f')} s).", ""]
    if o["workers"]:
        lines += _table(["worker", "runs"], ([w, str(n)] for w, n in o["workers"].items()))
        lines.append("")
    if "baseline" in report:
        b = report["baseline"]
        lines += ["## Against the baseline", "", f"{b['compared']} runs in both reports.", ""]
        for title, key in (("Newly failing", "newly_failing"), ("Newly passing", "newly_passing"),
                           ("New", "new"), ("Disappeared", "disappeared")):
            lines += _ids(title, b[key])
    sections = (("Failed and errored runs", (FAILED, ERROR)), ("Unexpectedly passed",
                (UNEXPECTED_PASS,)), ("Expected failures", (EXPECTED,)))
    for title, verdicts in sections:
        runs = [e for e in report["runs"] if e["verdict"] in verdicts]
        if runs or verdicts[0] == FAILED:
            items = [_run_line(e) for e in runs] or ["none"]
            lines += [f"## {title} ({len(runs)})", "", *items, ""]
    off = [e for e in report["runs"] if not e.get("expected_fail")
           and (e.get("follow_lateral_rmse") or 0) > LATERAL_TARGET]  # fmt: skip
    if off:  # the target of issue 11, judged on following (the obstacle phases left out)
        lines += [f"## Following more than {LATERAL_TARGET:.2f} m off the taught path ({len(off)})",
                  "", *(f"- `{e['id']}` {e['verdict']}: following lateral RMSE "
                        f"{e['follow_lateral_rmse']:.3f} m (whole path "
                        f"{cell(e.get('lateral_rmse'), '.3f')} m)" for e in off), ""]  # fmt: skip
    unclaimed = [e for e in report["runs"] if e["verdict"] == PASSED and _unclaimed(e)]
    if unclaimed:  # passed on ground truth, but a robot that says so has not arrived for its user
        lines += [f"## Passed, not claimed ({len(unclaimed)})", "",
                  *(_run_line(e) for e in unclaimed), ""]
    return "\n".join(lines).rstrip() + "\n"


# --------------------------------------------------------------------------- writing


@dataclass(frozen=True)
class SweepReport:
    """What :func:`write_report` wrote.

    Attributes:
        exit_code: 0 every run not expected to fail succeeded (and none newly fails), 1 not.
        summary: ``report.json`` without its ``runs`` (what ``sweep --json`` prints).
        files: name -> path of every file written (``report.json``, ``report.md``,
            ``junit.xml``, ``success.png`` and, when a run failed, ``failures.png``).
    """

    exit_code: int
    summary: Record
    files: dict[str, Path] = field(default_factory=dict)


def build_report(records: Sequence[Record], *, suite: str, wall_time: float | None = None,
                 ran: int | None = None, skipped: int = 0, scheduler: str | None = None,
                 baseline: Sequence[Record] | None = None,
                 created: float | None = None) -> Record:
    """The content of ``report.json`` (see ``docs/sweep.md``): format, suite, code version,
    time, scheduler, overall, summary, the baseline comparison (when given), exit code, runs."""
    versions = sorted({str(r["code_version"]) for r in records if r.get("code_version")})
    cmp = compare(records, baseline) if baseline is not None else None
    stamp = time.time() if created is None else created
    report: Record = {
        "format": FORMAT,
        "version": VERSION,
        "suite": suite,
        "code_version": ", ".join(versions) or None,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(stamp)),
        "scheduler": scheduler,
        "overall": overall(records, wall_time=wall_time, ran=ran, skipped=skipped),
        "summary": summarize(records),
    }
    if cmp is not None:
        report["baseline"] = cmp
    report["exit_code"] = exit_code(records, cmp)
    report["runs"] = [entry(r) for r in sorted(records, key=lambda r: str(r["id"]))]
    return report


def write_report(records: Sequence[Record], out_dir: Path, *, suite: str,
                 wall_time: float | None = None, ran: int | None = None, skipped: int = 0,
                 scheduler: str | None = None, baseline: Sequence[Record] | None = None,
                 plots: bool = True) -> SweepReport:
    """Write ``report.json``, ``report.md``, ``junit.xml`` and the pictures to ``out_dir``.

    Args:
        records: every run record (engine's schema, with the paths and tracebacks).
        out_dir: the sweep folder (created if missing).
        suite: the suite name or cases file, as given.
        wall_time, ran, skipped: as in :func:`overall`.
        scheduler: the Dask scheduler's address, or None.
        baseline: the entries of an earlier report (:func:`load_baseline`), or None.
        plots: draw ``success.png`` and ``failures.png`` (matplotlib).

    Returns:
        The exit code, the summary and the files written.
    """
    from sim.sweep.junit import junit_xml

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    report = build_report(records, suite=suite, wall_time=wall_time, ran=ran, skipped=skipped,
                          scheduler=scheduler, baseline=baseline)
    files = {"report.json": out_dir / "report.json", "report.md": out_dir / "report.md",
             "junit.xml": out_dir / "junit.xml"}
    if plots:
        from sim.sweep.plots import save_failures, save_success

        files["success.png"] = save_success(report["summary"], out_dir / "success.png")
        failures = save_failures(records, out_dir / "failures.png")
        if failures is not None:
            files["failures.png"] = failures
        else:
            (out_dir / "failures.png").unlink(missing_ok=True)  # from an earlier sweep
    report["files"] = {name: str(p) for name, p in files.items()}
    files["report.json"].write_text(json.dumps(report, indent=2, default=str) + "\n",
                                    encoding="utf-8")
    files["report.md"].write_text(report_markdown(report), encoding="utf-8")
    junit_xml(records, suite=suite).write(files["junit.xml"], encoding="utf-8",
                                          xml_declaration=True)
    summary = {k: v for k, v in report.items() if k != "runs"}
    return SweepReport(exit_code=report["exit_code"], summary=summary, files=files)
