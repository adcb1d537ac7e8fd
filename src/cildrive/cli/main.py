"""The ``cildrive`` command line: ``cildrive <noun|verb> ...``, ``--help`` on every level.

Heavy modules are imported inside the commands, so that ``cildrive --help`` is quick.
Errors in user input (:class:`cildrive.core.errors.CildriveError`), usage errors and
operating-system errors (a full disk, a read-only folder) print one line on stderr and exit
with status 2; nothing is left half-written. A closed stdout (``cildrive ... | head``) ends
the command quietly with status 141, as a shell tool killed by SIGPIPE would.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from cildrive.cli.benchmark import add_commands as add_benchmark_commands
from cildrive.cli.common import (
    EXIT_USAGE,
    add_config_options,
    add_ray_option,
    flag_overrides,
    non_negative_int,
    os_error_line,
    out_path,
    print_config,
    save_png,
)
from cildrive.cli.driving import add_commands as add_eval_commands
from cildrive.cli.driving import add_start_options
from cildrive.cli.training import add_commands as add_train_commands
from cildrive.core.errors import CildriveError
from cildrive.core.io import dumps_json
from cildrive.core.provenance import VERSION as __version__


# ------------------------------------------------------------------------------ scene
def cmd_scene_list(args: argparse.Namespace) -> int:
    from cildrive.sim.builtin import BUILTIN_SCENES

    for name in sorted(BUILTIN_SCENES):
        print(name)
    return 0


def cmd_scene_validate(args: argparse.Namespace) -> int:
    from cildrive.sim.scene_io import load_scene

    for src in args.scenes:
        s = load_scene(src)
        widths = [r.width_m for r in s.roads]
        summary = {
            "scene": s.name, "source": src, "nodes": len(s.nodes), "roads": len(s.roads),
            "intersections": len(s.intersections), "obstacles": len(s.obstacles),
            "starts": len(s.starts), "markings": len(s.markings),
            "road_width_m": [min(widths), max(widths)],
            "drivable_area_m2": round(float(s.drivable.area), 1),
        }
        print(dumps_json(summary, indent=None) if args.json else
              f"{src}: ok ({summary['roads']} roads, {summary['intersections']} intersections, "
              f"{summary['obstacles']} obstacles, {summary['starts']} starts)")
    return 0


def cmd_scene_generate(args: argparse.Namespace) -> int:
    from cildrive.sim.generator import generate_scene
    from cildrive.sim.scene_io import dump_scene

    out = out_path(args.output, args.force)
    scene = generate_scene(args.kind, args.seed)
    dump_scene(scene, out, force=True)
    print(f"wrote {out} ({scene.name}: {len(scene.roads)} roads, "
          f"{len(scene.intersections)} intersections, {len(scene.obstacles)} obstacles)")
    return 0


def cmd_scene_export(args: argparse.Namespace) -> int:
    from cildrive.sim.scene_io import dump_scene, load_scene

    out = out_path(args.output, args.force)
    dump_scene(load_scene(args.scene), out, force=True)
    print(f"wrote {out}")
    return 0


def cmd_scene_schema(args: argparse.Namespace) -> int:
    from cildrive.sim.scene_io import scene_schema

    print(dumps_json(scene_schema()).rstrip())
    return 0


MAX_MAP_DPI = 600  # scene show: a 10 x 20 inch map at most 6000 x 12000 px


def cmd_scene_show(args: argparse.Namespace) -> int:
    from cildrive.sim.scene_io import load_scene
    from cildrive.viz.mapplot import save_map

    if args.dpi > MAX_MAP_DPI:
        raise CildriveError(f"--dpi: at most {MAX_MAP_DPI}, got {args.dpi}")
    out = out_path(args.output, args.force)  # the whole request is checked before writing
    scene = load_scene(args.scene)
    save_map(scene, out, dpi=args.dpi)
    print(f"wrote {out}")
    return 0


def cmd_scene_camera(args: argparse.Namespace) -> int:
    import numpy as np

    from cildrive.core.errors import SceneError
    from cildrive.sim.camera import Appearance, CameraConfig, Renderer
    from cildrive.sim.scene_io import load_scene

    if args.random_appearance is not None and args.random_appearance < 0:
        raise CildriveError(f"--random-appearance: a seed is a non-negative integer, got "
                            f"{args.random_appearance}")
    out = out_path(args.output, args.force)  # the whole request is checked before writing
    camera = CameraConfig(width=args.width, height=args.height, hfov_deg=args.hfov)
    scene = load_scene(args.scene, need_starts=True)
    try:
        start = scene.start(args.start)
    except SceneError as exc:
        raise SceneError(exc.reason, file=args.scene) from None
    with Renderer(scene, camera, max_batch=1) as renderer:
        if args.random_appearance is not None:
            rng = np.random.default_rng(args.random_appearance)
            renderer.set_appearance(0, Appearance.random(rng))
        image = renderer.render(start.pose.as_array()[None])[0]
    save_png(image, out)
    print(f"wrote {out} ({args.width}x{args.height}, start {start.id!r})")
    return 0


# ------------------------------------------------------------------------------ data
def cmd_data_inspect(args: argparse.Namespace) -> int:
    from cildrive.data.inspect import format_summary, inspect_dataset
    from cildrive.viz.draw import save_montage

    montage = out_path(args.montage, args.force) if args.montage else None
    summary = inspect_dataset(args.dataset)
    if montage is not None and summary["frames"]:
        summary["montage"] = str(save_montage(args.dataset, montage, frames=args.frames,
                                              seed=args.seed))
    print(dumps_json(summary, indent=None) if args.json else format_summary(summary))
    return 0


def cmd_data_video(args: argparse.Namespace) -> int:
    from cildrive.viz.episode_video import make_video

    out = out_path(args.output, args.force)
    make_video(args.dataset, args.episode, out, scale=args.scale)
    print(f"wrote {out}")
    return 0


# ------------------------------------------------------------------------------ bench
def cmd_bench_sim(args: argparse.Namespace) -> int:
    from cildrive.pipelines.bench import bench_sim

    result = bench_sim(scene=args.scene, envs=args.envs, steps=args.steps,
                       repeats=args.repeats, width=args.width, height=args.height)
    if args.json:
        print(dumps_json(result, indent=None))
    else:
        print(f"{result['fps']:.0f} frames/s  ({args.envs} envs, {args.width}x{args.height}, "
              f"median of {args.repeats} runs of {args.steps} steps; "
              f"render {result['render_ms_per_step']:.2f} ms/step, "
              f"physics+collisions {result['physics_ms_per_step']:.2f} ms/step)")
    return 0


def _memory_line(memory: dict[str, Any] | None) -> str:
    """The memory part of a bench's one-line summary ("" without one)."""
    if not memory or not memory.get("samples"):
        return ""
    return (f"; RSS {memory['start_rss_mib']:.0f} -> peak {memory['peak_rss_mib']:.0f} MiB "
            f"({memory['processes']} processes), growth "
            f"{memory['growth_mib_per_1000_frames']:+.3f} MiB per 1000 frames over "
            f"{memory['frames']:.0f} frames"
            + (" (under 20000 frames: not conclusive)" if memory["frames"] < 20_000 else ""))


def cmd_bench_collect(args: argparse.Namespace) -> int:
    from cildrive.pipelines.bench import bench_collect

    result = bench_collect(scene=args.scene, episodes=args.episodes, repeats=args.repeats,
                           workers=args.workers, batch_size=args.batch_size,
                           route_length_m=args.route_length, frames=args.frames,
                           memory=True if args.memory else None)
    if args.json:
        print(dumps_json(result, indent=None))
    else:
        print(f"{result['frames_per_s']:.0f} frames/s recorded, "
              f"{result['bytes_per_frame']:.0f} bytes/frame "
              f"(median of {args.repeats} runs of {result['frames']} frames)"
              + _memory_line(result["memory"]))
    return 0


def cmd_bench_eval(args: argparse.Namespace) -> int:
    from cildrive.pipelines.bench_eval import bench_eval

    result = bench_eval(args.checkpoint, scene=args.scene, envs=args.envs, frames=args.frames,
                        repeats=args.repeats, warmup=args.warmup, seed=args.seed,
                        dagger=args.dagger, memory=True if args.memory else None,
                        device=args.device, threads=args.threads)
    if args.json:
        print(dumps_json(result, indent=None))
    else:
        extra = (f", expert {result['expert_ms_per_step']:.2f}, recording "
                 f"{result['record_ms_per_step']:.2f}" if args.dagger else "")
        what = "frames/s recorded (DAgger)" if args.dagger else "frames/s"
        h, w = result["camera_hw"]
        print(f"{result['fps']:.0f} {what} ({args.envs} cars, {w}x{h}, median "
              f"of {args.repeats} runs of {result['steps']} steps; ms/step: render "
              f"{result['render_ms_per_step']:.2f}, inference "
              f"{result['inference_ms_per_step']:.2f}, physics+collisions "
              f"{result['physics_ms_per_step']:.2f}{extra}, other "
              f"{result['other_ms_per_step']:.2f})" + _memory_line(result["memory"]))
    return 0


# ---------------------------------------------------------------------------- collect
def _collection_config(args: argparse.Namespace) -> Any:
    """The CollectionConfig of ``--config``, ``--set`` and the flags (which win)."""
    from cildrive.rollout.settings import CollectionConfig, load_settings

    noise = None
    if args.noise or args.noise_probability is not None:
        noise = {} if args.noise_probability is None else {
            "episode_probability": args.noise_probability}
    flags = flag_overrides([
        ("workers", args.workers), ("batch_size", args.batch_size),
        ("expert_share", args.expert_share), ("sim.route_length_m", args.route_length),
        ("sim.camera.width", args.width), ("sim.camera.height", args.height),
        ("sim.start_mode", args.starts), ("sim.min_route_intersections", args.min_intersections),
        ("noise", noise)])
    return load_settings(CollectionConfig, args.config, [*args.overrides, *flags])


def _generated_specs(ranges: list[str] | None, any_materials: bool) -> tuple[str, ...]:
    from cildrive.sim.generator import expand_range

    specs = [spec.text for r in ranges or () for spec in expand_range(r,
                                                                      any_materials=any_materials)]
    if len(set(specs)) != len(specs):
        raise CildriveError("collect: the --generated ranges overlap")
    return tuple(specs)


def cmd_collect(args: argparse.Namespace) -> int:
    from cildrive.rollout.collect import CollectRequest, collect

    if args.resume and args.force:
        raise CildriveError("collect: --resume and --force exclude each other")
    cfg = _collection_config(args)
    if args.print_config:
        print_config(cfg)
        return 0
    missing = [f"--{k}" for k in ("episodes", "seed", "out") if getattr(args, k) is None]
    if args.scene is None and args.generated is None:
        missing.insert(0, "--scene or --generated")
    if missing:
        raise CildriveError(f"collect: {', '.join(missing)} required")
    if args.any_materials and args.generated is None:
        raise CildriveError("collect: --any-materials applies to --generated scenes; give "
                            "--generated KIND:A-B")
    req = CollectRequest(
        scenes=tuple(args.scene or ()) + _generated_specs(args.generated, args.any_materials),
        episodes=args.episodes, seed=args.seed, out=args.out,
        workers=cfg.workers, batch_size=cfg.batch_size,
        mode="resume" if args.resume else ("force" if args.force else "create"),
        checkpoint=args.checkpoint, expert_share=cfg.expert_share,
        progress=not args.no_progress, settings=cfg, ray=args.ray,
    )
    summary = collect(req)
    print(f"wrote {summary['path']} ({summary['episodes']} episodes, {summary['frames']} "
          f"frames; {summary['written_now']} episodes recorded now)")
    return 0


# ------------------------------------------------------------------------------ parser
class _Parser(argparse.ArgumentParser):
    """argparse with a usage error as one line, as every other error (the subcommands'
    parsers are of this class too); the usage itself is one ``--help`` away."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="cildrive",
        description="Conditional imitation learning for driving, with an embedded simulator.",
    )
    p.add_argument("--version", action="version", version=f"cildrive {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    scene = sub.add_parser("scene", help="scene files: list, validate, generate, show, camera")
    ss = scene.add_subparsers(dest="scene_command", metavar="SUBCOMMAND", required=True)
    q = ss.add_parser("list", help="the built-in scenes")
    q.set_defaults(func=cmd_scene_list)
    q = ss.add_parser("validate", help="check scene files and print a summary")
    q.add_argument("scenes", nargs="+", metavar="SCENE", help="built-in name or YAML path")
    q.add_argument("--json", action="store_true", help="one JSON object per scene")
    q.set_defaults(func=cmd_scene_validate)
    q = ss.add_parser("generate", help="a seeded procedural scene, written as YAML")
    q.add_argument("--kind", choices=["parking_lot", "narrow_track"], required=True)
    q.add_argument("--seed", type=non_negative_int, required=True)
    q.add_argument("-o", "--output", required=True, help="the YAML file to write")
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.set_defaults(func=cmd_scene_generate)
    q = ss.add_parser("export", help="write a scene (e.g. a built-in one) as YAML")
    q.add_argument("scene", help="built-in name or YAML path")
    q.add_argument("-o", "--output", required=True)
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.set_defaults(func=cmd_scene_export)
    q = ss.add_parser("schema", help="print the JSON Schema of scene files")
    q.set_defaults(func=cmd_scene_schema)
    q = ss.add_parser("show", help="draw the top-down map of a scene as PNG")
    q.add_argument("scene", help="built-in name or YAML path")
    q.add_argument("-o", "--output", required=True, help="the PNG to write")
    q.add_argument("--dpi", type=int, default=150, help=f"at most {MAX_MAP_DPI}")
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.set_defaults(func=cmd_scene_show)
    q = ss.add_parser("camera", help="save a front-camera frame from a start pose as PNG")
    q.add_argument("scene", help="built-in name or YAML path")
    q.add_argument("-o", "--output", required=True, help="the PNG to write")
    q.add_argument("--start", default=None, help="start pose id (default: the first)")
    q.add_argument("--width", type=int, default=360)
    q.add_argument("--height", type=int, default=120)
    q.add_argument("--hfov", type=float, default=90.0, help="horizontal field of view [deg]")
    q.add_argument("--random-appearance", type=int, default=None, metavar="SEED",
                   help="randomise lighting, colours and textures with this seed")
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.set_defaults(func=cmd_scene_camera)

    data = sub.add_parser("data", help="recorded datasets: inspect, video")
    ds = data.add_subparsers(dest="data_command", metavar="SUBCOMMAND", required=True)
    q = ds.add_parser("inspect", help="episodes, frames, purposes, steering histogram")
    q.add_argument("dataset", help="an HDF5 dataset written by cildrive collect")
    q.add_argument("--montage", default=None, metavar="PNG",
                   help="also write a montage of frames with their labels")
    q.add_argument("--frames", type=int, default=16, help="frames in the montage")
    q.add_argument("--seed", type=non_negative_int, default=0,
                   help="which frames the montage draws")
    q.add_argument("--force", action="store_true", help="overwrite an existing montage")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=cmd_data_inspect)
    q = ds.add_parser("video", help="an episode as .mp4 or .gif with its labels drawn on")
    q.add_argument("dataset", help="an HDF5 dataset written by cildrive collect")
    q.add_argument("--episode", type=int, required=True, help="episode index (from 0)")
    q.add_argument("-o", "--output", required=True, help="the .mp4 or .gif to write")
    q.add_argument("--scale", type=int, default=2, help="image magnification")
    q.add_argument("--force", action="store_true", help="overwrite an existing file")
    q.set_defaults(func=cmd_data_video)

    bench = sub.add_parser("bench", help="benchmarks")
    bs = bench.add_subparsers(dest="bench_command", metavar="SUBCOMMAND", required=True)
    q = bs.add_parser("sim", help="simulated and rendered camera frames per second")
    q.add_argument("--scene", default="parking_lot")
    q.add_argument("--envs", type=int, default=1, help="vehicles stepped together")
    q.add_argument("--steps", type=int, default=200, help="steps per timed run")
    q.add_argument("--repeats", type=int, default=5, help="timed runs; the median is reported")
    q.add_argument("--width", type=int, default=360)
    q.add_argument("--height", type=int, default=120)
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=cmd_bench_sim)
    q = bs.add_parser("collect", help="expert frames recorded to disk per second")
    q.add_argument("--scene", default="parking_lot")
    q.add_argument("--episodes", type=int, default=8, help="episodes per timed run")
    q.add_argument("--route-length", type=float, default=60.0, metavar="M")
    q.add_argument("--workers", type=int, default=1)
    q.add_argument("--batch-size", type=int, default=8)
    q.add_argument("--frames", type=int, default=None, metavar="N",
                   help="instead of --episodes: episodes enough for at least N frames")
    q.add_argument("--repeats", type=int, default=3, help="timed runs; the median is reported")
    q.add_argument("--memory", action="store_true",
                   help="sample RSS (with the workers'); on by itself from --frames 20000")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=cmd_bench_collect)
    q = bs.add_parser("eval", help="frames per second while a policy drives (batched)")
    q.add_argument("--checkpoint", required=True, help="the policy that drives (.pt)")
    q.add_argument("--scene", default="narrow_track")
    q.add_argument("--envs", type=int, default=16, help="cars driven together")
    q.add_argument("--frames", type=int, default=1600,
                   help="frames per timed run (rounded up to a multiple of --envs)")
    q.add_argument("--repeats", type=int, default=3, help="timed runs; the median is reported")
    q.add_argument("--warmup", type=non_negative_int, default=10, help="untimed steps first")
    q.add_argument("--seed", type=non_negative_int, default=0)
    q.add_argument("--device", default="cpu", help="where the policy runs")
    q.add_argument("--threads", type=int, default=None,
                   help="torch threads (default: torch's own choice)")
    q.add_argument("--dagger", action="store_true",
                   help="record to HDF5 as collect --checkpoint: the expert labels")
    q.add_argument("--memory", action="store_true",
                   help="sample RSS every step; on by itself from 20000 timed frames")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=cmd_bench_eval)

    q = sub.add_parser("collect", help="record expert demonstrations to an HDF5 dataset")
    q.add_argument("--scene", action="append", default=None,
                   help="built-in name, scene YAML path or generated:KIND:SEED; repeat for "
                        "several scenes (this or --generated is required)")
    q.add_argument("--generated", action="append", default=None, metavar="KIND:A-B",
                   help="generated scenes of seeds A to B, e.g. parking_lot:0-199; repeat "
                        "for several ranges (the benchmark's seeds 1000000-1000999 are "
                        "refused)")
    q.add_argument("--any-materials", action="store_true",
                   help="redress each --generated scene in a pair of road and ground "
                        "materials drawn from its seed (all five materials)")
    q.add_argument("--episodes", type=int, default=None, help="episodes per scene (required)")
    q.add_argument("--seed", type=non_negative_int, default=None,
                   help="root seed of all episodes (required)")
    q.add_argument("--out", default=None, help="the .h5 file to write (required)")
    q.add_argument("--workers", type=int, default=None,
                   help="parallel driving processes (default 1)")
    q.add_argument("--batch-size", type=int, default=None,
                   help="vehicles driven together (default 8)")
    q.add_argument("--noise", action="store_true",
                   help="inject steering noise (labels stay the expert's clean steering)")
    q.add_argument("--noise-probability", type=float, default=None, metavar="P",
                   help="share of episodes with noise (implies --noise; default 0.2)")
    q.add_argument("--checkpoint", default=None,
                   help="DAgger: this trained policy drives while the expert labels")
    q.add_argument("--expert-share", type=float, default=None, metavar="P",
                   help="with --checkpoint: share of episodes the expert drives instead")
    q.add_argument("--route-length", type=float, default=None, metavar="M",
                   help="route length [m] (default 150)")
    q.add_argument("--width", type=int, default=None, help="camera width [px] (default 360)")
    q.add_argument("--height", type=int, default=None,
                   help="camera height [px] (default 120)")
    add_start_options(q)
    q.add_argument("--resume", action="store_true", help="continue a partial file")
    q.add_argument("--force", action="store_true", help="replace an existing file")
    q.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_ray_option(q)
    add_config_options(q, "collection (sim, expert, purpose, noise, workers)")
    q.set_defaults(func=cmd_collect)

    add_eval_commands(sub)
    add_benchmark_commands(sub)


    add_train_commands(sub, bs)
    return p


def _count_problem(args: argparse.Namespace) -> str | None:
    for name in ("envs", "steps", "repeats", "width", "height", "dpi", "frames", "scale",
                 "episodes", "workers", "batch_size", "runs", "epochs"):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            return f"--{name.replace('_', '-')} must be at least 1, got {value}"
    return None


def _output_of(args: argparse.Namespace | None) -> str | None:
    """The file or folder the command writes, to name where an error has no file name
    (HDF5 reports a full disk without one)."""
    for name in ("out", "output", "onnx", "montage"):
        value = getattr(args, name, None)
        if isinstance(value, str | os.PathLike):
            return os.fspath(value)
    return None


def _stdout_closed() -> bool:
    """Whether stdout is a pipe whose reader has gone (poll reports POLLERR on it), rather
    than some other pipe (a worker's, ffmpeg's) having broken."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):
        return False
    if not hasattr(select, "poll"):
        return True
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    return any(events & select.POLLERR for _, events in poller.poll(0))


def _quiet_exit() -> int:
    """For a closed stdout: no message, and what is left in stdout's buffer goes to
    /dev/null, so that Python's exit does not print "Exception ignored" (see the note on
    SIGPIPE in the docs of the signal module)."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)
    return 128 + signal.SIGPIPE


def main(argv: Sequence[str] | None = None) -> int:
    args: argparse.Namespace | None = None
    try:
        try:
            args = build_parser().parse_args(argv)  # a type may raise ConfigError
        except SystemExit as done:  # --help, --version or a usage error (already printed)
            return done.code if isinstance(done.code, int) else EXIT_USAGE
        problem = _count_problem(args)
        if problem is not None:
            raise CildriveError(problem)
        code = int(args.func(args))
        sys.stdout.flush()  # a closed stdout shows here, not in Python's exit
        return code
    except CildriveError as exc:
        print(f"cildrive: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("cildrive: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        if isinstance(exc, BrokenPipeError) and _stdout_closed():
            return _quiet_exit()
        line = os_error_line(exc, _output_of(args), resumable=hasattr(args, "resume"))
        print(f"cildrive: error: {line}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
