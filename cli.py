"""The ``topo-nav`` command line: thin typer commands over the topo_nav library.

Each command parses its options, calls one library function and prints a short summary. Library
errors (:class:`topo_nav.errors.TopoNavError`) become a message on stderr and exit code 2, the
same code click gives a bad option. Add a command as a function decorated with ``@app.command()``
that does the same.
"""

from __future__ import annotations

import os

# One BLAS thread unless the user says otherwise: on small machines a threaded BLAS fights
# OpenCV's SIFT threads and makes feature matching ~15x slower (measured on 2 cores).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json
import math
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
)
from rich.table import Table

from topo_nav.errors import InputError, TopoNavError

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
    _err.print(f"[bold red]error:[/] {escape(str(err))}", highlight=False, soft_wrap=True)
    return typer.Exit(EXIT_LIBRARY_ERROR)


@contextmanager
def _progress(label: str):
    """A rich progress bar on stderr; yields the library's ``progress(done, total, label)``."""
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn())
    with Progress(*columns, console=_err, transient=True) as bar:
        task = bar.add_task(label, total=None)

        def progress(done: int, total: int, text: str) -> None:
            bar.update(task, completed=done, total=total, description=text)

        yield progress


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
    from topo_nav.paper.pointworld import Noise
    from topo_nav.paper.study import StudyParams, run_study

    params = StudyParams(grid_cells=8, target_iters=60, max_iters=400) if quick else None
    try:
        with _progress("study") as progress:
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



# --------------------------------------------------------------------------- image databases

record_app = typer.Typer(help="Record image databases in a simulated world.", no_args_is_help=True)
eval_app = typer.Typer(help="Evaluate homing laws on image databases.", no_args_is_help=True)
map_app = typer.Typer(help="Inspect, draw, export and label topological maps.",
                      no_args_is_help=True)
app.add_typer(record_app, name="record")
app.add_typer(eval_app, name="eval")
app.add_typer(map_app, name="map")

WorldOpt = Annotated[
    str, typer.Option(help="World: a bundled name (office, corridor_loop, two_rooms), a .toml "
                      "world file, or random:SEED.")
]


@record_app.command("grid")
def record_grid_command(
    world: WorldOpt,
    out: Annotated[Path, typer.Option(help="Database folder to create (new or empty).")],
    nx: Annotated[int, typer.Option(min=1, help="Grid cells along x.")] = 10,
    ny: Annotated[int, typer.Option(min=1, help="Grid cells along y.")] = 17,
    spacing: Annotated[float, typer.Option(min=1e-3, help="Grid spacing \\[m].")] = 0.3,
    random_headings: Annotated[
        bool, typer.Option("--random-headings", help="A random heading for every image.")
    ] = False,
    people: Annotated[
        int, typer.Option(min=0, help="Walking people; records a current/ set with them moved.")
    ] = 0,
    lighting: Annotated[
        str | None,
        typer.Option(help="Changed light of a current/ set: dim, bright, side, warm, or "
                     "field=value,... (ambient, diffuse, specular, direction=x:y:z, "
                     "color=r:g:b)."),
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the headings and the people.")] = 0,
) -> None:
    """Record a grid image database (Vardy's layout: <i>_<j>.png, poses.csv, meta.json)."""
    from sim.record import record_grid

    try:
        with _progress("record") as progress:
            db = record_grid(world, out, nx=nx, ny=ny, spacing=spacing,
                             random_headings=random_headings, people=people, lighting=lighting,
                             seed=seed, progress=progress)
    except TopoNavError as err:
        raise _fail(err) from None
    current = " and a current/ set" if db.current is not None else ""
    typer.echo(f"Recorded {len(db)} images{current} to {out} "
               f"({len(db.metadata.get('skipped', []))} cells not free, skipped)")


def _methods(text: str) -> list[str]:
    return [m.strip() for m in text.split(",") if m.strip()]


@eval_app.command("homing")
def eval_homing_command(
    databases: Annotated[list[Path], typer.Argument(help="Database folders.")],
    methods: Annotated[
        str, typer.Option(help="Comma-separated laws: ssvs,ssvs_norm,hsvs,sovs,bovs,sbvs,alv.")
    ] = "ssvs,ssvs_norm,hsvs,sovs,bovs,sbvs,alv",
    outliers: Annotated[
        str, typer.Option(help="Rotation-vote outlier rejection: on, off or both.")
    ] = "on",
    out: Annotated[
        Path, typer.Option(help="Folder for table1.md/.json, aae.json and the figures.")
    ] = Path("out/eval"),
    as_json: Annotated[
        bool, typer.Option("--json", help="Print table1.json to stdout instead of the table.")
    ] = False,
) -> None:
    """Homing vectors between every pair of cells: the paper's Table I and Fig. 9."""
    from topo_nav.paper.evalplots import table_markdown, write_report
    from topo_nav.paper.evaluate import evaluate_homing

    try:
        with _progress("eval") as progress:
            result = evaluate_homing(databases, _methods(methods), outliers, progress=progress)
        files = write_report(result, out)
    except TopoNavError as err:
        raise _fail(err) from None
    if as_json:
        typer.echo(json.dumps(result.table(), indent=2))
        return
    typer.echo(table_markdown(result))
    rates = result.timing.rates()
    typer.echo(f"{result.timing.n_vectors} homing vectors, "
               f"{rates['vectors_per_s_with_extraction']:.0f}/s incl. feature extraction; "
               f"wrote {len(files)} files to {out}")


@eval_app.command("dynamic")
def eval_dynamic_command(
    database: Annotated[Path, typer.Argument(help="A database recorded with --people N.")],
    methods: Annotated[str, typer.Option(help="Comma-separated laws.")] = "bovs,hsvs,ssvs",
    out: Annotated[Path, typer.Option(help="Folder for the figures and tables.")] = Path(
        "out/dynamic"
    ),
    as_json: Annotated[bool, typer.Option("--json", help="Print dynamic.json to stdout.")] = False,
) -> None:
    """The dynamic-scene study: angular-error histograms (Fig. 10), outliers on/off (Fig. 13)."""
    from topo_nav.paper.database import load_database
    from topo_nav.paper.evalplots import write_dynamic_report
    from topo_nav.paper.evaluate import dynamic_study

    try:
        with _progress("dynamic") as progress:
            dyn = dynamic_study(load_database(database), _methods(methods), progress=progress)
        files = write_dynamic_report(dyn, out)
    except TopoNavError as err:
        raise _fail(err) from None
    md = next((f for f in files if f.suffix == ".md"), None)
    js = next((f for f in files if f.suffix == ".json"), None)
    if as_json and js is not None:
        typer.echo(js.read_text())
        return
    if md is not None:
        typer.echo(md.read_text())
    typer.echo(f"wrote {len(files)} files to {out}")


# --------------------------------------------------------------------------- maps

MapOpt = Annotated[Path, typer.Option("--map", help="The map file (SQLite).")]


def _open_map(path: Path, readonly: bool = True):
    from topo_nav.nav.map import TopoMap

    return TopoMap.open(path, readonly=readonly)


@map_app.command("info")
def map_info(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Summary of a map: nodes, edges, routes, labels, bytes per node, world."""
    try:
        with _open_map(path) as m:
            info = m.info()
    except TopoNavError as err:
        raise _fail(err) from None
    if as_json:
        typer.echo(json.dumps(info, indent=2, default=str))
        return
    t = Table(title=str(path), show_header=False)
    for key in ("schema_version", "nodes", "edges", "edges_by_kind", "blocked_edges", "routes",
                "labels", "features_per_node", "bytes_per_node", "file_bytes"):
        value = info[key]
        t.add_row(key, f"{value:.0f}" if isinstance(value, float) else escape(str(value)))
    t.add_row("world", escape(str(info["meta"].get("world", "-"))))
    Console().print(t)


@map_app.command("show")
def map_show(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    out: Annotated[Path | None, typer.Option(help="PNG to write (default: MAP.png).")] = None,
) -> None:
    """Draw the graph at the recorded poses, with labels, to a PNG."""
    from topo_nav.nav.mapplot import save_map_figure

    target = out or path.with_suffix(".png")
    try:
        with _open_map(path) as m:
            save_map_figure(m, target)
    except TopoNavError as err:
        raise _fail(err) from None
    typer.echo(f"wrote {target}")


@map_app.command("export")
def map_export(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    out: Annotated[Path, typer.Option(help="Output file: .graphml or .json (node-link).")],
) -> None:
    """Export the graph to GraphML or node-link JSON for other tools."""
    if out.suffix not in (".graphml", ".json"):
        raise _fail(InputError(f"expected --out ending in .graphml or .json, got {out.name!r}"))
    try:
        with _open_map(path) as m:
            (m.to_graphml if out.suffix == ".graphml" else m.to_node_link_json)(out)
    except TopoNavError as err:
        raise _fail(err) from None
    typer.echo(f"wrote {out}")


@map_app.command("label")
def map_label(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    node: Annotated[int, typer.Argument(help="Node id.")],
    label: Annotated[str, typer.Argument(help="New label; '-' removes the label.")],
) -> None:
    """Name a node (a goto TARGET can then be the label)."""
    try:
        with _open_map(path, readonly=False) as m:
            m.set_label(node, None if label == "-" else label)
    except TopoNavError as err:
        raise _fail(err) from None
    typer.echo(f"node {node}: label {label!r}" if label != "-" else f"node {node}: no label")


# --------------------------------------------------------------------------- teach and repeat


@app.command()
def teach(
    map_path: MapOpt,
    world: Annotated[
        str | None, typer.Option(help="World to drive in (bundled name, .toml, random:SEED).")
    ] = None,
    route: Annotated[
        str | None,
        typer.Option(help="Waypoints 'x,y;x,y;...' \\[m], or random:N for N random waypoints."),
    ] = None,
    from_images: Annotated[
        Path | None,
        typer.Option(help="Build the map from a recorded panorama sequence (PNG files in name "
                     "order, optional poses.csv) instead of driving."),
    ] = None,
    append: Annotated[
        bool, typer.Option("--append", help="Add the route to an existing map.")
    ] = False,
    label_start: Annotated[str | None, typer.Option(help="Label of the first node.")] = None,
    label_end: Annotated[str | None, typer.Option(help="Label of the last node.")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of random routes and odometry noise.")]
    = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Teach: drive a route (scripted driver) or replay images, building the map."""
    try:
        if from_images is not None:
            from topo_nav.nav.imagelog import teach_from_images

            with _progress("teach") as progress:
                res = teach_from_images(from_images, map_path, append=append,
                                        label_start=label_start, label_end=label_end,
                                        progress=progress)
            summary = {"map": str(map_path), "nodes": list(res.nodes),
                       "closures": [list(c) for c in res.closures], "images": res.images}
        else:
            if world is None or route is None:
                raise InputError("expected --world and --route (or --from-images DIR), got "
                                 f"world={world!r}, route={route!r}")
            from sim.runs import teach_route

            with _progress("teach") as progress:
                res = teach_route(world, route, map_path, append=append,
                                  label_start=label_start, label_end=label_end, seed=seed,
                                  progress=progress)
            summary = {"map": str(map_path), "route": res.route_id, "nodes": list(res.nodes),
                       "closures": [list(c) for c in res.closures],
                       "length_m": round(res.length, 3), "sim_time_s": round(res.sim_time, 2),
                       "wall_time_s": round(res.wall_time, 2)}
    except TopoNavError as err:
        raise _fail(err) from None
    if as_json:
        typer.echo(json.dumps(summary, indent=2))
        return
    typer.echo(f"{map_path}: {len(summary['nodes'])} nodes written"
               + (f", {len(summary['closures'])} loop closures" if summary["closures"] else "")
               + (f", route {summary['length_m']} m" if "length_m" in summary else ""))


def _parse_pose(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        x, y, *th = (float(p) for p in parts)
    except ValueError:
        raise InputError(f"expected --start x,y[,theta] [m, m, rad], got {text!r}") from None
    return x, y, th[0] if th else 0.0


@app.command()
def goto(
    target: Annotated[str, typer.Argument(help="Target node: an id or a label.")],
    map_path: MapOpt,
    world: Annotated[
        str | None, typer.Option(help="World (default: the one the map was taught in).")
    ] = None,
    start: Annotated[
        str | None, typer.Option(help="Start pose x,y[,theta] \\[m, m, rad] (default: the map's "
                                 "first node).")
    ] = None,
    people: Annotated[int, typer.Option(min=0, help="Moving people added to the world.")] = 0,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the people and odometry noise.")] = 0,
    trajectory: Annotated[
        Path | None, typer.Option(help="CSV with one row per control cycle (ground truth).")
    ] = None,
    camera_thread: Annotated[
        bool, typer.Option(help="Render the next frame while the last is processed (faster; "
                           "frames one control period old, as from a real camera).")
    ] = False,
    steer: Annotated[
        str, typer.Option(help="What steers between nodes: bearings (bearing parallax, the "
                          "default) or a homing law: ssvs, ssvs_norm, hsvs, sovs, bovs, sbvs, "
                          "alv (docs/teach.md compares them).")
    ] = "bearings",
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Repeat: go to a node by visual homing (simulated robot), judged on ground truth.

    Exit code 0 reached, 1 not reached, 2 bad input.
    """
    from sim.runs import GotoOptions
    from sim.runs import goto as run_goto
    from topo_nav.nav.keyframe import CompareParams
    from topo_nav.nav.navigate import NavParams

    try:
        nav = NavParams(compare=CompareParams(steer_method=steer))
        opts = GotoOptions(start=_parse_pose(start) if start else None, people=people,
                           seed=seed, trajectory=trajectory, pipelined=camera_thread, nav=nav)
        target_id: int | str = int(target) if target.isdigit() else target
        with _progress("goto") as progress:
            res = run_goto(map_path, target_id, world, opts, progress=progress)
    except TopoNavError as err:
        raise _fail(err) from None
    d = res.to_json()
    if as_json:
        typer.echo(json.dumps(d, indent=2, default=str))
    else:
        verdict = "[green]reached[/]" if res.success else "[red]not reached[/]"
        Console().print(
            f"{verdict} node {res.target}{f' ({res.target_label})' if res.target_label else ''}:"
            f" {res.position_error:.3f} m, {math.degrees(res.heading_error):.1f} deg from its "
            f"recorded pose; path {res.path_length:.2f} m (SPL {res.spl:.2f}), "
            f"{len(res.nodes_visited)} nodes, {res.replans} re-plans, "
            f"{res.sim_time:.1f} s simulated in {res.wall_time:.1f} s "
            f"({res.cycle_rate:.1f} frames/s)"
            + ("" if res.success else f"; navigator: {escape(res.reason)}")
        )
    raise typer.Exit(0 if res.success else 1)


@app.command()
def demo(
    world: Annotated[str, typer.Option(help="Bundled world of the demo.")] = "office",
    out: Annotated[Path, typer.Option(help="Folder for the picture, trajectories and JSON.")] = (
        Path("out/demo")
    ),
    seed: Annotated[int, typer.Option(min=0, help="Seed of the run.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print demo.json to stdout.")] = False,
) -> None:
    """Teach a route into maps/, go to its far end and back, and draw the result."""
    from sim.demo import run_demo

    try:
        with _progress("demo") as progress:
            res = run_demo(world, out_dir=out, seed=seed, progress=progress)
    except TopoNavError as err:
        raise _fail(err) from None
    if as_json:
        typer.echo(json.dumps(res.summary, indent=2, default=str))
    else:
        t = res.summary["taught"]
        Console().print(f"taught {t['nodes']} nodes along {t['length_m']} m into {res.map_path}")
        for name, r in (("there", res.there), ("back", res.back)):
            verdict = "[green]reached[/]" if r.success else "[red]not reached[/]"
            Console().print(
                f"{name}: {verdict} {r.target_label}: {r.position_error:.3f} m, "
                f"{math.degrees(r.heading_error):.1f} deg, SPL {r.spl:.2f}, "
                f"{r.sim_time:.0f} s simulated, {r.cycle_rate:.1f} frames/s"
            )
        Console().print(f"picture: {res.picture}")
    raise typer.Exit(0 if res.there.success and res.back.success else 1)


if __name__ == "__main__":
    app()
