"""``cildrive benchmark``: a versioned suite of splits, for a policy and the expert.

Registered from :mod:`cildrive.cli.main`; the heavy modules are imported inside the
command, so that ``cildrive --help`` stays quick.
"""

from __future__ import annotations

import argparse
from typing import Any

from cildrive.cli.common import add_ray_option
from cildrive.core.errors import CildriveError
from cildrive.core.io import dumps_json


def cmd_benchmark_list(args: argparse.Namespace) -> int:
    from cildrive.rollout.suite import SUITES

    if args.json:
        print(dumps_json({name: {
            "version": s.version,
            "splits": [{"name": sp.name, "scenes": [r.name for r in sp.scenes],
                        "runs_per_scene": sp.runs_per_scene, "runs": sp.runs,
                        "seed": sp.seed} for sp in s.splits]} for name, s in SUITES.items()},
            indent=None))
        return 0
    for name, s in SUITES.items():
        print(f"{name} (version {s.version}): {s.description}")
        for sp in s.splits:
            print(f"  {sp.name}: {len(sp.scenes)} scenes x {sp.runs_per_scene} runs = "
                  f"{sp.runs} runs, seeds {sp.seed}..{sp.scene_seed(len(sp.scenes) - 1)}; "
                  f"{sp.description}")
    return 0


def cmd_benchmark(args: argparse.Namespace) -> int:
    if args.list:
        return cmd_benchmark_list(args)
    if args.checkpoint is not None and args.driver is not None:
        raise CildriveError("benchmark: --driver and --checkpoint exclude each other (with "
                            "--checkpoint the expert's row is run beside the policy's)")
    if args.checkpoint is None and args.driver is None:
        raise CildriveError("benchmark: give --checkpoint C or --driver expert")
    if args.out is None:
        raise CildriveError("benchmark: --out DIR is required")
    if args.no_expert and args.checkpoint is None:
        raise CildriveError("benchmark: --no-expert applies to a --checkpoint run")
    from cildrive.pipelines.benchmark import BenchmarkRequest, run_benchmark

    splits = [s.strip() for s in args.splits.split(",") if s.strip()] if args.splits else None
    req = BenchmarkRequest(suite=args.suite, out_dir=args.out, checkpoint=args.checkpoint,
                           splits=splits, runs_scale=args.runs_scale, device=args.device,
                           batch_size=args.batch_size, force=args.force,
                           progress=not args.no_progress, strict=args.strict,
                           with_expert=not args.no_expert, ray=args.ray)
    report, path = run_benchmark(req)
    written = [str(path), str(path.parent / report["files"]["markdown"]),
               *(str(path.parent / r["figure"]) for r in report["rows"])]
    if args.json:
        skip = ("per_scene",)
        print(dumps_json({**{k: v for k, v in report.items() if k != "rows"},
                          "rows": [{k: v for k, v in r.items() if k not in skip}
                                   for r in report["rows"]],
                          "report": str(path), "written": written}, indent=None))
        return 0
    if not report["comparable"]:
        print("not comparable: a partial run (--runs-scale or --splits)")
    for r in report["rows"]:
        acc = r.get("command_accuracy")
        print(f"{r['split']:>18} {r['driver']:>6}: {r['runs']} runs, success "
              f"{r['success_pct']:.1f} %, crashes {r['crashes_per_100']:.1f}/100, "
              f"deviations {r['route_deviations_per_100']:.1f}/100, driving score "
              f"{r['driving_score']:.1f}, command accuracy "
              f"{'n/a' if acc is None else f'{100 * acc:.1f} %'}, {r['wall_time_s']:.0f} s")
    for f in dict.fromkeys(written):
        print(f"wrote {f}")
    return 0


def add_commands(sub: Any) -> None:
    """Add ``benchmark`` to the subcommands ``sub``."""
    q = sub.add_parser("benchmark", help="a versioned suite of splits (trained, unseen "
                       "layout and appearance, dense); writes DIR/report.json and report.md")
    q.add_argument("--list", action="store_true", help="print the suites and their splits")
    q.add_argument("--checkpoint", default=None, metavar="C",
                   help="benchmark this checkpoint's policy (and the expert beside it)")
    q.add_argument("--driver", choices=("expert",), default=None,
                   help="benchmark the expert alone")
    q.add_argument("--suite", default="cildrive-v1", help="the suite (default cildrive-v1)")
    q.add_argument("--out", default=None, metavar="DIR", help="folder for the report files")
    q.add_argument("--splits", default=None, metavar="A,B",
                   help="only these splits (the report is then marked not comparable)")
    q.add_argument("--runs-scale", type=float, default=1.0, metavar="F",
                   help="runs per scene times F, at least 1 (a smoke run; not comparable)")
    q.add_argument("--device", default="cpu", help="where the policy runs (cpu, cuda, ...)")
    q.add_argument("--batch-size", type=int, default=16,
                   help="vehicles driven together (does not change results)")
    q.add_argument("--force", action="store_true",
                   help="discard an existing report and its cached results")
    q.add_argument("--strict", action="store_true",
                   help="refuse runs that repeat an episode the policy was trained on")
    q.add_argument("--no-expert", action="store_true",
                   help="with --checkpoint: the policy's rows only, not the expert's beside "
                        "them (half the time)")
    q.add_argument("--json", action="store_true", help="print the report as one JSON object")
    q.add_argument("--no-progress", action="store_true", help="no progress bars")
    add_ray_option(q)
    q.set_defaults(func=cmd_benchmark)
