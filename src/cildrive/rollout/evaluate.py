"""Closed-loop evaluation: seeded runs of a driver, their metrics, and the report files.

``cildrive evaluate (--checkpoint C | --driver expert) --scene SCENE --runs 100 --seed K
--out DIR`` drives ``runs`` episodes with :func:`cildrive.rollout.harness.run_episodes`
(perturbed starts, random routes) and writes, into ``DIR``:

* ``report.json`` (written last, so its presence means the others are complete):

  * the metrics (:func:`metrics`): ``runs``, ``successes``, ``crashes``, ``timeouts``,
    ``success_rate``, ``crash_rate``, ``timeout_rate``, ``crashes_by_kind`` (obstacle or
    edge), ``crashes_by_obstacle_kind``, ``route_completion`` (mean), ``distance_km``,
    ``km_per_crash``, ``mean_abs_lateral_error_m``, ``min_clearance_m`` (least distance
    of the car's footprint to any obstacle over all runs), ``min_edge_clearance_m``,
    ``steering_smoothness`` [deg/s] (the mean absolute rate of change of the commanded
    steering-wheel angle: the sum over all runs of ``|theta_k+1 - theta_k|`` over their
    driven time), ``mean_duration_s``;
  * ``per_run``: each run's seed and run id, start, outcome, crash (what was hit, where,
    when), distance, duration, route completion, lateral error, clearances, steering
    smoothness;
  * what made it: scene name, source and the scene itself (``scene_definition``, in the
    scene file format), driver, ``checkpoint`` (the predictor's ``info``, for a learned
    policy), every config (the policy's runtime under ``config.driver``), the seed, the
    code version (``cildrive.__version__`` and the git commit), the wall time; ``files``
    names the other two files;

* ``report.md``: the metrics as a table, the figure, the crashes
  (:func:`cildrive.viz.report.evaluation_markdown`);
* ``trajectories.png``: the paper's figure 2 for these runs
  (:func:`cildrive.viz.report.plot_trajectories`).

Drivers are chosen by name from :data:`DRIVERS`: ``expert`` (privileged, no camera), and
``policy``, a learned policy from a checkpoint (or a predictor object) run by
:class:`cildrive.policy.runtime.PolicyDriver`, with the camera rendered at the size the
policy expects.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.errors import CheckpointError, CildriveError
from cildrive.core.provenance import code_version
from cildrive.rollout.harness import Driver, EpisodeResult, evaluation_sim_config, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene
from cildrive.viz.report import FIGURE_NAME

REPORT_NAME = "report.json"
MARKDOWN_NAME = "report.md"
REPORT_SCHEMA = "cildrive.evaluation/1"


def _expert(scene: Scene, sim_config: SimConfig, **options: Any) -> Driver:
    from cildrive.expert.driver import ExpertConfig, ExpertDriver

    config = options.get("expert_config") or ExpertConfig()
    return ExpertDriver(scene, sim_config.vehicle, config)


def _policy(scene: Scene, sim_config: SimConfig, *, predictor: Any,
            runtime_config: Any = None, **options: Any) -> Driver:
    from cildrive.policy.runtime import PolicyDriver

    return PolicyDriver(predictor, runtime_config, control_dt_s=sim_config.control_dt_s,
                        max_steer_wheel_deg=math.degrees(sim_config.vehicle.max_steer_wheel_rad))


# name -> (factory, renders by default: does the driver look at the camera?)
DRIVERS: dict[str, tuple[Callable[..., Driver], bool]] = {
    "expert": (_expert, False),
    "policy": (_policy, True),
}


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
    crashes = [r.crash or {} for r in results if r.outcome == "crash"]
    distance_km = sum(r.distance_m for r in results) / 1000.0
    clearances = [r.min_clearance_m for r in results if r.min_clearance_m is not None]

    def rate(k: int) -> float:
        return k / n if n else 0.0

    def mean(values: list[float]) -> float | None:
        return sum(values) / len(values) if values else None

    return {
        "runs": n,
        "successes": outcomes["success"],
        "crashes": outcomes["crash"],
        "timeouts": outcomes["timeout"],
        "success_rate": rate(outcomes["success"]),
        "crash_rate": rate(outcomes["crash"]),
        "timeout_rate": rate(outcomes["timeout"]),
        "crashes_by_kind": dict(Counter(str(c.get("kind")) for c in crashes)),
        "crashes_by_obstacle_kind": dict(Counter(str(c["obstacle_kind"]) for c in crashes
                                                 if c.get("obstacle_kind"))),
        "route_completion": mean([r.route_completion for r in results]),
        "distance_km": distance_km,
        "km_per_crash": distance_km / len(crashes) if crashes else None,
        "mean_abs_lateral_error_m": mean([r.mean_abs_lateral_error_m for r in results]),
        "min_clearance_m": min(clearances) if clearances else None,
        "min_edge_clearance_m": min((r.min_edge_clearance_m for r in results), default=None),
        "steering_smoothness": steering_smoothness(results),  # [deg/s]
        "mean_duration_s": mean([r.duration_s for r in results]),
    }


def run_summary(result: EpisodeResult) -> dict[str, Any]:
    """One run of ``per_run``: the harness's summary plus its steering smoothness."""
    out = result.summary()
    out["steering_smoothness"] = steering_smoothness([result])  # [deg/s]
    return out


def resolve_driver(driver: str | None, policy_given: bool) -> str:
    """The name in :data:`DRIVERS` for ``--driver`` and whether a policy was given."""
    if policy_given:
        if driver not in (None, "policy"):
            raise CildriveError(f"--driver {driver} and --checkpoint exclude each other: "
                                f"a checkpoint is driven by the learned policy")
        return "policy"
    name = "expert" if driver is None else driver
    if name not in DRIVERS:
        raise CildriveError(f"--driver: unknown driver {name!r}; one of {sorted(DRIVERS)}")
    if name == "policy":
        raise CildriveError("the learned policy needs --checkpoint")
    return name


def load_policy(checkpoint: str | os.PathLike[str], *, device: str = "cpu",
                decode: str | None = None) -> Any:
    """The predictor of a checkpoint file; :class:`CheckpointError` if there is none.

    ``decode`` ("argmax" or "expectation") overrides the checkpoint's ``model.decode``.
    """
    path = Path(checkpoint)
    if not path.is_file():
        reason = "is a folder, not a checkpoint file" if path.is_dir() else "no such file"
        raise CheckpointError(reason, file=str(path))
    from cildrive.policy.predictor import load_predictor

    return load_predictor(path, device=device, decode=decode)


def policy_camera(predictor: Any, camera: Any = None) -> Any:
    """``camera`` (a CameraConfig; default: the default one) at the predictor's size."""
    from cildrive.sim.camera import CameraConfig

    h, w = (int(v) for v in predictor.camera_hw)
    return dataclasses.replace(camera or CameraConfig(), width=w, height=h)


def evaluate(
    scene: str,
    *,
    driver: str | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    predictor: Any = None,
    runtime_config: Any = None,
    device: str = "cpu",
    decode: str | None = None,
    runs: int,
    seed: int,
    out_dir: str | os.PathLike[str],
    batch_size: int = 16,
    render: bool | None = None,
    force: bool = False,
    sim_overrides: dict[str, Any] | None = None,
    progress: bool = True,
    **driver_options: Any,
) -> tuple[dict[str, Any], Path]:
    """Run the evaluation and write its reports; returns (report, report.json's path).

    The driver is the expert (``driver=None`` or ``"expert"``), or the learned policy of
    ``checkpoint`` (loaded on ``device`` by
    :func:`cildrive.policy.predictor.load_predictor`) or of an already loaded
    ``predictor``, run with ``runtime_config``
    (:class:`cildrive.policy.runtime.RuntimeConfig`; default: the paper's). The camera is
    rendered at the predictor's ``camera_hw``. ``scene`` is a built-in name or a scene
    file. ``render=None`` renders only for drivers that look at the camera (not the
    expert). ``sim_overrides`` go over :func:`cildrive.rollout.harness.evaluation_sim_config`
    (e.g. ``route_length_m``). Nothing is written unless every run finished.
    """
    from cildrive.navigation.purpose import PurposeConfig
    from cildrive.sim.scene_io import load_scene, scene_to_dict

    name = resolve_driver(driver, checkpoint is not None or predictor is not None)
    if checkpoint is not None and predictor is not None:
        raise CildriveError("evaluate: give a checkpoint or a predictor, not both")
    if runs < 1 or batch_size < 1:
        raise CildriveError(f"--runs and --batch-size must be at least 1, got {runs}, "
                            f"{batch_size}")
    out = Path(out_dir) / REPORT_NAME
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if out.parent.exists() and not out.parent.is_dir():
        raise CildriveError(f"{out.parent}: exists and is not a folder")
    factory, renders = DRIVERS[name]
    overrides = dict(sim_overrides or {})
    if name == "policy":
        if predictor is None:
            predictor = load_policy(checkpoint, device=device,  # type: ignore[arg-type]
                                    decode=decode)
        driver_options.update(predictor=predictor, runtime_config=runtime_config)
        overrides["camera"] = policy_camera(predictor, overrides.get("camera"))
    scene_obj = load_scene(scene)
    overrides["render"] = renders if render is None else bool(render)
    try:
        sim_config = evaluation_sim_config(**overrides)
    except TypeError as exc:
        raise CildriveError(f"sim: {exc}") from None
    made: list[Driver] = []

    def make(sc: Scene, cfg: SimConfig) -> Driver:
        made.append(factory(sc, cfg, **driver_options))
        return made[-1]

    purpose_config = PurposeConfig()
    t0 = time.perf_counter()
    results = run_episodes(scene_obj, make, runs=runs, seed=seed, sim_config=sim_config,
                           purpose_config=purpose_config, batch_size=batch_size,
                           progress=progress)
    wall_s = time.perf_counter() - t0
    report = {
        "schema": REPORT_SCHEMA,
        "scene": scene_obj.name,
        "scene_source": str(scene),
        "driver": name,
        "checkpoint": (dict(predictor.info, path=str(checkpoint)) if checkpoint is not None
                       else (dict(predictor.info) if predictor is not None else None)),
        **metrics(results),
        "seed": int(seed),
        "batch_size": int(batch_size),
        "wall_time_s": wall_s,
        "config": {
            "sim": _plain(sim_config),
            "driver": _plain(getattr(made[0], "config", None)) if made else None,
            "purpose": _plain(purpose_config),
        },
        "scene_definition": scene_to_dict(scene_obj),
        "code_version": code_version(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "files": {"markdown": MARKDOWN_NAME, "figure": FIGURE_NAME},
        "per_run": [run_summary(r) for r in results],
    }
    write_evaluation(report, results, scene_obj, out)
    return report, out


def write_evaluation(report: dict[str, Any], results: Sequence[EpisodeResult], scene: Scene,
                     path: Path) -> None:
    """The figure, report.md, then report.json (last: it vouches for the other two)."""
    from cildrive.viz.report import evaluation_markdown, save_trajectory_figure

    path.parent.mkdir(parents=True, exist_ok=True)
    title = (f"{report['scene']}: {report['driver']}, {report['runs']} runs, "
             f"{report['crashes']} crashes")
    save_trajectory_figure(scene, results, path.parent / FIGURE_NAME, title=title)
    md = path.parent / MARKDOWN_NAME
    tmp = md.with_name(f".{md.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(evaluation_markdown(report, figure=FIGURE_NAME), encoding="utf-8")
        tmp.replace(md)
    finally:
        tmp.unlink(missing_ok=True)
    write_report(report, path)


def write_report(report: dict[str, Any], path: Path) -> None:
    """Write ``report`` as JSON atomically: a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(_plain(report), indent=2, allow_nan=False) + "\n",
                       encoding="utf-8")
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


def format_summary(report: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    def pct(v: float) -> str:
        return f"{100.0 * v:.1f} %"

    def metres(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.2f} m"

    lines = [
        f"{report['scene']} / {report['driver']}: {report['runs']} runs (seed "
        f"{report['seed']}): {report['successes']} succeeded, {report['crashes']} crashed, "
        f"{report['timeouts']} timed out",
        f"  success rate {pct(report['success_rate'])}, crash rate "
        f"{pct(report['crash_rate'])}, route completion {pct(report['route_completion'])}",
        f"  mean |lateral error| {metres(report['mean_abs_lateral_error_m'])}, "
        f"min clearance {metres(report['min_clearance_m'])} (obstacles), "
        f"{metres(report['min_edge_clearance_m'])} (edge); "
        f"{report['distance_km']:.2f} km in {report['wall_time_s']:.1f} s",
    ]
    if report.get("steering_smoothness") is not None:
        lines[1] += f", steering {report['steering_smoothness']:.1f} deg/s"
    for r in report["per_run"]:
        if r["outcome"] == "crash":
            c = r["crash"] or {}
            what = c.get("obstacle_id") or c.get("kind")
            lines.append(f"  run {r['run_id']} ({r['start']}): crash into {what} at "
                         f"({c.get('x', 0.0):.1f}, {c.get('y', 0.0):.1f}) after "
                         f"{c.get('time_s', 0.0):.1f} s")
    return "\n".join(lines)


def _plain(value: Any) -> Any:
    """Dataclasses, enums, tuples and non-finite floats as plain JSON values."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _plain(value.item())
    return value
