"""``cildrive demo``: the whole method end to end on the embedded simulator.

1. **Collect** expert demonstrations on both built-in scenes (with steering-noise
   injection, so the data shows recoveries) into ``DIR/data/expert.h5``;
2. **train** the ``cpu`` config on them into ``DIR/train/``;
3. **evaluate** the trained policy over ``runs`` seeded runs on each built-in scene and
   on one generated scene that was never trained on (``DIR/scenes/``), and the expert on
   the same scenes and seeds, into ``DIR/eval/<scene>/{policy,expert}/``;
4. write ``DIR/report.md``: crashes per 100 runs per scene for the policy, the expert and
   the paper, with each evaluation's figure; and ``DIR/demo.json`` (the numbers, the
   stage times and every path).

Evaluation seeds differ from the collection seed, so the evaluated routes and start
perturbations are not the recorded ones. ``--quick`` is a smoke run of the same stages
at toy sizes (a minute or two); its numbers mean nothing.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from cildrive.errors import CildriveError

BUILTIN = ("narrow_track", "parking_lot")


@dataclass(frozen=True, kw_only=True)
class DemoPlan:
    """The sizes of each stage; :data:`FULL` and :data:`QUICK` are the shipped plans."""

    episodes_per_scene: int = 60  # expert episodes recorded on each built-in scene
    route_length_m: float = 150.0  # [m] of each recorded and evaluated route
    noise: bool = True  # steering-noise injection while recording (labels stay clean)
    collect_seed: int = 0
    config: str = "cpu"  # the training config
    overrides: tuple[str, ...] = ()  # --set overrides of the training config
    epochs: int | None = None  # None: the config's
    eval_runs: int = 100  # per scene
    eval_seed: int = 1000  # root seed of the evaluation runs (not the collection's)
    generated_kind: str = "parking_lot"  # the unseen scene
    generated_seed: int = 7
    batch_size: int = 25  # vehicles driven together
    workers: int = 1  # collection processes

    def __post_init__(self) -> None:
        if self.episodes_per_scene < 1 or self.eval_runs < 1 or self.batch_size < 1:
            raise CildriveError("demo: episodes, runs and batch size must be at least 1")
        if self.route_length_m <= 0:
            raise CildriveError("demo: the route length must be > 0")


FULL = DemoPlan()
QUICK = DemoPlan(episodes_per_scene=3, route_length_m=40.0, epochs=1, eval_runs=3,
                 batch_size=4, overrides=("data.val_fraction=0.2",))


def run_demo(out_dir: str | os.PathLike[str], *, plan: DemoPlan = FULL, force: bool = False,
             progress: bool = True, say: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every stage (see the module docstring); returns what ``demo.json`` holds."""
    from cildrive.collect import CollectRequest, collect
    from cildrive.config import load_config
    from cildrive.evaluate import evaluate
    from cildrive.sim.generator import generate_scene
    from cildrive.sim.scene_io import dump_scene
    from cildrive.train import train

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CildriveError(f"--out: {out} exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not force:
        raise CildriveError(f"--out: {out} is not empty; pass --force to replace the demo "
                            f"in it")
    out.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    written: list[str] = []
    config = load_config(plan.config, plan.overrides)  # fail before any work

    say(f"[1/4] collecting {plan.episodes_per_scene} expert episodes on each of "
        f"{', '.join(BUILTIN)}")
    t = time.perf_counter()
    data = out / "data" / "expert.h5"
    data.parent.mkdir(exist_ok=True)
    summary = collect(CollectRequest(
        scenes=BUILTIN, episodes=plan.episodes_per_scene, seed=plan.collect_seed,
        out=str(data), workers=plan.workers, batch_size=plan.batch_size,
        mode="force" if force else "create", noise=plan.noise,
        route_length_m=plan.route_length_m, progress=progress))
    times["collect_s"] = time.perf_counter() - t
    written.append(str(data))
    say(f"      {summary.get('frames', '?')} frames in {times['collect_s']:.0f} s -> {data}")

    say(f"[2/4] training the {config.name} config")
    t = time.perf_counter()
    result = train([data], config, out / "train", force=force, progress=progress,
                   epochs=plan.epochs, say=lambda s: say(f"      {s}"))
    times["train_s"] = time.perf_counter() - t
    checkpoint = result.best_checkpoint
    written += [str(checkpoint), str(result.out_dir / "metrics.csv")]

    gen_path = out / "scenes" / f"generated_{plan.generated_kind}_{plan.generated_seed}.yaml"
    gen_path.parent.mkdir(exist_ok=True)
    dump_scene(generate_scene(plan.generated_kind, plan.generated_seed), gen_path, force=True)
    written.append(str(gen_path))
    scenes = [*BUILTIN, str(gen_path)]
    say(f"[3/4] evaluating the policy and the expert, {plan.eval_runs} runs on each of "
        f"{', '.join(Path(s).stem for s in scenes)}")
    t = time.perf_counter()
    rows = []
    evals: dict[str, Any] = {}
    for scene in scenes:
        name = Path(scene).stem
        common = {"runs": plan.eval_runs, "seed": plan.eval_seed, "force": True,
                  "batch_size": plan.batch_size, "progress": progress,
                  "sim_overrides": {"route_length_m": plan.route_length_m}}
        policy, p_path = evaluate(scene, checkpoint=checkpoint,
                                  out_dir=out / "eval" / name / "policy", **common)
        expert, e_path = evaluate(scene, driver="expert",
                                  out_dir=out / "eval" / name / "expert", **common)
        written += [str(p_path), str(p_path.with_name("report.md")), str(e_path)]
        evals[name] = {"policy": _headline(policy), "expert": _headline(expert),
                       "trained_on": name in BUILTIN}
        rows.append((name, p_path.parent, e_path.parent))
        say(f"      {name}: policy {policy['crashes']} crashes / {policy['runs']} runs, "
            f"expert {expert['crashes']}")
    times["evaluate_s"] = time.perf_counter() - t

    say("[4/4] writing the report")
    md = _write_report(out, rows, plan, times)
    written.append(str(md))
    record = {"plan": asdict(plan), "times_s": times, "checkpoint": str(checkpoint),
              "train_history": result.history, "evaluations": evals,
              "total_s": sum(times.values()), "written": written}
    record_path = out / "demo.json"
    record_path.write_text(json.dumps(record, indent=1, default=str) + "\n", encoding="utf-8")
    written.append(str(record_path))
    say("wrote:\n  " + "\n  ".join(written))
    return record


def _headline(report: dict[str, Any]) -> dict[str, Any]:
    keys = ("runs", "crashes", "timeouts", "success_rate", "crash_rate", "route_completion",
            "mean_abs_lateral_error_m", "min_clearance_m", "steering_smoothness")
    return {k: report.get(k) for k in keys}


def _write_report(out: Path, rows: Sequence[tuple[str, Path, Path]], plan: DemoPlan,
                  times: dict[str, float]) -> Path:
    from cildrive.report import SummaryRow, write_summary_report

    summary = [SummaryRow(scene=name, policy=p, expert=e) for name, p, e in rows]
    notes = [
        f"Expert data: {plan.episodes_per_scene} episodes on each built-in scene "
        f"({'with' if plan.noise else 'without'} steering-noise injection), seed "
        f"{plan.collect_seed}; training config `{plan.config}`"
        f"{' with ' + ', '.join(plan.overrides) if plan.overrides else ''}; evaluation: "
        f"{plan.eval_runs} runs per scene, seed {plan.eval_seed}, routes of "
        f"{plan.route_length_m:g} m from perturbed starts.",
        f"`{rows[-1][0]}` was generated (kind {plan.generated_kind}, seed "
        f"{plan.generated_seed}) and never trained on.",
        "Stage times: " + ", ".join(f"{k[:-2]} {v:.0f} s" for k, v in times.items()) + ".",
    ]
    return write_summary_report(out / "report.md", summary, title="cildrive demo",
                                notes=notes)


def quick_plan(plan: DemoPlan = QUICK, **changes: Any) -> DemoPlan:
    """A plan with some fields changed (for tests and experiments)."""
    return replace(plan, **changes)
