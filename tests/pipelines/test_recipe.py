"""``cildrive recipe generalist``: every stage at toy sizes through the real CLI, resumed
after a stage, refused on a folder of another plan, and exported as a small checkpoint
that ``pretrained:``-style loading and ``drive`` accept."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest
import torch

from cildrive.cli.main import main
from cildrive.core.errors import CildriveError
from cildrive.data.reader import Dataset
from cildrive.expert.driver import ExpertConfig
from cildrive.pipelines.recipe import (
    FULL,
    PLAN_FILE,
    QUICK,
    GeneralistPlan,
    dressed_builtins,
    expert_config,
    parse_plan_setting,
    round0_view,
    run_generalist,
    sim_settings,
    take_round0,
    training_dressings,
)
from cildrive.policy.checkpoint import load_checkpoint
from cildrive.rollout.suite import SUITES
from cildrive.sim.generator import VALIDATION_GENERATOR_SEEDS
from cildrive.sim.scene_io import load_scene
from cildrive.sim.variants import MATERIAL_PAIRS

TOY = dataclasses.replace(QUICK, scenes=2, dagger_scenes=1, lot_share=0.5, overrides=(
    "data.val_fraction=0.2", "model.input_height=24", "model.input_width=72",
    "optim.warmup_steps=0"), expert_overrides=("avoidance.margin_m=0.7",))


def test_plans_keep_off_the_benchmark_seeds() -> None:
    plan = GeneralistPlan(scenes=30, dagger_rounds=3, dagger_scenes=6)
    assert plan.round_scenes(0) == {"parking_lot": range(0, 20), "narrow_track": range(0, 10)}
    assert plan.round_scenes(1) == {"parking_lot": range(20, 24), "narrow_track": range(10, 12)}
    assert plan.round_scenes(3) == {"parking_lot": range(28, 32), "narrow_track": range(14, 16)}
    with pytest.raises(CildriveError, match="reserved seeds from 900000"):
        GeneralistPlan(scenes=VALIDATION_GENERATOR_SEEDS.start * 3 // 2)


def test_a_plan_names_only_validation_splits_that_exist() -> None:
    with pytest.raises(CildriveError, match="validation_splits: nope not in cildrive-v1-val"):
        GeneralistPlan(validation_splits=("nope",))
    with pytest.raises(CildriveError, match="validation_runs_scale"):
        GeneralistPlan(validation_runs_scale=-1.0)


def test_plan_settings_are_read_as_their_field_types() -> None:
    plan = FULL
    for text in ("scenes=200", "episodes_per_scene=1", "epochs=none", "lot_share=0.5",
                 "dagger_reuse_scenes=true", "randomize_appearance=false",
                 "benchmark_splits=unseen-layout, unseen-appearance"):
        plan = parse_plan_setting(plan, text)
    assert (plan.scenes, plan.episodes_per_scene, plan.epochs, plan.lot_share) == (
        200, 1, None, 0.5)
    assert plan.dagger_reuse_scenes and not plan.randomize_appearance
    assert plan.benchmark_splits == ("unseen-layout", "unseen-appearance")
    # every refusal names the key and why; the plan checks its own values too
    for text, why in (("scenes=x", "scenes: 'x' is not a valid int"),
                      ("nope=1", "expected KEY=VALUE with KEY one of scenes"),
                      ("scenes", "expected KEY=VALUE"),
                      ("randomize_appearance=maybe", "not a boolean"),
                      ("benchmark_splits=nope", "benchmark_splits: nope not in cildrive-v1"),
                      ("scenes=0", "at least 1")):
        with pytest.raises(CildriveError, match=why):
            parse_plan_setting(FULL, text)


def test_a_bad_plan_setting_stops_the_cli_before_any_work(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g"
    assert main(["recipe", "generalist", "--out", str(out), "--quick",
                 "--plan", "episodes_per_scene=two"]) != 0
    assert "--plan episodes_per_scene: 'two' is not a valid int" in capsys.readouterr().err
    assert not out.exists()


def test_the_study_keys_change_what_is_driven() -> None:
    # DAgger on the expert's own scenes: never more of a kind than the expert drove
    plan = GeneralistPlan(scenes=10, dagger_scenes=40, dagger_reuse_scenes=True)
    assert plan.round_scenes(1) == plan.round_scenes(0) == {
        "parking_lot": range(0, 7), "narrow_track": range(0, 3)}
    assert GeneralistPlan(scenes=200, dagger_scenes=40, dagger_reuse_scenes=True
                          ).round_scenes(2) == {"parking_lot": range(0, 27),
                                                "narrow_track": range(0, 13)}
    assert sim_settings(FULL)["randomize_appearance"] is True
    fixed = sim_settings(GeneralistPlan(randomize_appearance=False))
    assert fixed["randomize_appearance"] is False and fixed["start_mode"].value == "anywhere"


def test_expert_overrides_set_the_expert_of_every_stage() -> None:
    plan = parse_plan_setting(FULL, "expert_overrides=avoidance.margin_m=0.9, lookahead_base_m=3")
    expert = expert_config(plan)
    assert expert.avoidance is not None and expert.avoidance.margin_m == 0.9
    assert expert.lookahead_base_m == 3.0
    assert expert.avoidance.edge_margin_m == expert_config(FULL).avoidance.edge_margin_m
    assert expert_config(FULL) == ExpertConfig()
    for text, why in (("avoidance.nope=1", "expert_overrides: .*avoidance.nope: unknown key"),
                      ("avoidance.margin_m=-1", "expert_overrides: .*margin_m")):
        with pytest.raises(CildriveError, match=why):
            GeneralistPlan(expert_overrides=(text,))


def test_the_built_ins_are_dressed_only_in_pairs_no_suite_drives(tmp_path: Path) -> None:
    for base, own, n in (("narrow_track", ("asphalt", "grass"), 11),
                         ("parking_lot", ("asphalt", "concrete"), 12)):
        pairs = training_dressings(base)
        driven = {(sc.road, sc.offroad) for suite in SUITES.values()
                  for split in suite.splits for sc in split.scenes
                  if sc.kind == "redressed" and sc.base == base}
        assert len(driven) >= 8 and not driven & set(pairs)  # test and validation ones
        assert own not in {(str(r), str(o)) for r, o in pairs}
        assert len(pairs) == len(set(pairs)) == n and set(pairs) <= set(MATERIAL_PAIRS)
    plan = GeneralistPlan(builtin_dressings=2)
    paths = dressed_builtins(plan, tmp_path)
    assert len(paths) == 4
    first = [Path(p).read_bytes() for p in paths]
    assert [Path(p).read_bytes() for p in dressed_builtins(plan, tmp_path)] == first
    road, off = training_dressings("parking_lot")[1]
    lot = load_scene(paths[3])
    assert lot.name == f"parking_lot_{road}_on_{off}" and lot.ground.offroad == off
    assert {r.material for r in lot.roads} == {road}
    assert dressed_builtins(GeneralistPlan(builtin_dressings=0), tmp_path) == ()
    assert dressed_builtins(GeneralistPlan(randomize_appearance=False), tmp_path) == ()


def _stop_at_training(line: str) -> None:
    if line.startswith("[2/"):
        raise KeyboardInterrupt


def _fake_run(folder: Path, plan: GeneralistPlan, stages: tuple[str, ...]) -> None:
    """A recipe folder as a finished round 0 leaves it (the files are placeholders)."""
    (folder / "data").mkdir(parents=True)
    (folder / "data" / "expert_generated.h5").write_bytes(b"expert data")
    for sub in ("train", "validation"):
        (folder / sub / "round0").mkdir(parents=True)
        (folder / sub / "round0" / "best.pt").write_bytes(b"weights")
    record = {"collect_expert": {"files": [str(folder / "data" / "expert_generated.h5")],
                                 "frames": 3},
              "train_round0": {"best": str(folder / "train" / "round0" / "best.pt")},
              "validate_round0": {"report": str(folder / "validation" / "round0" / "r.json"),
                                  "rows": []}}
    (folder / PLAN_FILE).write_text(json.dumps({
        "plan": json.loads(json.dumps(dataclasses.asdict(plan))),
        "stages": {k: record[k] for k in stages}}))


def test_round0_is_taken_only_from_a_run_that_agrees_on_what_round0_reads(
        tmp_path: Path) -> None:
    plan = json.loads(json.dumps(dataclasses.asdict(TOY)))
    # the DAgger rounds' and the benchmark's keys may differ; the expert's may not
    later = {**plan, "dagger_builtin_episodes": 9, "dagger_rounds": 3,
             "benchmark_runs_scale": 1.0}
    assert round0_view(later) == round0_view(plan)
    assert round0_view({**plan, "episodes_per_scene": 2}) != round0_view(plan)
    # dressings without expert episodes in them are no dressings for round 0
    assert round0_view({**plan, "builtin_dressings": 12, "builtin_dressing_episodes": 0}) \
        == round0_view({**plan, "builtin_dressings": 0, "builtin_dressing_episodes": 5})

    src, out = tmp_path / "a", tmp_path / "b"
    _fake_run(src, TOY, ("collect_expert", "train_round0", "validate_round0"))
    with pytest.raises(CildriveError, match=r"episodes_per_scene: 1 there, 2 here") as err:
        take_round0(src, out, {**plan, "episodes_per_scene": 2})
    assert str(src / PLAN_FILE) in str(err.value)
    assert not out.exists()  # nothing written before every check passed
    with pytest.raises(CildriveError, match="episodes_per_scene"):  # nor by the recipe
        run_generalist(out, plan=dataclasses.replace(TOY, episodes_per_scene=2),
                       progress=False, say=lambda s: None, round0_from=src)
    assert not out.exists()
    with pytest.raises(CildriveError, match="is --out itself"):
        take_round0(src, src, later)
    with pytest.raises(CildriveError, match="no readable recipe run"):
        take_round0(tmp_path / "nothing", out, later)
    (src / "data" / "expert_generated.h5").unlink()
    with pytest.raises(CildriveError, match="round 0's files are missing"):
        take_round0(src, out, later)
    assert not out.exists()
    half = tmp_path / "half"
    _fake_run(half, TOY, ("collect_expert",))
    with pytest.raises(CildriveError, match="round 0 is not finished there"):
        take_round0(half, out, later)


def test_round0_taken_from_another_run_lands_under_out(tmp_path: Path) -> None:
    src, out = tmp_path / "a", tmp_path / "b"
    _fake_run(src, TOY, ("collect_expert", "train_round0"))
    (out / "data").mkdir(parents=True)
    later = {**json.loads(json.dumps(dataclasses.asdict(TOY))), "dagger_builtin_episodes": 9}
    stages = take_round0(src, out, later)
    assert set(stages) == {"collect_expert", "train_round0"}  # what was finished there
    assert stages["collect_expert"]["files"] == [str(out / "data" / "expert_generated.h5")]
    assert stages["train_round0"]["best"] == str(out / "train" / "round0" / "best.pt")
    assert all(v["copied_from"] == str(src) for v in stages.values())
    assert (out / "data" / "expert_generated.h5").read_bytes() == b"expert data"
    assert (out / "train" / "round0" / "best.pt").read_bytes() == b"weights"
    assert not (out / "validation").exists()
    # the source is untouched, and taking it again (an interrupted copy) replaces the copy
    assert json.loads((src / PLAN_FILE).read_text())["stages"]["train_round0"]["best"] \
        == str(src / "train" / "round0" / "best.pt")
    assert take_round0(src, out, later) == stages


@pytest.mark.slow  # collects on 6 scenes, trains twice (about 50 s)
def test_the_recipe_runs_resumes_and_exports(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g"
    # a run stopped inside its first stage resumes (recipe.json is written up front)
    with pytest.raises(KeyboardInterrupt):
        run_generalist(out, plan=TOY, progress=False, say=_stop_at_training)
    assert json.loads((out / PLAN_FILE).read_text())["stages"].keys() == {"collect_expert"}
    lines: list[str] = []
    record = run_generalist(out, plan=TOY, progress=False, say=lines.append)
    assert sum("done before; kept" in s for s in lines) == 1
    stages = record["stages"]
    assert set(stages) == {"collect_expert", "train_round0", "validate_round0",
                           "collect_dagger1", "train_round1", "validate_round1", "select",
                           "export"}
    # the round shipped is the one the validation suite scored best (never the test's)
    scores = [stages[f"validate_round{k}"] for k in (0, 1)]
    assert all(v["rows"] and v["rows"][0]["split"] == "trained" for v in scores)
    best = max((0, 1), key=lambda k: (scores[k]["mean_success_pct"],
                                      -scores[k]["mean_crashes_per_100"], k))
    assert stages["select"]["round"] == best
    assert stages["select"]["checkpoint"] == stages[f"train_round{best}"]["best"]
    assert (out / "validation" / "round1" / "report.json").exists()
    assert stages["collect_expert"]["generator_seeds"] == {"parking_lot": [0, 0],
                                                           "narrow_track": [0, 0]}
    assert stages["collect_dagger1"]["generator_seeds"] == {"parking_lot": [1, 1]}
    names = sorted(p.name for p in (out / "data").iterdir())
    assert names == ["dagger1_builtin.h5", "dagger1_dressed.h5", "dagger1_generated.h5",
                     "expert_builtin.h5", "expert_dressed.h5", "expert_generated.h5"]
    dressed = [f"{b}_{r}_on_{o}" for b in ("narrow_track", "parking_lot")
               for r, o in training_dressings(b)[:1]]
    assert sorted(p.stem for p in (out / "scenes").iterdir()) == dressed
    with Dataset(out / "data" / "expert_dressed.h5") as ds:
        assert sorted(ds.scene_names) == dressed
    for name in names:  # the plan's expert drove (or labelled) every file
        with Dataset(out / "data" / name) as ds:
            assert ds.metadata["configs"]["expert"]["avoidance"]["margin_m"] == 0.7, name
    ck = load_checkpoint(out / "generalist.pt")
    assert "optimizer" not in ck and ck["recipe"]["plan"]["scenes"] == 2
    assert ck["recipe"]["stages"]["train_round1"]["best"].endswith("best.pt")
    assert ck["recipe"]["source_checkpoint"] == stages["select"]["checkpoint"]
    small = (out / "generalist.pt").stat().st_size
    assert small < (out / "train" / "round1" / "best.pt").stat().st_size
    # the DAgger round was driven by round 0's policy and fine-tuned from it
    with open(out / "train" / "round1" / "config.yaml", encoding="utf-8") as f:
        assert "round0" in f.read()

    # a rerun finds every stage done and drives nothing
    again: list[str] = []
    run_generalist(out, plan=TOY, progress=False, say=again.append)
    assert sum("done before; kept" in s for s in again) == 6

    # another plan in the same folder is refused, and nothing is lost
    other = dataclasses.replace(TOY, episodes_per_scene=2)
    with pytest.raises(CildriveError, match="another plan"):
        run_generalist(out, plan=other, progress=False, say=lambda s: None)
    assert json.loads((out / PLAN_FILE).read_text())["plan"]["episodes_per_scene"] == 1

    # a plan that differs only in the benchmark's keys keeps every stage and adds the
    # benchmark, whose rows the export then carries (a --no-benchmark run, benchmarked)
    benched = dataclasses.replace(TOY, benchmark_runs_scale=0.01, benchmark_splits=("trained",))
    more: list[str] = []
    record = run_generalist(out, plan=benched, progress=False, say=more.append)
    assert sum("done before; kept" in s for s in more) == 6
    rows = record["stages"]["benchmark"]["rows"]
    assert [r["split"] for r in rows] == ["trained"] and rows[0]["runs"] >= 1
    assert load_checkpoint(out / "generalist.pt")["recipe"]["benchmark"] == rows
    assert json.loads((out / PLAN_FILE).read_text())["plan"]["benchmark_runs_scale"] == 0.01

    # one more DAgger round: rounds 0 and 1 stand, round 2 runs, the choice is made again
    longer = dataclasses.replace(benched, dagger_rounds=2)
    more = []
    record = run_generalist(out, plan=longer, progress=False, say=more.append)
    assert sum("done before; kept" in s for s in more) == 6
    stages = record["stages"]
    assert {"collect_dagger2", "train_round2", "validate_round2", "select", "benchmark",
            "export"} <= set(stages)
    assert stages["collect_dagger2"]["generator_seeds"] == {"parking_lot": [2, 2]}
    with open(out / "train" / "round2" / "config.yaml", encoding="utf-8") as f:
        assert "round1" in f.read()  # fine-tuned from round 1
    # and back to one round: its stages stand, round 2's are forgotten, nothing is driven
    fewer: list[str] = []
    record = run_generalist(out, plan=benched, progress=False, say=fewer.append)
    assert sum("done before; kept" in s for s in fewer) == 6
    assert not any(k.endswith("2") for k in record["stages"])
    assert record["stages"]["select"]["round"] in (0, 1)

    # a run with other DAgger settings takes this run's round 0 instead of computing it
    # (through the CLI), and computes its own DAgger round from round 0's policy
    taken = tmp_path / "g2"
    assert main(["recipe", "generalist", "--out", str(taken), "--quick", "--no-progress",
                 "--round0-from", str(out), "--plan", "scenes=2", "--plan", "dagger_scenes=1",
                 "--plan", "lot_share=0.5", "--plan", "dagger_builtin_episodes=2",
                 "--plan", "overrides=" + ",".join(TOY.overrides),
                 "--plan", "expert_overrides=" + ",".join(TOY.expert_overrides)]) == 0
    said = capsys.readouterr().out
    assert said.count("done before; kept") == 3 and "taken from" in said
    stages = json.loads((taken / PLAN_FILE).read_text())["stages"]
    assert stages["collect_expert"]["copied_from"] == str(out)
    assert "copied_from" not in stages["collect_dagger1"]
    assert stages["collect_dagger1"]["generator_seeds"] == {"parking_lot": [1, 1]}
    for name in ("expert_generated.h5", "expert_builtin.h5", "expert_dressed.h5"):
        assert (taken / "data" / name).read_bytes() == (out / "data" / name).read_bytes()
    with open(taken / "train" / "round1" / "config.yaml", encoding="utf-8") as f:
        assert str(taken / "train" / "round0") in f.read()  # fine-tuned from the copy
    with Dataset(taken / "data" / "dagger1_builtin.h5") as ds:
        with Dataset(out / "data" / "dagger1_builtin.h5") as first:
            assert len(ds.episodes) > len(first.episodes)  # 2 episodes a scene, not 1

    # the exported checkpoint drives a generated scene through the CLI
    video = tmp_path / "run.gif"
    assert main(["drive", "--checkpoint", str(out / "generalist.pt"), "--scene",
                 "generated:parking_lot:5", "-o", str(video), "--route-length", "15"]) == 0
    assert video.stat().st_size > 0
    assert torch.load(out / "generalist.pt", weights_only=True)["format"] == "cildrive-checkpoint"


def _doc_value(text: str) -> object:
    """A FULL cell of the plan table as a value: numbers (``120,000``, ``2/3``), booleans,
    ``none``/``all``/``the config's`` as absent, anything else a name in backticks."""
    text = text.strip().strip("`")
    if text in ("none", "all", "the config's"):
        return None
    if text in ("true", "false"):
        return text == "true"
    if "/" in text:
        a, b = text.split("/")
        return float(a) / float(b)
    try:
        return float(text.replace(",", ""))
    except ValueError:
        return text


def test_the_docs_plan_table_is_the_full_plan() -> None:
    doc = Path(__file__).resolve().parents[2] / "docs" / "generalization.md"
    table = doc.read_text(encoding="utf-8").split("| plan key | FULL | meaning |", 1)[1]
    seen: set[str] = set()
    for line in table.splitlines()[2:]:
        if not line.startswith("|"):
            break
        keys_cell, values_cell = line.split("|")[1:3]
        keys = [k.strip().strip("`") for k in keys_cell.split(",")]
        values = values_cell.split(", ")
        assert len(keys) == len(values), line
        for key, text in zip(keys, values, strict=True):
            actual = getattr(FULL, key)
            actual = None if actual in ((), None) else actual
            expected = _doc_value(text)
            if isinstance(actual, tuple):  # a one-item list: its item in backticks
                assert (expected,) == actual, key
            elif isinstance(actual, (int, float)) and not isinstance(actual, bool):
                assert expected == pytest.approx(actual), key
            else:
                assert expected == actual, key
            seen.add(key)
    assert seen == {f.name for f in dataclasses.fields(GeneralistPlan)}
