"""Synthetic episodes and the writer benchmark: data to test and time the writer without a renderer.

:func:`synthetic_images` makes render-like frames, :func:`synthetic_episode` a made-up
episode from a seed, and :func:`bench_writer` times :class:`~cildrive.data.writer.DatasetWriter`
on them.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.outcomes import ENDED
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.core.units import FULL_LOCK_WHEEL_DEG
from cildrive.data.format import DEFAULT_COMPRESSION, FRAME_RATE_HZ, EpisodeData
from cildrive.data.writer import DatasetWriter


def synthetic_images(n: int, image_shape: Sequence[int] = (120, 360, 3),
                     seed: int = 0) -> np.ndarray:
    """Render-like frames: a sky gradient, a textured road in perspective, boxes, noise.

    They compress about as well as the simulator's camera frames (LZ4 ratio 3.3 against
    3.5 for rendered frames of both built-in scenes), unlike random noise, so that a
    writer benchmark means something without a renderer.
    """
    h, w, _ = (int(v) for v in image_shape)
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    horizon = 0.42 * h
    sky = np.stack([150 + 60 * yy / h, 180 + 40 * yy / h, 235 + 0 * yy], -1)
    ground = np.stack([110 + 0 * yy, 112 + 0 * yy, 108 + 0 * yy], -1)
    # blocky texture and sparse sensor noise: as many equal neighbouring pixels as a render
    texture = np.kron(rng.normal(0, 6, (-(-h // 4), -(-w // 4), 1)),
                      np.ones((4, 4, 1)))[:h, :w].astype(np.float32)
    out = np.empty((n, h, w, 3), np.uint8)
    for t in range(n):
        depth = np.maximum(yy - horizon, 1.0) / (h - horizon)
        centre = w / 2 + 0.25 * w * np.sin(0.05 * t) * (1 - depth)
        road = np.abs(xx - centre) < (0.08 * w + 0.45 * w * depth)
        img = np.where((yy < horizon)[..., None], sky, ground)
        img = np.where((road & (yy >= horizon))[..., None], np.float32(70), img)
        edge = np.abs(np.abs(xx - centre) - (0.08 * w + 0.45 * w * depth)) < 1.0 + 2 * depth
        img = np.where((edge & (yy >= horizon))[..., None], np.float32(230), img)
        for k in range(6):  # obstacles drifting past
            cx = (w * (0.1 + 0.16 * k) + 3 * t * (1 + k % 3)) % (w + 40) - 20
            cy, bw, bh = horizon + 4 + 3 * (k % 3), 14 + 4 * (k % 4), 8 + 3 * (k % 3)
            box = (np.abs(xx - cx) < bw) & (yy > cy - bh) & (yy < cy + bh / 2)
            colour = np.array([40 + 35 * k, 160 - 20 * k, 60 + 25 * (k % 3)], np.float32)
            img = np.where(box[..., None], colour, img)
        img = img + np.roll(texture, t, axis=1) * (yy >= horizon)[..., None]
        img = img + (rng.random((h, w, 1)) < 0.1) * rng.normal(0, 2, (h, w, 1))
        out[t] = np.clip(img, 0, 255).astype(np.uint8)
    return out


def synthetic_episode(run_id: int, length: int, image_shape: Sequence[int] = (120, 360, 3),
                      *, scene_index: int = 0, seed: int = 0,
                      images: np.ndarray | None = None) -> EpisodeData:
    """A made-up episode whose every field is a seeded function of (seed, run_id)."""
    rng = np.random.default_rng([seed, run_id])
    if images is None:
        images = synthetic_images(length, image_shape, seed=seed + run_id)
    t = np.arange(length)
    steer = np.clip(300 * np.sin(0.1 * t + run_id) + rng.normal(0, 20, length),
                    -FULL_LOCK_WHEEL_DEG, FULL_LOCK_WHEEL_DEG)
    frames = {
        "image": images[:length],
        "steer_label_wheel_deg": steer,
        "purpose": rng.integers(0, len(PURPOSE_ORDER), length),
        "speed_mps": 4.0 + rng.random(length),
        "pose_x_m": np.cumsum(rng.random(length)) + 1000.0 * run_id,
        "pose_y_m": np.cumsum(rng.normal(0, 0.1, length)),
        "pose_yaw_rad": rng.uniform(-np.pi, np.pi, length),
        "applied_steer_wheel_deg": np.clip(steer + rng.normal(0, 30, length),
                                           -FULL_LOCK_WHEEL_DEG, FULL_LOCK_WHEEL_DEG),
        "applied_target_speed_mps": np.full(length, 15 / 3.6),
        "target_speed_label_mps": np.clip(15 / 3.6 - np.abs(steer) / 200.0, 0.0, None),
        "crashed": (t == length - 1) & (run_id % 3 == 1),
        "time_s": t / FRAME_RATE_HZ,
    }
    return EpisodeData(run_id=run_id, scene_index=scene_index,
                       outcome=ENDED[run_id % 3].label,
                       route_length_m=50.0 + run_id, noise=run_id % 2 == 1,
                       seed_entropy=seed, spawn_key=(run_id,), frames=frames)


def bench_writer(frames: int = 3000, image_shape: Sequence[int] = (120, 360, 3),
                 episode_frames: int = 200, compression: str = DEFAULT_COMPRESSION,
                 directory: str | os.PathLike[str] | None = None,
                 repeats: int = 3, images: np.ndarray | None = None) -> dict[str, Any]:
    """Frames per second and bytes per frame of the writer alone (best of ``repeats``).

    The frames are made before the clock starts; the time covers building the file,
    every ``write_episode`` (compression included) and closing it. ``images`` (N, H, W, 3)
    uint8, e.g. rendered frames, replace the synthetic ones.
    """
    if images is None:
        images = synthetic_images(min(frames, 500), image_shape)
    image_shape = images.shape[1:]
    lengths = [episode_frames] * (frames // episode_frames)
    if frames % episode_frames:
        lengths.append(frames % episode_frames)
    eps = []
    for r, n in enumerate(lengths):
        reps = -(-n // len(images))
        imgs = np.concatenate([np.roll(images, r, axis=0)] * reps)[:n]
        eps.append(synthetic_episode(r, n, image_shape, images=imgs))
    meta = {"configs": {}, "seeds": {}, "command_line": "bench_writer"}
    times, size = [], 0
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        for k in range(repeats):
            path = Path(tmp) / f"bench{k}.h5"
            t0 = time.perf_counter()
            with DatasetWriter(path, metadata=meta, image_shape=image_shape,
                               compression=compression, scenes=[("bench", "name: bench\n")]) as w:
                for ep in eps:
                    w.write_episode(ep)
            times.append(time.perf_counter() - t0)
            size = path.stat().st_size
            path.unlink()
    raw = int(np.prod(image_shape))
    return {
        "benchmark": "writer", "compression": compression, "frames": frames,
        "image_shape": list(image_shape), "episode_frames": episode_frames,
        "frames_per_s": frames / min(times), "frames_per_s_runs": [frames / t for t in times],
        "bytes_per_frame": size / frames, "compression_ratio": raw * frames / size,
    }
