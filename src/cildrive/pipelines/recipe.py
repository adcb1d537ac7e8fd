"""``cildrive recipe generalist``: a policy trained on many generated places, for any scene.

Stages, each written under ``DIR`` and skipped when a rerun finds it done (so an
interrupted recipe continues where it stopped; ``DIR/recipe.json`` records the plan and
which stages are done):

1. **expert data** (``data/expert_generated.h5``, ``data/expert_builtin.h5``,
   ``data/expert_dressed.h5``): the
   expert drives ``scenes`` generated scenes, ``lot_share`` of them parking lots and the
   rest narrow tracks (generator seeds ``0 ..`` of each kind, each redressed in materials
   drawn from its seed: ``any-materials``), the
   two built-in scenes, and the built-in layouts in up to ``builtin_dressings`` other
   dressings each (``scenes/*.yaml``; never one a benchmark suite drives:
   :func:`training_dressings`), from starts anywhere on the road graph, through at least two
   intersections, under random day or dusk light per episode, with steering noise in a
   share of the episodes;
2. **train** the ``generalist`` config on it (``train/round0``);
3. ``dagger_rounds`` times, **DAgger** across scenes (Ross et al. 2011): the current
   policy drives *new* generated scenes (the next seeds) and the built-ins, the expert
   labels every frame (``data/dagger<k>_*.h5``; a crash ends only that car's episode),
   and the policy is fine-tuned on everything so far (``train/round<k>``);
4. **validate** every round on the validation suite ``cildrive-v1-val`` at
   ``validation_runs_scale`` (``validation/round<k>/``, policy rows only) and **select**
   the round with the highest mean success over its splits (then the fewest crashes,
   then the later round): the round is a setting, chosen on validation, never on the
   benchmark's test runs. ``validation_runs_scale: 0`` skips this and keeps the last round;
5. **benchmark** the selected round on ``cildrive-v1`` (``benchmark/``), policy rows only;
6. **export** ``DIR/generalist.pt``: the weights and config without the optimizer, with
   the plan, the data's seeds, the validation rows, the selected round and the benchmark
   rows inside (``recipe`` key).

Seeds: generator seeds of training scenes lie below
:data:`cildrive.sim.generator.RESERVED_GENERATOR_SEEDS` (collect refuses those), collection
root seeds in :data:`cildrive.rollout.settings.COLLECTION_SEEDS`; the benchmark's own
seeds are disjoint from both. ``--quick`` (:data:`QUICK`) runs every stage at toy sizes;
its numbers mean nothing.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from cildrive.core.config import apply_override
from cildrive.core.errors import CildriveError, ConfigError
from cildrive.core.io import to_jsonable, write_json
from cildrive.expert.driver import ExpertConfig
from cildrive.pipelines.benchmark import (
    REPORT_NAME,
    BenchmarkRequest,
    row_headline,
    run_benchmark,
)
from cildrive.policy.checkpoint import load_checkpoint, save_checkpoint
from cildrive.rollout.collect import CollectRequest, collect
from cildrive.rollout.settings import COLLECTION_SEEDS
from cildrive.rollout.suite import get_suite, reserved_dressings
from cildrive.sim.builtin import builtin_scene
from cildrive.sim.camera import AppearanceStyle
from cildrive.sim.config import StartMode
from cildrive.sim.generator import VALIDATION_GENERATOR_SEEDS, GeneratedSpec
from cildrive.sim.scene import GroundMaterial
from cildrive.sim.scene_io import dump_scene
from cildrive.sim.variants import MATERIAL_PAIRS, redress
from cildrive.training.config import load_config
from cildrive.training.train import train

PLAN_FILE = "recipe.json"
VALIDATION_SUITE = "cildrive-v1-val"  # where the round is chosen
BENCHMARK_SUITE = "cildrive-v1"  # where the chosen round is reported
BUILTIN = ("narrow_track", "parking_lot")
KINDS = ("parking_lot", "narrow_track")
# Collection settings of every stage (the benchmark's starts and routes; random light)
SIM_SETTINGS: dict[str, Any] = {
    "start_mode": StartMode.ANYWHERE, "min_route_intersections": 2,
    "randomize_appearance": True, "appearance_style": AppearanceStyle.DAY_OR_DUSK}
# plan keys of the benchmark stage alone: a rerun that changes only these keeps every
# earlier stage and runs the benchmark and the export again (--no-benchmark, then with it)
BENCHMARK_KEYS = ("benchmark_runs_scale", "benchmark_splits")
# a rerun that changes dagger_rounds too (more rounds or fewer) keeps the stages of every
# round both plans share (round k depends on nothing of later rounds) and chooses again
ROUND_KEYS = ("dagger_rounds",)
# plan keys that round 0 (the expert data, its training and its validation) never reads:
# a run may take its round 0 from another run whose plan differs only in these
# (--round0-from), so that a change of the DAgger rounds costs no new expert data
LATER_KEYS = BENCHMARK_KEYS + ROUND_KEYS + (
    "dagger_scenes", "dagger_episodes_per_scene", "dagger_builtin_episodes",
    "dagger_builtin_dressing_episodes", "dagger_epochs", "dagger_samples",
    "dagger_reuse_scenes")
ROUND0_STAGES = ("collect_expert", "train_round0", "validate_round0")
KEEP_KEYS = ("model", "config", "camera_hw", "steering_bins", "data_provenance", "epoch",
             "metrics", "history")  # what the exported checkpoint keeps


def expert_config(plan: GeneralistPlan) -> ExpertConfig:
    """The expert of every stage: :class:`~cildrive.expert.driver.ExpertConfig`'s defaults
    with the plan's ``expert_overrides`` on top (``avoidance.margin_m=0.9``: dotted keys of
    the ``expert`` section of a collection config, docs/expert.md); CildriveError naming
    the key and the reason otherwise."""
    raw: dict[str, Any] = {}
    try:
        for item in plan.expert_overrides:
            apply_override(raw, item)
        return ExpertConfig.from_dict(raw)
    except ConfigError as exc:
        raise CildriveError(f"recipe: expert_overrides: {exc}") from None


@dataclasses.dataclass(frozen=True, kw_only=True)
class GeneralistPlan:
    """The sizes of each stage; :data:`FULL` and :data:`QUICK` are the shipped plans."""

    scenes: int = 60  # generated expert scenes (lots and tracks; seeds 0.. of each kind)
    lot_share: float = 2 / 3  # of them parking lots (shorter episodes, harder), rest tracks
    episodes_per_scene: int = 3  # expert episodes per generated scene
    builtin_episodes: int = 60  # expert episodes on each built-in scene
    # other dressings of each built-in layout (at most; dressed_builtins), driven in the
    # DAgger rounds only in FULL: with the crash weight, 95.8 against 92.1 % on
    # cildrive-v1-val (docs/generalization.md, "The built-ins' dressings in DAgger");
    # expert episodes in them (5 each) scored lower ("Tried and left out")
    builtin_dressings: int = 12
    builtin_dressing_episodes: int = 0  # expert episodes per dressing
    route_length_m: float = 100.0  # [m] at least; routes run on through 2 intersections
    noise_probability: float = 0.5  # share of expert episodes with steering noise
    expert_overrides: tuple[str, ...] = ()  # KEY=VALUE of the expert's ExpertConfig
    collect_seed: int = 0  # root seed of the expert data; DAgger round k uses seed + k
    config: str = "generalist"  # the training config
    # --set overrides of it. FULL draws the last 3 s before each crash 10 times as often
    # (DAgger's labelled failures): 92.1 against 88.8 % on cildrive-v1-val
    # (docs/generalization.md, "Crashes drawn more often"); QUICK and the demo keep 1
    overrides: tuple[str, ...] = ("data.crash_weight=10",)
    epochs: int | None = None  # None: the config's
    dagger_rounds: int = 2
    dagger_scenes: int = 30  # new generated scenes per round (the same lot share)
    dagger_episodes_per_scene: int = 3
    # per built-in scene and round: 60, not 30, gave the lot's pillar 1 hit in 22 passes
    # (5 before) and 96.3 against 95.8 % on cildrive-v1-val (docs/generalization.md,
    # "Twice the built-in episodes in DAgger")
    dagger_builtin_episodes: int = 60
    dagger_builtin_dressing_episodes: int = 4  # per dressing of a built-in and round
    dagger_epochs: int = 1  # fine-tuning epochs per round
    dagger_samples: int | None = 120_000  # frames drawn per fine-tuning epoch (None: all)
    batch_size: int = 8  # vehicles driven together
    workers: int = 2  # collection processes
    benchmark_runs_scale: float = 1.0  # 1: the comparable benchmark; 0: no benchmark
    validation_runs_scale: float = 0.25  # of cildrive-v1-val per round; 0: keep the last round
    validation_splits: tuple[str, ...] = ()  # of cildrive-v1-val; (): all of them
    benchmark_splits: tuple[str, ...] = ()  # of cildrive-v1; (): all of them
    randomize_appearance: bool = True  # materials per scene, light per episode; False: as built
    dagger_reuse_scenes: bool = False  # DAgger drives the expert's first scenes, not new ones

    def __post_init__(self) -> None:
        counts = (self.scenes, self.episodes_per_scene, self.batch_size, self.workers)
        if min(counts) < 1 or min(self.builtin_episodes, self.dagger_rounds,
                                  self.dagger_scenes, self.dagger_episodes_per_scene,
                                  self.dagger_builtin_episodes, self.builtin_dressings,
                                  self.builtin_dressing_episodes,
                                  self.dagger_builtin_dressing_episodes) < 0:
            raise CildriveError("recipe: scene, episode, batch and worker counts must be "
                                "at least 1 (DAgger and built-in counts at least 0)")
        if self.route_length_m <= 0 or not 0 <= self.noise_probability <= 1 \
                or not 0 <= self.lot_share <= 1:
            raise CildriveError("recipe: the route length must be > 0, the noise probability "
                                "and the lot share in [0, 1]")
        if self.benchmark_runs_scale < 0 or self.validation_runs_scale < 0:
            raise CildriveError("recipe: benchmark_runs_scale and validation_runs_scale "
                                "must be >= 0")
        for key, suite in (("validation_splits", VALIDATION_SUITE),
                           ("benchmark_splits", BENCHMARK_SUITE)):
            known = {s.name for s in get_suite(suite).splits}
            unknown = [s for s in getattr(self, key) if s not in known]
            if unknown:
                raise CildriveError(f"recipe: {key}: {', '.join(unknown)} not in {suite} "
                                    f"(its splits: {', '.join(sorted(known))})")
        last = self.round_scenes(self.dagger_rounds)
        last_seed = max((r.stop - 1 for r in last.values() if len(r)), default=0)
        if last_seed >= VALIDATION_GENERATOR_SEEDS.start:
            raise CildriveError(f"recipe: generator seeds up to {last_seed} would reach the "
                                f"reserved seeds from {VALIDATION_GENERATOR_SEEDS.start}")
        expert_config(self)  # a bad expert override is refused before any work
        if self.collect_seed + self.dagger_rounds not in COLLECTION_SEEDS:
            raise CildriveError(f"recipe: collection seeds must lie in {COLLECTION_SEEDS}")

    def _split(self, n: int) -> dict[str, int]:
        lots = int(n * self.lot_share + 0.5)  # half up: one scene of a half share is a lot
        return {"parking_lot": lots, "narrow_track": n - lots}

    def round_scenes(self, round_k: int) -> dict[str, range]:
        """Generator seeds of each kind that round ``round_k`` drives (0: the expert's)."""
        first, later = self._split(self.scenes), self._split(self.dagger_scenes)
        if round_k == 0:
            return {kind: range(0, first[kind]) for kind in KINDS}
        if self.dagger_reuse_scenes:  # the expert's scenes again (a study of scene counts)
            return {kind: range(0, min(first[kind], later[kind])) for kind in KINDS}
        return {kind: range(first[kind] + (round_k - 1) * later[kind],
                            first[kind] + round_k * later[kind]) for kind in KINDS}


FULL = GeneralistPlan()
QUICK = GeneralistPlan(scenes=3, episodes_per_scene=1, builtin_episodes=1,
                       builtin_dressings=1, builtin_dressing_episodes=1,
                       dagger_builtin_dressing_episodes=1,
                       route_length_m=30.0, epochs=1, dagger_rounds=1,
                       dagger_scenes=2, lot_share=0.5, dagger_episodes_per_scene=1,
                       dagger_builtin_episodes=1, dagger_epochs=1, batch_size=2,
                       workers=1, dagger_samples=None,
                       overrides=("data.val_fraction=0.2",), benchmark_runs_scale=0.0,
                       validation_runs_scale=0.01, validation_splits=("trained",))


def training_dressings(base: str) -> tuple[tuple[GroundMaterial, GroundMaterial], ...]:
    """The (road, offroad) pairs the recipe may redress the built-in layout ``base`` in:
    every pair of :data:`~cildrive.sim.variants.MATERIAL_PAIRS` but its own materials and
    those any benchmark suite redresses it in (test and validation), in that fixed order.
    So ``unseen-appearance`` stays unseen: it drives the layout in dressings it never
    trained in, as CARLA's benchmarks test in weathers disjoint from the training ones."""
    scene = builtin_scene(base)
    own = {(r.material, scene.ground.offroad) for r in scene.roads}
    reserved = reserved_dressings(base)
    return tuple(p for p in MATERIAL_PAIRS if p not in reserved and p not in own)


def dressed_builtins(plan: GeneralistPlan, folder: Path) -> tuple[str, ...]:
    """The scene files of the built-ins in the plan's first ``builtin_dressings`` training
    dressings each (:func:`training_dressings`), written to ``folder`` (the same bytes on
    every call); () when the plan has none or turns appearance randomisation off."""
    if not plan.randomize_appearance or plan.builtin_dressings == 0:
        return ()
    folder.mkdir(parents=True, exist_ok=True)
    paths: list[str] = []
    for base in BUILTIN:
        for road, off in training_dressings(base)[:plan.builtin_dressings]:
            name = f"{base}_{road}_on_{off}"
            path = folder / f"{name}.yaml"
            dump_scene(redress(builtin_scene(base), road=road, offroad=off, name=name),
                       path, force=True)
            paths.append(str(path))
    return tuple(paths)


def sim_settings(plan: GeneralistPlan) -> dict[str, Any]:
    """The collection's sim overrides: :data:`SIM_SETTINGS`, without the random light
    where the plan turns appearance randomisation off."""
    settings = dict(SIM_SETTINGS)
    if not plan.randomize_appearance:
        settings["randomize_appearance"] = False
        settings["appearance_style"] = AppearanceStyle.DAY
    return settings


def parse_plan_setting(plan: GeneralistPlan, text: str) -> GeneralistPlan:
    """``plan`` with one field set from ``KEY=VALUE`` (``--plan``); the value is read as
    the field's type (``a,b`` for a tuple, ``none`` for an optional); CildriveError naming
    the key and the reason otherwise."""
    key, sep, value = text.partition("=")
    key, value = key.strip(), value.strip()
    fields = {f.name: f for f in dataclasses.fields(GeneralistPlan)}
    if not sep or key not in fields:
        raise CildriveError(f"--plan {text!r}: expected KEY=VALUE with KEY one of "
                            f"{', '.join(fields)}")
    old = getattr(plan, key)
    kind = str(fields[key].type)
    new: Any
    try:
        if value.lower() in ("none", "null") and "None" in kind:
            new = None
        elif kind.startswith("tuple"):
            new = tuple(v.strip() for v in value.split(",") if v.strip())
        elif kind == "bool":
            if value.lower() not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError("not a boolean (true or false)")
            new = value.lower() in ("true", "1", "yes")
        elif kind.startswith("int"):
            new = int(value)
        elif kind.startswith("float"):
            new = float(value)
        else:
            new = type(old)(value) if old is not None else value
    except ValueError as exc:
        raise CildriveError(f"--plan {key}: {value!r} is not a valid {kind} ({exc})") from None
    return dataclasses.replace(plan, **{key: new})


class _Record:
    """``DIR/recipe.json``: the plan and the stages done, rewritten after each stage."""

    def __init__(self, out: Path, plan: GeneralistPlan, force: bool):
        self.path = out / PLAN_FILE
        plan_dict = to_jsonable(dataclasses.asdict(plan))
        self.data: dict[str, Any] = {"plan": plan_dict, "stages": {}}
        if self.path.exists() and not force:
            try:
                old = json.loads(self.path.read_text(encoding="utf-8"))
                same = old["plan"] == plan_dict
                stages = dict(old["stages"])
                resumable = _without(old["plan"], BENCHMARK_KEYS + ROUND_KEYS) \
                    == _without(plan_dict, BENCHMARK_KEYS + ROUND_KEYS)
                shared = min(int(old["plan"]["dagger_rounds"]), plan.dagger_rounds)
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise CildriveError(f"{self.path}: unreadable ({exc}); pass --force to start "
                                    f"the recipe over") from None
            if not same and not resumable:
                raise CildriveError(f"{self.path}: {out} holds a recipe run with another "
                                    f"plan; pass --force to start over, or another --out")
            if not same:  # the rounds both plans have stand; select, benchmark, export again
                stages = {k: v for k, v in stages.items() if _round_of(k) <= shared}
            self.data["stages"] = stages
        elif out.exists() and any(out.iterdir()) and not force:
            raise CildriveError(f"--out: {out} is not empty and holds no recipe run; pass "
                                f"--force to replace what is there")

    def done(self, stage: str) -> dict[str, Any] | None:
        value = self.data["stages"].get(stage)
        return value if isinstance(value, dict) else None

    def finish(self, stage: str, info: dict[str, Any]) -> None:
        self.data["stages"][stage] = to_jsonable(info)
        self.save()

    def save(self) -> None:
        write_json(self.path, self.data, indent=1)


def _without(plan: dict[str, Any], keys: tuple[str, ...]) -> dict[str, Any]:
    return {k: v for k, v in plan.items() if k not in keys}


def round0_view(plan: dict[str, Any]) -> dict[str, Any]:
    """What round 0 reads of a plan (as recipe.json stores it): every key but
    :data:`LATER_KEYS`, and the expert's dressings as none at all where either of their
    count or their episodes is 0 (no dressed expert data either way)."""
    view = _without(plan, LATER_KEYS)
    if not view.get("builtin_dressings") or not view.get("builtin_dressing_episodes"):
        view["builtin_dressings"] = view["builtin_dressing_episodes"] = 0
    return view


def _moved(value: Any, old: str, new: str) -> Any:
    """``value`` (a stage's record) with every path string under folder ``old`` moved
    under ``new``."""
    if isinstance(value, dict):
        return {k: _moved(v, old, new) for k, v in value.items()}
    if isinstance(value, list):
        return [_moved(v, old, new) for v in value]
    if isinstance(value, str) and value.startswith(old + os.sep):
        return new + value[len(old):]
    return value


def _link_or_copy(src: Path, dst: Path) -> None:
    """``dst`` as a hard link of ``src`` where the file system allows (no second copy of
    a multi-GB dataset), else a copy; a ``dst`` already there (a copy interrupted before)
    is replaced."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    if dst.exists() or dst.is_symlink():
        dst.unlink()
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def take_round0(source: str | os.PathLike[str], out: Path, plan_dict: dict[str, Any],
                checked: Callable[[], None] = lambda: None) -> dict[str, Any]:
    """Round 0's finished stages of the recipe run in ``source``, with their files placed
    in ``out`` (datasets hard-linked where possible, the training and validation folders
    copied) and their paths moved there; each stage records ``copied_from``. CildriveError
    naming the folder and the reason when ``source`` holds no finished round 0 or its plan
    differs from ``plan_dict`` in anything round 0 reads (:func:`round0_view`). Nothing is
    written before every check has passed; then ``checked`` is called, and the files are
    placed."""
    src = Path(source)
    path = src / PLAN_FILE
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
        old_plan, stages = dict(old["plan"]), dict(old["stages"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise CildriveError(f"--round0-from: {path}: no readable recipe run there "
                            f"({exc})") from None
    if src.resolve() == out.resolve():
        raise CildriveError(f"--round0-from: {src} is --out itself")
    missing = [k for k in ROUND0_STAGES[:2] if not isinstance(stages.get(k), dict)]
    if missing:
        raise CildriveError(f"--round0-from: {path}: round 0 is not finished there (no "
                            f"{', '.join(missing)} stage)")
    a, b = round0_view(old_plan), round0_view(plan_dict)
    differ = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if differ:
        said = "; ".join(f"{k}: {a.get(k)!r} there, {b.get(k)!r} here" for k in differ)
        raise CildriveError(f"--round0-from: {path}: its plan differs from this one in what "
                            f"round 0 reads ({said}); only the DAgger rounds' and the "
                            f"benchmark's keys may differ")
    keep = {k: stages[k] for k in ROUND0_STAGES if isinstance(stages.get(k), dict)}
    # the folder as the source run recorded its paths (as it was named then)
    before = str(Path(keep["train_round0"]["best"]).parents[2])
    mapped = [Path(_moved(str(f), before, str(src))) for f in keep["collect_expert"]["files"]]
    absent = [str(f) for f in mapped if not f.is_file()]
    folders = [(src / "train" / "round0", out / "train" / "round0")]
    if "validate_round0" in keep:
        folders.append((src / "validation" / "round0", out / "validation" / "round0"))
    absent += [str(d) for d, _ in folders if not d.is_dir()]
    if absent:
        raise CildriveError(f"--round0-from: {src}: round 0's files are missing: "
                            f"{', '.join(absent)}")
    checked()
    for f in mapped:
        _link_or_copy(f, out / "data" / f.name)
    for d, target in folders:
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(d, target)
    return {k: {**_moved(v, before, str(out)), "copied_from": str(src)}
            for k, v in keep.items()}


def _stale_report(folder: Path) -> bool:
    """Whether ``folder`` holds a finished benchmark report of a stage that recipe.json
    does not hold (so of a plan before this one): the stage runs again over it. A partial
    one is resumed instead."""
    return (folder / REPORT_NAME).exists()


def _round_of(stage: str) -> float:
    """The round a stage of recipe.json belongs to (collect_expert: 0, train_round2: 2,
    collect_dagger1: 1); infinity for those after every round (select, benchmark, export)."""
    if stage == "collect_expert":
        return 0
    for prefix in ("collect_dagger", "train_round", "validate_round"):
        if stage.startswith(prefix) and stage[len(prefix):].isdigit():
            return int(stage[len(prefix):])
    return math.inf


def run_generalist(out_dir: str | os.PathLike[str], *, plan: GeneralistPlan = FULL,
                   force: bool = False, progress: bool = True,
                   say: Callable[[str], None] = print,
                   round0_from: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """Run (or continue) every stage (see the module docstring); returns recipe.json's
    contents. ``round0_from``: a recipe run whose round 0 this one takes instead of
    computing it (:func:`take_round0`), where this run has no round 0 yet."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise CildriveError(f"--out: {out} exists and is not a folder")
    config = load_config(plan.config, plan.overrides)  # fail before any work
    record = _Record(out, plan, force)
    if force and out.exists():
        for name in ("data", "scenes", "train", "validation", "benchmark", PLAN_FILE,
                     "generalist.pt"):
            target = out / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()
    if round0_from is not None and not record.done("collect_expert"):
        def started() -> None:  # a copy interrupted from here on is made again by a rerun
            out.mkdir(parents=True, exist_ok=True)
            record.save()

        taken = take_round0(round0_from, out, record.data["plan"], checked=started)
        record.data["stages"].update(taken)
        say(f"      round 0 ({', '.join(taken)}) taken from {round0_from}")
    (out / "data").mkdir(parents=True, exist_ok=True)
    record.save()  # from here on a rerun of the same plan resumes
    expert = expert_config(plan)
    dressed = dressed_builtins(plan, out / "scenes")  # once: every round drives the same
    rounds = plan.dagger_rounds
    validate = plan.validation_runs_scale > 0
    total = (2 + 2 * rounds + ((rounds + 1) if validate else 0)
             + (1 if plan.benchmark_runs_scale > 0 else 0) + 1)
    step = iter(range(1, total + 1))
    data: list[Path] = []
    t_all = time.perf_counter()

    def collect_stage(k: int, learner: Path | None) -> None:
        name = "expert" if k == 0 else f"dagger{k}"
        seeds = plan.round_scenes(k)
        per_scene = plan.episodes_per_scene if k == 0 else plan.dagger_episodes_per_scene
        builtin = plan.builtin_episodes if k == 0 else plan.dagger_builtin_episodes
        per_dressing = (plan.builtin_dressing_episodes if k == 0
                        else plan.dagger_builtin_dressing_episodes)
        specs = tuple(GeneratedSpec(kind, s, plan.randomize_appearance).text
                      for kind in KINDS for s in seeds[kind])
        files = [(out / "data" / f"{name}_generated.h5", specs, per_scene),
                 (out / "data" / f"{name}_builtin.h5", BUILTIN, builtin),
                 (out / "data" / f"{name}_dressed.h5", dressed, per_dressing)]
        files = [f for f in files if f[2] > 0 and f[1]]
        data.extend(f[0] for f in files)
        who = "the expert drives" if learner is None else "the policy drives, the expert labels"
        said = ", ".join(f"{len(r)} {kind.replace('_', ' ')}s (seeds {r.start}-{r.stop - 1})"
                         for kind, r in seeds.items() if len(r))
        also = (f", and {per_dressing} on each of {len(dressed)} other dressings of them"
                if dressed and per_dressing > 0 else "")
        say(f"[{next(step)}/{total}] {name}: {who}: {said} x {per_scene} episodes, and "
            f"{builtin} episodes on each built-in scene{also}")
        if record.done(f"collect_{name}"):
            say("      done before; kept")
            return
        t = time.perf_counter()
        frames = 0
        for path, scenes, episodes in files:
            summary = collect(CollectRequest(
                scenes=scenes, episodes=episodes, seed=plan.collect_seed + k, out=str(path),
                workers=plan.workers, batch_size=plan.batch_size,
                mode="resume" if path.exists() else "create",
                noise=learner is None and plan.noise_probability > 0,
                noise_probability=plan.noise_probability if learner is None else None,
                route_length_m=plan.route_length_m, progress=progress,
                expert=expert,
                sim_overrides=sim_settings(plan),
                checkpoint=str(learner) if learner is not None else None))
            frames += int(summary["frames"])
        seconds = time.perf_counter() - t
        record.finish(f"collect_{name}", {"files": [str(f[0]) for f in files],
                                          "frames": frames, "seconds": seconds,
                                          "generator_seeds": {
                                              kind: [r.start, r.stop - 1]
                                              for kind, r in seeds.items() if len(r)},
                                          "collect_seed": plan.collect_seed + k})
        say(f"      {frames} frames in {seconds:.0f} s")

    def train_stage(k: int, init: Path | None) -> Path:
        run = out / "train" / f"round{k}"
        epochs = plan.epochs if k == 0 else plan.dagger_epochs
        say(f"[{next(step)}/{total}] training round {k} on {len(data)} files"
            f"{' from round ' + str(k - 1) if init is not None else ''}")
        done = record.done(f"train_round{k}")
        if done:
            say("      done before; kept")
            return Path(done["best"])
        tune = [f"train.init_from={init}"]
        if plan.dagger_samples is not None:
            tune.append(f"data.samples_per_epoch={plan.dagger_samples}")
        cfg = config if init is None else load_config(config.to_dict(), tune)
        t = time.perf_counter()
        resume = (run / "last.pt").exists()
        result = train(data, None if resume else cfg, run, resume=resume, force=not resume,
                       progress=progress, epochs=epochs, say=lambda s: say(f"      {s}"))
        record.finish(f"train_round{k}", {"best": str(result.best_checkpoint),
                                          "seconds": time.perf_counter() - t,
                                          "last_epoch": result.history[-1]})
        return result.best_checkpoint

    def validate_stage(k: int, checkpoint: Path) -> dict[str, Any]:
        where = out / "validation" / f"round{k}"
        say(f"[{next(step)}/{total}] validating round {k} on {VALIDATION_SUITE} "
            f"(x{plan.validation_runs_scale:g} runs) -> {where}")
        done = record.done(f"validate_round{k}")
        if done:
            say("      done before; kept")
            return done
        t = time.perf_counter()
        report, path = run_benchmark(BenchmarkRequest(
            suite=VALIDATION_SUITE, out_dir=where, checkpoint=checkpoint,
            splits=plan.validation_splits or None, runs_scale=plan.validation_runs_scale,
            progress=progress, with_expert=False, batch_size=16,
            force=_stale_report(where)))
        rows = [row_headline(r) for r in report["rows"]]
        info = {"checkpoint": str(checkpoint), "report": str(path), "rows": rows,
                **_score(rows), "seconds": time.perf_counter() - t}
        record.finish(f"validate_round{k}", info)
        say(f"      mean success {info['mean_success_pct']:.1f} %, mean crashes "
            f"{info['mean_crashes_per_100']:.1f}/100 over {len(rows)} splits")
        return info

    collect_stage(0, None)
    best = train_stage(0, None)
    checkpoints = [best]
    scores = [validate_stage(0, best)] if validate else []
    for k in range(1, rounds + 1):
        collect_stage(k, best)
        best = train_stage(k, best)
        checkpoints.append(best)
        if validate:
            scores.append(validate_stage(k, best))
    chosen = len(checkpoints) - 1
    if validate:
        chosen = max(range(len(scores)), key=lambda k: (
            round(scores[k]["mean_success_pct"], 6), -round(scores[k]["mean_crashes_per_100"], 6),
            k))
        each = ", ".join(f"{sc['mean_success_pct']:.1f}" for sc in scores)
        say(f"      selected round {chosen} on {VALIDATION_SUITE}: mean success "
            f"{scores[chosen]['mean_success_pct']:.1f} % (rounds 0-{rounds}: {each})")
    record.finish("select", {"round": chosen, "checkpoint": str(checkpoints[chosen]),
                             "by": (f"highest mean success on {VALIDATION_SUITE}, then "
                                    "fewest crashes, then the later round") if validate
                             else "the last round (no validation)"})
    best = checkpoints[chosen]

    bench_rows = None
    if plan.benchmark_runs_scale > 0:
        say(f"[{next(step)}/{total}] benchmark cildrive-v1 (policy rows, round {chosen}) "
            f"-> {out / 'benchmark'}")
        done = record.done("benchmark")
        if done:
            say("      done before; kept")
            bench_rows = done["rows"]
        else:
            t = time.perf_counter()
            report, path = run_benchmark(BenchmarkRequest(
                suite=BENCHMARK_SUITE, splits=plan.benchmark_splits or None,
                out_dir=out / "benchmark", checkpoint=best, runs_scale=plan.benchmark_runs_scale,
                progress=progress, with_expert=False, batch_size=16,
                force=_stale_report(out / "benchmark")))
            bench_rows = [row_headline(r) for r in report["rows"]]
            record.finish("benchmark", {"report": str(path), "rows": bench_rows,
                                        "comparable": report["comparable"],
                                        "seconds": time.perf_counter() - t})
        for r in bench_rows:
            say(f"      {r['split']}: success {r['success_pct']:.1f} %, crashes "
                f"{r['crashes_per_100']:.1f}/100, deviations "
                f"{r['route_deviations_per_100']:.1f}/100")

    say(f"[{next(step)}/{total}] exporting {out / 'generalist.pt'}")
    final = export_generalist(best, out / "generalist.pt", plan=plan, record=record.data,
                              benchmark=bench_rows)
    record.finish("export", {"checkpoint": str(final), "seconds_total_this_call":
                             time.perf_counter() - t_all})
    say(f"wrote {final}")
    return record.data


def _score(rows: list[dict[str, Any]]) -> dict[str, float]:
    """The selection's measure of one round's validation rows: means over the splits."""
    n = max(len(rows), 1)
    return {"mean_success_pct": sum(float(r["success_pct"]) for r in rows) / n,
            "mean_crashes_per_100": sum(float(r["crashes_per_100"]) for r in rows) / n}


def export_generalist(checkpoint: str | os.PathLike[str], path: str | os.PathLike[str], *,
                      plan: GeneralistPlan, record: dict[str, Any],
                      benchmark: list[dict[str, Any]] | None) -> Path:
    """A small checkpoint of ``checkpoint``'s weights and config (no optimizer state), with
    the recipe (plan, stages, seeds) and the benchmark rows under ``recipe``."""
    ck = load_checkpoint(checkpoint)
    small = {k: ck[k] for k in KEEP_KEYS if k in ck}
    small["recipe"] = to_jsonable({
        "name": "generalist", "plan": dataclasses.asdict(plan),
        "stages": record.get("stages", {}), "benchmark": benchmark,
        "source_checkpoint": str(checkpoint),
        "command": "cildrive recipe generalist --out DIR"})
    return save_checkpoint(path, small)
