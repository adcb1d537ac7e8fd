"""Drawing on frames: the purpose colours, the steering gauge, labelled frames, montages.

:func:`labelled_frame` puts a camera image above a caption band (text, the purpose's
colour, the steering gauge, a red border on a crash); the episode videos
(:mod:`cildrive.viz.episode_video`), the driving recorder and :func:`save_montage` (the
grid of ``cildrive data inspect --montage``) all draw with these helpers.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from cildrive.core.io import atomic_path
from cildrive.data.format import STEER_NORM_WHEEL_DEG
from cildrive.data.reader import Dataset

PURPOSE_COLOURS = {  # RGB, one per purpose name
    "follow": (90, 170, 255),
    "straight": (255, 255, 255),
    "left": (255, 200, 40),
    "right": (255, 90, 200),
}


def load_font(size: int) -> Any:
    """Pillow's default font at ``size`` px (its fixed bitmap font before Pillow 10.1)."""
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def steering_bar(draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], label_norm: float,
                 applied_norm: float | None = None) -> None:
    """A horizontal gauge: full left lock at the left end; label white, applied orange."""
    x0, y0, x1, y1 = box
    draw.rectangle(box, fill=(40, 40, 40), outline=(120, 120, 120))
    mid = (x0 + x1) / 2
    draw.line([(mid, y0), (mid, y1)], fill=(120, 120, 120))

    def at(v: float) -> float:  # positive steering is to the left
        return mid - float(np.clip(v, -1, 1)) * (x1 - x0) / 2

    if applied_norm is not None:
        xa = at(applied_norm)
        draw.rectangle([xa - 1, y0, xa + 1, y1], fill=(255, 140, 0))
    xl = at(label_norm)
    draw.rectangle([min(mid, xl), y0 + 2, max(mid, xl), y1 - 2], fill=(230, 230, 230))


def labelled_frame(image: np.ndarray, lines: Sequence[str], *, purpose: str,
                   label_norm: float, applied_norm: float | None = None,
                   crashed: bool = False, scale: int = 1) -> np.ndarray:
    """The image (scaled) above a caption band with text, purpose colour and gauge."""
    h, w = image.shape[:2]
    img = Image.fromarray(image)
    if scale != 1:
        img = img.resize((w * scale, h * scale), Image.Resampling.NEAREST)
    size = max(10, 5 * scale + 5)
    band = (len(lines) * (size + 2)) + size + 8
    canvas = Image.new("RGB", (img.width, img.height + band), (15, 15, 15))
    canvas.paste(img, (0, 0))
    draw = ImageDraw.Draw(canvas)
    colour = PURPOSE_COLOURS.get(purpose, (200, 200, 200))
    draw.rectangle([0, img.height, 5, canvas.height], fill=colour)
    font = load_font(size)
    y = img.height + 3
    for text in lines:
        draw.text((9, y), text, fill=(235, 235, 235), font=font)
        y += size + 2
    steering_bar(draw, (9, y + 1, img.width - 4, y + size), label_norm, applied_norm)
    if crashed:
        draw.rectangle([0, 0, img.width - 1, img.height - 1], outline=(255, 0, 0),
                       width=max(2, scale * 2))
        draw.text((6, 4), "CRASH", fill=(255, 40, 40), font=font)
    return np.asarray(canvas)


def save_montage(dataset: Dataset | str | os.PathLike[str], out: str | os.PathLike[str], *,
                 frames: int = 16, columns: int = 4, seed: int = 0) -> Path:
    """A PNG grid of frames drawn at random (seeded), each with its purpose and steering.

    ``dataset`` is an open :class:`~cildrive.data.reader.Dataset` or a path to one; it
    must hold at least one frame. The file is written atomically.
    """
    if not isinstance(dataset, Dataset):
        with Dataset(dataset) as ds:
            return save_montage(ds, out, frames=frames, columns=columns, seed=seed)
    ds = dataset
    n = min(frames, ds.num_frames)
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(ds.num_frames, size=n, replace=False))
    tiles = []
    for i in idx:
        fr = ds.frame(int(i))
        purpose = ds.purpose_order[int(fr["purpose"])]
        text = [f"ep {fr['episode_index']} #{fr['frame_index']}  {purpose.upper()}",
                f"steer {fr['steer_label_wheel_deg']:+.0f} deg ({fr['steer_label_norm']:+.2f})"
                f"  {fr['speed_mps']:.1f} m/s"]
        tiles.append(labelled_frame(fr["image"], text, purpose=purpose,
                                    label_norm=float(fr["steer_label_norm"]),
                                    applied_norm=float(fr["applied_steer_wheel_deg"])
                                    / STEER_NORM_WHEEL_DEG, crashed=bool(fr["crashed"])))
    columns = max(1, min(columns, n))
    rows = -(-n // columns)
    th, tw = tiles[0].shape[:2]
    grid = np.full((rows * (th + 2), columns * (tw + 2), 3), 255, np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        grid[r * (th + 2):r * (th + 2) + th, c * (tw + 2):c * (tw + 2) + tw] = tile
    out = Path(out)
    with atomic_path(out) as tmp:
        Image.fromarray(grid).save(tmp, format="PNG")  # PNG whatever the name's suffix
    return out
