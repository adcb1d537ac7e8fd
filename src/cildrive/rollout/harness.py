"""The closed-loop harness: seeded runs of a driver through a scene, in a batched env.

One harness serves the expert's evaluation, data collection (through ``on_step``) and,
later, the evaluation of learned policies. :func:`run_episodes` drives ``runs`` episodes,
``batch_size`` at a time, in one :class:`~cildrive.sim.vector_env.CILDriveVectorEnv` with
autoreset disabled; a slot whose episode ends takes the next run.

Randomness: run ``r`` owns ``np.random.SeedSequence(seed).spawn(runs)[r]``, split into
four generators (the env's start pose and route, the purpose logic's pose noise, the
driver, the steering noise). Nothing else draws random numbers, and the vehicles of a
batch do not interact, so a run's result depends on ``seed`` and ``r`` only: not on the
batch size, nor on which slot it ran in. Reproduce run ``r`` alone with
``SeedSequence(seed, spawn_key=(r,))``.

Per slot, the global planner plans the route the env reset drew, and a
:class:`~cildrive.navigation.purpose.PurposeSelector` decides the driving purpose in the
env's purpose provider, so ``obs["purpose"]`` is the paper's ``d``. With a
:class:`~cildrive.expert.noise.NoiseConfig`, steering noise is added to what the car
executes; the driver's own (clean) steering stays the label.

The simulator decides when a car left its route (:mod:`cildrive.sim.route_check`); the
harness adds what only the plan knows: the command given at each intersection zone the
car reached, against the way it took (:func:`crossing_record`), and the command at the
zone of a deviation.
"""

from __future__ import annotations

import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
import shapely
from gymnasium.vector import AutoresetMode
from tqdm import tqdm

from cildrive.core.outcomes import Outcome
from cildrive.core.purposes import DrivingPurpose
from cildrive.expert.noise import NoiseConfig, SteeringNoise
from cildrive.navigation.planner import GlobalPlanner, Plan, command_for, wrap_angle
from cildrive.navigation.purpose import PurposeConfig, PurposeSelector
from cildrive.sim.batch import DriveBatch
from cildrive.sim.config import SimConfig
from cildrive.sim.env import SceneSource, resolve_scene
from cildrive.sim.scene import Scene
from cildrive.sim.vector_env import CILDriveVectorEnv

log = logging.getLogger(__name__)

EVAL_START_LATERAL_NOISE_M = 0.3  # perturbed starts: std of the sideways offset [m]
EVAL_START_YAW_NOISE_RAD = 0.05  # and of the heading [rad]


@runtime_checkable
class Driver(Protocol):
    """What the harness drives with.

    ``reset(slot, plan, rng)`` starts slot ``slot`` on a new episode with its plan (the
    route and its intersection commands) and the run's own generator. ``act(obs, batch)``
    returns actions (N, 2) ``[steer_norm, target_speed_mps]`` for all N slots (rows of
    slots not running are ignored). A driver may also have ``execute(obs, labels) -> (N, 2)``:
    then ``act`` gives the labels that are recorded and ``execute`` what the car does
    (before steering noise), as in DAgger, where the expert labels and the learner drives.

    ``obs`` holds the batched observation (``image`` (N, H, W, 3) uint8, ``speed`` (N, 1),
    ``purpose`` (N,)). A learned policy must read ``obs`` only. ``batch`` is the
    simulator's privileged state (poses, routes, obstacles): only the expert may read it.
    """

    def reset(self, slot: int, plan: Plan, rng: np.random.Generator) -> None: ...

    def act(self, obs: dict[str, np.ndarray], batch: DriveBatch) -> np.ndarray: ...


DriverFactory = Callable[[Scene, SimConfig], Driver]
StepCallback = Callable[[int, dict[str, Any]], None]


@dataclass
class EpisodeResult:
    """How one run went. Arrays are per control step (T of them), at observation time."""

    run_id: int
    seed: int  # the root seed; the run's generators come from SeedSequence(seed).spawn(runs)
    scene: str
    start: str  # the scene's start id
    outcome: str  # an ended Outcome's label: "success", "crash", "timeout", "route_deviation"
    crash: dict[str, Any] | None  # kind, obstacle_id, obstacle_kind, x, y, time_s
    route_length_m: float
    route_completion: float  # progress / route length, in [0, 1]; 1 for a success
    distance_m: float  # driven
    duration_s: float
    steps: int
    mean_abs_lateral_error_m: float  # from the route, after each step
    max_abs_lateral_error_m: float
    min_clearance_m: float | None  # footprint to the nearest obstacle; None: no obstacles
    min_edge_clearance_m: float  # footprint to the edge of the drivable area
    noisy: bool  # steering noise was on in this episode
    noise_events: int
    trajectory: np.ndarray = field(repr=False)  # (T, 3) rear-axle poses [m, m, rad]
    final_pose: np.ndarray = field(repr=False)  # (3,) where it ended
    purposes: np.ndarray = field(repr=False)  # (T,) int, DrivingPurpose values
    speed_mps: np.ndarray = field(repr=False)  # (T,)
    steer_label_wheel_deg: np.ndarray = field(repr=False)  # (T,) what the driver wanted
    steer_applied_wheel_deg: np.ndarray = field(repr=False)  # (T,) what the car executed
    # The simulator's deviation dict plus "command" (the command given at its zone); None
    # unless the outcome is route_deviation.
    deviation: dict[str, Any] | None = None
    # One entry per crossing of the plan the car reached, in route order: intersection,
    # commanded, taken (None: the run ended inside the zone), correct (None likewise).
    crossings: list[dict[str, Any]] = field(default_factory=list)
    # Stops: times the car came to a standstill (under STOPPED_MPS) after first moving
    # faster than MOVING_MPS, and the time it stood so; and, in scenes with moving agents,
    # the least gap from its footprint to an agent's and the least time to collision (that
    # gap over the rate it shrank at, between control steps); None without agents.
    stops: int = 0
    time_stopped_s: float = 0.0
    min_agent_clearance_m: float | None = None
    min_ttc_s: float | None = None

    @property
    def steering(self) -> np.ndarray:
        """The steering the car executed (T,) [deg at the steering wheel]."""
        return self.steer_applied_wheel_deg

    def summary(self) -> dict[str, Any]:
        """The scalar fields as plain JSON-ready values (no arrays)."""
        out: dict[str, Any] = {}
        for key in ("run_id", "seed", "scene", "start", "outcome", "crash", "route_length_m",
                    "route_completion", "distance_m", "duration_s", "steps",
                    "mean_abs_lateral_error_m", "max_abs_lateral_error_m", "min_clearance_m",
                    "min_edge_clearance_m", "noisy", "noise_events", "stops", "time_stopped_s",
                    "min_agent_clearance_m", "min_ttc_s"):
            v = getattr(self, key)
            out[key] = round(v, 4) if isinstance(v, float) else v
        out["spawn_key"] = [self.run_id]
        out["final_pose"] = [round(float(v), 4) for v in self.final_pose]
        out["deviation"] = (None if self.deviation is None else
                            {k: round(v, 4) if isinstance(v, float) else v
                             for k, v in self.deviation.items()})
        out["crossings"] = [dict(c) for c in self.crossings]
        return out


def crossing_record(plan: Plan, passes: Sequence[dict[str, Any]], zone_now: str | None,
                    progress_m: float) -> list[dict[str, Any]]:
    """The crossings of ``plan`` a car reached, in order, with the way it took at each.

    ``passes`` are the zones the car left, in order (``RouteCheck.passes``), ``zone_now``
    the zone it ended in (or None) and ``progress_m`` its final progress [m]. Each plan
    crossing is matched to the car's next pass of the same zone. A pass by the exit the
    route expects (or, where the simulator expected none, one whose heading change gives
    the commanded purpose) is ``correct`` and its ``taken`` is the commanded purpose; a
    wrong exit's ``taken`` is :func:`command_for` of the heading change from the zone's
    entry (the route's heading there) to the road the car left by. A crossing the car is
    inside when the run ends has ``taken`` and ``correct`` None; one the car's point never
    entered counts as passed when its progress went beyond the zone's exit. The list
    stops at the first crossing not passed correctly.
    """
    out: list[dict[str, Any]] = []
    p = 0
    for c in plan.crossings:
        zid, commanded = c.intersection.id, c.command.name.lower()
        entry: dict[str, Any] = {"intersection": zid, "commanded": commanded,
                                 "taken": None, "correct": None}
        q = next((k for k in range(p, len(passes)) if passes[k]["intersection"] == zid), None)
        if q is not None:
            p = q + 1
            pa = passes[q]
            taken = commanded
            if pa["correct"] is not True and pa.get("exit_heading_rad") is not None:
                change = float(wrap_angle(pa["exit_heading_rad"] - c.entry_heading_rad))
                taken = command_for(change).name.lower()
            correct = pa["correct"] if pa["correct"] is not None else taken == commanded
            entry.update(taken=taken if not correct else commanded, correct=bool(correct))
            out.append(entry)
            if not correct:
                break
        elif zone_now == zid:
            out.append(entry)
            break
        elif progress_m >= c.exit_arc_m:
            entry.update(taken=commanded, correct=True)
            out.append(entry)
        else:
            break
    return out


def deviation_record(deviation: dict[str, Any] | None,
                     crossings: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The simulator's deviation plus ``command``: the command given at its zone.

    For a wrong exit, the zone whose exit was wrong; for off route, the last zone passed
    (None when the car passed none, or the plan gave that zone no command).
    """
    if deviation is None:
        return None
    out = dict(deviation)
    zone = out.get("intersection")
    out["command"] = next((c["commanded"] for c in reversed(crossings)
                           if c["intersection"] == zone), None) if zone is not None else None
    return out


def evaluation_sim_config(**overrides: Any) -> SimConfig:
    """The SimConfig of closed-loop evaluation: perturbed starts, then ``overrides``."""
    values: dict[str, Any] = {"start_lateral_noise_m": EVAL_START_LATERAL_NOISE_M,
                              "start_yaw_noise_rad": EVAL_START_YAW_NOISE_RAD}
    values.update(overrides)
    return SimConfig(**values)


# ------------------------------------------------------------------------------ harness
def run_episodes(
    scene: SceneSource,
    driver: Driver | DriverFactory,
    *,
    runs: int,
    seed: int,
    sim_config: SimConfig | None = None,
    purpose_config: PurposeConfig | None = None,
    noise_config: NoiseConfig | None = None,
    batch_size: int = 16,
    on_step: StepCallback | None = None,
    on_episode_end: Callable[[int, EpisodeResult], None] | None = None,
    progress: bool = True,
    run_ids: Sequence[int] | None = None,
) -> list[EpisodeResult]:
    """Drive ``runs`` seeded episodes and return their results in run order.

    ``driver`` is a :class:`Driver`, or a factory ``make_driver(scene, sim_config)``.
    ``sim_config`` defaults to :func:`evaluation_sim_config`. ``on_step(run_id, step)`` is
    called for every control step of every run, with ``step`` holding ``image`` (H, W, 3)
    uint8 (what the driver saw), ``purpose`` (int), ``speed_mps``, ``pose`` (3,),
    ``steer_label_wheel_deg`` (the driver's clean steering), ``steer_applied_wheel_deg``
    and ``target_speed_mps`` (what the car executed, after noise),
    ``target_speed_label_mps`` (the driver's clean target speed), ``agent_gap_m`` (the
    gap to the nearest moving agent [m]) and ``agents_xy`` (A, 2) (where each agent
    stands), both None in a scene without agents, ``crashed`` (this step
    ended in a crash), ``route_deviation`` (this step ended in a route deviation),
    ``frame`` and ``time_s``. ``on_episode_end(run_id, result)`` is
    called as each run ends. ``run_ids`` drives only those of the ``runs`` runs (each with
    the same generators it would have in a full evaluation): for resuming and for
    splitting a collection over worker processes.
    """
    if runs < 0 or batch_size < 1:
        raise ValueError(f"need runs >= 0 and batch_size >= 1, got {runs}, {batch_size}")
    order = list(range(runs)) if run_ids is None else sorted({int(r) for r in run_ids})
    if any(not 0 <= r < runs for r in order):
        raise ValueError(f"run_ids must lie in [0, {runs}), got {order}")
    if not order:
        return []
    scene = resolve_scene(scene)
    cfg = sim_config if sim_config is not None else evaluation_sim_config()
    if isinstance(driver, type) or not isinstance(driver, Driver):  # a factory
        driver = driver(scene, cfg)

    n = min(batch_size, len(order))
    env = CILDriveVectorEnv(num_envs=n, scene=scene, config=cfg,
                            autoreset_mode=AutoresetMode.DISABLED)
    try:
        loop = _Loop(env, driver, runs, seed, purpose_config or PurposeConfig(), noise_config,
                     on_step, on_episode_end, progress, order)
        return loop.run()
    finally:
        env.close()


class _Purposes:
    """The env's purpose provider: plans each slot's route and runs its selector."""

    def __init__(self, scene: Scene, config: PurposeConfig, n: int):
        self.planner = GlobalPlanner(scene)
        self.config = config
        self.selectors: list[PurposeSelector | None] = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n

    def __call__(self, i: int, route: Any, pose: np.ndarray) -> DrivingPurpose:
        sel = self.selectors[i]
        if sel is None or sel.plan.route is not route:  # a reset drew a new route
            sel = PurposeSelector(self.planner.plan(route), self.config, self.rngs[i])
            self.selectors[i] = sel
        return sel.update(pose)


@dataclass
class _Run:
    """What the harness accumulates about one running episode."""

    run_id: int
    noise: SteeringNoise | None
    poses: list[np.ndarray] = field(default_factory=list)
    purposes: list[int] = field(default_factory=list)
    speeds: list[float] = field(default_factory=list)
    label_deg: list[float] = field(default_factory=list)
    applied_deg: list[float] = field(default_factory=list)
    lateral: list[float] = field(default_factory=list)
    clearance_m: float = math.inf
    edge_clearance_m: float = math.inf
    agent_gaps: list[float] = field(default_factory=list)


class _Loop:
    def __init__(self, env: Any, driver: Driver, runs: int, seed: int,
                 purpose_config: PurposeConfig, noise_config: NoiseConfig | None,
                 on_step: StepCallback | None,
                 on_episode_end: Callable[[int, EpisodeResult], None] | None,
                 progress: bool, order: list[int]):
        self.env, self.batch = env, env.batch
        self.order = order
        self.driver, self.runs, self.seed = driver, runs, int(seed)
        self.noise_config = noise_config
        self.on_step, self.on_episode_end = on_step, on_episode_end
        self.children = np.random.SeedSequence(self.seed).spawn(runs)
        self.purposes = _Purposes(env.scene, purpose_config, env.num_envs)
        self.batch.purpose_provider = self.purposes
        self.slots: list[_Run | None] = [None] * env.num_envs
        self.next_run = 0
        self.results: dict[int, EpisodeResult] = {}
        self.geometry = _Clearances(env.batch)
        self.show_progress = progress and sys.stderr.isatty()

    def run(self) -> list[EpisodeResult]:
        with tqdm(total=len(self.order), desc=f"{self.env.scene.name}", unit="run",
                  disable=not self.show_progress) as bar:
            obs = self._launch(np.ones(self.env.num_envs, dtype=bool))
            crashes = 0
            while any(s is not None for s in self.slots):
                obs, ended = self._step(obs)
                for i in np.flatnonzero(ended):
                    res = self._finish(int(i))
                    crashes += res.outcome == Outcome.CRASH.label
                    bar.update(1)
                    bar.set_postfix(crashes=crashes)
                if ended.any() and self.next_run < len(self.order):
                    obs = self._launch(ended)
        return [self.results[r] for r in self.order]

    def _launch(self, free: np.ndarray) -> dict[str, np.ndarray]:
        """Start the next runs in the free slots (those left idle when none remain)."""
        n = self.env.num_envs
        mask = np.zeros(n, dtype=bool)
        seeds: list[Any] = [None] * n
        started: list[tuple[int, Any, Any]] = []
        for i in np.flatnonzero(free):
            if self.next_run >= len(self.order):
                break
            r = self.order[self.next_run]
            self.next_run += 1
            env_ss, purpose_ss, driver_ss, noise_ss = self.children[r].spawn(4)
            seeds[i] = env_ss
            mask[i] = True
            self.purposes.rngs[i] = np.random.default_rng(purpose_ss)
            self.purposes.selectors[i] = None
            noise = (SteeringNoise(self.noise_config, np.random.default_rng(noise_ss),
                                   self.batch.config.control_dt_s)
                     if self.noise_config is not None else None)
            self.slots[i] = _Run(r, noise)
            started.append((int(i), driver_ss, r))
        obs, _ = self.env.reset(seed=seeds, options={"reset_mask": mask})
        for slot, driver_ss, _r in started:
            sel = self.purposes.selectors[slot]
            assert sel is not None
            self.driver.reset(slot, sel.plan, np.random.default_rng(driver_ss))
        return obs

    def _step(self, obs: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        b, n = self.batch, self.env.num_envs
        active = np.array([s is not None for s in self.slots]) & (b.outcome == Outcome.RUNNING)
        actions = np.asarray(self.driver.act(obs, b), dtype=np.float64).reshape(n, -1)
        if actions.shape[1] == 1:
            actions = np.column_stack([actions, np.full(n, b.config.cruise_speed_mps)])
        label = actions[:, :2].copy()
        # A driver with ``execute`` labels with ``act`` and drives with ``execute`` (DAgger).
        execute = getattr(self.driver, "execute", None)
        applied = (np.asarray(execute(obs, label), dtype=np.float64).reshape(n, 2)
                   if execute is not None else label.copy())
        speeds = b.vehicles.speed_mps.copy()
        for i in np.flatnonzero(active):
            run = self.slots[i]
            if run is not None and run.noise is not None:
                applied[i, 0] = float(np.clip(label[i, 0] + run.noise.step(float(speeds[i])),
                                              -1.0, 1.0))
        poses = b.vehicles.poses()
        times = b.time_s.copy()
        label_rad, label_mps = b.commands(label)
        label_deg = np.degrees(label_rad)
        wheel_rad, target_mps = b.commands(applied)
        applied_deg = np.degrees(wheel_rad)
        purposes = np.asarray(obs["purpose"]).reshape(n)
        # the env takes its own layout: [steer] alone in steer-only mode
        width = self.env.single_action_space.shape[0]
        next_obs, _, terminated, _, _ = self.env.step(applied[:, :width])
        idx = np.flatnonzero(active)
        clear, edge = self.geometry.measure(idx)
        gaps = self.geometry.agent_gaps(idx)
        for j, i in enumerate(idx):
            run = self.slots[i]
            assert run is not None
            crashed = bool(terminated[i] and b.outcome[i] == Outcome.CRASH)
            deviated = bool(terminated[i] and b.outcome[i] == Outcome.ROUTE_DEVIATION)
            run.poses.append(poses[i])
            run.purposes.append(int(purposes[i]))
            run.speeds.append(float(speeds[i]))
            run.label_deg.append(float(label_deg[i]))
            run.applied_deg.append(float(applied_deg[i]))
            run.lateral.append(float(b.lateral_m[i]))
            run.clearance_m = min(run.clearance_m, float(clear[j]))
            run.edge_clearance_m = min(run.edge_clearance_m, float(edge[j]))
            if gaps is not None:
                run.agent_gaps.append(float(gaps[j]))
            if self.on_step is not None:
                self.on_step(run.run_id, {
                    "image": obs["image"][i],
                    "purpose": int(purposes[i]),
                    "speed_mps": float(speeds[i]),
                    "pose": poses[i].copy(),
                    "steer_label_wheel_deg": float(label_deg[i]),
                    "steer_applied_wheel_deg": float(applied_deg[i]),
                    "target_speed_mps": float(target_mps[i]),
                    "target_speed_label_mps": float(label_mps[i]),
                    "crashed": crashed,
                    "route_deviation": deviated,
                    "frame": len(run.poses) - 1,
                    "time_s": float(times[i]),
                    # with moving agents: the gap to the nearest [m] and where each stands
                    "agent_gap_m": float(gaps[j]) if gaps is not None else None,
                    "agents_xy": (b.agents.poses[i, :, :2].copy()
                                  if b.agents is not None else None),
                })
        ended = active & (b.outcome != Outcome.RUNNING)
        return next_obs, ended

    def _finish(self, i: int) -> EpisodeResult:
        b = self.batch
        run = self.slots[i]
        assert run is not None
        self.slots[i] = None
        info = b.info(i)
        traj = np.array(run.poses).reshape(-1, 3)
        final = b.vehicles.poses()[i].copy()
        path = np.vstack([traj[:, :2], final[None, :2]])
        lateral = np.abs(np.array(run.lateral))
        sel = self.purposes.selectors[i]
        crossings = (crossing_record(sel.plan, b.route_check.passes(i),
                                     b.route_check.current_zone(i), float(info["progress_m"]))
                     if sel is not None else [])
        res = EpisodeResult(
            run_id=run.run_id, seed=self.seed, scene=self.env.scene.name,
            start=str(info["start"]), outcome=str(info["outcome"]),
            crash=dict(info["crash"]) if info["crash"] is not None else None,
            route_length_m=float(info["route_length_m"]),
            # A success ends within the env's end tolerance (1 m) of the route's end.
            route_completion=(1.0 if info["outcome"] == Outcome.SUCCESS.label
                              else float(info["route_completion"])),
            distance_m=float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))),
            duration_s=float(info["time_s"]), steps=len(run.poses),
            mean_abs_lateral_error_m=float(lateral.mean()) if lateral.size else 0.0,
            max_abs_lateral_error_m=float(lateral.max()) if lateral.size else 0.0,
            min_clearance_m=(run.clearance_m if self.geometry.has_obstacles else None),
            min_edge_clearance_m=run.edge_clearance_m,
            noisy=bool(run.noise is not None and run.noise.enabled),
            noise_events=run.noise.events if run.noise is not None else 0,
            trajectory=traj, final_pose=final,
            purposes=np.array(run.purposes, dtype=np.int64),
            speed_mps=np.array(run.speeds),
            steer_label_wheel_deg=np.array(run.label_deg),
            steer_applied_wheel_deg=np.array(run.applied_deg),
            deviation=deviation_record(info["deviation"], crossings),
            crossings=crossings,
            **stop_metrics(np.array(run.speeds), b.config.control_dt_s),
            **agent_gap_metrics(run.agent_gaps, b.config.control_dt_s, b.agents is not None),
        )
        self.results[run.run_id] = res
        if self.on_episode_end is not None:
            self.on_episode_end(run.run_id, res)
        return res


STOPPED_MPS = 0.1  # [m/s] slower than this is standing still
MOVING_MPS = 0.5  # [m/s] stops count once the car has gone faster than this


def stop_metrics(speeds: np.ndarray, dt: float) -> dict[str, Any]:
    """``stops`` (times the car came to a standstill after it first moved) and
    ``time_stopped_s`` of a run's speeds [m/s] at control step ``dt`` [s]."""
    moved = np.flatnonzero(speeds > MOVING_MPS)
    if not moved.size:
        return {"stops": 0, "time_stopped_s": 0.0}
    low = speeds[moved[0]:] < STOPPED_MPS
    starts = np.count_nonzero(low[1:] & ~low[:-1]) + int(low[0])
    return {"stops": int(starts), "time_stopped_s": float(low.sum() * dt)}


def agent_gap_metrics(gaps: list[float], dt: float, has_agents: bool) -> dict[str, Any]:
    """``min_agent_clearance_m`` and ``min_ttc_s`` (the gap over the rate it shrank at)
    of a run's gaps to the nearest agent [m], one per control step; None without agents."""
    if not has_agents or not gaps:
        return {"min_agent_clearance_m": None, "min_ttc_s": None}
    g = np.array(gaps)
    closing = (g[:-1] - g[1:]) / dt  # [m/s] how fast the gap shrank into each step
    ttc = g[1:][closing > 1e-6] / closing[closing > 1e-6]
    return {"min_agent_clearance_m": float(g.min()),
            "min_ttc_s": float(ttc.min()) if ttc.size else None}


class _Clearances:
    """Distances from footprints to the nearest obstacle and to the drivable edge."""

    def __init__(self, batch: DriveBatch):
        self.batch = batch
        obstacles = [o.footprint for o in batch.scene.obstacles]
        self.has_obstacles = bool(obstacles)
        self.obstacles = shapely.STRtree(obstacles) if obstacles else None
        segments = []
        for ring in shapely.get_parts(shapely.boundary(batch.scene.drivable)):
            for part in shapely.get_parts(ring):
                c = shapely.get_coordinates(part)
                segments.append(np.stack([c[:-1], c[1:]], axis=1))
        self.edges = shapely.STRtree(shapely.linestrings(np.concatenate(segments)))

    def agent_gaps(self, idx: np.ndarray) -> np.ndarray | None:
        """Footprint to the nearest moving agent's [m] of vehicles ``idx``; None without
        agents."""
        agents = self.batch.agents
        if agents is None:
            return None
        if idx.size == 0:
            return np.zeros(0)
        polys = shapely.polygons(self.batch.vehicles.footprints()[idx])
        others = shapely.polygons(agents.footprints(idx))  # (K, A)
        return np.asarray(shapely.distance(polys[:, None], others).min(axis=1), np.float64)

    def measure(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(obstacle clearance, edge clearance) [m] of vehicles ``idx`` as they stand."""
        if idx.size == 0:
            return np.zeros(0), np.zeros(0)
        polys = shapely.polygons(self.batch.vehicles.footprints()[idx])
        return self._nearest(self.obstacles, polys), self._nearest(self.edges, polys)

    @staticmethod
    def _nearest(tree: shapely.STRtree | None, polys: np.ndarray) -> np.ndarray:
        out = np.full(polys.size, math.inf)
        if tree is None:
            return out
        (which, _), dist = tree.query_nearest(polys, return_distance=True)
        np.minimum.at(out, which, dist)
        return out
