"""Top-down maps: written headless, the right size, with the layers a reader expects."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from matplotlib.colors import to_rgb
from matplotlib.patches import FancyArrow

from cildrive.sim.builtin import narrow_track, parking_lot
from cildrive.viz.mapplot import ZONE_COLOUR, new_axes, plot_scene, save_map, to_srgb


def png_size(path: Path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def lot():
    return parking_lot()


def test_save_map_writes_a_png_of_the_asked_size(tmp_path: Path, lot) -> None:
    out = save_map(lot, tmp_path / "lot.png", dpi=50, figsize_in=(6, 4))
    assert out == tmp_path / "lot.png"
    assert out.stat().st_size > 5000
    assert png_size(out) == (300, 200)


def test_default_size_follows_the_scene(tmp_path: Path) -> None:
    out = save_map(narrow_track(), tmp_path / "track.png", dpi=40)
    w, h = png_size(out)
    assert w == 400 and 200 < h < 800


def test_layers(lot) -> None:
    ax = plot_scene(lot)
    assert ax.get_title() == "parking_lot"
    assert ax.get_aspect() == 1.0
    x0, y0, x1, y1 = lot.bounds
    assert ax.get_xlim()[0] <= x0 and ax.get_xlim()[1] >= x1
    assert ax.get_ylim()[0] <= y0 and ax.get_ylim()[1] >= y1
    zones = [ln for ln in ax.get_lines() if to_rgb(ln.get_color()) == to_rgb(ZONE_COLOUR)]
    assert len(zones) == len(lot.intersections)
    assert all(ln.get_linestyle() not in ("-", "solid") for ln in zones)
    arrows = [p for p in ax.patches if isinstance(p, FancyArrow)]
    assert len(arrows) == len(lot.starts)
    bare = plot_scene(lot, show_starts=False, show_zones=False)
    assert not [p for p in bare.patches if isinstance(p, FancyArrow)]


def test_composable_on_a_given_axes(tmp_path: Path, lot) -> None:
    ax = new_axes((5, 4), 50)
    assert plot_scene(lot, ax, show_nodes=True) is ax
    ax.plot([0, 30], [0, 20], color="red", zorder=6)  # a trajectory on top
    ax.figure.savefig(tmp_path / "traj.png")
    assert png_size(tmp_path / "traj.png") == (250, 200)


def test_linear_colours_become_srgb() -> None:
    assert to_srgb((0.0, 1.0, 0.5)) == pytest.approx((0.0, 1.0, 0.7354), abs=1e-3)
