"""Starts anywhere on the road graph, routes through at least N zones, and the flags."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from cildrive.cli.driving import START_MODES
from cildrive.cli.main import main
from cildrive.core.errors import ConfigError, SceneError
from cildrive.data.reader import Dataset
from cildrive.rollout.harness import evaluation_sim_config
from cildrive.sim.batch import DriveBatch
from cildrive.sim.builtin import builtin_scene
from cildrive.sim.config import SimConfig, StartMode
from cildrive.sim.generator import generate_scene
from cildrive.sim.roadgraph import ROUTE_PAST_ZONE_M, RoadGraph
from cildrive.sim.scene import Scene, transform_points
from cildrive.sim.starts import (
    AGENT_MARGIN_M,
    EDGE_MARGIN_M,
    MAX_TRIES,
    NOISE_CLIP_STD,
    OBSTACLE_MARGIN_M,
    ZONE_CLEARANCE_M,
    RoadStarts,
    sample_road_pose,
)
from cildrive.sim.testing import junction
from cildrive.sim.vehicle import VehicleParams

SCENES = ["narrow_track", "parking_lot", "gen:parking_lot:7", "gen:narrow_track:8",
          "gen:parking_lot:9"]
YAW_NOISE_RAD = 0.05
LATERAL_NOISE_M = 0.3


@cache
def scene(name: str) -> Scene:
    if name.startswith("gen:"):
        _, kind, seed = name.split(":")
        return generate_scene(kind, int(seed))
    return builtin_scene(name)


@cache
def poses(name: str, seed: int = 0, n: int = 150) -> list[tuple[float, float, float, str]]:
    starts = RoadStarts(scene(name))
    rng = np.random.default_rng(seed)
    return [starts.sample(rng, lateral_noise_m=LATERAL_NOISE_M, yaw_noise_rad=YAW_NOISE_RAD)
            for _ in range(n)]


def footprint(x: float, y: float, yaw: float, ahead_m: float = 0.0) -> Polygon:
    """The car's footprint, computed here from VehicleParams (not the sampler's)."""
    v = VehicleParams()
    back, front, hw = -v.rear_overhang_m, v.length_m - v.rear_overhang_m + ahead_m, v.width_m / 2
    corners = np.array([[front, hw], [back, hw], [back, -hw], [front, -hw]])
    return Polygon(transform_points(corners, x, y, yaw))


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@pytest.mark.parametrize("name", SCENES)
def test_poses_on_the_road_clear_of_obstacles_and_zones(name: str) -> None:
    s = scene(name)
    inside = s.drivable.buffer(-EDGE_MARGIN_M + 1e-6)
    zones = [z.shape for z in s.intersections]
    for x, y, yaw, road in poses(name):
        body = footprint(x, y, yaw)
        assert inside.covers(body), (name, x, y, yaw)
        assert all(body.distance(o.footprint) > OBSTACLE_MARGIN_M for o in s.obstacles)
        reach = footprint(x, y, yaw, ahead_m=ZONE_CLEARANCE_M)
        assert not any(reach.intersects(z) for z in zones), (name, x, y, yaw)
        # near the road it names, within the lateral noise's clip (3 std) of its centreline
        line = shapely.LineString(s.centerlines[road])
        assert line.distance(shapely.Point(x, y)) <= 3 * LATERAL_NOISE_M + 1e-6


@pytest.mark.parametrize("name", SCENES)
def test_heading_along_the_road_both_ways(name: str) -> None:
    s = scene(name)
    forward = 0
    for x, y, yaw, road in poses(name):
        pts = s.centerlines[road]
        j = int(np.argmin(np.linalg.norm(pts - [x, y], axis=1)))
        a, b = pts[max(j - 1, 0)], pts[min(j + 1, len(pts) - 1)]
        tangent = math.atan2(b[1] - a[1], b[0] - a[0])
        off = wrap(yaw - tangent)
        along = abs(off) < math.pi / 2
        forward += along
        # 3 std of heading noise, plus the tangent's change over 0.5 m of a curved road
        err = abs(off) if along else math.pi - abs(off)
        assert err <= 3 * YAW_NOISE_RAD + math.radians(3.0), (name, x, y, yaw, road)
    assert 0.3 * len(poses(name)) < forward < 0.7 * len(poses(name))  # both ways, ~50/50


@pytest.mark.parametrize("name", SCENES[:2])
def test_roads_drawn_by_usable_length_and_the_same_seed_the_same_poses(name: str) -> None:
    assert poses(name, seed=3) == poses(name, seed=3)[:]
    again = RoadStarts(scene(name))
    rng = np.random.default_rng(3)
    first = [again.sample(rng, lateral_noise_m=LATERAL_NOISE_M, yaw_noise_rad=YAW_NOISE_RAD)
             for _ in range(10)]
    assert first == poses(name, seed=3)[:10]
    assert poses(name, seed=3) != poses(name, seed=4)
    roads = {p[3] for p in poses(name)}
    assert len(roads) >= 4  # spread over the graph, not one road
    # a road with no usable length is never drawn
    zero = {rid for rid, m in zip(again.road_ids, again.usable_length_m, strict=True) if m == 0}
    assert not roads & zero


def test_function_equals_the_class_and_no_room_is_a_scene_error() -> None:
    s = scene("narrow_track")
    a = sample_road_pose(s, np.random.default_rng(5))
    b = RoadStarts(s).sample(np.random.default_rng(5))
    assert a == b
    # a tiny crossing whose zone covers every road: no room anywhere
    tight = junction({"w": (-8.0, 0.0), "e": (8.0, 0.0)}, zone_half_m=10.0)
    with pytest.raises(SceneError) as info:
        sample_road_pose(tight, np.random.default_rng(0), max_tries=20)
    assert ("no road pose clear of obstacles, intersection zones and agents' paths after 20 "
            "tries") in str(info.value)
    assert repr(tight.name) in str(info.value)


def test_anywhere_reset_start_ids_and_draws() -> None:
    s = scene("parking_lot")
    cfg = evaluation_sim_config(render=False, start_mode=StartMode.ANYWHERE)
    b = DriveBatch(s, 3, cfg)
    b.reset([0, 1, 2], [np.random.default_rng(k) for k in (1, 2, 1)])
    assert all(sid.startswith("road:") and sid[5:] in s.road_by_id for sid in b.start_id)
    poses_now = b.vehicles.poses()
    assert np.array_equal(poses_now[0], poses_now[2]) and b.start_id[0] == b.start_id[2]
    assert not np.array_equal(poses_now[0], poses_now[1])
    # the pose is the sampler's, noise included (no second perturbation on top)
    x, y, yaw, road = RoadStarts(s).sample(np.random.default_rng(1), lateral_noise_m=0.3,
                                           yaw_noise_rad=0.05)
    assert poses_now[0].tolist() == pytest.approx([x, y, yaw], abs=1e-12)
    assert b.start_id[0] == f"road:{road}"
    # a listed start asked for by id still wins
    b.reset([0], [np.random.default_rng(1)], [{"start": "start2"}])
    assert b.start_id[0] == "start2"


# Computed on the code before start_mode existed: listed starts keep their draws.
PINNED = {
    "narrow_track": ("start0", [10.1502, 62.110335995440366, -3.07719639052533],
                     150.1923631231079, ["n0_1", "n1_1", "n1_0"], 0.17590590108503035),
    "parking_lot": ("start0", [6.912300154103105, 0.3735364369710328, -0.24599297773582984],
                    150.18734514747183, ["n1_0", "n1_1", "n1_2", "n2_2", "n3_1"],
                    0.8120945066557737),
}


@pytest.mark.parametrize("name", sorted(PINNED))
def test_listed_mode_unchanged(name: str) -> None:
    start, pose, length, nodes, next_draw = PINNED[name]
    b = DriveBatch(scene(name), 1, evaluation_sim_config(render=False))
    rng = np.random.default_rng(123)
    b.reset([0], [rng])
    assert b.start_id[0] == start
    assert b.vehicles.poses()[0].tolist() == pose
    route = b.routes[0]
    assert route is not None
    assert route.length_m == length
    assert [v.node for v in route.visits] == nodes
    assert rng.random() == next_draw  # no extra draws


@pytest.mark.parametrize("name", ["narrow_track", "parking_lot"])
@pytest.mark.parametrize("mode", ["listed", "anywhere"])
def test_min_route_intersections_gives_routes_through_two_zones(name: str, mode: str) -> None:
    s = scene(name)
    zone_nodes = {z.node for z in s.intersections}
    cfg = evaluation_sim_config(render=False, start_mode=StartMode(mode), min_route_intersections=2,
                                route_length_m=20.0)
    b = DriveBatch(s, 1, cfg)
    graph = RoadGraph(s)
    for seed in range(12):
        b.reset([0], [np.random.default_rng(seed)])
        route = b.routes[0]
        assert route is not None
        passed = [v for v in route.visits if v.node in zone_nodes]
        assert len(passed) >= 2, (seed, [v.node for v in route.visits])
        # it ends past the second zone: its last point lies outside that zone
        zone = graph.zone_by_node[passed[1].node].shape
        assert not zone.contains(shapely.Point(*route.points[-1]))
        assert route.length_m > passed[1].arc_m
        assert b.timeout_s[0] == cfg.timeout_for(route.length_m)


def test_min_intersections_zero_is_the_old_route_and_longer_routes_keep_the_draws() -> None:
    g = RoadGraph(scene("narrow_track"))
    base = g.route(10.15, 62.0, math.pi, length_m=40.0, rng=np.random.default_rng(0))
    same = g.route(10.15, 62.0, math.pi, length_m=40.0, rng=np.random.default_rng(0),
                   min_intersections=0)
    assert np.array_equal(base.points, same.points) and base.visits == same.visits
    longer = g.route(10.15, 62.0, math.pi, length_m=40.0, rng=np.random.default_rng(0),
                     min_intersections=3)
    zones = {z.node for z in g.scene.intersections}
    assert sum(v.node in zones for v in longer.visits) >= 3
    assert longer.edges[: len(base.edges)] == base.edges  # the same choices, continued


def test_min_intersections_stops_at_a_dead_end_and_without_zones() -> None:
    g = RoadGraph(junction(zone_half_m=None))  # no zones: stops at the dead end
    route = g.route(-25.0, 0.0, 0.0, length_m=10.0, choices=[0], min_intersections=2)
    assert route.length_m == pytest.approx(55.0, abs=0.01)
    g = RoadGraph(junction(zone_half_m=6.0))  # one zone, then a dead end
    route = g.route(-25.0, 0.0, 0.0, length_m=10.0, choices=[0], min_intersections=2)
    assert route.length_m == pytest.approx(55.0, abs=0.01)
    route = g.route(-25.0, 0.0, 0.0, length_m=10.0, choices=[0], min_intersections=1)
    assert route.length_m == pytest.approx(25.0 + 6.0 + 10.0, abs=0.3)  # zone exit + 10 m


def test_config_validation() -> None:
    assert SimConfig().start_mode is StartMode.LISTED
    assert SimConfig().min_route_intersections == 0
    assert tuple(m.value for m in StartMode) == START_MODES
    with pytest.raises(ConfigError, match=r"sim\.start_mode"):
        SimConfig(start_mode="everywhere")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"sim\.min_route_intersections"):
        SimConfig(min_route_intersections=-1)
    with pytest.raises(ConfigError, match=r"sim\.min_route_intersections"):
        SimConfig(min_route_intersections=1.5)  # type: ignore[arg-type]


@pytest.mark.parametrize("command", ["evaluate", "collect"])
def test_flags_reach_the_config(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    head = [command, "--scene", "narrow_track"] if command == "evaluate" else [command]
    assert main([*head, "--print-config"]) == 0
    out = capsys.readouterr().out
    assert "  start_mode: listed\n" in out and "  min_route_intersections: 0\n" in out
    assert main([*head, "--starts", "anywhere", "--min-intersections", "2",
                 "--print-config"]) == 0
    out = capsys.readouterr().out
    assert "  start_mode: anywhere\n" in out and "  min_route_intersections: 2\n" in out
    # --set works too, and the flag wins over it
    assert main([*head, "--set", "sim.start_mode=anywhere", "--set",
                 "sim.min_route_intersections=3", "--starts", "listed", "--print-config"]) == 0
    out = capsys.readouterr().out
    assert "  start_mode: listed\n" in out and "  min_route_intersections: 3\n" in out
    assert main([*head, "--starts", "nowhere", "--print-config"]) == 2
    assert "--starts" in capsys.readouterr().err


def test_evaluation_md_quotes_the_samplers_constants() -> None:
    text = (Path(__file__).resolve().parents[2] / "docs" / "evaluation.md").read_text(
        encoding="utf-8")
    section = text[text.index("\n## Starts\n"):]
    v = VehicleParams()
    for quoted in (f"at least {EDGE_MARGIN_M:g} m", f"more than {OBSTACLE_MARGIN_M:g} m",
                   f"stretched {ZONE_CLEARANCE_M:g} m", f"up to {MAX_TRIES} times",
                   f"clipped to {NOISE_CLIP_STD:g} std", f"then {ROUTE_PAST_ZONE_M:g} m",
                   f"{v.length_m:g} x {v.width_m:g} m",
                   f"{math.hypot(v.rear_overhang_m, v.width_m / 2):.1f} m from the rear axle",
                   f"after {MAX_TRIES}\n  tries", f"more than {AGENT_MARGIN_M:g} m"):
        assert quoted in section, quoted


@pytest.mark.slow
def test_collect_records_the_start_mode_and_drives_from_road_starts(tmp_path: Path) -> None:
    out = tmp_path / "a.h5"
    assert main(["collect", "--scene", "narrow_track", "--episodes", "2", "--seed", "1",
                 "--out", str(out), "--width", "48", "--height", "16", "--route-length", "15",
                 "--starts", "anywhere", "--min-intersections", "1", "--no-progress"]) == 0
    with Dataset(out) as ds:
        sim = ds.metadata["configs"]["sim"]
        assert sim["start_mode"] == "anywhere" and sim["min_route_intersections"] == 1
        assert ds.num_episodes == 2
        # each route ran past its 15 m to beyond a zone
        assert all(float(m) > 15.0 for m in ds.episodes["route_length_m"])
        f = ds.frames(0)
        first = (float(f["pose_x_m"][0]), float(f["pose_y_m"][0]), float(f["pose_yaw_rad"][0]))
    # the first frame is where RoadStarts put the car (recorded before the first step)
    assert RoadStarts(scene("narrow_track")).rejection(*first) is None


def test_drive_takes_the_same_start_flags() -> None:
    from cildrive.cli.driving import _sim_overrides
    from cildrive.cli.main import build_parser

    args = build_parser().parse_args(["drive", "--scene", "narrow_track", "-o", "x.mp4",
                                      "--starts", "anywhere", "--min-intersections", "2"])
    over = _sim_overrides(args)
    assert over == {"start_mode": StartMode.ANYWHERE, "min_route_intersections": 2}
    assert evaluation_sim_config(**over).start_mode is StartMode.ANYWHERE
    args = build_parser().parse_args(["drive", "--scene", "narrow_track", "-o", "x.mp4"])
    assert _sim_overrides(args) == {}


def test_starts_keep_clear_of_the_paths_moving_agents_sweep() -> None:
    import dataclasses

    from cildrive.sim.generator import GeneratedSpec
    from cildrive.sim.starts import RoadStarts

    scene = GeneratedSpec("parking_lot", 1_000_023, agents=True).build()
    assert scene.agents
    starts = RoadStarts(scene)
    sweeps = [shapely.LineString(a.path).buffer(0.5 * max(a.length_m, a.width_m))
              for a in scene.agents]
    rng = np.random.default_rng(4)
    for _ in range(200):
        x, y, yaw, _road = starts.sample(rng)
        body = starts.footprint(x, y, yaw)
        assert min(s.distance(body) for s in sweeps) > AGENT_MARGIN_M
    # the same scene without its agents takes starts there (so the rule is what keeps
    # them away): some of 200 draws land within the margin
    bare = RoadStarts(dataclasses.replace(scene, agents=()))
    rng = np.random.default_rng(4)
    near = 0
    for _ in range(200):
        x, y, yaw, _road = bare.sample(rng)
        near += min(s.distance(bare.footprint(x, y, yaw)) for s in sweeps) <= AGENT_MARGIN_M
    assert near > 0
