"""Draw docs/purposes.png: the purpose rule, computed by the real PurposeSelector.

A car drives a left turn and a straight pass through a four-way crossing; each pose is
coloured by the purpose the selector returns. Run: python scripts/purpose_figure.py
"""

from __future__ import annotations

import math
import sys

import numpy as np
from cildrive.expert.planner import GlobalPlanner
from cildrive.expert.purpose import PurposeConfig, PurposeSelector
from cildrive.purposes import DrivingPurpose
from cildrive.sim.mapplot import plot_scene
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as MplPolygon

from cildrive.sim.testing import junction

COLOURS = {DrivingPurpose.FOLLOW: "#2ca02c", DrivingPurpose.STRAIGHT: "#9467bd",
           DrivingPurpose.LEFT: "#ff7f0e", DrivingPurpose.RIGHT: "#d62728"}


def trajectory(turn_radius_m: float | None, dy: float) -> np.ndarray:
    """Poses every 0.4 m of a car driving east along y = dy, then either on, or turning
    left on an arc of ``turn_radius_m`` that ends heading north along x = 0."""
    poses = []
    if turn_radius_m is None:
        for x in np.arange(-25.0, 14.0, 0.4):
            poses.append((x, dy, 0.0))
        return np.array(poses)
    r = turn_radius_m
    for x in np.arange(-25.0, -r, 0.4):
        poses.append((x, 0.0, 0.0))
    for a in np.arange(0.0, math.pi / 2, 0.4 / r):
        poses.append((-r + r * math.sin(a), r - r * math.cos(a), a))
    for y in np.arange(r, 26.0, 0.4):
        poses.append((0.0, y, math.pi / 2))
    return np.array(poses)


def drive(plan, poses: np.ndarray) -> list[tuple[np.ndarray, DrivingPurpose]]:  # type: ignore[no-untyped-def]
    sel = PurposeSelector(plan, PurposeConfig())
    return [(p, sel.update(p)) for p in poses]


def main(out: str = "docs/purposes.png") -> None:
    scene = junction(width_m=7.0, zone_half_m=4.5)
    planner = GlobalPlanner(scene)
    fig = Figure(figsize=(7.5, 6.5), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    plot_scene(scene, ax, show_starts=False)
    zone = scene.intersections[0].shape
    band = zone.buffer(0.7, join_style="mitre")
    ax.add_patch(MplPolygon(np.asarray(band.exterior.coords), closed=True, fill=False,
                            ls=":", lw=1.2, ec="navy", zorder=6))
    # Successors from the west arm: 0 east (straight), 1 south (right), 2 north (left).
    for choice, poses, label_at in ((2, trajectory(7.0, 0.0), (0.5, 20.0)),
                                    (0, trajectory(None, -1.5), (6.0, -3.5))):
        plan = planner.plan_from(-25.0, 0.0, 0.0, length_m=45.0, choices=[choice])
        for pose, purpose in drive(plan, poses):
            ax.plot(pose[0], pose[1], "o", ms=3, color=COLOURS[purpose], zorder=7)
        c = plan.crossings[0]
        ax.annotate(f"{c.command.name.lower()}: exit direction "
                    f"{math.degrees(c.exit_heading_rad):.0f} deg", xy=label_at, fontsize=8,
                    zorder=8)
    for p, col in COLOURS.items():
        ax.plot([], [], "o", color=col, label=p.name.lower())
    ax.plot([], [], ":", color="navy", label="zone grown by alpha = 0.7 m")
    ax.legend(loc="lower left", fontsize=8)
    ax.set_xlim(-26, 14)
    ax.set_ylim(-12, 26)
    ax.set_title("Driving purpose along two routes (beta = 0.25 rad)")
    fig.savefig(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
