"""What ``cildrive bench`` measures.

``bench sim`` steps the batched env with the expert driver
(:class:`cildrive.expert.driver.ExpertDriver`: pure pursuit on the route with obstacle
avoidance) so that vehicles drive realistic views instead of crashing at once, and
reports camera frames rendered and simulated per second: ``envs * steps / seconds``, the
median of ``repeats`` timed runs after a warm-up. The expert's own time is measured apart
(``driver_ms_per_step``) and left out of ``fps``, which is the env's. It also times the two
halves of a step apart (physics with collisions, and rendering with read-back) so that a
shortfall can be located.

``bench collect`` (:func:`bench_collect`) times ``cildrive collect`` itself, and with
``memory`` samples the resident memory of this process and its workers
(:class:`cildrive.core.memory.RssSampler`) to report its growth per 1,000 frames.
``bench eval`` lives in :mod:`cildrive.pipelines.bench_eval`.

``bench train`` (:func:`bench_train`) times the real training step
(:class:`cildrive.training.train.Stepper`: autocast by the config's precision, loss, backward,
Adam) on synthetic batches at the config's input and batch size, and the runtime's
inference path at batch 1 (:class:`cildrive.policy.predictor.Predictor`: resize of a
camera frame, the network in eval mode, decoding).
"""

from __future__ import annotations

import contextlib
import math
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cildrive.core.errors import ConfigError
from cildrive.core.memory import RssSampler, memory_report
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.expert.driver import ExpertDriver
from cildrive.pipelines.bench_eval import MEMORY_AUTO_FRAMES
from cildrive.policy.device import cpu_has_bf16, pick_device
from cildrive.policy.network import BRANCH_OF_PURPOSE, BranchedPolicy
from cildrive.policy.predictor import Predictor
from cildrive.rollout.collect import CollectRequest, collect
from cildrive.sim.config import ActionMode, SimConfig
from cildrive.sim.env import make_config
from cildrive.sim.vector_env import CILDriveVectorEnv
from cildrive.training.config import load_config
from cildrive.training.train import Stepper

MEMORY_INTERVAL_S = 0.25  # bench collect: RSS sampled this often [s]
MEMORY_WARMUP_SHARE = 0.2  # and fitted after this share of the collection's frames


def bench_sim(
    scene: str = "parking_lot", envs: int = 1, steps: int = 200, repeats: int = 5,
    warmup: int = 20, width: int = 360, height: int = 120, seed: int = 0,
) -> dict[str, Any]:
    """Frames per second of the batched env; see the module docstring."""

    config = make_config(SimConfig(action_mode=ActionMode.STEER_SPEED),
                         camera={"width": width, "height": height})
    env = CILDriveVectorEnv(num_envs=envs, scene=scene, config=config)

    expert = ExpertDriver(env.scene, config.vehicle)  # plans each new route itself
    try:
        env.reset(seed=seed)
        for _ in range(warmup):
            env.step(expert.act(None, env.batch))
        fps_runs, physics_ms, render_ms, driver_ms = [], [], [], []
        for _ in range(repeats):
            t_phys = t_render = t_driver = 0.0
            t0 = time.perf_counter()
            for _ in range(steps):
                t1 = time.perf_counter()
                a = expert.act(None, env.batch)
                t2 = time.perf_counter()
                env.step(a)
                t3 = time.perf_counter()
                env.batch.render()
                t_render += time.perf_counter() - t3
                t_phys += t3 - t2
                t_driver += t2 - t1
            # The extra render and the expert are timed apart.
            elapsed = time.perf_counter() - t0 - t_render - t_driver
            fps_runs.append(envs * steps / elapsed)
            render_ms.append(1e3 * t_render / steps)
            physics_ms.append(1e3 * (t_phys / steps) - render_ms[-1])
            driver_ms.append(1e3 * t_driver / steps)
        renderer = env.batch.renderer
        gl = getattr(renderer, "gl_renderer", "") if renderer is not None else ""
    finally:
        env.close()
    return {
        "benchmark": "sim",
        "scene": scene,
        "envs": envs,
        "width": width,
        "height": height,
        "steps": steps,
        "repeats": repeats,
        "fps": statistics.median(fps_runs),
        "fps_runs": fps_runs,
        "render_ms_per_step": statistics.median(render_ms),
        "physics_ms_per_step": statistics.median(physics_ms),
        "driver_ms_per_step": statistics.median(driver_ms),
        "gl_renderer": gl,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
    }


def collect_episodes_for(frames: int, route_length_m: float) -> int:
    """Episodes enough for ``frames`` frames: a car that makes its route (at least
    ``route_length_m`` long) at the cruise speed or slower takes at least
    ``route_length_m / cruise_speed_mps / control_dt_s`` steps."""
    sim = SimConfig()
    steps = route_length_m / sim.cruise_speed_mps / sim.control_dt_s
    least = max(1, math.floor(steps + 1e-9))  # 143.99999... is 144 steps
    return max(1, math.ceil(frames / least))


def bench_collect(
    scene: str = "parking_lot", episodes: int = 8, repeats: int = 3, workers: int = 1,
    batch_size: int = 8, route_length_m: float = 60.0, seed: int = 0,
    frames: int | None = None, memory: bool | None = None,
) -> dict[str, Any]:
    """Frames recorded to disk per second by ``cildrive collect`` (simulation, camera,
    expert and the HDF5 writer together), and the file's bytes per frame; the median of
    ``repeats`` collections into a temporary folder.

    ``frames`` replaces ``episodes`` by :func:`collect_episodes_for` (at least that many
    frames unless episodes end early). With ``memory`` (None: when a collection records
    ``MEMORY_AUTO_FRAMES`` frames or more) an :class:`cildrive.core.memory.RssSampler`
    samples the RSS of this process and its workers every ``MEMORY_INTERVAL_S``; the
    samples are placed on the frame axis at the collection's mean rate, and ``memory``
    (the last repeat's) fits the growth after the first ``MEMORY_WARMUP_SHARE`` of them.
    """
    if frames is not None:
        episodes = collect_episodes_for(frames, route_length_m)
    rates, sizes, recorded = [], [], 0
    report: dict[str, Any] | None = None
    with tempfile.TemporaryDirectory(prefix="cildrive-bench-") as tmp:
        for k in range(repeats):
            out = Path(tmp) / f"run{k}.h5"
            req = CollectRequest(scenes=(scene,), episodes=episodes, seed=seed, out=str(out),
                                 workers=workers, batch_size=batch_size,
                                 route_length_m=route_length_m, progress=False)
            sample = bool(memory) or (memory is None and (frames or 0) >= MEMORY_AUTO_FRAMES)
            with RssSampler(MEMORY_INTERVAL_S) if sample else contextlib.nullcontext() as rss:
                t0 = time.perf_counter()
                summary = collect(req)
                elapsed = time.perf_counter() - t0
            recorded = summary["frames"]
            rates.append(recorded / elapsed)
            sizes.append(out.stat().st_size / max(recorded, 1))
            if rss is not None:
                report = _collect_memory(rss.samples, recorded, elapsed)
            out.unlink()  # a long collection's files need not pile up
    return {
        "benchmark": "collect",
        "scene": scene,
        "episodes": episodes,
        "frames": recorded,
        "workers": workers,
        "batch_size": batch_size,
        "repeats": repeats,
        "frames_per_s": statistics.median(rates),
        "frames_per_s_runs": rates,
        "bytes_per_frame": statistics.median(sizes),
        "memory": report,
        "cpus": os.cpu_count(),
    }


def _collect_memory(samples: Sequence[tuple[float, int, int]], frames: int,
                    elapsed_s: float) -> dict[str, Any]:
    """The memory report of a collection's RSS samples (seconds, bytes, processes)."""
    rate = frames / elapsed_s  # [frames/s]
    report = memory_report([t * rate for t, _, _ in samples], [r for _, r, _ in samples],
                           [n for _, _, n in samples],
                           warmup_frames=MEMORY_WARMUP_SHARE * frames)
    report["frames_axis"] = "time x mean rate"
    return report


def bench_train(config: str | os.PathLike[str] = "cpu", *, overrides: Sequence[str] = (),
                steps: int = 10, repeats: int = 5, warmup: int = 2, infer_frames: int = 20,
                camera_hw: tuple[int, int] = (120, 360)) -> dict[str, Any]:
    """Training images per second and inference latency of a config, untrained weights.

    ``warmup`` untimed steps, then ``repeats`` timed runs of ``steps`` training steps on
    one seeded synthetic batch (``optim.batch_size`` images at the input size, purposes
    and labels drawn uniformly); ``train_images_per_s`` is the median run. Then
    ``infer_ms_per_frame``: the median over ``infer_frames`` single-frame predictions
    (after three untimed ones) of a ``camera_hw`` camera frame through ``Predictor`` on
    the same weights, in the config's precision as the runtime (``infer_precision``).
    """

    for name, value, low in (("steps", steps, 1), ("repeats", repeats, 1),
                             ("warmup", warmup, 0), ("infer_frames", infer_frames, 1)):
        if value < low:
            raise ConfigError(f"--{name.replace('_', '-')}: must be at least {low}, got {value}")
    cfg = load_config(config, overrides)
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    device = pick_device(cfg.train.device)
    torch.manual_seed(cfg.train.seed)
    m, b = cfg.model, cfg.optim.batch_size
    model = BranchedPolicy(m).to(device).to(memory_format=torch.channels_last)  # as training
    stepper = Stepper(model, cfg, device, steps_per_epoch=warmup + steps * repeats)
    gen = torch.Generator().manual_seed(cfg.train.seed)
    batch = {
        "image": torch.randint(0, 256, (b, 3, m.input_height, m.input_width), generator=gen,
                               dtype=torch.uint8).contiguous(memory_format=torch.channels_last),
        "branch": torch.randint(0, len(PURPOSE_ORDER), (b,), generator=gen),
        "label": torch.randint(0, m.num_classes, (b,), generator=gen),
        "speed": torch.rand(b, generator=gen) * 6.0,
    }
    batch = {k: v.to(device) for k, v in batch.items()}
    for _ in range(warmup):
        stepper.step(batch)  # returns the loss as a float: waits for the device
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            stepper.step(batch)
        rates.append(b * steps / (time.perf_counter() - t0))
    precision = _precision_name(stepper.dtype)
    parameters = sum(p.numel() for p in model.parameters())
    state = {k: v.cpu() for k, v in model.state_dict().items()}
    del stepper, batch, model

    predictor = Predictor({"config": cfg.to_dict(), "model": state,
                           "branch_of_purpose": dict(BRANCH_OF_PURPOSE),
                           "camera_hw": list(camera_hw)}, file="<bench>", device=str(device))
    rng = np.random.default_rng(cfg.train.seed)
    frame = rng.integers(0, 256, (1, *camera_hw, 3), dtype=np.uint8)
    purpose, speed = np.zeros(1, dtype=np.int64), np.full(1, 3.0)
    latencies = []
    for k in range(3 + infer_frames):
        t0 = time.perf_counter()
        predictor.predict(frame, purpose, speed)  # returns numpy: waits for the device
        if k >= 3:
            latencies.append(1e3 * (time.perf_counter() - t0))
    return {
        "benchmark": "train",
        "config": cfg.name,
        "overrides": list(overrides),
        "backbone": m.backbone,
        "branching": m.branching.value,
        "parameters": parameters,
        "input": f"{m.input_height} x {m.input_width}",
        "precision": precision,
        "batch_size": b,
        "steps": steps,
        "repeats": repeats,
        "warmup": warmup,
        "train_images_per_s": statistics.median(rates),
        "train_images_per_s_runs": rates,
        "infer_ms_per_frame": statistics.median(latencies),
        "infer_camera_hw": list(camera_hw),
        "infer_precision": _precision_name(predictor.dtype),
        "device": str(device),
        "threads": torch.get_num_threads(),
        "cpu_bf16": cpu_has_bf16(),
        "torch": torch.__version__,
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
    }


def _precision_name(dtype: Any) -> str:
    """``bf16`` for bf16 autocast, ``fp32`` for none (None)."""
    return "fp32" if dtype is None else str(dtype).removeprefix("torch.").replace(
        "bfloat16", "bf16")
