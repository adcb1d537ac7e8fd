"""Routes over the road graph: alignment, choices, dead ends, projection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cildrive.sim.roadgraph import Edge, RoadGraph
from cildrive.sim.testing import junction


def test_route_from_pose_follows_heading_then_choice() -> None:
    g = RoadGraph(junction(zone_half_m=None))
    # Facing east on the west arm: drives towards the crossing (road cw backwards).
    edge, _ = g.locate(-25.0, 0.3, 0.1)
    assert edge == Edge("cw", False)
    succ = g.successors(edge)
    assert Edge("cw", True) not in succ  # never straight back
    assert len(succ) == 3
    for k, target in enumerate(succ):
        route = g.route(-25.0, 0.0, 0.0, length_m=40.0, choices=[k])
        assert route.edges[1] == target
        assert route.visits[0].node == "c"
        assert route.visits[0].arc_m == pytest.approx(25.0, abs=0.01)
        assert route.length_m == pytest.approx(40.0, abs=0.3)
        node = g.scene.node_by_id[g.head(target)]
        far_end = np.array([node.x, node.y])
        # The route heads to the chosen arm: its last point is 15 m along it from c.
        assert np.linalg.norm(route.points[-1]) == pytest.approx(15.0, abs=0.3)
        assert np.dot(route.points[-1], far_end) > 0


def test_route_points_dense_and_stops_at_dead_end() -> None:
    g = RoadGraph(junction(zone_half_m=None))
    route = g.route(-25.0, 0.0, 0.0, length_m=1000.0, choices=[0])
    steps = np.linalg.norm(np.diff(route.points, axis=0), axis=1)
    assert steps.max() <= 0.25 + 1e-9
    assert route.length_m == pytest.approx(55.0, abs=0.01)  # 25 m in, 30 m out: a dead end


def test_seeded_choices_repeat() -> None:
    g = RoadGraph(junction(zone_half_m=None))
    picks = {g.route(-25.0, 0.0, 0.0, length_m=40.0, rng=np.random.default_rng(s)).edges[1]
             for s in range(30)}
    assert len(picks) == 3
    a = g.route(-25.0, 0.0, 0.0, length_m=40.0, rng=np.random.default_rng(5))
    b = g.route(-25.0, 0.0, 0.0, length_m=40.0, rng=np.random.default_rng(5))
    assert np.array_equal(a.points, b.points)


def test_project_gives_arc_and_signed_lateral() -> None:
    g = RoadGraph(junction(zone_half_m=None))
    route = g.route(-25.0, 0.0, 0.0, length_m=20.0)
    s, lat = route.project(np.array([-20.0, 1.5]))
    assert s == pytest.approx(5.0, abs=1e-9)
    assert lat == pytest.approx(1.5, abs=1e-9)  # left of an eastbound route is +
    s, lat = route.project(np.array([-10.0, -0.5]))
    assert (s, lat) == pytest.approx((15.0, -0.5), abs=1e-9)
    # A window excludes what lies outside it.
    s, _ = route.project(np.array([-10.0, 0.0]), 0.0, 5.0)
    assert s <= 5.25
    assert route.headings_rad[0] == pytest.approx(0.0, abs=1e-12)
    assert math.isclose(route.arc_m[-1], route.length_m)
