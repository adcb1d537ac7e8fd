"""Time the camera renderer alone: median milliseconds per frame for batches of N poses.

    python benchmarks/camera_render.py --scene parking_lot --batch 1 32 64

Poses lie on the scene's road centerlines, heading along them (+-0.3 rad), so the views
are the ones a driving vehicle sees. Each batch size renders ``--repeats`` timed batches
(after a warm-up) cycling through 8 pose sets; the median is reported, with the CPU time
of the whole process (all llvmpipe threads) per frame beside it.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from cildrive.sim.builtin import builtin_scene
from cildrive.sim.camera import CameraConfig, GroundFilter, Renderer


def road_poses(scene, n: int, rng: np.random.Generator) -> np.ndarray:
    """n poses on random road centerlines, heading along the road (either way), +-0.3 rad."""
    lines = list(scene.centerlines.values())
    poses = np.empty((n, 3))
    for k in range(n):
        line = lines[rng.integers(len(lines))]
        i = rng.integers(len(line) - 1)
        d = line[i + 1] - line[i]
        yaw = np.arctan2(d[1], d[0]) + (np.pi if rng.random() < 0.5 else 0.0)
        poses[k] = (*line[i], yaw + rng.normal(0.0, 0.3))
    return poses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="parking_lot")
    parser.add_argument("--batch", type=int, nargs="+", default=[1, 32, 64])
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--filter", choices=[f.value for f in GroundFilter], default="trilinear")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    scene = builtin_scene(args.scene)
    rng = np.random.default_rng(0)
    camera = CameraConfig(ground_filter=GroundFilter(args.filter))
    results = []
    with Renderer(scene, camera, max_batch=max(args.batch)) as renderer:
        info = renderer.ctx.info
        for n in args.batch:
            pose_sets = [road_poses(scene, n, rng) for _ in range(8)]
            out = np.empty((n, camera.height, camera.width, 3), np.uint8)
            for poses in pose_sets:
                renderer.render(poses, out)
            wall, cpu0 = [], time.process_time()
            for i in range(args.repeats):
                t0 = time.perf_counter()
                renderer.render(pose_sets[i % 8], out)
                wall.append(time.perf_counter() - t0)
            cpu = (time.process_time() - cpu0) / args.repeats
            results.append({"batch": n, "ms_per_frame": 1e3 * float(np.median(wall)) / n,
                            "p10_ms_per_frame": 1e3 * float(np.percentile(wall, 10)) / n,
                            "cpu_ms_per_frame": 1e3 * cpu / n,
                            "fps": n / float(np.median(wall))})
    meta = {"scene": args.scene, "width": camera.width, "height": camera.height,
            "filter": args.filter, "renderer": info["GL_RENDERER"], "cpus": os.cpu_count(),
            "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS")}
    if args.json:
        print(json.dumps({**meta, "results": results}))
        return
    print(" ".join(f"{k}={v}" for k, v in meta.items()))
    for r in results:
        print(f"N={r['batch']:4d}: {r['ms_per_frame']:.3f} ms/frame median "
              f"(p10 {r['p10_ms_per_frame']:.3f}), cpu {r['cpu_ms_per_frame']:.3f} ms/frame, "
              f"{r['fps']:.0f} frames/s")


if __name__ == "__main__":
    main()
