"""Top-down maps of a scene: the drivable area, markings, obstacles, agents, zones, starts.

:func:`plot_scene` draws onto a Matplotlib ``Axes`` (a new one when none is given) and
returns it, so that callers can draw trajectories, routes or purposes on top (the
paper's figure 2: red trajectory, blue dashed intersection zones). It never touches
``pyplot`` or the global backend: figures are plain ``matplotlib.figure.Figure`` objects,
rendered by Agg, so it works headless. :func:`save_map` writes a PNG (or any format
Matplotlib knows from the file's suffix).

Scene colours are linear RGB (as the renderer uses them); they are converted to sRGB
for the map.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrow, PathPatch
from matplotlib.path import Path as MplPath
from shapely.geometry import LineString
from shapely.geometry.base import BaseGeometry

from cildrive.core.io import atomic_path
from cildrive.sim.scene import GroundMaterial, ObstacleKind, Scene

MATERIAL_SRGB: dict[GroundMaterial, tuple[float, float, float]] = {
    GroundMaterial.ASPHALT: (0.36, 0.36, 0.38),
    GroundMaterial.CONCRETE: (0.70, 0.69, 0.66),
    GroundMaterial.GRASS: (0.42, 0.62, 0.30),
    GroundMaterial.GRAVEL: (0.62, 0.58, 0.52),
    GroundMaterial.DIRT: (0.56, 0.43, 0.30),
}
ZONE_COLOUR = "#1f3fff"  # the paper's blue dashed boxes
START_COLOUR = "#ff2fd0"
Z_GROUND, Z_ROAD, Z_MARKING, Z_OBSTACLE, Z_ZONE, Z_START = 0.5, 1.0, 2.0, 3.0, 4.0, 5.0


def to_srgb(linear: tuple[float, float, float]) -> tuple[float, float, float]:
    """A linear-RGB colour in [0, 1] as sRGB, for display."""
    c = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return float(s[0]), float(s[1]), float(s[2])


def geometry_path(geom: BaseGeometry) -> MplPath:
    """A Matplotlib path for a (multi)polygon, holes included."""
    verts, codes = [], []
    for poly in getattr(geom, "geoms", [geom]):
        if poly.is_empty or poly.geom_type != "Polygon":
            continue
        for ring in [poly.exterior, *poly.interiors]:
            xy = np.asarray(ring.coords)
            verts.append(xy)
            codes += [MplPath.MOVETO] + [MplPath.LINETO] * (len(xy) - 2) + [MplPath.CLOSEPOLY]
    if not verts:
        return MplPath(np.zeros((0, 2)))
    return MplPath(np.concatenate(verts), codes)


def new_axes(figsize_in: tuple[float, float] = (10.0, 7.0), dpi: float = 100) -> Axes:
    """A fresh Axes on its own Agg figure (no pyplot state)."""
    fig = Figure(figsize=figsize_in, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _fill(ax: Axes, geom: BaseGeometry, colour: Any, z: float, **kw: Any) -> None:
    path = geometry_path(geom)
    if len(np.asarray(path.vertices)):
        ax.add_patch(PathPatch(path, facecolor=colour, zorder=z, **kw))


def _draw_ground(ax: Axes, scene: Scene) -> None:
    ax.set_facecolor(MATERIAL_SRGB[scene.ground.offroad])
    for material, pts in scene.ground.patches:
        ax.fill(*np.asarray(pts).T, color=MATERIAL_SRGB[material], zorder=Z_GROUND, lw=0)
    materials = [r.material for r in scene.roads]
    main = max(set(materials), key=materials.count)
    _fill(ax, scene.drivable, MATERIAL_SRGB[main], Z_ROAD, lw=0)
    for road in scene.roads:
        if road.material is not main:
            line = LineString(scene.centerlines[road.id])
            shape = line.buffer(road.width_m / 2, cap_style="flat")
            _fill(ax, shape.intersection(scene.drivable), MATERIAL_SRGB[road.material],
                  Z_ROAD + 0.1, lw=0)


def _draw_markings(ax: Axes, scene: Scene) -> None:
    for mk in scene.markings:
        xy = np.asarray(mk.points)
        style = (0, tuple(mk.dash_m)) if mk.dash_m else "solid"
        ax.plot(xy[:, 0], xy[:, 1], color=to_srgb(mk.colour), lw=0.6, zorder=Z_MARKING,
                linestyle=style, solid_capstyle="butt")


def _draw_obstacles(ax: Axes, scene: Scene) -> None:
    for obs in scene.obstacles:
        face = to_srgb(obs.colour)
        edge = tuple(0.5 * c for c in face)
        z = Z_OBSTACLE + (0.1 if obs.kind is ObstacleKind.CONE else 0.0)
        _fill(ax, obs.footprint, face, z, edgecolor=edge, lw=0.5)


AGENT_PATH_COLOUR = "#e07b00"  # orange: where moving agents walk or drive


def _draw_agents(ax: Axes, scene: Scene) -> None:
    """Each moving agent's path as a dotted orange line, its footprint where it waits."""
    for agent in scene.agents:
        xy = np.asarray(agent.path)
        ax.plot(xy[:, 0], xy[:, 1], color=AGENT_PATH_COLOUR, lw=1.0, linestyle=(0, (1, 1.5)),
                zorder=Z_ZONE, gid="agent_path")
        dx, dy = xy[1] - xy[0]
        yaw = math.atan2(dy, dx) + (math.pi if agent.reverse else 0.0)
        c, s = math.cos(yaw), math.sin(yaw)
        hl, hw = 0.5 * agent.length_m, 0.5 * agent.width_m
        corners = [(xy[0, 0] + c * u - s * v, xy[0, 1] + s * u + c * v)
                   for u, v in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
        ax.fill(*zip(*corners, strict=True), color=to_srgb(agent.colour), zorder=Z_OBSTACLE,
                lw=0.5, edgecolor=AGENT_PATH_COLOUR)


def _draw_zones(ax: Axes, scene: Scene) -> None:
    for zone in scene.intersections:
        xy = np.asarray(zone.polygon + zone.polygon[:1])
        ax.plot(xy[:, 0], xy[:, 1], color=ZONE_COLOUR, lw=1.2, linestyle=(0, (4, 2.5)),
                zorder=Z_ZONE)


def _draw_starts(ax: Axes, scene: Scene, length_m: float) -> None:
    for st in scene.starts:
        p = st.pose
        ax.add_patch(FancyArrow(p.x, p.y, length_m * math.cos(p.yaw), length_m * math.sin(p.yaw),
                                width=0.35 * length_m / 3, head_width=1.1 * length_m / 3,
                                head_length=0.9 * length_m / 3, length_includes_head=True,
                                color=START_COLOUR, zorder=Z_START, lw=0))
        ax.annotate(st.id, (p.x, p.y), xytext=(3, 3), textcoords="offset points", fontsize=6,
                    color=START_COLOUR, zorder=Z_START)


def plot_scene(
    scene: Scene,
    ax: Axes | None = None,
    *,
    show_starts: bool = True,
    show_nodes: bool = False,
    show_zones: bool = True,
    margin_m: float = 3.0,
) -> Axes:
    """Draw a top-down map of ``scene`` on ``ax`` (a new figure when ``None``); return it.

    Layers from the bottom: the off-road ground (the axes' background) and patches, the
    drivable area in its road material, markings, obstacles in their own colours, moving
    agents where they wait with their paths dotted in orange, intersection zones as dashed
    blue boxes, start poses as arrows. Axes are in metres
    with equal aspect; the title is the scene's name. Anything drawn later with a
    zorder above 5 lies on top of the map.
    """
    if ax is None:
        ax = new_axes()
    _draw_ground(ax, scene)
    _draw_markings(ax, scene)
    _draw_obstacles(ax, scene)
    _draw_agents(ax, scene)
    if show_zones:
        _draw_zones(ax, scene)
    if show_starts:
        _draw_starts(ax, scene, length_m=3.0)
    if show_nodes:
        for node in scene.nodes:
            ax.plot(node.x, node.y, "o", ms=3, color="k", zorder=Z_START)
            ax.annotate(node.id, (node.x, node.y), xytext=(2, -7), textcoords="offset points",
                        fontsize=5, zorder=Z_START)
    x0, y0, x1, y1 = scene.bounds
    ax.set_xlim(x0 - margin_m, x1 + margin_m)
    ax.set_ylim(y0 - margin_m, y1 + margin_m)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(scene.name)
    return ax


def map_figsize(scene: Scene, width_in: float = 10.0) -> tuple[float, float]:
    """A figure size that fits the scene's aspect at ``width_in`` wide (room for labels)."""
    x0, y0, x1, y1 = scene.bounds
    aspect = (y1 - y0 + 6.0) / max(x1 - x0 + 6.0, 1e-6)
    return width_in, float(np.clip(width_in * aspect + 1.0, 3.0, 2.0 * width_in))


def save_map(
    scene: Scene,
    path: str | Path,
    *,
    dpi: float = 150,
    figsize_in: tuple[float, float] | None = None,
    **plot_kwargs: Any,
) -> Path:
    """Draw ``scene`` with :func:`plot_scene` and write it to ``path``; return the path.

    The image is exactly ``figsize_in`` times ``dpi`` pixels (no tight cropping).
    """
    ax = new_axes(figsize_in or map_figsize(scene), dpi)
    plot_scene(scene, ax, **plot_kwargs)
    return save_axes(ax, path, dpi=dpi)


def save_axes(ax: Axes, path: str | os.PathLike[str], *, dpi: float) -> Path:
    """Lay out ``ax``'s figure and write it to ``path`` (format from the suffix, PNG by
    default), atomically; return the path."""
    path = Path(path)
    fig = ax.get_figure(root=True)
    assert fig is not None
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    return path
