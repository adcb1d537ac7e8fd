"""Reports: the paper's figure 2 (one red trajectory per run, purposes, crashes), report.md,
and the summary page over several evaluations."""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from cildrive.core.errors import CildriveError, ConfigError
from cildrive.core.purposes import DrivingPurpose
from cildrive.rollout.evaluate import FIGURE_NAME, metrics
from cildrive.rollout.harness import EpisodeResult
from cildrive.sim.testing import junction
from cildrive.viz.report import (
    DEVIATION_COLOUR,
    PURPOSE_COLOUR,
    SummaryRow,
    evaluation_markdown,
    plot_trajectories,
    save_trajectory_figure,
    write_summary_report,
)


def straight_run(run_id: int, y_m: float, *, crash_at: float | None = None,
                 turn_left: bool = False) -> EpisodeResult:
    """A run east along y = ``y_m`` on the junction's west arm, ending at ``crash_at``."""
    end = -1.0 if crash_at is None else crash_at
    x = np.arange(-25.0, end, 0.5)
    t = x.size
    traj = np.column_stack([x, np.full(t, y_m), np.zeros(t)])
    purposes = np.zeros(t, dtype=np.int64)
    if turn_left:
        purposes[x > -8] = DrivingPurpose.LEFT
    crash = None if crash_at is None else {"kind": "edge", "obstacle_id": None,
                                           "obstacle_kind": None, "x": crash_at, "y": y_m,
                                           "time_s": 0.1 * t}
    return EpisodeResult(
        run_id=run_id, seed=0, scene="junction", start="s",
        outcome="success" if crash is None else "crash", crash=crash, route_length_m=30.0,
        route_completion=1.0 if crash is None else 0.5, distance_m=0.5 * t,
        duration_s=0.1 * t, steps=t, mean_abs_lateral_error_m=abs(y_m),
        max_abs_lateral_error_m=abs(y_m), min_clearance_m=None, min_edge_clearance_m=1.0,
        noisy=False, noise_events=0, trajectory=traj, final_pose=traj[-1] + [0.5, 0, 0],
        purposes=purposes, speed_mps=np.full(t, 5.0), steer_label_wheel_deg=np.zeros(t),
        steer_applied_wheel_deg=np.linspace(0.0, 10.0, t))


RUNS = [straight_run(0, 0.0, turn_left=True), straight_run(1, 1.0, crash_at=-12.0),
        straight_run(2, -1.0), straight_run(3, 0.5, crash_at=-5.0, turn_left=True)]


def test_the_figure_has_one_red_trajectory_per_run_and_marks_the_crashes() -> None:
    scene = junction()
    ax = plot_trajectories(scene, RUNS, title="t")
    red = [ln for ln in ax.get_lines() if to_rgb(ln.get_color()) == to_rgb("red")]
    assert len(red) == len(RUNS)
    assert all(ln.get_gid() == "trajectory" for ln in red)
    # Each line runs through its run's trajectory and ends at its final pose.
    for ln, r in zip(red, RUNS, strict=True):
        assert ln.get_xdata()[-1] == r.final_pose[0] and ln.get_ydata()[0] == r.trajectory[0, 1]
    (crashes,) = [ln for ln in ax.get_lines() if ln.get_gid() == "crashes"]
    assert list(crashes.get_xdata()) == [-12.0, -5.0]
    assert crashes.get_marker() == "x" and to_rgb(crashes.get_color()) == (0.0, 0.0, 0.0)
    # Green dashes where the purpose is not follow (runs 0 and 3), and an arrow each,
    # pointing left of the heading (+y) for a left turn.
    green = [ln for ln in ax.get_lines() if ln.get_gid() == "purpose"]
    assert len(green) == 2 and all(to_rgb(g.get_color()) == to_rgb(PURPOSE_COLOUR)
                                   for g in green)
    arrows = [a for a in ax.texts if a.get_gid() == "purpose_arrow"]
    assert len(arrows) == 2
    (x0, y0), (x1, y1) = arrows[0].xyann, arrows[0].xy
    assert x1 == pytest.approx(x0) and y1 > y0
    assert ax.get_title() == "t"
    assert len(plot_trajectories(scene, RUNS[:1]).get_lines()) < len(ax.get_lines())


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


def fake_report(results: list[EpisodeResult], **extra) -> dict:  # type: ignore[no-untyped-def]
    return {"scene": "junction", "driver": "policy", "seed": 3, "runs": len(results),
            **metrics(results), "config": {"sim": {"route_length_m": 30.0},
                                           "driver": {"filter_cutoff_hz": 2.0}},
            "checkpoint": {"path": "ckpt.pt", "epoch": 7},
            "code_version": {"cildrive": "0.1.0", "git_commit": "abc"},
            "per_run": [r.summary() for r in results], **extra}


def test_the_figure_is_written_and_report_md_holds_the_metrics(tmp_path: Path) -> None:
    out = save_trajectory_figure(junction(), RUNS, tmp_path / FIGURE_NAME, dpi=40)
    w, h = png_size(out)
    assert w > 100 and h > 100 and not list(tmp_path.glob(".*"))  # no temporary left
    md = evaluation_markdown(fake_report(RUNS))
    assert md.startswith("# Evaluation: junction, policy (ckpt.pt)")
    assert "| crashes | 2 (50.0 %; 50.0 per 100 runs) |" in md
    assert "| steering smoothness |" in md and f"]({FIGURE_NAME})" in md
    assert "## Crashes" in md and "| 1 | s | - | edge | -12.00 | 1.00 |" in md
    assert "checkpoint epoch: `7`" in md and "filter_cutoff_hz 2.0" in md


def test_the_summary_puts_policy_expert_and_paper_side_by_side(tmp_path: Path) -> None:
    lot = tmp_path / "eval" / "lot_policy"
    lot.mkdir(parents=True)
    (lot / "report.json").write_text(json.dumps(fake_report(RUNS, scene="parking_lot")))
    (lot / "report.md").write_text("# x")
    (lot / FIGURE_NAME).write_bytes(b"png")
    expert = fake_report(RUNS[:1], scene="parking_lot", driver="expert")
    rows = [SummaryRow(scene="parking_lot", policy=lot, expert=expert),
            SummaryRow(scene="narrow_track", policy=fake_report(RUNS[2:3]),
                       paper_crashes_per_100=1.0),
            SummaryRow(scene="my_lot", policy=lot / "report.json")]
    out = write_summary_report(tmp_path / "demo" / "README.md", rows, title="Demo",
                               notes=["Trained for 1 epoch."])
    text = out.read_text()
    lines = text.splitlines()
    assert lines[0] == "# Demo"
    (lot_row,) = [ln for ln in lines if ln.startswith("| parking_lot |")]
    cells = [c.strip() for c in lot_row.strip("|").split("|")]
    assert cells[1:5] == ["4 / 1", "50.0", "0.0", "35"]  # runs; crashes per 100 runs
    assert "[policy](../eval/lot_policy/report.md)" in cells[-1]
    (track_row,) = [ln for ln in lines if ln.startswith("| narrow_track |")]
    assert [c.strip() for c in track_row.strip("|").split("|")][2:5] == ["0.0", "", "1"]
    (mine,) = [ln for ln in lines if ln.startswith("| my_lot |")]
    assert [c.strip() for c in mine.strip("|").split("|")][4] == ""  # no paper number
    assert "Trained for 1 epoch." in text
    assert "](../eval/lot_policy/trajectories.png)" in text
    with pytest.raises(CildriveError, match="cannot read"):
        write_summary_report(tmp_path / "x.md", [SummaryRow(scene="a", policy=tmp_path)])
    with pytest.raises(ConfigError):
        SummaryRow(scene="")


def deviating_run(run_id: int) -> EpisodeResult:
    """A run that took the junction's wrong exit: left instead of straight."""
    r = straight_run(run_id, 0.0)
    return dataclasses.replace(
        r, outcome="route_deviation", route_completion=0.6,
        deviation={"kind": "wrong_exit", "x": 2.5, "y": 8.0, "time_s": 4.2,
                   "intersection": "x_c", "road_taken": "north", "road_expected": "east",
                   "exit_heading_rad": 1.5708, "command": "straight"},
        crossings=[{"intersection": "x_c", "commanded": "straight", "taken": "left",
                    "correct": False}])


def test_deviations_are_marked_listed_and_counted_per_100_runs(tmp_path: Path) -> None:
    ok = dataclasses.replace(RUNS[2], crossings=[
        {"intersection": "x_c", "commanded": "straight", "taken": "straight", "correct": True}])
    runs = [*RUNS, deviating_run(4), ok]
    ax = plot_trajectories(junction(), runs)
    (dev,) = [ln for ln in ax.get_lines() if ln.get_gid() == "deviations"]
    assert list(dev.get_xdata()) == [2.5] and list(dev.get_ydata()) == [8.0]
    assert dev.get_marker() == "D" and to_rgb(dev.get_color()) == to_rgb(DEVIATION_COLOUR)
    report = fake_report(runs)
    md = evaluation_markdown(report)
    assert ("Per 100 runs: 50.0 successes, 33.3 crashes, 16.7 route deviations, 0.0 timeouts; "
            "command accuracy 50.0 % at intersections.") in md
    assert "| route deviations | 1 (16.7 %) |" in md and "| command accuracy | 50.0 % |" in md
    assert "| straight | 2 | 1 | 50.0 % | left 1, straight 1 |" in md
    assert "| left | 0 | 0 | n/a | - |" in md
    assert "## Route deviations" in md
    assert ("| 4 | s | wrong_exit | x_c | straight | north (left) | east | 2.50 | 8.00 | 4.2 |"
            in md)
    rows = [SummaryRow(scene="junction", policy=report, expert=fake_report(RUNS))]
    text = write_summary_report(tmp_path / "s.md", rows).read_text()
    (row,) = [ln for ln in text.splitlines() if ln.startswith("| junction |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[5:9] == ["16.7", "0.0", "50.0 %", "50.0 %"]  # deviations; success; accuracy
