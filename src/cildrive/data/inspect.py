"""Looking at a dataset: a summary with a steering histogram, and a montage of frames.

``inspect_dataset`` returns plain numbers (what ``cildrive data inspect --json`` prints);
``format_summary`` turns them into the text a person reads. The label drawing here is
shared with :mod:`cildrive.viz.episode_video`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.core.io import atomic_path
from cildrive.data.format import OUTCOME_NAMES, STEER_NORM_WHEEL_DEG
from cildrive.data.reader import Dataset

STEER_BINS = 18  # histogram bins over -full lock .. full lock (60 degrees each)
BAR_WIDTH = 40  # characters of the longest histogram bar
PURPOSE_COLOURS = {  # RGB, one per purpose name
    "follow": (90, 170, 255),
    "straight": (255, 255, 255),
    "left": (255, 200, 40),
    "right": (255, 90, 200),
}


def inspect_dataset(path: str | os.PathLike[str],
                    montage_png: str | os.PathLike[str] | None = None, *,
                    montage_frames: int = 16, seed: int = 0) -> dict[str, Any]:
    """Counts and distributions of a dataset; writes a montage PNG when asked."""
    with Dataset(path) as ds:
        eps = ds.episodes
        purpose = ds.field("purpose") if ds.num_frames else np.zeros(0, np.int8)
        steer = ds.field("steer_label_wheel_deg") if ds.num_frames else np.zeros(0)
        speed = ds.field("speed_mps") if ds.num_frames else np.zeros(0)
        crashed = ds.field("crashed") if ds.num_frames else np.zeros(0, bool)
        edges = np.linspace(-STEER_NORM_WHEEL_DEG, STEER_NORM_WHEEL_DEG, STEER_BINS + 1)
        counts, _ = np.histogram(np.clip(steer, edges[0], edges[-1]), bins=edges)
        size = Path(path).stat().st_size
        scenes = []
        for i, name in enumerate(ds.scene_names):
            mine = eps["scene_index"] == i
            scenes.append({"index": i, "name": name, "episodes": int(mine.sum()),
                           "frames": int(eps["length"][mine].sum())})
        lengths = eps["length"]
        summary: dict[str, Any] = {
            "path": str(path), "clean": ds.clean, "schema_version": ds.schema_version,
            "code_version": ds.attrs.get("code_version"),
            "created_utc": ds.attrs.get("created_utc"),
            "image_shape": list(ds.image_shape), "compression": ds.attrs.get("compression"),
            "episodes": ds.num_episodes, "frames": ds.num_frames,
            "hours": ds.num_frames / float(ds.attrs["frame_rate_hz"]) / 3600.0,
            "file_bytes": size, "bytes_per_frame": size / ds.num_frames if ds.num_frames else None,
            "scenes": scenes,
            "frames_per_purpose": {name: int((purpose == i).sum())
                                   for i, name in enumerate(ds.purpose_order)},
            "outcomes": {name: int((eps["outcome"] == i).sum())
                         for i, name in enumerate(OUTCOME_NAMES)},
            "noise_episodes": int(eps["noise"].sum()),
            "crash_frames": int(crashed.sum()),
            "episode_frames": {"min": int(lengths.min()) if len(lengths) else 0,
                               "mean": float(lengths.mean()) if len(lengths) else 0.0,
                               "max": int(lengths.max()) if len(lengths) else 0},
            "speed_mps": {"mean": float(speed.mean()) if len(speed) else 0.0,
                          "max": float(speed.max()) if len(speed) else 0.0},
            "steering_histogram": {"edges_wheel_deg": edges.tolist(),
                                   "counts": counts.astype(int).tolist()},
        }
        if montage_png is not None and ds.num_frames:
            out = save_montage(ds, montage_png, frames=montage_frames, seed=seed)
            summary["montage"] = str(out)
    return summary


def format_summary(s: dict[str, Any]) -> str:
    """The summary as text: counts, then a bar chart of the steering labels."""
    lines = [
        f"{s['path']}: schema {s['schema_version']}, {s['episodes']} episodes, "
        f"{s['frames']} frames ({s['hours'] * 60:.1f} min at 10 Hz), images "
        f"{tuple(s['image_shape'])} {s['compression']}"
        + ("" if s["clean"] else "  [not closed cleanly: recovered the committed episodes]"),
    ]
    if s["bytes_per_frame"]:
        lines.append(f"  file {s['file_bytes'] / 2**20:.1f} MiB, "
                     f"{s['bytes_per_frame'] / 1024:.1f} KiB per frame")
    lines.append("  scenes:   " + ", ".join(
        f"{sc['name']} ({sc['episodes']} ep, {sc['frames']} fr)" for sc in s["scenes"]))
    lines.append("  outcomes: " + ", ".join(f"{k} {v}" for k, v in s["outcomes"].items())
                 + f"; noise on in {s['noise_episodes']} episodes")
    total = max(s["frames"], 1)
    lines.append("  purposes: " + ", ".join(
        f"{k} {v} ({100 * v / total:.1f}%)" for k, v in s["frames_per_purpose"].items()))
    e = s["episode_frames"]
    lines.append(f"  episode frames min/mean/max {e['min']}/{e['mean']:.1f}/{e['max']}; speed "
                 f"mean {s['speed_mps']['mean']:.2f} m/s, max {s['speed_mps']['max']:.2f} m/s; "
                 f"crash frames {s['crash_frames']}")
    h = s["steering_histogram"]
    lines.append("  steering label (steering-wheel degrees):")
    peak = max(max(h["counts"]), 1)
    for lo, hi, c in zip(h["edges_wheel_deg"][:-1], h["edges_wheel_deg"][1:], h["counts"],
                         strict=True):
        bar = "#" * round(BAR_WIDTH * c / peak)
        if c and not bar:
            bar = "."
        lines.append(f"    {lo:+5.0f} .. {hi:+5.0f} | {bar:<{BAR_WIDTH}} {c}")
    if "montage" in s:
        lines.append(f"wrote {s['montage']}")
    return "\n".join(lines)


# ------------------------------------------------------------------------------ drawing
def _font(size: int):  # type: ignore[no-untyped-def]
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def steering_bar(draw: Any, box: tuple[int, int, int, int], label_norm: float,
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
    from PIL import Image, ImageDraw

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
    font = _font(size)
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


def save_montage(ds: Dataset, out: str | os.PathLike[str], *, frames: int = 16,
                 columns: int = 4, seed: int = 0) -> Path:
    """A grid of frames drawn at random (seeded), each with its purpose and steering."""
    from PIL import Image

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
