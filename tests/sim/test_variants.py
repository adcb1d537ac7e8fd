"""Scene variants: re-dressed materials and added obstacles (seeded, passable, away from
intersection zones and start poses)."""

from __future__ import annotations

import pytest
from shapely.geometry import Point

from cildrive.sim import measure
from cildrive.sim.builtin import builtin_scene
from cildrive.sim.scene import GroundMaterial, Scene
from cildrive.sim.scene_io import scene_to_yaml
from cildrive.sim.variants import (
    MIN_GAP_M,
    START_MARGIN_M,
    ZONE_MARGIN_M,
    add_obstacles,
    redress,
)


@pytest.fixture(scope="module")
def track() -> Scene:
    return builtin_scene("narrow_track")


@pytest.fixture(scope="module")
def dense(track: Scene) -> Scene:
    return add_obstacles(track, 1, name="t_dense", per_100m=4.0)


def test_redress_changes_materials_only(track: Scene) -> None:
    out = redress(track, road=GroundMaterial.CONCRETE, offroad=GroundMaterial.ASPHALT,
                  name="t2")
    assert out.name == "t2" and out.ground.offroad is GroundMaterial.ASPHALT
    assert {r.material for r in out.roads} == {GroundMaterial.CONCRETE}
    assert out.drivable.symmetric_difference(track.drivable).area < 1e-6
    assert out.starts == track.starts and out.obstacles == track.obstacles


def test_add_obstacles_is_seeded(track: Scene, dense: Scene) -> None:
    assert scene_to_yaml(add_obstacles(track, 1, name="t_dense", per_100m=4.0)) == \
        scene_to_yaml(dense)
    other = add_obstacles(track, 2, name="t_dense", per_100m=4.0)
    assert scene_to_yaml(other) != scene_to_yaml(dense)


def test_added_obstacles_stand_into_roads_and_leave_a_gap(track: Scene, dense: Scene) -> None:
    added = dense.obstacles[len(track.obstacles):]
    assert len(added) >= 5
    assert {o.kind.value for o in added} >= {"parked_car", "pillar"}
    inner = dense.drivable.buffer(-0.5)
    for o in added:
        assert o.footprint.intersects(inner), f"{o.id} does not stand in a road"
        assert measure.free_width_past(dense, o.id) >= MIN_GAP_M - 0.05, o.id


def test_added_obstacles_avoid_zones_and_starts(track: Scene, dense: Scene) -> None:
    for o in dense.obstacles[len(track.obstacles):]:
        for z in dense.intersections:
            assert o.footprint.distance(z.shape) >= ZONE_MARGIN_M - 1e-6, (o.id, z.id)
        for s in dense.starts:
            d = o.footprint.distance(Point(s.pose.x, s.pose.y))
            assert d >= START_MARGIN_M - 1e-6, (o.id, s.id)
