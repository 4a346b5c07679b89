"""The ``topo-nav`` command line: thin typer commands over the topo_nav library.

Each command parses its options, calls one library function and prints a short summary. Library
errors (:class:`topo_nav.errors.TopoNavError`) become a message on stderr and exit code 2, the
same code click gives a bad option. Add a command as a function decorated with ``@app.command()``
that does the same.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from topo_nav.errors import TopoNavError

app = typer.Typer(
    name="topo-nav",
    help="Visual topological navigation with a panoramic camera: scale-based visual homing.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

EXIT_LIBRARY_ERROR = 2

_err = Console(stderr=True)


@app.callback()
def main() -> None:
    """Visual topological navigation with a panoramic camera: scale-based visual homing."""


def _fail(err: TopoNavError) -> typer.Exit:
    _err.print(f"[bold red]error:[/] {err}", highlight=False)
    return typer.Exit(EXIT_LIBRARY_ERROR)


@app.command()
def study(
    out: Annotated[
        Path, typer.Option(help="Folder for the figures, study.json and study.md.")
    ] = Path("out/study"),
    seed: Annotated[
        int, typer.Option(min=0, help="Seed of every world and noise draw (same seed, same study).")
    ] = 0,
    envs: Annotated[
        int,
        typer.Option(min=1, help="Random worlds for the unit-vs-true-distance figure (Fig. 6)."),
    ] = 100,
    noise: Annotated[
        float,
        typer.Option(
            min=0.0,
            help="Measurement noise: bearing std \\[rad] and relative scale std, e.g. 0.01.",
        ),
    ] = 0.0,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print study.json to stdout instead of the summary.")
    ] = False,
    quick: Annotated[
        bool, typer.Option("--quick", hidden=True, help="Coarse grids and short runs (tests).")
    ] = False,
) -> None:
    """Reproduce the paper's simulation study (Figs. 4-7) in a point-landmark world."""
    from topo_nav.pointworld import Noise
    from topo_nav.study import StudyParams, run_study

    params = StudyParams(grid_cells=8, target_iters=60, max_iters=400) if quick else None
    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    try:
        with Progress(*columns, console=_err, transient=True) as bar:
            task = bar.add_task("study", total=None)

            def progress(done: int, total: int, label: str) -> None:
                bar.update(task, completed=done, total=total, description=label)

            result = run_study(
                out,
                seed=seed,
                n_envs=envs,
                noise=Noise(bearing_std=noise, scale_rel_std=noise),
                progress=progress,
                params=params,
            )
    except TopoNavError as err:
        raise _fail(err) from None
    if as_json:
        typer.echo(json.dumps(result.summary, indent=2))
        return
    _print_study_summary(result.summary, result.out_dir)


def _print_study_summary(s: dict, out_dir: Path) -> None:
    console = Console()
    laws = Table(title=f"Fig. 4: laws, gains tuned to ~{s['fig4']['target_iterations']} iterations")
    for col in ("law", "gain", "iterations", "converged", "travelled [m]", "curvature [rad/m]"):
        laws.add_column(escape(col), justify="left" if col == "law" else "right")
    for m, r in s["fig4"]["laws"].items():
        laws.add_row(
            m,
            f"{r['gain']:.4g}",
            str(r["iterations"]),
            "yes" if r["converged"] else "no",
            f"{r['travelled']:.2f}",
            f"{r['curvature']:.4f}",
        )
    console.print(laws)
    f6, paper = s["fig6"], s["paper"]
    dist = Table(title=f"Fig. 6: SSVS over {s['n_envs']} worlds (paper in parentheses)")
    for col in ("distances", "travelled [m]", "curvature [rad/m]", "iterations"):
        dist.add_column(escape(col), justify="left" if col == "distances" else "right")
    for d in ("unit", "true"):
        dist.add_row(
            d,
            f"{f6[d]['travelled']['mean']:.2f} ({paper['fig6_travelled'][d]})",
            f"{f6[d]['curvature']['mean']:.4f} ({paper['fig6_curvature'][d]})",
            f"{f6[d]['iterations']['mean']:.1f}",
        )
    console.print(dist)
    tau = s["fig7"]["outlier_ratio"].get("1")
    if tau is not None:
        console.print(
            f"Fig. 7: mean outlier ratio at 1.0 rad {tau['mean']:.1%}; "
            f"area with <= 20 % outliers {tau['area_fraction_le_20pct']:.0%}"
        )
    console.print(f"Wrote {len(s['files'])} files to {out_dir} in {s['elapsed_s']:.1f} s")


if __name__ == "__main__":
    app()
