"""ROS bags and Rerun recordings on the command line: ``teach`` (its body, with
``--from-bag`` and ``--rerun``), ``record route --bag``, ``bag info`` and ``bag ring``.

Registered by ``cli.py`` (its one error handler turns errors into exit codes: a bad bag is an
InputError, exit 2). The option declarations shared with ``cli.py`` are defined here so that
``cli.py`` declares each in one line. Formats: ``docs/bags.md``, ``docs/rerun.md``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.markup import escape

from sim.people import MAX_PEOPLE

# --------------------------------------------------------------------------- options


def _ring(value: str | None) -> str | None:
    if value is not None:
        _parse_ring(value)
    return value


def _parse_ring(text: str):
    from topo_nav.errors import InputError
    from topo_nav.homing.panorama import RingModel

    try:
        cx, cy, ri, ro = (float(v) for v in text.split(","))
        return RingModel(cx, cy, ri, ro)
    except (ValueError, InputError) as e:
        raise typer.BadParameter(f"expected CX,CY,R_INNER,R_OUTER [px] with 0 <= R_INNER < "
                                 f"R_OUTER, got {text!r} ({e})", param_hint="'--ring'") from None


def _size(value: str) -> str:
    try:
        w, h = (int(v) for v in value.split(","))
        if w < 8 or h < 8:
            raise ValueError
    except ValueError:
        raise typer.BadParameter(f"expected W,H [px] (each >= 8), got {value!r}") from None
    return value


FromBagOpt = Annotated[Path | None, typer.Option(
    help="Build the map from a ROS bag: a ROS 1 .bag file or a ROS 2 bag folder (sqlite3 or "
         "MCAP), docs/bags.md.")]
ImageTopicOpt = Annotated[str | None, typer.Option(
    help="With --from-bag: the sensor_msgs/Image (mono8, rgb8, bgr8) or CompressedImage topic.")]
OdomTopicOpt = Annotated[str | None, typer.Option(
    help="With --from-bag: nav_msgs/Odometry topic, the nodes' odometry poses (nearest in time).")]
TruthTopicOpt = Annotated[str | None, typer.Option(
    help="With --from-bag: the recorded-pose topic (Odometry or PoseStamped; default: the "
         "odometry topic).")]
RingOpt = Annotated[str | None, typer.Option(
    callback=_ring, metavar="CX,CY,R_INNER,R_OUTER",
    help="With --from-bag: unwrap catadioptric ring images (centre and radii \\[px]; "
         "'topo-nav bag ring' estimates them).")]
PanoramaSizeOpt = Annotated[str, typer.Option(
    callback=_size, metavar="W,H", help="With --ring: size of the unwrapped panorama \\[px].")]
RerunOpt = Annotated[Path | None, typer.Option(
    metavar="FILE.rrd", help="Write a Rerun recording of the run (docs/rerun.md; open it with "
    "'rerun FILE.rrd').")]
RerunSpawnOpt = Annotated[bool, typer.Option(
    "--rerun-spawn", help="Stream the run to a Rerun viewer started now.")]


# --------------------------------------------------------------------------- teach


def teach_command(
    map_path: Path, world: str | None, route: str | None, from_images: Path | None,
    from_bag: Path | None, image_topic: str | None, odom_topic: str | None,
    truth_topic: str | None, ring: str | None, panorama_size: str, append: bool,
    label_start: str | None, label_end: str | None, seed: int, rerun: Path | None,
    rerun_spawn: bool, as_json: bool,
) -> None:
    """The body of ``topo-nav teach``: a simulated drive (:mod:`sim.recorded`), a bag or
    images (recorded here)."""
    from cli import _emit, _progress
    from topo_nav.viz.rerun_log import open_recording

    labels = {"append": append, "label_start": label_start, "label_end": label_end}
    given = [name for name, v in (("--route", route), ("--from-images", from_images),
                                  ("--from-bag", from_bag)) if v is not None]
    if len(given) > 1:
        raise typer.BadParameter(f"expected one of --route, --from-images, --from-bag, got "
                                 f"{' and '.join(given)}")
    if from_bag is None and from_images is None:
        if world is None or route is None:
            raise typer.BadParameter("expected --world and --route (or --from-images DIR, "
                                     f"--from-bag BAG), got world={world!r}, route={route!r}")
        summary = _teach_sim(map_path, world, route, seed, labels, rerun, rerun_spawn, _progress)
        return _emit(as_json, summary, _teach_text(map_path, summary))
    log = open_recording(rerun, rerun_spawn, Path(map_path).stem)
    ok = False
    try:
        if from_bag is not None:
            summary = _teach_bag(map_path, from_bag, image_topic, odom_topic, truth_topic, ring,
                                 panorama_size, world, labels, log, _progress)
        else:
            from topo_nav.nav.imagelog import teach_from_images

            with _progress("teach", "image") as progress:
                res = teach_from_images(from_images, map_path, progress=progress, **labels)
            summary = {"map": str(map_path), "nodes": list(res.nodes),
                       "closures": [list(c) for c in res.closures], "images": res.images}
        if log is not None:
            from topo_nav.nav.map import TopoMap

            with TopoMap.open(map_path, readonly=True) as m:
                log.log_map(m)
        ok = True
    finally:
        if log is not None:
            log.close(keep=ok)
    _emit(as_json, summary, _teach_text(map_path, summary))


def _teach_text(map_path: Path, summary: dict[str, Any]) -> str:
    return escape(f"{map_path}: {len(summary['nodes'])} nodes written"
                  + (f", {len(summary['closures'])} loop closures" if summary["closures"]
                     else "")
                  + (f", route {summary['length_m']} m" if "length_m" in summary else "")
                  + (f", {summary['images']} images" if "images" in summary else ""))


def _teach_bag(map_path, bag, image_topic, odom_topic, truth_topic, ring, panorama_size, world,
               labels, log, progress_bar) -> dict[str, Any]:
    from topo_nav.io.teachbag import teach_from_bag

    if image_topic is None:
        from topo_nav.io.bag import bag_topics

        have = ", ".join(map(str, bag_topics(bag))) or "no topics"
        raise typer.BadParameter(f"expected --image-topic with --from-bag; the bag has: {have}",
                                 param_hint="'--image-topic'")
    observer = None
    if log is not None:
        def observer(frame, ev):
            log.teach_frame(frame.t, frame.panorama, ev, frame.odom, frame.truth)
    w, h = (int(v) for v in panorama_size.split(","))
    with progress_bar("teach", "image") as progress:
        res = teach_from_bag(bag, map_path, image_topic, odom_topic, truth_topic,
                             ring=_parse_ring(ring) if ring else None, panorama_size=(w, h),
                             world=world, progress=progress, observer=observer, **labels)
    return {"map": str(map_path), "bag": str(bag), "route": res.route_id,
            "nodes": list(res.nodes), "node_times_s": list(res.node_times),
            "closures": [list(c) for c in res.closures], "images": res.images,
            "world": res.world,
            "read_images_per_s": round(res.images / max(res.read_time, 1e-9), 1)}


def _teach_sim(map_path, world, route, seed, labels, rerun, spawn, progress_bar) -> dict:
    from sim.recorded import teach_route

    with progress_bar("teach") as progress:
        res = teach_route(world, route, map_path, seed=seed, progress=progress, rerun=rerun,
                          spawn=spawn, **labels)
    return {"map": str(map_path), "route": res.route_id, "nodes": list(res.nodes),
            "closures": [list(c) for c in res.closures], "length_m": round(res.length, 3),
            "sim_time_s": round(res.sim_time, 2), "wall_time_s": round(res.wall_time, 2)}


# --------------------------------------------------------------------------- record route


def record_route(
    world: Annotated[str, typer.Option(
        help="World: a bundled name (office, corridor_loop, two_rooms), a .toml world file, or "
             "random:SEED.")],
    route: Annotated[str, typer.Option(
        help="Waypoints 'x,y;x,y;...' \\[m], or random:N for N random waypoints.")],
    bag: Annotated[Path, typer.Option(help="The ROS 2 bag folder to create (new).")],
    ring: Annotated[bool, typer.Option(
        "--ring", help="Raw catadioptric ring images (480 x 480, ring 239.5,239.5,50,230) "
                       "instead of panoramas.")] = False,
    compressed: Annotated[bool, typer.Option(
        "--compressed", help="JPEG sensor_msgs/CompressedImage on "
                             "/camera/image_raw/compressed.")] = False,
    mcap: Annotated[bool, typer.Option("--mcap", help="MCAP storage instead of sqlite3.")
                    ] = False,
    people: Annotated[int, typer.Option(min=0, max=MAX_PEOPLE, help="Moving people added to "
                                        "the world.")] = 0,
    seed: Annotated[int, typer.Option(min=0, help="Seed of random routes, people and odometry "
                                      "noise.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the result as JSON.")] = False,
) -> None:
    """Record a drive as a ROS 2 bag: images, noisy odometry, the true pose (docs/bags.md)."""
    from cli import _emit, _progress
    from sim.bag_record import record_route_bag

    with _progress("record") as progress:
        res = record_route_bag(world, route, bag, ring=ring, compressed=compressed,
                               people=people, seed=seed, mcap=mcap, progress=progress)
    summary = {"bag": str(res.bag), "frames": res.frames, "length_m": round(res.length, 3),
               "sim_time_s": round(res.sim_time, 2), "topics": res.topics}
    _emit(as_json, summary, escape(f"{res.bag}: {res.frames} frames over {res.length:.2f} m "
                                   f"on {', '.join(res.topics)}"))


# --------------------------------------------------------------------------- bag tools

bag_app = typer.Typer(help="Look into ROS bags before teaching from them.", no_args_is_help=True)


@bag_app.command("info")
def bag_info(
    bag: Annotated[Path, typer.Argument(help="ROS 1 .bag file or ROS 2 bag folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the topics as JSON.")] = False,
) -> None:
    """The topics of a bag, their types and message counts."""
    from cli import _emit
    from topo_nav.io.bag import bag_topics

    topics = bag_topics(bag)
    _emit(as_json, [vars(t) for t in topics], escape("\n".join(map(str, topics))
                                                      or "no topics"))


@bag_app.command("ring")
def bag_ring(
    bag: Annotated[Path, typer.Argument(help="ROS 1 .bag file or ROS 2 bag folder.")],
    image_topic: Annotated[str, typer.Option(help="The ring image topic.")],
    frames: Annotated[int, typer.Option(min=2, max=1000, help="First images to use (taken "
                                        "while the robot moves).")] = 20,
    as_json: Annotated[bool, typer.Option("--json", help="Print the ring as JSON.")] = False,
) -> None:
    """Estimate a catadioptric ring (centre, radii) from the bag's first images, for --ring."""
    from cli import _emit
    from topo_nav.io.bag import BagReader
    from topo_nav.io.ringfit import estimate_ring

    m = estimate_ring(BagReader(bag, image_topic).raw_images(frames))
    text = f"{m.cx:.1f},{m.cy:.1f},{m.r_inner:.0f},{m.r_outer:.0f}"
    _emit(as_json, {"cx": m.cx, "cy": m.cy, "r_inner": m.r_inner, "r_outer": m.r_outer,
                    "ring": text}, f"--ring {text}")
