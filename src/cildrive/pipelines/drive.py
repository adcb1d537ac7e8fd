"""Watching one run: a learned policy (or the expert) driving, recorded as .mp4 or .gif.

``cildrive drive --checkpoint C --scene SCENE -o run.mp4 [--seed K] [--run R]`` drives
run ``R`` of seed ``K`` (the same start and route as run ``R`` of ``cildrive evaluate
--seed K`` with the same scene and route length) through the closed-loop harness and
writes one video frame per control step (10 per second, real time), each composed by
:class:`cildrive.viz.overlay.OverlayFrames` (camera, map inset, purpose, steering). The
last frame is held for a second. The route comes from the plan the harness hands the
driver; only this recorder looks at it, never the policy. MP4 goes through the
ffmpeg binary of the ``imageio-ffmpeg`` wheel, GIF through Pillow; the file is written
under a temporary name and moved into place when complete.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.errors import CildriveError
from cildrive.core.outcomes import Outcome
from cildrive.policy.predictor import Predictor
from cildrive.policy.runtime import RuntimeConfig
from cildrive.rollout.drivers import (
    DRIVERS,
    load_policy,
    make_driver,
    policy_camera,
    resolve_driver,
)
from cildrive.rollout.evaluate import describe_deviation
from cildrive.rollout.harness import Driver, EpisodeResult, evaluation_sim_config, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import load_scene
from cildrive.viz.overlay import OverlayFrames
from cildrive.viz.video import VIDEO_SUFFIXES, VideoWriter

FPS = 10.0  # one frame per control step: real time
HOLD_S = 1.0  # the last frame stays this long


class _Watched:
    """Forwards to the driver, keeping the plan's route for the inset."""

    def __init__(self, inner: Driver):
        self.inner = inner
        self.route_xy: np.ndarray | None = None

    def reset(self, slot: int, plan: Any, rng: np.random.Generator) -> None:
        self.route_xy = np.asarray(plan.route.points, dtype=np.float64)
        self.inner.reset(slot, plan, rng)

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        return self.inner.act(obs, batch)


def describe(result: EpisodeResult) -> str:
    """One line on how a run went."""
    head = f"run {result.run_id} from {result.start}: {result.outcome}"
    if result.outcome == Outcome.CRASH.label and result.crash:
        c = result.crash
        what = (f"into {c['obstacle_id']} ({c['obstacle_kind']})" if c.get("obstacle_id")
                else f"into {c['agent_id']} (a moving {c['agent_kind']})" if c.get("agent_id")
                else "off the drivable area")
        return (f"{head} {what} at ({c['x']:.1f}, {c['y']:.1f}) after "
                f"{result.duration_s:.1f} s, {result.distance_m:.1f} m")
    if result.outcome == Outcome.ROUTE_DEVIATION.label:
        return (f"{head}: {describe_deviation(result.deviation)}, "
                f"{result.distance_m:.1f} m driven")
    return (f"{head} after {result.duration_s:.1f} s, {result.distance_m:.1f} m, route "
            f"completion {100 * result.route_completion:.0f} %")


def drive(scene: str, out: str | os.PathLike[str], *, driver: str | None = None,
          checkpoint: str | os.PathLike[str] | None = None,
          predictor: Predictor | None = None, runtime_config: RuntimeConfig | None = None,
          device: str = "cpu", decode: str | None = None, seed: int = 0, run: int = 0,
          sim_overrides: dict[str, Any] | None = None, scale: int = 2,
          fps: float = FPS) -> dict[str, Any]:
    """Record run ``run`` of ``seed`` as the video ``out``; returns a summary.

    Drivers as for :func:`cildrive.pipelines.evaluate.evaluate` (the expert by default, or
    the learned policy of ``checkpoint`` or ``predictor`` with ``runtime_config``). The
    summary holds ``path``, ``frames``, ``description`` (one line) and ``run`` (the run's
    :meth:`~cildrive.rollout.harness.EpisodeResult.summary`). An existing ``out`` is replaced.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise CildriveError(f"{out}: unknown video type {out.suffix!r}; use one of "
                            f"{VIDEO_SUFFIXES}")
    if run < 0 or scale < 1:
        raise CildriveError(f"drive: need --run >= 0 and --scale >= 1, got {run}, {scale}")
    name = resolve_driver(driver, checkpoint is not None or predictor is not None)
    overrides = dict(sim_overrides or {})
    if DRIVERS[name].needs_policy and predictor is None:
        assert checkpoint is not None  # resolve_driver chose the policy for it
        predictor = load_policy(checkpoint, device=device, decode=decode)
    if predictor is not None:
        overrides["camera"] = policy_camera(predictor, overrides.get("camera"))
    scene_obj = load_scene(scene, need_starts=True)
    try:
        sim_config = evaluation_sim_config(**{**overrides, "render": True})
    except TypeError as exc:
        raise CildriveError(f"sim: {exc}") from None
    options = {"predictor": predictor, "runtime_config": runtime_config} if predictor else {}
    made: dict[str, Any] = {}

    def make(sc: Scene, cfg: SimConfig) -> Driver:
        made["driver"] = make_driver(name, sc, cfg, **options)
        made["watched"] = _Watched(made["driver"])
        return made["watched"]

    sink = VideoWriter(out, fps=fps)
    frames: list[OverlayFrames] = []

    def on_step(run_id: int, step: dict[str, Any]) -> None:
        if not frames:
            policy = made["driver"] if name == "policy" else None  # shows its raw output
            camera_hw = (sim_config.camera.height, sim_config.camera.width)
            frames.append(OverlayFrames(scene_obj, camera_hw, scale, made["watched"], policy,
                                        sink))
        frames[0](run_id, step)

    with sink:  # the file appears only when complete; a failure leaves ``out`` as it was
        (result,) = run_episodes(scene_obj, make, runs=run + 1, run_ids=[run], seed=seed,
                                 sim_config=sim_config, batch_size=1, on_step=on_step,
                                 progress=False)
        last = frames[0].last if frames else None
        if last is not None:
            for _ in range(round(HOLD_S * fps)):
                sink.send(last)
    return {"path": str(out), "frames": frames[0].frames if frames else 0,
            "description": describe(result), "run": result.summary()}
