"""Simulated teach and goto runs with a Rerun recording (``--rerun``, ``--rerun-spawn``,
``topo-nav sweep --rerun-dir``).

:func:`goto` and :func:`teach_route` are :func:`sim.runs.goto` and :func:`sim.runs.teach_route`
with a :class:`topo_nav.viz.rerun_log.RunRecording` around them: the map is logged (before a
goto, after a teach), the run logs every cycle into it (``GotoOptions.rerun``, the teach
``observer``) with the true pose beside the navigator's view, and at the end the driven path and
the blocked edges; the file is moved into place when the run is over. Without a file or a viewer
they are the plain runs (nothing is made, nothing is logged). Entity paths: ``docs/rerun.md``.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from sim import runs
from topo_nav.nav.map import TopoMap
from topo_nav.viz.rerun_log import open_recording


def goto(
    map_path: str | Path,
    target: int | str,
    world_spec: str | None = None,
    options: runs.GotoOptions | None = None,
    progress: runs.Progress | None = None,
    *,
    rerun: str | Path | None = None,
    spawn: bool = False,
) -> runs.GotoResult:
    """:func:`sim.runs.goto`, recorded to ``rerun`` (a ``.rrd`` file) and/or a spawned viewer.

    A run that raises leaves no recording (and an existing file untouched).
    """
    o = options or runs.GotoOptions()
    log = open_recording(rerun, spawn, Path(rerun or map_path).stem, o.nav.compare)
    if log is None:
        return runs.goto(map_path, target, world_spec, o, progress)
    ok = False
    try:
        with TopoMap.open(map_path, readonly=True) as m:  # open: keyframes are read from it
            log.log_map(m)
            res = runs.goto(map_path, target, world_spec, replace(o, rerun=log), progress)
        log.finish(res.trail, res.blocked)
        ok = True
    finally:
        log.close(keep=ok)
    return res


def teach_route(
    world_spec: str,
    route,
    map_path: str | Path,
    *,
    rerun: str | Path | None = None,
    spawn: bool = False,
    **options,
) -> runs.TeachResult:
    """:func:`sim.runs.teach_route` (``options`` are its keyword arguments), recorded to
    ``rerun`` and/or a spawned viewer: every look on the timeline ``time`` (one driver period
    per cycle), then the map taught."""
    log = open_recording(rerun, spawn, Path(rerun or map_path).stem)
    if log is None:
        return runs.teach_route(world_spec, route, map_path, **options)
    dt, looks = (options.get("driver") or runs.DriverParams()).dt, [0]

    def observer(pano, event, odom, gt) -> None:
        log.teach_frame(looks[0] * dt, pano, event, odom, gt)
        looks[0] += 1

    ok = False
    try:
        res = runs.teach_route(world_spec, route, map_path, observer=observer, **options)
        with TopoMap.open(map_path, readonly=True) as m:
            log.log_map(m)
        ok = True
    finally:
        log.close(keep=ok)
    return res
