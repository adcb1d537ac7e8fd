"""How close a driver passes each obstacle that stands into a road, and which ones it hits.

    python benchmarks/obstacle_clearance.py --scene parking_lot --runs 60 --seed 1510000
    python benchmarks/obstacle_clearance.py --scene parking_lot --runs 60 --seed 1510000 \
        --checkpoint pretrained:generalist

Drives ``--runs`` seeded episodes the way the benchmark's splits do (starts anywhere on the
road graph, routes through at least two intersection zones, the evaluation's perturbed
starts), with the expert or, given ``--checkpoint``, the learned policy. After every step
the car's body (a rectangle from the vehicle parameters, placed at the rear axle) is
measured against the footprint of each obstacle whose id starts with ``--prefix``. Per
obstacle it prints how many runs came within 3 m of it, the smallest gap of those runs
that did not crash (minimum, 10th percentile, median), and how many runs crashed into it.
A diagnostic, not a ``cildrive bench``: it explains where a benchmark's crashes come from.
"""

from __future__ import annotations

import argparse
import collections
import functools
import math

import numpy as np
from shapely import affinity
from shapely.geometry import Polygon

from cildrive.policy.checkpoint import resolve_checkpoint
from cildrive.policy.predictor import load_predictor
from cildrive.rollout.drivers import make_driver, policy_camera
from cildrive.rollout.harness import evaluation_sim_config, run_episodes
from cildrive.rollout.suite import SUITE_SIM_SETTINGS
from cildrive.sim.scene_io import load_scene
from cildrive.sim.vehicle import VehicleParams

NEAR_M = 3.0  # a run "passes" an obstacle when it comes this close


def body(pose: np.ndarray, veh: VehicleParams) -> Polygon:
    """The car's footprint at ``pose`` (rear axle x, y, yaw)."""
    back, front = -veh.rear_overhang_m, veh.length_m - veh.rear_overhang_m
    half = veh.width_m / 2
    local = Polygon([(back, -half), (front, -half), (front, half), (back, half)])
    turned = affinity.rotate(local, float(pose[2]), origin=(0, 0), use_radians=True)
    return affinity.translate(turned, float(pose[0]), float(pose[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="parking_lot", help="built-in name or scene YAML")
    ap.add_argument("--runs", type=int, default=60)
    ap.add_argument("--seed", type=int, default=1_510_000)
    ap.add_argument("--checkpoint", default=None, help="drive this policy (default: expert)")
    ap.add_argument("--prefix", default="intruding", help="obstacle ids measured")
    args = ap.parse_args()

    scene = load_scene(args.scene)
    obstacles = {o.id: o.footprint for o in scene.obstacles if o.id.startswith(args.prefix)}
    if args.checkpoint is None:
        sim = evaluation_sim_config(**SUITE_SIM_SETTINGS, render=False)
        factory = functools.partial(make_driver, "expert")
    else:
        predictor = load_predictor(resolve_checkpoint(args.checkpoint))
        sim = evaluation_sim_config(**SUITE_SIM_SETTINGS, camera=policy_camera(predictor))
        factory = functools.partial(make_driver, "policy", predictor=predictor)
    gap: dict[int, dict[str, float]] = collections.defaultdict(
        lambda: collections.defaultdict(lambda: math.inf))

    def on_step(run: int, step: dict) -> None:
        car = body(np.asarray(step["pose"]), sim.vehicle)
        for oid, footprint in obstacles.items():
            gap[run][oid] = min(gap[run][oid], car.distance(footprint))

    results = run_episodes(scene, factory, runs=args.runs, seed=args.seed, sim_config=sim,
                           on_step=on_step, progress=False)
    hit = collections.Counter(r.crash.get("obstacle_id") or r.crash.get("kind")
                              for r in results if r.outcome == "crash" and r.crash)
    crashed = {i for i, r in enumerate(results) if r.outcome == "crash"}
    print(f"{args.scene}, {args.runs} runs from seed {args.seed}, "
          f"{'policy ' + args.checkpoint if args.checkpoint else 'expert'}: "
          f"{args.runs - len(crashed)} without a crash")
    for oid in obstacles:
        near = [r for r in range(args.runs) if gap[r][oid] < NEAR_M]
        ok = np.array([gap[r][oid] for r in near if r not in crashed])
        line = f"  {oid:24s} passed by {len(near):3d} runs, hit by {hit.pop(oid, 0):3d}"
        if ok.size:
            line += (f"; gap of the runs without a crash: min {ok.min():.2f}, "
                     f"p10 {np.percentile(ok, 10):.2f}, median {np.median(ok):.2f} m")
        print(line)
    if hit:
        print("  other crashes:", dict(hit))


if __name__ == "__main__":
    main()
