"""``topo-nav demo``: teach a route in a bundled world, go to its far end and back, draw it all.

The demo map is written to ``maps/demo_<world>.db`` (built in a temporary file and moved into
place only when teaching succeeded, so an earlier demo map is never left half-written), the
trajectories and the picture to the output folder.
"""

from __future__ import annotations

import csv
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.runs import GotoOptions, GotoResult, TeachResult, goto, teach_route
from topo_nav.errors import InputError
from topo_nav.nav.map import TopoMap

#: A demo route per bundled world, through its named places: (route, start label, end label).
DEMO_ROUTES: dict[str, tuple[str, str, str]] = {
    "office": ("1.5,1.5;4.5,1.6;8.0,1.4;8.5,4.2", "entrance", "window"),
}


@dataclass(frozen=True)
class DemoResult:
    """What the demo did.

    Attributes:
        map_path: the taught map. picture: the PNG written. summary: JSON-ready figures.
        teach: the teach run. there, back: the two goto runs.
    """

    map_path: Path
    picture: Path
    summary: dict
    teach: TeachResult
    there: GotoResult
    back: GotoResult


def _trajectory(path: Path) -> np.ndarray:
    with path.open(newline="") as f:
        return np.array([(float(r["x"]), float(r["y"])) for r in csv.DictReader(f)])


def run_demo(
    world: str = "office",
    *,
    maps_dir: str | Path = "maps",
    out_dir: str | Path = "out/demo",
    seed: int = 0,
    progress=None,
) -> DemoResult:
    """Teach the world's demo route, go to its far end, come back; write a picture and JSON."""
    if world not in DEMO_ROUTES:
        raise InputError(f"expected a demo world in {', '.join(DEMO_ROUTES)}, got {world!r}")
    route, a, b = DEMO_ROUTES[world]
    maps_dir, out_dir = Path(maps_dir), Path(out_dir)
    maps_dir.mkdir(parents=True, exist_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    map_path = maps_dir / f"demo_{world}.db"
    fd, tmp_name = tempfile.mkstemp(prefix=f".demo_{world}_", suffix=".db", dir=maps_dir)
    os.close(fd)
    tmp = Path(tmp_name)
    tmp.unlink()
    try:
        taught = teach_route(world, route, tmp, label_start=a, label_end=b, seed=seed,
                             progress=progress)
        # checkpoint the WAL into the file so it can move alone
        with TopoMap.open(tmp) as m:
            m.close()
        for suffix in ("-wal", "-shm"):
            Path(str(tmp) + suffix).unlink(missing_ok=True)
            Path(str(map_path) + suffix).unlink(missing_ok=True)
        tmp.replace(map_path)
    finally:
        for f in (tmp, Path(str(tmp) + "-wal"), Path(str(tmp) + "-shm")):
            f.unlink(missing_ok=True)
    there_csv, back_csv = out_dir / "goto_there.csv", out_dir / "goto_back.csv"
    there = goto(map_path, b, world, GotoOptions(seed=seed, trajectory=there_csv),
                 progress=progress)
    back = goto(map_path, a, world, GotoOptions(start=there.final_pose, seed=seed,
                                                trajectory=back_csv), progress=progress)
    from topo_nav.nav.mapplot import save_map_figure

    picture = out_dir / "demo.png"
    with TopoMap.open(map_path, readonly=True) as m:
        nodes = [n for n in m.nodes() if n.label in (a, b)]
        save_map_figure(
            m, picture,
            paths=[(f"goto {b}", _trajectory(there_csv)), (f"back to {a}", _trajectory(back_csv))],
            highlight=[n.id for n in nodes],
            title=f"demo in {world}: taught route, nodes, and the driven paths",
        )  # fmt: skip
    summary = {
        "world": world,
        "map": str(map_path),
        "taught": {"nodes": len(taught.nodes), "length_m": round(taught.length, 3),
                   "closures": len(taught.closures)},
        "there": there.to_json(),
        "back": back.to_json(),
        "picture": str(picture),
    }
    (out_dir / "demo.json").write_text(json.dumps(summary, indent=2, default=str))
    return DemoResult(map_path, picture, summary, taught, there, back)
