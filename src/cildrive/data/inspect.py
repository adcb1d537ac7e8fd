"""Looking at a dataset: its counts, distributions and a steering histogram.

``inspect_dataset`` returns plain numbers (what ``cildrive data inspect --json`` prints);
``format_summary`` turns them into the text a person reads. Pictures of the data (the
montage of ``--montage``, episode videos) are drawn in :mod:`cildrive.viz.draw`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from cildrive.data.format import OUTCOME_NAMES, STEER_NORM_WHEEL_DEG
from cildrive.data.reader import Dataset

STEER_BINS = 18  # histogram bins over -full lock .. full lock (60 degrees each)
BAR_WIDTH = 40  # characters of the longest histogram bar


def inspect_dataset(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Counts and distributions of a dataset (plain values, ready for JSON)."""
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
    return summary


MAX_SCENES_LISTED = 8  # the text summary names this many scenes; --json has every one


def format_summary(s: dict[str, Any]) -> str:
    """The summary as text: counts, then a bar chart of the steering labels.

    A ``montage`` entry (the path of a montage written beside it) is printed last.
    """
    lines = [
        f"{s['path']}: schema {s['schema_version']}, {s['episodes']} episodes, "
        f"{s['frames']} frames ({s['hours'] * 60:.1f} min at 10 Hz), images "
        f"{tuple(s['image_shape'])} {s['compression']}"
        + ("" if s["clean"] else "  [not closed cleanly: recovered the committed episodes]"),
    ]
    if s["bytes_per_frame"]:
        lines.append(f"  file {s['file_bytes'] / 2**20:.1f} MiB, "
                     f"{s['bytes_per_frame'] / 1024:.1f} KiB per frame")
    shown = s["scenes"][:MAX_SCENES_LISTED]
    more = len(s["scenes"]) - len(shown)
    lines.append("  scenes:   " + ", ".join(
        f"{sc['name']} ({sc['episodes']} ep, {sc['frames']} fr)" for sc in shown)
        + (f", and {more} more (--json lists all)" if more else ""))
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
