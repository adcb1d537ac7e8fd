"""The evaluation side of the command line: ``evaluate`` and ``drive``.

Kept apart from :mod:`cildrive.cli.main` (as :mod:`cildrive.cli.training` is) to keep both
modules small; the heavy modules are still imported inside the commands.
"""

from __future__ import annotations

import argparse
from typing import Any

from cildrive.cli.common import (
    add_config_options,
    add_ray_option,
    flag_overrides,
    non_negative_int,
    out_path,
    print_config,
)
from cildrive.core.errors import CildriveError
from cildrive.core.io import dumps_json

EVAL_DRIVERS = ("expert",)  # by name; the learned policy comes with --checkpoint
START_MODES = ("listed", "anywhere")  # cildrive.sim.config.StartMode (not imported: --help)


def add_start_options(q: argparse.ArgumentParser) -> None:
    """``--starts`` and ``--min-intersections``, for evaluate and collect (sim.start_mode and
    sim.min_route_intersections)."""
    q.add_argument("--starts", choices=START_MODES, default=None,
                   help="where runs start: the scene's listed start poses (the default) or "
                        "anywhere on its roads, clear of obstacles and intersection zones")
    q.add_argument("--min-intersections", type=non_negative_int, default=None, metavar="N",
                   help="routes go on until they have passed N intersection zones (0, the "
                        "default: no minimum)")


def _sim_overrides(args: argparse.Namespace) -> dict[str, Any]:
    from cildrive.sim.config import StartMode

    return {key: value for key, value in (
        ("route_length_m", args.route_length),
        ("start_lateral_noise_m", getattr(args, "start_lateral_noise", None)),
        ("start_yaw_noise_rad", getattr(args, "start_yaw_noise", None)),
        ("start_mode", StartMode(args.starts) if args.starts is not None else None),
        ("min_route_intersections", args.min_intersections)) if value is not None}


def _runtime_config(args: argparse.Namespace) -> Any:
    """The policy's RuntimeConfig from the options (None: the defaults)."""
    if args.filter_cutoff_hz is None and args.speed_source is None:
        return None
    from cildrive.policy.runtime import RuntimeConfig

    values: dict[str, Any] = {}
    if args.filter_cutoff_hz is not None:
        values["filter_cutoff_hz"] = args.filter_cutoff_hz
    if args.speed_source is not None:
        values["speed_source"] = args.speed_source
    return RuntimeConfig(**values)


def _check_driver_choice(args: argparse.Namespace) -> None:
    if args.driver is not None and args.checkpoint is not None:
        raise CildriveError(f"{args.command}: --driver and --checkpoint exclude each other "
                            f"(a checkpoint is driven by the learned policy)")
    if args.checkpoint is None and args.decode is not None:
        raise CildriveError(f"{args.command}: --decode applies to a learned policy "
                            f"(--checkpoint)")
    for flag, value in (("--filter-cutoff-hz", args.filter_cutoff_hz),
                        ("--speed-source", args.speed_source)):
        if args.checkpoint is None and value is not None:
            raise CildriveError(f"{args.command}: {flag} applies to a learned policy "
                                f"(--checkpoint)")


def _evaluation_config(args: argparse.Namespace) -> Any:
    """The EvaluationConfig of ``--config``, ``--set`` and the flags (which win)."""
    from cildrive.rollout.settings import EvaluationConfig, load_settings

    flags = flag_overrides([
        ("runs", args.runs), ("seed", args.seed), ("batch_size", args.batch_size),
        ("render", args.render), ("sim.route_length_m", args.route_length),
        ("sim.start_lateral_noise_m", args.start_lateral_noise),
        ("sim.start_yaw_noise_rad", args.start_yaw_noise),
        ("sim.start_mode", args.starts), ("sim.min_route_intersections", args.min_intersections),
        ("runtime.filter_cutoff_hz", args.filter_cutoff_hz),
        ("runtime.speed_source", args.speed_source)])
    return load_settings(EvaluationConfig, args.config, [*args.overrides, *flags])


def cmd_evaluate(args: argparse.Namespace) -> int:
    from cildrive.pipelines.evaluate import evaluate
    from cildrive.rollout.evaluate import format_summary

    _check_driver_choice(args)
    cfg = _evaluation_config(args)
    if args.print_config:
        print_config(cfg)
        return 0
    if args.out is None:
        raise CildriveError("evaluate: --out DIR is required")
    report, path = evaluate(args.scene, driver=args.driver, checkpoint=args.checkpoint,
                            runtime_config=cfg.runtime, device=args.device,
                            decode=args.decode, runs=cfg.runs, seed=cfg.seed, out_dir=args.out,
                            batch_size=cfg.batch_size, render=cfg.render, force=args.force,
                            sim_config=cfg.sim, purpose_config=cfg.purpose,
                            expert_config=cfg.expert, progress=not args.no_progress,
                            strict=args.strict, ray=args.ray)
    files = [path.parent / report["files"][k] for k in ("markdown", "figure")]
    if args.json:
        skip = ("per_run", "config", "scene_definition")
        print(dumps_json({**{k: v for k, v in report.items() if k not in skip},
                          "report": str(path), "written": [str(f) for f in files]},
                         indent=None))
    else:
        print(format_summary(report))
        for f in (path, *files):
            print(f"wrote {f}")
    return 0


def cmd_drive(args: argparse.Namespace) -> int:
    from cildrive.pipelines.drive import drive

    _check_driver_choice(args)
    out = out_path(args.output, args.force)
    summary = drive(args.scene, out, driver=args.driver, checkpoint=args.checkpoint,
                    runtime_config=_runtime_config(args), device=args.device,
                    decode=args.decode, seed=args.seed,
                    run=args.run, sim_overrides=_sim_overrides(args), scale=args.scale)
    print(f"wrote {out} ({summary['frames']} frames; {summary['description']})")
    return 0


def _driver_options(q: argparse.ArgumentParser) -> None:
    """Who drives, where, and the learned policy's runtime: shared by evaluate and drive."""
    q.add_argument("--checkpoint", default=None, metavar="C",
                   help="drive the learned policy of this checkpoint")
    q.add_argument("--driver", choices=EVAL_DRIVERS, default=None,
                   help="drive a built-in driver instead (default without --checkpoint: "
                        "expert)")
    q.add_argument("--scene", required=True, help="built-in name or scene YAML path")
    q.add_argument("--filter-cutoff-hz", type=float, default=None, metavar="HZ",
                   help="the policy's steering low-pass cut-off (default 4; 0: no filter)")
    q.add_argument("--speed-source", choices=("auto", "rule", "learned"), default=None,
                   help="the policy's target speed: its own prediction where the checkpoint "
                        "has a target-speed head (auto, the default; learned: require "
                        "one) or the paper's steering rule (rule)")
    q.add_argument("--decode", choices=("argmax", "expectation"), default=None,
                   help="how steering classes become an angle (default: the checkpoint's)")
    q.add_argument("--device", default="cpu", help="where the policy runs (cpu, cuda, ...)")
    q.add_argument("--route-length", type=float, default=None, metavar="M",
                   help="route length [m] (default 150)")


def add_commands(sub: Any) -> None:
    """Add ``evaluate`` and ``drive`` to the subcommands ``sub``."""
    q = sub.add_parser("evaluate", help="closed-loop runs of a driver; writes DIR/report.json, "
                       "report.md and a trajectory figure")
    _driver_options(q)
    q.add_argument("--runs", type=int, default=None, help="seeded episodes (default 100)")
    q.add_argument("--seed", type=non_negative_int, default=None,
                   help="root seed of all runs (default 1000000, the first of the "
                        "evaluation seeds; collection seeds lie below it)")
    q.add_argument("--out", default=None, metavar="DIR",
                   help="folder for the report files (required)")
    q.add_argument("--batch-size", type=int, default=None,
                   help="vehicles driven together (default 16)")
    q.add_argument("--render", action=argparse.BooleanOptionalAction, default=None,
                   help="render the camera (default: only for drivers that look at it, "
                        "so not for the expert)")
    q.add_argument("--start-lateral-noise", type=float, default=None, metavar="M",
                   help="std of the start's sideways offset [m] (default 0.3)")
    q.add_argument("--start-yaw-noise", type=float, default=None, metavar="RAD",
                   help="std of the start's heading offset [rad] (default 0.05)")
    add_start_options(q)
    q.add_argument("--force", action="store_true", help="overwrite an existing report")
    q.add_argument("--strict", action="store_true",
                   help="refuse (exit 2, nothing driven) if a run would repeat an episode the "
                        "checkpoint was trained on, or its training data is unknown")
    q.add_argument("--json", action="store_true", help="print the metrics as one JSON object")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_ray_option(q)
    add_config_options(q, "evaluation (sim, expert, purpose, runtime, runs, seed)")
    q.set_defaults(func=cmd_evaluate)

    q = sub.add_parser("drive", help="record one run as .mp4 or .gif: camera, map inset, "
                       "purpose and steering")
    _driver_options(q)
    q.add_argument("-o", "--output", required=True, help="the .mp4 or .gif to write")
    q.add_argument("--seed", type=non_negative_int, default=1_000_000,
                   help="root seed, as for evaluate (the same default, the first evaluation "
                        "seed): run R here is run R there")
    q.add_argument("--run", type=int, default=0, help="which run of that seed (from 0)")
    q.add_argument("--scale", type=int, default=2, help="camera image magnification")
    add_start_options(q)
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.set_defaults(func=cmd_drive)
