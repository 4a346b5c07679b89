"""World files: the TOML format (docs/world-format.md) parsed into frozen spec values.

A :class:`WorldSpec` is a plain description of a world -- floor, walls, boxes, cylinders,
meshes, people, lighting, a start pose and named places -- with no PyBullet in it. World files,
the bundled worlds and the random generator all produce one; :class:`sim.world.World` builds the
PyBullet scene from it.

Conventions: lengths in metres, world frame x/y on the floor and z up, the floor top at z = 0.
Angles in the file are degrees (``yaw_deg``, ``theta_deg``), angles in the spec are radians.
Every error is a :class:`~topo_nav.errors.WorldSpecError` naming the file, the entry and the
field, e.g. ``office.toml: [[box]] #3: field 'size': expected 3 numbers, got 2``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.textures import KINDS
from topo_nav.errors import WorldSpecError

Color = tuple[float, float, float]
Point = tuple[float, float]

DEFAULT_WALL_HEIGHT = 2.5
PERSON_MODES = ("loop", "pingpong")


# --------------------------------------------------------------------------- spec values


@dataclass(frozen=True)
class ProceduralTexture:
    """A texture generated from a seed at load time (see :mod:`sim.textures`).

    Attributes:
        kind: "noise", "checker", "stripes" or "bricks".
        seed: pattern (and palette) seed.
        scale: side of one texture tile on the surface [m]; the tile repeats.
        pixels: side of the generated image [px].
        colors: one or two RGB colours in [0, 1], or None for a palette from the seed.
    """

    kind: str
    seed: int
    scale: float = 1.0
    pixels: int = 256
    colors: tuple[Color, ...] | None = None


@dataclass(frozen=True)
class ImageTexture:
    """A texture read from an image file (PNG, JPEG or TGA).

    Attributes:
        path: absolute path of the image.
        scale: side of one tile on the surface [m] (ignored when ``fit``).
        fit: stretch the image once over each face instead of tiling it.
    """

    path: Path
    scale: float = 1.0
    fit: bool = False


Texture = ProceduralTexture | ImageTexture


@dataclass(frozen=True)
class Material:
    """Surface appearance: a colour, optionally a texture tinted by that colour.

    Attributes:
        color: RGB in [0, 1]; multiplies the texture when there is one.
        texture: the texture, or None for a plain colour.
    """

    color: Color = (0.7, 0.7, 0.7)
    texture: Texture | None = None


@dataclass(frozen=True)
class Floor:
    """The floor rectangle; its extent is also the world's extent for free-space queries.

    Attributes:
        size: (sx, sy) [m].
        origin: (x, y) of the corner with the smallest coordinates [m].
        material: appearance.
    """

    size: Point
    origin: Point = (0.0, 0.0)
    material: Material = Material(color=(0.55, 0.55, 0.55))


@dataclass(frozen=True)
class Wall:
    """A straight wall from ``start`` to ``end`` (its centre line), standing on the floor.

    Attributes:
        start: (x, y) [m].
        end: (x, y) [m].
        height: [m].
        thickness: [m].
        material: appearance.
    """

    start: Point
    end: Point
    height: float = DEFAULT_WALL_HEIGHT
    thickness: float = 0.1
    material: Material = Material()


@dataclass(frozen=True)
class Box:
    """An axis-aligned-then-yawed box.

    Attributes:
        center: (x, y) of the box centre [m].
        size: (sx, sy, sz) [m], before the yaw.
        yaw: rotation about z [rad], counter-clockwise.
        z: height of the box bottom above the floor [m].
        material: appearance.
    """

    center: Point
    size: tuple[float, float, float]
    yaw: float = 0.0
    z: float = 0.0
    material: Material = Material()


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder.

    Attributes:
        center: (x, y) [m].
        radius: [m].
        height: [m].
        z: height of the bottom above the floor [m].
        material: appearance.
    """

    center: Point
    radius: float
    height: float
    z: float = 0.0
    material: Material = Material()


@dataclass(frozen=True)
class Mesh:
    """A static OBJ mesh.

    Attributes:
        path: absolute path of the OBJ file.
        position: (x, y, z) of the mesh origin [m].
        yaw: rotation about z [rad].
        scale: (sx, sy, sz) scale factors of the mesh coordinates.
        collision: whether the robot collides with it (a concave triangle mesh).
        material: appearance; a texture uses the OBJ's own texture coordinates.
    """

    path: Path
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    collision: bool = True
    material: Material = Material()


@dataclass(frozen=True)
class Person:
    """A walking person: an upright cylinder moving along waypoints at a constant speed.

    Attributes:
        waypoints: ((x, y), ...) [m], at least two.
        speed: walking speed [m/s] (0 stands still at the first waypoint plus ``offset``).
        radius: [m].
        height: [m].
        mode: "loop" (back to the first waypoint and round again) or "pingpong" (there and
            back).
        offset: distance already walked along the path at time 0 [m].
        material: appearance.
    """

    waypoints: tuple[Point, ...]
    speed: float = 0.8
    radius: float = 0.22
    height: float = 1.7
    mode: str = "pingpong"
    offset: float = 0.0
    material: Material = Material(color=(0.8, 0.3, 0.2))


@dataclass(frozen=True)
class Light:
    """TinyRenderer lighting.

    Attributes:
        direction: (x, y, z) direction pointing from the scene towards the light.
        color: RGB in [0, 1].
        ambient: ambient coefficient.
        diffuse: diffuse coefficient.
        specular: specular coefficient.
    """

    direction: tuple[float, float, float] = (0.4, 0.3, 1.0)
    color: Color = (1.0, 1.0, 1.0)
    ambient: float = 0.6
    diffuse: float = 0.4
    specular: float = 0.05


@dataclass(frozen=True)
class WorldSpec:
    """Everything a world is made of.

    Attributes:
        name: short name.
        source: where it came from (a file path, or ``random:SEED``), for messages.
        floor: the floor; its rectangle bounds the free space.
        walls, boxes, cylinders, meshes: static geometry.
        people: moving people.
        light: lighting of the renders.
        start: default start pose (x [m], y [m], theta [rad]).
        places: named positions {name: (x, y)} [m] for routes.
        description: free text.
    """

    name: str
    source: str
    floor: Floor
    walls: tuple[Wall, ...] = ()
    boxes: tuple[Box, ...] = ()
    cylinders: tuple[Cylinder, ...] = ()
    meshes: tuple[Mesh, ...] = ()
    people: tuple[Person, ...] = ()
    light: Light = Light()
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    places: Mapping[str, Point] = field(default_factory=dict)
    description: str = ""


# --------------------------------------------------------------------------- parsing helpers

_REQUIRED = object()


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

    def _get(self, name: str, default: Any) -> Any:
        if name in self.table:
            return self.table[name]
        if default is _REQUIRED:
            raise self.error(name, "missing (required)")
        return default

    def number(
        self, name: str, default: Any = _REQUIRED, *, positive: bool = False, nonneg: bool = False
    ) -> float:
        value = self._get(name, default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.error(name, f"expected a finite number, got {value}")
        if positive and value <= 0:
            raise self.error(name, f"expected a number > 0, got {value}")
        if nonneg and value < 0:
            raise self.error(name, f"expected a number >= 0, got {value}")
        return value

    def integer(self, name: str, default: Any = _REQUIRED, *, minimum: int | None = None) -> int:
        value = self._get(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"expected an integer >= {minimum}, got {value}")
        return value

    def boolean(self, name: str, default: Any = _REQUIRED) -> bool:
        value = self._get(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def string(self, name: str, default: Any = _REQUIRED, *, choices: tuple = ()) -> str:
        value = self._get(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {value!r}")
        if choices and value not in choices:
            raise self.error(name, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def vector(
        self, name: str, n: int, default: Any = _REQUIRED, *, positive: bool = False
    ) -> tuple[float, ...]:
        value = self._get(name, default)
        return _vector(value, n, lambda msg: self.error(name, msg), positive=positive)

    def points(self, name: str, min_count: int) -> tuple[Point, ...]:
        value = self._get(name, _REQUIRED)
        if not isinstance(value, list) or len(value) < min_count:
            got = f"{len(value)}" if isinstance(value, list) else repr(value)
            raise self.error(
                name, f"expected a list of at least {min_count} [x, y] points, got {got}"
            )
        pts = []
        for i, item in enumerate(value, start=1):
            pts.append(_vector(item, 2, lambda msg, i=i: self.error(name, f"point {i}: {msg}")))
        return tuple(pts)  # type: ignore[arg-type]


def _vector(value: Any, n: int, error: Any, *, positive: bool = False) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise error(f"expected {n} numbers, got {value!r}")
    if len(value) != n:
        raise error(f"expected {n} numbers, got {len(value)}")
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in value):
        raise error(f"expected {n} numbers, got {value!r}")
    out = tuple(float(v) for v in value)
    if not all(math.isfinite(v) for v in out):
        raise error(f"expected finite numbers, got {value!r}")
    if positive and any(v <= 0 for v in out):
        raise error(f"expected numbers > 0, got {value!r}")
    return out


def _color(entry: _Entry, name: str, default: Color) -> Color:
    c = entry.vector(name, 3, list(default))
    if any(not 0.0 <= v <= 1.0 for v in c):
        raise entry.error(name, f"expected RGB values in [0, 1], got {list(c)}")
    return c  # type: ignore[return-value]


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
    scale = sub.number("scale", 1.0, positive=True)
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
            _vector(c, 3, lambda msg, i=i: sub.error("colors", f"colour {i}: {msg}"))
            for i, c in enumerate(raw, start=1)
        )
        if any(not 0.0 <= v <= 1.0 for c in colors for v in c):
            raise sub.error("colors", f"expected RGB values in [0, 1], got {raw!r}")
    return ProceduralTexture(
        kind=sub.string("procedural", choices=KINDS),
        seed=sub.integer("seed", 0),
        scale=scale,
        pixels=sub.integer("pixels", 256, minimum=16),
        colors=colors,  # type: ignore[arg-type]
    )


def _material(entry: _Entry, base_dir: Path, default_color: Color) -> Material:
    texture = _texture(entry, base_dir)
    color = _color(entry, "color", (1.0, 1.0, 1.0) if texture is not None else default_color)
    return Material(color=color, texture=texture)


def _entries(data: dict, key: str, label: str) -> list[tuple[str, Any]]:
    value = data.get(key, [])
    if not isinstance(value, list):
        raise WorldSpecError(f"{label}: [{key}]: expected an array of tables [[{key}]]")
    return [(f"{label}: [[{key}]] #{i}", table) for i, table in enumerate(value, start=1)]


# --------------------------------------------------------------------------- the parser

_TOP = (
    "name", "description", "wall_height", "start", "places", "floor", "light",
    "wall", "box", "cylinder", "mesh", "person",
)  # fmt: skip
_MAT = ("color", "texture")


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
    wall_height = top.number("wall_height", DEFAULT_WALL_HEIGHT, positive=True)

    floor_e = _Entry(f"{label}: [floor]", top._get("floor", _REQUIRED), ("size", "origin", *_MAT))
    floor = Floor(
        size=floor_e.vector("size", 2, positive=True),  # type: ignore[arg-type]
        origin=floor_e.vector("origin", 2, [0.0, 0.0]),  # type: ignore[arg-type]
        material=_material(floor_e, base_dir, (0.55, 0.55, 0.55)),
    )

    light = Light()
    if top.has("light"):
        le = _Entry(
            f"{label}: [light]",
            data["light"],
            ("direction", "color", "ambient", "diffuse", "specular"),
        )
        light = Light(
            direction=le.vector("direction", 3, list(light.direction)),  # type: ignore[arg-type]
            color=_color(le, "color", light.color),
            ambient=le.number("ambient", light.ambient, nonneg=True),
            diffuse=le.number("diffuse", light.diffuse, nonneg=True),
            specular=le.number("specular", light.specular, nonneg=True),
        )

    start = (floor.origin[0] + floor.size[0] / 2, floor.origin[1] + floor.size[1] / 2, 0.0)
    if top.has("start"):
        se = _Entry(f"{label}: [start]", data["start"], ("x", "y", "theta_deg"))
        start = (se.number("x"), se.number("y"), math.radians(se.number("theta_deg", 0.0)))

    places: dict[str, Point] = {}
    if top.has("places"):
        raw = data["places"]
        if not isinstance(raw, dict):
            raise WorldSpecError(f"{label}: [places]: expected a table of name = [x, y]")
        pe = _Entry(f"{label}: [places]", raw, tuple(raw))
        for name in pe.table:
            places[name] = pe.vector(name, 2)  # type: ignore[assignment]

    walls = []
    for where, table in _entries(data, "wall", label):
        e = _Entry(where, table, ("from", "to", "height", "thickness", *_MAT))
        start_pt, end_pt = e.vector("from", 2), e.vector("to", 2)
        if math.dist(start_pt, end_pt) < 1e-6:
            raise e.error("to", f"expected a wall of non-zero length, got from == to {end_pt}")
        walls.append(
            Wall(
                start=start_pt,  # type: ignore[arg-type]
                end=end_pt,  # type: ignore[arg-type]
                height=e.number("height", wall_height, positive=True),
                thickness=e.number("thickness", 0.1, positive=True),
                material=_material(e, base_dir, Wall.material.color),
            )
        )

    boxes = []
    for where, table in _entries(data, "box", label):
        e = _Entry(where, table, ("center", "size", "yaw_deg", "z", *_MAT))
        boxes.append(
            Box(
                center=e.vector("center", 2),  # type: ignore[arg-type]
                size=e.vector("size", 3, positive=True),  # type: ignore[arg-type]
                yaw=math.radians(e.number("yaw_deg", 0.0)),
                z=e.number("z", 0.0),
                material=_material(e, base_dir, Box.material.color),
            )
        )

    cylinders = []
    for where, table in _entries(data, "cylinder", label):
        e = _Entry(where, table, ("center", "radius", "height", "z", *_MAT))
        cylinders.append(
            Cylinder(
                center=e.vector("center", 2),  # type: ignore[arg-type]
                radius=e.number("radius", positive=True),
                height=e.number("height", positive=True),
                z=e.number("z", 0.0),
                material=_material(e, base_dir, Cylinder.material.color),
            )
        )

    meshes = []
    for where, table in _entries(data, "mesh", label):
        e = _Entry(where, table, ("file", "position", "yaw_deg", "scale", "collision", *_MAT))
        path = (base_dir / e.string("file")).resolve()
        if not path.is_file():
            raise e.error("file", f"mesh file not found: {path}")
        if path.suffix.lower() != ".obj":
            raise e.error("file", f"expected an .obj mesh file, got {path.name}")
        if e.has("scale") and not isinstance(e.table["scale"], list):
            s = e.number("scale", positive=True)
            scale = (s, s, s)
        else:
            scale = e.vector("scale", 3, [1.0, 1.0, 1.0], positive=True)
        meshes.append(
            Mesh(
                path=path,
                position=e.vector("position", 3),  # type: ignore[arg-type]
                yaw=math.radians(e.number("yaw_deg", 0.0)),
                scale=scale,  # type: ignore[arg-type]
                collision=e.boolean("collision", True),
                material=_material(e, base_dir, Mesh.material.color),
            )
        )

    people = []
    for where, table in _entries(data, "person", label):
        e = _Entry(
            where,
            table,
            ("waypoints", "speed", "radius", "height", "mode", "offset", *_MAT),
        )
        people.append(
            Person(
                waypoints=e.points("waypoints", 2),
                speed=e.number("speed", Person.speed, nonneg=True),
                radius=e.number("radius", Person.radius, positive=True),
                height=e.number("height", Person.height, positive=True),
                mode=e.string("mode", Person.mode, choices=PERSON_MODES),
                offset=e.number("offset", 0.0, nonneg=True),
                material=_material(e, base_dir, Person.material.color),
            )
        )

    return WorldSpec(
        name=top.string("name", Path(label).stem),
        source=label,
        floor=floor,
        walls=tuple(walls),
        boxes=tuple(boxes),
        cylinders=tuple(cylinders),
        meshes=tuple(meshes),
        people=tuple(people),
        light=light,
        start=start,
        places=places,
        description=top.string("description", ""),
    )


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
