"""``cildrive demo``: the whole method end to end on the embedded simulator.

1. **Collect** expert demonstrations on both built-in scenes (with steering-noise
   injection, so the data shows recoveries) into ``DIR/data/expert.h5``;
2. **train** a policy on them into ``DIR/train/round0/``: the ``generalist`` config (a
   small ConvNet at 48 x 144, ``docs/generalization.md``) for 3 epochs, which trains
   about four times as fast as the ``cpu`` config's ResNet on a CPU without bf16 and
   drove better in the demo's own evaluation (``docs/performance.md``, "The demo");
   then ``dagger_rounds`` times: **DAgger** (Ross et al. 2011): the policy drives, the
   expert labels every frame (``DIR/data/dagger<k>.h5``), and the policy is fine-tuned on
   all data so far (``DIR/train/round<k>/``). The paper trains on expert driving only;
   the states a policy reaches by its own mistakes are what that data lacks;
3. **evaluate** the trained policy over ``runs`` seeded runs on each built-in scene and
   on one generated scene that was never trained on (``DIR/scenes/``), and the expert on
   the same scenes and seeds, into ``DIR/eval/<scene>/{policy,expert}/``;
4. write ``DIR/report.md``: crashes per 100 runs per scene for the policy, the expert and
   the paper, with each evaluation's figure; and ``DIR/demo.json`` (the numbers, the
   stage times and every path).

The evaluation seed lies in the evaluation range (``EVALUATION_SEEDS`` of
:mod:`cildrive.rollout.settings`), the collection seeds (``collect_seed`` and one more
per DAgger round) in the collection range, so no evaluated run repeats a recorded
episode (``evaluate`` would say so: ``report.json``'s ``leakage``). ``--quick`` is a
smoke run of the same stages at toy sizes (a minute or two); its numbers mean nothing.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from cildrive.core.errors import CildriveError
from cildrive.core.io import write_json
from cildrive.pipelines.evaluate import evaluate
from cildrive.rollout.collect import CollectRequest, collect
from cildrive.rollout.settings import COLLECTION_SEEDS, DEFAULT_EVALUATION_SEED, EVALUATION_SEEDS
from cildrive.sim.generator import generate_scene
from cildrive.sim.scene_io import dump_scene
from cildrive.training.config import load_config
from cildrive.training.train import train
from cildrive.viz.report import SummaryRow, write_summary_report

BUILTIN = ("narrow_track", "parking_lot")


@dataclass(frozen=True, kw_only=True)
class DemoPlan:
    """The sizes of each stage; :data:`FULL` and :data:`QUICK` are the shipped plans."""

    episodes_per_scene: int = 60  # expert episodes recorded on each built-in scene
    route_length_m: float = 150.0  # [m] of each recorded and evaluated route
    noise_probability: float = 0.6  # share of recorded episodes with steering noise
    collect_seed: int = 0
    config: str = "generalist"  # the training config (a small ConvNet: fast to train)
    overrides: tuple[str, ...] = ()  # --set overrides of the training config
    epochs: int | None = 3  # None: the config's
    dagger_rounds: int = 1  # rounds of: the policy drives and the expert labels, fine-tune
    dagger_episodes: int = 30  # per built-in scene and round
    dagger_epochs: int = 1  # fine-tuning epochs per round
    eval_runs: int = 100  # per scene
    eval_seed: int = DEFAULT_EVALUATION_SEED  # root seed of the evaluation runs
    generated_kind: str = "parking_lot"  # the unseen scene
    generated_seed: int = 7
    batch_size: int = 25  # vehicles driven together
    workers: int = 2  # collection processes (the file is the same bytes for any number)

    def __post_init__(self) -> None:
        if self.episodes_per_scene < 1 or self.eval_runs < 1 or self.batch_size < 1:
            raise CildriveError("demo: episodes, runs and batch size must be at least 1")
        if self.route_length_m <= 0:
            raise CildriveError("demo: the route length must be > 0")
        last = self.collect_seed + self.dagger_rounds
        if self.collect_seed not in COLLECTION_SEEDS or last not in COLLECTION_SEEDS \
                or self.eval_seed not in EVALUATION_SEEDS:
            raise CildriveError(f"demo: collection seeds {self.collect_seed}..{last} must lie "
                                f"in {COLLECTION_SEEDS} and the evaluation seed "
                                f"{self.eval_seed} in {EVALUATION_SEEDS}")


FULL = DemoPlan()
QUICK = DemoPlan(episodes_per_scene=3, route_length_m=40.0, epochs=1, eval_runs=3,
                 batch_size=4, overrides=("data.val_fraction=0.2",), dagger_episodes=2,
                 dagger_epochs=1, workers=1)


def run_demo(out_dir: str | os.PathLike[str], *, plan: DemoPlan = FULL, force: bool = False,
             progress: bool = True, say: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every stage (see the module docstring); returns what ``demo.json`` holds."""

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
    data = [out / "data" / "expert.h5"]
    data[0].parent.mkdir(exist_ok=True)
    common_collect: dict[str, Any] = {
        "scenes": BUILTIN, "workers": plan.workers, "batch_size": plan.batch_size,
        "mode": "force" if force else "create", "route_length_m": plan.route_length_m,
        "progress": progress}
    summary = collect(CollectRequest(
        episodes=plan.episodes_per_scene, seed=plan.collect_seed, out=str(data[0]),
        noise=plan.noise_probability > 0, noise_probability=plan.noise_probability,
        **common_collect))
    times["collect_s"] = time.perf_counter() - t
    written.append(str(data[0]))
    say(f"      {summary.get('frames', '?')} frames in {times['collect_s']:.0f} s -> {data[0]}")

    say(f"[2/4] training the {config.name} config"
        f"{f', then {plan.dagger_rounds} DAgger round(s)' if plan.dagger_rounds else ''}")
    t = time.perf_counter()
    result = train(data, config, out / "train" / "round0", force=force, progress=progress,
                   epochs=plan.epochs, say=lambda s: say(f"      {s}"))
    history = [result.history]
    for k in range(1, plan.dagger_rounds + 1):
        t_k = time.perf_counter()
        extra = out / "data" / f"dagger{k}.h5"
        summary = collect(CollectRequest(
            episodes=plan.dagger_episodes, seed=plan.collect_seed + k, out=str(extra),
            checkpoint=str(result.best_checkpoint), **common_collect))
        data.append(extra)
        written.append(str(extra))
        say(f"      DAgger round {k}: the policy drove {summary.get('frames', '?')} frames "
            f"({time.perf_counter() - t_k:.0f} s); fine-tuning on all {len(data)} files")
        tuned = load_config(config.to_dict(),
                            [f"train.init_from={result.best_checkpoint}"])
        result = train(data, tuned, out / "train" / f"round{k}", force=force,
                       progress=progress, epochs=plan.dagger_epochs,
                       say=lambda s: say(f"      {s}"))
        history.append(result.history)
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
        common: dict[str, Any] = {"runs": plan.eval_runs, "seed": plan.eval_seed, "force": True,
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
              "train_history": history, "evaluations": evals,
              "total_s": sum(times.values()), "written": written}
    record_path = out / "demo.json"
    write_json(record_path, record, indent=1)
    written.append(str(record_path))
    say("wrote:\n  " + "\n  ".join(written))
    return record


def _headline(report: dict[str, Any]) -> dict[str, Any]:
    keys = ("runs", "crashes", "timeouts", "success_rate", "crash_rate", "route_completion",
            "mean_abs_lateral_error_m", "min_clearance_m", "steering_smoothness")
    return {k: report.get(k) for k in keys}


def _write_report(out: Path, rows: Sequence[tuple[str, Path, Path]], plan: DemoPlan,
                  times: dict[str, float]) -> Path:
    summary = [SummaryRow(scene=name, policy=p, expert=e) for name, p, e in rows]
    notes = [
        f"Expert data: {plan.episodes_per_scene} episodes on each built-in scene "
        f"({100 * plan.noise_probability:.0f} % of them with steering-noise injection), "
        f"seed {plan.collect_seed}; then {plan.dagger_rounds} DAgger round(s) of "
        f"{plan.dagger_episodes} policy-driven, expert-labelled episodes per scene; "
        f"training config `{plan.config}`"
        f"{' with ' + ', '.join(plan.overrides) if plan.overrides else ''}; evaluation: "
        f"{plan.eval_runs} runs per scene, seed {plan.eval_seed}, routes of "
        f"{plan.route_length_m:g} m from perturbed starts.",
        f"`{rows[-1][0]}` was generated (kind {plan.generated_kind}, seed "
        f"{plan.generated_seed}) and never trained on.",
        "Stage times: " + ", ".join(f"{k[:-2]} {v:.0f} s" for k, v in times.items()) + ".",
    ]
    return write_summary_report(out / "report.md", summary, title="cildrive demo",
                                notes=notes)
