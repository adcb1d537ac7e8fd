"""The built-in scenes hold the paper's numbers, measured back from their geometry."""

from __future__ import annotations

import math
from importlib import resources

import numpy as np
import pytest
from shapely.geometry import LineString, Point

from cildrive.sim import measure
from cildrive.sim.builtin import BUILTIN_SCENES, builtin_scene, narrow_track, parking_lot
from cildrive.sim.layout import JUNCTION_ZONE_MARGIN_M
from cildrive.sim.scene import ObstacleKind, Scene
from cildrive.sim.scene_io import load_scene

TOL_WIDTH_M = 0.05
TOL_CURVATURE = 0.02  # relative


def shipped_yaml(name: str) -> str:
    return str(resources.files("cildrive.sim").joinpath("scenes", f"{name}.yaml"))


@pytest.fixture(scope="module")
def track() -> Scene:
    # Measured from the loaded file, as a user gets it; test_yaml_matches_builder ties
    # the file to the builder.
    return load_scene(shipped_yaml("narrow_track"))


@pytest.fixture(scope="module")
def lot() -> Scene:
    return load_scene(shipped_yaml("parking_lot"))


@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_yaml_matches_builder(name: str) -> None:
    # If this fails after a change to a builder: cildrive scene export NAME -o FILE --force
    assert load_scene(shipped_yaml(name)) == BUILTIN_SCENES[name]()


@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_builders_are_deterministic(name: str) -> None:
    assert BUILTIN_SCENES[name]() == BUILTIN_SCENES[name]()


def test_unknown_builtin_lists_the_names() -> None:
    with pytest.raises(KeyError, match="narrow_track, parking_lot"):
        builtin_scene("racetrack")
    assert builtin_scene("narrow_track") == narrow_track()


# ---------------------------------------------------------------------- narrow track
def test_track_is_7m_wide_everywhere(track: Scene) -> None:
    samples = measure.road_width_samples(track, step_m=0.5)
    for road_id, widths in samples.items():
        assert widths.size >= 5, road_id
        assert np.all(np.abs(widths - 7.0) <= TOL_WIDTH_M), (road_id, widths.min(), widths.max())


def test_track_tightest_curve_is_0_14(track: Scene) -> None:
    kappa = measure.max_curvature(track)
    assert max(kappa.values()) == pytest.approx(0.14, rel=TOL_CURVATURE)
    assert all(k <= 0.14 * (1 + 1e-6) for k in kappa.values()), kappa


def test_track_is_closed_with_junctions_for_every_purpose(track: Scene) -> None:
    assert measure.graph_connected(track)
    assert min(track.node_degree.values()) >= 2  # no dead ends: a closed track
    junctions = measure.junction_nodes(track)
    assert len(junctions) >= 1
    assert {"straight", "left", "right"} <= measure.turn_kinds(track)
    # Arriving somewhere one can go straight, and somewhere else turn either way.
    per_arrival: dict[tuple[str, str], set[str]] = {}
    for node, turns in measure.junction_turns(track).items():
        for road_in, _, dh in turns:
            per_arrival.setdefault((node, road_in), set()).add(measure.classify_turn(dh))
    assert any("straight" in kinds for kinds in per_arrival.values())
    assert any({"left", "right"} <= kinds for kinds in per_arrival.values())


def test_zones_sit_on_junctions_only(track: Scene, lot: Scene) -> None:
    for scene in (track, lot):
        zoned = measure.intersection_nodes(scene)
        assert sorted(zoned) == sorted(measure.junction_nodes(scene))
        for zone in scene.intersections:
            node = scene.node_by_id[zone.node]
            assert zone.shape.contains(Point(node.x, node.y))
            # The roads' width square plus the turn-in margin on each side, no bigger.
            widest = max(r.width_m for r in scene.roads if zone.node in (r.start, r.end))
            minx, miny, maxx, maxy = zone.shape.bounds
            side = widest + 2 * JUNCTION_ZONE_MARGIN_M
            assert max(maxx - minx, maxy - miny) <= side + 1e-6
            assert min(maxx - minx, maxy - miny) >= 2 * JUNCTION_ZONE_MARGIN_M


# ---------------------------------------------------------------------- parking lot
def test_lot_aisles_are_2_7_to_10m(lot: Scene) -> None:
    samples = measure.road_width_samples(lot, step_m=0.5)
    assert all(v.size >= 1 for v in samples.values()), samples
    medians = measure.road_widths(lot, step_m=0.5)
    assert min(medians.values()) == pytest.approx(2.7, abs=TOL_WIDTH_M)
    assert max(medians.values()) == pytest.approx(10.0, abs=TOL_WIDTH_M)
    for road_id, widths in samples.items():
        nominal = lot.road_by_id[road_id].width_m
        assert np.all(np.abs(widths - nominal) <= TOL_WIDTH_M), road_id


def test_lot_narrowest_aisle_is_a_short_straight(lot: Scene) -> None:
    narrow = [r for r in lot.roads if r.width_m < 4.0]
    assert narrow
    kappa = measure.max_curvature(lot)
    for road in narrow:
        assert kappa[road.id] < 1e-6
        assert measure.arc_length(lot.centerlines[road.id])[-1] <= 12.0


def test_lot_corners_are_0_1(lot: Scene) -> None:
    kappa = measure.max_curvature(lot)
    assert max(kappa.values()) == pytest.approx(0.1, rel=TOL_CURVATURE)
    assert all(k <= 0.1 * (1 + 1e-6) for k in kappa.values()), kappa


def test_lot_has_four_intersections_and_all_turns(lot: Scene) -> None:
    assert len(lot.intersections) >= 4
    assert {"straight", "left", "right"} <= measure.turn_kinds(lot)


def test_lot_obstacles_stay_off_the_aisles_except_the_intrusions(lot: Scene) -> None:
    kinds = {o.kind for o in lot.obstacles}
    assert {ObstacleKind.PARKED_CAR, ObstacleKind.PILLAR, ObstacleKind.WALL} <= kinds
    assert sum(o.kind is ObstacleKind.PARKED_CAR for o in lot.obstacles) >= 40
    intruding = set(measure.intruding_obstacles(lot))
    deliberate = {o.id for o in lot.obstacles if o.id.startswith("intruding_")}
    assert intruding == deliberate
    kinds_in = {o.kind for o in lot.obstacles if o.id in deliberate}
    assert {ObstacleKind.PARKED_CAR, ObstacleKind.PILLAR} <= kinds_in
    for obs_id in deliberate:
        assert measure.free_width_past(lot, obs_id) >= measure.MIN_FREE_WIDTH_M, obs_id


def test_lot_intrusions_need_avoiding(lot: Scene) -> None:
    # A car kept on the centerline would touch at least two intrusions.
    corridor = {
        r.id: LineString(lot.centerlines[r.id]).buffer(measure.CAR_WIDTH_M / 2.0)
        for r in lot.roads
    }
    hit = [o.id for o in lot.obstacles if o.id.startswith("intruding_")
           and any(c.intersects(o.footprint) for c in corridor.values())]
    assert len(hit) >= 2, hit


def test_parked_cars_are_car_sized(lot: Scene) -> None:
    for o in lot.obstacles:
        if o.kind is ObstacleKind.PARKED_CAR:
            assert 4.0 <= o.length_m <= 4.7 and 1.7 <= o.width_m <= 1.9


# ---------------------------------------------------------------------- both
@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_drivable_area_is_one_clean_polygon(name: str) -> None:
    scene = load_scene(shipped_yaml(name))
    area = scene.drivable
    assert area.geom_type == "Polygon" and area.is_valid
    # No slits or hairline cracks: closing the area changes its outline by corners only.
    closed = area.buffer(1e-3).buffer(-1e-3)
    extra = area.boundary.difference(closed.boundary.buffer(1e-4))
    assert max((g.length for g in getattr(extra, "geoms", [extra])), default=0.0) < 0.6
    assert measure.n_pieces(measure.free_space(scene), min_area_m2=1.0) == 1


@pytest.mark.parametrize("name", sorted(BUILTIN_SCENES))
def test_starts_are_on_centerlines_and_clear(name: str) -> None:
    scene = load_scene(shipped_yaml(name))
    assert 4 <= len(scene.starts) <= 8
    blocked = measure.obstacle_union(scene)
    zones = [z.shape for z in scene.intersections]
    for st in scene.starts:
        fp = measure.car_footprint(st.pose)
        assert scene.drivable.contains(fp), st.id
        assert not fp.intersects(blocked), st.id
        assert min(fp.distance(z) for z in zones) >= 3.0, st.id
        p = Point(st.pose.x, st.pose.y)
        road_id = min(scene.roads, key=lambda r: LineString(scene.centerlines[r.id]).distance(p)).id
        line = LineString(scene.centerlines[road_id])
        assert line.distance(p) < 1e-3, st.id
        _, t = measure.point_and_tangent(scene.centerlines[road_id], line.project(p))
        along = math.atan2(t[1], t[0])
        diff = (st.pose.yaw - along) % math.pi
        assert min(diff, math.pi - diff) < 0.05, st.id


def test_scene_problems_finds_none() -> None:
    assert measure.scene_problems(narrow_track()) == []
    assert measure.scene_problems(parking_lot()) == []


# ---------------------------------------------------------------------- the measures
def test_menger_curvature_is_exact_on_a_circle_and_zero_on_a_line() -> None:
    r = 1.0 / 0.14
    t = np.linspace(0.0, 1.5, 97) ** 1.3  # uneven spacing on purpose
    circle = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    _, kappa = measure.curvature_samples(circle)
    assert np.allclose(kappa, 0.14, rtol=1e-9)
    _, kappa = measure.curvature_samples(circle[::-1])
    assert np.allclose(kappa, -0.14, rtol=1e-9)  # clockwise: right turns are negative
    line = np.stack([np.linspace(0, 10, 41), np.full(41, 3.0)], axis=1)
    assert np.allclose(measure.curvature_samples(line)[1], 0.0)


def test_width_and_turns_of_a_plain_t_junction() -> None:
    from cildrive.sim.scene import LineSegment, Node, Road

    nodes = (Node(id="w", x=-20.0, y=0.0), Node(id="c", x=0.0, y=0.0),
             Node(id="e", x=20.0, y=0.0), Node(id="n", x=0.0, y=20.0))
    roads = tuple(
        Road(id=i, start=a, end=b, width_m=w, heading_rad=h,
             segments=(LineSegment(length_m=20.0),))
        for i, a, b, w, h in (("wc", "w", "c", 6.0, 0.0), ("ce", "c", "e", 6.0, 0.0),
                              ("cn", "c", "n", 4.0, math.pi / 2))
    )
    scene = Scene(name="t", nodes=nodes, roads=roads)
    widths = measure.road_width_samples(scene)
    assert np.allclose(widths["wc"], 6.0) and np.allclose(widths["cn"], 4.0)
    assert measure.junction_nodes(scene) == ["c"]
    turns = {(a, b): measure.classify_turn(dh) for a, b, dh in measure.junction_turns(scene)["c"]}
    assert turns[("wc", "ce")] == "straight"
    assert turns[("wc", "cn")] == "left" and turns[("ce", "cn")] == "right"
    assert turns[("cn", "wc")] == "right" and turns[("cn", "ce")] == "left"  # heading south
