"""A minimal steering controller for simulator tests and quick experiments.

It reads the batch's routes (privileged state), so it is no policy; the benchmarks and
the datasets drive with the expert (:mod:`cildrive.expert`).
"""

from __future__ import annotations

import math

import numpy as np

from cildrive.sim.vector_env import CILDriveVectorEnv

LOOKAHEAD_M = 5.0


def tracking_actions(env: CILDriveVectorEnv) -> np.ndarray:
    """Pure-pursuit steering towards a point ``LOOKAHEAD_M`` ahead on each route (a
    minimal controller for simulator tests; the benchmark drives with the expert)."""
    b = env.batch
    poses = b.vehicles.poses()
    wheelbase = b.config.vehicle.wheelbase_m
    out = np.zeros((env.num_envs, 2))
    out[:, 1] = b.config.cruise_speed_mps
    for i, route in enumerate(b.routes):
        if route is None:
            continue
        k = min(int(np.searchsorted(route.arc_m, b.progress_m[i] + LOOKAHEAD_M)),
                len(route.points) - 1)
        dx, dy = route.points[k] - poses[i, :2]
        alpha = math.atan2(dy, dx) - poses[i, 2]
        ld = max(math.hypot(dx, dy), 1e-3)
        delta = math.atan2(2.0 * wheelbase * math.sin(alpha), ld)
        out[i, 0] = delta * b.config.vehicle.steering_ratio / b.config.vehicle.max_steer_wheel_rad
    return out
