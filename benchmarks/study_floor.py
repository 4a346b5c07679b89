"""Study: the panorama's free floor (``topo_nav.nav.floor``) against simulator ground truth.

Worlds of five families: the bundled office, two_rooms and corridor_loop (30 poses each), and
random, field, warehouse and plain, seeds 1-4 (22 poses each). Poses are drawn with
``world.free_positions(4 n, rng)``, rng seeded ``[0, 7]``; a pose is kept if the last
:data:`BEHIND` m behind it are free (``world.is_free`` every 0.1 m: it has just driven there);
its heading is, with p = 0.5, the most blocked of 36 headings ahead (as after a bump), else a
random one of them. Each pose is rendered under the world's light, ``low_sun`` and ``dusk``;
five conditions: those three, ``cam`` (the world's light, gain 0.7, noise 6) and ``dusk+cam``
(gain 1.5, noise 6), the camera effects by ``sim.effects.EffectsFilter`` seeded with the pose's
index. ``free_floor`` is asked for :data:`SECTORS` sectors.

Ground truth, per panorama column: rays cast (``pybullet.rayTestBatch``) through every pixel
centre of the floor band (out to :data:`MAX_DIST`) against the collision shapes; a pixel is
floor iff its ray hits a floor body or nothing (exact; grass and bushes have no collision shape
and count as passable). The column's free distance is the floor distance of the last floor row
before the first non-floor one, scanning up (0 if the bottom row is not floor, MAX_DIST if
none); a sector's is the least over its columns. For comparison, the depth-buffer truth: a
pixel is floor iff its depth is within :data:`TOL` of ``h / sin(-e)`` (it counts grass as an
obstacle, and walls just nearer than the bottom row as floor).

Per family x condition: the median |estimate - truth| over all sectors, both clipped to
[near, 2.5] m ("med err"), over the sectors whose true end lies inside (near, 2.5) m
("bounded", their count in brackets), the signed median there (positive: the floor said to go
on farther than it does), the 90th percentile; and the decisions of ``floor.room`` (clearance
:data:`CLEAR`) for the two sides of every pose, on a leg of 0.6 m at 70 deg ("leg") and on that
leg and 1.0 m on straight ahead ("detour"), against the same decision on the true floor: the
fraction with room in truth, false room and false no room (% of decisions). The second table
scores the same decisions against the depth-buffer truth. These two tables take ``room`` as it
was when the study was made (:func:`room_at_study`: a sector without floor at its bottom row
blocked); the third scores the same decisions by today's ``floor.room`` (such a sector free to
``floor.BLIND``, the disc's far side asked for), against the rays' truth.

The figures of the free-floor study (``topo_nav/nav/floor.py``'s docstring; docs/teach.md)
come from the default run. Renders are cached per world in ``OUT/cache`` (delete it after a
change to the simulator); the tables go to ``OUT/study.md`` and ``OUT/study.json``
(``study_quick.*`` with ``--quick``: one world per family, 6 poses each).

Run: ``python benchmarks/study_floor.py [--quick] [--out DIR]`` (default DIR
``out/study_floor``; the full run renders 442 poses x 3 lights, some 10-15 min on one core).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)
import numpy as np

#: The worlds of each family and their number of poses.
FULL = {"bundled": [("office", 30), ("two_rooms", 30), ("corridor_loop", 30)],
        "random": [(f"random:{s}", 22) for s in (1, 2, 3, 4)],
        "field": [(f"field:{s}", 22) for s in (1, 2, 3, 4)],
        "warehouse": [(f"warehouse:{s}", 22) for s in (1, 2, 3, 4)],
        "plain": [(f"plain:{s}", 22) for s in (1, 2, 3, 4)]}  # fmt: skip
QUICK = {"bundled": [("office", 6)], "random": [("random:1", 6)], "field": [("field:1", 6)],
         "warehouse": [("warehouse:1", 6)], "plain": [("plain:1", 6)]}  # fmt: skip
#: Seed of the poses (with 7: ``default_rng([SEED, 7])``).
SEED = 0

#: The lights each pose is rendered under ("default": the world's own).
LIGHTS = ("default", "low_sun", "dusk")
#: Farthest floor distance of the ground truth [m].
MAX_DIST = 3.0
#: Depth-buffer truth: a pixel is floor iff its depth is within this fraction of h / sin(-e).
TOL = 0.03
#: The robot's last BEHIND m behind it are free (it has just driven there) [m].
BEHIND = 1.0
#: Sectors asked of free_floor.
SECTORS = 72
#: Clearance of the room decisions [m].
CLEAR = 0.25
#: Most distance the errors are clipped to [m].
CLIP_FAR = 2.5


def _conditions() -> dict:
    """{name: (index in LIGHTS, camera effects or None)}."""
    from sim.effects import CameraEffects

    return {"default": (0, None), "low_sun": (1, None), "dusk": (2, None),
            "cam": (0, CameraEffects(gain=0.7, noise=6.0)),
            "dusk+cam": (2, CameraEffects(gain=1.5, noise=6.0))}  # fmt: skip


# ---- rendering and ground truth ----------------------------------------------------------


def _scan_up(floor: np.ndarray, fd: np.ndarray) -> np.ndarray:
    """(W,) per column of ``floor`` (R, W; rows top to bottom, floor distances ``fd``): the floor
    distance of the last floor row scanning up before the first non-floor one."""
    up, fd_up = floor[::-1], fd[::-1]  # bottom row first
    bad = ~up
    n = len(fd)
    first_bad = np.where(bad.any(0), bad.argmax(0), n)
    out = np.where(first_bad == 0, 0.0, fd_up[np.maximum(first_bad - 1, 0)])
    out[first_bad == n] = MAX_DIST
    return out.astype(np.float32)


def _band_rows(elev: np.ndarray, h: float) -> np.ndarray:
    return np.nonzero((elev < 0) & (h / np.tan(np.maximum(-elev, 1e-9)) <= MAX_DIST))[0]


def depth_truth(dist: np.ndarray, elev: np.ndarray, h: float) -> np.ndarray:
    """(W,) true free floor per column [m] by the depth buffer ``dist`` (H, W) [m]."""
    rows = _band_rows(elev, h)
    e = -elev[rows]
    ray = h / np.sin(e)
    floor = np.abs(dist[rows] - ray[:, None]) <= TOL * ray[:, None]
    return _scan_up(floor, h / np.tan(e))


def ray_truth(world, x: float, y: float, th: float, elev: np.ndarray, h: float) -> np.ndarray:
    """(W,) true free floor per column [m] from rays cast against the collision shapes (what the
    robot bumps: grass and bushes have none): a ray is floor iff it hits a floor body or
    nothing."""
    import pybullet as p

    from sim.camera import _EYE_NUDGE

    w = world.camera.width
    rows = _band_rows(elev, h)
    b = math.pi - 2 * math.pi * np.arange(w) / w + th
    e = elev[rows][:, None]
    dirs = np.stack([np.cos(e) * np.cos(b), np.cos(e) * np.sin(b), np.sin(e) + 0 * b],
                    -1).reshape(-1, 3)  # fmt: skip
    o = np.array([x + _EYE_NUDGE[0], y + _EYE_NUDGE[1], h])
    ends = o + 8.0 * dirs
    floor_ids = set(world.body_ids["floor"])
    hit = []
    for k in range(0, len(dirs), 16000):
        chunk = ends[k : k + 16000]
        res = p.rayTestBatch([tuple(o)] * len(chunk), chunk.tolist(),
                             physicsClientId=world.client)  # fmt: skip
        hit.extend(r[0] in floor_ids or r[0] < 0 for r in res)
    floor = np.array(hit).reshape(len(rows), w)
    return _scan_up(floor, h / np.tan(-elev[rows]))


def poses(world, n: int, rng: np.random.Generator) -> list[tuple[float, float, float]]:
    """Up to ``n`` free poses whose last BEHIND m behind are free (see the module docstring)."""
    out = []
    for x, y in world.free_positions(4 * n, rng):
        heads = rng.uniform(-math.pi, math.pi) + np.arange(36) * math.pi / 18
        good = []
        for th in heads:
            back = [(x - s * math.cos(th), y - s * math.sin(th))
                    for s in np.arange(0.1, BEHIND + 1e-9, 0.1)]  # fmt: skip
            if all(world.is_free(*q) for q in back):
                ahead = next((s for s in np.arange(0.05, 2.0, 0.05)
                              if not world.is_free(x + s * math.cos(th), y + s * math.sin(th))),
                             2.0)  # fmt: skip
                good.append((ahead, th))
        if not good:
            continue
        # with p = 0.5 as after a bump: the most blocked heading ahead; else a random one
        th = min(good)[1] if rng.random() < 0.5 else good[int(rng.integers(len(good)))][1]
        out.append((float(x), float(y), float(th)))
        if len(out) == n:
            break
    return out


def render_world(name: str, n: int, seed: int, cache: Path) -> Path:
    """The cases of world ``name`` (``n`` poses), rendered or from ``cache``: an npz of rgb
    (P, len(LIGHTS), H, W, 3), truth (P, W; depth buffer), truth_solid (P, W; rays), poses."""
    from sim.camera import elevation_of_row
    from sim.catalog import resolve_spec
    from sim.spec import parse_lighting
    from sim.world import World

    path = cache / f"{name.replace(':', '_')}_{n}_{seed}.npz"
    if path.exists():
        return path
    with World(resolve_spec(name)) as world:
        cam = world.panorama_camera()
        par = world.camera
        elev = elevation_of_row(np.arange(par.height), par)
        ps = poses(world, n, np.random.default_rng([seed, 7]))
        rgbs, truth, truth_solid = [], [], []
        for x, y, th in ps:
            per_light = []
            for lname in LIGHTS:
                light = (world.spec.light if lname == "default"
                         else parse_lighting(lname, world.spec.light))  # fmt: skip
                rgb, dist = cam.render_with_depth(world.client, x, y, th, light)
                per_light.append(rgb)
                if lname == "default":
                    truth.append(depth_truth(dist, elev, par.mount_height))
                    truth_solid.append(ray_truth(world, x, y, th, elev, par.mount_height))
            rgbs.append(np.stack(per_light))
    np.savez_compressed(path, rgb=np.stack(rgbs), truth=np.stack(truth),
                        truth_solid=np.stack(truth_solid), poses=np.array(ps))  # fmt: skip
    return path


# ---- evaluation --------------------------------------------------------------------------


def leg_points(side: float) -> np.ndarray:
    """The leg aside: 0.1-0.6 m at 70 deg to ``side`` (+1 left) [m, robot frame]."""
    b = side * math.radians(70.0)
    s = np.arange(1, 7) * 0.1
    return np.stack([s * math.cos(b), s * math.sin(b)], 1)


def detour_points(side: float) -> np.ndarray:
    """The leg aside and 0.1-1.0 m on straight ahead from its end."""
    leg = leg_points(side)
    end = leg[-1]
    s = np.arange(1, 11) * 0.1
    return np.concatenate([leg, np.stack([end[0] + s, np.full_like(s, end[1])], 1)])


PATHS = {"leg": {s: leg_points(s) for s in (1.0, -1.0)},
         "detour": {s: detour_points(s) for s in (1.0, -1.0)}}  # fmt: skip


def truth_floor(col: np.ndarray, near: float, far: float):
    """The FreeFloor of the true per-column distances ``col``: per sector the least."""
    from topo_nav.nav import floor as fl

    w = len(col)
    sector = (np.arange(w) * SECTORS) // w
    d = np.full(SECTORS, np.inf)
    np.minimum.at(d, sector, col)
    d = np.minimum(d, far)
    centre = (np.arange(SECTORS) + 0.5) * w / SECTORS - 0.5
    b = np.asarray(fl.wrap_angle(math.pi - 2 * math.pi * centre / w))
    return fl.FreeFloor(b, d, near, far)


def room_at_study(free, points, clearance: float) -> bool:
    """``floor.room`` as it was when the constants of ``free_floor`` were chosen (session 22):
    every sector whose ray (from the robot, ahead of it) passes within ``clearance`` of a point
    must be free out to the point's distance (at most ``free.far``); a sector whose bottom row
    sees no floor (distance 0) is blocked; points within ``clearance`` of the robot are free.
    Today's :func:`topo_nav.nav.floor.room` asks for the disc's far side, the sector nearest
    each point too, and takes a sector without floor at the bottom row as free to
    ``floor.BLIND``; its decisions are the third table."""
    pts = np.asarray(points, dtype=np.float64)
    d = np.hypot(pts[:, 0], pts[:, 1])[:, None]
    off = (free.bearings[None, :] - np.arctan2(pts[:, 1], pts[:, 0])[:, None] + np.pi) % (
        2 * np.pi) - np.pi  # fmt: skip
    along, perp = d * np.cos(off), d * np.abs(np.sin(off))
    cross = (perp < clearance) & (along > 0)
    need = np.minimum(d + 0 * along, free.far)
    bad = cross & (free.distance[None, :] < need - 1e-9) & (d > clearance)
    return not bad.any()


#: The room criteria scored: the study's (the first two tables) and today's floor.room.
CRITERIA = ("study", "room")


def evaluate(files: list[Path], conditions: dict) -> dict:
    """{condition: stats} over the cases of ``files``."""
    from sim.camera import CameraParams
    from sim.effects import EffectsFilter
    from topo_nav.nav import floor as fl

    par = CameraParams()
    cam = fl.FloorCamera.equal_angle(par.height, par.elevation_min_deg, par.elevation_max_deg,
                                     par.mount_height)  # fmt: skip
    rooms = {"study": room_at_study, "room": fl.room}
    keys = [(k, p) for k in CRITERIA for p in PATHS]
    acc = {c: {"err": [], "bounded": [], "signed": [], "t": [], "n": 0,
               "dec": {kp: [] for kp in keys}} for c in conditions}  # fmt: skip
    for f in files:
        z = np.load(f)
        rgb, truth, vis = z["rgb"], z["truth_solid"], z["truth"]
        for i in range(len(rgb)):
            for cname, (li, eff) in conditions.items():
                a = acc[cname]
                img = rgb[i, li]
                if eff is not None:
                    img = EffectsFilter(eff, seed=i).apply(img, 0.0)
                t0 = time.perf_counter()
                est = fl.free_floor(img, cam, sectors=SECTORS)
                a["t"].append(time.perf_counter() - t0)
                tr = truth_floor(truth[i], est.near, est.far)
                tv = truth_floor(vis[i], est.near, est.far)
                lo, hi = est.near, CLIP_FAR
                e = np.abs(np.clip(est.distance, lo, hi) - np.clip(tr.distance, lo, hi))
                inside = (tr.distance > lo) & (tr.distance < hi)
                a["err"].append(e)
                a["bounded"].append(e[inside])
                a["signed"].append((est.distance - tr.distance)[inside & (est.distance > lo)])
                for k in CRITERIA:
                    room = rooms[k]
                    for p, sides in PATHS.items():
                        for pts in sides.values():
                            a["dec"][k, p].append((room(est, pts, CLEAR), room(tr, pts, CLEAR),
                                                   room(tv, pts, CLEAR)))  # fmt: skip
                a["n"] += 1
    out = {}
    for c, a in acc.items():
        err = np.concatenate(a["err"])
        bnd = np.concatenate(a["bounded"])
        sg = np.concatenate(a["signed"])
        r = {"n": a["n"], "med_err": float(np.median(err)),
             "p90_err": float(np.quantile(err, 0.9)), "med_err_bounded": float(np.median(bnd)),
             "n_bounded": len(bnd), "med_signed": float(np.median(sg)),
             "t_ms": 1e3 * float(np.median(a["t"])),
             "t_p95_ms": 1e3 * float(np.quantile(a["t"], 0.95))}  # fmt: skip
        r["room"] = {}
        for (k, p), dec in a["dec"].items():
            d = np.array(dec, dtype=bool)
            est, tr, tv = d[:, 0], d[:, 1], d[:, 2]
            (r if k == "study" else r["room"])[p] = {"n": len(d), "truth_room": float(tr.mean()),
                    "false_room": float((est & ~tr).mean()),
                    "false_no_room": float((~est & tr).mean()),
                    "grass_only": int((tr & ~tv).sum()),
                    "grass_est_room": int((tr & ~tv & est).sum()),
                    "false_no_room_depth": float((~est & tv).mean()),
                    "false_room_depth": float((est & ~tv).mean())}  # fmt: skip
        out[c] = r
    return out


HEADER = ("| family | condition | poses | med err [m] | med err, bounded [m] (n) | "
          "signed med [m] | p90 err [m] | leg: truth room % | leg false-room % | "
          "leg false-no-room % | "
          "detour: truth room % | detour false-room % | detour false-no-room % | ms/call |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")  # fmt: skip
DEPTH_HEADER = ("| family | condition | leg false-room % | leg false-no-room % | grass-only "
                "decisions (solid room, depth no room) | of those est. room |\n"
                "|---|---|---|---|---|---|")  # fmt: skip


ROOM_HEADER = ("| family | condition | poses | leg: truth room % | leg false-room % | "
               "leg false-no-room % | detour: truth room % | detour false-room % | "
               "detour false-no-room % |\n|---|---|---|---|---|---|---|---|---|")  # fmt: skip


def table(res: dict, fam: str) -> list[str]:
    """The rows of the first table for family ``fam``."""
    lines = []
    for c, r in res.items():
        lg, dt = r["leg"], r["detour"]
        lines.append(
            f"| {fam} | {c} | {r['n']} | {r['med_err']:.3f} | {r['med_err_bounded']:.3f} "
            f"({r['n_bounded']}) | {r['med_signed']:+.3f} | {r['p90_err']:.2f} | "
            f"{100 * lg['truth_room']:.0f} | {100 * lg['false_room']:.1f} | "
            f"{100 * lg['false_no_room']:.1f} | {100 * dt['truth_room']:.0f} | "
            f"{100 * dt['false_room']:.1f} | {100 * dt['false_no_room']:.1f} | {r['t_ms']:.1f} |")
    return lines


def depth_table(res: dict, fam: str) -> list[str]:
    """The rows of the second table (against the depth-buffer truth) for family ``fam``."""
    lines = []
    for c, r in res.items():
        lg = r["leg"]
        lines.append(f"| {fam} | {c} | {100 * lg['false_room_depth']:.1f} | "
                     f"{100 * lg['false_no_room_depth']:.1f} | {lg['grass_only']} | "
                     f"{lg['grass_est_room']} |")  # fmt: skip
    return lines


def room_table(res: dict, fam: str) -> list[str]:
    """The rows of the third table (today's floor.room) for family ``fam``."""
    lines = []
    for c, r in res.items():
        lg, dt = r["room"]["leg"], r["room"]["detour"]
        lines.append(
            f"| {fam} | {c} | {r['n']} | {100 * lg['truth_room']:.0f} | "
            f"{100 * lg['false_room']:.1f} | {100 * lg['false_no_room']:.1f} | "
            f"{100 * dt['truth_room']:.0f} | {100 * dt['false_room']:.1f} | "
            f"{100 * dt['false_no_room']:.1f} |")
    return lines


def main() -> None:
    from topo_nav.nav.floor import BLIND

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one world per family, 6 poses each")
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "out" / "study_floor",
                    help="directory of the tables and of the render cache (cache/)")  # fmt: skip
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads")
    a = ap.parse_args()
    sets = QUICK if a.quick else FULL
    cache = a.out / "cache"
    cache.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    files = {fam: [render_world(name, n, SEED, cache) for name, n in ws]
             for fam, ws in sets.items()}  # fmt: skip
    t_render = time.time() - t0
    conditions = _conditions()
    results = {fam: evaluate(fs, conditions) for fam, fs in files.items()}
    t_eval = time.time() - t0 - t_render
    stem = "study_quick" if a.quick else "study"
    (a.out / f"{stem}.json").write_text(json.dumps(results, indent=1))
    lines = ["# free floor study (generated by benchmarks/study_floor.py"
             f"{' --quick' if a.quick else ''})", "",
             f"render {t_render:.0f} s, evaluate {t_eval:.0f} s", "", HEADER]  # fmt: skip
    for fam, r in results.items():
        lines += table(r, fam)
    lines += ["", "## against the depth-buffer truth (3 %), and grass", "", DEPTH_HEADER]
    for fam, r in results.items():
        lines += depth_table(r, fam)
    lines += ["", f"## the same decisions by today's floor.room (BLIND {BLIND:g} m), against the "
              "rays' truth", "", ROOM_HEADER]  # fmt: skip
    for fam, r in results.items():
        lines += room_table(r, fam)
    (a.out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    print(f"\nwritten: {a.out / f'{stem}.md'}, {a.out / f'{stem}.json'}")


if __name__ == "__main__":
    main()
