"""Route deviations: a car that takes another exit, or drives onto another road, ends as
``route_deviation`` where it left; the expert never does; the command accuracy and the
confusion counts follow the crossings exactly; a dataset keeps the new outcome."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely import LineString, Point

from cildrive.core.outcomes import Outcome
from cildrive.data.reader import open_dataset
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.expert.driver import ExpertDriver
from cildrive.expert.noise import NoiseConfig
from cildrive.navigation.planner import GlobalPlanner, Plan
from cildrive.rollout.drivers import make_driver
from cildrive.rollout.evaluate import metrics
from cildrive.rollout.harness import EpisodeResult, run_episodes
from cildrive.sim.builtin import narrow_track, parking_lot
from cildrive.sim.config import SimConfig
from cildrive.sim.roadgraph import RoadGraph, Route
from cildrive.sim.scene import Scene

SIM = SimConfig(render=False, route_length_m=120.0)


def branch_off(graph: RoadGraph, route: Route) -> tuple[Route, int]:
    """The same start as ``route``, another way at its first node with a choice: the
    other route and the index of that visit in ``route.visits``."""
    for k, visit in enumerate(route.visits):
        ways = graph.successors(visit.incoming)
        if len(ways) > 1:
            other = next(j for j, e in enumerate(ways) if e != visit.outgoing)
            # earlier nodes had one way on, so the first choice applies at this node
            x, y = route.points[0]
            alt = graph.route(float(x), float(y), float(route.headings_rad[0]),
                              length_m=route.length_m, choices=[other])
            assert alt.visits[k].outgoing == ways[other]
            return alt, k
    raise AssertionError("route without a choice")


class _View:
    """The batch as the follower shows it to the expert: its own routes instead."""

    def __init__(self, batch: Any, routes: list[Route | None]):
        self.n, self.vehicles, self.outcome = batch.n, batch.vehicles, batch.outcome
        self.agents, self.time_s = batch.agents, batch.time_s
        self.routes = routes


class OtherWay:
    """The expert's pure pursuit along :func:`branch_off` of the planned route."""

    def __init__(self, scene: Scene, cfg: SimConfig, log: dict[int, tuple[Plan, Plan, int]]):
        self.expert = ExpertDriver(scene, cfg.vehicle)
        self.planner = GlobalPlanner(scene)
        self.routes: list[Route | None] = [None] * 8
        self.log = log

    def reset(self, slot: int, plan: Plan, rng: np.random.Generator) -> None:
        alt, k = branch_off(self.planner.graph, plan.route)
        alt_plan = self.planner.plan(alt)
        self.routes[slot] = alt
        self.expert.reset(slot, alt_plan)
        self.log[len(self.log)] = (plan, alt_plan, k)

    def act(self, obs: dict[str, np.ndarray], batch: Any) -> np.ndarray:
        return self.expert.act(obs, _View(batch, self.routes))


def drive_other_way(scene: Scene, runs: int) -> tuple[list[EpisodeResult], list[tuple]]:
    log: dict[int, tuple[Plan, Plan, int]] = {}
    results = run_episodes(scene, lambda s, c: OtherWay(s, c, log), runs=runs, seed=3,
                           sim_config=SIM, batch_size=1, progress=False)
    return results, [log[r] for r in range(runs)]  # batch_size 1: reset order = run order


def zone_at(scene: Scene, node: str) -> str:
    return next(z.id for z in scene.intersections if z.node == node)


def test_a_wrong_exit_ends_the_run_where_the_car_left_the_zone() -> None:
    scene = narrow_track()
    results, log = drive_other_way(scene, runs=3)
    confusion: Counter[tuple[str, str]] = Counter()
    for res, (plan, alt_plan, k) in zip(results, log, strict=True):
        visit, alt_visit = plan.route.visits[k], alt_plan.route.visits[k]
        zone = zone_at(scene, visit.node)
        crossing = next(c for c in plan.crossings if c.intersection.id == zone)
        alt_crossing = next(c for c in alt_plan.crossings if c.intersection.id == zone)
        assert res.outcome == Outcome.ROUTE_DEVIATION.label == "route_deviation"
        assert res.crash is None and res.route_completion < 1.0
        d = res.deviation
        assert d is not None
        assert d["kind"] == "wrong_exit" and d["intersection"] == zone
        assert d["road_taken"] == alt_visit.outgoing.road != visit.outgoing.road
        assert d["road_expected"] == visit.outgoing.road
        assert d["command"] == crossing.command.name.lower()
        assert d["time_s"] == pytest.approx(res.duration_s)
        # where the rear axle left the zone: on its boundary, within one step's travel
        xy = np.array([d["x"], d["y"]])
        assert xy == pytest.approx(res.final_pose[:2])
        poly = crossing.intersection.shape
        assert not poly.contains(Point(xy)) and poly.exterior.distance(Point(xy)) < 0.6
        # crossings: every earlier one right, then the wrong one with the way taken
        last = res.crossings[-1]
        assert last == {"intersection": zone, "commanded": crossing.command.name.lower(),
                        "taken": alt_crossing.command.name.lower(), "correct": False}
        assert all(c["correct"] and c["taken"] == c["commanded"] for c in res.crossings[:-1])
        for c in res.crossings:
            confusion[(c["commanded"], c["taken"])] += 1
        assert res.summary()["deviation"]["intersection"] == zone
    m = metrics(results)
    assert m["route_deviations"] == 3 and m["route_deviation_rate"] == 1.0
    assert m["successes"] == m["crashes"] == m["timeouts"] == 0
    got = Counter({(a, b): n for a, row in m["command_confusion"].items()
                   for b, n in row.items()})
    assert got == confusion
    decided = sum(confusion.values())
    # at the track's right-angled junctions another exit is another command
    assert sum(n for (a, b), n in confusion.items() if a != b) == 3
    assert m["command_accuracy"] == pytest.approx((decided - 3) / decided)
    by = m["command_accuracy_by_purpose"]
    for purpose in ("straight", "left", "right"):
        n = sum(v for (a, _), v in confusion.items() if a == purpose)
        k = confusion[(purpose, purpose)]
        assert by[purpose] == {"commanded": n, "correct": k, "accuracy": k / n if n else None}


def test_driving_onto_another_road_outside_every_zone_is_off_route() -> None:
    # the same wrong turns in the track without its zones: only the off-route rule sees them
    scene = dataclasses.replace(narrow_track(), intersections=())
    results, log = drive_other_way(scene, runs=2)
    for res, (plan, alt_plan, k) in zip(results, log, strict=True):
        visit, alt_visit = plan.route.visits[k], alt_plan.route.visits[k]
        assert res.outcome == "route_deviation"
        d = res.deviation
        assert d is not None and d["kind"] == "off_route"
        assert d["intersection"] is None and d["command"] is None
        assert d["road_taken"] == alt_visit.outgoing.road
        assert d["road_expected"] in {visit.incoming.road, visit.outgoing.road}
        road = scene.road_by_id[d["road_taken"]]
        centre = LineString(scene.centerlines[road.id])
        assert centre.distance(Point(d["x"], d["y"])) <= road.width_m / 2
        assert abs(plan.route.project(np.array([d["x"], d["y"]]))[1]) > 3.5 + 1.0
        assert res.crossings == []


def expert_results(scene: Scene, runs: int, noise: bool) -> list[EpisodeResult]:
    return run_episodes(scene, lambda s, c: make_driver("expert", s, c), runs=runs, seed=11,
                        sim_config=dataclasses.replace(SIM, route_length_m=150.0),
                        noise_config=NoiseConfig() if noise else None, batch_size=8,
                        progress=False)


def check_expert(results: list[EpisodeResult]) -> None:
    m = metrics(results)
    assert m["route_deviations"] == 0, [r.deviation for r in results if r.deviation]
    assert all(r.deviation is None for r in results)
    decided = [c for r in results for c in r.crossings if c["correct"] is not None]
    assert decided and m["command_accuracy"] == 1.0
    assert all(c["taken"] == c["commanded"] for c in decided)
    for purpose, row in m["command_accuracy_by_purpose"].items():
        n = sum(c["commanded"] == purpose for c in decided)
        assert row == {"commanded": n, "correct": n, "accuracy": 1.0 if n else None}


@pytest.mark.slow
def test_the_expert_follows_its_route_on_the_track() -> None:
    check_expert(expert_results(narrow_track(), runs=4, noise=False))


@pytest.mark.slow
@pytest.mark.parametrize("scene", [narrow_track, parking_lot], ids=["track", "lot"])
def test_the_expert_never_deviates_even_with_steering_noise(scene: Any) -> None:
    check_expert(expert_results(scene(), runs=24, noise=True))


def test_a_dataset_keeps_the_route_deviation_outcome(tmp_path: Path) -> None:
    ep = dataclasses.replace(synthetic_episode(0, 6, (8, 16, 3)), outcome="route_deviation")
    with DatasetWriter(tmp_path / "d.h5", scenes=[narrow_track()], image_shape=(8, 16, 3),
                       metadata={"configs": {}, "seeds": {"seed": 0}}) as w:
        w.write_episode(ep)
    with open_dataset(tmp_path / "d.h5") as ds:
        assert ds.episode(0)["outcome"] == "route_deviation"
        assert int(ds.episodes["outcome"][0]) == int(Outcome.ROUTE_DEVIATION) == 3
        assert ds.attrs["outcome_names"][3] == "route_deviation"
