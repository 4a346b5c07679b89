"""Study: does the panorama's free floor tell which side of an obstacle a detour has room on?

Samples: in each world of :data:`WORLDS` (rng seeded 1000 + the world's index in WORLDS), up to
``--n`` obstacles (in 60 tries): a random route of 2 waypoints (``world.random_route``), at least
3 m long; an obstacle of radius 0.15-0.5 m at a random arc length (1.2 m from the start to 0.8 m
from the end), up to 0.7 (r + R) off the line; the pose where the robot following the route
first touches it (arc length in steps of 0.02 m, at least 0.6 m), backed off ``back_off``
(0.3 m) along the route, with the heading at contact, and the bearing of the bump; and the
trail's views on the way in (``topo_nav.nav.trail``): poses on the route every
:data:`TRAIL_SPACING` from :data:`TRAIL_FIRST` before the contact back to 3 m before the
backed-off pose (true poses: the study's odometry is exact), those after driving forward
(``trail.drove``) kept.

For each sample, each detour side (+1 left, -1 right) and each angle of :data:`ANGLES`: the
detour plan the navigator makes (``bumps.first_side`` with ``bumps.detour_side`` and that
angle), driven kinematically from that pose (the
navigator's commands, every ``dt``), against the world's inflated grid with the obstacle
(``world.is_free``). Truth "side": the first three legs (the turn, the leg aside, the turn back)
free; "all": the whole plan free. Estimates, from the panorama rendered at the pose under each
light of :data:`LIGHTS` (``floor.free_floor``):

- ``room``: what the navigator asks, ``bumps.side_room`` (``floor.room`` with clearance
  ``detour_clearance`` on the points of the first three legs every 0.1 m driven); checked to
  agree with ``floor.room`` on :func:`room_points`;
- ``b0.40`` ... ``b0.80``: ``floor.room(..., blind=B)``: a sector that sees no floor
  at its bottom row taken free out to that distance instead of ``floor.BLIND`` (the choice of
  BLIND);
- ``trail``: ``bumps.side_room`` with the trail (the floor seen on the way: what stands in
  the camera's blind zone);
- ``room12``: ``floor.room`` on every (n // 12)-th point of the three legs' ``dt`` steps (the
  points of the study's first version, for comparison).

Tables: per family (a bundled world is its own) x light and per estimate, the decisions (two
sides per sample), the share with room in truth ("side"), false room, false no room (counts),
and false no room against the whole plan; and the side-choice policies: "blind" (the side away
from the bump first, then the other, each tried until one has room in truth), and each estimate
(only the sides it says have room tried, in the same order; none: re-plan at once), with the
detours that succeed, those lost (room on a side, none tried there), the bumps (the first, one
more per failed try), the samples with 3 bumps, and those without room on either side that cost
fewer than 3 (all of these at ``detour_angle``); and the side choice with the narrower
angles after it (:func:`ladder`; ``bumps.first_sides`` tries 70 then 45 deg).

The figures behind ``floor.BLIND`` (docs/teach.md) come from the default run. Writes
``OUT/detour_room.json`` (one row per decision; ``detour_room_quick.json`` with ``--quick``).

Run: ``python benchmarks/study_detour_room.py [--n 6] [--quick] [--out DIR]`` (default DIR
``out/study_detour_room``; the default run, 16 worlds x 6 obstacles x 3 lights, takes some
6 min on one core, with the trail's views rendered; ``--quick``: 2 worlds x 2 obstacles, the
worlds' own light).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections import defaultdict
from itertools import pairwise
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)
import numpy as np

from topo_nav.nav import bumps

#: Robot radius [m] (the clearance of the original's room checks; ``detour_clearance`` now).
R = 0.25
WORLDS = ["office", "two_rooms", "corridor_loop", "plain", "warehouse", "field",
          *[f"random:{s}" for s in (2, 7, 13, 21)], *[f"plain:{s}" for s in (2, 5)],
          *[f"warehouse:{s}" for s in (2, 5)], *[f"field:{s}" for s in (2, 5)]]  # fmt: skip
#: The lights the panoramas are rendered under ("teach": the world's own).
LIGHTS = ("teach", "low_sun", "dusk")
#: The BLIND distances tried [m].
BLINDS = (0.4, 0.5, 0.6, 0.7, 0.8)
#: Tries per world to place ``--n`` obstacles.
TRIES = 60
#: The trail's views (``topo_nav.nav.trail``): the last this far before the contact [m] ...
TRAIL_FIRST = 0.15
#: ... and one every this much before it (``TRAIL_PERIOD`` at cruise speed) [m], ...
TRAIL_SPACING = 0.25
#: ... out to this far before the backed-off pose [m] (``trail.TRAIL_DISTANCE``, counted
#: from the pause's pose rather than the last view: 0.15 m more).
TRAIL_DISTANCE = 3.0
#: The detour angles tried [deg]: ``detour_angle`` first.
ANGLES = (70, 45, 30)


def spec_of(name: str):
    from sim.catalog import resolve_spec

    if name.startswith("random:"):
        return resolve_spec("random", seed=int(name.split(":")[1]))
    return resolve_spec(name)


def along(route: list, s: float) -> tuple[tuple[float, float], float]:
    """Point and tangent heading at arc length ``s`` of ``route`` (clamped to its end)."""
    for a, b in pairwise(route):
        length = math.dist(a, b)
        if s <= length or b is route[-1]:
            t = min(s / length, 1.0) if length > 0 else 0.0
            return ((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])),
                    math.atan2(b[1] - a[1], b[0] - a[0]))  # fmt: skip
        s -= length
    return route[-1], 0.0


def plan_points(legs, dt: float) -> np.ndarray:
    """(m, 2) the robot's positions after each command of ``legs`` [(v, omega, n)], from the
    origin heading +x (the navigator's dead reckoning, ``bumps._moved``)."""
    x = y = h = 0.0
    pts = []
    for v, om, n in legs:
        for _ in range(n):
            x += v * dt * math.cos(h)
            y += v * dt * math.sin(h)
            h += om * dt
            pts.append((x, y))
    return np.array(pts)


def room_points(legs, dt: float) -> np.ndarray:
    """(m, 2) the points ``bumps.side_room`` checks (``bumps.room_points``)."""
    return np.array(bumps.room_points(bumps.DetourPlan(0.0, tuple(legs)), dt))


def sample_obstacles(world, name: str, n: int, rng: np.random.Generator, back_off: float):
    """Up to ``n`` obstacles on random routes of ``world`` and the poses backed off from them."""
    samples = []
    for _ in range(TRIES):
        if len(samples) >= n:
            break
        route = world.random_route(2, rng)
        total = sum(math.dist(p, q) for p, q in pairwise(route))
        if total < 3.0:
            continue
        s_obs = rng.uniform(1.2, total - 0.8)
        (px, py), hd = along(route, s_obs)
        r = rng.uniform(0.15, 0.5)
        off = rng.uniform(-0.7, 0.7) * (r + R)
        ox, oy = px - math.sin(hd) * off, py + math.cos(hd) * off
        s = 0.0  # contact: the first arc length where the robot's disc touches the obstacle
        while s < s_obs:
            (qx, qy), _ = along(route, s)
            if math.hypot(qx - ox, qy - oy) <= r + R:
                break
            s += 0.02
        if s < 0.6:
            continue
        (cx, cy), ch = along(route, s)
        (bx, by), _ = along(route, s - back_off)
        bump_at = math.atan2(oy - cy, ox - cx) - ch
        bump_at = (bump_at + math.pi) % (2 * math.pi) - math.pi
        way = []  # the trail's views on the way in: true poses along the route, as driven
        d = TRAIL_FIRST
        while s - d >= 0 and d - back_off <= TRAIL_DISTANCE:
            (tx, ty), th = along(route, s - d)
            way.insert(0, (tx, ty, th))
            d += TRAIL_SPACING
        samples.append({"world": name, "obstacle": (ox, oy, r), "pose": (bx, by, ch),
                        "bump_at": bump_at, "trail": way})  # fmt: skip
    return samples


def measure(worlds: list[str], n: int, lights: tuple[str, ...]) -> list[dict]:
    """One row per sample x light x side (see the module docstring)."""
    from sim.conditions import Conditions, Obstacle, repeat_spec
    from sim.world import World
    from topo_nav.errors import InputError
    from topo_nav.nav import bumps, trail
    from topo_nav.nav import floor as fl
    from topo_nav.nav.params import NavParams
    from topo_nav.nav.phases import Seen

    params = NavParams()
    ctx = SimpleNamespace(params=params)  # what first_side and side_room read of a NavContext
    rec = params.recovery
    clearance = rec.detour_clearance
    rows: list[dict] = []
    for wi, name in enumerate(worlds):
        spec = spec_of(name)
        rng = np.random.default_rng(1000 + (WORLDS.index(name) if name in WORLDS else wi))
        with World(spec) as w0:
            c = w0.camera
            cam = fl.FloorCamera.equal_angle(c.height, c.elevation_min_deg, c.elevation_max_deg,
                                             c.mount_height)  # fmt: skip
            samples = sample_obstacles(w0, name, n, rng, rec.back_off)
        for smp in samples:
            ob = Obstacle(*smp["obstacle"])
            truth = None
            for light in lights:
                cond = Conditions(lighting=None if light == "teach" else light, obstacles=(ob,))
                try:
                    sp = repeat_spec(spec, cond, smp["pose"][:2], R)
                except InputError:  # the obstacle off the floor or over the pose: no sample
                    break
                with World(sp) as w1:
                    if truth is None:  # per side and angle, once (light does not move walls)
                        truth = {}
                        length = bumps.detour_side(rec.detour_side, smp["bump_at"])
                        for side in (1.0, -1.0):
                            for deg in ANGLES:
                                plan = bumps.first_side(side, length, ctx, math.radians(deg))
                                wp = trail.to_frame(plan_points(plan.legs, params.dt), smp["pose"],
                                                   inverse=False)
                                n3 = sum(leg[2] for leg in plan.legs[:3])
                                truth[side, deg] = (all(w1.is_free(x, y) for x, y in wp),
                                                    all(w1.is_free(x, y) for x, y in wp[:n3]),
                                                    plan, n3)  # fmt: skip
                        start_free = w1.is_free(*smp["pose"][:2])
                    pano = w1.render_panorama(*smp["pose"])
                    views = [(q, fl.free_floor(w1.render_panorama(*q), cam)) for q in smp["trail"]]
                t0 = time.perf_counter()
                ff = fl.free_floor(pano, cam)
                ms = 1e3 * (time.perf_counter() - t0)
                way, mark = [], None  # the navigator's trail: views after driving forward
                for q, v in views:
                    if trail.drove(mark, q):
                        way.append(Seen(q, v))
                    mark = q
                way = tuple(way)
                for (side, deg), (ok_all, ok_side, plan, n3) in truth.items():
                    nav = bumps.side_room(ff, plan, ctx)
                    pts = room_points(plan.legs, params.dt)
                    est = fl.room(ff, pts, clearance)
                    if nav != est:
                        raise AssertionError(f"side_room {nav} and floor.room {est} differ: "
                                             f"{smp}, light {light}")
                    three = plan_points(plan.legs, params.dt)[:n3]
                    sub = three[:: max(1, len(three) // 12)]
                    ests = {f"b{bl:.2f}": fl.room(ff, pts, clearance, blind=bl) for bl in BLINDS}
                    ests["trail"] = bumps.side_room(ff, plan, ctx, way, smp["pose"])
                    rows.append({"world": name, "light": light, "side": side, "angle": deg,
                                 "pref": (-1.0 if smp["bump_at"] > 0 else 1.0) == side,
                                 "truth_all": ok_all, "truth_side": ok_side, "room": bool(nav),
                                 **ests, "room12": fl.room(ff, sub, clearance),
                                 "start_free": start_free, "bump_at": smp["bump_at"],
                                 "obstacle": smp["obstacle"], "pose": smp["pose"],
                                 "ms": ms})  # fmt: skip
        print(f"{name}: {len(samples)} obstacles", flush=True)
    return rows


def keys_of(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    swept = [k for k in rows[0] if k.startswith("b0")]
    return ["room", *swept, "trail", "room12"]


def summarize(rows: list[dict], key: str) -> list[str]:
    """Per family x light: decisions, room in truth %, false room, false no room, false no
    room against the whole plan (counts); of the plans at ``detour_angle``."""
    g = defaultdict(list)
    for r in (r for r in rows if r.get("angle", ANGLES[0]) == ANGLES[0]):
        g[(r["world"].split(":")[0], r["light"])].append(r)
    out = [f"{'family':14s} {'light':8s} {'n':>4s} {'room%':>6s} {'FR(side)':>9s} "
           f"{'FNR(side)':>9s} {'FNR(all)':>9s}"]  # fmt: skip
    for k in sorted(g):
        rs = g[k]
        n = len(rs)
        room = sum(r["truth_side"] for r in rs)
        fr = sum(r[key] and not r["truth_side"] for r in rs)
        fnr = sum((not r[key]) and r["truth_side"] for r in rs)
        fnra = sum((not r[key]) and r["truth_all"] for r in rs)
        out.append(f"{k[0]:14s} {k[1]:8s} {n:4d} {100 * room / n:6.0f} {fr:9d} {fnr:9d} "
                   f"{fnra:9d}")  # fmt: skip
    return out


def policy(rows: list[dict]) -> dict:
    """{(policy, truth): counts} of the side choices over the samples with both sides."""
    pairs: dict = defaultdict(dict)
    for r in (r for r in rows if r.get("angle", ANGLES[0]) == ANGLES[0]):
        pairs[(r["world"], tuple(r["pose"]), r["light"])][r["pref"]] = r
    tot: dict = defaultdict(lambda: defaultdict(int))
    keys = keys_of(rows)
    for d in pairs.values():
        if len(d) < 2:
            continue
        p, o = d[True], d[False]
        for truth in ("truth_all", "truth_side"):
            ok = p[truth] or o[truth]
            b = 1 + (not p[truth]) + ((not p[truth]) and (not o[truth]))
            t = tot[("blind", truth)]
            t["n"] += 1
            t["bumps"] += b
            t["ok"] += ok
            t["3b"] += b == 3
            t["lost"] += 0
            t["noroom_saved"] += 0
            for k in keys:
                b, okk = 1, False
                for x in (y for y in (p, o) if y[k]):
                    if x[truth]:
                        okk = True
                        break
                    b += 1
                t = tot[(k, truth)]
                t["n"] += 1
                t["bumps"] += b
                t["ok"] += okk
                t["3b"] += b == 3
                t["lost"] += ok and not okk
                t["noroom_saved"] += (not ok) and b < 3
    return tot


def ladder(rows: list[dict], keys: list[str]) -> list[str]:
    """The side choice with smaller angles after ``detour_angle``: the plans in the order
    (preferred, angle) for each angle of :data:`ANGLES`, the first two an estimate says have
    room tried (none: re-plan at once); per estimate and truth: the samples, detours that
    succeed, bumps, samples with 3 bumps; for the angles up to 45 and up to 30 deg. The
    second try stands for the navigator's (``bumps.other_side`` at ``detour_angle`` from
    where the first bumped, asked of the floor there): the next plan in the order, from the
    backed-off pose, as in :func:`policy`."""
    plans: dict = defaultdict(dict)
    for r in rows:
        plans[(r["world"], tuple(r["pose"]), r["light"])][r["pref"], r.get("angle", ANGLES[0])] = r
    out = [f"{'truth':10s} {'policy':8s} {'angles':>8s} {'n':>4s} {'detour ok':>9s} "
           f"{'bumps':>5s} {'3-bump':>6s}"]  # fmt: skip
    for truth in ("truth_all", "truth_side"):
        for k in keys:
            for upto in range(1, len(ANGLES) + 1):
                n = ok = nb = b3 = 0
                for d in plans.values():
                    order = [d.get((p, a)) for a in ANGLES[:upto] for p in (True, False)]
                    if any(x is None for x in order):
                        continue
                    tried = [x for x in order if x[k]][:2]
                    b, good = 1, False
                    for x in tried:
                        if x[truth]:
                            good = True
                            break
                        b += 1
                    n, ok, nb, b3 = n + 1, ok + good, nb + b, b3 + (b == 3)
                angles = ",".join(str(a) for a in ANGLES[:upto])
                out.append(f"{truth:10s} {k:8s} {angles:>8s} {n:4d} {ok:9d} {nb:5d} {b3:6d}")
    return out


def policy_lines(tot: dict) -> list[str]:
    out = [f"{'truth':10s} {'policy':6s} {'n':>4s} {'detour ok':>9s} {'lost':>4s} "
           f"{'bumps':>5s} {'3-bump':>6s} {'no room, <3 bumps':>17s}"]  # fmt: skip
    for (k, truth), t in sorted(tot.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        out.append(f"{truth:10s} {k:6s} {t['n']:4d} {t['ok']:9d} {t['lost']:4d} {t['bumps']:5d} "
                   f"{t['3b']:6d} {t['noroom_saved']:17d}")  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=6, help="obstacles per world (6)")
    ap.add_argument("--worlds", nargs="*", default=None, help=f"worlds (default: {len(WORLDS)})")
    ap.add_argument("--lights", nargs="*", default=None, choices=LIGHTS,
                    help="lights (default: all three)")  # fmt: skip
    ap.add_argument("--quick", action="store_true",
                    help="2 worlds x 2 obstacles, the worlds' own light")  # fmt: skip
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).resolve().parents[1] / "out" / "study_detour_room",
                    help="directory of the json rows")  # fmt: skip
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads")
    ap.add_argument("--room-pass", type=float, default=None,
                    help="metres of the pass leg side_room checks (default bumps.ROOM_PASS)")
    a = ap.parse_args()
    if a.room_pass is not None:
        bumps.ROOM_PASS = a.room_pass
    worlds = a.worlds or (WORLDS[:2] if a.quick else WORLDS)
    n = 2 if a.quick and a.n == 6 else a.n
    lights = tuple(a.lights or (("teach",) if a.quick else LIGHTS))
    t0 = time.time()
    rows = measure(worlds, n, lights)
    a.out.mkdir(parents=True, exist_ok=True)
    stem = "detour_room" + ("_quick" if a.quick else "") + (
        f"_pass{a.room_pass:g}" if a.room_pass is not None else "")
    path = a.out / f"{stem}.json"
    path.write_text(json.dumps(rows))
    print(f"{len(rows)} decisions in {time.time() - t0:.0f} s; side_room and floor.room "
          "agree on all")
    for key in keys_of(rows):
        print(f"\n== {key}")
        print("\n".join(summarize(rows, key)))
    print("\n== side choice (blind: away from the bump first, then the other)")
    print("\n".join(policy_lines(policy(rows))))
    print("\n== smaller angles after detour_angle (the ladder)")
    print("\n".join(ladder(rows, ["room", "trail"])))
    print(f"\nwritten: {path}")


if __name__ == "__main__":
    main()
