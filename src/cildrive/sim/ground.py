"""The ground texture the camera draws, built once from a :class:`~cildrive.sim.scene.Scene`.

:func:`ground_image`: the ground seen from above, one texel per ``texel_m``, covering the
scene bounds plus a margin. Layers from the bottom: the off-road material, ground
patches, the drivable area in its road materials, painted markings (2 x 2 supersampled),
with a subtle per-material noise that fades out towards the border (so that the clamped
edge continues as plain ground). Colours are stored display-encoded (``sqrt`` of linear,
see :func:`encode`); the alpha channel holds a second, zero-mean noise layer that an
:class:`~cildrive.sim.camera.Appearance` can mix in per camera. Plain numpy arrays, no
OpenGL: :mod:`cildrive.sim.camera` uploads them.

Units: metres, world frame x east, y north. Colours: linear RGB in [0, 1].
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import shapely
from PIL import Image, ImageDraw
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.ops import substring

from cildrive.sim.scene import GroundMaterial, Scene

log = logging.getLogger(__name__)

# albedo (linear RGB), fine grain amplitude, blotch amplitude; the renderer's look of
# each material under the default light.
MATERIALS: dict[GroundMaterial, tuple[tuple[float, float, float], float, float]] = {
    GroundMaterial.ASPHALT: ((0.095, 0.095, 0.10), 0.10, 0.12),
    GroundMaterial.CONCRETE: ((0.36, 0.35, 0.32), 0.06, 0.10),
    GroundMaterial.GRASS: ((0.07, 0.17, 0.035), 0.16, 0.30),
    GroundMaterial.GRAVEL: ((0.28, 0.26, 0.23), 0.30, 0.10),
    GroundMaterial.DIRT: ((0.24, 0.16, 0.09), 0.12, 0.22),
}
MATERIAL_ORDER = tuple(GroundMaterial)
MAX_GROUND_TEXELS = 1 << 25  # beyond this the texel grows (a warning says so): 128 MiB RGBA
MAX_GROUND_SIDE = 16384  # the largest texture side OpenGL guarantees on llvmpipe
EDGE_FADE_M = 6.0  # noise fades out towards the texture border, so clamping shows plain ground
STRIP_ROWS = 512  # rows composed at a time, to bound memory on large scenes


def encode(linear: np.ndarray) -> np.ndarray:
    """Linear RGB to the display encoding the renderer writes (a gamma of 2)."""
    return np.sqrt(np.clip(linear, 0.0, 1.0))


@dataclass(frozen=True)
class GroundImage:
    """The top-down ground texture: row 0 lies along y = ``origin_xy_m[1]`` (south)."""

    rgba: np.ndarray  # (rows, cols, 4) uint8: encoded RGB, alpha = 0.5 + noise / 2
    origin_xy_m: tuple[float, float]  # world position of the texture's south-west corner
    texel_m: float

    @property
    def size_m(self) -> tuple[float, float]:
        rows, cols = self.rgba.shape[:2]
        return cols * self.texel_m, rows * self.texel_m


def ground_image(
    scene: Scene, *, texel_m: float, margin_m: float, seed: int
) -> GroundImage:
    """Rasterise the scene's ground at ``texel_m`` (grown if the texture would be too big)."""
    xmin, ymin, xmax, ymax = scene.bounds
    x0, y0 = xmin - margin_m, ymin - margin_m
    w_m, h_m = xmax - xmin + 2 * margin_m, ymax - ymin + 2 * margin_m
    texel = texel_m
    grow = max(math.sqrt(w_m * h_m / texel**2 / MAX_GROUND_TEXELS),
               max(w_m, h_m) / texel / MAX_GROUND_SIDE)
    if grow > 1.0:
        texel = texel_m * grow * 1.001
        log.warning("scene %r: ground texel grown from %.3f m to %.3f m to fit the texture "
                    "limits", scene.name, texel_m, texel)
    cols, rows = math.ceil(w_m / texel), math.ceil(h_m / texel)
    to_px = _PixelMap(x0, y0, texel)
    materials = _material_map(scene, rows, cols, to_px)
    rng = np.random.default_rng(seed)
    noises = [_noise_grid(rng, rows, cols, texel, scale_m) for scale_m in (0.9, 3.0, 11.0)]
    ramp_x = np.minimum(np.arange(cols), np.arange(cols)[::-1]) * (texel / EDGE_FADE_M)
    fade_x = np.clip(ramp_x, 0.0, 1.0).astype(np.float32)
    table = np.array([(*MATERIALS[m][0], *MATERIALS[m][1:]) for m in MATERIAL_ORDER], np.float32)
    marks = _marking_layers(scene)
    rgba = np.empty((rows, cols, 4), dtype=np.uint8)
    for r0 in range(0, rows, STRIP_ROWS):  # per channel, as (rows, cols, 3) gathers are slow
        r1 = min(rows, r0 + STRIP_ROWS)
        ry = np.arange(r0, r1)
        ramp_y = np.minimum(ry, rows - 1 - ry) * (texel / EDGE_FADE_M)
        fade = np.minimum(np.clip(ramp_y, 0, 1).astype(np.float32)[:, None], fade_x[None, :])
        mat = materials[r0:r1]
        grain = rng.random((r1 - r0, cols), dtype=np.float32) * 2.0 - 1.0
        fine, mid, coarse = (_noise_eval(noise, r0, r1, cols) for noise in noises)
        blotch = 0.6 * coarse + 0.4 * mid
        gain = 1.0 + fade * (grain * table[:, 3][mat] + blotch * table[:, 4][mat])
        covers = [(colour, _coverage(polys, r0, r1, cols, to_px)) for colour, polys in marks]
        for ch in range(3):
            lin = table[:, ch][mat] * gain
            for colour, cover in covers:
                lin += cover * (colour[ch] * (1.0 + 0.04 * grain) - lin)
            rgba[r0:r1, :, ch] = _to_byte(encode(lin))
        extra = 0.5 + 0.5 * fade * np.clip(0.5 * grain + 0.8 * fine + 0.6 * mid, -1.0, 1.0)
        rgba[r0:r1, :, 3] = _to_byte(extra)
    return GroundImage(rgba=rgba, origin_xy_m=(x0, y0), texel_m=texel)


def _to_byte(unit: np.ndarray) -> np.ndarray:
    """[0, 1] to uint8, rounded."""
    return (unit * 255.0 + 0.5).astype(np.uint8)


@dataclass(frozen=True)
class _PixelMap:
    """World metres to PIL pixel coordinates (PIL samples pixel centres at integers)."""

    x0: float
    y0: float
    texel_m: float

    def __call__(self, xy: np.ndarray, scale: int = 1, row0: int = 0) -> list[tuple]:
        px = (np.asarray(xy, np.float64) - (self.x0, self.y0)) * (scale / self.texel_m) - 0.5
        px[:, 1] -= row0 * scale
        return [tuple(p) for p in px]


def _material_map(scene: Scene, rows: int, cols: int, to_px: _PixelMap) -> np.ndarray:
    """Material index per texel: off-road, then patches, then the drivable area's roads."""
    index = {m: i for i, m in enumerate(MATERIAL_ORDER)}
    img = Image.new("L", (cols, rows), index[scene.ground.offroad])
    draw = ImageDraw.Draw(img)
    for material, points in scene.ground.patches:
        draw.polygon(to_px(np.asarray(points)), fill=index[material])
    out = np.asarray(img).copy()
    base = GroundMaterial.ASPHALT
    out[_mask(scene.drivable, rows, cols, to_px)] = index[base]
    for road in scene.roads:
        if road.material is not base:
            corridor = LineString(scene.centerlines[road.id]).buffer(
                road.width_m / 2.0, cap_style="flat").intersection(scene.drivable)
            out[_mask(corridor, rows, cols, to_px)] = index[road.material]
    return out


def _mask(geom: BaseGeometry, rows: int, cols: int, to_px: _PixelMap) -> np.ndarray:
    """Texels inside a (multi)polygon, holes and islands in holes included."""
    img = Image.new("L", (cols, rows), 0)
    draw = ImageDraw.Draw(img)
    polys = sorted(_polygons(geom), key=lambda p: -p.area)  # containers before islands
    for poly in polys:
        draw.polygon(to_px(np.asarray(poly.exterior.coords)), fill=255)
        for hole in poly.interiors:
            draw.polygon(to_px(np.asarray(hole.coords)), fill=0)
    return np.asarray(img) > 0


def _polygons(geom: BaseGeometry) -> list[Polygon]:
    return [g for g in shapely.get_parts(geom) if isinstance(g, Polygon) and not g.is_empty]


def _noise_grid(rng: np.random.Generator, rows: int, cols: int, texel_m: float,
                scale_m: float) -> tuple[Image.Image, float]:
    """A random lattice for value noise with features of about ``scale_m``."""
    step = max(scale_m / texel_m, 1.0)  # texels per lattice cell
    grid = rng.random((int(rows / step) + 3, int(cols / step) + 3), dtype=np.float32) * 2 - 1
    return Image.fromarray(grid, mode="F"), step


def _noise_eval(noise: tuple[Image.Image, float], r0: int, r1: int, cols: int) -> np.ndarray:
    """Smooth value noise, about [-1, 1], on texture rows r0..r1 (the lattice, resampled)."""
    grid, step = noise
    box = (0.0, r0 / step, cols / step, r1 / step)
    return np.asarray(grid.resize((cols, r1 - r0), Image.Resampling.BICUBIC, box=box))


def _marking_layers(scene: Scene) -> list[tuple[tuple[float, float, float], list[np.ndarray]]]:
    """Markings grouped by colour, each as a list of quads and joint discs (K, 2) in metres."""
    layers: dict[tuple[float, float, float], list[np.ndarray]] = {}
    for marking in scene.markings:
        pts = np.asarray(marking.points, np.float64)
        pieces = _dashes(pts, marking.dash_m) if marking.dash_m else [pts]
        r, g, b = marking.colour  # a tuple already; unpacked so the key is typed as RGB
        out = layers.setdefault((r, g, b), [])
        for piece in pieces:
            out.extend(_stroke(piece, marking.width_m))
    return list(layers.items())


def _dashes(pts: np.ndarray, dash_m: tuple[float, float]) -> list[np.ndarray]:
    """Cut a polyline into its painted pieces for an (on, off) dash pattern."""
    line = LineString(pts)
    on, off = dash_m
    pieces = []
    s = 0.0
    while s < line.length:
        piece = substring(line, s, min(s + on, line.length))
        if isinstance(piece, LineString) and piece.length > 0:
            pieces.append(np.asarray(piece.coords))
        s += on + off
    return pieces


def _stroke(pts: np.ndarray, width_m: float) -> list[np.ndarray]:
    """A polyline of a width as one quad per segment plus a disc at each inner joint."""
    half = 0.5 * width_m
    d = np.diff(pts, axis=0)
    length = np.linalg.norm(d, axis=1)
    keep = length > 1e-9
    a, b, d, length = pts[:-1][keep], pts[1:][keep], d[keep], length[keep]
    n = np.stack([-d[:, 1], d[:, 0]], axis=1) / length[:, None] * half
    quads = np.stack([a + n, b + n, b - n, a - n], axis=1)
    t = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
    disc = np.stack([np.cos(t), np.sin(t)], axis=1) * half
    return [*quads, *[p + disc for p in pts[1:-1]]]


def _coverage(polys: list[np.ndarray], r0: int, r1: int, cols: int, to_px: _PixelMap) -> np.ndarray:
    """Fraction of each texel of rows r0..r1 covered by the polygons (2 x 2 supersampled)."""
    s = 2
    img = Image.new("L", (cols * s, (r1 - r0) * s), 0)
    draw = ImageDraw.Draw(img)
    lo, hi = (r0 - 2) * to_px.texel_m + to_px.y0, (r1 + 2) * to_px.texel_m + to_px.y0
    for poly in polys:
        if poly[:, 1].max() >= lo and poly[:, 1].min() <= hi:
            draw.polygon(to_px(poly, scale=s, row0=r0), fill=255)
    return np.asarray(img.reduce(s), dtype=np.float32) * (1.0 / 255.0)
