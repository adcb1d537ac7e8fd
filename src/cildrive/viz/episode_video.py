"""An episode as a video with its labels drawn on: ``.mp4`` (H.264) or ``.gif``.

Each frame shows the camera image (scaled up), the driving purpose (named and colour
coded), the steering gauge (the expert's label in white, the applied command in orange),
speed, time and frame number, and a red border on a crash. MP4 goes through the ffmpeg
binary that the ``imageio-ffmpeg`` wheel ships (no network, no system ffmpeg); GIF through
Pillow, both through :class:`cildrive.viz.video.VideoWriter`, which writes the file under
a temporary name and moves it into place when complete.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cildrive.core.errors import DatasetError
from cildrive.data.format import FRAME_RATE_HZ, STEER_NORM_WHEEL_DEG
from cildrive.data.reader import Dataset
from cildrive.viz.draw import labelled_frame
from cildrive.viz.video import VideoWriter


def _labelled(ds: Dataset, episode: int, scale: int) -> Iterator[np.ndarray]:
    fr = ds.frames(episode)
    row = ds.episode(episode)
    n = row["length"]
    for t in range(n):
        purpose = ds.purpose_order[int(fr["purpose"][t])]
        lines = [
            f"ep {row['episode']} (run {row['run_id']}, {row['scene']})  frame {t + 1}/{n}  "
            f"t {fr['time_s'][t]:.1f} s  {fr['speed_mps'][t]:.1f} m/s",
            f"{purpose.upper()}  steer label {fr['steer_label_wheel_deg'][t]:+.0f} deg  "
            f"applied {fr['applied_steer_wheel_deg'][t]:+.0f} deg",
        ]
        yield labelled_frame(fr["image"][t], lines, purpose=purpose,
                             label_norm=float(fr["steer_label_norm"][t]),
                             applied_norm=float(fr["applied_steer_wheel_deg"][t])
                             / STEER_NORM_WHEEL_DEG,
                             crashed=bool(fr["crashed"][t]), scale=scale)


def make_video(path: str | os.PathLike[str], episode: int, out: str | os.PathLike[str], *,
               scale: int = 2, fps: float = FRAME_RATE_HZ) -> Path:
    """Write episode ``episode`` of the dataset at ``path`` as ``out`` (.mp4 or .gif)."""
    with VideoWriter(out, fps=fps, error=DatasetError) as video:
        if scale < 1:
            raise DatasetError(f"scale must be at least 1, got {scale}", file=str(out))
        with Dataset(path) as ds:
            for frame in _labelled(ds, episode, scale):
                video.send(frame)
    return video.path
