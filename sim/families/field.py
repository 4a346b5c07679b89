"""Natural outdoor scenes: ``field:SEED`` -> a :class:`~sim.spec.WorldSpec`.

An open field (a textured ground, no walls) with patches of grass tussocks and bushes the robot
sees and drives through (:class:`~sim.spec.Scatter`, no collision), rocks and tree trunks it must
avoid (solid :class:`~sim.spec.Blob` rocks and :class:`~sim.spec.Cylinder` trunks, in the
free-space grid; the canopies are blobs without collision, above the robot), and a distant
skyline of hills and a tree line (:class:`~sim.spec.Sky`). One or two tracks cross the field and
are kept clear of grass and rocks, as paths through real fields are. Each rock and tree is kept
only if the free space, inflated by the robot radius, stays one component. The same seed
gives the same spec.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim.families.common import FreeSpace, check_pairs, check_seed, compass_places
from sim.nature import MAX_BLADES, backdrop_reach
from sim.spec import (
    Blob,
    Cylinder,
    Floor,
    Light,
    Material,
    ProceduralTexture,
    Scatter,
    Sky,
    WorldSpec,
)
from topo_nav.checks import Range

#: The camera's default far plane [m] (sim.camera.CameraParams.far): the skyline stays inside.
FAR = 60.0


@dataclass(frozen=True)
class FieldParams:
    """Knobs of the field generator (lengths [m], each a (min, max) range drawn from).

    Attributes:
        size: side of the (square-ish) field.
        grass_patches: number of grass patches.
        patch_radius: radius of a grass patch.
        density: tussocks per square metre of a patch.
        bushes: number of bush clumps (1 to 3 bushes each).
        rocks: number of rocks tried.
        trees: number of trees tried.
        tracks: number of clear tracks across the field.
    """

    size: tuple[float, float] = (16.0, 26.0)
    grass_patches: tuple[int, int] = (8, 14)
    patch_radius: tuple[float, float] = (0.8, 2.6)
    density: tuple[float, float] = (4.0, 8.0)
    bushes: tuple[int, int] = (3, 7)
    rocks: tuple[int, int] = (4, 10)
    trees: tuple[int, int] = (3, 7)
    tracks: tuple[int, int] = (1, 2)

    def __post_init__(self) -> None:
        n = Range(0, 100, integer=True)
        check_pairs(self, size=Range(6.0, 60.0), patch_radius=Range(0.2, 10.0, lo_open=True),
                    density=Range(0.0, 20.0), grass_patches=n, bushes=n, rocks=n, trees=n,
                    tracks=Range(0, 4, integer=True))  # fmt: skip


def _dist_to_segment(pt, a, b) -> float:
    p, a, b = (np.asarray(v, float) for v in (pt, a, b))
    d = b - a
    t = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d)))


def field_world_spec(seed: int, params: FieldParams = FieldParams()) -> WorldSpec:
    """A natural outdoor scene whose free space (inflated by the robot radius) is connected.

    Args:
        seed: the seed (an integer >= 0); the same seed gives the same spec.
        params: layout knobs.

    Returns:
        The spec, named ``field:SEED``, with places ``sw``, ``s``, ..., ``centre``, ..., ``ne``
        (free cells nearest a 3 x 3 grid over the field) and a random free start pose.

    Raises:
        InputError: a seed that is not an integer >= 0.
    """
    seed = check_seed("field", seed)
    rng = np.random.default_rng(seed)
    label = f"field:{seed}"
    sx, sy = (float(rng.uniform(*params.size)) for _ in range(2))
    uni = lambda lo_hi: float(rng.uniform(*lo_hi))  # noqa: E731
    count = lambda lo_hi: int(rng.integers(lo_hi[0], lo_hi[1] + 1))  # noqa: E731

    soil = np.array([0.36, 0.42, 0.22]) + rng.uniform(-0.05, 0.05, 3)
    ground_tex = ProceduralTexture("mottle", int(rng.integers(1 << 30)), uni((2.0, 3.0)), 256,
                                   (tuple(soil), tuple(soil * 0.55)))  # type: ignore[arg-type]
    floor = Floor(size=(sx, sy), material=Material((1.0, 1.0, 1.0), ground_tex))

    # tracks: straight lines from one side of the field to another, kept clear
    tracks = []
    for _ in range(count(params.tracks)):
        a = (0.0, uni((0.2, 0.8)) * sy) if rng.random() < 0.5 else (uni((0.2, 0.8)) * sx, 0.0)
        b = (sx, uni((0.2, 0.8)) * sy) if a[0] == 0.0 else (uni((0.2, 0.8)) * sx, sy)
        tracks.append((a, b))

    def off_tracks(pt, clearance: float) -> bool:
        return all(_dist_to_segment(pt, a, b) > clearance for a, b in tracks)

    def green(shade: float) -> ProceduralTexture:
        base = np.array([0.4, 0.6, 0.2]) * shade + rng.uniform(-0.06, 0.06, 3)
        return ProceduralTexture("noise", int(rng.integers(1 << 30)), 1.0, 64,
                                 (tuple(np.clip(base, 0, 1)), tuple(np.clip(base * 0.45, 0, 1))))

    scatter: list[Scatter] = []
    for _ in range(20 * params.grass_patches[1]):
        if len(scatter) >= count(params.grass_patches):
            break
        r = uni(params.patch_radius)
        c = (uni((0.0, sx)), uni((0.0, sy)))
        if not off_tracks(c, r + 0.6):
            continue
        blades = int(rng.integers(6, 11))
        n = min(int(math.pi * r * r * uni(params.density)), MAX_BLADES // blades)
        if n < 1:
            continue
        lo = uni((0.2, 0.35))
        scatter.append(Scatter("grass", int(rng.integers(1 << 30)), c, r, n,
                               height=(lo, lo + uni((0.15, 0.35))), spread=(0.08, 0.2),
                               blades=blades, material=Material((1.0, 1.0, 1.0), green(1.0))))
    for _ in range(count(params.bushes)):
        c = (uni((0.5, sx - 0.5)), uni((0.5, sy - 0.5)))
        if not off_tracks(c, 1.5):
            continue
        h = uni((0.5, 1.1))
        scatter.append(Scatter("bush", int(rng.integers(1 << 30)), c, uni((0.2, 0.8)),
                               int(rng.integers(1, 4)), height=(0.7 * h, h),
                               spread=(0.35, 0.6), blades=int(rng.integers(90, 160)),
                               material=Material((1.0, 1.0, 1.0), green(0.8))))

    spec = WorldSpec(name=label, source=label, floor=floor, scatter=tuple(scatter))
    rock_tex = [ProceduralTexture("noise", int(rng.integers(1 << 30)), 0.8, 128,
                                  (tuple(g), tuple(g * 0.5)))
                for g in (np.array([0.55, 0.53, 0.5]) + rng.uniform(-0.08, 0.08, (2, 3)))]
    bark = ProceduralTexture("stripes", int(rng.integers(1 << 30)), 0.6, 64,
                             ((0.36, 0.27, 0.18), (0.2, 0.15, 0.1)))
    blobs: list[Blob] = []
    trunks: list[Cylinder] = []
    for _ in range(count(params.rocks)):
        size = (uni((0.4, 1.3)), uni((0.4, 1.3)), uni((0.3, 0.9)))
        c = (uni((1.0, sx - 1.0)), uni((1.0, sy - 1.0)))
        if not off_tracks(c, max(size) / 2 + 0.9):
            continue
        rock = Blob(c, size, int(rng.integers(1 << 30)), z=-0.15 * size[2],
                    yaw=uni((0.0, 2 * math.pi)), roughness=uni((0.1, 0.3)),
                    material=Material((1.0, 1.0, 1.0), rock_tex[int(rng.integers(2))]))
        trial = replace(spec, blobs=(*blobs, rock), cylinders=tuple(trunks))
        if FreeSpace.of(trial).connected():
            blobs.append(rock)
    canopies: list[Blob] = []
    for _ in range(count(params.trees)):
        c = (uni((1.0, sx - 1.0)), uni((1.0, sy - 1.0)))
        if not off_tracks(c, 1.2):
            continue
        height = uni((2.2, 3.5))
        trunk = Cylinder(c, uni((0.12, 0.25)), height, material=Material((1.0, 1.0, 1.0), bark))
        trial = replace(spec, blobs=tuple(blobs), cylinders=(*trunks, trunk))
        if not FreeSpace.of(trial).connected():
            continue
        trunks.append(trunk)
        w = uni((1.8, 3.4))
        canopies.append(Blob(c, (w, w * uni((0.8, 1.0)), uni((1.4, 2.4))),
                             int(rng.integers(1 << 30)), z=0.6 * height,
                             yaw=uni((0.0, 2 * math.pi)), roughness=uni((0.2, 0.35)),
                             collision=False, material=Material((1.0, 1.0, 1.0), green(0.7))))
    spec = replace(spec, blobs=(*blobs, *canopies), cylinders=tuple(trunks))

    hill = float(rng.uniform(3.0, 8.0))
    sky = Sky(seed=int(rng.integers(1 << 30)), radius=max(sx, sy) / 2 + uni((10.0, 16.0)),
              hill_height=hill, trees=int(rng.integers(40, 90)),
              hill_color=tuple(np.clip(np.array([0.42, 0.5, 0.35]) + rng.uniform(-0.06, 0.06, 3),
                                       0, 1)))  # type: ignore[arg-type]  # fmt: skip
    excess = backdrop_reach(sky, floor) - 0.95 * FAR
    if excess > 0:
        sky = replace(sky, radius=sky.radius - excess)
    el, az = math.radians(uni((35.0, 65.0))), uni((0.0, 2 * math.pi))
    light = Light(direction=(math.cos(el) * math.cos(az), math.cos(el) * math.sin(az),
                             math.sin(el)),
                  ambient=uni((0.5, 0.6)), diffuse=uni((0.45, 0.55)), specular=0.02)  # fmt: skip

    free = FreeSpace.of(spec)
    places = compass_places(free, (0.0, 0.0, sx, sy), 1.5)
    start = (*free.random_free(rng), uni((-math.pi, math.pi)))
    return replace(
        spec, sky=sky, light=light, places=places, start=start,  # type: ignore[arg-type]
        description=(f"field {sx:.0f} m x {sy:.0f} m: {len(scatter)} grass and bush patches, "
                     f"{len(blobs)} rocks, {len(trunks)} trees, {len(tracks)} tracks"),
    )  # fmt: skip
