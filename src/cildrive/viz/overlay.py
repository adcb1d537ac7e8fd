"""The picture of a recorded drive: camera, map inset, purpose and steering, one frame a step.

:class:`OverlayFrames` composes, for each harness step, one video frame:

* on top, the camera image the driver saw (magnified ``scale`` times), with a red border
  and the word CRASH on the step that ended in a crash, a magenta border and OFF ROUTE on
  the step that ended in a route deviation;
* below on the left, a top-down inset of the whole scene (:class:`MapInset`): the planned
  route in cyan, the path driven so far in red, the car as a yellow arrow, and moving
  agents as orange dots where they stand;
* below on the right, the driving purpose (named, in its colour), time and speed (and a
  learned policy's predicted target speed), and the steering: the command the car got
  (white bar) and, for a learned policy, the predictor's raw output before the low-pass
  filter (orange tick), in steering-wheel degrees, full lock at either end. In a scene
  with moving agents two more lines give the gap to the nearest agent and the time to
  collision now, and the run's stops, time standing, least gap and least time to
  collision so far (the evaluation's own definitions,
  :func:`cildrive.rollout.harness.stop_metrics` and
  :func:`~cildrive.rollout.harness.agent_gap_metrics`).

``cildrive drive`` (:mod:`cildrive.pipelines.drive`) feeds it and writes the video.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image, ImageDraw

from cildrive.core.purposes import DrivingPurpose
from cildrive.core.units import FULL_LOCK_WHEEL_DEG
from cildrive.rollout.harness import EpisodeResult, agent_gap_metrics, stop_metrics
from cildrive.sim.scene import Scene
from cildrive.viz.draw import PURPOSE_COLOURS, steering_bar
from cildrive.viz.draw import load_font as font
from cildrive.viz.mapplot import plot_scene

ROUTE_RGB, PATH_RGB, CAR_RGB = (0, 220, 255), (255, 30, 30), (255, 230, 0)
DEVIATION_RGB = (230, 0, 230)  # the frame that ended in a route deviation
AGENT_RGB = (255, 140, 0)  # moving agents on the map inset, as on the trajectory plots


class MapInset:
    """The scene's map rendered once; world [m] to pixel coordinates on it."""

    def __init__(self, scene: Scene, width_px: int, height_px: int):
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


class OverlayFrames:
    """Composes one video frame per harness step and hands it to the writer."""

    def __init__(self, scene: Scene, camera_hw: tuple[int, int], scale: int,
                 watched: Any, policy: Any, sink: Any):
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
        self.speeds: list[float] = []
        self.gaps: list[float] = []
        self.last_time_s: float | None = None

    def _start_trail(self) -> None:
        self.trail = self.inset.image.copy()
        self.trail_draw = ImageDraw.Draw(self.trail)
        if self.watched.route_xy is not None:
            pts = [tuple(p) for p in self.inset.to_px(self.watched.route_xy)]
            self.trail_draw.line(pts, fill=ROUTE_RGB, width=2)

    def __call__(self, run_id: int, step: dict[str, Any]) -> None:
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
        inset_draw = ImageDraw.Draw(inset)
        agents_xy = step.get("agents_xy")
        if agents_xy is not None and len(agents_xy):
            r = max(3.0, 0.8 * self.inset.px_per_m)
            for ax, ay in self.inset.to_px(np.asarray(agents_xy)):
                inset_draw.ellipse([ax - r, ay - r, ax + r, ay + r], fill=AGENT_RGB)
        _car(inset_draw, here, yaw, max(6.0, 4.7 * self.inset.px_per_m))
        frame.paste(inset, (0, self.cam_h))
        draw = ImageDraw.Draw(frame)
        purpose = DrivingPurpose(int(step["purpose"])).name.lower()
        x0, y0, size = self.cam_w // 2 + 10, self.cam_h + 8, max(12, 6 * self.scale)
        draw.text((x0, y0), purpose.upper(), fill=PURPOSE_COLOURS[purpose], font=font(2 * size))
        command = float(step["steer_applied_wheel_deg"])
        lines = [f"run {run_id}  t {step['time_s']:5.1f} s",
                 f"speed {step['speed_mps']:4.1f} m/s  (target {step['target_speed_mps']:.1f})",
                 f"steer command {command:+5.0f} deg"]
        raw = None
        if self.policy is not None and len(self.policy.last_predicted_wheel_deg):
            raw = float(self.policy.last_predicted_wheel_deg[0])
            lines.append(f"predicted     {raw:+5.0f} deg")
            learned = getattr(self.policy, "last_predicted_speed_mps", None)
            if learned is not None and len(learned):
                lines.append(f"predicted speed {float(learned[0]):4.1f} m/s")
        lines += self._agent_lines(step)
        ty = y0 + 2 * size + 10
        for text in lines:
            draw.text((x0, ty), text, fill=(235, 235, 235), font=font(size))
            ty += size + 4
        steering_bar(draw, (x0, ty + 4, self.cam_w - 10, ty + 4 + size),
                     command / FULL_LOCK_WHEEL_DEG,
                     None if raw is None else raw / FULL_LOCK_WHEEL_DEG)
        if step["crashed"]:
            draw.rectangle([0, 0, self.cam_w - 1, self.cam_h - 1], outline=(255, 0, 0),
                           width=max(3, 2 * self.scale))
            draw.text((10, 8), "CRASH", fill=(255, 40, 40), font=font(2 * size))
        elif step.get("route_deviation"):
            draw.rectangle([0, 0, self.cam_w - 1, self.cam_h - 1], outline=DEVIATION_RGB,
                           width=max(3, 2 * self.scale))
            draw.text((10, 8), "OFF ROUTE", fill=DEVIATION_RGB, font=font(2 * size))
        self.last = np.asarray(frame)
        self.sink.send(self.last)
        self.frames += 1


    def _agent_lines(self, step: dict[str, Any]) -> list[str]:
        """The agent metrics so far, as two lines (none in a scene without agents)."""
        t = float(step["time_s"])
        dt = t - self.last_time_s if self.last_time_s is not None and t > self.last_time_s \
            else 0.1
        self.last_time_s = t
        self.speeds.append(float(step["speed_mps"]))
        gap = step.get("agent_gap_m")
        if gap is None:
            return []
        self.gaps.append(float(gap))
        now = "-"
        if len(self.gaps) > 1 and self.gaps[-2] - self.gaps[-1] > 1e-6:
            now = f"{self.gaps[-1] / ((self.gaps[-2] - self.gaps[-1]) / dt):.1f} s"
        stops = stop_metrics(np.array(self.speeds), dt)
        least = agent_gap_metrics(self.gaps, dt, True)
        ttc = least["min_ttc_s"]
        return [f"agent {gap:4.1f} m  TTC {now}",
                f"stops {stops['stops']} ({stops['time_stopped_s']:.1f} s)  least "
                f"{least['min_agent_clearance_m']:.1f} m, TTC "
                f"{'-' if ttc is None else f'{ttc:.1f} s'}"]


def _car(draw: Any, at: np.ndarray, yaw: float, length_px: float) -> None:
    """A triangle pointing along ``yaw`` (y is down in pixels)."""
    c, s = math.cos(yaw), -math.sin(yaw)
    tip = (at[0] + c * length_px, at[1] + s * length_px)
    left = (at[0] - s * length_px * 0.4, at[1] + c * length_px * 0.4)
    right = (at[0] + s * length_px * 0.4, at[1] - c * length_px * 0.4)
    draw.polygon([tip, left, right], fill=CAR_RGB, outline=(0, 0, 0))
