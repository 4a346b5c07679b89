"""Benchmark: the view studies behind docs/teach.md (how a view compares with a keyframe).

Prints, in one world (default office), for random keyframe poses:

(a) ``view_study``: along the keyframe's axis, the median (least) inliers and the scale-error
    measure by distance to the keyframe; 0.2 m off the route, how often each law's cross-route
    component has the right sign;
(b) ``steer_study``: around the keyframes (0-0.4 m ahead or behind, 0-0.25 m to the side,
    heading +-0.3 rad), the angular error of the direction toward the keyframe and how often its
    along- and cross-route signs are right, for the bearing parallax and for HSVS; and the
    compass error of the rotation vote and of the joint parallax fit.

Run: ``python benchmarks/bench_views.py [WORLD]`` (e.g. ``office``, ``corridor_loop``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
# _timing first: it sets the BLAS and OpenCV thread counts before numpy loads
import _timing  # noqa: F401


def _random_keyframes(w, rng, n: int, behind: float) -> list[tuple[float, float, float]]:
    """``n`` random keyframe poses with free space from ``behind`` m behind to 0.5 m ahead
    and 0.25 m to either side."""
    fx, fy = w.spec.floor.size
    kfs: list[tuple[float, float, float]] = []
    while len(kfs) < n:
        x, y, th = rng.uniform(0.5, fx - 0.5), rng.uniform(0.5, fy - 0.5), rng.uniform(-3, 3)
        if all(w.is_free(x + d * math.cos(th) - o * math.sin(th),
                         y + d * math.sin(th) + o * math.cos(th))
               for d in (-behind, 0.5) for o in (-0.25, 0.25)):  # fmt: skip
            kfs.append((x, y, th))
    return kfs


def view_study(world_name: str = "office", n_keyframes: int = 8, seed: int = 2) -> None:
    """The view figures of docs/teach.md: along the axis of random keyframes, inliers and error
    by distance; 0.2 m off the route, how often each law's cross-route sign is right."""
    import numpy as np

    from sim.world import World
    from topo_nav.homing.features import FeatureParams, extract_features, match_features
    from topo_nav.homing.laws import check_matches, homing_vector_of
    from topo_nav.homing.outliers import reject_outliers
    from topo_nav.nav.keyframe import compare_views, route_frame
    from topo_nav.nav.map import keep_strongest

    fp = FeatureParams()
    rng = np.random.default_rng(seed)
    laws = ("ssvs_norm", "ssvs", "hsvs", "bovs", "alv")
    ahead = np.round(np.arange(-0.8, 0.45, 0.1), 2)
    by_d: dict[float, list] = {float(d): [] for d in ahead}
    right: dict[str, list] = {m: [] for m in laws}
    with World.from_spec(world_name) as w:
        kfs = _random_keyframes(w, rng, n_keyframes, behind=0.9)
        for kx, ky, kth in kfs:
            kf = keep_strongest(extract_features(w.render_panorama(kx, ky, kth), fp), 200)
            for off in (-0.2, 0.0, 0.2):
                for d in ahead:  # d > 0: the keyframe is d ahead of the robot
                    px = kx - d * math.cos(kth) - off * math.sin(kth)
                    py = ky - d * math.sin(kth) + off * math.cos(kth)
                    cur = extract_features(
                        w.render_panorama(px, py, kth + rng.normal(0, 0.15)), fp
                    )
                    if off == 0.0:
                        c = compare_views(cur, kf)
                        by_d[float(d)].append((c.inliers, c.error))
                    elif d in (0.0, 0.1, 0.2):
                        i, j = match_features(cur, kf, fp)
                        ok, rot = reject_outliers(cur.bearings[i], kf.bearings[j], threshold=1.0)
                        i, j = i[ok], j[ok]
                        if len(i) < 12:
                            continue
                        m = check_matches(cur.bearings[i], cur.scales[i], kf.bearings[j],
                                          kf.scales[j])  # fmt: skip
                        for law in laws:
                            _, lateral = route_frame(homing_vector_of(law, m, rot), rot)
                            right[law].append(lateral * off < 0)  # left of it: go right
    print(f"{world_name}: {n_keyframes} keyframes; keyframe ahead by d [m]: median (least) "
          "inliers, median error")  # fmt: skip
    for d, rows in by_d.items():
        inl = [r[0] for r in rows]
        err = [r[1] for r in rows]
        print(f"  d={d:+.1f}  inliers {np.median(inl):5.0f} ({min(inl):3d})  "
              f"error {np.median(err):.3f}")  # fmt: skip
    print("  cross-route sign right 0.2 m off the route, 0-0.2 m before the keyframe:")
    for law, ok in right.items():
        print(f"    {law:10s} {100 * np.mean(ok):3.0f} % of {len(ok)}")


def steer_study(world_name: str = "office", n_keyframes: int = 10, seed: int = 7) -> None:
    """The steering table of docs/teach.md: around random keyframes (0-0.4 m ahead or behind,
    0-0.25 m to the side, heading +-0.3 rad), the angular error of the direction toward the
    keyframe and how often its along- and cross-route signs are right, for the bearing-parallax
    estimate and for HSVS; and the compass error of the rotation vote and of the joint parallax
    fit."""
    import numpy as np

    from sim.world import World
    from topo_nav.homing.features import FeatureParams, extract_features
    from topo_nav.nav.keyframe import CompareParams, compare_views
    from topo_nav.nav.map import keep_strongest

    rng = np.random.default_rng(seed)
    fp = FeatureParams()
    laws = ("bearings", "hsvs")
    out: dict[str, list] = {m: [] for m in laws}
    compass_err: dict[str, list] = {"vote": [], "parallax": []}
    with World.from_spec(world_name) as w:
        kfs = _random_keyframes(w, rng, n_keyframes, behind=0.5)
        for kx, ky, kth in kfs:
            kf = keep_strongest(extract_features(w.render_panorama(kx, ky, kth), fp), 200)
            for _ in range(8):
                d, off = rng.uniform(-0.4, 0.4), rng.uniform(-0.25, 0.25)  # d > 0: kf ahead
                px = kx - d * math.cos(kth) - off * math.sin(kth)
                py = ky - d * math.sin(kth) + off * math.cos(kth)
                head = rng.normal(0, 0.3)
                cur = extract_features(w.render_panorama(px, py, kth + head), fp)
                for compass in compass_err:
                    c = compare_views(cur, kf, CompareParams(compass=compass))
                    if c.usable:
                        compass_err[compass].append(abs(math.remainder(c.rotation - head,
                                                                       2 * math.pi)))
                for law in laws:
                    c = compare_views(cur, kf, CompareParams(steer_method=law))
                    if not c.usable:
                        continue
                    along, lat = c.route_direction
                    err = abs(math.remainder(math.atan2(lat, along) - math.atan2(-off, d),
                                             2 * math.pi))  # fmt: skip
                    out[law].append((err, (along > 0) == (d > 0), (lat > 0) == (off < 0),
                                     abs(d), abs(off)))  # fmt: skip
    print(f"{world_name}: direction toward the keyframe, {n_keyframes} keyframes x 8 views")
    for law, rows in out.items():
        r = np.array(rows)
        print(f"  {law:9s} angle error median {np.degrees(np.median(r[:, 0])):3.0f} deg, p90 "
              f"{np.degrees(np.percentile(r[:, 0], 90)):3.0f} deg; along sign right "
              f"{100 * r[r[:, 3] > 0.1, 1].mean():3.0f} % (|along| > 0.1 m), across "
              f"{100 * r[r[:, 4] > 0.1, 2].mean():3.0f} % (|across| > 0.1 m); {len(r)} views")
    for compass, err in compass_err.items():
        print(f"  compass by {compass:8s}: error median {np.degrees(np.median(err)):.2f} deg, "
              f"p90 {np.degrees(np.percentile(err, 90)):.2f} deg")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world", nargs="?", default="office", help="world spec (default office)")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads")
    a = ap.parse_args()
    view_study(a.world)
    steer_study(a.world)


if __name__ == "__main__":
    main()
