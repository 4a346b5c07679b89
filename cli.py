"""The ``topo-nav`` command line: thin typer commands over the topo_nav library.

Each command parses its options, calls one library function and prints a short summary (or, with
``--json``, the result as JSON) on stdout; messages go to stderr. One error handler,
:class:`TopoNavGroup`, turns every exception a command lets out into one message and an exit code
(:data:`EPILOG`, the end of ``topo-nav --help``): 0 done, 1 ran but did not reach the goal
(including a lost robot), 2 bad input (usage errors, every other TopoNavError -- world, map,
database, route, missing dependency -- and a path that cannot be read or written), 3 an internal
error: a bug, its traceback written to a file under ``$XDG_CACHE_HOME/topo-nav`` (default
``~/.cache/topo-nav``) that the one-line message names.

Add a command as a function decorated with ``@app.command()`` (or on a sub-app) that parses its
options and calls one library function; raise nothing but what the library raises.
"""

from __future__ import annotations

import os

# One BLAS thread unless the user says otherwise: on small machines a threaded BLAS fights
# OpenCV's SIFT threads and makes feature matching ~15x slower (measured on 2 cores).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import json
import math
import sys
import tempfile
import time
import traceback
from contextlib import contextmanager
from enum import IntEnum, StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text
from typer.core import TyperGroup

import cli_bag  # teach's body, --from-bag and --rerun options, record route, bag info/ring
from cli_conditions import CameraOpt, KidnapOpt, LightingOpt, ObstacleOpt, goto_conditions
from cli_eval import eval_homing
from cli_sweep import SWEEP_EPILOG, sweep
from sim.people import MAX_PEOPLE
from sim.spec import LIGHTING_PRESETS, Light, parse_lighting
from topo_nav.checks import Range, check_value
from topo_nav.errors import InputError, RobotLost, TopoNavError
from topo_nav.homing.laws import METHODS
from topo_nav.nav.keyframe import BEARINGS
from topo_nav.paper.evaluate import OUTLIER_SETTINGS


class ExitCode(IntEnum):
    """The exit codes of every command (the module docstring says when)."""

    DONE = 0
    NOT_REACHED = 1
    BAD_INPUT = 2
    INTERNAL_ERROR = 3

EPILOG = (
    "Exit codes: 0 done (goto, demo: the goal reached); 1 ran but did not reach the goal; "
    "2 bad input (a usage error, a bad option, world, map, database or route; the message says "
    "which); 3 an internal error, a bug in topo-nav (one line names the file with the "
    "traceback)."
)

#: Errors that are a result of a run, not bad input: exit 1.
RESULT_ERRORS: tuple[type[TopoNavError], ...] = (RobotLost,)

_err = Console(stderr=True)


def crash_dir() -> Path:
    """Folder of the traceback files of internal errors (``$XDG_CACHE_HOME/topo-nav``)."""
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "topo-nav"


def _write_traceback() -> Path:
    """Write the current exception's traceback to a new timestamped file; return its path."""
    text = (f"topo-nav internal error at {time.strftime('%Y-%m-%d %H:%M:%S')}\n"
            f"command: topo-nav {' '.join(sys.argv[1:])}\n\n{traceback.format_exc()}")
    name = f"crash-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
    for folder in (crash_dir(), Path(tempfile.gettempdir()) / "topo-nav"):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / name
            path.write_text(text, encoding="utf-8")
            return path
        except OSError:
            continue
    raise OSError("could not write a traceback file")  # pragma: no cover - no writable folder


def _message(prefix: str, err: BaseException) -> None:
    text = " ".join(str(err).split()) or type(err).__name__
    _err.print(f"[bold red]{prefix}:[/] {escape(text)}", highlight=False, soft_wrap=True)


class TopoNavGroup(TyperGroup):
    """The root command group: the one error handler of every command (see the module doc)."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except (typer.Exit, typer.Abort, typer.TyperException):
            raise  # exits, aborts and usage errors (exit 2): typer reports them
        except RESULT_ERRORS as err:
            _message("not reached", err)
            raise typer.Exit(ExitCode.NOT_REACHED) from None
        except (TopoNavError, OSError) as err:  # OSError: a path that cannot be read or written
            _message("error", err)
            raise typer.Exit(ExitCode.BAD_INPUT) from None
        except Exception as err:
            where = _write_traceback()
            summary = " ".join(f"{type(err).__name__}: {err}".split())[:200]
            typer.echo(f"topo-nav: internal error ({summary}); this is a bug in topo-nav, "
                       f"the full traceback is in {where}", err=True)
            raise typer.Exit(ExitCode.INTERNAL_ERROR) from None


app = typer.Typer(
    name="topo-nav",
    cls=TopoNavGroup,
    help="Visual topological navigation with a panoramic camera: scale-based visual homing.",
    epilog=EPILOG,
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def main() -> None:
    """Visual topological navigation with a panoramic camera: scale-based visual homing."""


# --------------------------------------------------------------------------- shared options

Steer = StrEnum("Steer", [(m, m) for m in (BEARINGS, *METHODS)])
Outliers = StrEnum("Outliers", [(m, m) for m in (*OUTLIER_SETTINGS, "both")])


def _finite(value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):
        raise typer.BadParameter(f"expected a finite number, got {value}")
    return value


def _laws(values: list[str]) -> list[str]:
    laws = [m.strip() for v in values for m in v.split(",") if m.strip()]
    bad = [m for m in laws if m not in METHODS]
    if bad or not laws:
        raise typer.BadParameter(f"expected laws from {', '.join(METHODS)}, got "
                                 f"{', '.join(map(repr, bad)) or 'none'}")
    return laws


def _lighting(value: str | None) -> str | None:
    if value is not None:
        try:
            parse_lighting(value, Light())
        except InputError as err:
            raise typer.BadParameter(str(err)) from None
    return value


LawsOpt = Annotated[list[str], typer.Option(
    "--methods", callback=_laws, metavar="LAW[,LAW...]",
    help=f"Homing laws ({', '.join(METHODS)}); repeat the option or separate them by commas.",
)]  # fmt: skip


JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as JSON to stdout.")]
PeopleOpt = Annotated[int, typer.Option(min=0, max=MAX_PEOPLE, help="Moving people added to "
                                        "the world.")]  # fmt: skip
WorldOpt = Annotated[
    str, typer.Option(help="World: a bundled name (office, corridor_loop, field, ...), a .toml "
                      "world file, or random:SEED, field:SEED, warehouse:SEED, plain:SEED.")
]
MapOpt = Annotated[Path, typer.Option("--map", help="The map file (SQLite).")]


def _emit(as_json: bool, result: Any, text: str | None = None) -> None:
    """Print ``result`` as JSON with ``--json``, else ``text`` (rich markup) when given."""
    if as_json:
        typer.echo(json.dumps(result, indent=2, default=str))
    elif text is not None:
        Console().print(text, highlight=False)


class _Count(ProgressColumn):
    """``done/total``, or ``<unit> done of total`` (``node 3 of 7``)."""

    def __init__(self, unit: str = "") -> None:
        super().__init__()
        self.unit = unit

    def render(self, task: Any) -> Text:
        total = "?" if task.total is None else f"{task.total:.0f}"
        done = f"{task.completed:.0f}"
        return Text(f"{self.unit} {done} of {total}" if self.unit else f"{done}/{total}")


@contextmanager
def _progress(label: str, unit: str = ""):
    """A rich progress bar on stderr (a terminal only) for ``progress(done, total, text)``: it shows
    ``label: text``, the bar and ``done/total`` (``unit done of total``, e.g. ``node 3 of 7``)."""
    columns = (TextColumn("{task.description}"), BarColumn(), _Count(unit), TimeElapsedColumn())
    with Progress(*columns, console=_err, transient=True, disable=not _err.is_terminal) as bar:
        task = bar.add_task(label, total=None)

        def progress(done: int, total: int, text: str) -> None:
            bar.update(task, completed=done, total=total or None, description=f"{label}: {text}")

        yield progress


# --------------------------------------------------------------------------- the study


@app.command()
def study(
    out: Annotated[Path, typer.Option(help="Folder for the figures, study.json and study.md.")
                   ] = Path("out/study"),
    seed: Annotated[int, typer.Option(
        min=0, help="Seed of every world and noise draw (same seed, same study).")] = 0,
    envs: Annotated[int, typer.Option(
        min=1, max=100_000, help="Random worlds for the unit-vs-true-distance figure (Fig. 6).")
                    ] = 100,
    noise: Annotated[float, typer.Option(
        min=0.0, max=1.0, callback=_finite,
        help="Measurement noise: bearing std \\[rad] and relative scale std, e.g. 0.01.")] = 0.0,
    as_json: Annotated[
        bool, typer.Option("--json", help="Print study.json to stdout instead of the summary.")
    ] = False,
) -> None:
    """Reproduce the paper's simulation study (Figs. 4-7) in a point-landmark world."""
    from topo_nav.paper.pointworld import Noise
    from topo_nav.paper.study import run_study

    with _progress("study") as progress:
        result = run_study(out, seed=seed, n_envs=envs, progress=progress,
                           noise=Noise(bearing_std=noise, scale_rel_std=noise))
    if as_json:
        return _emit(True, result.summary)
    _print_study_summary(result.summary, result.out_dir)


def _print_study_summary(s: dict, out_dir: Path) -> None:
    console = Console()
    laws = Table(title=f"Fig. 4: laws, gains tuned to ~{s['fig4']['target_iterations']} iterations")
    for col in ("law", "gain", "iterations", "converged", "travelled [m]", "curvature [rad/m]"):
        laws.add_column(escape(col), justify="left" if col == "law" else "right")
    for m, r in s["fig4"]["laws"].items():
        laws.add_row(m, f"{r['gain']:.4g}", str(r["iterations"]), "yes" if r["converged"] else "no",
                     f"{r['travelled']:.2f}", f"{r['curvature']:.4f}")
    console.print(laws)
    f6, paper = s["fig6"], s["paper"]
    dist = Table(title=f"Fig. 6: SSVS over {s['n_envs']} worlds (paper in parentheses)")
    for col in ("distances", "travelled [m]", "curvature [rad/m]", "iterations"):
        dist.add_column(escape(col), justify="left" if col == "distances" else "right")
    for d in ("unit", "true"):
        dist.add_row(d, f"{f6[d]['travelled']['mean']:.2f} ({paper['fig6_travelled'][d]})",
                     f"{f6[d]['curvature']['mean']:.4f} ({paper['fig6_curvature'][d]})",
                     f"{f6[d]['iterations']['mean']:.1f}")
    console.print(dist)
    tau = s["fig7"]["outlier_ratio"].get("1")
    if tau is not None:
        console.print(f"Fig. 7: mean outlier ratio at 1.0 rad {tau['mean']:.1%}; "
                      f"area with <= 20 % outliers {tau['area_fraction_le_20pct']:.0%}")
    console.print(f"Wrote {len(s['files'])} files to {out_dir} in {s['elapsed_s']:.1f} s")


# --------------------------------------------------------------------------- image databases

record_app = typer.Typer(help="Record image databases in a simulated world.", no_args_is_help=True)
eval_app = typer.Typer(help="Evaluate homing laws on image databases.", no_args_is_help=True)
map_app = typer.Typer(help="Inspect, draw, export and label topological maps.",
                      no_args_is_help=True)
app.add_typer(record_app, name="record")
app.add_typer(eval_app, name="eval")
app.add_typer(map_app, name="map")
app.add_typer(cli_bag.bag_app, name="bag")  # cli_bag.py: bag info, bag ring
record_app.command("route")(cli_bag.record_route)  # cli_bag.py: record a drive as a ROS 2 bag


@record_app.command("grid")
def record_grid_command(
    world: WorldOpt,
    out: Annotated[Path, typer.Option(help="Database folder to create (new or empty).")],
    nx: Annotated[int, typer.Option(min=1, max=1000, help="Grid cells along x.")] = 10,
    ny: Annotated[int, typer.Option(min=1, max=1000, help="Grid cells along y.")] = 17,
    spacing: Annotated[
        float, typer.Option(min=1e-3, max=200.0, callback=_finite, help="Grid spacing \\[m].")
    ] = 0.3,
    random_headings: Annotated[bool, typer.Option(
        "--random-headings", help="A random heading for every image.")] = False,
    people: Annotated[int, typer.Option(min=0, max=MAX_PEOPLE, help="Walking people; records "
                                        "a current/ set with them moved.")] = 0,
    lighting: Annotated[
        str | None,
        typer.Option(callback=_lighting, metavar="PRESET|FIELD=VALUE[,...]",
                     help=f"Changed light of a current/ set: a preset "
                     f"({', '.join(LIGHTING_PRESETS)}) or field=value (ambient, diffuse, specular "
                     ">= 0, direction=x:y:z, color=r:g:b in \\[0, 1]), comma-separated."),
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the headings and the people.")] = 0,
    depth: Annotated[bool, typer.Option("--depth", help="Also write distance panoramas to "
                                        "depth/ (the oracle of eval homing).")] = False,
    as_json: JsonOpt = False,
) -> None:
    """Record a grid image database (Vardy's layout: <i>_<j>.png, poses.csv, meta.json)."""
    from sim.record import record_grid

    with _progress("record") as progress:
        db = record_grid(world, out, nx=nx, ny=ny, spacing=spacing,
                         random_headings=random_headings, people=people, lighting=lighting,
                         seed=seed, progress=progress, depth=depth)
    meta = db.metadata
    summary = {"out": str(out), "images": len(db), "current": db.current is not None,
               "world": meta.get("world"), "grid": meta.get("grid"),
               "skipped": meta.get("skipped", [])}
    current = " and a current/ set" if db.current is not None else ""
    _emit(as_json, summary, f"Recorded {len(db)} images{current} to {escape(str(out))} "
          f"({len(summary['skipped'])} cells not free, skipped)")


eval_app.command("homing")(eval_homing)  # cli_eval.py: Table I, catchment, oracle


@eval_app.command("dynamic")
def eval_dynamic_command(
    database: Annotated[Path, typer.Argument(help="A database recorded with --people N.")],
    methods: LawsOpt = ["bovs", "hsvs", "ssvs"],  # noqa: B006
    out: Annotated[Path, typer.Option(help="Folder for the figures and tables.")
                   ] = Path("out/dynamic"),
    as_json: Annotated[bool, typer.Option("--json", help="Print dynamic.json to stdout.")] = False,
) -> None:
    """The dynamic-scene study: angular-error histograms (Fig. 10), outliers on/off (Fig. 13)."""
    from topo_nav.paper.database import load_database
    from topo_nav.paper.evalplots import write_dynamic_report
    from topo_nav.paper.evaluate import dynamic_study

    with _progress("dynamic") as progress:
        dyn = dynamic_study(load_database(database), methods, progress=progress)
    files = write_dynamic_report(dyn, out)
    md = next((f for f in files if f.suffix == ".md"), None)
    js = next((f for f in files if f.suffix == ".json"), None)
    if as_json and js is not None:
        typer.echo(js.read_text())
        return
    if md is not None:
        typer.echo(md.read_text())
    typer.echo(f"wrote {len(files)} files to {out}")


# --------------------------------------------------------------------------- maps


def _open_map(path: Path, readonly: bool = True):
    from topo_nav.nav.map import TopoMap

    return TopoMap.open(path, readonly=readonly)


@map_app.command("info")
def map_info(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Summary of a map: nodes, edges, routes, labels, bytes per node, world."""
    with _open_map(path) as m:
        info = m.info()
    if as_json:
        return _emit(True, info)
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
    as_json: JsonOpt = False,
) -> None:
    """Draw the graph at the recorded poses, with labels, to a PNG."""
    from topo_nav.nav.mapplot import save_map_figure

    target = out or path.with_suffix(".png")
    with _open_map(path) as m:
        save_map_figure(m, target)
    _emit(as_json, {"map": str(path), "wrote": str(target)}, f"wrote {escape(str(target))}")


@map_app.command("export")
def map_export(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    out: Annotated[Path, typer.Option(help="Output file: .graphml or .json (node-link).")],
    as_json: JsonOpt = False,
) -> None:
    """Export the graph to GraphML or node-link JSON for other tools."""
    if out.suffix not in (".graphml", ".json"):
        raise typer.BadParameter(f"expected a file ending in .graphml or .json, got {out.name!r}",
                                 param_hint="'--out'")
    with _open_map(path) as m:
        (m.to_graphml if out.suffix == ".graphml" else m.to_node_link_json)(out)
    _emit(as_json, {"map": str(path), "wrote": str(out)}, f"wrote {escape(str(out))}")


@map_app.command("label")
def map_label(
    path: Annotated[Path, typer.Argument(help="The map file.")],
    node: Annotated[int, typer.Argument(help="Node id.")],
    label: Annotated[str, typer.Argument(help="New label; '-' removes the label.")],
    as_json: JsonOpt = False,
) -> None:
    """Name a node (a goto TARGET can then be the label)."""
    new = None if label == "-" else label
    with _open_map(path, readonly=False) as m:
        m.set_label(node, new)
    _emit(as_json, {"map": str(path), "node": node, "label": new},
          escape(f"node {node}: label {label!r}" if new is not None else f"node {node}: no label"))


# --------------------------------------------------------------------------- teach and repeat


@app.command()
def teach(
    map_path: MapOpt,
    world: Annotated[str | None, typer.Option(
        help="World to drive in (bundled name, .toml, random:SEED, field:SEED...); with "
             "--from-bag the world to record in the map.")] = None,
    route: Annotated[str | None, typer.Option(
        help="Waypoints 'x,y;x,y;...' \\[m], or random:N for N random waypoints (2 to 1000).")
                     ] = None,
    from_images: Annotated[Path | None, typer.Option(
        help="Build the map from a recorded panorama sequence (PNG files in name order, "
             "optional poses.csv) instead of driving.")] = None,
    from_bag: cli_bag.FromBagOpt = None,
    image_topic: cli_bag.ImageTopicOpt = None,
    odom_topic: cli_bag.OdomTopicOpt = None,
    truth_topic: cli_bag.TruthTopicOpt = None,
    ring: cli_bag.RingOpt = None,
    panorama_size: cli_bag.PanoramaSizeOpt = "1014,172",
    append: Annotated[bool, typer.Option("--append", help="Add the route to an existing map.")
                      ] = False,
    label_start: Annotated[str | None, typer.Option(help="Label of the first node.")] = None,
    label_end: Annotated[str | None, typer.Option(help="Label of the last node.")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of random routes and odometry noise.")
                    ] = 0,
    rerun: cli_bag.RerunOpt = None,
    rerun_spawn: cli_bag.RerunSpawnOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Teach: drive a route (scripted driver), replay images or a ROS bag, building the map."""
    cli_bag.teach_command(map_path, world, route, from_images, from_bag, image_topic, odom_topic,
                          truth_topic, ring, panorama_size, append, label_start, label_end, seed,
                          rerun, rerun_spawn, as_json)


def _parse_pose(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        if len(parts) not in (2, 3):
            raise ValueError
        x, y, *th = (float(p) for p in parts)
    except ValueError:
        raise typer.BadParameter(f"expected x,y[,theta] [m, m, rad], got {text!r}",
                                 param_hint="'--start'") from None
    for v in (x, y, *th):
        check_value("--start x,y[,theta]", v, Range())
    return x, y, th[0] if th else 0.0


def _verdict(success: bool) -> str:
    return "[green]reached[/]" if success else "[red]not reached[/]"


@app.command(epilog=EPILOG)
def goto(
    target: Annotated[str, typer.Argument(help="Target node: an id or a label.")],
    map_path: MapOpt,
    world: Annotated[str | None, typer.Option(
        help="World (default: the one the map was taught in).")] = None,
    start: Annotated[str | None, typer.Option(
        help="Start pose x,y[,theta] \\[m, m, rad] (default: the map's first node).")] = None,
    people: PeopleOpt = 0,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the people and odometry noise.")] = 0,
    trajectory: Annotated[Path | None, typer.Option(
        help="CSV with one row per control cycle (ground truth).")] = None,
    camera_thread: Annotated[bool, typer.Option(
        help="Render the next frame while the last is processed (faster; frames one control "
             "period old, as from a real camera).")] = False,
    odometry: Annotated[bool, typer.Option(
        help="Give the navigator wheel odometry (weighed against the map's at arrivals and "
             "node passes; drives back to the last good view before 'not localized').")] = True,
    steer: Annotated[Steer, typer.Option(
        help="What steers between nodes: bearings (bearing parallax) or a homing law "
             "(docs/teach.md compares them).")] = Steer.bearings,
    lighting: LightingOpt = None, kidnap: KidnapOpt = None,
    obstacle: ObstacleOpt = None, camera: CameraOpt = None,
    rerun: cli_bag.RerunOpt = None,
    rerun_spawn: cli_bag.RerunSpawnOpt = False,
    as_json: JsonOpt = False,
) -> None:
    """Repeat: go to a node by visual homing (simulated robot), judged on ground truth."""
    from dataclasses import replace

    from sim.recorded import goto as run_goto  # sim.runs.goto, with --rerun
    from sim.runs import GotoOptions
    from topo_nav.nav.navigate import NavParams

    nav = NavParams()
    nav = replace(nav, compare=replace(nav.compare, steer_method=steer.value))
    opts = GotoOptions(start=_parse_pose(start) if start else None, people=people,
                       seed=seed, trajectory=trajectory, odometry=odometry,
                       pipelined=camera_thread, nav=nav,
                       conditions=goto_conditions(lighting, kidnap, obstacle, camera))
    target_id: int | str = int(target) if target.isdigit() else target
    with _progress("goto", "node") as progress:
        res = run_goto(map_path, target_id, world, opts, progress, rerun=rerun, spawn=rerun_spawn)
    label = f" ({res.target_label})" if res.target_label else ""
    _emit(as_json, res.to_json(),
          f"{_verdict(res.success)} node {res.target}{escape(label)}:"
          f" {res.position_error:.3f} m, {math.degrees(res.heading_error):.1f} deg from its "
          f"recorded pose; path {res.path_length:.2f} m (SPL {res.spl:.2f}), "
          f"{len(res.nodes_visited)} nodes, {res.replans} re-plans, "
          f"{res.sim_time:.1f} s simulated in {res.wall_time:.1f} s "
          f"({res.cycle_rate:.1f} frames/s)"
          + ("" if res.success else f"; navigator: {escape(res.reason)}"))
    raise typer.Exit(ExitCode.DONE if res.success else ExitCode.NOT_REACHED)


@app.command(epilog=EPILOG)
def demo(
    world: Annotated[str, typer.Option(help="Bundled world of the demo.")] = "office",
    out: Annotated[Path, typer.Option(help="Folder for the picture, trajectories and JSON.")
                   ] = Path("out/demo"),
    seed: Annotated[int, typer.Option(min=0, help="Seed of the run.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print demo.json to stdout.")] = False,
) -> None:
    """Teach a route into maps/, go to its far end and back, and draw the result."""
    from sim.demo import run_demo

    with _progress("demo") as progress:
        res = run_demo(world, out_dir=out, seed=seed, progress=progress)
    t = res.summary["taught"]
    lines = [f"taught {t['nodes']} nodes along {t['length_m']} m into {escape(str(res.map_path))}"]
    for name, r in (("there", res.there), ("back", res.back)):
        lines.append(
            f"{name}: {_verdict(r.success)} {escape(str(r.target_label))}: "
            f"{r.position_error:.3f} m, {math.degrees(r.heading_error):.1f} deg, SPL {r.spl:.2f}, "
            f"{r.sim_time:.0f} s simulated, {r.cycle_rate:.1f} frames/s"
        )
    lines.append(f"picture: {escape(str(res.picture))}")
    _emit(as_json, res.summary, "\n".join(lines))
    reached = res.there.success and res.back.success
    raise typer.Exit(ExitCode.DONE if reached else ExitCode.NOT_REACHED)


app.command("sweep", epilog=SWEEP_EPILOG)(sweep)  # cli_sweep.py: route regression on Dask

if __name__ == "__main__":
    app()
