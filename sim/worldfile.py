"""World files: the TOML format (docs/world-format.md) parsed into frozen spec values.

The values (:class:`~sim.spec.WorldSpec` and its parts) live in :mod:`sim.spec`; this module
reads a file, checks every field and builds them. The names of :mod:`sim.spec` are importable
from here too.

Angles in the file are degrees (``yaw_deg``, ``theta_deg``), angles in the spec are radians.
Every number is range-checked (lengths > 0 and at most :data:`MAX_SIZE`, coordinates within
:data:`MAX_COORD` of the origin, counts and seeds >= 0, no NaN or inf), and every error is a
:class:`~topo_nav.errors.WorldSpecError` naming the file, the entry and the field, e.g.
``office.toml: [[box]] #3: field 'size': expected 3 numbers, got 2``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from sim.nature import MAX_BLADES
from sim.spec import (
    DEFAULT_WALL_HEIGHT,
    PERSON_MODES,
    SCATTER_KINDS,
    Blob,
    Box,
    Color,
    Cylinder,
    Floor,
    ImageTexture,
    Light,
    Material,
    Mesh,
    Person,
    Point,
    ProceduralTexture,
    Scatter,
    Sky,
    Texture,
    Wall,
    WorldSpec,
)
from sim.textures import KINDS, PIXELS
from topo_nav.checks import COUNT, NON_NEGATIVE, Range
from topo_nav.errors import WorldSpecError

__all__ = [
    "MAX_COORD",
    "MAX_SIZE",
    "Blob",
    "Box",
    "Cylinder",
    "Floor",
    "ImageTexture",
    "Light",
    "Material",
    "Mesh",
    "Person",
    "ProceduralTexture",
    "Scatter",
    "Sky",
    "Texture",
    "Wall",
    "WorldSpec",
    "load_world_file",
    "parse_world",
]

#: Largest length in a world file (a floor side, a wall height, a box side...) [m].
MAX_SIZE = 200.0
#: Largest distance of a coordinate (a position, a wall end, a waypoint) from the origin [m].
MAX_COORD = 1000.0

LENGTH = Range(0.0, MAX_SIZE, lo_open=True)
COORD = Range(-MAX_COORD, MAX_COORD)
FINITE = Range()
SPEED = Range(0.0, 10.0)  # [m/s], people walk
SCALE = Range(0.0, 1000.0, lo_open=True)
UNIT = Range(0.0, 1.0)
PLANT = Range(0.0, 20.0, lo_open=True)  # [m] a tussock's or a tree's height, a tussock's spread
ROUGHNESS = Range(0.0, 0.5)
BLADES = Range(1, 1000, integer=True)
TREES = Range(0, 1000, integer=True)

# --------------------------------------------------------------------------- parsing helpers

_REQUIRED = object()


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float)


class _Entry:
    """One table of the file, with typed field getters whose errors name file, entry, field."""

    def __init__(self, where: str, table: Any, known: tuple[str, ...]) -> None:
        self.where = where
        if not isinstance(table, dict):
            raise WorldSpecError(f"{where}: expected a table, got {type(table).__name__}")
        self.table = table
        unknown = sorted(set(table) - set(known))
        if unknown:
            raise WorldSpecError(
                f"{where}: field '{unknown[0]}': unknown field (known: {', '.join(known)})"
            )

    def error(self, name: str, msg: str) -> WorldSpecError:
        return WorldSpecError(f"{self.where}: field '{name}': {msg}")

    def has(self, name: str) -> bool:
        return name in self.table

    def get(self, name: str, default: Any = _REQUIRED) -> Any:
        if name in self.table:
            return self.table[name]
        if default is _REQUIRED:
            raise self.error(name, "missing (required)")
        return default

    def number(self, name: str, default: Any = _REQUIRED, allowed: Range = FINITE) -> float:
        value = self.get(name, default)
        if not _is_number(value):
            raise self.error(name, f"expected a number, got {value!r}")
        if not allowed.contains(float(value)):
            raise self.error(name, f"expected {allowed.describe()}, got {value!r}")
        return float(value)

    def integer(self, name: str, default: Any = _REQUIRED, allowed: Range = COUNT) -> int:
        value = self.get(name, default)
        if not allowed.contains(value):
            raise self.error(name, f"expected {allowed.describe()}, got {value!r}")
        return value

    def boolean(self, name: str, default: Any = _REQUIRED) -> bool:
        value = self.get(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def string(self, name: str, default: Any = _REQUIRED, *, choices: tuple = ()) -> str:
        value = self.get(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {value!r}")
        if choices and value not in choices:
            raise self.error(name, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def vector(
        self, name: str, n: int, default: Any = _REQUIRED, allowed: Range = COORD
    ) -> tuple[float, ...]:
        value = self.get(name, default)
        return _vector(value, n, lambda msg: self.error(name, msg), allowed)

    def pair(self, name: str, default: Any, allowed: Range) -> tuple[float, float]:
        """A (min, max) pair of numbers in ``allowed`` with min <= max."""
        lo, hi = self.vector(name, 2, default, allowed)
        if lo > hi:
            raise self.error(name, f"expected [min, max] with min <= max, got {[lo, hi]}")
        return lo, hi

    def points(self, name: str, min_count: int) -> tuple[Point, ...]:
        value = self.get(name, _REQUIRED)
        if not isinstance(value, list) or len(value) < min_count:
            got = f"{len(value)}" if isinstance(value, list) else repr(value)
            raise self.error(
                name, f"expected a list of at least {min_count} [x, y] points, got {got}"
            )
        pts = []
        for i, item in enumerate(value, start=1):
            pts.append(
                _vector(item, 2, lambda msg, i=i: self.error(name, f"point {i}: {msg}"), COORD)
            )
        return tuple(pts)  # type: ignore[arg-type]


def _vector(value: Any, n: int, error: Any, allowed: Range) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n or not all(map(_is_number, value)):
        got = len(value) if isinstance(value, list) and len(value) != n else repr(value)
        raise error(f"expected {n} numbers, got {got}")
    if not all(allowed.contains(float(v)) for v in value):
        what = allowed.describe().replace("a finite number", "finite numbers")
        what = what.replace("a number", "numbers", 1)
        raise error(f"expected {what}, got {value!r}")
    return tuple(float(v) for v in value)


def _color(entry: _Entry, name: str, default: Color) -> Color:
    return entry.vector(name, 3, list(default), UNIT)  # type: ignore[return-value]


_TEXTURE_FIELDS = ("procedural", "seed", "scale", "pixels", "colors", "file", "fit")


def _texture(entry: _Entry, base_dir: Path) -> Texture | None:
    if not entry.has("texture"):
        return None
    value = entry.table["texture"]
    if isinstance(value, str):
        value = {"file": value}
    if not isinstance(value, dict):
        raise entry.error(
            "texture", f"expected an image path or a table {{procedural = ...}}, got {value!r}"
        )
    sub = _Entry(f"{entry.where}: field 'texture'", value, _TEXTURE_FIELDS)
    scale = sub.number("scale", 1.0, LENGTH)
    if sub.has("procedural") == sub.has("file"):
        raise entry.error("texture", "expected exactly one of 'procedural' or 'file'")
    if sub.has("file"):
        for bad in ("seed", "pixels", "colors"):
            if sub.has(bad):
                raise sub.error(bad, "only for procedural textures")
        path = (base_dir / sub.string("file")).resolve()
        if not path.is_file():
            raise sub.error("file", f"texture file not found: {path}")
        return ImageTexture(path=path, scale=scale, fit=sub.boolean("fit", False))
    if sub.has("fit"):
        raise sub.error("fit", "only for image-file textures")
    colors = None
    if sub.has("colors"):
        raw = sub.table["colors"]
        if not isinstance(raw, list) or not 1 <= len(raw) <= 2:
            raise sub.error("colors", f"expected one or two [r, g, b] colours, got {raw!r}")
        colors = tuple(
            _vector(c, 3, lambda msg, i=i: sub.error("colors", f"colour {i}: {msg}"), UNIT)
            for i, c in enumerate(raw, start=1)
        )
    return ProceduralTexture(
        kind=sub.string("procedural", choices=KINDS),
        seed=sub.integer("seed", 0),
        scale=scale,
        pixels=sub.integer("pixels", 256, PIXELS),
        colors=colors,  # type: ignore[arg-type]
    )


def _material(entry: _Entry, base_dir: Path, default_color: Color) -> Material:
    texture = _texture(entry, base_dir)
    color = _color(entry, "color", (1.0, 1.0, 1.0) if texture is not None else default_color)
    return Material(color=color, texture=texture)


def _entries(data: dict, key: str, label: str, known: tuple[str, ...]) -> list[_Entry]:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise WorldSpecError(f"{label}: [{key}]: expected an array of tables [[{key}]]")
    return [
        _Entry(f"{label}: [[{key}]] #{i}", table, (*known, *_MAT))
        for i, table in enumerate(value, start=1)
    ]


# --------------------------------------------------------------------------- the parser

_TOP = (
    "name", "description", "wall_height", "start", "places", "floor", "light", "sky",
    "wall", "box", "cylinder", "mesh", "scatter", "blob", "person",
)  # fmt: skip
_MAT = ("color", "texture")
_LIGHT_NUMBERS = ("ambient", "diffuse", "specular")


def _light(data: dict, label: str) -> Light:
    light = Light()
    if "light" not in data:
        return light
    le = _Entry(f"{label}: [light]", data["light"], ("direction", *_LIGHT_NUMBERS, "color"))
    direction = le.vector("direction", 3, list(light.direction), FINITE)
    if not any(direction):
        raise le.error("direction", f"expected a direction other than [0, 0, 0], got {direction}")
    return Light(
        direction=direction,  # type: ignore[arg-type]
        color=_color(le, "color", light.color),
        **{k: le.number(k, getattr(light, k), NON_NEGATIVE) for k in _LIGHT_NUMBERS},
    )


def _places(data: dict, label: str) -> dict[str, Point]:
    raw = data.get("places", {})
    if not isinstance(raw, dict):
        raise WorldSpecError(f"{label}: [places]: expected a table of name = [x, y]")
    pe = _Entry(f"{label}: [places]", raw, tuple(raw))
    return {name: pe.vector(name, 2) for name in pe.table}  # type: ignore[misc]


def _wall(e: _Entry, base_dir: Path, wall_height: float) -> Wall:
    start_pt, end_pt = e.vector("from", 2), e.vector("to", 2)
    if math.dist(start_pt, end_pt) < 1e-6:
        raise e.error("to", f"expected a wall of non-zero length, got from == to {end_pt}")
    return Wall(
        start=start_pt,  # type: ignore[arg-type]
        end=end_pt,  # type: ignore[arg-type]
        height=e.number("height", wall_height, LENGTH),
        thickness=e.number("thickness", 0.1, LENGTH),
        material=_material(e, base_dir, Wall.material.color),
    )


def _solid(e: _Entry, base_dir: Path, kind: type[Box] | type[Cylinder]) -> Box | Cylinder:
    """A box (``size``, ``yaw_deg``) or a cylinder (``radius``, ``height``) standing at ``z``."""
    if kind is Box:
        shape: dict[str, Any] = {
            "size": e.vector("size", 3, allowed=LENGTH),
            "yaw": math.radians(e.number("yaw_deg", 0.0)),
        }
    else:
        shape = {"radius": e.number("radius", allowed=LENGTH),
                 "height": e.number("height", allowed=LENGTH)}  # fmt: skip
    return kind(
        center=e.vector("center", 2),  # type: ignore[arg-type]
        z=e.number("z", 0.0, COORD),
        material=_material(e, base_dir, kind.material.color),
        **shape,
    )


def _mesh(e: _Entry, base_dir: Path) -> Mesh:
    path = (base_dir / e.string("file")).resolve()
    if not path.is_file():
        raise e.error("file", f"mesh file not found: {path}")
    if path.suffix.lower() != ".obj":
        raise e.error("file", f"expected an .obj mesh file, got {path.name}")
    if e.has("scale") and not isinstance(e.table["scale"], list):
        scale = (e.number("scale", allowed=SCALE),) * 3
    else:
        scale = e.vector("scale", 3, [1.0, 1.0, 1.0], SCALE)
    return Mesh(
        path=path,
        position=e.vector("position", 3),  # type: ignore[arg-type]
        yaw=math.radians(e.number("yaw_deg", 0.0)),
        scale=scale,  # type: ignore[arg-type]
        collision=e.boolean("collision", True),
        material=_material(e, base_dir, Mesh.material.color),
    )


#: A scatter patch without a texture: blades take their colours from this one.
GRASS_TEXTURE = ProceduralTexture("noise", 0, 1.0, 64, ((0.42, 0.62, 0.2), (0.18, 0.3, 0.08)))


def _scatter(e: _Entry, base_dir: Path) -> Scatter:
    count, blades = e.integer("count", allowed=BLADES), e.integer("blades", 10, BLADES)
    if count * blades > MAX_BLADES:
        raise e.error("count", f"expected count x blades <= {MAX_BLADES:,} (each blade is two "
                               f"triangles), got {count} x {blades} = {count * blades:,}")
    material = _material(e, base_dir, (1.0, 1.0, 1.0))
    if material.texture is None and not e.has("color"):
        material = Material((1.0, 1.0, 1.0), GRASS_TEXTURE)
    return Scatter(
        kind=e.string("kind", "grass", choices=SCATTER_KINDS),
        seed=e.integer("seed", 0),
        center=e.vector("center", 2),  # type: ignore[arg-type]
        radius=e.number("radius", allowed=LENGTH),
        count=count,
        height=e.pair("height", list(Scatter.height), PLANT),
        spread=e.pair("spread", list(Scatter.spread), PLANT),
        blades=blades,
        material=material,
    )


def _blob(e: _Entry, base_dir: Path) -> Blob:
    return Blob(
        center=e.vector("center", 2),  # type: ignore[arg-type]
        size=e.vector("size", 3, allowed=LENGTH),  # type: ignore[arg-type]
        seed=e.integer("seed", 0),
        z=e.number("z", 0.0, COORD),
        yaw=math.radians(e.number("yaw_deg", 0.0)),
        roughness=e.number("roughness", Blob.roughness, ROUGHNESS),
        collision=e.boolean("collision", True),
        material=_material(e, base_dir, Blob.material.color),
    )


_SKY = ("seed", "radius", "hill_height", "trees", "tree_height", "hill_color", "tree_color",
        "sky_color", "backdrop")  # fmt: skip


def _sky(data: dict, label: str) -> Sky | None:
    if "sky" not in data:
        return None
    e, d = _Entry(f"{label}: [sky]", data["sky"], _SKY), Sky()
    backdrop = e.boolean("backdrop", True)
    if not backdrop and e.has("sky_color"):
        raise e.error("sky_color", "only with backdrop = true")
    return Sky(
        seed=e.integer("seed", 0),
        radius=e.number("radius", d.radius, LENGTH),
        hill_height=e.number("hill_height", d.hill_height, LENGTH),
        trees=e.integer("trees", d.trees, TREES),
        tree_height=e.pair("tree_height", list(d.tree_height), PLANT),
        hill_color=_color(e, "hill_color", d.hill_color),
        tree_color=_color(e, "tree_color", d.tree_color),
        sky_color=_color(e, "sky_color", d.sky_color) if backdrop else None,  # type: ignore[arg-type]
    )


def _person(e: _Entry, base_dir: Path) -> Person:
    return Person(
        waypoints=e.points("waypoints", 2),
        speed=e.number("speed", Person.speed, SPEED),
        radius=e.number("radius", Person.radius, LENGTH),
        height=e.number("height", Person.height, LENGTH),
        mode=e.string("mode", Person.mode, choices=PERSON_MODES),
        offset=e.number("offset", 0.0, NON_NEGATIVE),
        material=_material(e, base_dir, Person.material.color),
    )


def parse_world(data: dict, label: str, base_dir: Path) -> WorldSpec:
    """Build a :class:`WorldSpec` from a decoded TOML document.

    Args:
        data: the decoded document.
        label: name of the file in messages.
        base_dir: folder that relative texture and mesh paths are resolved against.

    Returns:
        The spec.

    Raises:
        WorldSpecError: naming the file, the entry and the field.
    """
    top = _Entry(label, data, _TOP)
    wall_height = top.number("wall_height", DEFAULT_WALL_HEIGHT, LENGTH)

    floor_e = _Entry(f"{label}: [floor]", top.get("floor"), ("size", "origin", *_MAT))
    floor = Floor(
        size=floor_e.vector("size", 2, allowed=LENGTH),  # type: ignore[arg-type]
        origin=floor_e.vector("origin", 2, [0.0, 0.0]),  # type: ignore[arg-type]
        material=_material(floor_e, base_dir, (0.55, 0.55, 0.55)),
    )

    start = (floor.origin[0] + floor.size[0] / 2, floor.origin[1] + floor.size[1] / 2, 0.0)
    if top.has("start"):
        se = _Entry(f"{label}: [start]", data["start"], ("x", "y", "theta_deg"))
        start = (se.number("x", allowed=COORD), se.number("y", allowed=COORD),
                 math.radians(se.number("theta_deg", 0.0)))  # fmt: skip

    def entries(key: str, *known: str) -> list[_Entry]:
        return _entries(data, key, label, known)

    return WorldSpec(
        name=top.string("name", Path(label).stem),
        source=label,
        floor=floor,
        walls=tuple(_wall(e, base_dir, wall_height)
                    for e in entries("wall", "from", "to", "height", "thickness")),
        boxes=tuple(_solid(e, base_dir, Box) for e in entries("box", "center", "size",
                                                               "yaw_deg", "z")),
        cylinders=tuple(_solid(e, base_dir, Cylinder)
                        for e in entries("cylinder", "center", "radius", "height", "z")),
        meshes=tuple(_mesh(e, base_dir) for e in entries("mesh", "file", "position", "yaw_deg",
                                                         "scale", "collision")),
        scatter=tuple(_scatter(e, base_dir) for e in entries("scatter", "kind", "seed", "center",
                                                             "radius", "count", "height",
                                                             "spread", "blades")),
        blobs=tuple(_blob(e, base_dir) for e in entries("blob", "center", "size", "seed", "z",
                                                        "yaw_deg", "roughness", "collision")),
        sky=_sky(data, label),
        people=tuple(_person(e, base_dir) for e in entries("person", "waypoints", "speed",
                                                           "radius", "height", "mode", "offset")),
        light=_light(data, label),
        start=start,
        places=_places(data, label),
        description=top.string("description", ""),
    )  # fmt: skip


def load_world_file(path: str | Path) -> WorldSpec:
    """Read and check a TOML world file.

    Args:
        path: the file; texture and mesh paths in it are relative to its folder.

    Returns:
        The spec.

    Raises:
        WorldSpecError: the file is missing, not TOML, or an entry is malformed (the message
            names the file, the entry and the field).
    """
    p = Path(path)
    if not p.is_file():
        raise WorldSpecError(f"{p}: world file not found")
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise WorldSpecError(f"{p}: not valid TOML: {exc}") from None
    return parse_world(data, str(p), p.parent)
