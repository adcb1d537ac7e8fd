"""Recording expert demonstrations: ``cildrive collect``.

The expert drives seeded episodes through the closed-loop harness
(:func:`cildrive.rollout.harness.run_episodes`) with the camera on; every control step (10 Hz)
becomes a frame of the dataset (``docs/dataset.md``). Episodes of scene ``j`` get the
global run ids ``j * episodes .. (j + 1) * episodes - 1``; run ``r`` of a scene draws from
``SeedSequence(seed).spawn(episodes)[r]``, so the file depends on the seed and the
request only: not on the batch size, nor on the number of workers.

With ``workers > 1``, worker processes each drive a share of the runs and send finished
episodes to this process, which alone writes the file, in run order. Whatever the number
of workers, a collection killed at any moment leaves a file holding every episode
written so far, and ``resume`` drives only the runs the file lacks.

With a ``checkpoint`` (``cildrive collect --checkpoint C``), the learned policy drives and
the expert labels every frame (:class:`cildrive.rollout.drivers.LearnerDriven`, one
round of DAgger, Ross et al. 2011); the recorded ``applied_*`` fields are then the
policy's commands.

Scenes may be generated ones (``generated:KIND:SEED[:any-materials]``, or a range with
``collect --generated KIND:A-B``), for data from a distribution of layouts; their seeds
must lie outside :data:`cildrive.sim.generator.TEST_GENERATOR_SEEDS`, which the benchmark
keeps for its unseen layouts, and :data:`~cildrive.sim.generator.VALIDATION_GENERATOR_SEEDS`
(the validation suite's): collecting there is refused.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import queue as queue_mod
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from cildrive.core.checks import integer
from cildrive.core.detached import die_with_parent, payload, run_detached
from cildrive.core.errors import CildriveError
from cildrive.data.reader import Dataset
from cildrive.data.writer import DatasetWriter, RolloutRecorder
from cildrive.expert.driver import ExpertConfig
from cildrive.expert.noise import NoiseConfig
from cildrive.navigation.purpose import PurposeConfig
from cildrive.policy.predictor import Predictor
from cildrive.rollout.cluster import connect
from cildrive.rollout.drivers import load_policy, make_driver
from cildrive.rollout.harness import Driver, evaluation_sim_config, run_episodes
from cildrive.rollout.settings import CollectionConfig
from cildrive.sim.camera import CameraConfig
from cildrive.sim.config import SimConfig
from cildrive.sim.generator import (
    TEST_GENERATOR_SEEDS,
    VALIDATION_GENERATOR_SEEDS,
    is_generated_spec,
    parse_spec,
)
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import load_scene

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class CollectRequest:
    """What to record."""

    scenes: tuple[str, ...]
    episodes: int  # per scene
    seed: int
    out: str
    workers: int = 1
    batch_size: int = 8
    mode: str = "create"  # create, resume or force
    noise: bool = False  # steering-noise injection (off in the paper)
    noise_probability: float | None = None  # share of noisy episodes; None: NoiseConfig's
    route_length_m: float = 150.0
    width: int = 360
    height: int = 120
    progress: bool = True
    sim_overrides: dict[str, Any] = field(default_factory=dict)
    checkpoint: str | None = None  # DAgger: this policy drives, the expert labels
    expert_share: float = 0.0  # DAgger: share of episodes the expert drives instead
    expert: ExpertConfig | None = None  # how the expert drives and labels; None: defaults
    # A whole CollectionConfig (``collect --config``); when given, its sim, expert,
    # purpose and noise sections are used instead of the shorthand fields above
    # (route_length_m, width, height, sim_overrides, noise, noise_probability, expert).
    settings: CollectionConfig | None = None
    ray: str | None = None  # a Ray cluster's address (cildrive.rollout.cluster.connect)

    def __post_init__(self) -> None:
        if not self.scenes:
            raise CildriveError("collect: give at least one --scene")
        # the whole request is checked before the output is touched (docs/dataset.md)
        integer(self.seed, "collect: --seed", low=0, error=CildriveError)  # SeedSequence's
        if self.episodes < 1 or self.workers < 1 or self.batch_size < 1:
            raise CildriveError("collect: --episodes, --workers and --batch-size must be >= 1")
        if self.noise_probability is not None and not 0 <= self.noise_probability <= 1:
            raise CildriveError(f"collect: --noise-probability must be in [0, 1], got "
                                f"{self.noise_probability}")
        if not 0 <= self.expert_share <= 1:
            raise CildriveError(f"collect: --expert-share must be in [0, 1], got "
                                f"{self.expert_share}")
        if self.mode not in ("create", "resume", "force"):
            raise CildriveError(f"collect: mode must be create, resume or force, got {self.mode}")
        for seeds, use in ((TEST_GENERATOR_SEEDS, "the benchmark's unseen layouts"),
                           (VALIDATION_GENERATOR_SEEDS, "the validation suite's unseen layouts")):
            reserved = [s for s in self.scenes
                        if is_generated_spec(s) and parse_spec(s).seed in seeds]
            if reserved:
                raise CildriveError(
                    f"collect: {reserved[0]}"
                    f"{f' (and {len(reserved) - 1} more)' if len(reserved) > 1 else ''}: "
                    f"generator seeds {seeds.start}..{seeds.stop - 1} are reserved for {use};"
                    f" collect from other seeds")


def _configs(req: CollectRequest) -> dict[str, Any]:
    if req.settings is not None:
        s = req.settings
        return {"sim": s.sim, "expert": s.expert, "purpose": s.purpose, "noise": s.noise}
    sim = evaluation_sim_config(
        route_length_m=req.route_length_m,
        camera=CameraConfig(width=req.width, height=req.height), **req.sim_overrides,
    )
    return {"sim": sim, "expert": req.expert or ExpertConfig(), "purpose": PurposeConfig(),
            "noise": _noise_config(req)}


def _noise_config(req: CollectRequest) -> NoiseConfig | None:
    if not req.noise:
        return None
    if req.noise_probability is None:
        return NoiseConfig()
    return NoiseConfig(episode_probability=req.noise_probability)


def _metadata(req: CollectRequest, configs: dict[str, Any]) -> dict[str, Any]:
    return {
        "configs": {k: (asdict(v) if v is not None else None) for k, v in configs.items()},
        "learner": ({"checkpoint": req.checkpoint, "expert_share": req.expert_share}
                    if req.checkpoint else None),
        "seeds": {"seed": req.seed, "episodes_per_scene": req.episodes,
                  "scenes": list(req.scenes),
                  "rule": "run r of scene j: SeedSequence(seed).spawn(episodes)[r]; "
                          "global run id j * episodes + r"},
    }


class _QueueSink:
    """Stands in for the writer in a worker: finished episodes go to the parent."""

    def __init__(self, q: Any):
        self.q = q

    def write_episode(self, episode: Any) -> None:
        self.q.put(episode)


def _drive(req: CollectRequest, configs: dict[str, Any], scene: Scene, scene_index: int,
           run_ids: list[int], sink: Any, progress: bool,
           predictor: Predictor | None) -> None:
    """Drive runs (scene-local ids) of one scene, handing finished episodes to ``sink``."""
    offset = scene_index * req.episodes
    rec = RolloutRecorder(sink, scene_index=scene_index, run_ids=[offset + r for r in run_ids])
    name = "expert" if predictor is None else "dagger"

    def make(s: Scene, sim: SimConfig) -> Driver:
        return make_driver(name, s, sim, expert_config=configs["expert"], predictor=predictor,
                           expert_share=req.expert_share)

    run_episodes(
        scene, make, runs=req.episodes, seed=req.seed, sim_config=configs["sim"],
        purpose_config=configs["purpose"], noise_config=configs["noise"],
        batch_size=req.batch_size, run_ids=run_ids, progress=progress,
        on_step=lambda r, step: rec.on_step(offset + r, step),
        on_episode_end=lambda r, res: rec.on_episode_end(offset + r, res),
    )
    rec.close()


@contextmanager
def _one_torch_thread(active: bool) -> Iterator[None]:
    """The learner's network on one torch thread while the block runs: then a DAgger file
    is the same bytes whatever ``workers`` is (the thread count can change a convolution's
    last bits), and W workers on W cores do not each spin up a thread per core, which
    slows everything several times over. The previous count is restored after."""
    if not active:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def _load_learner(req: CollectRequest) -> Predictor | None:
    if req.checkpoint is None:
        return None
    predictor = load_policy(req.checkpoint)
    camera = _configs(req)["sim"].camera
    if tuple(predictor.camera_hw) != (camera.height, camera.width):
        raise CildriveError(f"collect: {req.checkpoint} was trained on {predictor.camera_hw[0]}"
                            f" x {predictor.camera_hw[1]} images; record with --height "
                            f"{predictor.camera_hw[0]} --width {predictor.camera_hw[1]}")
    return predictor


_die_with_parent = die_with_parent  # (kept for its tests' name)


def _drive_jobs(req: CollectRequest, configs: dict[str, Any],
                jobs: list[tuple[int, list[int], Scene]], q: Any,
                predictor: Predictor | None) -> None:
    """A worker's share (a process's or a Ray task's): every episode goes onto ``q``."""
    with _one_torch_thread(predictor is not None):
        for scene_index, run_ids, scene in jobs:
            _drive(req, configs, scene, scene_index, run_ids, _QueueSink(q),
                   progress=False, predictor=predictor)


def _worker(req: CollectRequest, configs: dict[str, Any],
            jobs: list[tuple[int, list[int], Scene]], q: Any) -> None:
    """A worker's work (started by :func:`cildrive.core.detached.run_detached`, which has
    already tied its life to the parent's)."""
    try:
        _drive_jobs(req, configs, jobs, q, _load_learner(req))
        q.put(None)
    except BaseException as exc:  # report, so the parent never waits forever
        q.put(("error", f"{type(exc).__name__}: {exc}"))
        raise


def collect(req: CollectRequest) -> dict[str, Any]:
    """Record the dataset; returns a summary (path, episodes written, frames)."""
    scenes = [load_scene(s, need_starts=True)  # fail before writing
              for s in tqdm(req.scenes, desc="scenes", unit="scene", leave=False,
                            disable=not (req.progress and len(req.scenes) > 4
                                         and sys.stderr.isatty()))]
    _load_learner(req)  # and on a bad checkpoint, before the file is touched
    configs = _configs(req)
    out = Path(req.out)
    with DatasetWriter(out, metadata=_metadata(req, configs), mode=req.mode, scenes=scenes,
                       image_shape=(configs["sim"].camera.height,
                                    configs["sim"].camera.width, 3)) as writer:
        done = writer.completed_runs()
        todo = {j: [r for r in range(req.episodes) if j * req.episodes + r not in done]
                for j in range(len(scenes))}
        total = sum(len(v) for v in todo.values())
        if done:
            print(f"resuming {out}: {len(done)} episodes there, {total} to go", file=sys.stderr)
        if req.ray is not None:
            _collect_ray(req, configs, scenes, todo, writer, total)
        elif req.workers == 1 or total <= 1:
            _collect_serial(req, configs, scenes, todo, writer, total)
        else:
            _collect_parallel(req, configs, scenes, todo, writer, total)
    with Dataset(out) as ds:
        return {"path": str(out), "episodes": int(ds.num_episodes), "frames": int(ds.num_frames),
                "written_now": total}


class _Counted:
    """The writer, with a progress bar advanced per episode written."""

    def __init__(self, writer: Any, bar: Any):
        self.writer, self.bar = writer, bar

    def write_episode(self, episode: Any) -> None:
        self.writer.write_episode(episode)
        self.bar.update(1)


def _collect_serial(req: CollectRequest, configs: dict[str, Any], scenes: list[Scene],
                    todo: dict[int, list[int]], writer: Any, total: int) -> None:
    predictor = _load_learner(req)
    several = sum(1 for runs in todo.values() if runs) > 1
    with tqdm(total=total, desc="collect", unit="episode",
              disable=not (several and req.progress and sys.stderr.isatty())) as bar:
        sink = _Counted(writer, bar) if several else writer
        with _one_torch_thread(predictor is not None):
            for j, run_ids in todo.items():
                if run_ids:
                    bar.set_postfix_str(scenes[j].name, refresh=False)
                    _drive(req, configs, scenes[j], j, run_ids, sink,
                           req.progress and not several, predictor)


Job = tuple[int, list[int], Scene]  # a scene's index, the scene-local run ids, the scene


def _shares(scenes: list[Scene], todo: dict[int, list[int]], workers: int) -> list[list[Job]]:
    """The runs to do, dealt to ``workers`` (at most the number of runs)."""
    jobs: list[list[Job]] = [[] for _ in range(min(workers, sum(map(len, todo.values()))))]
    busy = [j for j, runs in todo.items() if runs]
    if len(busy) >= 2 * len(jobs):  # many scenes: whole scenes in turn (one renderer each)
        for k, j in enumerate(busy):
            jobs[k % len(jobs)].append((j, list(todo[j]), scenes[j]))
    else:  # few scenes: runs in turn, so every worker gets a share
        for k, (j, r) in enumerate((j, r) for j, runs in todo.items() for r in runs):
            w = jobs[k % len(jobs)]
            if w and w[-1][0] == j:
                w[-1][1].append(r)
            else:
                w.append((j, [r], scenes[j]))
    return jobs


def _write_in_order(req: CollectRequest, episodes: Iterator[Any], todo: dict[int, list[int]],
                    writer: Any, total: int) -> None:
    """Write ``episodes`` (arriving in any order) in run order, as each next one is in."""
    wanted = [j * req.episodes + r for j, runs in todo.items() for r in runs]
    pending: dict[int, Any] = {}
    next_i = 0
    with tqdm(total=total, desc="collect", unit="episode",
              disable=not (req.progress and sys.stderr.isatty())) as bar:
        for episode in episodes:
            pending[int(episode.run_id)] = episode
            while next_i < len(wanted) and wanted[next_i] in pending:
                writer.write_episode(pending.pop(wanted[next_i]))
                next_i += 1
                bar.update(1)
    if next_i != len(wanted):
        raise CildriveError(f"collect: {len(wanted) - next_i} episodes never arrived; "
                            "run again with --resume")


def _ray_share(req: CollectRequest, configs: dict[str, Any], jobs: list[Job],
               predictor: Predictor | None) -> Iterator[Any]:
    """A Ray task: drive a worker's share and yield each episode as it ends (the driving
    runs in a thread of the task, so that episodes leave while it goes on)."""
    q: queue_mod.Queue[Any] = queue_mod.Queue(maxsize=4)

    def work() -> None:
        try:
            _drive_jobs(req, configs, jobs, q, predictor)
            q.put(None)
        except BaseException as exc:  # hand it to the task, which raises it
            q.put(("error", exc))

    thread = threading.Thread(target=work, name="cildrive-ray-share", daemon=True)
    thread.start()
    while (item := q.get()) is not None:
        if isinstance(item, tuple):
            raise item[1]
        yield item
    thread.join()


def _collect_ray(req: CollectRequest, configs: dict[str, Any], scenes: list[Scene],
                 todo: dict[int, list[int]], writer: Any, total: int) -> None:
    assert req.ray is not None
    cluster = connect(req.ray)
    predictor = _load_learner(req)  # sent with the tasks: workers need no checkpoint file
    shares = _shares(scenes, todo, req.workers if req.workers > 1 else cluster.workers)
    episodes = cluster.stream(_ray_share, [(req, configs, jobs, predictor) for jobs in shares])
    _write_in_order(req, episodes, todo, writer, total)


def _arrivals(q: Any, procs: list[Any]) -> Iterator[Any]:
    """The episodes the worker processes put on ``q``, until every one has finished."""
    finished = 0
    while finished < len(procs):
        try:
            item = q.get(timeout=5.0)
        except queue_mod.Empty:
            if any(p.exitcode not in (None, 0) for p in procs):
                raise CildriveError("collect: a worker died; run again with --resume") from None
            continue
        if item is None:
            finished += 1
        elif isinstance(item, tuple):
            raise CildriveError(f"collect: a worker failed: {item[1]}")
        else:
            yield item


def _collect_parallel(req: CollectRequest, configs: dict[str, Any], scenes: list[Scene],
                      todo: dict[int, list[int]], writer: Any, total: int) -> None:
    jobs = _shares(scenes, todo, req.workers)
    workers = len(jobs)
    ctx = mp.get_context("spawn")  # a fresh interpreter each: its own OpenGL context
    q = ctx.Queue(maxsize=4 * workers)
    procs = [ctx.Process(target=run_detached,
                         args=(os.getpid(), payload(_worker, req, configs, jobs[k]), q),
                         daemon=True)
             for k in range(workers)]
    for p in procs:
        p.start()
    try:
        _write_in_order(req, _arrivals(q, procs), todo, writer, total)
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join(timeout=10)
