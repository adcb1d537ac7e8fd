"""The procedural generator: deterministic per seed, varied across seeds, always valid."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cildrive.core.errors import SceneError
from cildrive.sim import measure
from cildrive.sim.generator import generate_scene
from cildrive.sim.layout import Bump, RingGrid, TrackLayout, build_track
from cildrive.sim.scene import ObstacleKind
from cildrive.sim.scene_io import dump_scene, load_scene, scene_to_dict

KINDS = ("narrow_track", "parking_lot")
SEEDS = (0, 1, 2, 7)


@pytest.mark.parametrize("kind", KINDS)
def test_same_seed_same_scene(kind: str) -> None:
    a, b = generate_scene(kind, 7), generate_scene(kind, 7)
    assert a == b
    assert scene_to_dict(a) == scene_to_dict(b)
    assert a.name == f"{kind}_seed7"


def _layout_key(scene) -> tuple:
    return (len(scene.nodes), tuple((round(n.x, 3), round(n.y, 3)) for n in scene.nodes),
            tuple(r.width_m for r in scene.roads))


def _materials(scene) -> tuple:
    return (scene.ground.offroad, tuple(sorted({r.material for r in scene.roads})),
            tuple(sorted({m.colour for m in scene.markings})))


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_different_seeds_differ(kind: str) -> None:
    scenes = [generate_scene(kind, s) for s in range(6)]
    layouts = {_layout_key(s) for s in scenes}
    assert len(layouts) == len(scenes)  # every seed its own layout
    assert len({_materials(s) for s in scenes}) >= 3
    if kind == "parking_lot":
        placements = {tuple((round(o.pose.x, 2), round(o.pose.y, 2)) for o in s.obstacles)
                      for s in scenes}
        assert len(placements) == len(scenes)
        assert len({len(s.intersections) for s in scenes}) >= 2


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_tracks_are_valid(seed: int) -> None:
    scene = generate_scene("narrow_track", seed)
    assert measure.scene_problems(scene) == []
    assert min(scene.node_degree.values()) >= 2
    assert max(measure.max_curvature(scene).values()) <= 0.14 * (1 + 1e-6)
    width = scene.roads[0].width_m
    assert 6.0 <= width <= 8.0
    for road_id, widths in measure.road_width_samples(scene).items():
        assert np.all(np.abs(widths - width) <= 0.05), road_id
    assert {"straight", "left", "right"} <= measure.turn_kinds(scene)
    assert len(scene.starts) >= 4


@pytest.mark.parametrize("seed", SEEDS)
def test_generated_lots_are_valid(seed: int) -> None:
    scene = generate_scene("parking_lot", seed)
    assert measure.scene_problems(scene) == []
    assert len(scene.intersections) >= 4
    assert max(measure.max_curvature(scene).values()) <= 0.1 * (1 + 1e-6)
    for road_id, widths in measure.road_width_samples(scene, step_m=0.5).items():
        assert np.all((widths >= 2.7 - 0.05) & (widths <= 10.0 + 0.05)), road_id
    intruding = set(measure.intruding_obstacles(scene))
    assert intruding == {o.id for o in scene.obstacles if o.id.startswith("intruding_")}
    for obs_id in intruding:
        assert measure.free_width_past(scene, obs_id) >= measure.MIN_FREE_WIDTH_M
    assert any(o.kind is ObstacleKind.PARKED_CAR for o in scene.obstacles)
    assert len(scene.starts) >= 4


def test_generated_scene_round_trips_through_yaml(tmp_path: Path) -> None:
    scene = generate_scene("parking_lot", 3)
    path = dump_scene(scene, tmp_path / "lot.yaml")
    assert load_scene(str(path)) == scene


def test_options_and_errors() -> None:
    assert generate_scene("narrow_track", 1, width_m=6.5).roads[0].width_m == 6.5
    with pytest.raises(SceneError, match="unknown scene kind"):
        generate_scene("racetrack", 1)
    with pytest.raises(SceneError, match="bad option"):
        generate_scene("narrow_track", 1, lanes=2)


def test_track_builder_closes_the_ring_exactly() -> None:
    r = 1 / 0.14
    scene = build_track(TrackLayout(name="t", grid=RingGrid(
        xs=(0.0, 40.0, 80.0), ys=(0.0, 50.0), corner_radii_m=(r, r, r, r),
        ring_widths_m=(7.0,), bumps=(Bump(side=2, radius_m=12.0, angle_rad=0.5),))))
    for road in scene.roads:
        end = scene.node_by_id[road.end]
        assert math.dist(scene.centerlines[road.id][-1], (end.x, end.y)) < 1e-9
    assert len(measure.junction_nodes(scene)) == 2
    with pytest.raises(SceneError, match="does not fit"):
        build_track(TrackLayout(name="t", grid=RingGrid(
            xs=(0.0, 20.0, 40.0), ys=(0.0, 30.0), corner_radii_m=(r, r, r, r),
            ring_widths_m=(7.0,), bumps=(Bump(side=2, radius_m=20.0, angle_rad=0.8),))))


@pytest.mark.parametrize("seed", [3, 4, 11])
def test_no_intruding_obstacle_right_ahead_of_a_start(seed: int) -> None:

    import shapely

    from cildrive.sim.layout import START_CLEAR_AHEAD_M
    from cildrive.sim.measure import car_footprint

    scene = generate_scene("parking_lot", seed)
    intruders = [o.footprint for o in scene.obstacles if o.footprint.intersects(scene.drivable)]
    assert intruders
    for s in scene.starts:
        fp = car_footprint(s.pose)
        ahead = shapely.affinity.translate(fp, START_CLEAR_AHEAD_M * math.cos(s.pose.yaw),
                                           START_CLEAR_AHEAD_M * math.sin(s.pose.yaw))
        lane = shapely.union_all([fp, ahead]).convex_hull
        assert not any(lane.intersects(o) for o in intruders), s.id
