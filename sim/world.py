"""A PyBullet world built from a :class:`~sim.worldfile.WorldSpec`; it owns its client.

``World.from_spec(spec)`` takes a bundled world's name (``office``, ``corridor_loop``,
``two_rooms``, ``field``, ``warehouse``, ``plain``), a path to a TOML world file, or a generated
family's ``NAME:SEED`` (``random``, ``field``, ``warehouse``, ``plain``: :mod:`sim.catalog`).
Vegetation patches, blobs and the skyline are built from :mod:`sim.nature`. Each World connects
its own ``pybullet.DIRECT`` client (several can live in one process), passes ``physicsClientId``
on every call, and disconnects in :meth:`World.close` (or at the end of a ``with`` block).

Time: the world advances in fixed physics steps of ``time_step`` (default 1/240 s). People are
placed kinematically at every step from the pure function :func:`sim.people.person_pose`, so a
world's state is a deterministic function of its spec and the sequence of calls.

Free space: the static obstacles are rasterised on a grid (``grid_resolution``) over the floor,
inflated by ``robot_radius`` (plus half a cell), and the largest 4-connected free component is
the reachable space that :meth:`World.free_positions` and :meth:`World.random_route` draw from.
People are not in the grid.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import tempfile
import weakref
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from sim import grid as gridlib
from sim._bullet import p
from sim.camera import CameraParams, PanoramaCamera
from sim.catalog import WORLDS_DIR, bundled_worlds, resolve_spec  # noqa: F401 (re-exported)
from sim.nature import blob_mesh, blob_points, scatter_mesh, skyline_meshes
from sim.people import person_pose, step_aside
from sim.shapes import TriMesh, box_mesh, cylinder_mesh, floor_mesh
from sim.textures import procedural_texture
from sim.worldfile import (
    ImageTexture,
    Material,
    ProceduralTexture,
    Texture,
    WorldSpec,
)
from topo_nav.checks import NON_NEGATIVE, POSITIVE, Range, check_value
from topo_nav.errors import InputError, WorldSpecError
from topo_nav.homing.panorama import make_ring_tables, remap_to_ring

#: Lateral friction of the floor (Bullet multiplies the two bodies' coefficients).
FLOOR_FRICTION = 1.0

#: Extra clearance [m] planned paths keep from obstacles where the free space allows.
PATH_MARGIN = 0.2

#: Gap [m] a walking person keeps from a robot's footprint when stepping round it.
PERSON_GAP = 0.15

#: Most random positions one call draws, and most waypoints of a random route.
MAX_POINTS = 1_000_000
MAX_WAYPOINTS = 1000
_WAYPOINTS = Range(2, MAX_WAYPOINTS, integer=True)


def _rgba(material: Material) -> list[float]:
    return [*material.color, 1.0]


def _tile(texture: Texture | None) -> tuple[float, bool]:
    if texture is None:
        return 1.0, False
    return texture.scale, isinstance(texture, ImageTexture) and texture.fit


class World:
    """A simulated indoor world with its own PyBullet client.

    Args:
        spec: what to build.
        camera: default panoramic camera of :meth:`render_panorama`. The floor mesh is cut
            finely enough for it; a camera mounted lower or looking further down than this
            one may show dark wedges on the floor right below it.
        robot_radius: radius the free-space grid is inflated by [m].
        grid_resolution: free-space grid cell [m].
        time_step: physics step [s].

    Attributes:
        spec: the spec it was built from.
        body_ids: {"floor" | "wall" | "box" | "cylinder" | "mesh" | "scatter" | "blob" | "sky"
            | "person": [body ids]}.
    """

    def __init__(
        self,
        spec: WorldSpec,
        *,
        camera: CameraParams | None = None,
        robot_radius: float = 0.25,
        grid_resolution: float = 0.05,
        time_step: float = 1.0 / 240.0,
    ) -> None:
        check_value("World robot_radius [m]", robot_radius, NON_NEGATIVE)
        check_value("World time_step [s]", time_step, POSITIVE)
        gridlib.grid_shape(spec, grid_resolution)  # too large a grid fails before PyBullet
        self.spec = spec
        self.camera = camera or CameraParams()
        self.robot_radius = float(robot_radius)
        self.time_step = float(time_step)
        self._cameras: dict[CameraParams, PanoramaCamera] = {}
        self._ring_tables: dict = {}
        self._textures: dict[Texture, int] = {}
        self._t0 = 0.0
        self._steps = 0
        self._requested = 0.0
        self.body_ids: dict[str, list[int]] = {
            k: [] for k in ("floor", "wall", "box", "cylinder", "mesh", "scatter", "blob", "sky",
                            "person")
        }
        self._robots: dict[int, float] = {}  # body id -> footprint radius, people step aside
        self._tmp = tempfile.TemporaryDirectory(prefix="topo_nav_world_")
        self._client = p.connect(p.DIRECT)
        self._finalizer = weakref.finalize(self, _shutdown, self._client, self._tmp)
        try:
            p.setGravity(0, 0, -9.81, physicsClientId=self._client)
            p.setTimeStep(self.time_step, physicsClientId=self._client)
            self._build()
        except BaseException:
            self.close()
            raise
        self.occupancy = gridlib.rasterize(spec, grid_resolution)
        self.grid = gridlib.inflate(self.occupancy, self.robot_radius + grid_resolution / 2)
        free = ~self.grid.occupied
        n, labels = gridlib.components(free)
        if n == 0:
            self._reachable = np.zeros_like(free)
        else:
            sizes = np.bincount(labels.ravel())[1:]
            self._reachable = labels == (1 + int(np.argmax(sizes)))
        self.set_time(0.0)

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_spec(cls, spec: str | Path | WorldSpec, *, seed: int | None = None, **kwargs) -> World:
        """Build a world from a bundled name, a world-file path or ``NAME:SEED`` (``random``,
        ``field``, ``warehouse``, ``plain``).

        Args:
            spec: see :func:`resolve_spec`.
            seed: the seed of ``random`` (only random worlds take one).
            **kwargs: passed to :class:`World` (camera, robot_radius, ...).
        """
        return cls(resolve_spec(spec, seed=seed), **kwargs)

    def _texture_id(self, texture: Texture) -> int:
        if texture in self._textures:
            return self._textures[texture]
        if isinstance(texture, ProceduralTexture):
            rgb = procedural_texture(
                texture.kind, texture.seed, pixels=texture.pixels, colors=texture.colors
            )
            path = Path(self._tmp.name) / f"tex{len(self._textures):04d}.png"
            cv2.imwrite(str(path), rgb[:, :, ::-1])
        else:
            path = texture.path
        try:
            tid = p.loadTexture(str(path), physicsClientId=self._client)
        except p.error:
            tid = -1
        if tid < 0:
            raise WorldSpecError(f"{self.spec.source}: cannot load texture image {path}")
        self._textures[texture] = tid
        return tid

    def _body(
        self,
        kind: str,
        collision: int,
        visual: int,
        position,
        yaw: float,
        material: Material,
    ) -> int:
        c = self._client
        body = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=list(position),
            baseOrientation=p.getQuaternionFromEuler((0.0, 0.0, yaw)),
            physicsClientId=c,
        )
        if material.texture is not None:
            p.changeVisualShape(
                body, -1, textureUniqueId=self._texture_id(material.texture), physicsClientId=c
            )
        self.body_ids[kind].append(body)
        return body

    def _mesh_visual(self, mesh: TriMesh, material: Material) -> int:
        return p.createVisualShape(
            p.GEOM_MESH, rgbaColor=_rgba(material), physicsClientId=self._client,
            **mesh.as_pybullet(),
        )  # fmt: skip

    def _build(self) -> None:
        c, spec = self._client, self.spec
        fl = spec.floor
        tile, fit = _tile(fl.material.texture)
        col = p.createCollisionShape(
            p.GEOM_BOX,
            halfExtents=[fl.size[0] / 2, fl.size[1] / 2, 0.05],
            collisionFramePosition=[fl.size[0] / 2, fl.size[1] / 2, -0.05],
            physicsClientId=c,
        )
        # Floor triangles under the camera that cross its image plane are shaded wrongly by
        # TinyRenderer; cells small enough keep them below the camera's lowest elevation.
        reach = self.camera.mount_height / math.tan(math.radians(-self.camera.elevation_min_deg))
        cell = min(0.5, 0.9 * reach / math.sqrt(2)) if self.camera.elevation_min_deg < 0 else 0.5
        vis = self._mesh_visual(floor_mesh(fl.size, tile, fit, cell=cell), fl.material)
        self.floor_id = self._body("floor", col, vis, (*fl.origin, 0.0), 0.0, fl.material)
        p.changeDynamics(self.floor_id, -1, lateralFriction=FLOOR_FRICTION, physicsClientId=c)

        for w in spec.walls:
            a, b = np.asarray(w.start), np.asarray(w.end)
            length = float(np.linalg.norm(b - a)) + w.thickness  # overlap at the corners
            yaw = math.atan2(b[1] - a[1], b[0] - a[0])
            size = (length, w.thickness, w.height)
            col = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[s / 2 for s in size], physicsClientId=c
            )
            vis = self._mesh_visual(box_mesh(size, *_tile(w.material.texture)), w.material)
            mid = (a + b) / 2
            self._body("wall", col, vis, (mid[0], mid[1], w.height / 2), yaw, w.material)

        for bx in spec.boxes:
            col = p.createCollisionShape(
                p.GEOM_BOX, halfExtents=[s / 2 for s in bx.size], physicsClientId=c
            )
            vis = self._mesh_visual(box_mesh(bx.size, *_tile(bx.material.texture)), bx.material)
            pos = (bx.center[0], bx.center[1], bx.z + bx.size[2] / 2)
            self._body("box", col, vis, pos, bx.yaw, bx.material)

        for cy in spec.cylinders:
            col = p.createCollisionShape(
                p.GEOM_CYLINDER, radius=cy.radius, height=cy.height, physicsClientId=c
            )
            mesh = cylinder_mesh(cy.radius, cy.height, *_tile(cy.material.texture))
            vis = self._mesh_visual(mesh, cy.material)
            pos = (cy.center[0], cy.center[1], cy.z + cy.height / 2)
            self._body("cylinder", col, vis, pos, 0.0, cy.material)

        for m in spec.meshes:
            try:
                vis = p.createVisualShape(
                    p.GEOM_MESH, fileName=str(m.path), meshScale=list(m.scale),
                    rgbaColor=_rgba(m.material), physicsClientId=c,
                )  # fmt: skip
                col = -1
                if m.collision:
                    col = p.createCollisionShape(
                        p.GEOM_MESH, fileName=str(m.path), meshScale=list(m.scale),
                        flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=c,
                    )  # fmt: skip
            except p.error as exc:
                raise WorldSpecError(f"{spec.source}: cannot load mesh {m.path}: {exc}") from None
            if vis < 0 or (m.collision and col < 0):
                raise WorldSpecError(f"{spec.source}: cannot load mesh {m.path}")
            self._body("mesh", col, vis, m.position, m.yaw, m.material)

        self._build_nature()

        for person in spec.people:
            col = p.createCollisionShape(
                p.GEOM_CYLINDER, radius=person.radius, height=person.height, physicsClientId=c
            )
            mesh = cylinder_mesh(person.radius, person.height, *_tile(person.material.texture))
            vis = self._mesh_visual(mesh, person.material)
            x, y = person.waypoints[0]
            self._body("person", col, vis, (x, y, person.height / 2), 0.0, person.material)

    def _build_nature(self) -> None:
        """Vegetation patches (no collision), blobs (a convex hull when solid), the skyline."""
        c, spec = self._client, self.spec
        for s in spec.scatter:
            vis = self._mesh_visual(scatter_mesh(s), s.material)
            self._body("scatter", -1, vis, (0.0, 0.0, 0.0), 0.0, s.material)
        for b in spec.blobs:
            col = -1
            if b.collision:
                col = p.createCollisionShape(
                    p.GEOM_MESH, vertices=blob_points(b).tolist(), physicsClientId=c
                )
            vis = self._mesh_visual(blob_mesh(b, _tile(b.material.texture)[0]), b.material)
            self._body("blob", col, vis, (*b.center, b.z), b.yaw, b.material)
        if spec.sky is not None:
            sky = spec.sky
            colors = {"hills": sky.hill_color, "trees": sky.tree_color, "backdrop": sky.sky_color}
            tile = _tile(spec.floor.material.texture)[0]
            for part, mesh in skyline_meshes(sky, spec.floor, tile).items():
                if part == "ground":
                    material = spec.floor.material
                elif part == "hills":  # textured: features on the horizon
                    dark = tuple(0.6 * v for v in sky.hill_color)
                    texture = ProceduralTexture("mottle", sky.seed, 1.0, 256,
                                                (sky.hill_color, dark))
                    material = Material((1.0, 1.0, 1.0), texture)  # type: ignore[arg-type]
                else:
                    material = Material(colors[part])  # type: ignore[arg-type]
                vis = self._mesh_visual(mesh, material)
                self._body("sky", -1, vis, (0.0, 0.0, 0.0), 0.0, material)

    # ------------------------------------------------------------------ lifetime

    @property
    def client(self) -> int:
        """The PyBullet physics client id of this world."""
        if not self._finalizer.alive:
            raise InputError("this World is closed")
        return self._client

    @property
    def closed(self) -> bool:
        return not self._finalizer.alive

    def close(self) -> None:
        """Disconnect the PyBullet client and delete the generated textures (idempotent)."""
        self._finalizer()

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ time

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self._t0 + self._steps * self.time_step

    def set_time(self, t: float) -> None:
        """Jump to time ``t`` [s]: people move to where they are then; no physics runs."""
        if not math.isfinite(t):
            raise InputError(f"expected a finite time [s], got {t}")
        self._t0, self._steps, self._requested = float(t), 0, float(t)
        self._place_people(self._t0)

    def step(self, dt: float, on_substep: Callable[[], None] | None = None) -> None:
        """Advance ``dt`` [s] in fixed physics steps, moving the people at every step.

        The number of physics steps is chosen so that the world's time stays within half a
        step of the total time requested, whatever the sequence of ``dt``.

        Args:
            dt: duration [s], >= 0.
            on_substep: called after every physics step (a robot reads its sensors there).
        """
        if not (math.isfinite(dt) and dt >= 0):
            raise InputError(f"expected a duration dt >= 0 [s], got {dt}")
        self._requested += dt
        n_total = round((self._requested - self._t0) / self.time_step)
        c = self.client
        while self._steps < n_total:
            self._steps += 1
            self._place_people(self.time)
            p.stepSimulation(physicsClientId=c)
            if on_substep is not None:
                on_substep()

    def add_robot(self, body: int, radius: float) -> None:
        """Tell the people about a robot (``body``, footprint ``radius`` [m]): they step aside
        around it, as pedestrians do, instead of walking into it."""
        self._robots[body] = float(radius)

    def _robot_discs(self) -> list[tuple[float, float, float]]:
        discs = []
        for body, radius in list(self._robots.items()):
            try:
                pos, _ = p.getBasePositionAndOrientation(body, physicsClientId=self._client)
            except p.error:  # the body was removed
                del self._robots[body]
                continue
            discs.append((pos[0], pos[1], radius))
        return discs

    def _place_people(self, t: float) -> None:
        robots = self._robot_discs() if self.spec.people else []
        for body, person in zip(self.body_ids["person"], self.spec.people, strict=True):
            x, y, yaw = person_pose(
                person.waypoints, person.speed, t, mode=person.mode, offset=person.offset
            )
            for rx, ry, radius in robots:
                x, y = step_aside(x, y, yaw, (rx, ry), person.radius + radius + PERSON_GAP)
            p.resetBasePositionAndOrientation(
                body, (x, y, person.height / 2), p.getQuaternionFromEuler((0.0, 0.0, yaw)),
                physicsClientId=self._client,
            )  # fmt: skip

    # ------------------------------------------------------------------ rendering

    def panorama_camera(self, camera: CameraParams | None = None) -> PanoramaCamera:
        """The (cached) renderer of ``camera`` (default: the world's camera)."""
        params = camera or self.camera
        if params not in self._cameras:
            self._cameras[params] = PanoramaCamera(params)
        return self._cameras[params]

    def render_panorama(
        self, x: float, y: float, theta: float, *, camera: CameraParams | None = None
    ) -> NDArray[np.uint8]:
        """Panorama seen from (x [m], y [m], heading theta [rad]) at the camera's mount height.

        Returns:
            (H, W, 3) uint8 RGB in the project's panorama convention.
        """
        if not all(math.isfinite(v) for v in (x, y, theta)):
            raise InputError(f"expected a finite pose (x, y, theta), got {(x, y, theta)}")
        return self.panorama_camera(camera).render(self.client, x, y, theta, self.spec.light)

    def render_ring(
        self,
        x: float,
        y: float,
        theta: float,
        model,
        image_size: tuple[int, int],
        *,
        camera: CameraParams | None = None,
    ) -> NDArray[np.uint8]:
        """The raw ring image a catadioptric camera with ``model`` would see from the pose.

        The panorama is rendered and drawn onto the annulus of a
        :class:`topo_nav.homing.panorama.RingModel` (tables built once per model, size and
        camera), so
        ``topo_nav.homing.panorama.unwrap`` can be exercised end to end.

        Args:
            x, y, theta: pose [m, m, rad].
            model: a ``topo_nav.homing.panorama.RingModel``.
            image_size: (rows, cols) of the ring image [px].
            camera: panorama camera (default: the world's).

        Returns:
            (rows, cols, 3) uint8 ring image.
        """
        params = camera or self.camera
        key = (model, params, tuple(image_size))
        if key not in self._ring_tables:
            self._ring_tables[key] = make_ring_tables(
                model, params.width, params.height, tuple(image_size)
            )
        pano = self.render_panorama(x, y, theta, camera=params)
        return remap_to_ring(pano, self._ring_tables[key])

    # ------------------------------------------------------------------ free space

    def is_free(self, x: float, y: float) -> bool:
        """True when a robot of ``robot_radius`` centred at (x, y) [m] touches no static obstacle
        (according to the inflated grid) and stands on the floor."""
        return bool(self.grid.free_at([[x, y]])[0])

    def is_reachable(self, x: float, y: float) -> bool:
        """True when (x, y) [m] is free and in the world's main connected free space."""
        i, j, inside = self.grid.cells([[x, y]])
        return bool(inside[0] and self._reachable[i[0], j[0]])

    def free_positions(self, n: int, rng: np.random.Generator | int | None) -> NDArray:
        """``n`` random reachable positions, uniform over the main free component.

        Args:
            n: how many.
            rng: a Generator or a seed.

        Returns:
            (n, 2) positions [m].
        """
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 0 <= n <= MAX_POINTS:
            raise InputError(f"expected a count n in [0, {MAX_POINTS}], got {n!r}")
        rng = np.random.default_rng(rng)
        rows, cols = np.nonzero(self._reachable)
        if len(rows) == 0:
            raise InputError(f"{self.spec.source}: the world has no free space")
        pick = rng.integers(0, len(rows), size=n)
        centers = self.grid.centers(rows[pick], cols[pick])
        jitter = rng.uniform(-0.49, 0.49, size=(n, 2)) * self.grid.resolution
        return centers + jitter

    def plan_path(self, start, goal, margin: float = PATH_MARGIN) -> NDArray[np.float64]:
        """A collision-free polyline from ``start`` to ``goal`` (both (x, y) [m]).

        Breadth-first search on the inflated grid, simplified by line of sight. Where the free
        space allows, the path keeps ``margin`` more clearance than the robot's radius (it is
        planned and shortcut on the grid inflated by ``margin`` more, the ends let in), or else
        ``margin / 2``, as long as that is no detour (at most 25 % + 0.5 m longer than the
        path without margin): a route that grazes a bin at a few centimetres is one a driver
        following it touches and a repeat run bumps into.

        Returns:
            (K, 2) waypoints [m] from start to goal.

        Raises:
            InputError: an end is not free, or the ends are not connected.
        """
        g = self.grid
        pts = np.asarray([start, goal], dtype=np.float64)
        if pts.shape != (2, 2) or not np.isfinite(pts).all():
            raise InputError(f"expected finite (x, y) start and goal [m], got {start} -> {goal}")
        i, j, inside = g.cells(pts)
        free = ~g.occupied
        if not (inside.all() and free[i, j].all()):
            raise InputError(f"expected free start and goal, got {start} -> {goal}")
        ends = ((int(i[0]), int(j[0])), (int(i[1]), int(j[1])))
        best = None
        rr, cc = np.ogrid[0 : g.shape[0], 0 : g.shape[1]]
        for m in (0.0, margin / 2, margin) if margin > 0 else (0.0,):
            free_m = free
            if m > 0:
                near_end = np.zeros(g.shape, dtype=bool)
                for ei, ej in ends:
                    near_end |= (rr - ei) ** 2 + (cc - ej) ** 2 <= (m / g.resolution + 1.5) ** 2
                free_m = (~gridlib.inflate(g, m).occupied | near_end) & free
            cells = gridlib.bfs_path(free_m, *ends)
            if cells is None:
                if m == 0:
                    raise InputError(f"no free path from {tuple(start)} to {tuple(goal)}")
                break
            if best is not None and len(cells) > 1.25 * best[2] + 0.5 / g.resolution:
                break  # the extra clearance costs a long detour: keep the narrower way
            best = (cells, free_m, len(cells) if best is None else best[2])
        cells, free_m, _ = best
        inner = g.centers(cells[1:-1, 0], cells[1:-1, 1]).reshape(-1, 2)
        path = np.vstack([pts[:1], inner, pts[1:]])
        return gridlib.simplify(gridlib.OccupancyGrid(~free_m, g.origin, g.resolution), path)

    def random_route(
        self, n_waypoints: int, rng: np.random.Generator | int | None
    ) -> list[tuple[float, float]]:
        """A collision-free route through ``n_waypoints`` random reachable positions.

        The positions are drawn with :meth:`free_positions`, joined by :meth:`plan_path`; the
        route is the concatenated polyline, so it passes through every drawn position (and
        through the corners needed to get round obstacles in between).

        Args:
            n_waypoints: number of random positions visited in order (2 to
                :data:`MAX_WAYPOINTS`).
            rng: a Generator or a seed.

        Returns:
            [(x, y), ...] [m]; consecutive points are joined by free straight segments.
        """
        check_value("the number of random waypoints", n_waypoints, _WAYPOINTS)
        pts = self.free_positions(n_waypoints, rng)
        route = [pts[0]]
        for a, b in itertools.pairwise(pts):
            route.extend(self.plan_path(a, b)[1:])
        return [(float(x), float(y)) for x, y in route]


def _shutdown(client: int, tmp: tempfile.TemporaryDirectory) -> None:
    with contextlib.suppress(p.error):
        p.disconnect(physicsClientId=client)
    tmp.cleanup()
