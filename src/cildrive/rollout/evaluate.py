"""Closed-loop evaluation: seeded runs of a driver and their metrics.

:func:`run_evaluation` drives ``runs`` episodes with
:func:`cildrive.rollout.harness.run_episodes` (perturbed starts, random routes) and
returns the report: the metrics (:func:`metrics`), each run's summary and what made them.
It writes nothing; ``cildrive evaluate`` (:func:`cildrive.pipelines.evaluate.evaluate`)
writes the report files described there and in ``docs/evaluation.md``.

The metrics: ``runs``, ``successes``, ``crashes``, ``timeouts``, ``route_deviations``,
``success_rate``, ``crash_rate``, ``timeout_rate``, ``route_deviation_rate``,
``command_accuracy`` (correct over decided crossings, pooled over runs; None without a
decided crossing), ``command_accuracy_by_purpose`` (per commanded purpose: commanded,
correct, accuracy), ``command_confusion`` (commanded -> taken -> count),
``crashes_by_kind`` (obstacle, edge or agent), ``agent_collisions`` (crashes into
moving agents), ``stops``, ``mean_time_stopped_s``, ``min_agent_clearance_m`` and
``min_ttc_s`` (moving agents only; see :class:`cildrive.rollout.harness.EpisodeResult`),
``crashes_by_obstacle_kind``, ``route_completion`` (mean), ``distance_km``,
``km_per_crash``, ``mean_abs_lateral_error_m``, ``min_clearance_m`` (least distance of
the car's footprint to any obstacle over all runs), ``min_edge_clearance_m``,
``steering_smoothness`` [deg/s] (the mean absolute rate of change of the commanded
steering-wheel angle: the sum over all runs of ``|theta_k+1 - theta_k|`` over their
driven time), ``mean_duration_s``. ``per_run`` holds each run's seed and run id, start,
outcome, crash (what was hit, where, when), deviation (where the route was left, at
which zone, the command given there, the road taken), crossings, distance, duration,
route completion, lateral error, clearances and steering smoothness. What made it: scene
name, source and the scene itself (``scene_definition``, in the scene file format),
driver, ``checkpoint`` (the predictor's ``info``, for a learned policy), every config (the
policy's runtime under ``config.driver``), the seed, the code version
(:func:`cildrive.core.provenance.code_version`), the wall time.

Drivers are built by name by :func:`cildrive.rollout.drivers.make_driver`.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

from cildrive.core.errors import CildriveError
from cildrive.core.io import to_jsonable
from cildrive.core.outcomes import Outcome
from cildrive.core.provenance import code_version
from cildrive.navigation.purpose import PurposeConfig
from cildrive.policy.predictor import Predictor
from cildrive.policy.runtime import RuntimeConfig
from cildrive.rollout.cluster import Cluster
from cildrive.rollout.drivers import (
    DRIVERS,
    load_policy,
    make_driver,
    policy_camera,
    resolve_driver,
)
from cildrive.rollout.harness import Driver, EpisodeResult, evaluation_sim_config, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import load_scene, scene_to_dict

REPORT_NAME = "report.json"
MARKDOWN_NAME = "report.md"
FIGURE_NAME = "trajectories.png"  # the paper's figure 2 for these runs
COMMAND_PURPOSES = ("straight", "left", "right")  # the commands given at intersections
REPORT_SCHEMA = "cildrive.evaluation/1"


def steering_travel(result: EpisodeResult) -> tuple[float, float]:
    """(sum of |change| of the commanded steering-wheel angle [deg], time it took [s])."""
    steer = np.asarray(result.steer_applied_wheel_deg, dtype=np.float64)
    if steer.size < 2 or result.steps < 1:
        return 0.0, 0.0
    dt_s = result.duration_s / result.steps
    return float(np.abs(np.diff(steer)).sum()), (steer.size - 1) * dt_s


def steering_smoothness(results: Sequence[EpisodeResult]) -> float | None:
    """Mean |rate| of the commanded steering-wheel angle [deg/s], pooled over runs."""
    travel = [steering_travel(r) for r in results]
    time_s = sum(t for _, t in travel)
    return sum(d for d, _ in travel) / time_s if time_s > 0 else None


def metrics(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """The summary numbers of a set of runs (see the module docstring)."""
    n = len(results)
    outcomes = Counter(r.outcome for r in results)
    crashes = [r.crash or {} for r in results if r.outcome == Outcome.CRASH.label]
    distance_km = sum(r.distance_m for r in results) / 1000.0
    clearances = [r.min_clearance_m for r in results if r.min_clearance_m is not None]

    def rate(k: int) -> float:
        return k / n if n else 0.0

    def mean(values: list[float]) -> float | None:
        return sum(values) / len(values) if values else None

    deviations = outcomes[Outcome.ROUTE_DEVIATION.label]
    return {
        "runs": n,
        "successes": outcomes[Outcome.SUCCESS.label],
        "crashes": outcomes[Outcome.CRASH.label],
        "timeouts": outcomes[Outcome.TIMEOUT.label],
        "route_deviations": deviations,
        "success_rate": rate(outcomes[Outcome.SUCCESS.label]),
        "crash_rate": rate(outcomes[Outcome.CRASH.label]),
        "timeout_rate": rate(outcomes[Outcome.TIMEOUT.label]),
        "route_deviation_rate": rate(deviations),
        **command_metrics(results),
        "crashes_by_kind": dict(Counter(str(c.get("kind")) for c in crashes)),
        "crashes_by_obstacle_kind": dict(Counter(str(c["obstacle_kind"]) for c in crashes
                                                 if c.get("obstacle_kind"))),
        "agent_collisions": sum(c.get("kind") == "agent" for c in crashes),
        "stops": sum(r.stops for r in results),
        "mean_time_stopped_s": mean([r.time_stopped_s for r in results]),
        "min_agent_clearance_m": min((r.min_agent_clearance_m for r in results
                                      if r.min_agent_clearance_m is not None), default=None),
        "min_ttc_s": min((r.min_ttc_s for r in results if r.min_ttc_s is not None),
                         default=None),
        "route_completion": mean([r.route_completion for r in results]),
        "distance_km": distance_km,
        "km_per_crash": distance_km / len(crashes) if crashes else None,
        "mean_abs_lateral_error_m": mean([r.mean_abs_lateral_error_m for r in results]),
        "min_clearance_m": min(clearances) if clearances else None,
        "min_edge_clearance_m": min((r.min_edge_clearance_m for r in results), default=None),
        "steering_smoothness": steering_smoothness(results),  # [deg/s]
        "mean_duration_s": mean([r.duration_s for r in results]),
    }


def command_metrics(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Commanded against taken over the decided crossings of all runs.

    A crossing is decided when the car left the zone (``correct`` is not None).
    ``command_accuracy`` is correct / decided (None when none was decided);
    ``command_accuracy_by_purpose`` gives, for straight, left and right, how many decided
    crossings had that command, how many were correct and their ratio (None for 0);
    ``command_confusion`` counts ``{commanded: {taken: n}}``.
    """
    decided = [c for r in results for c in r.crossings if c.get("correct") is not None]
    by_purpose: dict[str, dict[str, Any]] = {}
    for purpose in COMMAND_PURPOSES:
        mine = [c for c in decided if c["commanded"] == purpose]
        k = sum(bool(c["correct"]) for c in mine)
        by_purpose[purpose] = {"commanded": len(mine), "correct": k,
                               "accuracy": k / len(mine) if mine else None}
    confusion: dict[str, dict[str, int]] = {p: {} for p in COMMAND_PURPOSES}
    for c in decided:
        row = confusion.setdefault(c["commanded"], {})
        row[c["taken"]] = row.get(c["taken"], 0) + 1
    correct = sum(bool(c["correct"]) for c in decided)
    return {"command_accuracy": correct / len(decided) if decided else None,
            "command_accuracy_by_purpose": by_purpose,
            "command_confusion": confusion}


def run_summary(result: EpisodeResult) -> dict[str, Any]:
    """One run of ``per_run``: the harness's summary plus its steering smoothness."""
    out = result.summary()
    out["steering_smoothness"] = steering_smoothness([result])  # [deg/s]
    return out


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """What :func:`run_evaluation` gives: the report (every metric and what made it), each
    run's full result, and the scene they drove."""

    report: dict[str, Any]
    results: list[EpisodeResult]
    scene: Scene


def run_evaluation(
    scene: str,
    *,
    driver: str | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    predictor: Predictor | None = None,
    runtime_config: RuntimeConfig | None = None,
    device: str = "cpu",
    decode: str | None = None,
    runs: int,
    seed: int,
    batch_size: int = 16,
    render: bool | None = None,
    sim_config: SimConfig | None = None,
    sim_overrides: dict[str, Any] | None = None,
    purpose_config: PurposeConfig | None = None,
    progress: bool = True,
    cluster: Cluster | None = None,
    **driver_options: Any,
) -> Evaluation:
    """Drive the evaluation's runs and compute its report; writes nothing.

    The driver is the expert (``driver=None`` or ``"expert"``), or the learned policy of
    ``checkpoint`` (loaded on ``device`` by
    :func:`cildrive.policy.predictor.load_predictor`) or of an already loaded
    ``predictor``, run with ``runtime_config``
    (:class:`cildrive.policy.runtime.RuntimeConfig`; default: the paper's). The camera is
    rendered at the predictor's ``camera_hw``. ``scene`` is a built-in name or a scene
    file. ``render=None`` renders only for drivers that look at the camera (not the
    expert). ``sim_overrides`` (e.g. ``route_length_m``) go over ``sim_config`` (default:
    :func:`cildrive.rollout.harness.evaluation_sim_config`). ``driver_options`` go to the
    driver's factory (e.g. ``expert_config``; see :mod:`cildrive.rollout.drivers`).
    With a ``cluster`` (:func:`cildrive.rollout.cluster.connect`, ``--ray``) the runs are
    shared out over its workers, with the same results.
    :func:`cildrive.pipelines.evaluate.evaluate` also writes the report files.
    """
    name = resolve_driver(driver, checkpoint is not None or predictor is not None)
    if checkpoint is not None and predictor is not None:
        raise CildriveError("evaluate: give a checkpoint or a predictor, not both")
    if runs < 1 or batch_size < 1:
        raise CildriveError(f"--runs and --batch-size must be at least 1, got {runs}, "
                            f"{batch_size}")
    entry = DRIVERS[name]
    overrides = dict(sim_overrides or {})
    if entry.needs_policy:
        if predictor is None:
            assert checkpoint is not None  # resolve_driver chose the policy for it
            predictor = load_policy(checkpoint, device=device, decode=decode)
        driver_options.update(predictor=predictor, runtime_config=runtime_config)
        overrides["camera"] = policy_camera(predictor, overrides.get("camera"))
    scene_obj = load_scene(scene, need_starts=True)
    overrides["render"] = entry.renders if render is None else bool(render)
    try:
        sim_config = (evaluation_sim_config(**overrides) if sim_config is None
                      else dataclasses.replace(sim_config, **overrides))
    except TypeError as exc:
        raise CildriveError(f"sim: {exc}") from None
    made: list[Driver] = []

    def make(sc: Scene, cfg: SimConfig) -> Driver:
        made.append(make_driver(name, sc, cfg, **driver_options))
        return made[-1]

    purpose_config = purpose_config or PurposeConfig()
    t0 = time.perf_counter()
    if cluster is None:
        results = run_episodes(scene_obj, make, runs=runs, seed=seed, sim_config=sim_config,
                               purpose_config=purpose_config, batch_size=batch_size,
                               progress=progress)
    else:
        make(scene_obj, sim_config)  # here only for the report's config.driver
        with tqdm(total=runs, desc=f"{scene_obj.name} (ray)", unit="run", file=sys.stderr,
                  disable=not (progress and sys.stderr.isatty())) as bar:
            results = cluster.run_episodes(
                scene_obj, name, driver_options, runs=runs, seed=seed, sim_config=sim_config,
                purpose_config=purpose_config, batch_size=batch_size,
                on_share_done=bar.update)
    wall_s = time.perf_counter() - t0
    report = {
        "schema": REPORT_SCHEMA,
        "scene": scene_obj.name,
        "scene_source": str(scene),
        "driver": name,
        "checkpoint": (None if predictor is None else
                       dict(predictor.info, path=str(checkpoint)) if checkpoint is not None
                       else dict(predictor.info)),
        **metrics(results),
        "seed": int(seed),
        "batch_size": int(batch_size),
        "wall_time_s": wall_s,
        "config": {
            "sim": to_jsonable(sim_config),
            "driver": to_jsonable(getattr(made[0], "config", None)) if made else None,
            "purpose": to_jsonable(purpose_config),
        },
        "scene_definition": scene_to_dict(scene_obj),
        "code_version": code_version(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "files": {"markdown": MARKDOWN_NAME, "figure": FIGURE_NAME},
        "per_run": [run_summary(r) for r in results],
    }
    return Evaluation(report=report, results=results, scene=scene_obj)


def format_summary(report: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    def pct(v: float) -> str:
        return f"{100.0 * v:.1f} %"

    def metres(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.2f} m"

    lines = [
        f"{report['scene']} / {report['driver']}: {report['runs']} runs (seed "
        f"{report['seed']}): {report['successes']} succeeded, {report['crashes']} crashed, "
        f"{report.get('route_deviations', 0)} left the route, {report['timeouts']} timed out",
        f"  success rate {pct(report['success_rate'])}, crash rate "
        f"{pct(report['crash_rate'])}, route completion {pct(report['route_completion'])}",
        f"  mean |lateral error| {metres(report['mean_abs_lateral_error_m'])}, "
        f"min clearance {metres(report['min_clearance_m'])} (obstacles), "
        f"{metres(report['min_edge_clearance_m'])} (edge); "
        f"{report['distance_km']:.2f} km in {report['wall_time_s']:.1f} s",
    ]
    if report.get("steering_smoothness") is not None:
        lines[1] += f", steering {report['steering_smoothness']:.1f} deg/s"
    if report.get("command_accuracy") is not None:
        lines[1] += f", command accuracy {pct(report['command_accuracy'])}"
    for r in report["per_run"]:
        if r["outcome"] == Outcome.CRASH.label:
            c = r["crash"] or {}
            what = c.get("obstacle_id") or c.get("kind")
            lines.append(f"  run {r['run_id']} ({r['start']}): crash into {what} at "
                         f"({c.get('x', 0.0):.1f}, {c.get('y', 0.0):.1f}) after "
                         f"{c.get('time_s', 0.0):.1f} s")
        elif r["outcome"] == Outcome.ROUTE_DEVIATION.label:
            what = describe_deviation(r["deviation"])
            lines.append(f"  run {r['run_id']} ({r['start']}): {what}")
    return "\n".join(lines)


def describe_deviation(d: dict[str, Any] | None) -> str:
    """One phrase on a deviation: what, where, at which zone, command given, road taken."""
    if not d:
        return "left the route"
    what = "wrong exit" if d.get("kind") == "wrong_exit" else "off the route"
    zone = d.get("intersection")
    at = f" at {zone}" if zone else ""
    command = f" (command {d['command']})" if d.get("command") else ""
    return (f"{what}{at}{command} onto {d.get('road_taken')} instead of "
            f"{d.get('road_expected')} at ({d.get('x') or 0.0:.1f}, {d.get('y') or 0.0:.1f}) "
            f"after {d.get('time_s') or 0.0:.1f} s")
