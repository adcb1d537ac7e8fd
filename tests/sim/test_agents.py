"""Moving agents: the scene format, their motion, collisions of kind ``agent``, the camera,
and the expert yielding to them."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cildrive.core.errors import SceneError
from cildrive.expert.driver import ExpertConfig, ExpertDriver
from cildrive.rollout.harness import evaluation_sim_config, run_episodes
from cildrive.sim.agents import AgentTrack, AgentWorld
from cildrive.sim.batch import DriveBatch
from cildrive.sim.camera import CameraConfig, Renderer
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Agent, AgentKind, AgentRepeat, Scene
from cildrive.sim.scene_io import scene_from_dict, scene_from_yaml, scene_to_dict, scene_to_yaml
from cildrive.sim.testing import corridor

PED = dict(length_m=0.45, width_m=0.6, height_m=1.75, colour=(0.1, 0.2, 0.6))


def _agent(path: tuple[tuple[float, float], ...], **kw: object) -> Agent:
    base: dict[str, object] = dict(id="a", kind=AgentKind.PEDESTRIAN, path=path,
                                   speeds_mps=(1.0,), **PED)
    base.update(kw)
    return Agent(**base)  # type: ignore[arg-type]


def _with(scene: Scene, *agents: Agent) -> Scene:
    return dataclasses.replace(scene, agents=agents)


# ---------------------------------------------------------------------------- format
def test_agents_round_trip_through_yaml_with_their_defaults() -> None:
    doc = scene_to_dict(corridor())
    assert "agents" not in doc  # scenes without agents keep their bytes (and digests)
    doc["agents"] = [
        {"id": "walker", "kind": "pedestrian", "path": [[30, -5], [30, 5]],
         "start": {"ego_within": 15}, "repeat": "back_and_forth"},
        {"id": "car", "kind": "car", "path": [[10, 1], [40, 1], [40, 2]], "speed": [2, 3, 1],
         "start": {"time": 2.5}, "reverse": True, "colour": "#ff0000"},
    ]
    scene = scene_from_dict(doc, file="s.yaml")
    walker, car = scene.agents
    assert (walker.speeds_mps, walker.start_within_m, walker.start_after_s) == ((1.3,), 15.0, 0.0)
    assert walker.repeat is AgentRepeat.BACK_AND_FORTH and walker.height_m == 1.75
    assert (car.speeds_mps, car.start_after_s, car.reverse) == ((2.0, 3.0, 1.0), 2.5, True)
    assert (car.length_m, car.width_m, car.colour) == (4.4, 1.8, (1.0, 0.0, 0.0))
    text = scene_to_yaml(scene)
    assert scene_from_yaml(text) == scene and scene_to_yaml(scene_from_yaml(text)) == text


@pytest.mark.parametrize("agent,key,reason", [
    ({"kind": "pedestrian", "path": [[0, 0], [1, 0]]}, "agents[0]", "id"),
    ({"id": "p", "kind": "dog", "path": [[0, 0], [1, 0]]}, "agents[0].kind", "dog"),
    ({"id": "p", "kind": "car", "path": [[0, 0]]}, "agents[0].path", "too short"),
    ({"id": "p", "kind": "car", "path": [[0, 0], [0, 0.001]]}, "agents[0].path[1]",
     "repeats the point"),
    ({"id": "p", "kind": "car", "path": [[0, 0], [5, 0]], "speed": [1, 2, 3]},
     "agents[0].speed", "3 speeds for 2 path points"),
    ({"id": "p", "kind": "car", "path": [[0, 0], [5, 0]], "speed": 0}, "agents[0].speed", ""),
    ({"id": "p", "kind": "car", "path": [[0, 0], [5, 0]], "start": {"time": -1}},
     "agents[0].start.time", ""),
    ({"id": "p", "kind": "car", "path": [[0, 0], [5, 0]], "repeat": "twice"},
     "agents[0].repeat", "twice"),
])
def test_a_bad_agent_is_one_line_naming_its_key(agent: dict[str, object], key: str,
                                                reason: str) -> None:
    doc = scene_to_dict(corridor())
    doc["agents"] = [agent]
    with pytest.raises(SceneError) as err:
        scene_from_dict(doc, file="bad.yaml")
    text = str(err.value)
    assert text.startswith(f"bad.yaml: {key}:") and "\n" not in text and reason in text, text


def test_agent_ids_are_unique() -> None:
    doc = scene_to_dict(corridor())
    doc["agents"] = [{"id": "p", "kind": "car", "path": [[0, 0], [5, 0]]}] * 2
    with pytest.raises(SceneError, match=r"agents\[1\]\.id: duplicate id 'p'"):
        scene_from_dict(doc, file="bad.yaml")


# ---------------------------------------------------------------------------- motion
def test_a_track_times_constant_and_changing_speeds_exactly() -> None:
    steady = AgentTrack(_agent(((0.0, 0.0), (10.0, 0.0)), speeds_mps=(2.0,)))
    assert steady.duration_s == pytest.approx(5.0, abs=1e-9)
    pose, speed = steady.pose(np.array([0.0, 2.5, 99.0]))
    assert pose[:, 0] == pytest.approx([0.0, 5.0, 10.0]) and speed.tolist() == [0.0, 2.0, 0.0]
    # v linear in distance from 1 to 3 m/s over 10 m: t = 10 ln(3) / 2
    ramp = AgentTrack(_agent(((0.0, 0.0), (10.0, 0.0)), speeds_mps=(1.0, 3.0)))
    assert ramp.duration_s == pytest.approx(5.0 * math.log(3.0), rel=1e-9)
    half = 10.0 * (math.exp(2.0 * ramp.duration_s / 2 / 10.0) - 1.0) / 2.0  # s(t) inverted
    assert ramp.pose(np.array(ramp.duration_s / 2))[0][0] == pytest.approx(half, abs=1e-3)


def test_loop_back_and_forth_and_reverse() -> None:
    square = ((0.0, 0.0), (4.0, 0.0), (4.0, 4.0), (0.0, 4.0))
    loop = AgentTrack(_agent(square, repeat=AgentRepeat.LOOP))
    assert loop.length_m == pytest.approx(16.0)  # closed back to the first point
    pose, _ = loop.pose(np.array([14.0, 16.0 + 1.0]))
    assert pose[0, :2] == pytest.approx([0.0, 2.0]) and pose[1, :2] == pytest.approx([1.0, 0.0])
    bnf = AgentTrack(_agent(((0.0, 0.0), (6.0, 0.0)), repeat=AgentRepeat.BACK_AND_FORTH))
    pose, speed = bnf.pose(np.array([3.0, 9.0, 13.0]))
    assert pose[:, 0] == pytest.approx([3.0, 3.0, 1.0]) and speed.tolist() == [1.0] * 3
    assert pose[:, 2] == pytest.approx([0.0, math.pi, 0.0])  # it turns round to walk back
    backing = AgentTrack(_agent(((0.0, 0.0), (0.0, 5.0)), reverse=True))
    assert backing.pose(np.array(1.0))[0][2] == pytest.approx(math.pi / 2 + math.pi)


def test_triggers_fire_on_time_and_on_the_ego_coming_close() -> None:
    timed = _agent(((50.0, -3.0), (50.0, 3.0)), id="t", start_after_s=0.5)
    near = _agent(((20.0, -3.0), (20.0, 3.0)), id="n", start_within_m=10.0)
    world = AgentWorld(_with(corridor(), timed, near), 2, physics_dt_s=0.1)
    for k in range(5):  # 0.0 .. 0.4 s; episode 1's ego comes within 10 m at step 3
        world.advance(np.array([0, 1]), np.array([[0.0, 0.0], [5.0 + 2.5 * k, 0.0]]))
    assert world.start_step.tolist() == [[-1, -1], [-1, 3]]
    world.advance(np.array([0]), np.array([[0.0, 0.0]]))  # 0.5 s: the timed one starts
    assert world.start_step[0].tolist() == [5, -1]
    assert world.poses[0, 0, :2] == pytest.approx([50.0, -2.9])  # one step of 1 m/s
    world.reset(1)
    assert world.start_step[1].tolist() == [-1, -1] and world.poses[1, 1, 1] == -3.0


# ------------------------------------------------------------------------ collisions
def test_driving_into_a_standing_pedestrian_is_a_crash_of_kind_agent() -> None:
    scene = _with(corridor(), _agent(((12.0, 0.0), (12.0, 3.0)), id="ped",
                                     start_after_s=1000.0))
    batch = DriveBatch(scene, 1, SimConfig(render=False))
    batch.reset([0], [np.random.default_rng(0)])
    for _ in range(200):
        batch.step(np.array([[0.0, 3.0]]))
        if batch.crash[0] is not None:
            break
    crash = batch.crash[0]
    assert crash is not None and crash["kind"] == "agent"
    assert (crash["agent_id"], crash["agent_kind"]) == ("ped", "pedestrian")
    front = batch.vehicles.footprints()[0][:, 0].max()
    assert 11.7 <= front <= 11.9  # stopped where the footprints first touch (x = 11.775)
    assert batch.info(0)["agents"][0]["started"] is False


# ---------------------------------------------------------------------------- camera
def _changed_box(a: np.ndarray, b: np.ndarray) -> tuple[int, int]:
    rows, cols = np.nonzero((a != b).any(axis=-1))
    return int(rows.max() - rows.min() + 1), int(cols.max() - cols.min() + 1)


def test_the_camera_draws_agents_where_they_are_as_people_and_cars() -> None:
    ped = _agent(((10.0, 0.0), (10.0, 3.0)), id="ped")
    car = dataclasses.replace(ped, id="car", kind=AgentKind.CAR, length_m=4.4, width_m=1.8,
                              height_m=1.5, path=((14.0, 0.0), (14.0, 3.0)))
    pose = np.array([[2.0, 0.0, 0.0]])
    empty = Renderer(corridor(), CameraConfig(), max_batch=1).render(pose)
    with Renderer(_with(corridor(), ped, car), CameraConfig(), max_batch=2) as r:
        rest = r.render(pose)
        # the walker out of sight, the car turned across the road
        moved = np.array([[[10.0, 20.0, 0.0], [14.0, 0.0, math.pi / 2]]])
        only_car = r.render(pose, agent_poses=moved)
        again = r.render(np.repeat(pose, 2, axis=0), agent_poses=np.repeat(moved, 2, axis=0))
    assert (again[0] == only_car[0]).all() and (again[1] == only_car[0]).all()
    h, w = _changed_box(empty[0], only_car[0])
    assert w > 2.0 * h  # a car seen from the side is long and low
    h, w = _changed_box(only_car[0], rest[0])
    assert h > 2.0 * w  # a person stands tall and narrow


# ---------------------------------------------------------------------------- expert
def _crossing(repeat: AgentRepeat = AgentRepeat.ONCE) -> Scene:
    return _with(corridor(length_m=80.0), _agent(((30.0, -6.0), (30.0, 6.0)), id="ped",
                                                 speeds_mps=(1.3,), start_within_m=16.0,
                                                 repeat=repeat))


@pytest.mark.parametrize("repeat", [AgentRepeat.ONCE, AgentRepeat.BACK_AND_FORTH])
def test_the_expert_stops_for_a_crossing_pedestrian_where_a_blind_one_hits_it(
        repeat: AgentRepeat) -> None:
    cfg = dataclasses.replace(evaluation_sim_config(render=False), route_length_m=60.0)
    speeds: list[float] = []

    def drive(expert: ExpertConfig) -> list:  # type: ignore[type-arg]
        return run_episodes(_crossing(repeat), lambda sc, c: ExpertDriver(sc, c.vehicle, expert),
                            runs=2, seed=0, sim_config=cfg, progress=False,
                            on_step=lambda r, st: speeds.append(st["speed_mps"]))

    blind = drive(ExpertConfig(yielding=None))
    assert [(r.outcome, r.crash["agent_id"]) for r in blind] == [("crash", "ped")] * 2
    speeds.clear()
    yielding = drive(ExpertConfig())
    assert [r.outcome for r in yielding] == ["success"] * 2
    assert min(speeds[40:]) < 0.1  # it stopped (after the start's standstill) and went on


def test_the_expert_follows_a_slow_car_ahead() -> None:
    slow = _agent(((20.0, 0.0), (79.0, 0.0)), id="slow", kind=AgentKind.CAR, length_m=4.4,
                  width_m=1.8, height_m=1.5, speeds_mps=(1.5,))
    cfg = dataclasses.replace(evaluation_sim_config(render=False), route_length_m=40.0,
                              timeout_s=60.0)
    gaps: list[float] = []

    def watch(run: int, step: dict) -> None:  # type: ignore[type-arg]
        gaps.append(20.0 + 1.5 * step["time_s"] - 2.2 - (step["pose"][0] + 3.8))

    [result] = run_episodes(_with(corridor(length_m=80.0), slow),
                            lambda sc, c: ExpertDriver(sc, c.vehicle), runs=1, seed=0,
                            sim_config=cfg, progress=False, on_step=watch)
    assert result.outcome == "success", result.crash
    assert min(gaps) > 0.5  # never closer than half a metre to its back


# ------------------------------------------------------------------------- generator
def test_generated_scenes_take_agents_that_cross_clear_of_obstacles() -> None:
    import shapely

    from cildrive.sim.generator import parse_spec
    from cildrive.sim.scene_io import load_scene

    spec = parse_spec("generated:parking_lot:3:any-materials:agents")
    assert (spec.any_materials, spec.agents) == (True, True)
    assert spec.text == "generated:parking_lot:3:any-materials:agents"
    with pytest.raises(SceneError, match="in that order"):
        parse_spec("generated:parking_lot:3:agents:any-materials")
    for kind, seed in (("parking_lot", 1), ("narrow_track", 3)):  # (a lot's aisles, lined
        scene = load_scene(f"generated:{kind}:{seed}:agents")  # with bays, often have no
        plain = load_scene(f"generated:{kind}:{seed}")  # clear crossing for a car)
        assert scene.name == plain.name and scene.obstacles == plain.obstacles
        kinds = sorted(a.kind.value for a in scene.agents)
        assert kinds == ["car", "pedestrian", "pedestrian"], kinds
        blocked = shapely.union_all([o.footprint for o in scene.obstacles])
        for a in scene.agents:
            line = shapely.LineString(a.path)
            assert not line.buffer(0.5 * a.width_m).intersects(blocked), a.id
            assert line.crosses(scene.drivable.boundary), a.id  # from beside the road
        again = load_scene(f"generated:{kind}:{seed}:agents")
        assert scene_to_yaml(again) == scene_to_yaml(scene)


def test_agents_are_bounded_in_number_and_path_length() -> None:
    doc = scene_to_dict(corridor())
    doc["agents"] = [{"id": f"p{i}", "kind": "pedestrian", "path": [[0, 0], [1, 0]]}
                     for i in range(201)]
    with pytest.raises(SceneError, match=r"^bad\.yaml: agents: has 201 entries, at most 200"):
        scene_from_dict(doc, file="bad.yaml")
    doc["agents"] = [{"id": f"p{i}", "kind": "car", "path": [[-3000, 0], [3000, 0]]}
                     for i in range(2)]
    with pytest.raises(SceneError, match=r"^bad\.yaml: agents\[1\]\.path: the agents' paths "
                                         r"add up to more than 10000 m"):
        scene_from_dict(doc, file="bad.yaml")


@pytest.mark.slow  # builds a parking lot renderer
def test_the_gymnasium_envs_carry_the_agents() -> None:
    import gymnasium as gym

    import cildrive  # noqa: F401  (registers the ids)

    env = gym.make("cildrive/ParkingLotDynamic-v0", config={"camera": {"width": 96,
                                                                      "height": 32}})
    try:
        obs, info = env.reset(seed=0)
        assert obs["image"].shape == (32, 96, 3)
        assert [a["id"] for a in info["agents"]] == ["walker_west", "walker_east",
                                                     "backing_car"]
        for _ in range(3):
            obs, _, _, _, info = env.step(env.action_space.sample() * 0.0)
        assert all("started" in a for a in info["agents"])
    finally:
        env.close()
