"""The benchmark suites: named, versioned and frozen sets of scenes, runs and seeds.

A :class:`Suite` (``cildrive-v1``) is a tuple of :class:`Split` s, in order; each split is
a tuple of :class:`SceneRecipe` s (how to build each scene, deterministically), the runs
per scene, the root seed of its runs and the sim settings that go over
:func:`cildrive.rollout.harness.evaluation_sim_config`. ``cildrive benchmark``
(:mod:`cildrive.pipelines.benchmark`) drives them; ``docs/benchmark.md`` describes them.

**Frozen.** Once released a suite never changes: its scenes (their YAML digests are pinned
in ``tests/rollout/test_suite.py``), runs and seeds stay as they are, so that numbers
measured on it stay comparable. A change is a new suite (``cildrive-v2``) beside it.

Seeds: generated layouts come from :data:`cildrive.sim.generator.TEST_GENERATOR_SEEDS`
(reserved for testing); each scene's runs use the root seed ``split.seed + index`` of the
scene in its split, all in :data:`EVAL_SEEDS` (disjoint from collection seeds, which
start at 0), distinct per split.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from cildrive.core.errors import ConfigError
from cildrive.rollout.settings import EVALUATION_SEEDS
from cildrive.sim.builtin import FROZEN_BUILTINS, builtin_scene
from cildrive.sim.camera import AppearanceStyle
from cildrive.sim.config import StartMode
from cildrive.sim.generator import TEST_GENERATOR_SEEDS, VALIDATION_GENERATOR_SEEDS, generate_scene
from cildrive.sim.scene import GroundMaterial, Scene
from cildrive.sim.variants import add_agents, add_obstacles, redress

EVAL_SEEDS = EVALUATION_SEEDS  # root seeds of benchmark runs; collection: 0..
SPLIT_SEED_STRIDE = 10_000  # split k's scenes use seeds EVAL_SEEDS[0] + (k + 1) * stride + i

# Every split: starts anywhere on the road graph and routes through at least two
# intersection zones (part of the frozen suite).
SUITE_SIM_SETTINGS: dict[str, Any] = {"start_mode": StartMode.ANYWHERE,
                                      "min_route_intersections": 2}


@dataclass(frozen=True, kw_only=True)
class SceneRecipe:
    """How to build one scene of a split: ``kind`` is ``builtin`` (``base``),
    ``frozen_builtin`` (an earlier version of a built-in scene, ``base`` a key of
    :data:`cildrive.sim.builtin.FROZEN_BUILTINS`),
    ``generated`` (``base`` is the generator kind, ``seed`` its seed), ``redressed``
    (``base`` in ``road`` on ``offroad``), ``dense`` (``base`` with obstacles added by
    seed ``seed`` at ``per_100m``) or ``generated_agents`` (a generated scene with the
    pedestrians and car that seed ``seed`` adds, :func:`cildrive.sim.variants.add_agents`:
    ``generated:KIND:SEED:agents``)."""

    name: str
    kind: str
    base: str
    seed: int | None = None
    road: GroundMaterial | None = None
    offroad: GroundMaterial | None = None
    per_100m: float | None = None

    def build(self) -> Scene:
        """The scene; the same recipe gives the same scene."""
        if self.kind == "builtin":
            return builtin_scene(self.base)
        if self.kind == "frozen_builtin":
            return FROZEN_BUILTINS[self.base]()
        if self.kind == "generated":
            assert self.seed is not None
            return generate_scene(self.base, self.seed)
        if self.kind == "redressed":
            assert self.road is not None and self.offroad is not None
            return redress(builtin_scene(self.base), road=self.road, offroad=self.offroad,
                           name=self.name)
        if self.kind == "generated_agents":
            assert self.seed is not None
            base = generate_scene(self.base, self.seed)
            return add_agents(base, self.seed, name=self.name)
        if self.kind == "dense":
            assert self.seed is not None and self.per_100m is not None
            return add_obstacles(builtin_scene(self.base), self.seed, name=self.name,
                                 per_100m=self.per_100m)
        raise ConfigError(f"scene recipe {self.name!r}: unknown kind {self.kind!r}")


@dataclass(frozen=True, kw_only=True)
class Split:
    """One split: its scenes, runs per scene, root seed and sim settings."""

    name: str
    description: str
    scenes: tuple[SceneRecipe, ...]
    runs_per_scene: int
    seed: int  # scene i's runs use the root seed seed + i
    sim_overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def runs(self) -> int:
        return self.runs_per_scene * len(self.scenes)

    def scene_seed(self, index: int) -> int:
        return self.seed + index

    def sim_settings(self) -> dict[str, Any]:
        """The SimConfig overrides of this split: the suite's, then its own."""
        out = dict(SUITE_SIM_SETTINGS)
        out.update(self.sim_overrides)
        return out

    def scaled_runs(self, runs_scale: float) -> int:
        """Runs per scene at ``runs_scale`` (a smoke run), at least 1."""
        return max(1, round(self.runs_per_scene * runs_scale))


@dataclass(frozen=True, kw_only=True)
class Suite:
    """A named, versioned, frozen benchmark: its splits in order."""

    name: str
    version: int
    description: str
    splits: tuple[Split, ...]

    def split(self, name: str) -> Split:
        for s in self.splits:
            if s.name == name:
                return s
        raise ConfigError(f"--splits: suite {self.name} has no split {name!r} (it has "
                          f"{', '.join(s.name for s in self.splits)})")

    def select(self, names: list[str] | None) -> tuple[Split, ...]:
        """The named splits in the suite's order (all for ``None``)."""
        if not names:
            return self.splits
        wanted = {self.split(n).name for n in names}
        return tuple(s for s in self.splits if s.name in wanted)


def _split_seed(k: int) -> int:
    return EVAL_SEEDS[0] + (k + 1) * SPLIT_SEED_STRIDE


_G = GroundMaterial
_BUILTINS = ("narrow_track", "parking_lot")
# (layout, road, offroad): each built-in in five dressings; the first of each is a road
# lighter than the ground around it (concrete on dark asphalt)
_DRESSINGS = (
    ("narrow_track", _G.CONCRETE, _G.ASPHALT), ("narrow_track", _G.GRAVEL, _G.GRASS),
    ("narrow_track", _G.DIRT, _G.GRASS), ("narrow_track", _G.ASPHALT, _G.DIRT),
    ("narrow_track", _G.DIRT, _G.CONCRETE),
    ("parking_lot", _G.CONCRETE, _G.ASPHALT), ("parking_lot", _G.GRAVEL, _G.CONCRETE),
    ("parking_lot", _G.DIRT, _G.ASPHALT), ("parking_lot", _G.ASPHALT, _G.GRAVEL),
    ("parking_lot", _G.GRAVEL, _G.DIRT),
)
# obstacles added per 100 m of road; the lot has little road outside its zones (44 % of its
# drivable area is zones), so it takes more candidates to add about as many (6 and 9)
_DENSE = (("narrow_track", 4.0), ("parking_lot", 24.0))
_DENSE_SEEDS = (1, 2)

CILDRIVE_V1 = Suite(
    name="cildrive-v1", version=1,
    description="Conditional driving on the trained layouts, unseen layouts, unseen "
                "appearance and denser obstacles; about 140 runs per split.",
    splits=(
        Split(name="trained", description="the two built-in scenes the demo trains on",
              scenes=tuple(SceneRecipe(name=b, kind="builtin", base=b) for b in _BUILTINS),
              runs_per_scene=70, seed=_split_seed(0)),
        Split(name="unseen-layout",
              description="10 generated parking lots and 10 generated narrow tracks from "
                          "the generator seeds reserved for testing",
              scenes=tuple(
                  SceneRecipe(name=f"{kind}_seed{seed}", kind="generated", base=kind,
                              seed=seed)
                  for kind, seeds in (("parking_lot", TEST_GENERATOR_SEEDS[0:10]),
                                      ("narrow_track", TEST_GENERATOR_SEEDS[10:20]))
                  for seed in seeds),
              runs_per_scene=7, seed=_split_seed(1)),
        Split(name="unseen-appearance",
              description="the built-in layouts in other road and ground materials, under "
                          "random day or dusk light per run",
              scenes=tuple(SceneRecipe(name=f"{b}_{road}_on_{off}", kind="redressed", base=b,
                                       road=road, offroad=off)
                           for b, road, off in _DRESSINGS),
              runs_per_scene=14, seed=_split_seed(2),
              sim_overrides=(("randomize_appearance", True),
                             ("appearance_style", AppearanceStyle.DAY_OR_DUSK))),
        Split(name="dense",
              description="the built-in layouts with more cones, parked cars and pillars "
                          "standing into the roads",
              scenes=tuple(SceneRecipe(name=f"{b}_dense{seed}", kind="dense", base=b,
                                       seed=seed, per_100m=per)
                           for b, per in _DENSE for seed in _DENSE_SEEDS),
              runs_per_scene=35, seed=_split_seed(3)),
    ),
)

# The validation twin of cildrive-v1: the same kinds of splits on other scenes and seeds
# (generated layouts from VALIDATION_GENERATOR_SEEDS, other dressings, other obstacle
# seeds, run seeds half a million above the test suite's), fewer runs. Recipes and
# settings are chosen on it, so that cildrive-v1's numbers are not tuned on the test set.
VAL_SEED_OFFSET = 500_000
_VAL_DRESSINGS = (
    ("narrow_track", _G.GRAVEL, _G.ASPHALT), ("narrow_track", _G.CONCRETE, _G.GRASS),
    ("narrow_track", _G.ASPHALT, _G.GRAVEL),
    ("parking_lot", _G.DIRT, _G.GRASS), ("parking_lot", _G.CONCRETE, _G.GRAVEL),
    ("parking_lot", _G.ASPHALT, _G.CONCRETE),
)
_VAL_DENSE_SEEDS = (3,)
CILDRIVE_V1_VAL = Suite(
    name="cildrive-v1-val", version=1,
    description="Validation twin of cildrive-v1 (other generated layouts, dressings, "
                "obstacle and run seeds) for choosing recipes and settings; about 60 runs "
                "per split.",
    splits=(
        Split(name="trained", description="the two built-in scenes, other run seeds",
              scenes=tuple(SceneRecipe(name=b, kind="builtin", base=b) for b in _BUILTINS),
              runs_per_scene=30, seed=_split_seed(0) + VAL_SEED_OFFSET),
        Split(name="unseen-layout",
              description="6 generated parking lots and 6 generated narrow tracks from the "
                          "generator seeds reserved for validation",
              scenes=tuple(
                  SceneRecipe(name=f"{kind}_seed{seed}", kind="generated", base=kind,
                              seed=seed)
                  for kind, seeds in (("parking_lot", VALIDATION_GENERATOR_SEEDS[0:6]),
                                      ("narrow_track", VALIDATION_GENERATOR_SEEDS[6:12]))
                  for seed in seeds),
              runs_per_scene=5, seed=_split_seed(1) + VAL_SEED_OFFSET),
        Split(name="unseen-appearance",
              description="the built-in layouts in three other dressings each, under random "
                          "day or dusk light per run",
              scenes=tuple(SceneRecipe(name=f"{b}_{road}_on_{off}", kind="redressed", base=b,
                                       road=road, offroad=off)
                           for b, road, off in _VAL_DRESSINGS),
              runs_per_scene=10, seed=_split_seed(2) + VAL_SEED_OFFSET,
              sim_overrides=(("randomize_appearance", True),
                             ("appearance_style", AppearanceStyle.DAY_OR_DUSK))),
        Split(name="dense",
              description="the built-in layouts with more obstacles (another seed)",
              scenes=tuple(SceneRecipe(name=f"{b}_dense{seed}", kind="dense", base=b,
                                       seed=seed, per_100m=per)
                           for b, per in _DENSE for seed in _VAL_DENSE_SEEDS),
              runs_per_scene=30, seed=_split_seed(3) + VAL_SEED_OFFSET),
    ),
)

# cildrive-v2: cildrive-v1's four splits as they are, and a fifth with moving agents
# (issue 13): the two built-in dynamic scenes, and generated layouts with two pedestrians
# and a car crossing their roads, from test generator seeds no v1 split uses.
_DYNAMIC_BUILTINS = ("narrow_track_dynamic", "parking_lot_dynamic")


def _dynamic_split(description: str, seeds: range, runs: int, seed: int,
                   builtins: tuple[SceneRecipe, ...]) -> Split:
    half = len(seeds) // 2
    return Split(
        name="dynamic", description=description,
        scenes=(*builtins,
                *(SceneRecipe(name=f"{kind}_seed{sd}_agents", kind="generated_agents",
                              base=kind, seed=sd)
                  for kind, part in (("parking_lot", seeds[:half]),
                                     ("narrow_track", seeds[half:]))
                  for sd in part)),
        runs_per_scene=runs, seed=seed)


# cildrive-v2 pinned narrow_track_dynamic before it had its slow car ahead: that version
# is kept (frozen_builtin), so v2 stays as released; cildrive-v3 has the current one.
_V2_BUILTINS = (SceneRecipe(name="narrow_track_dynamic", kind="frozen_builtin",
                            base="narrow_track_dynamic@cildrive-v2"),
                SceneRecipe(name="parking_lot_dynamic", kind="builtin",
                            base="parking_lot_dynamic"))
_DYNAMIC_RECIPES = tuple(SceneRecipe(name=b, kind="builtin", base=b) for b in _DYNAMIC_BUILTINS)
_DYNAMIC_TEST = ("the two built-in dynamic scenes, and 4 generated parking lots and 4 "
                 "generated narrow tracks with two pedestrians and a car crossing their roads")
_DYNAMIC_VAL = ("the two built-in dynamic scenes (other run seeds), and 3 generated parking "
                "lots and 3 generated narrow tracks with agents")

CILDRIVE_V2 = Suite(
    name="cildrive-v2", version=2,
    description="cildrive-v1's four splits and a fifth, dynamic: pedestrians and cars "
                "crossing the roads of the built-in and of generated layouts.",
    splits=(*CILDRIVE_V1.splits, _dynamic_split(
        _DYNAMIC_TEST, TEST_GENERATOR_SEEDS[20:28], 14, _split_seed(4), _V2_BUILTINS)),
)
CILDRIVE_V2_VAL = Suite(
    name="cildrive-v2-val", version=2,
    description="Validation twin of cildrive-v2: cildrive-v1-val's splits and a dynamic "
                "split on other generated layouts and run seeds.",
    splits=(*CILDRIVE_V1_VAL.splits, _dynamic_split(
        _DYNAMIC_VAL, VALIDATION_GENERATOR_SEEDS[12:18], 8, _split_seed(4) + VAL_SEED_OFFSET,
        _V2_BUILTINS)),
)
# cildrive-v3: cildrive-v2 with today's narrow_track_dynamic (a slow car ahead, to follow
# or pass, beside the crossing pedestrian and car); every other scene, run and seed as v2.
CILDRIVE_V3 = Suite(
    name="cildrive-v3", version=3,
    description="cildrive-v2 with the slow car ahead in narrow_track_dynamic: v1's four "
                "splits and a dynamic one with pedestrians and cars crossing the roads, and "
                "a slow car to follow or pass.",
    splits=(*CILDRIVE_V1.splits, _dynamic_split(
        _DYNAMIC_TEST, TEST_GENERATOR_SEEDS[20:28], 14, _split_seed(4), _DYNAMIC_RECIPES)),
)
CILDRIVE_V3_VAL = Suite(
    name="cildrive-v3-val", version=3,
    description="Validation twin of cildrive-v3: cildrive-v2-val with the slow car ahead in "
                "narrow_track_dynamic.",
    splits=(*CILDRIVE_V1_VAL.splits, _dynamic_split(
        _DYNAMIC_VAL, VALIDATION_GENERATOR_SEEDS[12:18], 8, _split_seed(4) + VAL_SEED_OFFSET,
        _DYNAMIC_RECIPES)),
)

SUITES: dict[str, Suite] = {s.name: s for s in (CILDRIVE_V1, CILDRIVE_V1_VAL, CILDRIVE_V2,
                                                CILDRIVE_V2_VAL, CILDRIVE_V3,
                                                CILDRIVE_V3_VAL)}


def reserved_dressings(base: str) -> frozenset[tuple[GroundMaterial, GroundMaterial]]:
    """Every (road, offroad) pair in which some split of some suite (test or validation)
    redresses the built-in layout ``base``: a training set that redresses ``base`` must
    leave these out, or ``unseen-appearance`` would drive a dressing it trained in."""
    return frozenset((sc.road, sc.offroad) for suite in SUITES.values()
                     for split in suite.splits for sc in split.scenes
                     if sc.kind == "redressed" and sc.base == base
                     and sc.road is not None and sc.offroad is not None)


def get_suite(name: str) -> Suite:
    """A suite by name; ConfigError naming ``--suite`` if there is none."""
    try:
        return SUITES[name]
    except KeyError:
        raise ConfigError(f"--suite: unknown suite {name!r}; the suites are: "
                          f"{', '.join(SUITES)}") from None
