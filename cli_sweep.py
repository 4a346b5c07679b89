"""``topo-nav sweep``: route regression over a suite of cases on Dask distributed.

Registered on the app by ``cli.py`` (``app.command("sweep", epilog=SWEEP_EPILOG)(sweep)``), so
its errors go through the one handler there; this module does not import ``cli``. The command
parses its options, loads the cases (:func:`sim.sweep.suites.load`), runs them
(:func:`sim.sweep.engine.run_sweep`) and has :func:`sim.sweep.report.write_report` write every
output and decide the exit code.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

SWEEP_EPILOG = (
    "Exit codes: 0 every run not expected to fail succeeded (and, with --baseline, none newly "
    "fails); 1 a run failed or raised an error, or a run newly fails against the baseline (even "
    "one now expected to fail); 2 bad input (an unknown suite, an unreadable or bad cases file, a "
    "baseline that is not a report.json; the message names it); 3 an internal error, a bug in "
    "topo-nav. Outputs and the report fields: docs/sweep.md."
)


def _finite_positive(value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise typer.BadParameter(f"expected a finite number of seconds > 0, got {value}")
    return value


@contextmanager
def _sweep_progress(console: Console) -> Iterator[Any]:
    """A rich bar on stderr (a terminal only) fed by the engine's ``SweepProgress`` values:
    ``done/total``, then ``passed P failed F errors E skipped S`` and the elapsed time."""
    columns = (TextColumn("sweep"), BarColumn(),
               TextColumn("{task.completed:.0f}/{task.fields[n]}"),
               TextColumn("{task.description}"), TimeElapsedColumn())
    with Progress(*columns, console=console, transient=True,
                  disable=not console.is_terminal) as bar:
        task = bar.add_task("starting", total=None, n="?")

        def progress(p: Any) -> None:
            bar.update(task, completed=p.done, total=p.total or None, n=p.total,
                       description=f"passed {p.passed} failed {p.failed} errors {p.errors} "
                                   f"skipped {p.skipped}")

        yield progress


def _row(g: dict[str, Any]) -> list[str]:
    """A terminal table row: passed ``k/n rate``, false successes and unclaimed ones, SPL,
    medians [m], errors, expected fail/pass."""
    from sim.sweep.report import cell

    rate = "" if g["success_rate"] is None else f" {g['success_rate']:.0%}"
    return [f"{g['successes']}/{g['runs']}{rate}", f"{g['false_successes']}/{g['unclaimed']}",
            cell(g["mean_spl"], ".2f"), cell(g["median_position_error"], ".3f"),
            cell(g["median_lateral_rmse"], ".3f"),
            f"{cell(g['median_follow_lateral_rmse'], '.3f')} ({g['off_path']})", str(g["errors"]),
            f"{g['expected_failures']}/{g['unexpectedly_passed']}"]


def _print_summary(summary: dict[str, Any], files: dict[str, Path]) -> None:
    from sim.sweep.report import LATERAL_TARGET

    console = Console()
    o = summary["overall"]
    table = Table(title=escape(f"sweep {summary['suite']} ({summary['code_version'] or '-'})"),
                  box=box.SIMPLE_HEAD, pad_edge=False, collapse_padding=True)
    for heading in ("family", "condition"):
        table.add_column(heading, overflow="fold")
    following = f"following\nRMSE [m]\n(n > {LATERAL_TARGET:.2f})"
    for heading in ("passed", "false/\nunclaimed", "mean\nSPL", "final\nerror [m]",
                    "lateral\nRMSE [m]", following, "errors", "expected\nfail/pass"):
        table.add_column(escape(heading), justify="right", no_wrap=True)
    for g in summary["summary"]:
        table.add_row(escape(g["family"]), escape(g["condition"]), *_row(g))
    table.add_row("all", "", *_row(o), style="bold")
    console.print(table)
    rate = "" if o["runs_per_hour"] is None else f", {o['runs_per_hour']:.0f} runs/h"
    wall = "" if o["wall_time"] is None else f" in {o['wall_time']:.0f} s"
    console.print(f"{o['total']} runs ({o['ran']} run now, {o['skipped']} done before){wall}{rate} "
                  f"on {len(o['workers'])} worker{'' if len(o['workers']) == 1 else 's'}",
                  highlight=False)
    if "baseline" in summary:
        b = summary["baseline"]
        for title, key in (("newly failing", "newly_failing"), ("newly passing", "newly_passing"),
                           ("new", "new"), ("disappeared", "disappeared")):
            ids = b[key]
            shown = ", ".join(ids[:10]) + (f" and {len(ids) - 10} more" if len(ids) > 10 else "")
            console.print(escape(f"{title} vs baseline ({len(ids)}): {shown or 'none'}"),
                          highlight=False)
    for name in ("report.md", "junit.xml", "success.png", "failures.png"):
        if name in files:
            console.print(escape(f"{name}: {files[name]}"), highlight=False)


def sweep(
    suite_or_file: Annotated[str, typer.Argument(
        metavar="SUITE_OR_FILE",
        help="A built-in suite (smoke: at most 4 short runs, for CI; standard; full; generalize; "
             "holdout: generalize's conditions in worlds never tuned on) or a TOML "
             "cases file (docs/sweep-cases.md).")],
    out: Annotated[Path, typer.Option(
        help="Folder for report.json, report.md, junit.xml, the pictures and runs/ (one file "
             "per run; a sweep started again with the same arguments skips what is there).")],
    workers: Annotated[int | None, typer.Option(
        min=1, max=4096, help="Local worker processes, one thread each (default: one per core). "
        "Ignored with --scheduler.")] = None,
    scheduler: Annotated[str | None, typer.Option(
        metavar="ADDR", help="A running Dask scheduler, e.g. tcp://host:8786, whose workers have "
        "topo-nav installed (default: Dask's DASK_SCHEDULER_ADDRESS, else a local cluster).")
                         ] = None,
    baseline: Annotated[Path | None, typer.Option(
        metavar="REPORT.json", help="An earlier report.json: list the runs that newly fail, newly "
        "pass, are new or disappeared; a newly failing run makes the exit code 1.")] = None,
    rerun_failed: Annotated[bool, typer.Option(
        "--rerun-failed", help="Run again the runs in --out that failed or raised an error "
        "(those that succeeded are kept).")] = False,
    time_limit: Annotated[float | None, typer.Option(
        callback=_finite_positive, metavar="S", help="Wall-clock limit of one run \\[s]; a run "
        "past it is recorded as an error (default: the case's, else the engine's).")] = None,
    rerun_dir: Annotated[Path | None, typer.Option(
        metavar="DIR", help="A Rerun recording of each run: DIR/<case>/<run>.rrd "
        "(docs/rerun.md; a folder the workers can write).")] = None,
    only: Annotated[list[str] | None, typer.Option(
        metavar="CASE/RUN", help="Only the runs whose CASE/RUN name matches this shell pattern "
        "(repeatable), e.g. '*/dusk' or 'field3/*'; maps of cases left without runs are not "
        "taught.")] = None,
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print the report summary (report.json without its runs) to stdout.")
                       ] = False,
) -> None:
    """Sweep: teach each case's map once, repeat its runs on Dask, and report (docs/sweep.md)."""
    from sim.sweep import cases as case_files
    from sim.sweep import engine, report, suites

    old = report.load_baseline(baseline) if baseline else None  # bad input before any run
    cases = suites.load(suite_or_file)  # InputError naming an unknown suite or a bad file
    cases = case_files.select(cases, only or ())
    with _sweep_progress(Console(stderr=True)) as progress:
        outcome = engine.run_sweep(cases, out, workers=workers, scheduler=scheduler,
                                   rerun_failed=rerun_failed, time_limit=time_limit,
                                   progress=progress, rerun_dir=rerun_dir)
    rep = report.write_report(outcome.records, out, suite=suite_or_file,
                              wall_time=outcome.wall_time, ran=outcome.ran,
                              skipped=outcome.skipped, scheduler=outcome.scheduler,
                              baseline=old)
    if as_json:
        typer.echo(json.dumps(rep.summary, indent=2, default=str))
    else:
        _print_summary(rep.summary, rep.files)
    raise typer.Exit(rep.exit_code)
