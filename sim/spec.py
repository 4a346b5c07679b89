"""World spec values: frozen dataclasses describing a world, with no PyBullet and no file format.

A :class:`WorldSpec` is a plain description of a world -- floor, walls, boxes, cylinders,
meshes, people, lighting, a start pose and named places. World files (:mod:`sim.worldfile`), the
bundled worlds and the random generator (:mod:`sim.generate`) all produce one;
:class:`sim.world.World` builds the PyBullet scene from it.

Conventions: lengths in metres, world frame x/y on the floor and z up, the floor top at z = 0;
angles in radians. :data:`LIGHTING_PRESETS` and :func:`parse_lighting` change a :class:`Light`
(``record grid --lighting``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from topo_nav.checks import NON_NEGATIVE, Range, check_value
from topo_nav.errors import InputError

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


SCATTER_KINDS = ("grass", "bush")


@dataclass(frozen=True)
class Scatter:
    """A patch of vegetation generated from a seed (:func:`sim.nature.scatter_mesh`).

    Tussocks of grass blades or leafy bushes: thin double-sided triangles, all of one patch
    merged into one mesh body. Seen, not solid: no collision, not in the free-space grid.

    Attributes:
        kind: "grass" (tussocks of narrow upright blades) or "bush" (clumps of wide leaves).
        seed: layout seed (positions, blade shapes, colours).
        center: (x, y) centre of the disc-shaped patch [m].
        radius: radius of the patch [m]; the tussock centres are uniform in it.
        count: number of tussocks (or bushes).
        height: (min, max) height of a tussock [m].
        spread: (min, max) radius of one tussock [m].
        blades: blades (leaves) per tussock.
        material: colour, and a texture each blade samples one colour of.
    """

    kind: str
    seed: int
    center: Point
    radius: float
    count: int
    height: tuple[float, float] = (0.25, 0.6)
    spread: tuple[float, float] = (0.08, 0.2)
    blades: int = 10
    material: Material = Material(color=(0.35, 0.55, 0.2))


@dataclass(frozen=True)
class Blob:
    """A lumpy closed shape generated from a seed (:func:`sim.nature.blob_mesh`): a rock, a
    tree's canopy, a hedge.

    Attributes:
        center: (x, y) [m].
        size: (sx, sy, sz) extent before the lumps and the yaw [m].
        seed: shape seed.
        z: height of the bottom above the ground [m] (negative: partly buried).
        yaw: rotation about z [rad].
        roughness: relative size of the lumps, 0 (an ellipsoid) to 0.5.
        collision: whether it is solid (its convex hull); a solid blob whose bottom is below
            :data:`sim.grid.CLEARANCE` is an obstacle of the free-space grid.
        material: appearance.
    """

    center: Point
    size: tuple[float, float, float]
    seed: int = 0
    z: float = 0.0
    yaw: float = 0.0
    roughness: float = 0.25
    collision: bool = True
    material: Material = Material(color=(0.5, 0.48, 0.45))


@dataclass(frozen=True)
class Sky:
    """A distant skyline round the world (:func:`sim.nature.skyline_meshes`): the ground (in the
    floor's material) out to a ring of hills, a tree line in front of them and a sky-coloured
    backdrop. Visual only.

    Attributes:
        seed: shape seed (hill profile, tree positions and sizes).
        radius: distance of the hills from the floor's centre [m]; keep ``radius`` plus half
            the floor's diagonal within the camera's far plane.
        hill_height: highest hill top above the ground [m].
        trees: number of trees in the tree line.
        tree_height: (min, max) height of a tree [m].
        hill_color, tree_color: RGB in [0, 1].
        sky_color: RGB in [0, 1] of the backdrop, or None for none (TinyRenderer's white).
    """

    seed: int = 0
    radius: float = 30.0
    hill_height: float = 5.0
    trees: int = 60
    tree_height: tuple[float, float] = (3.0, 7.0)
    hill_color: Color = (0.42, 0.5, 0.35)
    tree_color: Color = (0.16, 0.3, 0.14)
    sky_color: Color | None = (0.72, 0.82, 0.95)


@dataclass(frozen=True)
class WorldSpec:
    """Everything a world is made of.

    Attributes:
        name: short name.
        source: where it came from (a file path, or ``random:SEED``), for messages.
        floor: the floor; its rectangle bounds the free space.
        walls, boxes, cylinders, meshes: static geometry.
        scatter: vegetation patches (seen, not solid).
        blobs: rocks, canopies (solid or not).
        sky: a distant skyline, or None.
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
    scatter: tuple[Scatter, ...] = ()
    blobs: tuple[Blob, ...] = ()
    sky: Sky | None = None
    people: tuple[Person, ...] = ()
    light: Light = Light()
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    places: Mapping[str, Point] = field(default_factory=dict)
    description: str = ""


# --------------------------------------------------------------------------- lighting changes

LIGHTING_PRESETS: dict[str, dict[str, Any]] = {
    "dim": {"ambient": 0.35, "diffuse": 0.3},
    "bright": {"ambient": 0.8, "diffuse": 0.5},
    "side": {"direction": (1.0, -0.6, 0.25)},
    "warm": {"color": (1.0, 0.82, 0.6)},
    # sun low from the side: grazing light, strong against the shade, warm
    "low_sun": {"direction": (1.0, 0.35, 0.18), "ambient": 0.32, "diffuse": 0.85,
                "color": (1.0, 0.8, 0.55)},
    # after sunset: dark, little contrast, a cool tint
    "dusk": {"ambient": 0.22, "diffuse": 0.15, "specular": 0.0, "color": (0.7, 0.75, 1.0)},
}
"""Named lighting changes: fields of :class:`Light` replaced in the world's light."""

_UNIT = Range(0.0, 1.0)
_LIGHT_NUMBERS = ("ambient", "diffuse", "specular")
_LIGHT_VECTORS = ("direction", "color")


def parse_lighting(text: str | Light, base: Light) -> Light:
    """A changed light from a spec string.

    Args:
        text: comma-separated tokens, each a preset of :data:`LIGHTING_PRESETS` (``dim``,
            ``bright``, ``side``, ``warm``) or ``field=value`` with field ``ambient``,
            ``diffuse``, ``specular`` (a number >= 0) or ``direction`` (three numbers, not all
            zero), ``color`` (three numbers in [0, 1]) joined by ``:``, e.g.
            ``"dim,direction=1:0:0.3"``; or a :class:`Light` as it is.
        base: the light the changes apply to (the world's).

    Raises:
        InputError: an unknown preset or field, or a malformed or out-of-range value (the
            message names the field).
    """
    if isinstance(text, Light):
        return text
    changes: dict[str, Any] = {}
    for token in (t.strip() for t in str(text).split(",")):
        if not token:
            continue
        if "=" not in token:
            if token not in LIGHTING_PRESETS:
                raise InputError(
                    f"expected a lighting preset ({', '.join(LIGHTING_PRESETS)}) or field=value, "
                    f"got {token!r}"
                )
            changes.update(LIGHTING_PRESETS[token])
            continue
        key, value = (s.strip() for s in token.split("=", 1))
        if key not in _LIGHT_NUMBERS + _LIGHT_VECTORS:
            raise InputError(
                f"expected a lighting field {', '.join(_LIGHT_NUMBERS + _LIGHT_VECTORS)}, "
                f"got {key!r}"
            )
        try:
            numbers = tuple(float(v) for v in value.split(":"))
        except ValueError:
            numbers = ()
        if len(numbers) != (1 if key in _LIGHT_NUMBERS else 3):
            raise InputError(f"expected lighting {key}=<number> or {key}=<x:y:z>, got {token!r}")
        for v in numbers:
            check_value(f"lighting {key}", v, _UNIT if key == "color" else _light_range(key))
        if key == "direction" and not any(numbers):
            raise InputError(f"expected a lighting direction other than 0:0:0, got {token!r}")
        changes[key] = numbers[0] if key in _LIGHT_NUMBERS else numbers
    if not changes:
        raise InputError(f"expected a lighting change, got {text!r}")
    return dataclasses.replace(base, **changes)


def _light_range(key: str) -> Range:
    return Range() if key == "direction" else NON_NEGATIVE
