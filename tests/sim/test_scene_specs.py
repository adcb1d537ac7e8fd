"""Generated-scene specs (``generated:KIND:SEED[:any-materials]``), ranges and remixed
materials: deterministic, loadable wherever a scene is named, and refused when malformed."""

from __future__ import annotations

import pytest

from cildrive.core.errors import SceneError
from cildrive.sim.generator import GeneratedSpec, expand_range, generate_scene, parse_spec
from cildrive.sim.scene_io import load_scene, scene_to_yaml
from cildrive.sim.variants import MATERIAL_PAIRS, remix_materials


def test_a_spec_loads_the_generated_scene_itself() -> None:
    a = load_scene("generated:narrow_track:11")
    assert scene_to_yaml(a) == scene_to_yaml(generate_scene("narrow_track", 11))


def test_any_materials_redresses_deterministically_and_keeps_the_layout() -> None:
    base = generate_scene("narrow_track", 4)
    a = load_scene("generated:narrow_track:4:any-materials")
    b = load_scene("generated:narrow_track:4:any-materials")
    assert scene_to_yaml(a) == scene_to_yaml(b)
    pair = (a.roads[0].material, a.ground.offroad)
    assert pair in MATERIAL_PAIRS and pair[0] is not pair[1]
    assert {r.material for r in a.roads} == {pair[0]}
    assert a.drivable.equals(base.drivable) and a.obstacles == base.obstacles
    assert a.name == f"narrow_track_seed4_{pair[0]}_on_{pair[1]}"


def test_remixed_materials_cover_every_pair_over_seeds() -> None:
    base = generate_scene("narrow_track", 0)
    seen = {(s.roads[0].material, s.ground.offroad)
            for s in (remix_materials(base, seed) for seed in range(300))}
    assert seen == set(MATERIAL_PAIRS)  # 20 ordered pairs, each drawn in 300 seeds


def test_ranges_expand_in_seed_order() -> None:
    specs = expand_range("parking_lot:3-5", any_materials=True)
    assert [s.text for s in specs] == [f"generated:parking_lot:{k}:any-materials"
                                       for k in (3, 4, 5)]
    assert expand_range("narrow_track:7") == [GeneratedSpec("narrow_track", 7)]
    assert parse_spec("generated:parking_lot:9") == GeneratedSpec("parking_lot", 9)


@pytest.mark.parametrize(("text", "reason"), [
    ("generated:forest:3", "unknown scene kind 'forest'"),
    ("generated:parking_lot:-3", "the seed must be a non-negative integer"),
    ("generated:parking_lot:3:shiny", "not a generated-scene spec"),
    ("generated:parking_lot", "not a generated-scene spec"),
])
def test_a_bad_spec_is_one_error_naming_it(text: str, reason: str) -> None:
    with pytest.raises(SceneError) as err:
        load_scene(text)
    assert str(err.value).startswith(f"{text}: ") and reason in str(err.value)


@pytest.mark.parametrize(("text", "reason"), [
    ("parking_lot:5-2", "the range ends before it starts"),
    ("lake:0-3", "unknown scene kind 'lake'"),
    ("parking_lot:0..3", "expected KIND:A-B"),
    ("parking_lot:0-100000", "at most 100000 scenes"),
])
def test_a_bad_range_is_refused(text: str, reason: str) -> None:
    with pytest.raises(SceneError, match=reason):
        expand_range(text)
