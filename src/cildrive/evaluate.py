"""Closed-loop evaluation: seeded runs of a driver, their metrics, and report.json.

``cildrive evaluate --driver expert --scene SCENE --runs 100 --seed K --out DIR`` drives
``runs`` episodes with :func:`cildrive.rollout.run_episodes` (perturbed starts, random
routes) and writes ``DIR/report.json``:

* the metrics (:func:`metrics`): ``runs``, ``successes``, ``crashes``, ``timeouts``,
  ``success_rate``, ``crash_rate``, ``timeout_rate``, ``crashes_by_kind`` (obstacle or
  edge), ``crashes_by_obstacle_kind``, ``route_completion`` (mean), ``distance_km``,
  ``km_per_crash``, ``mean_abs_lateral_error_m``, ``min_clearance_m`` (least distance of
  the car's footprint to any obstacle over all runs), ``min_edge_clearance_m``;
* ``per_run``: each run's seed and run id, start, outcome, crash (what was hit, where,
  when), distance, duration, route completion, lateral error and clearances;
* what made it: scene name and source and the scene itself (``scene_definition``, in the
  scene file format), driver, every config, the seed, the code version
  (``cildrive.__version__`` and the git commit where there is one), the wall time.

Drivers are chosen by name from :data:`DRIVERS`; the evaluation issue adds learned
policies (``--checkpoint``) and figures.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
import subprocess
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cildrive import __version__
from cildrive.errors import CildriveError
from cildrive.rollout import Driver, EpisodeResult, evaluation_sim_config, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene

REPORT_NAME = "report.json"
REPORT_SCHEMA = "cildrive.evaluation/1"


def _expert(scene: Scene, sim_config: SimConfig, **options: Any) -> Driver:
    from cildrive.expert.driver import ExpertConfig, ExpertDriver

    config = options.get("expert_config") or ExpertConfig()
    return ExpertDriver(scene, sim_config.vehicle, config)


# name -> (factory, renders by default: does the driver look at the camera?)
DRIVERS: dict[str, tuple[Callable[..., Driver], bool]] = {
    "expert": (_expert, False),
}


def code_version() -> dict[str, Any]:
    """``cildrive.__version__`` and, where the code is a git checkout, its commit."""
    commit = None
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5, check=False)
        if out.returncode == 0:
            commit = out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"cildrive": __version__, "git_commit": commit}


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
        "mean_duration_s": mean([r.duration_s for r in results]),
    }


def evaluate(
    scene: str,
    *,
    driver: str = "expert",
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
    """Run the evaluation and write its report; returns (report, path written).

    ``scene`` is a built-in name or a scene file. ``render=None`` renders only for
    drivers that look at the camera (not the expert). ``sim_overrides`` go over
    :func:`cildrive.rollout.evaluation_sim_config` (e.g. ``route_length_m``).
    """
    from cildrive.expert.purpose import PurposeConfig
    from cildrive.sim.scene_io import load_scene, scene_to_dict

    if driver not in DRIVERS:
        raise CildriveError(f"--driver: unknown driver {driver!r}; one of {sorted(DRIVERS)}")
    if runs < 1 or batch_size < 1:
        raise CildriveError(f"--runs and --batch-size must be at least 1, got {runs}, "
                            f"{batch_size}")
    out = Path(out_dir) / REPORT_NAME
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if out.parent.exists() and not out.parent.is_dir():
        raise CildriveError(f"{out.parent}: exists and is not a folder")
    factory, renders = DRIVERS[driver]
    scene_obj = load_scene(scene)
    overrides = dict(sim_overrides or {})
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
        "driver": driver,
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
        "per_run": [r.summary() for r in results],
    }
    write_report(report, out)
    return report, out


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
