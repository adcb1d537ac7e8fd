"""Random scene layouts: narrow tracks and parking lots drawn from one seeded generator.

:func:`generate_scene` draws a random layout (:func:`random_track_layout` or
:func:`random_lot_layout`) and builds it with the layout builders of
:mod:`cildrive.sim.layout` and :mod:`cildrive.sim.lot_layout`; the same seed gives the
same scene.

**Scene specs.** Wherever a scene is named (``--scene``, ``collect``'s scene list), the
text ``generated:KIND:SEED`` names the scene :func:`generate_scene` draws, and
``generated:KIND:SEED:any-materials`` that scene redressed in a pair of materials drawn
from the same seed (:func:`cildrive.sim.variants.remix_materials`); a further ``:agents``
adds pedestrians and a car crossing its roads (:func:`cildrive.sim.variants.add_agents`,
the same seed). :func:`expand_range` turns ``KIND:A-B`` (``collect --generated``) into
the specs of seeds A to B.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from cildrive.core.errors import SceneError
from cildrive.sim.layout import WHITE, YELLOW, Bump, Gate, RingGrid, TrackLayout, build_track
from cildrive.sim.lot_layout import (
    CAR_PALETTE,
    CarIntrusion,
    EdgeIntrusion,
    LotLayout,
    build_lot,
)
from cildrive.sim.scene import GroundMaterial, ObstacleKind, Scene
from cildrive.sim.variants import add_agents, remix_materials

log = logging.getLogger(__name__)

TRACK_MAX_CURVATURE_PER_M = 0.14  # generated tracks curve no tighter than the paper's
LOT_MAX_CURVATURE_PER_M = 0.1  # generated lot corners likewise
LOT_WIDTH_RANGE_M = (2.7, 10.0)
# Generator seeds reserved for testing: the benchmark's unseen layouts
# (cildrive.rollout.suite) come from here; no recipe, demo or example trains on it.
TEST_GENERATOR_SEEDS = range(1_000_000, 1_001_000)
# ... and seeds reserved for validation (choosing recipes and settings): the validation
# suite's unseen layouts (cildrive-v1-val) come from here; nothing trains on it either.
VALIDATION_GENERATOR_SEEDS = range(900_000, 901_000)
RESERVED_GENERATOR_SEEDS = (VALIDATION_GENERATOR_SEEDS, TEST_GENERATOR_SEEDS)
_T = TypeVar("_T")


def _pick(rng: np.random.Generator, options: tuple[_T, ...]) -> _T:
    return options[int(rng.integers(len(options)))]


def _spread(rng: np.random.Generator, lo: float, hi: float, k: int) -> list[float]:
    """``k`` increasing positions in (lo, hi), one in the middle part of each of k bins."""
    if k == 0:
        return []
    size = (hi - lo) / k
    return [float(lo + size * (i + rng.uniform(0.35, 0.65))) for i in range(k)]


def random_track_layout(
    rng: np.random.Generator, seed: int, *, width_m: float | None = None, n_starts: int = 8
) -> TrackLayout:
    """A random narrow track: 6-8 m wide, curvature at most 0.14 1/m, 1-3 cross roads."""
    w = float(width_m) if width_m is not None else round(float(rng.uniform(6.0, 8.0)), 1)
    r_min = 1.0 / TRACK_MAX_CURVATURE_PER_M
    radii = [float(rng.uniform(r_min, 18.0)) for _ in range(4)]
    radii[int(rng.integers(4))] = r_min  # the tightest corner is as tight as the paper's
    n_cols, n_rows = _pick(rng, ((1, 0), (0, 1), (1, 1), (2, 0), (0, 2), (2, 1), (1, 2)))
    block = 2.0 * w + 14.0  # the least distance between parallel roads
    width = max(float(rng.uniform(60.0, 120.0)), (n_cols + 1) * block + 2 * max(radii))
    height = max(float(rng.uniform(45.0, 90.0)), (n_rows + 1) * block + 2 * max(radii))
    margin_x = max(radii) + w / 2.0 + 2.0
    xs = [0.0, *_spread(rng, margin_x, width - margin_x, n_cols), width]
    ys = [0.0, *_spread(rng, margin_x, height - margin_x, n_rows), height]
    bumps = tuple(
        Bump(side=side, radius_m=float(rng.uniform(r_min, 20.0)),
             angle_rad=float(rng.uniform(0.3, 0.8)))
        for side in range(4) if rng.random() < 0.5
    )
    offroad = _pick(rng, (GroundMaterial.GRASS, GroundMaterial.GRAVEL, GroundMaterial.DIRT))
    road = _pick(rng, (GroundMaterial.ASPHALT, GroundMaterial.ASPHALT, GroundMaterial.CONCRETE))
    return TrackLayout(
        name=f"narrow_track_seed{seed}",
        description=f"A generated narrow track (seed {seed}), {w} m wide.",
        grid=RingGrid(xs=tuple(xs), ys=tuple(ys), corner_radii_m=tuple(radii),  # type: ignore[arg-type]
                      ring_widths_m=(w,), col_widths_m=(w,), row_widths_m=(w,), bumps=bumps,
                      drop_unfit_bumps=True),
        road_material=road, offroad=offroad,
        edge_colour=_pick(rng, (WHITE, YELLOW)),
        edge_dash_m=_pick(rng, (None, None, (3.0, 3.0))),
        n_starts=n_starts,
    )


def random_lot_layout(
    rng: np.random.Generator, seed: int, *, n_starts: int = 8, occupancy: float | None = None
) -> LotLayout:
    """A random parking lot: a 3-5 by 3-4 grid of aisles 6-10 m wide, corners of
    curvature at most 0.1 1/m, often a narrow gate (2.7-3.5 m), bays, cars, pillars and
    obstacles that stick into the aisles."""
    n, m = int(rng.integers(3, 6)), int(rng.integers(3, 5))
    radius = float(rng.uniform(1.0 / LOT_MAX_CURVATURE_PER_M, 14.0))
    depth, bay_w = 5.0, round(float(rng.uniform(2.4, 2.7)), 2)
    n_ring = 2 * (n - 2) + 2 * (m - 2)
    ring_w = [round(float(rng.uniform(6.0, 10.0)), 1) for _ in range(n_ring)]
    col_w = [round(float(rng.uniform(6.0, 8.0)), 1) for _ in range(n - 2)]
    row_w = [round(float(rng.uniform(6.0, 10.0)), 1) for _ in range(m - 2)]
    wmax = max(ring_w + col_w + row_w)
    ys = [0.0]
    for j in range(m - 1):
        strip = 2 * depth + float(rng.uniform(0.8, 3.0)) if rng.random() < 0.8 else (
            depth + float(rng.uniform(1.0, 3.0)))
        gap = max(strip + wmax, radius + wmax + 2.0 if j in (0, m - 2) else 0.0)
        ys.append(ys[-1] + gap)
    xs = [0.0]
    for i in range(n - 1):
        gap = float(rng.uniform(24.0, 40.0))
        if i in (0, n - 2):
            gap = max(gap, radius + wmax + 2.0)
        xs.append(xs[-1] + gap)
    gates = []
    if rng.random() < 0.7:
        line = "row" if rng.random() < 0.6 else "col"
        index = int(rng.integers(1, (m if line == "row" else n) - 1))
        segs = (n if line == "row" else m) - 1
        segment = int(rng.integers(segs))
        pos = xs if line == "row" else ys
        length = pos[segment + 1] - pos[segment]
        gate_len = min(float(rng.uniform(6.0, 10.0)), length - 2 * (wmax / 2 + 3.5))
        if gate_len >= 5.0:
            gates.append(Gate(line=line, index=index, segment=segment, length_m=gate_len,
                              width_m=round(float(rng.uniform(2.7, 3.5)), 2)))
    orientation = tuple(((i, j), "y") for i in range(n - 1) for j in range(m - 1)
                        if rng.random() < 0.3)
    extent = (xs[-1], ys[-1])
    cars = tuple(CarIntrusion(x=float(rng.uniform(0, extent[0])),
                              y=float(rng.uniform(0, extent[1])),
                              depth_m=float(rng.uniform(1.0, 1.5)))
                 for _ in range(int(rng.integers(2, 5))))
    ring_ids = [f"ring{k}" for k in range(n_ring)]
    edges = tuple(
        EdgeIntrusion(kind=kind, road=_pick(rng, tuple(ring_ids)), at=float(rng.uniform(0.2, 0.8)),
                      side=int(_pick(rng, (1, -1))), depth_m=float(rng.uniform(0.8, 2.2)),
                      size_m=size, along_m=along, count=count)
        for kind, size, along, count in [
            _pick(rng, ((ObstacleKind.PILLAR, 1.2, 0.9, 1), (ObstacleKind.CONE, 0.45, None, 3),
                        (ObstacleKind.CONE, 0.45, None, 2)))
            for _ in range(int(rng.integers(1, 3)))
        ]
    )
    road, offroad = _pick(rng, (
        (GroundMaterial.ASPHALT, GroundMaterial.CONCRETE),
        (GroundMaterial.CONCRETE, GroundMaterial.ASPHALT),
        (GroundMaterial.ASPHALT, GroundMaterial.GRAVEL),
        (GroundMaterial.CONCRETE, GroundMaterial.GRAVEL),
    ))
    palette = list(CAR_PALETTE)
    order = rng.permutation(len(palette))[: int(rng.integers(3, len(palette) + 1))]
    return LotLayout(
        name=f"parking_lot_seed{seed}",
        description=f"A generated parking lot (seed {seed}): {n} by {m} aisles.",
        grid=RingGrid(xs=tuple(xs), ys=tuple(ys), corner_radii_m=(radius,) * 4,
                      ring_widths_m=tuple(ring_w), col_widths_m=tuple(col_w),
                      row_widths_m=tuple(row_w), gates=tuple(gates)),
        bay_width_m=bay_w, bay_depth_m=depth, block_orientation=orientation,
        outer_rows=tuple(bool(rng.random() < 0.6) for _ in range(4)),  # type: ignore[arg-type]
        occupancy=float(occupancy if occupancy is not None else rng.uniform(0.4, 0.9)),
        pillar_every=int(_pick(rng, (0, 2, 3, 4))),
        car_intrusions=cars, edge_intrusions=edges,
        seed=int(rng.integers(2**31)),
        road_material=road, offroad=offroad,
        bay_line_colour=_pick(rng, (WHITE, YELLOW)),
        edge_colour=_pick(rng, (YELLOW, WHITE, (0.9, 0.3, 0.02))),
        car_colours=tuple(palette[k] for k in order),
        n_starts=n_starts, strict=False,
    )


KINDS: dict[str, tuple[Callable, Callable[..., Scene]]] = {
    "narrow_track": (random_track_layout, build_track),
    "parking_lot": (random_lot_layout, build_lot),
}


def generate_scene(kind: str, seed: int, **options: Any) -> Scene:
    """A random scene of ``kind`` ("narrow_track" or "parking_lot") from ``seed``.

    All randomness comes from ``numpy.random.default_rng(seed)``: the same seed gives an
    identical scene. Options go to the layout function (``random_track_layout`` takes
    ``width_m`` and ``n_starts``; ``random_lot_layout`` takes ``n_starts`` and
    ``occupancy``). A layout that fails the validity checks is drawn again from the same
    generator, so this stays deterministic.
    """
    if kind not in KINDS:
        raise SceneError(f"unknown scene kind {kind!r}; the kinds are: {', '.join(KINDS)}")
    draw, build = KINDS[kind]
    rng = np.random.default_rng(seed)
    problem = None
    for _ in range(20):
        try:
            layout = draw(rng, seed, **options)
        except TypeError as exc:
            raise SceneError(f"bad option for {kind}: {exc}") from None
        try:
            return build(layout)
        except SceneError as exc:
            problem = exc
            log.debug("seed %d: layout rejected: %s", seed, exc)
    raise SceneError(f"no valid {kind} found for seed {seed}: {problem}")


# ------------------------------------------------------------------------------ specs
GENERATED_PREFIX = "generated:"
ANY_MATERIALS = "any-materials"
AGENTS = "agents"
MAX_RANGE_SCENES = 100_000  # one --generated range at most
_RANGE = re.compile(r"^(?P<kind>[a-z_]+):(?P<a>\d+)(?:-(?P<b>\d+))?$")


@dataclass(frozen=True)
class GeneratedSpec:
    """A generated scene by name: ``generated:KIND:SEED[:any-materials][:agents]``."""

    kind: str
    seed: int
    any_materials: bool = False
    agents: bool = False  # pedestrians and a car crossing its roads (variants.add_agents)

    @property
    def text(self) -> str:
        tail = f":{ANY_MATERIALS}" if self.any_materials else ""
        tail += f":{AGENTS}" if self.agents else ""
        return f"{GENERATED_PREFIX}{self.kind}:{self.seed}{tail}"

    def build(self) -> Scene:
        scene = generate_scene(self.kind, self.seed)
        scene = remix_materials(scene, self.seed) if self.any_materials else scene
        return add_agents(scene, self.seed, name=scene.name) if self.agents else scene


def is_generated_spec(text: str) -> bool:
    return text.startswith(GENERATED_PREFIX)


def parse_spec(text: str) -> GeneratedSpec:
    """The spec ``generated:KIND:SEED[:any-materials][:agents]``; SceneError naming it if
    malformed."""
    parts = text[len(GENERATED_PREFIX):].split(":") if is_generated_spec(text) else []
    usage = (f"expected generated:KIND:SEED, optionally followed by :{ANY_MATERIALS} "
             f"and/or :{AGENTS} in that order")
    flags = parts[2:]
    if len(parts) < 2 or flags not in ([], [ANY_MATERIALS], [AGENTS], [ANY_MATERIALS, AGENTS]):
        raise SceneError(f"not a generated-scene spec ({usage})", file=text)
    kind, seed_text = parts[0], parts[1]
    if kind not in KINDS:
        raise SceneError(f"unknown scene kind {kind!r}; the kinds are: {', '.join(KINDS)}",
                         file=text)
    if not seed_text.isdigit():
        raise SceneError(f"the seed must be a non-negative integer, got {seed_text!r} "
                         f"({usage})", file=text)
    return GeneratedSpec(kind, int(seed_text), ANY_MATERIALS in flags, AGENTS in flags)


def expand_range(text: str, *, any_materials: bool = False) -> list[GeneratedSpec]:
    """``KIND:A-B`` (seeds A to B, both included) or ``KIND:A`` as specs, in seed order."""
    m = _RANGE.match(text)
    if m is None:
        raise SceneError(f"--generated: expected KIND:A-B (for example parking_lot:0-199) "
                         f"or KIND:SEED, got {text!r}")
    kind = m["kind"]
    if kind not in KINDS:
        raise SceneError(f"--generated {text}: unknown scene kind {kind!r}; the kinds are: "
                         f"{', '.join(KINDS)}")
    a = int(m["a"])
    b = int(m["b"]) if m["b"] is not None else a
    if b < a:
        raise SceneError(f"--generated {text}: the range ends before it starts")
    if b - a + 1 > MAX_RANGE_SCENES:
        raise SceneError(f"--generated {text}: at most {MAX_RANGE_SCENES} scenes per range")
    return [GeneratedSpec(kind, seed, any_materials) for seed in range(a, b + 1)]
