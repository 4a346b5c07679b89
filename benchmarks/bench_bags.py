"""Benchmark: reading images from ROS bags (``teach --from-bag``'s input), in images per second.

Writes, with ``rosbags``, bags of ``--frames`` 1014 x 172 colour panoramas (seeded synthetic
images, the size of the simulated camera) as ``sensor_msgs/Image`` rgb8 and as
``sensor_msgs/CompressedImage`` JPEG (quality 90), in ROS 1, ROS 2 sqlite3 and ROS 2 MCAP
storage, then reads each back (twice, the faster read counts) through
:class:`topo_nav.io.bag.BagReader` (open, read, deserialize, decode to an RGB panorama) and
prints the rate. SIFT and the map are not counted:
they cost the same whatever the source (``benchmarks/bench_cycle.py``).

Run: ``python benchmarks/bench_bags.py [--frames 100] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _timing  # noqa: F401  (thread settings before numpy)


def write_bag(path: Path, kind: str, compressed: bool, panoramas) -> Path:
    import cv2
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = ts.types
    if ros1:
        from rosbags.rosbag1 import Writer
        writer = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer
        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP if kind == "mcap"
                        else StoragePlugin.SQLITE3)
    ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
    itype = f"sensor_msgs/msg/{'CompressedImage' if compressed else 'Image'}"
    with writer:
        con = writer.add_connection("/camera/image_raw", itype, typestore=ts)
        for k, p in enumerate(panoramas):
            ns = 1_000_000_000 + k * 200_000_000
            stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            h = T["std_msgs/msg/Header"](stamp=stamp, frame_id="camera",
                                         **({"seq": k} if ros1 else {}))
            if compressed:
                data = cv2.imencode(".jpg", cv2.cvtColor(p, cv2.COLOR_RGB2BGR),
                                    [cv2.IMWRITE_JPEG_QUALITY, 90])[1].ravel()
                msg = T[itype](header=h, format="jpeg", data=data)
            else:
                msg = T[itype](header=h, height=p.shape[0], width=p.shape[1], encoding="rgb8",
                               is_bigendian=0, step=3 * p.shape[1], data=p.ravel())
            writer.write(con, ns, ser(msg, itype))
    return path


def measure(frames: int) -> list[dict]:
    from topo_nav.homing.synthetic import synthetic_panorama
    from topo_nav.io.bag import BagReader

    panos = [synthetic_panorama(seed=k, colour=True) for k in range(min(frames, 10))]
    panos = [panos[k % len(panos)] for k in range(frames)]
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("ros1", "sqlite3", "mcap"):
            for compressed in (False, True):
                name = f"{kind}-{'jpeg' if compressed else 'raw'}"
                path = write_bag(Path(tmp) / (name + (".bag" if kind == "ros1" else "")), kind,
                                 compressed, panos)
                size = sum(f.stat().st_size for f in ([path] if path.is_file()
                                                      else path.iterdir()))
                times = []
                for _ in range(2):  # the faster of two reads: the first warms the page cache
                    t0 = time.perf_counter()
                    n = sum(1 for _ in BagReader(path, "/camera/image_raw"))
                    times.append(time.perf_counter() - t0)
                dt = min(times)
                out.append({"bag": name, "images": n, "seconds": dt, "images_per_s": n / dt,
                            "kib_per_image": size / n / 1024})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=100, help="images per bag")
    ap.add_argument("--threads", type=int, default=1, help="OpenCV/BLAS threads")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()
    rows = measure(a.frames)
    if a.json:
        json.dump(rows, sys.stdout, indent=1)
        return
    print(f"reading {a.frames} 1014x172 colour images per bag (open, read, deserialize, decode):")
    for r in rows:
        print(f"  {r['bag']:13s} {r['images_per_s']:7.0f} images/s  "
              f"({r['kib_per_image']:5.0f} KiB per image)")


if __name__ == "__main__":
    main()
