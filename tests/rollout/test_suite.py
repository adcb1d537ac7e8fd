"""The frozen benchmark suite cildrive-v1: its scenes (pinned YAML digests), runs and seeds,
the reserved generator seeds, the dusk appearance; a slow check that the expert is fair."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cildrive.core.errors import ConfigError
from cildrive.pipelines.demo import DemoPlan
from cildrive.rollout.evaluate import run_evaluation
from cildrive.rollout.suite import (
    CILDRIVE_V1,
    CILDRIVE_V1_VAL,
    CILDRIVE_V2,
    CILDRIVE_V2_VAL,
    CILDRIVE_V3,
    CILDRIVE_V3_VAL,
    EVAL_SEEDS,
    SUITES,
    Suite,
    get_suite,
)
from cildrive.sim.builtin import builtin_scene
from cildrive.sim.camera import Appearance, AppearanceStyle
from cildrive.sim.config import SimConfig, StartMode
from cildrive.sim.generator import TEST_GENERATOR_SEEDS, VALIDATION_GENERATOR_SEEDS
from cildrive.sim.scene_io import dump_scene, scene_digest

# The first 16 hex digits of the SHA-256 of each scene's YAML. A failure here means the
# frozen suite changed: that is a new suite (cildrive-v2), not an edit of this table.
DIGESTS: dict[str, dict[str, str]] = {
    "trained": {
        "narrow_track": "12aa7ce57dcc3dce",
        "parking_lot": "9cbcde8b552b895f",
    },
    "unseen-layout": {
        "parking_lot_seed1000000": "539a1df94b2e749b",
        "parking_lot_seed1000001": "517a9035f65c1475",
        "parking_lot_seed1000002": "5679d30301357a89",
        "parking_lot_seed1000003": "5f58a6946681f7b7",
        "parking_lot_seed1000004": "372021579e90d0af",
        "parking_lot_seed1000005": "452e106be3002242",
        "parking_lot_seed1000006": "eed5e596f262c6c0",
        "parking_lot_seed1000007": "8fd85d01231d0ddf",
        "parking_lot_seed1000008": "847a030ba13a9770",
        "parking_lot_seed1000009": "35610279bfd5fbdc",
        "narrow_track_seed1000010": "f64e8066d80ac881",
        "narrow_track_seed1000011": "79b64967f08c885d",
        "narrow_track_seed1000012": "fd78a33f9b7b4d00",
        "narrow_track_seed1000013": "31472c5f7f5be52f",
        "narrow_track_seed1000014": "2cbee3391b578ffc",
        "narrow_track_seed1000015": "fa9276a15ddef4c1",
        "narrow_track_seed1000016": "bfe32479b5555592",
        "narrow_track_seed1000017": "0c551836389ef98b",
        "narrow_track_seed1000018": "e79d5cace5cb5936",
        "narrow_track_seed1000019": "c9541a75ab8dcf13",
    },
    "unseen-appearance": {
        "narrow_track_concrete_on_asphalt": "06e3f6ba7a399a3a",
        "narrow_track_gravel_on_grass": "436194de6516fb56",
        "narrow_track_dirt_on_grass": "bb454c59d9e440d2",
        "narrow_track_asphalt_on_dirt": "80535b775e381e36",
        "narrow_track_dirt_on_concrete": "efc66664f0066f3f",
        "parking_lot_concrete_on_asphalt": "d09a8cbbeea24061",
        "parking_lot_gravel_on_concrete": "6d18b21a4277252a",
        "parking_lot_dirt_on_asphalt": "5e10c48f0f2e38b6",
        "parking_lot_asphalt_on_gravel": "454212630f2cd8a0",
        "parking_lot_gravel_on_dirt": "0ecddfc89cc98bf4",
    },
    "dense": {
        "narrow_track_dense1": "0906ec3c897b1dcf",
        "narrow_track_dense2": "a172470a3d9d8882",
        "parking_lot_dense1": "4ec84bbdaf94baf0",
        "parking_lot_dense2": "d4cce162ca881210",
    },
}
RUNS = {"trained": (2, 70), "unseen-layout": (20, 7), "unseen-appearance": (10, 14),
        "dense": (4, 35)}


@pytest.mark.parametrize("split", [
    "trained", pytest.param("unseen-layout", marks=pytest.mark.slow),
    pytest.param("unseen-appearance", marks=pytest.mark.slow), "dense"])
def test_scenes_are_frozen(split: str) -> None:
    got = {r.name: scene_digest(r.build())[:16] for r in CILDRIVE_V1.split(split).scenes}
    assert got == DIGESTS[split]


def test_splits_runs_and_order() -> None:
    assert [s.name for s in CILDRIVE_V1.splits] == list(RUNS)
    for s in CILDRIVE_V1.splits:
        assert (len(s.scenes), s.runs_per_scene) == RUNS[s.name]
        assert 140 <= s.runs <= 144
    assert SUITES == {"cildrive-v1": CILDRIVE_V1, "cildrive-v1-val": CILDRIVE_V1_VAL,
                      "cildrive-v2": CILDRIVE_V2, "cildrive-v2-val": CILDRIVE_V2_VAL,
                      "cildrive-v3": CILDRIVE_V3, "cildrive-v3-val": CILDRIVE_V3_VAL}
    assert CILDRIVE_V1.version == 1


def test_seeds_are_reserved_and_disjoint() -> None:
    seen: set[int] = set()
    for s in CILDRIVE_V1.splits:
        seeds = {s.scene_seed(i) for i in range(len(s.scenes))}
        assert all(x in EVAL_SEEDS and x >= 1_000_000 for x in seeds)
        assert not seeds & seen, f"{s.name} shares root seeds with an earlier split"
        seen |= seeds
    # collection seeds start at 0 (collect --seed default, the demo's)
    plan = DemoPlan()
    assert plan.collect_seed not in EVAL_SEEDS
    assert plan.eval_seed in EVAL_SEEDS and plan.eval_seed not in seen  # the demo's own runs
    layouts = CILDRIVE_V1.split("unseen-layout").scenes
    assert {r.seed for r in layouts} <= set(TEST_GENERATOR_SEEDS)
    assert len({r.seed for r in layouts}) == 20
    assert sum(r.base == "parking_lot" for r in layouts) == 10
    assert plan.generated_seed not in TEST_GENERATOR_SEEDS  # no demo trains on it


def test_appearance_split_has_dusk_and_a_lighter_road() -> None:
    split = CILDRIVE_V1.split("unseen-appearance")
    settings = split.sim_settings()
    assert settings["randomize_appearance"] is True
    assert settings["appearance_style"] is AppearanceStyle.DAY_OR_DUSK
    pairs = {(r.road.value, r.offroad.value) for r in split.scenes if r.road and r.offroad}
    assert ("concrete", "asphalt") in pairs  # a road lighter than the ground around it
    assert {"gravel", "dirt"} <= {road for road, _ in pairs}
    SimConfig(**settings)  # valid settings


def test_every_split_starts_anywhere_on_routes_through_two_zones() -> None:
    for s in CILDRIVE_V1.splits:
        cfg = SimConfig(**s.sim_settings())
        assert cfg.start_mode is StartMode.ANYWHERE
        assert cfg.min_route_intersections == 2


def test_unknown_names_are_one_line_config_errors() -> None:
    with pytest.raises(ConfigError, match="--suite: unknown suite 'v9'"):
        get_suite("v9")
    with pytest.raises(ConfigError, match=r"--splits: .* no split 'nope'"):
        CILDRIVE_V1.select(["trained", "nope"])
    assert [s.name for s in CILDRIVE_V1.select(["dense", "trained"])] == ["trained", "dense"]


def test_appearance_styles() -> None:
    day = Appearance.draw(AppearanceStyle.DAY, np.random.default_rng(5))
    assert day == Appearance.random(np.random.default_rng(5))  # the default is unchanged
    dusks = [Appearance.dusk(np.random.default_rng(k)) for k in range(20)]
    assert all(0.04 < d.sun_elevation_rad < 0.22 for d in dusks)  # a low sun
    assert all(d.sun_rgb[0] > d.sun_rgb[2] * 1.5 for d in dusks)  # warm
    assert all(max(d.sun_rgb) < 0.75 for d in dusks)  # dim
    assert Appearance.dusk(np.random.default_rng(3)) == Appearance.dusk(np.random.default_rng(3))
    mixed = [Appearance.draw(AppearanceStyle.DAY_OR_DUSK, np.random.default_rng(k))
             for k in range(200)]
    share = sum(m.sun_elevation_rad < 0.22 and m.sky_zenith_rgb[2] < 0.3 for m in mixed) / 200
    assert 0.2 < share < 0.5
    assert SimConfig().appearance_style is AppearanceStyle.DAY


@pytest.mark.slow
@pytest.mark.parametrize("split,index", [("trained", 1), ("unseen-layout", 3),
                                         ("unseen-layout", 14), ("unseen-appearance", 5),
                                         ("dense", 0), ("dense", 3)])
def test_expert_is_fair(split: str, index: int, tmp_path) -> None:  # type: ignore[no-untyped-def]
    s = CILDRIVE_V1.split(split)
    path = tmp_path / "scene.yaml"
    dump_scene(s.scenes[index].build(), path)
    report = run_evaluation(str(path), driver="expert", runs=24, batch_size=24,
                            seed=s.scene_seed(index),
                            sim_overrides=s.sim_settings(), progress=False).report
    assert report["success_rate"] >= 0.99, report["per_run"]


VAL_DIGESTS: dict[str, dict[str, str]] = {
    "trained": {"narrow_track": "12aa7ce57dcc3dce", "parking_lot": "9cbcde8b552b895f"},
    "unseen-layout": {
        "parking_lot_seed900000": "26ed4317f9e668df", "parking_lot_seed900001": "b6b1089c2155203c",
        "parking_lot_seed900002": "d17cb61febf77dec", "parking_lot_seed900003": "167d644b61e1e7e0",
        "parking_lot_seed900004": "f51e0f38b1853cb7", "parking_lot_seed900005": "ce8bda7b1a3f4f32",
        "narrow_track_seed900006": "21e8ccc7d1539c8e",
        "narrow_track_seed900007": "4a756e11875dbb73",
        "narrow_track_seed900008": "8f8a18a884d985fa",
        "narrow_track_seed900009": "d00066d25e162fa0",
        "narrow_track_seed900010": "74aea704d3bef998",
        "narrow_track_seed900011": "78162dc8f7df97f5"},
    "unseen-appearance": {
        "narrow_track_gravel_on_asphalt": "1b49e5dc65ee8eae",
        "narrow_track_concrete_on_grass": "65016330b7264f41",
        "narrow_track_asphalt_on_gravel": "7d1f86f32ca0e88b",
        "parking_lot_dirt_on_grass": "5da03af6c572814e",
        "parking_lot_concrete_on_gravel": "8852eec0571bd4a1",
        "parking_lot_asphalt_on_concrete": "55cd1c074d0b976e"},
    "dense": {"narrow_track_dense3": "20a299f6ff7fdaf8", "parking_lot_dense3": "44d01c1d22f65c31"},
}


@pytest.mark.parametrize("split", [
    "trained", pytest.param("unseen-layout", marks=pytest.mark.slow),
    pytest.param("unseen-appearance", marks=pytest.mark.slow), "dense"])
def test_the_validation_suite_is_frozen_too(split: str) -> None:
    got = {r.name: scene_digest(r.build())[:16] for r in CILDRIVE_V1_VAL.split(split).scenes}
    assert got == VAL_DIGESTS[split]


def test_validation_and_test_suites_share_no_scene_and_no_seed() -> None:
    test_names = {(s.name, r.name) for s in CILDRIVE_V1.splits for r in s.scenes
                  if r.kind != "builtin"}
    val_names = {(s.name, r.name) for s in CILDRIVE_V1_VAL.splits for r in s.scenes
                 if r.kind != "builtin"}
    assert not test_names & val_names
    seeds = [{s.scene_seed(i) for i in range(len(s.scenes))} for s in CILDRIVE_V1.splits]
    val_seeds = [{s.scene_seed(i) for i in range(len(s.scenes))} for s in CILDRIVE_V1_VAL.splits]
    assert not set().union(*seeds) & set().union(*val_seeds)
    layouts = CILDRIVE_V1_VAL.split("unseen-layout").scenes
    assert {r.seed for r in layouts} <= set(VALIDATION_GENERATOR_SEEDS)


# ------------------------------------------------------------------------ cildrive-v2
DYNAMIC_DIGESTS = {
    "cildrive-v2": {
        "narrow_track_dynamic": "247787c541b98fe1", "parking_lot_dynamic": "baff165ee86bc4ae",
        "parking_lot_seed1000020_agents": "68821fec0a147a3e",
        "parking_lot_seed1000021_agents": "c69fdd4c1210ef61",
        "parking_lot_seed1000022_agents": "6377868de368d5dd",
        "parking_lot_seed1000023_agents": "e2afab2a8b0a8b95",
        "narrow_track_seed1000024_agents": "b8a0ad2ca840b71f",
        "narrow_track_seed1000025_agents": "24c85276e31b50f8",
        "narrow_track_seed1000026_agents": "4370b8afea632411",
        "narrow_track_seed1000027_agents": "86d82b6ca44fdb5b"},
    "cildrive-v2-val": {
        "narrow_track_dynamic": "247787c541b98fe1", "parking_lot_dynamic": "baff165ee86bc4ae",
        "parking_lot_seed900012_agents": "fde2deae617d7dcf",
        "parking_lot_seed900013_agents": "51fd4e644cf44609",
        "parking_lot_seed900014_agents": "4812793a0c791fb2",
        "narrow_track_seed900015_agents": "55413341e57e5d79",
        "narrow_track_seed900016_agents": "b5b5ca6a6cb0906a",
        "narrow_track_seed900017_agents": "45676980d486a655"},
}
# cildrive-v3: v2 with today's narrow_track_dynamic (its slow car ahead); all else as v2
V3_NARROW_TRACK_DYNAMIC = "1951a7764befff04"
for _name in ("cildrive-v2", "cildrive-v2-val"):
    DYNAMIC_DIGESTS[_name.replace("v2", "v3")] = {
        **DYNAMIC_DIGESTS[_name], "narrow_track_dynamic": V3_NARROW_TRACK_DYNAMIC}


@pytest.mark.parametrize(("suite", "val", "version"),
                         [(CILDRIVE_V2, CILDRIVE_V2_VAL, 2), (CILDRIVE_V3, CILDRIVE_V3_VAL, 3)])
def test_v2_and_v3_keep_v1s_splits_and_add_a_frozen_dynamic_split(
        suite: Suite, val: Suite, version: int) -> None:
    assert suite.splits[:4] == CILDRIVE_V1.splits  # the same objects: v1 as it was
    assert val.splits[:4] == CILDRIVE_V1_VAL.splits
    assert suite.version == val.version == version
    for one in (suite, val):
        dyn = one.split("dynamic")
        assert [s.name for s in one.splits][-1] == "dynamic"
        built = {r.name: r.build() for r in dyn.scenes}
        got = {name: scene_digest(sc)[:16] for name, sc in built.items()}
        assert got == DYNAMIC_DIGESTS[one.name]
        assert all(sc.agents for sc in built.values())  # every scene has moving agents
        assert dyn.runs == (140 if one is suite else 64)


def test_v3_differs_from_v2_only_in_the_slow_car_ahead() -> None:
    old = CILDRIVE_V2.split("dynamic").scenes[0].build()
    new = CILDRIVE_V3.split("dynamic").scenes[0].build()
    assert new == builtin_scene("narrow_track_dynamic")
    assert [a.id for a in new.agents] == [*(a.id for a in old.agents), "slow_car"]
    assert new.agents[:len(old.agents)] == old.agents
    assert dataclasses.replace(new, agents=old.agents, description=old.description) == old
    v2, v3 = CILDRIVE_V2.split("dynamic"), CILDRIVE_V3.split("dynamic")
    assert (v2.seed, v2.runs_per_scene, v2.scenes[1:]) == (v3.seed, v3.runs_per_scene,
                                                           v3.scenes[1:])


def test_v2s_dynamic_seeds_are_reserved_and_unshared() -> None:
    for suite, generator in ((CILDRIVE_V2, TEST_GENERATOR_SEEDS),
                             (CILDRIVE_V2_VAL, VALIDATION_GENERATOR_SEEDS)):
        seen: set[int] = set()
        for s in suite.splits:
            seeds = {s.scene_seed(i) for i in range(len(s.scenes))}
            assert seeds <= set(EVAL_SEEDS) and not seeds & seen
            seen |= seeds
        dyn = suite.split("dynamic").scenes
        assert {r.seed for r in dyn if r.seed is not None} <= set(generator)
        used = {r.seed for s in suite.splits[:4] for r in s.scenes}
        assert not {r.seed for r in dyn if r.seed is not None} & used
    test = {CILDRIVE_V2.split("dynamic").scene_seed(i) for i in range(10)}
    val = {CILDRIVE_V2_VAL.split("dynamic").scene_seed(i) for i in range(8)}
    assert not test & val


@pytest.mark.slow
def test_the_expert_is_fair_on_a_generated_lot_with_agents(tmp_path) -> None:  # type: ignore[no-untyped-def]
    s = CILDRIVE_V2.split("dynamic")
    path = tmp_path / "scene.yaml"
    dump_scene(s.scenes[3].build(), path)
    report = run_evaluation(str(path), driver="expert", runs=24, batch_size=24,
                            seed=s.scene_seed(3),
                            sim_overrides=s.sim_settings(), progress=False).report
    assert report["success_rate"] >= 0.99, report["per_run"]
    assert report["agent_collisions"] == 0
