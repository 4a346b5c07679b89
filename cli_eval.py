"""``topo-nav eval homing``: Table I, the catchment and the oracle over grid image databases.

Registered on ``cli.py``'s ``eval`` sub-app (``eval_app.command("homing")(eval_homing)``), so
its errors go through the one handler there; this module does not import ``cli``. The command
parses its options, runs :func:`topo_nav.paper.evaluate.evaluate_homing` and has
:func:`topo_nav.paper.evalplots.write_report` write the tables and figures.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from topo_nav.homing.laws import METHODS
from topo_nav.paper.evaluate.oracle import EVAL_METHODS, SCALE_LAWS

Outliers = StrEnum("Outliers", [(m, m) for m in ("on", "off", "both")])


def _methods(values: list[str]) -> list[str]:
    names = [m.strip() for v in values for m in v.split(",") if m.strip()]
    bad = [m for m in names if m not in EVAL_METHODS]
    if bad or not names:
        raise typer.BadParameter(f"expected methods from {', '.join(EVAL_METHODS)}, got "
                                 f"{', '.join(map(repr, bad)) or 'none'}")  # fmt: skip
    return names


@contextmanager
def _progress(label: str) -> Iterator:
    err = Console(stderr=True)
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())  # fmt: skip
    with Progress(*columns, console=err, transient=True, disable=not err.is_terminal) as bar:
        task = bar.add_task(label, total=None)

        def progress(done: int, total: int, text: str) -> None:
            bar.update(task, completed=done, total=total or None, description=f"{label}: {text}")

        yield progress


def eval_homing(
    databases: Annotated[list[Path], typer.Argument(help="Database folders.")],
    methods: Annotated[list[str], typer.Option(
        "--methods", callback=_methods, metavar="METHOD[,METHOD...]",
        help=f"Homing laws ({', '.join(METHODS)}), parallax (the navigator's bearing-parallax "
        "direction), LAW+oracle for a scale law (true distance ratios for the scale ratios), "
        "METHOD+verified (only truly correct matches), LAW+oracle+verified (the last three need "
        "databases recorded with --depth); repeat the option or separate by commas.",
    )] = list(METHODS),  # noqa: B006
    oracle: Annotated[bool, typer.Option(
        "--oracle", help=f"Add LAW+oracle after each scale law ({', '.join(SCALE_LAWS)}) of "
        "--methods (databases recorded with --depth).")] = False,
    verified: Annotated[bool, typer.Option(
        "--verified", help="Add METHOD+verified after each method of --methods (and "
        "LAW+oracle+verified with --oracle; databases recorded with --depth).")] = False,
    outliers: Annotated[Outliers, typer.Option(
        help="Rotation-vote outlier rejection (both: a table for each).")] = Outliers.on,
    snapshots: Annotated[int | None, typer.Option(
        min=1, help="Home snapshots spread evenly over the cells (default: every cell).")] = None,
    out: Annotated[Path, typer.Option(
        help="Folder for table1.md/.json, by_distance.md, aae.json and the figures.")
    ] = Path("out/eval"),
    as_json: Annotated[bool, typer.Option(
        "--json", help="Print table1.json to stdout instead of the table.")] = False,
) -> None:
    """Homing vectors between every pair of cells: the paper's Table I, Fig. 9, the catchment."""
    from topo_nav.paper.evalplots import distance_markdown, table_markdown, write_report
    from topo_nav.paper.evaluate import evaluate_homing, with_variants

    chosen = with_variants(methods, oracle=oracle, verified=verified)
    extra = {} if snapshots is None else {"snapshots": snapshots}
    with _progress("eval") as progress:
        result = evaluate_homing(databases, chosen, outliers.value, progress=progress, **extra)
    files = write_report(result, out)
    if as_json:
        typer.echo(json.dumps(result.table(), indent=2))
        return
    typer.echo(table_markdown(result))
    typer.echo(distance_markdown(result))
    rates = result.timing.rates()
    typer.echo(f"{result.timing.n_vectors} homing vectors, "
               f"{rates['vectors_per_s_with_extraction']:.0f}/s incl. feature extraction; "
               f"wrote {len(files)} files to {out}")  # fmt: skip
