"""The paper's two environments, built in: a narrow track and a parking lot; and both with
moving agents (``narrow_track_dynamic``, ``parking_lot_dynamic``).

Both are made by the layout builders of :mod:`cildrive.sim.layout` and
:mod:`cildrive.sim.lot_layout` (a ring road with rounded corners and a grid of cross
roads inside it) from fixed layouts written out here; the procedural generator
(:mod:`cildrive.sim.generator`) feeds the same builders with random layouts. The paper
gives each environment two numbers, and the geometry holds them exactly
(``tests/sim/test_builtin.py`` measures them back):

* ``narrow_track``: every road 7.0 m wide; the tightest curve has curvature 0.14 1/m.
* ``parking_lot``: aisles from 2.7 m to 10 m wide; corners of curvature 0.1 1/m.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from cildrive.sim.layout import Bump, Gate, RingGrid, TrackLayout, build_track
from cildrive.sim.lot_layout import CarIntrusion, EdgeIntrusion, LotLayout, build_lot
from cildrive.sim.scene import (
    DEFAULT_AGENT_COLOUR,
    DEFAULT_AGENT_HEIGHT_M,
    DEFAULT_AGENT_SIZE_M,
    Agent,
    AgentKind,
    GroundMaterial,
    ObstacleKind,
    Scene,
)

TRACK_WIDTH_M = 7.0  # the paper's narrow track
TRACK_CURVATURE_PER_M = 0.14  # its tightest curve
TRACK_MIN_RADIUS_M = 1.0 / TRACK_CURVATURE_PER_M
LOT_CORNER_CURVATURE_PER_M = 0.1  # the paper's parking lot
LOT_CORNER_RADIUS_M = 1.0 / LOT_CORNER_CURVATURE_PER_M
LOT_MIN_WIDTH_M = 2.7
LOT_MAX_WIDTH_M = 10.0


def narrow_track() -> Scene:
    """A closed 7 m track: a ring with a cross of roads inside (four T's and a crossing)."""
    r_min = TRACK_MIN_RADIUS_M
    grid = RingGrid(
        xs=(0.0, 48.0, 92.0),
        ys=(0.0, 30.0, 62.0),
        corner_radii_m=(12.0, r_min, 10.0, r_min),  # SW, SE, NE, NW
        ring_widths_m=(TRACK_WIDTH_M,),
        col_widths_m=(TRACK_WIDTH_M,),
        row_widths_m=(TRACK_WIDTH_M,),
        bumps=(
            Bump(side=0, radius_m=r_min, angle_rad=0.7),  # a tight chicane in the south
            Bump(side=2, radius_m=15.0, angle_rad=0.5),  # a gentle bulge in the north
        ),
    )
    return build_track(TrackLayout(
        name="narrow_track",
        description=(
            "The paper's narrow track: a closed single-lane loop, 7 m wide, with a cross "
            "road inside it (four T-junctions and one crossing). The tightest curves "
            "(two corners and the southern chicane) have curvature 0.14 1/m."
        ),
        grid=grid,
        road_material=GroundMaterial.ASPHALT,
        offroad=GroundMaterial.GRASS,
        n_starts=8,
    ))


def parking_lot() -> Scene:
    """A parking lot: a ring of aisles with radius-10 m corners, a grid of aisles inside,
    rows of parked cars and pillars, a 2.7 m gate and obstacles that stick into aisles."""
    grid = RingGrid(
        xs=(0.0, 30.0, 60.0, 88.0),
        ys=(0.0, 20.5, 39.5),
        corner_radii_m=(LOT_CORNER_RADIUS_M,) * 4,
        # Ring roads counter-clockwise from the south side's first junction: south
        # middle, south-east corner, north-east corner, north middle, north-west, south-west.
        ring_widths_m=(10.0, 8.0, 7.0, 6.0, 7.0, 8.0),
        col_widths_m=(6.0, 7.0),
        row_widths_m=(8.0,),
        gates=(Gate(line="row", index=1, segment=0, width_m=LOT_MIN_WIDTH_M, length_m=10.0),),
    )
    return build_lot(LotLayout(
        name="parking_lot",
        description=(
            "The paper's parking lot: aisles from 2.7 m (a short straight gate between two "
            "walls) to 10 m wide, corners of curvature 0.1 1/m, rows of parked cars and "
            "pillars; a few cars, a pillar and cones stick into the aisles, so that "
            "driving past them needs an avoidance manoeuvre."
        ),
        grid=grid,
        block_orientation=(((2, 1), "y"),),
        outer_rows=(True, False, True, False),
        occupancy=0.7,
        pillar_every=3,
        car_intrusions=(
            CarIntrusion(x=45.0, y=-6.0, depth_m=1.5),  # into the 10 m south aisle
            CarIntrusion(x=75.0, y=15.0, depth_m=1.3),  # into the 8 m middle aisle
            CarIntrusion(x=66.0, y=30.0, depth_m=1.5),  # into the 7 m column (x = 60)
            CarIntrusion(x=15.0, y=43.0, depth_m=1.5),  # into the 6-7 m north aisle
        ),
        edge_intrusions=(
            # A pillar standing 2.2 m into the 6 m north aisle from its outer side, and
            # three cones 3.3 m into the 8 m south-east aisle: both reach over the
            # centerline's car corridor, so the expert must swerve (3.8 and 4.7 m stay free).
            EdgeIntrusion(kind=ObstacleKind.PILLAR, road="ring3", at=0.5, side=-1,
                          depth_m=2.2, size_m=2.6, along_m=1.0),
            EdgeIntrusion(kind=ObstacleKind.CONE, road="ring1", at=0.3, side=1,
                          depth_m=3.3, size_m=0.45, count=3),
        ),
        seed=2019,
        road_material=GroundMaterial.ASPHALT,
        offroad=GroundMaterial.CONCRETE,
        n_starts=8,
    ))


def _agent(id: str, kind: AgentKind, path: tuple[tuple[float, float], ...], speed_mps: float,
           within_m: float, *, reverse: bool = False) -> Agent:
    """An agent of the default size and look that starts as the ego car comes this close."""
    length, width = DEFAULT_AGENT_SIZE_M[kind]
    return Agent(id=id, kind=kind, path=path, speeds_mps=(speed_mps,), start_within_m=within_m,
                 reverse=reverse, length_m=length, width_m=width,
                 height_m=DEFAULT_AGENT_HEIGHT_M[kind], colour=DEFAULT_AGENT_COLOUR[kind])


def _narrow_track_dynamic_as_in_cildrive_v2() -> Scene:
    """``narrow_track_dynamic`` as the frozen suite cildrive-v2 pinned it (stop 21, before
    the slow car ahead): the pedestrian and the crossing car only."""
    walk, drive = AgentKind.PEDESTRIAN, AgentKind.CAR
    return dataclasses.replace(
        narrow_track(), name="narrow_track_dynamic",
        description=("The narrow track with moving agents: a pedestrian crosses the southern "
                     "cross road (x = 48 m) at y = 15 m, and a car drives across the northern "
                     "one at y = 46 m, from grass to grass; each starts once the ego car is "
                     "within 15 m (the car: 18 m)."),
        agents=(_agent("walker", walk, ((42.0, 15.0), (54.0, 15.0)), 1.3, 15.0),
                _agent("crossing_car", drive, ((37.0, 46.0), (59.0, 46.0)), 2.0, 18.0)),
    )


def narrow_track_dynamic() -> Scene:
    """The narrow track with a pedestrian crossing the southern cross road, a car driving
    across the northern one, and a slow car ahead on the eastern side of the ring, each
    starting as the ego car comes near."""
    crossing = _narrow_track_dynamic_as_in_cildrive_v2()
    return dataclasses.replace(
        crossing,
        description=("The narrow track with moving agents: a pedestrian crosses the southern "
                     "cross road (x = 48 m) at y = 15 m, and a car drives across the northern "
                     "one at y = 46 m, from grass to grass; a slow car drives north at "
                     "1.5 m/s up the eastern side of the ring (x = 92 m), keeping 1.5 m to "
                     "the right of its centre line, from y = 8 m to y = 44 m, and stops "
                     "there. Each starts once the ego car is within 15 m (the crossing car: "
                     "18 m; the slow car: 20 m)."),
        agents=(*crossing.agents,
                _agent("slow_car", AgentKind.CAR, ((93.5, 8.0), (93.5, 44.0)), 1.5, 20.0)),
    )


def parking_lot_dynamic() -> Scene:
    """The parking lot with pedestrians crossing two aisles and a car backing out of an
    empty bay across an aisle into the empty bay opposite, as the ego car comes near."""
    walk = AgentKind.PEDESTRIAN
    return dataclasses.replace(
        parking_lot(), name="parking_lot_dynamic",
        description=("The parking lot with moving agents: pedestrians cross the western aisle "
                     "(x = 30 m) at y = 10 m and the eastern cross aisle (y = 20.5 m) at "
                     "x = 72 m, and a car backs out of the empty bay at (54.7, 13.9) across "
                     "the central aisle into the empty bay opposite; each starts once the ego "
                     "car is within 14 m."),
        agents=(_agent("walker_west", walk, ((25.0, 10.0), (35.0, 10.0)), 1.3, 14.0),
                _agent("walker_east", walk, ((72.5, 15.0), (72.5, 26.0)), 1.2, 14.0),
                _agent("backing_car", AgentKind.CAR, ((54.7, 13.9), (54.7, 27.0)), 1.0, 14.0,
                       reverse=True)),
    )


BUILTIN_SCENES: dict[str, Callable[[], Scene]] = {
    "narrow_track": narrow_track,
    "parking_lot": parking_lot,
    "narrow_track_dynamic": narrow_track_dynamic,
    "parking_lot_dynamic": parking_lot_dynamic,
}


# Earlier versions of built-in scenes that a frozen benchmark suite pinned, by
# ``NAME@SUITE``; not listed among the built-in scenes (cildrive.rollout.suite uses them).
FROZEN_BUILTINS: dict[str, Callable[[], Scene]] = {
    "narrow_track_dynamic@cildrive-v2": _narrow_track_dynamic_as_in_cildrive_v2,
}


def builtin_scene(name: str) -> Scene:
    """A built-in scene by name."""
    try:
        make = BUILTIN_SCENES[name]
    except KeyError:
        raise KeyError(
            f"no built-in scene {name!r}; the built-in scenes are: {', '.join(BUILTIN_SCENES)}"
        ) from None
    return make()


__all__ = [
    "BUILTIN_SCENES",
    "FROZEN_BUILTINS",
    "LOT_CORNER_CURVATURE_PER_M",
    "LOT_MAX_WIDTH_M",
    "LOT_MIN_WIDTH_M",
    "TRACK_CURVATURE_PER_M",
    "TRACK_WIDTH_M",
    "builtin_scene",
    "narrow_track",
    "narrow_track_dynamic",
    "parking_lot",
    "parking_lot_dynamic",
]
