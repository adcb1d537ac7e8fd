"""The benchmark's report files: the leaderboard as Markdown and a figure-2 grid per split.

:func:`benchmark_markdown` writes ``report.md`` from the report of
:func:`cildrive.pipelines.benchmark.run_benchmark`: one leaderboard row per split and
driver (the policy beside the expert), then per split a table per scene and its figure.
:func:`save_split_figure` draws one panel of :func:`cildrive.viz.report.plot_trajectories`
per scene of a split.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from cildrive.rollout.harness import EpisodeResult
from cildrive.sim.scene import Scene
from cildrive.viz.mapplot import save_axes
from cildrive.viz.report import plot_trajectories

GRID_COLUMNS = 5  # panels per row of a split's figure
PANEL_IN = (4.0, 3.2)  # [inch] one panel


@dataclass(frozen=True, kw_only=True)
class Track:
    """What a figure-2 panel needs of one run (a saved run has no other arrays)."""

    outcome: str
    crash: dict[str, Any] | None
    trajectory: np.ndarray  # (T, 3) [m, m, rad]
    purposes: np.ndarray  # (T,) DrivingPurpose values
    final_pose: np.ndarray  # (3,)
    deviation: dict[str, Any] | None = None  # where it left its route (route_deviation)


def save_split_figure(panels: Sequence[tuple[Scene, Sequence[Track]]],
                      path: str | os.PathLike[str], *, title: str, dpi: float = 80) -> Path:
    """One panel per (scene, runs), ``GRID_COLUMNS`` to a row; written atomically."""
    cols = min(GRID_COLUMNS, max(1, len(panels)))
    rows = max(1, math.ceil(len(panels) / cols))
    fig = Figure(figsize=(PANEL_IN[0] * cols, PANEL_IN[1] * rows + 0.4), dpi=dpi)
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False)
    for k, ax in enumerate(axes.flat):
        if k >= len(panels):
            ax.set_axis_off()
            continue
        scene, tracks = panels[k]
        # plot_trajectories reads only outcome, crash, trajectory, purposes, final_pose
        plot_trajectories(scene, cast(Sequence[EpisodeResult], tracks), ax=ax,
                          title=scene.name)
        ax.title.set_fontsize(8)
        legend = ax.get_legend()
        if legend is not None and k > 0:
            legend.remove()
    fig.suptitle(title)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return save_axes(axes.flat[0], path, dpi=dpi)


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.1f}"


def _num(v: float | None, fmt: str = ".2f") -> str:
    return "n/a" if v is None else format(v, fmt)


LEADERBOARD_COLUMNS = ("split", "driver", "runs", "success %", "crashes /100",
                       "route dev. /100", "timeouts /100", "route compl.", "infr. /km",
                       "cmd acc.", "driving score", "wall s")


def _cells(row: Mapping[str, Any], first: Sequence[str]) -> list[str]:
    acc = row.get("command_accuracy")
    return [*first, str(row["runs"]), _pct(row["success_pct"]), _pct(row["crashes_per_100"]),
            _pct(row["route_deviations_per_100"]), _pct(row["timeouts_per_100"]),
            _num(row["route_completion"], ".3f"), _num(row["infractions_per_km"]),
            "n/a" if acc is None else f"{100 * acc:.1f} %", _num(row["driving_score"], ".1f"),
            _num(row.get("wall_time_s"), ".0f")]


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header),
            *("| " + " | ".join(r) + " |" for r in rows)]


def benchmark_markdown(report: Mapping[str, Any]) -> str:
    """``report.md``: the leaderboard, then per split the scenes and the figure."""
    lines = [f"# {report['suite']} (version {report['suite_version']})", ""]
    if not report.get("comparable", True):
        lines += [f"**Not comparable**: a partial run (runs scale {report['runs_scale']}, "
                  f"splits {', '.join(report['splits'])}); a leaderboard row needs the "
                  "whole suite at runs scale 1.", ""]
    ckpt = report.get("checkpoint")
    if ckpt:
        lines += [f"Policy: `{ckpt.get('path')}` (sha256 {str(ckpt.get('sha256'))[:12]}).", ""]
    lines += ["## Leaderboard", ""]
    lines += _table(LEADERBOARD_COLUMNS, [_cells(r, (r["split"], r["driver"]))
                                         for r in report["rows"]])
    lines += ["", "Driving score: 100 * mean over runs of route completion * penalty "
              "(crash into a parked car 0.60, into anything else 0.65; see "
              "docs/benchmark.md).", ""]
    for row in report["rows"]:
        lines += [f"## {row['split']}: {row['driver']}", "",
                  f"{row['scenes']} scenes x {row['runs_per_scene']} runs; root seeds "
                  f"{row['seeds'][0]}..{row['seeds'][-1]}.", ""]
        lines += _table(("scene", "seed", *LEADERBOARD_COLUMNS[2:]),
                        [_cells(s, (s["scene"], str(s["seed"]))) for s in row["per_scene"]])
        lines += ["", f"![{row['split']}]({row['figure']})", ""]
    cv = report.get("code_version") or {}
    commit = str(cv.get("git_commit"))[:12]
    lines += [f"Made by cildrive {cv.get('version', '?')} (commit {commit}) on "
              f"{report.get('created_utc', '?')}."]
    return "\n".join(lines) + "\n"
