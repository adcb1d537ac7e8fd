"""Figures and reports of evaluations: the paper's figure 2, report.md, a summary page.

* :func:`plot_trajectories` draws the paper's figure 2 for a set of runs on the scene's
  map (:func:`cildrive.viz.mapplot.plot_scene`, intersection zones as blue dashed boxes):
  every run's trajectory as one red line (``gid="trajectory"``), the driving purpose as
  green dashes along the trajectory wherever it is not *follow*, with a green arrow where
  the purpose switched on pointing the commanded way (straight on, left, right), and each
  crash as a black x (one line, ``gid="crashes"``), each route deviation as a magenta
  diamond where the car left its route (one line, ``gid="deviations"``).
  :func:`save_trajectory_figure` writes it as PNG.
* :func:`evaluation_markdown` is the text of ``DIR/report.md``: a headline (success,
  crashes, route deviations and timeouts per 100 runs, command accuracy), the metrics as a
  table, the command accuracy per purpose, the figure, the crashes (where, into what), the
  route deviations (where, at which zone, the command given, the exit taken), and what
  made the report.
* :func:`write_summary_report` puts several evaluations side by side in one markdown
  page: per scene, the policy's crashes per 100 runs beside the expert's and the paper's,
  and the route deviations per 100 runs of each.

Figures are plain Agg figures (no pyplot): this works headless.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D

from cildrive.core.errors import CildriveError, ConfigError
from cildrive.core.io import write_text_atomic
from cildrive.core.outcomes import Outcome
from cildrive.core.purposes import DrivingPurpose
from cildrive.rollout.evaluate import COMMAND_PURPOSES, FIGURE_NAME
from cildrive.rollout.harness import EpisodeResult
from cildrive.sim.scene import Scene
from cildrive.viz.mapplot import ZONE_COLOUR, map_figsize, new_axes, plot_scene, save_axes

TRAJECTORY_COLOUR = "red"  # the paper's figure 2
PURPOSE_COLOUR = "#00a651"  # green dashes and arrows
CRASH_COLOUR = "black"
DEVIATION_COLOUR = "#d400d4"  # magenta diamonds: where a run left its route
PURPOSE_ARROW_M = 3.0  # length of a purpose arrow [m]
PAPER_CRASHES_PER_100: dict[str, float] = {  # section IV: "about 35 crashes" in 100 runs
    "narrow_track": 0.0,  # "able to drive this track without collision"
    "parking_lot": 35.0,
}
_TURN_RAD = {DrivingPurpose.STRAIGHT: 0.0, DrivingPurpose.LEFT: math.pi / 2,
             DrivingPurpose.RIGHT: -math.pi / 2}


# ----------------------------------------------------------------------------- figure
def plot_trajectories(scene: Scene, results: Sequence[EpisodeResult], *,
                      ax: Axes | None = None, title: str | None = None) -> Axes:
    """The paper's figure 2 for ``results`` on ``scene``'s map; returns the axes."""
    if ax is None:
        ax = new_axes(map_figsize(scene), 100)
    plot_scene(scene, ax, show_starts=False)
    crashes: list[tuple[float, float]] = []
    deviations: list[tuple[float, float]] = []
    for r in results:
        xy = np.vstack([r.trajectory[:, :2], np.asarray(r.final_pose)[None, :2]])
        ax.plot(xy[:, 0], xy[:, 1], color=TRAJECTORY_COLOUR, lw=0.8, alpha=0.8, zorder=6,
                gid="trajectory", solid_capstyle="round")
        _draw_purposes(ax, r.trajectory, np.asarray(r.purposes))
        if r.outcome == Outcome.CRASH.label and r.crash and r.crash.get("x") is not None:
            crashes.append((float(r.crash["x"]), float(r.crash["y"])))
        dev = r.deviation
        if r.outcome == Outcome.ROUTE_DEVIATION.label and dev and dev.get("x") is not None:
            deviations.append((float(dev["x"]), float(dev["y"])))
    if crashes:
        cx, cy = np.array(crashes).T
        ax.plot(cx, cy, linestyle="none", marker="x", color=CRASH_COLOUR, ms=7, mew=1.8,
                zorder=8, gid="crashes")
    if deviations:
        dx, dy = np.array(deviations).T
        ax.plot(dx, dy, linestyle="none", marker="D", color=DEVIATION_COLOUR, ms=6,
                mfc="none", mew=1.6, zorder=8, gid="deviations")
    n_crash = len(crashes)
    handles = [
        Line2D([], [], color=TRAJECTORY_COLOUR, label=f"trajectory ({len(results)} runs)"),
        Line2D([], [], color=ZONE_COLOUR, linestyle=(0, (4, 2.5)), label="intersection zone"),
        Line2D([], [], color=PURPOSE_COLOUR, linestyle=(0, (3, 2)), marker=">",
               label="driving purpose (not follow)"),
        Line2D([], [], color=CRASH_COLOUR, linestyle="none", marker="x",
               label=f"crash ({n_crash})"),
        Line2D([], [], color=DEVIATION_COLOUR, linestyle="none", marker="D", mfc="none",
               label=f"route deviation ({len(deviations)})"),
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    if title is not None:
        ax.set_title(title)
    return ax


def _draw_purposes(ax: Axes, traj: np.ndarray, purposes: np.ndarray) -> None:
    """Green dashes where the purpose is not follow, an arrow where each one starts."""
    if purposes.size == 0:
        return
    on = purposes != DrivingPurpose.FOLLOW
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        seg = traj[start:stop]
        if len(seg) > 1:
            ax.plot(seg[:, 0], seg[:, 1], color=PURPOSE_COLOUR, lw=1.4,
                    linestyle=(0, (3, 2)), zorder=7, gid="purpose")
        x, y, yaw = seg[0]
        angle = yaw + _TURN_RAD.get(DrivingPurpose(int(purposes[start])), 0.0)
        ax.annotate("", xy=(x + PURPOSE_ARROW_M * math.cos(angle),
                            y + PURPOSE_ARROW_M * math.sin(angle)), xytext=(x, y),
                    arrowprops={"arrowstyle": "-|>", "color": PURPOSE_COLOUR, "lw": 1.4,
                                "mutation_scale": 9}, zorder=7, gid="purpose_arrow")


def save_trajectory_figure(scene: Scene, results: Sequence[EpisodeResult],
                           path: str | os.PathLike[str], *, dpi: float = 150,
                           title: str | None = None) -> Path:
    """Write :func:`plot_trajectories` as ``path`` (PNG), atomically; return the path."""
    return save_axes(plot_trajectories(scene, results, title=title), path, dpi=dpi)


# --------------------------------------------------------------------------- report.md
def _num(v: Any, fmt: str = ".2f", unit: str = "") -> str:
    if v is None:
        return "n/a"
    return f"{v:{fmt}}{unit}"


def _pct(v: float | None) -> str:
    return "n/a" if v is None else f"{100.0 * v:.1f} %"


def metrics_table(report: Mapping[str, Any]) -> list[str]:
    """The metrics of one report as the lines of a markdown table."""
    n = report["runs"]
    rows = [
        ("runs", str(n)),
        ("successes", f"{report['successes']} ({_pct(report['success_rate'])})"),
        ("crashes", f"{report['crashes']} ({_pct(report['crash_rate'])}; "
                    f"{_num(100.0 * report['crash_rate'], '.1f')} per 100 runs)"),
        ("route deviations", f"{report.get('route_deviations', 0)} "
                             f"({_pct(report.get('route_deviation_rate', 0.0))})"),
        ("timeouts", f"{report['timeouts']} ({_pct(report['timeout_rate'])})"),
        ("command accuracy", _pct(report.get("command_accuracy"))),
        ("crashes by kind", ", ".join(f"{k} {v}" for k, v in
                                      report["crashes_by_kind"].items()) or "none"),
        ("route completion (mean)", _pct(report["route_completion"])),
        ("distance driven", _num(report["distance_km"], ".2f", " km")),
        ("km per crash", _num(report["km_per_crash"], ".2f", " km")),
        ("mean abs lateral error", _num(report["mean_abs_lateral_error_m"], ".2f", " m")),
        ("min clearance to obstacles", _num(report["min_clearance_m"], ".2f", " m")),
        ("min clearance to the edge", _num(report["min_edge_clearance_m"], ".2f", " m")),
        ("steering smoothness", _num(report.get("steering_smoothness"), ".1f", " deg/s")),
        ("mean duration", _num(report["mean_duration_s"], ".1f", " s")),
    ]
    if report.get("min_agent_clearance_m") is not None:  # a scene with moving agents
        rows[7:7] = [
            ("agent collisions", f"{report['agent_collisions']} "
                                 f"({_per_100(report, 'agent_collisions')} per 100 runs)"),
            ("stops", f"{report['stops']} (standing {_num(report['mean_time_stopped_s'], '.1f')}"
                      " s per run on average)"),
            ("min clearance to agents", _num(report["min_agent_clearance_m"], ".2f", " m")),
            ("least time to collision", _num(report.get("min_ttc_s"), ".2f", " s")),
        ]
    return ["| metric | value |", "|---|---|", *[f"| {k} | {v} |" for k, v in rows]]


def _per_100(report: Mapping[str, Any], key: str) -> str:
    return f"{100.0 * report.get(key, 0) / max(report['runs'], 1):.1f}"


def headline(report: Mapping[str, Any]) -> str:
    """One sentence: outcomes per 100 runs and the command accuracy."""
    return (f"Per 100 runs: {_per_100(report, 'successes')} successes, "
            f"{_per_100(report, 'crashes')} crashes, "
            f"{_per_100(report, 'route_deviations')} route deviations, "
            f"{_per_100(report, 'timeouts')} timeouts; command accuracy "
            f"{_pct(report.get('command_accuracy'))} at intersections.")


def command_table(report: Mapping[str, Any]) -> list[str]:
    """Commanded against taken per purpose, as the lines of a markdown table."""
    by = report.get("command_accuracy_by_purpose") or {}
    confusion = report.get("command_confusion") or {}
    lines = ["| commanded | crossings | correct | accuracy | taken |", "|---|---|---|---|---|"]
    for purpose in COMMAND_PURPOSES:
        row = by.get(purpose) or {"commanded": 0, "correct": 0, "accuracy": None}
        taken = ", ".join(f"{k} {v}" for k, v in sorted((confusion.get(purpose) or {}).items()))
        lines.append(f"| {purpose} | {row['commanded']} | {row['correct']} | "
                     f"{_pct(row['accuracy'])} | {taken or '-'} |")
    return lines


def evaluation_markdown(report: Mapping[str, Any], *, figure: str | None = FIGURE_NAME) -> str:
    """The text of ``report.md`` for an evaluation report (``figure``: a relative link)."""
    ckpt = report.get("checkpoint") or {}
    who = report["driver"] + (f" ({ckpt.get('path') or ckpt.get('checkpoint')})"
                              if ckpt else "")
    lines = [f"# Evaluation: {report['scene']}, {who}", "",
             f"{report['runs']} closed-loop runs (seed {report['seed']}, perturbed starts, "
             f"random routes of {report['config']['sim']['route_length_m']:g} m).", "",
             headline(report), ""]
    lines += metrics_table(report)
    lines += ["", "## Commands at intersections", "", *command_table(report)]
    if figure:
        lines += ["", f"![trajectories: red, purposes: green, zones: blue, crashes: x, "
                      f"route deviations: magenta diamonds]({figure})"]
    crashed = [r for r in report["per_run"] if r["outcome"] == Outcome.CRASH.label]
    if crashed:
        lines += ["", "## Crashes", "", "| run | start | into | kind | x [m] | y [m] | "
                  "after [s] | distance [m] |", "|---|---|---|---|---|---|---|---|"]
        for r in crashed:
            c = r["crash"] or {}
            lines.append(f"| {r['run_id']} | {r['start']} | {c.get('obstacle_id') or '-'} | "
                         f"{c.get('obstacle_kind') or c.get('kind')} | {_num(c.get('x'))} | "
                         f"{_num(c.get('y'))} | {_num(c.get('time_s'), '.1f')} | "
                         f"{_num(r['distance_m'], '.1f')} |")
    deviated = [r for r in report["per_run"] if r["outcome"] == Outcome.ROUTE_DEVIATION.label]
    if deviated:
        lines += ["", "## Route deviations", "", "| run | start | kind | intersection | "
                  "command | exit taken | road expected | x [m] | y [m] | after [s] |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in deviated:
            d = r.get("deviation") or {}
            taken = next((c["taken"] for c in reversed(r.get("crossings") or [])
                          if c.get("correct") is False), None)
            exit_taken = d.get("road_taken") or "-"
            if taken:
                exit_taken += f" ({taken})"
            lines.append(f"| {r['run_id']} | {r['start']} | {d.get('kind', '-')} | "
                         f"{d.get('intersection') or '-'} | {d.get('command') or '-'} | "
                         f"{exit_taken} | {d.get('road_expected') or '-'} | "
                         f"{_num(d.get('x'))} | {_num(d.get('y'))} | "
                         f"{_num(d.get('time_s'), '.1f')} |")
    lines += ["", "## Made by", ""]
    if ckpt:
        for key in sorted(ckpt):
            lines.append(f"- checkpoint {key}: `{ckpt[key]}`")
    runtime = report["config"].get("driver")
    if report["driver"] == "policy" and runtime:
        lines.append("- runtime: " + ", ".join(f"{k} {v}" for k, v in runtime.items()))
    cv = report.get("code_version") or {}
    lines += [f"- code: cildrive {cv.get('version')}, commit {cv.get('git_commit') or 'n/a'}",
              f"- scene source: `{report.get('scene_source')}`; seed {report['seed']}; "
              f"created {report.get('created_utc')}; wall time "
              f"{_num(report.get('wall_time_s'), '.1f', ' s')}",
              "- every number and each run's outcome: `report.json` beside this file", ""]
    return "\n".join(lines)


# ----------------------------------------------------------------------- summary page
ReportSource = Mapping[str, Any] | str | os.PathLike[str] | None


@dataclass(frozen=True, kw_only=True)
class SummaryRow:
    """One scene of a summary: the policy's and the expert's evaluation of it.

    ``policy`` and ``expert`` are a report dict (as :func:`cildrive.rollout.evaluate.evaluate`
    returns it), the path of a ``report.json``, or the folder holding one; ``None``
    leaves that column empty. ``paper_crashes_per_100`` defaults to
    :data:`PAPER_CRASHES_PER_100` for the scene (empty where the paper has no number).
    """

    scene: str
    policy: ReportSource = None
    expert: ReportSource = None
    paper_crashes_per_100: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.scene, str) or not self.scene:
            raise ConfigError(f"summary row: scene must be a name, got {self.scene!r}")
        for key in ("policy", "expert"):
            v = getattr(self, key)
            if v is not None and not isinstance(v, Mapping | str | os.PathLike):
                raise ConfigError(f"summary row {self.scene}: {key} must be a report, a "
                                  f"report.json path or its folder, got {type(v).__name__}")


def _load(src: ReportSource) -> tuple[dict[str, Any] | None, Path | None]:
    """(report, its folder or None) from a report source."""
    if src is None:
        return None, None
    if isinstance(src, Mapping):
        return dict(src), None
    path = Path(src)
    if path.is_dir():
        path = path / "report.json"
    try:
        return json.loads(path.read_text(encoding="utf-8")), path.parent
    except (OSError, ValueError) as exc:
        raise CildriveError(f"{path}: cannot read an evaluation report ({exc})") from None


def _per100(rep: Mapping[str, Any] | None, key: str = "crashes") -> str:
    return "" if rep is None else _per_100(rep, key)


def _rel(base: Path, folder: Path | None, name: str) -> str | None:
    """``folder / name`` relative to ``base`` where it exists, else None."""
    if folder is None or not (folder / name).exists():
        return None
    return Path(os.path.relpath(folder / name, base)).as_posix()


def summary_markdown(rows: Sequence[SummaryRow], *, base_dir: str | os.PathLike[str] = ".",
                     title: str = "Results", notes: Sequence[str] = ()) -> str:
    """The text of a summary page; links are relative to ``base_dir``."""
    base = Path(base_dir)
    lines = [f"# {title}", "",
             "| scene | runs (policy / expert) | policy crashes per 100 runs | expert crashes "
             "per 100 runs | paper crashes per 100 runs | policy route deviations per 100 runs "
             "| expert route deviations per 100 runs | policy success | policy command "
             "accuracy | policy route completion | policy steering smoothness [deg/s] | "
             "reports |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    figures: list[str] = []
    for row in rows:
        pol, pol_dir = _load(row.policy)
        exp, exp_dir = _load(row.expert)
        paper = (row.paper_crashes_per_100 if row.paper_crashes_per_100 is not None
                 else PAPER_CRASHES_PER_100.get(row.scene))
        runs = " / ".join(str(r["runs"]) if r else "-" for r in (pol, exp))
        links = " ".join(f"[{who}]({rel})" for who, rel in (
            ("policy", _rel(base, pol_dir, "report.md")),
            ("expert", _rel(base, exp_dir, "report.md"))) if rel)
        lines.append(
            f"| {row.scene} | {runs} | {_per100(pol)} | {_per100(exp)} | "
            f"{'' if paper is None else f'{paper:.0f}'} | "
            f"{_per100(pol, 'route_deviations')} | {_per100(exp, 'route_deviations')} | "
            f"{_pct(pol['success_rate']) if pol else ''} | "
            f"{_pct(pol.get('command_accuracy')) if pol else ''} | "
            f"{_pct(pol['route_completion']) if pol else ''} | "
            f"{_num(pol.get('steering_smoothness'), '.1f') if pol else ''} | {links} |")
        for who, folder in (("policy", pol_dir), ("expert", exp_dir)):
            fig = _rel(base, folder, FIGURE_NAME)
            if fig:
                figures += ["", f"### {row.scene}: {who}", "",
                            f"![{row.scene}, {who}: trajectories]({fig})"]
    lines += ["", "Crashes per 100 runs is 100 x crashes / runs; the paper reports about 35 "
              "crashes in 100 runs in the parking lot and none on the narrow track. Route "
              "deviations per 100 runs is 100 x route_deviations / runs (a wrong exit of an "
              "intersection zone, or driving onto a road off the route)."]
    lines += [*["", *notes]] if notes else []
    return "\n".join([*lines, *figures, ""])


def write_summary_report(out_md: str | os.PathLike[str], rows: Sequence[SummaryRow], *,
                         title: str = "Results", notes: Sequence[str] = ()) -> Path:
    """Write a markdown page comparing evaluations, one :class:`SummaryRow` per scene.

    The headline table has, per scene: the runs of each evaluation, crashes per 100 runs
    of the policy, of the expert and in the paper, route deviations per 100 runs of the
    policy and of the expert, and the policy's success rate, command accuracy, route
    completion and steering smoothness, with links to each evaluation's ``report.md``;
    below it, ``notes`` (markdown paragraphs) and each evaluation's figure, linked
    relative to ``out_md``'s folder (only for rows given as paths). Written atomically;
    returns the path. Raises :class:`cildrive.core.errors.CildriveError` for an unreadable
    report.
    """
    out = Path(out_md)
    text = summary_markdown(rows, base_dir=out.parent, title=title, notes=notes)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out, text)
    return out
