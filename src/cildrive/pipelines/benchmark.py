"""``cildrive benchmark``: every split of a suite, for a policy and the expert beside it.

:func:`run_benchmark` drives each scene of each chosen split of a suite
(:mod:`cildrive.rollout.suite`) through :func:`cildrive.rollout.evaluate.run_evaluation`
with the split's runs, seeds and sim settings: with a checkpoint, the learned policy and
then the expert on the same runs; with ``driver="expert"``, the expert alone. Into
``DIR``:

* ``benchmark.json``: what this folder benchmarks (suite, version, runs scale, the
  checkpoint's SHA-256), written first; a rerun with anything else is refused;
* ``scenes/<scene>.yaml``: every scene as driven (the suite's recipes, built);
* ``results/<driver>/<split>/<scene>.json`` (the scene's evaluation report with every
  run) and ``.npz`` (the runs' trajectories), written atomically as each scene finishes
  and reused by a rerun, so an interrupted benchmark continues where it stopped;
* ``figures/<split>.png`` (and ``figures/<split>_expert.png`` beside a policy): one
  figure-2 panel per scene;
* ``report.md`` (:func:`cildrive.viz.benchmark.benchmark_markdown`) and, last,
  ``report.json``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from cildrive.core.checks import positive
from cildrive.core.errors import CildriveError, ConfigError
from cildrive.core.io import atomic_path, file_sha256, write_json, write_text_atomic
from cildrive.core.provenance import code_version
from cildrive.policy.checkpoint import resolve_checkpoint
from cildrive.policy.predictor import Predictor
from cildrive.rollout.cluster import Cluster, connect
from cildrive.rollout.drivers import load_policy
from cildrive.rollout.evaluate import run_evaluation
from cildrive.rollout.leaderboard import PENALTY_STATIC, PENALTY_VEHICLE, leaderboard_metrics
from cildrive.rollout.leakage import LeakageError, assess_checkpoint
from cildrive.rollout.suite import Split, Suite, get_suite
from cildrive.sim.scene_io import dump_scene, load_scene
from cildrive.viz.benchmark import Track, benchmark_markdown, save_split_figure

log = logging.getLogger(__name__)

STATE_NAME = "benchmark.json"
REPORT_NAME = "report.json"
MARKDOWN_NAME = "report.md"
REPORT_SCHEMA = "cildrive.benchmark/1"


@dataclasses.dataclass(frozen=True, kw_only=True)
class BenchmarkRequest:
    """What ``cildrive benchmark`` runs."""

    suite: str = "cildrive-v1"
    out_dir: str | os.PathLike[str]
    checkpoint: str | os.PathLike[str] | None = None  # None: the expert alone
    splits: Sequence[str] | None = None  # None: all, in the suite's order
    runs_scale: float = 1.0  # != 1: a smoke run, marked as not comparable
    device: str = "cpu"
    batch_size: int = 16
    force: bool = False  # discard an earlier report and its cached results
    progress: bool = True
    strict: bool = False  # refuse runs that repeat a training episode
    with_expert: bool = True  # with a checkpoint: drive the expert's rows too
    ray: str | None = None  # a Ray cluster's address (cildrive.rollout.cluster.connect)


def check_leakage(checkpoint: str | os.PathLike[str], splits: Sequence[Split],
                  runs_scale: float, *, strict: bool,
                  warn: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Check every run of ``splits`` against the training data of ``checkpoint`` before
    anything is driven (:mod:`cildrive.rollout.leakage`: same scene content, root seed and
    run). Returns ``report.json``'s ``leakage``: per split and scene the check's JSON.
    Repeated runs are named in one line per scene through ``warn`` (stderr by default);
    under ``strict`` any repeat, or training data not wholly known, raises
    :class:`~cildrive.rollout.leakage.LeakageError` instead."""
    say = warn or (lambda line: print(line, file=sys.stderr))
    out: dict[str, Any] = {}
    notes: set[str] = set()
    for split in splits:
        runs = split.scaled_runs(runs_scale)
        per_scene: dict[str, Any] = {}
        for i, recipe in enumerate(split.scenes):
            check = assess_checkpoint(checkpoint, recipe.build(), split.scene_seed(i),
                                      range(runs), driver="policy")
            if strict and check.refusal is not None:
                raise LeakageError(f"benchmark --strict: split {split.name}, scene "
                                   f"{recipe.name}: {check.refusal}")
            if check.message is not None and check.message not in notes:
                notes.add(check.message)
                say(check.message)
            per_scene[recipe.name] = check.to_json()
        out[split.name] = per_scene
    return out


def row_headline(row: dict[str, Any]) -> dict[str, Any]:
    """A report row's headline figures (what a checkpoint's ``recipe.benchmark`` keeps)."""
    keys = ("split", "driver", "runs", "success_pct", "crashes_per_100",
            "route_deviations_per_100", "timeouts_per_100", "driving_score",
            "command_accuracy", "route_completion")
    return {k: row.get(k) for k in keys}


def measured_rows(report_file: str | os.PathLike[str]) -> tuple[str, list[dict[str, Any]]]:
    """The checkpoint a finished benchmark report measured and its policy rows' headlines.

    Refused (:class:`CildriveError`, naming the file and key) when the file is not such a
    report, measured no checkpoint, or that checkpoint's file no longer has the sha256
    the report recorded (it was replaced after the benchmark)."""
    path = Path(report_file)
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CildriveError(f"{path}: not a readable JSON report: {exc}"[:200]) from None
    if not isinstance(report, dict) or report.get("schema") != REPORT_SCHEMA:
        raise CildriveError(f"{path}: schema: not a {REPORT_SCHEMA} report")
    ck = report.get("checkpoint")
    if not isinstance(ck, dict) or not isinstance(ck.get("path"), str) \
            or not isinstance(ck.get("sha256"), str):
        raise CildriveError(f"{path}: checkpoint: the report measured no checkpoint")
    rows = report.get("rows")
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise CildriveError(f"{path}: rows: must be a list of rows")
    file = resolve_checkpoint(ck["path"])
    if not file.is_file() or file_sha256(file) != ck["sha256"]:
        raise CildriveError(f"{path}: checkpoint.sha256: {file} is not the file this report "
                            f"measured (missing or changed since)")
    return str(file), [row_headline(r) for r in rows if r.get("driver") == "policy"]


def _claim_folder(out: Path, state: dict[str, Any], force: bool) -> None:
    """Refuse a finished report (without force) or a folder of another benchmark; then
    write ``benchmark.json``. ``force`` discards what an earlier benchmark left."""
    if out.exists() and not out.is_dir():
        raise CildriveError(f"{out}: exists and is not a folder")
    report, state_path = out / REPORT_NAME, out / STATE_NAME
    if force:
        for name in ("results", "figures", "scenes"):
            shutil.rmtree(out / name, ignore_errors=True)
        for name in (REPORT_NAME, MARKDOWN_NAME, STATE_NAME):
            (out / name).unlink(missing_ok=True)
    elif report.exists():
        raise CildriveError(f"{report}: exists; pass --force to run the benchmark again")
    elif state_path.exists():
        try:
            old = json.loads(state_path.read_text())
        except (OSError, ValueError) as exc:
            raise CildriveError(f"{state_path}: unreadable ({exc}); pass --force") from None
        for key in state:
            if old.get(key) != state[key]:
                raise CildriveError(
                    f"{state_path}: this folder holds a benchmark with {key} = "
                    f"{old.get(key)!r}, not {state[key]!r}; use another --out or --force")
    out.mkdir(parents=True, exist_ok=True)
    write_json(state_path, state)


def _scene_file(out: Path, split: Split, index: int) -> Path:
    recipe = split.scenes[index]
    path = out / "scenes" / f"{recipe.name}.yaml"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        dump_scene(recipe.build(), path, force=True)
    return path


def _save_scene_result(path: Path, report: dict[str, Any], tracks: list[Track]) -> None:
    """The runs' trajectories (npz), then the report (json, the commit marker)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {}
    for i, t in enumerate(tracks):
        arrays[f"trajectory_{i}"] = t.trajectory.astype(np.float32)
        arrays[f"purposes_{i}"] = t.purposes.astype(np.int8)
        arrays[f"final_pose_{i}"] = t.final_pose.astype(np.float32)
    with atomic_path(path.with_suffix(".npz")) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)  # type: ignore[arg-type]
    write_json(path, report)


def _load_scene_result(path: Path, runs: int, seed: int) -> tuple[dict[str, Any],
                                                                   list[Track]] | None:
    """A cached scene result of these runs and seed, or None."""
    npz = path.with_suffix(".npz")
    if not (path.exists() and npz.exists()):
        return None
    try:
        report = json.loads(path.read_text())
        if report.get("runs") != runs or report.get("seed") != seed:
            return None
        with np.load(npz) as z:
            tracks = [Track(outcome=r["outcome"], crash=r.get("crash"),
                            trajectory=z[f"trajectory_{i}"], purposes=z[f"purposes_{i}"],
                            final_pose=z[f"final_pose_{i}"], deviation=r.get("deviation"))
                      for i, r in enumerate(report["per_run"])]
    except (OSError, ValueError, KeyError) as exc:
        log.warning("%s: unreadable cached result (%s); running it again", path, exc)
        return None
    return report, tracks


def _run_scene(req: BenchmarkRequest, out: Path, split: Split, index: int, driver: str,
               predictor: Predictor | None, runs: int, cluster: Cluster | None = None,
               ) -> tuple[dict[str, Any], list[Track]]:
    seed = split.scene_seed(index)
    path = out / "results" / driver / split.name / f"{split.scenes[index].name}.json"
    cached = _load_scene_result(path, runs, seed)
    if cached is not None:
        return cached
    scene_path = _scene_file(out, split, index)
    ev = run_evaluation(str(scene_path), driver="expert" if driver == "expert" else None,
                        predictor=predictor if driver == "policy" else None,
                        device=req.device, runs=runs, seed=seed, batch_size=req.batch_size,
                        sim_overrides=split.sim_settings(), progress=False, cluster=cluster)
    report = dict(ev.report, split=split.name, scene_recipe=dataclasses.asdict(
        split.scenes[index]))
    tracks = [Track(outcome=r.outcome, crash=r.crash, trajectory=r.trajectory,
                    purposes=np.asarray(r.purposes), final_pose=np.asarray(r.final_pose),
                    deviation=r.deviation)
              for r in ev.results]
    _save_scene_result(path, report, tracks)
    return report, tracks


def _scene_row(report: dict[str, Any]) -> dict[str, Any]:
    return {"scene": report["scene"], "seed": report["seed"],
            "wall_time_s": report.get("wall_time_s"), **leaderboard_metrics(report["per_run"])}


def _run_split(req: BenchmarkRequest, out: Path, split: Split, driver: str,
               predictor: Predictor | None, cluster: Cluster | None = None) -> dict[str, Any]:
    runs = split.scaled_runs(req.runs_scale)
    reports: list[dict[str, Any]] = []
    panels = []
    t0 = time.perf_counter()
    with tqdm(total=runs * len(split.scenes), desc=f"{split.name} ({driver})", unit="run",
              disable=not req.progress, file=sys.stderr) as bar:
        def scene(i: int) -> tuple[dict[str, Any], list[Track]]:
            got = _run_scene(req, out, split, i, driver, predictor, runs, cluster)
            bar.update(runs)
            return got

        if cluster is None:
            done = [scene(i) for i in range(len(split.scenes))]
        else:  # every scene's tasks in flight at once; each scene's result as without Ray
            with ThreadPoolExecutor(max_workers=len(split.scenes)) as pool:
                done = list(pool.map(scene, range(len(split.scenes))))
        for i, (report, tracks) in enumerate(done):
            reports.append(report)
            panels.append((load_scene(_scene_file(out, split, i)), tracks))
    suffix = "" if driver == "policy" or req.checkpoint is None else "_expert"
    figure = Path("figures") / f"{split.name}{suffix}.png"
    save_split_figure(panels, out / figure, title=f"{split.name}: {driver}")
    per_run = [r for rep in reports for r in rep["per_run"]]
    return {
        "split": split.name, "driver": driver, "scenes": len(split.scenes),
        "runs_per_scene": runs, "seeds": [rep["seed"] for rep in reports],
        **leaderboard_metrics(per_run),
        # the time the runs took (summed over scenes, so a resumed split counts each once)
        "wall_time_s": sum(float(rep.get("wall_time_s") or 0.0) for rep in reports),
        "elapsed_s": time.perf_counter() - t0,  # this invocation, cached scenes included
        "figure": str(figure),
        "per_scene": [_scene_row(rep) for rep in reports],
    }


def run_benchmark(req: BenchmarkRequest) -> tuple[dict[str, Any], Path]:
    """Run (or continue) the benchmark and write its files; returns (report, path)."""
    suite: Suite = get_suite(req.suite)
    splits = suite.select(list(req.splits) if req.splits else None)
    positive(req.runs_scale, "--runs-scale", error=ConfigError)
    if req.batch_size < 1:
        raise ConfigError(f"--batch-size: must be >= 1, got {req.batch_size}")
    out = Path(req.out_dir)
    predictor = None
    checkpoint_info = None
    if req.checkpoint is not None:
        predictor = load_policy(req.checkpoint, device=req.device)
        checkpoint_info = dict(predictor.info, path=str(req.checkpoint),
                               sha256=file_sha256(resolve_checkpoint(req.checkpoint)))
    drivers = (["policy", "expert"] if req.with_expert else ["policy"]) \
        if predictor is not None else ["expert"]
    state = {"schema": REPORT_SCHEMA, "suite": suite.name, "suite_version": suite.version,
             "runs_scale": req.runs_scale, "drivers": drivers,
             "checkpoint_sha256": checkpoint_info["sha256"] if checkpoint_info else None}
    leakage = (check_leakage(req.checkpoint, splits, req.runs_scale, strict=req.strict)
               if req.checkpoint is not None else None)
    _claim_folder(out, state, req.force)
    t0 = time.perf_counter()
    cluster = connect(req.ray) if req.ray is not None else None
    rows = [_run_split(req, out, split, d, predictor, cluster)
            for split in splits for d in drivers]
    report = {
        "schema": REPORT_SCHEMA,
        "suite": suite.name, "suite_version": suite.version,
        "comparable": req.runs_scale == 1.0 and len(splits) == len(suite.splits),
        "runs_scale": req.runs_scale,
        "splits": [s.name for s in splits],
        "drivers": drivers,
        "rows": rows,
        "driving_score": {"formula": "100 * mean_i(RC_i * P_i)",
                          "penalty": {"vehicle": PENALTY_VEHICLE, "static": PENALTY_STATIC}},
        "checkpoint": checkpoint_info,
        "leakage": leakage,
        "device": req.device, "batch_size": req.batch_size,
        "wall_time_s": time.perf_counter() - t0,
        "code_version": code_version(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "files": {"markdown": MARKDOWN_NAME, "state": STATE_NAME},
    }
    write_text_atomic(out / MARKDOWN_NAME, benchmark_markdown(report))
    path = out / REPORT_NAME
    write_json(path, report)
    return report, path
