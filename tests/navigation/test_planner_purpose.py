"""The planner's commands on hand-made graphs, and purpose switching at alpha and beta."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cildrive.core.errors import ConfigError
from cildrive.core.purposes import DrivingPurpose
from cildrive.navigation.planner import GlobalPlanner, Plan, command_for
from cildrive.navigation.purpose import PurposeConfig, PurposeSelector
from cildrive.sim.scene import Scene
from cildrive.sim.testing import TEE_ARMS, junction


def plan_to(scene: Scene, start: tuple[float, float, float], arm: str) -> Plan:
    planner = GlobalPlanner(scene)
    edge, _ = planner.graph.locate(*start)
    succ = planner.graph.successors(edge)
    k = [planner.graph.head(e) for e in succ].index(arm)
    return planner.plan_from(*start, length_m=45.0, choices=[k])


@pytest.mark.parametrize(("arm", "command"), [("e", DrivingPurpose.STRAIGHT),
                                              ("n", DrivingPurpose.LEFT),
                                              ("s", DrivingPurpose.RIGHT)])
def test_four_way_crossing_commands(arm: str, command: DrivingPurpose) -> None:
    plan = plan_to(junction(), (-25.0, 0.0, 0.0), arm)
    assert len(plan.crossings) == 1
    c = plan.crossings[0]
    assert c.command is command
    assert c.entry_arc_m == pytest.approx(21.0, abs=0.3)  # the zone starts 4 m before c
    exit_dir = {"e": 0.0, "n": math.pi / 2, "s": -math.pi / 2}[arm]
    assert c.exit_heading_rad == pytest.approx(exit_dir, abs=1e-6)


def test_tee_from_the_stem_and_from_the_bar() -> None:
    tee = junction(TEE_ARMS)
    # Up the stem (heading north): east is a right turn, west a left turn.
    assert plan_to(tee, (0.0, -25.0, math.pi / 2), "e").crossings[0].command is DrivingPurpose.RIGHT
    assert plan_to(tee, (0.0, -25.0, math.pi / 2), "w").crossings[0].command is DrivingPurpose.LEFT
    # Along the bar, heading east: straight on, or right into the stem.
    assert plan_to(tee, (-25.0, 0.0, 0.0), "e").crossings[0].command is DrivingPurpose.STRAIGHT
    assert plan_to(tee, (-25.0, 0.0, 0.0), "s").crossings[0].command is DrivingPurpose.RIGHT


def test_command_thresholds() -> None:
    assert command_for(math.radians(44)) is DrivingPurpose.STRAIGHT
    assert command_for(math.radians(46)) is DrivingPurpose.LEFT
    assert command_for(-math.radians(90)) is DrivingPurpose.RIGHT


def left_turn_selector(**cfg: float) -> PurposeSelector:
    plan = plan_to(junction(), (-25.0, 0.0, 0.0), "n")
    return PurposeSelector(plan, PurposeConfig(**cfg))


def test_switches_on_at_alpha() -> None:
    sel = left_turn_selector()
    # The zone's west edge is x = -4: alpha = 0.7 m means the command starts at x = -4.7.
    assert sel.update(np.array([-10.0, 0.0, 0.0])) is DrivingPurpose.FOLLOW
    assert sel.update(np.array([-4.75, 0.0, 0.0])) is DrivingPurpose.FOLLOW
    assert sel.update(np.array([-4.65, 0.0, 0.0])) is DrivingPurpose.LEFT


def test_kept_until_heading_within_beta_inside_or_past_zone() -> None:
    sel = left_turn_selector()
    sel.update(np.array([-4.6, 0.0, 0.0]))
    # Inside the zone, turning: exit direction is north (pi/2); beta = 0.25 rad.
    assert sel.update(np.array([-1.0, 0.5, 0.8])) is DrivingPurpose.LEFT
    assert sel.update(np.array([0.0, 2.0, math.pi / 2 - 0.26])) is DrivingPurpose.LEFT
    assert sel.update(np.array([0.0, 2.5, math.pi / 2 - 0.24])) is DrivingPurpose.FOLLOW
    # And it stays follow afterwards: the crossing is done.
    assert sel.update(np.array([0.0, 8.0, math.pi / 2])) is DrivingPurpose.FOLLOW


def test_aligned_before_the_zone_does_not_end_the_command() -> None:
    # Heading already points at the exit direction, but the car has not entered the zone.
    sel = left_turn_selector()
    assert sel.update(np.array([-4.6, 0.0, math.pi / 2])) is DrivingPurpose.LEFT
    assert sel.update(np.array([-4.5, 0.0, math.pi / 2])) is DrivingPurpose.LEFT
    assert sel.update(np.array([-3.9, 0.2, math.pi / 2])) is DrivingPurpose.FOLLOW


def test_alpha_and_beta_are_configurable() -> None:
    sel = left_turn_selector(alpha_m=2.0, beta_rad=0.5)
    assert sel.update(np.array([-5.9, 0.0, 0.0])) is DrivingPurpose.LEFT
    sel.update(np.array([-1.0, 1.0, 0.9]))
    assert sel.update(np.array([0.0, 2.0, math.pi / 2 - 0.45])) is DrivingPurpose.FOLLOW


def test_pose_noise_needs_a_generator_and_is_seeded() -> None:
    plan = plan_to(junction(), (-25.0, 0.0, 0.0), "n")
    cfg = PurposeConfig(position_noise_m=0.5, yaw_noise_rad=0.1)
    with pytest.raises(ValueError, match="generator"):
        PurposeSelector(plan, cfg)
    xs = np.linspace(-8.0, -3.0, 40)
    runs = []
    for _ in range(2):
        sel = PurposeSelector(plan, cfg, rng=np.random.default_rng(3))
        runs.append([sel.update(np.array([x, 0.0, 0.0])) for x in xs])
    assert runs[0] == runs[1]
    clean = PurposeSelector(plan, PurposeConfig())
    first_clean = next(i for i, x in enumerate(xs)
                       if clean.update(np.array([x, 0.0, 0.0])) is DrivingPurpose.LEFT)
    first_noisy = runs[0].index(DrivingPurpose.LEFT)
    assert first_noisy != first_clean  # noise moves the switch


def test_bad_purpose_config() -> None:
    with pytest.raises(ConfigError, match=r"purpose\.alpha_m"):
        PurposeConfig(alpha_m=-1.0)
    with pytest.raises(ConfigError, match=r"purpose\.beta_rad"):
        PurposeConfig(beta_rad=4.0)
