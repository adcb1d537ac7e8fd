"""What ``cildrive bench eval`` measures: frames per second while a learned policy drives.

The path is closed-loop evaluation's (:func:`cildrive.rollout.evaluate.run_evaluation`):
the harness (:func:`cildrive.rollout.harness.run_episodes`) drives ``envs`` cars at once
in one batched env, the camera rendered at the checkpoint's size, and every step the
policy (:class:`cildrive.policy.runtime.PolicyDriver`, built by
:func:`cildrive.rollout.drivers.make_driver`) decides every car's steering in one
batched forward pass. A car whose episode ends takes the next run in the same step, so
all ``envs`` cars drive at every step: ``frames`` = ``envs`` x steps, and the number of
images the predictor was given (``decisions``) equals it.

``warmup`` untimed steps come first (imports, first allocations, the renderer's
caches); then ``repeats`` timed stretches of ``ceil(frames / envs)`` steps each, in one
continuous drive, and ``fps`` is the median stretch. A step is timed from one call of
the driver to the next, so it holds everything the harness does. Its parts:
``render_ms_per_step`` (``DriveBatch.render``: the camera and read-back, also for the
cars reset in that step), ``inference_ms_per_step`` (the policy: resize and tensor
conversion, the network, decoding, the low-pass filter and speed rule),
``physics_ms_per_step`` (``DriveBatch.step``: vehicle dynamics, collisions, route
progress and deviation checks, purposes), with ``--dagger`` ``expert_ms_per_step`` (the
expert's labels) and ``record_ms_per_step`` (buffering frames, writing finished
episodes), and ``other_ms_per_step`` (the rest: the harness's bookkeeping, clearances,
resets but their rendering).

With ``dagger=True`` the same drive records a dataset as ``cildrive collect
--checkpoint C --workers 1`` does: the ``dagger`` driver
(:class:`cildrive.rollout.drivers.LearnerDriven`: the expert labels every frame, the
learner steers), a :class:`cildrive.data.writer.RolloutRecorder` and a
:class:`cildrive.data.writer.DatasetWriter` into a temporary folder.

With ``memory`` (on by itself from :data:`MEMORY_AUTO_FRAMES` timed frames) RSS is
sampled after every step and ``memory`` reports its growth per 1,000 frames over the
timed stretches (:func:`cildrive.core.memory.memory_report`).
"""

from __future__ import annotations

import math
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch

from cildrive.core.errors import ConfigError
from cildrive.core.memory import memory_report, tree_rss_bytes
from cildrive.data.writer import DatasetWriter, RolloutRecorder
from cildrive.navigation.planner import Plan
from cildrive.rollout.drivers import load_policy, make_driver, policy_camera
from cildrive.rollout.harness import Driver, evaluation_sim_config, run_episodes
from cildrive.sim.scene_io import load_scene

MEMORY_AUTO_FRAMES = 20_000  # timed frames from which memory is always reported


class _Enough(Exception):
    """Raised by the timing driver at the first step past the timed ones."""


class _Clock:
    """Per-step time of each part, and the start of every step."""

    def __init__(self, total_steps: int, memory: bool, envs: int):
        self.total_steps, self.memory, self.envs = total_steps, memory, envs
        self.step = -1  # the step under way
        self.starts: list[float] = []
        self.parts: dict[str, list[float]] = {}
        self.frames = self.decisions = 0  # in all steps so far
        self.frames_by_step: list[int] = []
        self.decisions_by_step: list[int] = []
        self.rss: list[tuple[int, int, int]] = []  # (frames done, bytes, processes)

    def add(self, part: str, seconds: float) -> None:
        if self.step >= 0:
            self.parts.setdefault(part, [0.0] * self.total_steps)[self.step] += seconds

    def timed(self, part: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.add(part, time.perf_counter() - t0)
        return wrapper

    def next_step(self) -> None:
        """A step begins (the driver is asked); the one before it is complete."""
        now = time.perf_counter()
        if self.step >= 0:
            self.frames_by_step.append(self.frames)
            self.decisions_by_step.append(self.decisions)
        if self.memory:
            got = tree_rss_bytes()
            if got is not None:
                self.rss.append((self.frames, *got))
        self.starts.append(now)
        if self.step + 1 >= self.total_steps:
            raise _Enough
        self.step += 1


class _TimedDriver:
    """Wraps the driver: starts each step on the clock, times the driver, and on its
    first call puts timers on the batch's render and step."""

    def __init__(self, inner: Any, clock: _Clock, act_part: str):
        self.inner, self.clock, self.act_part = inner, clock, act_part
        self._act = clock.timed(act_part, inner.act)
        self._batch: Any = None

    def reset(self, slot: int, plan: Plan, rng: np.random.Generator) -> None:
        self.inner.reset(slot, plan, rng)

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        if batch is not self._batch:
            self._batch = batch  # instance attributes shadow the methods
            batch.render = self.clock.timed("render", batch.render)
            batch.step = self.clock.timed("physics", batch.step)
        self.clock.next_step()
        return np.asarray(self._act(obs, batch))


class _TimedDagger(_TimedDriver):
    """DAgger's driver: ``act`` is the expert's labels, ``execute`` the learner's."""

    def __init__(self, inner: Any, clock: _Clock):
        super().__init__(inner, clock, "expert")
        self._execute = clock.timed("inference", inner.execute)

    def execute(self, obs: dict[str, np.ndarray], labels: np.ndarray) -> np.ndarray:
        return np.asarray(self._execute(obs, labels))


def _check(name: str, value: int, low: int) -> None:
    if value < low:
        raise ConfigError(f"--{name}: must be at least {low}, got {value}")


def bench_eval(
    checkpoint: str | os.PathLike[str], *, scene: str = "narrow_track", envs: int = 16,
    frames: int = 1600, repeats: int = 3, warmup: int = 10, seed: int = 0,
    dagger: bool = False, memory: bool | None = None, device: str = "cpu",
    threads: int | None = None,
) -> dict[str, Any]:
    """Frames per second of the policy driving ``envs`` cars; see the module docstring.

    ``frames`` per timed stretch is rounded up to a multiple of ``envs``. ``memory=None``
    samples RSS only when the timed frames reach :data:`MEMORY_AUTO_FRAMES`. ``threads``
    sets torch's intra-op threads for the whole process (None: leave them as they are).
    """
    for name, value, low in (("envs", envs, 1), ("frames", frames, 1),
                             ("repeats", repeats, 1), ("warmup", warmup, 0)):
        _check(name, value, low)
    if threads is not None:
        _check("threads", threads, 1)
        torch.set_num_threads(threads)
    predictor = load_policy(checkpoint, device=device)
    steps = math.ceil(frames / envs)
    timed_frames = envs * steps * repeats
    sample_memory = bool(memory) or (memory is None and timed_frames >= MEMORY_AUTO_FRAMES)
    clock = _Clock(warmup + steps * repeats, sample_memory, envs)

    predict = predictor.predict

    def counted(images: np.ndarray, *args: Any) -> np.ndarray:
        clock.decisions += int(np.asarray(images).shape[0])
        return predict(images, *args)

    setattr(predictor, "predict", counted)  # noqa: B010  (shadows the method)
    scene_obj = load_scene(scene, need_starts=True)
    sim = evaluation_sim_config(camera=policy_camera(predictor), render=True)
    inner = make_driver("dagger" if dagger else "policy", scene_obj, sim, predictor=predictor)
    driver: Driver = (_TimedDagger(inner, clock) if dagger
                      else _TimedDriver(inner, clock, "inference"))
    # every episode lasts a step at least: enough runs that no car ever waits
    runs = envs * (clock.total_steps + 1)
    ended = [0]

    def on_step(run_id: int, step: dict[str, Any]) -> None:
        clock.frames += 1

    def on_end(run_id: int, result: Any) -> None:
        ended[0] += 1

    def drive(on_step: Callable[..., None], on_end: Callable[..., None]) -> None:
        try:
            run_episodes(scene_obj, driver, runs=runs, seed=seed, sim_config=sim,
                         batch_size=envs, on_step=on_step, on_episode_end=on_end,
                         progress=False)
        except _Enough:
            return
        raise RuntimeError("bench eval: the runs ran out before the timed steps did")

    recorded: dict[str, Any] = {}
    if dagger:
        with tempfile.TemporaryDirectory(prefix="cildrive-bench-") as tmp:
            out = Path(tmp) / "dagger.h5"
            meta = {"configs": {"sim": asdict(sim)}, "seeds": {"seed": seed},
                    "learner": {"checkpoint": str(checkpoint), "expert_share": 0.0}}
            with DatasetWriter(out, metadata=meta, scenes=[scene_obj],
                               image_shape=(sim.camera.height, sim.camera.width, 3)) as w:
                rec = RolloutRecorder(w, scene_index=0, run_ids=range(runs))

                def record_step(run_id: int, step: dict[str, Any]) -> None:
                    on_step(run_id, step)
                    rec.on_step(run_id, step)

                def record_end(run_id: int, result: Any) -> None:
                    on_end(run_id, result)
                    rec.on_episode_end(run_id, result)

                drive(clock.timed("record", record_step), clock.timed("record", record_end))
                episodes_written, frames_written = w.num_episodes, w.num_frames
            recorded = {"episodes_written": int(episodes_written),
                        "frames_written": int(frames_written),
                        "bytes_per_frame": out.stat().st_size / max(int(frames_written), 1)}
    else:
        drive(on_step, on_end)
    return _result(clock, {"checkpoint": str(checkpoint), "scene": scene, "envs": envs,
                           "steps": steps, "repeats": repeats, "warmup": warmup,
                           "dagger": dagger, "episodes_ended": ended[0],
                           "recorded": recorded, "camera_hw": list(predictor.camera_hw),
                           "device": str(predictor.device),
                           "precision": predictor.info.get("precision")})


def _result(clock: _Clock, ctx: dict[str, Any]) -> dict[str, Any]:
    warmup, steps, repeats, envs = ctx["warmup"], ctx["steps"], ctx["repeats"], ctx["envs"]
    starts = clock.starts  # one more than the steps: the call that stopped the drive
    fps_runs, totals, others = [], [], []
    per_part: dict[str, list[float]] = {p: [] for p in clock.parts}
    for k in range(repeats):
        a, b = warmup + k * steps, warmup + (k + 1) * steps
        elapsed = starts[b] - starts[a]
        fps_runs.append(envs * steps / elapsed)
        totals.append(1e3 * elapsed / steps)
        for p, times in clock.parts.items():
            per_part[p].append(1e3 * sum(times[a:b]) / steps)
        others.append(totals[-1] - sum(v[-1] for v in per_part.values()))
    first, last = warmup, warmup + steps * repeats  # the timed steps
    frames_done = np.asarray(clock.frames_by_step)
    decisions_done = np.asarray(clock.decisions_by_step)
    base_f = int(frames_done[first - 1]) if first else 0
    base_d = int(decisions_done[first - 1]) if first else 0
    ms = {p: statistics.median(v) for p, v in per_part.items()}
    dagger = ctx["dagger"]
    out: dict[str, Any] = {
        "benchmark": "eval",
        "mode": "dagger" if dagger else "policy",
        "checkpoint": ctx["checkpoint"],
        "scene": ctx["scene"],
        "envs": envs,
        "camera_hw": ctx["camera_hw"],
        "steps": steps,
        "repeats": repeats,
        "warmup": warmup,
        "frames": int(frames_done[last - 1]) - base_f,
        "decisions": int(decisions_done[last - 1]) - base_d,
        "episodes_ended": ctx["episodes_ended"],
        "fps": statistics.median(fps_runs),
        "fps_runs": fps_runs,
        "step_ms": statistics.median(totals),
        "render_ms_per_step": ms.get("render", 0.0),
        "inference_ms_per_step": ms.get("inference", 0.0),
        "physics_ms_per_step": ms.get("physics", 0.0),
        "other_ms_per_step": statistics.median(others),
    }
    if dagger:
        out["expert_ms_per_step"] = ms.get("expert", 0.0)
        out["record_ms_per_step"] = ms.get("record", 0.0)
        out.update(ctx["recorded"])
    out["memory"] = None
    if clock.memory:  # the samples of the timed steps only
        timed = [s for s in clock.rss if s[0] >= base_f]
        out["memory"] = memory_report([f - base_f for f, _, _ in timed],
                                      [r for _, r, _ in timed], [n for _, _, n in timed],
                                      warmup_frames=0.0)
    out.update({"device": ctx["device"], "precision": ctx["precision"],
                "threads": torch.get_num_threads(), "cpus": os.cpu_count(),
                "machine": platform.machine()})
    return out
