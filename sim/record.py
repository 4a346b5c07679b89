"""Record a grid image database in a simulated world (the layout of Vardy's Bielefeld databases).

:func:`record_grid` renders a panorama at every free cell of an ``nx x ny`` grid of ``spacing``
and writes the folder :func:`topo_nav.paper.database.load_database` reads (the format is in
``docs/database-format.md``): ``<i>_<j>.png``, ``poses.csv`` and ``meta.json``. Cell ``(i, j)``
is at ``origin + spacing * (i, j)``; cells that are not free for the robot (inside or too near an
obstacle, by :meth:`sim.world.World.is_free`) are skipped and listed in ``meta.json``.

Changing scenes -- a **current set** in ``current/``. When ``people > 0`` or ``lighting`` is
given, a second image of every cell is recorded into ``current/`` (same cells and positions):

- people: ``people`` walkers (textured cylinders, so that they give SIFT features, the outliers
  the rotation vote must remove) are added to the world, each walking ping-pong along a
  collision-free path between random free cells of the grid. Image ``k`` (cells in sorted order)
  of the snapshot set is rendered at time ``t = k * image_interval`` and of the current set at
  ``t = current_time + k * image_interval``, so the people stand elsewhere in every image and in
  each snapshot/current pair. A time at which a person would come within 0.6 m of the camera is
  pushed on by steps of 0.25 s (people give way to the robot). The times go into ``meta.json``.
- lighting: the current set is rendered with a changed light (:func:`parse_lighting`).
- random headings: each set draws its own headings, so a pair's heading change is random.

Without people or lighting there is no current set: the snapshot images double as the current
views, as in Vardy's databases.

Distances -- ``depth=True`` also writes each set's distance panoramas to ``depth/``
(:meth:`sim.camera.PanoramaCamera.render_with_depth`: the length of every pixel's ray to the
surface it sees, 16-bit PNG in millimetres), the ground truth of the evaluation's oracle. They
come from the same renders as the colour (the colour is unchanged): about 10 % more time per
image and ~140 KB of PNG per image at 1014 x 172 (the colour is ~220 KB). Overwriting a
database without ``depth`` removes the old ``depth/`` images, so none is left stale.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import math
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from sim.camera import CameraParams
from sim.people import person_pose, random_people
from sim.spec import LIGHTING_PRESETS, Light, WorldSpec, parse_lighting
from sim.world import World, resolve_spec
from sim.worldfile import MAX_SIZE
from topo_nav.checks import COUNT, Range, check_value
from topo_nav.errors import InputError
from topo_nav.paper.database import (
    CURRENT_DIR,
    DEPTH_DIR,
    DEPTH_UNIT,
    ImageDatabase,
    cell_name,
    load_database,
    write_poses,
)

__all__ = ["LIGHTING_PRESETS", "choose_origin", "parse_lighting", "record_grid"]

Progress = Callable[[int, int, str], None]

FORMAT_VERSION = 1
IMAGE_INTERVAL = 1.5  # [s] between consecutive images of one set
CURRENT_TIME = 600.0  # [s] time of the first current view
_CLEAR_STEP = 0.25  # [s] a time with a person on the camera is pushed on by this
_CLEAR_TRIES = 80
_CAMERA_CLEARANCE = 0.6  # [m] kept between a person's surface and the camera (people give way)

#: Most cells of one grid (Vardy's databases have 170), and most grid positions
#: :func:`choose_origin` tries.
MAX_GRID_CELLS = 10_000
MAX_ORIGIN_CANDIDATES = 1_000_000
_CELLS = Range(1, MAX_GRID_CELLS, integer=True)
_SPACING = Range(1e-3, MAX_SIZE)  # [m]


def _version() -> str:
    try:
        return importlib.metadata.version("topo-nav")
    except importlib.metadata.PackageNotFoundError:
        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        try:
            return str(tomllib.loads(pyproject.read_text())["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"


def _grid_points(origin: np.ndarray, nx: int, ny: int, spacing: float) -> np.ndarray:
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    return origin + spacing * np.column_stack((i.ravel(), j.ravel()))


def choose_origin(world: World, nx: int, ny: int, spacing: float) -> tuple[float, float]:
    """Origin (position of cell (0, 0)) [m] of the grid placed on the most free space.

    Grid centres are tried on a lattice of ``spacing / 2`` over the floor; the one with the most
    free cells wins, ties going to the centre nearest the floor's centre.
    """
    floor = world.spec.floor
    fx, fy = floor.origin
    sx, sy = floor.size
    half = 0.5 * spacing * np.array([nx - 1, ny - 1])
    step = 0.5 * spacing
    if (sx / step) * (sy / step) > MAX_ORIGIN_CANDIDATES:
        least = 2 * math.sqrt(sx * sy / MAX_ORIGIN_CANDIDATES)
        raise InputError(
            f"expected --spacing of at least {least:.3g} m on the {sx:g} m x {sy:g} m floor of "
            f"{world.spec.source} (or an origin), got {spacing:g}"
        )
    cx = np.arange(fx + step, fx + sx, step)
    cy = np.arange(fy + step, fy + sy, step)
    centres = np.stack(np.meshgrid(cx, cy, indexing="ij"), axis=-1).reshape(-1, 2)
    offsets = _grid_points(-half, nx, ny, spacing)  # (nx*ny, 2) around a centre
    chunk = max(1, 1_000_000 // len(offsets))  # ~16 MB of points at a time
    free = np.concatenate([
        world.grid.free_at((c[:, None, :] + offsets[None, :, :]).reshape(-1, 2))
        .reshape(len(c), -1).sum(axis=1)
        for c in np.array_split(centres, max(1, math.ceil(len(centres) / chunk)))
    ])  # fmt: skip
    floor_centre = np.array([fx + sx / 2, fy + sy / 2])
    dist = np.hypot(*(centres - floor_centre).T)
    best = np.lexsort((dist, -free))[0]
    origin = centres[best] - half
    return float(origin[0]), float(origin[1])


def _clear_time(spec: WorldSpec, x: float, y: float, t: float) -> float:
    """The first time from ``t`` on (steps of 0.25 s) with no person on the camera at (x, y)."""
    for k in range(_CLEAR_TRIES):
        tk = t + k * _CLEAR_STEP
        if all(
            math.hypot(px - x, py - y) > person.radius + _CAMERA_CLEARANCE
            for person in spec.people
            for px, py, _ in [
                person_pose(person.waypoints, person.speed, tk, mode=person.mode,
                            offset=person.offset)
            ]
        ):  # fmt: skip
            return tk
    return t + _CLEAR_TRIES * _CLEAR_STEP


def _write_png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")


def _write_depth(path: Path, distance: np.ndarray) -> None:
    """A distance panorama [m] as a 16-bit PNG of millimetres (clipped to 65.535 m)."""
    mm = np.clip(np.rint(distance / DEPTH_UNIT), 0, np.iinfo(np.uint16).max).astype(np.uint16)
    if not cv2.imwrite(str(path), mm):
        raise OSError(f"could not write {path}")


def record_grid(
    world_spec: str | Path | WorldSpec,
    out_dir: str | Path,
    *,
    nx: int = 10,
    ny: int = 17,
    spacing: float = 0.3,
    origin: tuple[float, float] | None = None,
    heading: float = 0.0,
    random_headings: bool = False,
    people: int = 0,
    lighting: str | Light | None = None,
    seed: int = 0,
    camera: CameraParams | None = None,
    overwrite: bool = False,
    progress: Progress | None = None,
    depth: bool = False,
) -> ImageDatabase:
    """Render a grid image database in a world and write it to ``out_dir``.

    The CLI calls it as ``topo-nav record grid --world SPEC --nx 10 --ny 17 --spacing 0.3
    --out DIR [--random-headings] [--people N] [--lighting ...] [--seed S]``.

    Args:
        world_spec: a bundled world's name, a world file, ``random:SEED`` or a WorldSpec.
        out_dir: the database folder; created; must be empty unless ``overwrite``.
        nx, ny: grid cells along x and y.
        spacing: grid spacing [m].
        origin: position of cell (0, 0) [m]; default: the grid centred on the free area of the
            world where most cells are free (:func:`choose_origin`).
        heading: the fixed heading of every image [rad] (without ``random_headings``).
        random_headings: draw every image's heading uniformly in [-pi, pi) instead.
        people: number of walking people added to the world (they make a ``current/`` set).
        lighting: changed light of the ``current/`` set (see :func:`parse_lighting`), or None.
        seed: seeds the headings and the people (routes, speeds, textures).
        camera: the panoramic camera; default ``CameraParams()`` (1014 x 172).
        overwrite: allow a non-empty ``out_dir`` (its images, poses and meta are replaced).
        progress: called as ``progress(done, total, label)`` after each image.
        depth: also write the distance panoramas of every set to ``depth/`` (the module).

    Returns:
        The recorded database, loaded back with :func:`topo_nav.paper.database.load_database`.

    Raises:
        InputError: bad grid sizes (more than :data:`MAX_GRID_CELLS` cells), spacing, people
            count, lighting, or a non-empty out_dir (the message names the option).
        WorldSpecError: a bad world spec.
    """
    nx, ny, people = (int(v) if isinstance(v, np.integer) else v for v in (nx, ny, people))
    check_value("--nx", nx, _CELLS)
    check_value("--ny", ny, _CELLS)
    if nx * ny > MAX_GRID_CELLS:
        raise InputError(f"expected at most {MAX_GRID_CELLS} grid cells --nx x --ny, got "
                         f"{nx} x {ny} = {nx * ny}")
    check_value("--spacing [m]", spacing, _SPACING)
    check_value("--people", people, COUNT)
    check_value("heading [rad]", heading, Range())
    if origin is not None:
        for v in origin:
            check_value("origin [m]", v, Range())
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"expected an output folder, got the file {out}")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise InputError(f"expected an empty or new output folder, got {out} with files in it")
    cam = camera or CameraParams()
    spec = resolve_spec(world_spec)
    seeds = np.random.SeedSequence(seed).spawn(3)
    rng_people, rng_snap, rng_cur = (np.random.default_rng(s) for s in seeds)

    world = World(spec, camera=cam)
    try:
        if origin is None:
            origin = choose_origin(world, nx, ny, spacing)
        org = np.array([float(origin[0]), float(origin[1])])
        all_cells = [(i, j) for i in range(nx) for j in range(ny)]
        xy = {c: org + spacing * np.array(c, dtype=np.float64) for c in all_cells}
        free = [c for c in all_cells if world.is_free(*xy[c])]
        skipped = [c for c in all_cells if c not in free]
        if not free:
            raise InputError(
                f"no free cell in a {nx} x {ny} grid of {spacing} m at origin {tuple(org)} in "
                f"{spec.source}"
            )
        if people:
            added = random_people(world, people, rng_people, ends=np.array([xy[c] for c in free]))
            spec = dataclasses.replace(spec, people=spec.people + added)
            world.close()
            world = World(spec, camera=cam)
        light_cur = None if lighting is None else parse_lighting(lighting, spec.light)
        has_current = people > 0 or light_cur is not None

        sets = [("snapshot", out, rng_snap, spec.light, 0.0)]
        if has_current:
            sets.append(("current", out / CURRENT_DIR, rng_cur, light_cur or spec.light,
                         CURRENT_TIME))  # fmt: skip
        total = len(free) * len(sets)
        done = 0
        set_meta: dict[str, Any] = {}
        renderer = world.panorama_camera(cam)
        for name, folder, rng, light, t0 in sets:
            folder.mkdir(parents=True, exist_ok=True)
            if depth:
                (folder / DEPTH_DIR).mkdir(exist_ok=True)
            elif (folder / DEPTH_DIR).is_dir():  # overwrite: no stale distances of old images
                for old in (folder / DEPTH_DIR).glob("*_*.png"):
                    old.unlink()
                if not any((folder / DEPTH_DIR).iterdir()):
                    (folder / DEPTH_DIR).rmdir()
            if random_headings:
                headings = rng.uniform(-math.pi, math.pi, len(free))
            else:
                headings = np.full(len(free), float(heading))
            poses = {}
            times = {}
            for k, c in enumerate(free):
                x, y = (float(v) for v in xy[c])
                th = float(headings[k])
                t = t0 + k * IMAGE_INTERVAL
                if spec.people:
                    t = _clear_time(spec, x, y, t)
                    world.set_time(t)
                if depth:
                    pano, dist = renderer.render_with_depth(world.client, x, y, th, light)
                    _write_depth(folder / DEPTH_DIR / f"{cell_name(c)}.png", dist)
                else:
                    pano = renderer.render(world.client, x, y, th, light)
                _write_png(folder / f"{cell_name(c)}.png", pano)
                poses[c] = (x, y, th)
                times[cell_name(c)] = round(t, 6)
                done += 1
                if progress is not None:
                    progress(done, total, f"{name} {cell_name(c)}")
            write_poses(folder / "poses.csv", poses)
            set_meta[name] = {
                "folder": "." if name == "snapshot" else CURRENT_DIR,
                "light": dataclasses.asdict(light),
                "times": times if spec.people else None,
            }
    finally:
        world.close()

    meta = {
        "format": "topo-nav grid image database",
        "format_version": FORMAT_VERSION,
        "topo_nav_version": _version(),
        "world": {
            "spec": str(world_spec) if not isinstance(world_spec, WorldSpec) else spec.source,
            "name": spec.name,
            "source": spec.source,
        },
        "seed": int(seed),
        "grid": {
            "nx": int(nx),
            "ny": int(ny),
            "spacing": float(spacing),
            "origin": [float(org[0]), float(org[1])],
            "heading": None if random_headings else float(heading),
        },
        "camera": dataclasses.asdict(cam),
        "options": {
            "random_headings": bool(random_headings),
            "people": int(people),
            "lighting": None if lighting is None else str(lighting),
            "depth": bool(depth),
        },
        "cells": len(free),
        "skipped": [list(c) for c in skipped],
        "sets": set_meta,
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    return load_database(out)
