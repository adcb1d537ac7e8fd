"""An episode as a video with its labels drawn on: ``.mp4`` (H.264) or ``.gif``.

Each frame shows the camera image (scaled up), the driving purpose (named and colour
coded), the steering gauge (the expert's label in white, the applied command in orange),
speed, time and frame number, and a red border on a crash. MP4 goes through the ffmpeg
binary that the ``imageio-ffmpeg`` wheel ships (no network, no system ffmpeg); GIF through
Pillow. The file is written under a temporary name and moved into place when complete.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from cildrive.core.errors import DatasetError
from cildrive.core.io import atomic_path
from cildrive.data.format import FRAME_RATE_HZ, STEER_NORM_WHEEL_DEG
from cildrive.data.reader import Dataset
from cildrive.viz.draw import labelled_frame

VIDEO_SUFFIXES = (".mp4", ".gif")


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
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise DatasetError(f"unknown video type {out.suffix!r}; use one of {VIDEO_SUFFIXES}",
                           file=str(out))
    if scale < 1:
        raise DatasetError(f"scale must be at least 1, got {scale}", file=str(out))
    with Dataset(path) as ds, atomic_path(out) as tmp:
        frames = _labelled(ds, episode, scale)
        if suffix == ".gif":
            _write_gif(frames, tmp, fps)
        else:
            _write_mp4(frames, tmp, fps)
    return out


def _write_gif(frames: Iterator[np.ndarray], out: Path, fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT)
              for f in frames]
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0, optimize=False)


def _write_mp4(frames: Iterator[np.ndarray], out: Path, fps: float) -> None:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise DatasetError("writing .mp4 needs the imageio-ffmpeg package; write a .gif "
                           "instead", file=str(out)) from None
    first = next(frames)
    h, w = first.shape[:2]
    pad_h, pad_w = h % 2, w % 2  # H.264 in yuv420p needs even sizes
    writer = imageio_ffmpeg.write_frames(
        str(out), (w + pad_w, h + pad_h), fps=fps, codec="libx264", pix_fmt_in="rgb24",
        pix_fmt_out="yuv420p", quality=7, macro_block_size=1,
        ffmpeg_log_level="error", output_params=["-movflags", "+faststart"])
    writer.send(None)
    try:
        for f in itertools.chain([first], frames):
            if pad_h or pad_w:
                f = np.pad(f, ((0, pad_h), (0, pad_w), (0, 0)))
            writer.send(np.ascontiguousarray(f))
    finally:
        writer.close()
