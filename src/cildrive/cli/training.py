"""The training side of the command line: ``train``, ``export``, ``ensemble`` and
``bench train``.

Kept apart from :mod:`cildrive.cli.main` so that torch is imported only by these commands.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from cildrive.core.io import dumps_json


def cmd_train(args: argparse.Namespace) -> int:
    from cildrive.training.config import load_config
    from cildrive.training.train import train

    if args.resume and (args.config or args.set):
        config = load_config(args.config or "cpu", args.set or ())  # must match the stored
    elif args.resume:
        config = None
    else:
        config = load_config(args.config or "cpu", args.set or ())
    result = train(args.data, config, args.out, resume=args.resume, force=args.force,
                   progress=not args.no_progress, epochs=args.epochs)
    if int(os.environ.get("RANK", "0")) == 0:  # under torchrun only rank 0 writes
        print(f"wrote {result.best_checkpoint} (best by validation), {result.last_checkpoint}, "
              f"{result.out_dir / 'metrics.csv'}, {result.out_dir / 'tensorboard'}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from cildrive.policy.export import export_onnx

    info = export_onnx(args.checkpoint, args.onnx, force=args.force, check=not args.no_check)
    print(dumps_json(info).rstrip() if args.json else
          f"wrote {info['path']} (opset {info['opset']}); onnxruntime vs PyTorch: max "
          f"|prob diff| {info['max_abs_prob_diff']:.2e}, argmax agreement "
          f"{100 * info['argmax_agreement']:.1f} %" if info.get("checked") else
          f"wrote {info['path']}")
    return 0


def cmd_ensemble(args: argparse.Namespace) -> int:
    from cildrive.pipelines.benchmark import measured_rows
    from cildrive.pipelines.ensemble import build_ensemble

    benchmarked, rows = measured_rows(args.benchmark) if args.benchmark else (None, None)
    info = build_ensemble(args.checkpoints, args.out, benchmark_rows=rows,
                          benchmarked=benchmarked, force=args.force)
    print(dumps_json(info).rstrip() if args.json else
          f"wrote {info['path']}: {info['members']} networks, "
          f"{info['bytes'] / 2**20:.1f} MiB"
          + (f", with {info['benchmark_rows']} benchmark rows of {args.benchmark}"
             if rows is not None else ""))
    return 0


def cmd_bench_train(args: argparse.Namespace) -> int:
    from cildrive.pipelines.bench import bench_train

    result: dict[str, Any] = bench_train(args.config, overrides=args.set or (),
                                         steps=args.steps, repeats=args.repeats,
                                         warmup=args.warmup)
    if args.json:
        print(dumps_json(result).rstrip())
    else:
        print(f"{result['config']} ({result['backbone']}, {result['input']}, "
              f"{result['precision']}): {result['train_images_per_s']:.1f} training images/s "
              f"(batch {result['batch_size']}), {result['infer_ms_per_frame']:.2f} ms a frame "
              f"(batch 1)")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from cildrive.pipelines.demo import FULL, QUICK, run_demo

    plan = QUICK if args.quick else FULL
    run_demo(args.out, plan=plan, force=args.force, progress=not args.no_progress)
    return 0


def cmd_recipe_generalist(args: argparse.Namespace) -> int:
    import dataclasses

    from cildrive.pipelines.recipe import FULL, QUICK, parse_plan_setting, run_generalist

    plan = QUICK if args.quick else FULL
    for text in args.plan or ():
        plan = parse_plan_setting(plan, text)
    changes: dict[str, Any] = {}
    if args.scenes is not None:
        changes["scenes"] = args.scenes
    if args.dagger_rounds is not None:
        changes["dagger_rounds"] = args.dagger_rounds
    if args.workers is not None:
        changes["workers"] = args.workers
    if args.seed is not None:
        changes["overrides"] = (*plan.overrides, f"train.seed={args.seed}")
    if args.set:
        changes["overrides"] = (*changes.get("overrides", plan.overrides), *args.set)
    if args.no_benchmark:
        changes["benchmark_runs_scale"] = 0.0
    if args.validation_runs_scale is not None:
        changes["validation_runs_scale"] = args.validation_runs_scale
    if changes:
        plan = dataclasses.replace(plan, **changes)
    run_generalist(args.out, plan=plan, force=args.force, progress=not args.no_progress,
                   round0_from=args.round0_from)
    return 0


def add_commands(sub: Any, bench: Any) -> None:
    """Add ``train``, ``export``, ``ensemble``, ``demo`` and ``recipe`` to ``sub``, and
    ``train`` to the bench ones."""
    q = sub.add_parser("demo", help="collect, train and evaluate end to end; one report")
    q.add_argument("--out", required=True, metavar="DIR", help="the demo's folder")
    q.add_argument("--quick", action="store_true",
                   help="a smoke run at toy sizes (a minute or two; its numbers mean nothing)")
    q.add_argument("--force", action="store_true", help="replace a demo already in DIR")
    q.add_argument("--no-progress", action="store_true", help="no progress bars")
    q.set_defaults(func=cmd_demo)

    recipe = sub.add_parser("recipe", help="shipped end-to-end training recipes")
    rs = recipe.add_subparsers(dest="recipe_command", metavar="RECIPE", required=True)
    q = rs.add_parser("generalist", help="a policy for scenes it never saw: expert data from "
                      "many generated scenes, DAgger across scenes, the benchmark, one "
                      "small checkpoint (docs/generalization.md); rerun to resume")
    q.add_argument("--out", required=True, metavar="DIR", help="the recipe's folder")
    q.add_argument("--quick", action="store_true",
                   help="every stage at toy sizes (a few minutes; its numbers mean nothing)")
    q.add_argument("--scenes", type=int, default=None, metavar="N",
                   help="generated scenes the expert drives, two thirds of them parking "
                        "lots (default 60)")
    q.add_argument("--dagger-rounds", type=int, default=None, metavar="K",
                   help="DAgger rounds (default 2)")
    q.add_argument("--seed", type=int, default=None, help="the training seed (default 0)")
    q.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a key of the generalist training config")
    q.add_argument("--workers", type=int, default=None,
                   help="collection processes (default 2)")
    q.add_argument("--plan", action="append", metavar="KEY=VALUE",
                   help="set any field of the plan (cildrive.pipelines.recipe.GeneralistPlan, "
                        "docs/generalization.md), e.g. episodes_per_scene=1; applied before "
                        "the flags above")
    q.add_argument("--no-benchmark", action="store_true", help="skip the benchmark stage")
    q.add_argument("--validation-runs-scale", type=float, default=None, metavar="F",
                   help="runs of cildrive-v1-val per round that choose the round to ship "
                        "(default 0.25; 0: no validation, ship the last round)")
    q.add_argument("--round0-from", default=None, metavar="RUN",
                   help="take round 0 (the expert data, its training and validation) from "
                        "the recipe run in folder RUN instead of computing it: its plan "
                        "must agree with this one on everything round 0 reads (datasets "
                        "are hard-linked where possible)")
    q.add_argument("--force", action="store_true", help="start over, replacing DIR's run")
    q.add_argument("--no-progress", action="store_true", help="no progress bars")
    q.set_defaults(func=cmd_recipe_generalist)

    q = sub.add_parser("train", help="train a conditional policy on recorded datasets")
    q.add_argument("--data", nargs="+", required=True, metavar="H5", help="dataset files")
    q.add_argument("--config", default=None,
                   help="shipped config name (cpu, paper) or a YAML path (default: cpu)")
    q.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a config key, e.g. optim.lr=3e-4 (repeatable)")
    q.add_argument("--out", required=True, metavar="DIR", help="the run folder")
    q.add_argument("--epochs", type=int, default=None,
                   help="override optim.epochs (also to extend a resumed run)")
    q.add_argument("--resume", action="store_true", help="go on from DIR/last.pt")
    q.add_argument("--force", action="store_true", help="replace a run already in DIR")
    q.add_argument("--no-progress", action="store_true", help="no progress bars")
    q.set_defaults(func=cmd_train)

    q = sub.add_parser("export", help="export a checkpoint to ONNX (checked with onnxruntime)")
    q.add_argument("--checkpoint", required=True)
    q.add_argument("--onnx", required=True, metavar="FILE", help="the .onnx file to write")
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.add_argument("--no-check", action="store_true", help="skip the onnxruntime parity check")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_export)

    q = sub.add_parser("ensemble", help="several checkpoints of one network config as one "
                       "policy: their steering probabilities averaged (docs/training.md)")
    q.add_argument("checkpoints", nargs="+", metavar="CHECKPOINT",
                   help="two or more checkpoints (pretrained:NAME too); the first one's "
                        "config and recipe become the ensemble's")
    q.add_argument("-o", "--out", required=True, metavar="FILE", help="the .pt file to write")
    q.add_argument("--benchmark", default=None, metavar="REPORT",
                   help="a cildrive benchmark report.json measured on this ensemble (the "
                        "file written before without it): its policy rows are stored as "
                        "recipe.benchmark")
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_ensemble)

    q = bench.add_parser("train", help="training images per second and inference latency")
    q.add_argument("--config", default="cpu")
    q.add_argument("--set", action="append", metavar="KEY=VALUE")
    q.add_argument("--steps", type=int, default=10, help="timed training steps per repeat")
    q.add_argument("--repeats", type=int, default=5, help="timed runs; the median is reported")
    q.add_argument("--warmup", type=int, default=2, help="untimed training steps first")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=cmd_bench_train)
