"""Every subcommand at least once through the real ``main()``, with what it promises."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
import yaml
from PIL import Image

from cildrive.cli.main import main
from cildrive.sim.builtin import BUILTIN_SCENES
from cildrive.sim.scene_io import dump_scene, load_scene, scene_schema
from cildrive.sim.testing import junction


def _json_out(capsys: pytest.CaptureFixture[str], argv: list[str]) -> object:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_scene_list_names_the_built_ins(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["scene", "list"]) == 0
    assert capsys.readouterr().out.split() == sorted(BUILTIN_SCENES)


def test_scene_validate_summarises_each_file(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "j.yaml"
    dump_scene(junction(), path)
    summary = _json_out(capsys, ["scene", "validate", str(path), "--json"])
    scene = load_scene(path)
    assert isinstance(summary, dict)
    assert summary["roads"] == len(scene.roads) and summary["starts"] == len(scene.starts)
    assert summary["intersections"] == len(scene.intersections)


@pytest.mark.slow
def test_scene_generate_is_one_set_of_bytes_per_seed(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.yaml", tmp_path / "b.yaml", tmp_path / "c.yaml"
    assert main(["scene", "generate", "--kind", "parking_lot", "--seed", "3", "-o", str(a)]) == 0
    assert main(["scene", "generate", "--kind", "parking_lot", "--seed", "3", "-o", str(b)]) == 0
    assert main(["scene", "generate", "--kind", "parking_lot", "--seed", "4", "-o", str(c)]) == 0
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()
    assert main(["scene", "generate", "--kind", "parking_lot", "--seed", "3", "-o", str(a)]) == 2
    assert load_scene(a).obstacles  # a lot with parked cars, loadable


def test_scene_export_round_trips_a_built_in(tmp_path: Path) -> None:
    out = tmp_path / "track.yaml"
    assert main(["scene", "export", "narrow_track", "-o", str(out)]) == 0
    again = load_scene(out)
    builtin = load_scene("narrow_track")
    assert len(again.roads) == len(builtin.roads) and again.starts == builtin.starts


def test_scene_schema_validates_a_scene_file(capsys: pytest.CaptureFixture[str],
                                             tmp_path: Path) -> None:
    schema = _json_out(capsys, ["scene", "schema"])
    assert schema == scene_schema()
    path = tmp_path / "j.yaml"
    dump_scene(junction(), path)
    jsonschema.validate(yaml.safe_load(path.read_text()), schema)


@pytest.mark.slow
def test_scene_show_and_camera_write_images(tmp_path: Path) -> None:
    show, cam = tmp_path / "map.png", tmp_path / "cam.png"
    assert main(["scene", "show", "parking_lot", "-o", str(show), "--dpi", "40"]) == 0
    assert main(["scene", "camera", "parking_lot", "-o", str(cam), "--width", "96",
                 "--height", "32"]) == 0
    frame = np.asarray(Image.open(cam))
    assert frame.shape == (32, 96, 3) and frame.std() > 1.0  # a picture, not one colour
    assert np.asarray(Image.open(show)).ndim == 3


@pytest.mark.slow
def test_bench_sim_and_collect_report_rates(capsys: pytest.CaptureFixture[str]) -> None:
    sim = _json_out(capsys, ["bench", "sim", "--envs", "2", "--steps", "3", "--repeats", "1",
                             "--width", "64", "--height", "32", "--json"])
    assert isinstance(sim, dict) and sim["fps"] > 0 and sim["envs"] == 2
    rec = _json_out(capsys, ["bench", "collect", "--episodes", "1", "--route-length", "15",
                             "--repeats", "1", "--json"])
    assert isinstance(rec, dict) and rec["frames_per_s"] > 0 and rec["bytes_per_frame"] > 0


def test_bench_train_times_the_real_step(capsys: pytest.CaptureFixture[str]) -> None:
    out = _json_out(capsys, ["bench", "train", "--config", "cpu", "--steps", "1", "--repeats",
                             "1", "--warmup", "0", "--set", "optim.batch_size=4", "--json"])
    assert isinstance(out, dict)
    assert out["train_images_per_s"] > 0 and out["batch_size"] == 4
