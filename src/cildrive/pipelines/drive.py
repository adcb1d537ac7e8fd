"""Watching one run: a learned policy (or the expert) driving, recorded as .mp4 or .gif.

``cildrive drive --checkpoint C --scene SCENE -o run.mp4 [--seed K] [--run R]`` drives
run ``R`` of seed ``K`` (the same start and route as run ``R`` of ``cildrive evaluate
--seed K`` with the same scene and route length) through the closed-loop harness and
writes one video frame per control step (10 per second, real time):

* on top, the camera image the driver saw (magnified ``scale`` times), with a red border
  and the word CRASH on the step that ended in a crash;
* below on the left, a top-down inset of the whole scene: the planned route in cyan, the
  path driven so far in red, the car as a yellow arrow;
* below on the right, the driving purpose (named, in its colour), time and speed, and
  the steering: the command the car got (white bar) and, for a learned policy, the
  predictor's raw output before the low-pass filter (orange tick), in steering-wheel
  degrees, full lock at either end.

The last frame is held for a second. The route comes from the plan the harness hands
the driver; only this recorder looks at it, never the policy. MP4 goes through the
ffmpeg binary of the ``imageio-ffmpeg`` wheel, GIF through Pillow; the file is written
under a temporary name and moved into place when complete.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.errors import CildriveError
from cildrive.core.purposes import DrivingPurpose
from cildrive.rollout.harness import Driver, EpisodeResult, evaluation_sim_config, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene

VIDEO_SUFFIXES = (".mp4", ".gif")
FPS = 10.0  # one frame per control step: real time
HOLD_S = 1.0  # the last frame stays this long
ROUTE_RGB, PATH_RGB, CAR_RGB = (0, 220, 255), (255, 30, 30), (255, 230, 0)


class _Watched:
    """Forwards to the driver, keeping the plan's route for the inset."""

    def __init__(self, inner: Driver):
        self.inner = inner
        self.route_xy: np.ndarray | None = None

    def reset(self, slot: int, plan: Any, rng: np.random.Generator) -> None:
        self.route_xy = np.asarray(plan.route.points, dtype=np.float64)
        self.inner.reset(slot, plan, rng)

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        return self.inner.act(obs, batch)


class MapInset:
    """The scene's map rendered once; world [m] to pixel coordinates on it."""

    def __init__(self, scene: Scene, width_px: int, height_px: int):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from PIL import Image

        from cildrive.viz.mapplot import plot_scene

        fig = Figure(figsize=(width_px / 100, height_px / 100), dpi=100)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        plot_scene(scene, ax, show_starts=False, margin_m=2.0)
        ax.set_title("")
        ax.set_axis_off()  # which hides the off-road ground too: paint the figure with it
        fig.set_facecolor(ax.get_facecolor())
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        self.image = Image.fromarray(np.ascontiguousarray(rgba[:, :, :3]))
        self._transform = ax.transData
        self.height_px = rgba.shape[0]
        self.px_per_m = float(abs(self.to_px(np.array([[1.0, 0.0]]))[0, 0]
                                  - self.to_px(np.array([[0.0, 0.0]]))[0, 0]))

    def to_px(self, xy: np.ndarray) -> np.ndarray:
        """World points (K, 2) [m] as pixel coordinates (K, 2), y down."""
        p = self._transform.transform(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        return np.column_stack([p[:, 0], self.height_px - p[:, 1]])


class _Frames:
    """Composes one video frame per harness step and hands it to the writer."""

    def __init__(self, scene: Scene, camera_hw: tuple[int, int], scale: int,
                 watched: _Watched, policy: Any, sink: _Sink):
        from PIL import Image, ImageDraw

        h, w = camera_hw
        self.cam_w, self.cam_h = w * scale, h * scale
        self.band_h = max(self.cam_h, 200)
        self.inset = MapInset(scene, self.cam_w // 2, self.band_h)
        self.watched, self.policy, self.sink = watched, policy, sink
        self.scale = scale
        self.trail: Image.Image | None = None
        self.trail_draw: ImageDraw.ImageDraw | None = None
        self.last_xy: np.ndarray | None = None
        self.frames = 0
        self.result: EpisodeResult | None = None
        self.last: np.ndarray | None = None

    def _start_trail(self) -> None:
        from PIL import ImageDraw

        self.trail = self.inset.image.copy()
        self.trail_draw = ImageDraw.Draw(self.trail)
        if self.watched.route_xy is not None:
            pts = [tuple(p) for p in self.inset.to_px(self.watched.route_xy)]
            self.trail_draw.line(pts, fill=ROUTE_RGB, width=2)

    def __call__(self, run_id: int, step: dict[str, Any]) -> None:
        from PIL import Image, ImageDraw

        from cildrive.data.inspect import PURPOSE_COLOURS, steering_bar

        if self.trail is None:
            self._start_trail()
        assert self.trail is not None and self.trail_draw is not None
        x, y, yaw = (float(v) for v in step["pose"])
        here = self.inset.to_px(np.array([[x, y]]))[0]
        if self.last_xy is not None:
            self.trail_draw.line([tuple(self.last_xy), tuple(here)], fill=PATH_RGB, width=2)
        self.last_xy = here
        frame = Image.new("RGB", (self.cam_w, self.cam_h + self.band_h), (15, 15, 15))
        cam = Image.fromarray(step["image"]).resize((self.cam_w, self.cam_h),
                                                    Image.Resampling.BILINEAR)
        frame.paste(cam, (0, 0))
        inset = self.trail.copy()
        _car(ImageDraw.Draw(inset), here, yaw, max(6.0, 4.7 * self.inset.px_per_m))
        frame.paste(inset, (0, self.cam_h))
        draw = ImageDraw.Draw(frame)
        purpose = DrivingPurpose(int(step["purpose"])).name.lower()
        x0, y0, size = self.cam_w // 2 + 10, self.cam_h + 8, max(12, 6 * self.scale)
        draw.text((x0, y0), purpose.upper(), fill=PURPOSE_COLOURS[purpose], font=_font(2 * size))
        command = float(step["steer_applied_wheel_deg"])
        lines = [f"run {run_id}  t {step['time_s']:5.1f} s",
                 f"speed {step['speed_mps']:4.1f} m/s  (target {step['target_speed_mps']:.1f})",
                 f"steer command {command:+5.0f} deg"]
        raw = None
        if self.policy is not None and len(self.policy.last_predicted_wheel_deg):
            raw = float(self.policy.last_predicted_wheel_deg[0])
            lines.append(f"predicted     {raw:+5.0f} deg")
        ty = y0 + 2 * size + 10
        for text in lines:
            draw.text((x0, ty), text, fill=(235, 235, 235), font=_font(size))
            ty += size + 4
        steering_bar(draw, (x0, ty + 4, self.cam_w - 10, ty + 4 + size), command / 540.0,
                     None if raw is None else raw / 540.0)
        if step["crashed"]:
            draw.rectangle([0, 0, self.cam_w - 1, self.cam_h - 1], outline=(255, 0, 0),
                           width=max(3, 2 * self.scale))
            draw.text((10, 8), "CRASH", fill=(255, 40, 40), font=_font(2 * size))
        self.last = np.asarray(frame)
        self.sink.send(self.last)
        self.frames += 1


def _car(draw: Any, at: np.ndarray, yaw: float, length_px: float) -> None:
    """A triangle pointing along ``yaw`` (y is down in pixels)."""
    c, s = math.cos(yaw), -math.sin(yaw)
    tip = (at[0] + c * length_px, at[1] + s * length_px)
    left = (at[0] - s * length_px * 0.4, at[1] + c * length_px * 0.4)
    right = (at[0] + s * length_px * 0.4, at[1] - c * length_px * 0.4)
    draw.polygon([tip, left, right], fill=CAR_RGB, outline=(0, 0, 0))


def _font(size: int) -> Any:
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


class _Sink:
    """Frames to .mp4 (streamed to ffmpeg) or .gif (kept, quantised, until closed)."""

    def __init__(self, path: Path, fps: float):
        self.path, self.fps = path, fps
        self.gif = path.suffix.lower() == ".gif"
        self.images: list[Any] = []
        self.writer: Any = None
        self.pad = (0, 0)

    def send(self, frame: np.ndarray) -> None:
        if self.gif:
            from PIL import Image

            self.images.append(Image.fromarray(frame).quantize(
                colors=128, method=Image.Quantize.MEDIANCUT))
            return
        if self.writer is None:
            self._open(frame.shape[0], frame.shape[1])
        if any(self.pad):
            frame = np.pad(frame, ((0, self.pad[0]), (0, self.pad[1]), (0, 0)))
        self.writer.send(np.ascontiguousarray(frame))

    def _open(self, h: int, w: int) -> None:
        try:
            import imageio_ffmpeg
        except ImportError:
            raise CildriveError(f"{self.path}: writing .mp4 needs the imageio-ffmpeg "
                                f"package; write a .gif instead") from None
        self.pad = (h % 2, w % 2)  # H.264 in yuv420p needs even sizes
        self.writer = imageio_ffmpeg.write_frames(
            str(self.path), (w + self.pad[1], h + self.pad[0]), fps=self.fps, codec="libx264",
            pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=7, macro_block_size=1,
            ffmpeg_log_level="error", output_params=["-movflags", "+faststart"])
        self.writer.send(None)

    def close(self) -> None:
        if self.gif and self.images:
            self.images[0].save(self.path, format="GIF", save_all=True,
                                append_images=self.images[1:], duration=round(1000 / self.fps),
                                loop=0, optimize=False)
        elif self.writer is not None:
            self.writer.close()


def describe(result: EpisodeResult) -> str:
    """One line on how a run went."""
    head = f"run {result.run_id} from {result.start}: {result.outcome}"
    if result.outcome == "crash" and result.crash:
        c = result.crash
        what = (f"into {c['obstacle_id']} ({c['obstacle_kind']})" if c.get("obstacle_id")
                else "off the drivable area")
        return (f"{head} {what} at ({c['x']:.1f}, {c['y']:.1f}) after "
                f"{result.duration_s:.1f} s, {result.distance_m:.1f} m")
    return (f"{head} after {result.duration_s:.1f} s, {result.distance_m:.1f} m, route "
            f"completion {100 * result.route_completion:.0f} %")


def drive(scene: str, out: str | os.PathLike[str], *, driver: str | None = None,
          checkpoint: str | os.PathLike[str] | None = None, predictor: Any = None,
          runtime_config: Any = None, device: str = "cpu", decode: str | None = None,
          seed: int = 0, run: int = 0, sim_overrides: dict[str, Any] | None = None, scale: int = 2,
          fps: float = FPS) -> dict[str, Any]:
    """Record run ``run`` of ``seed`` as the video ``out``; returns a summary.

    Drivers as for :func:`cildrive.rollout.evaluate.evaluate` (the expert by default, or the
    learned policy of ``checkpoint`` or ``predictor`` with ``runtime_config``). The
    summary holds ``path``, ``frames``, ``description`` (one line) and ``run`` (the run's
    :meth:`~cildrive.rollout.harness.EpisodeResult.summary`). An existing ``out`` is replaced.
    """
    from cildrive.rollout.evaluate import DRIVERS, load_policy, policy_camera, resolve_driver
    from cildrive.sim.scene_io import load_scene

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise CildriveError(f"{out}: unknown video type {out.suffix!r}; use one of "
                            f"{VIDEO_SUFFIXES}")
    if run < 0 or scale < 1:
        raise CildriveError(f"drive: need --run >= 0 and --scale >= 1, got {run}, {scale}")
    name = resolve_driver(driver, checkpoint is not None or predictor is not None)
    overrides = dict(sim_overrides or {})
    if name == "policy" and predictor is None:
        predictor = load_policy(checkpoint, device=device,  # type: ignore[arg-type]
                                decode=decode)
    if predictor is not None:
        overrides["camera"] = policy_camera(predictor, overrides.get("camera"))
    scene_obj = load_scene(scene)
    try:
        sim_config = evaluation_sim_config(**{**overrides, "render": True})
    except TypeError as exc:
        raise CildriveError(f"sim: {exc}") from None
    factory, _ = DRIVERS[name]
    options = {"predictor": predictor, "runtime_config": runtime_config} if predictor else {}
    made: dict[str, Any] = {}

    def make(sc: Scene, cfg: SimConfig) -> Driver:
        made["driver"] = factory(sc, cfg, **options)
        made["watched"] = _Watched(made["driver"])
        return made["watched"]

    tmp = out.with_name(f".{out.stem}.{os.getpid()}.tmp{suffix}")
    sink = _Sink(tmp, fps)
    frames: list[_Frames] = []

    def on_step(run_id: int, step: dict[str, Any]) -> None:
        if not frames:
            policy = made["driver"] if name == "policy" else None
            frames.append(_Frames(scene_obj, (sim_config.camera.height, sim_config.camera.width),
                                  scale, made["watched"], policy, sink))
        frames[0](run_id, step)

    try:
        (result,) = run_episodes(scene_obj, make, runs=run + 1, run_ids=[run], seed=seed,
                                 sim_config=sim_config, batch_size=1, on_step=on_step,
                                 progress=False)
        last = frames[0].last if frames else None
        for _ in range(round(HOLD_S * fps) if last is not None else 0):
            sink.send(last)  # type: ignore[arg-type]
        sink.close()
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return {"path": str(out), "frames": frames[0].frames if frames else 0,
            "description": describe(result), "run": result.summary()}
