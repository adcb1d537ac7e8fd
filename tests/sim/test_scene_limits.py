"""Scene files are bounded: hostile YAML, non-finite or absurd numbers and scenes without
starts are one line naming the file and key, from the loader and from every scene command;
and ``scene show`` / ``scene camera`` keep an existing output unless ``--force``."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from cildrive.cli.main import main
from cildrive.core.errors import SceneError
from cildrive.sim.batch import DriveBatch
from cildrive.sim.builtin import BUILTIN_SCENES
from cildrive.sim.config import SimConfig
from cildrive.sim.env import CILDriveEnv
from cildrive.sim.generator import generate_scene
from cildrive.sim.scene_io import (
    load_scene,
    scene_from_dict,
    scene_from_yaml,
    scene_to_dict,
    scene_to_yaml,
)
from cildrive.sim.testing import corridor, junction

Doc = dict[str, Any]


def doc() -> Doc:
    """The test junction, with one obstacle and one marking to mutate."""
    d = scene_to_dict(junction())
    d["obstacles"] = [{"kind": "cone", "pose": [10, 2, 0], "size": [0.4, 0.4]}]
    d["markings"] = [{"kind": "lane_line", "polyline": [[-30, 0], [30, 0]], "dash": [3, 3]}]
    return d


def setitem(path: tuple[Any, ...], value: Any) -> Callable[[Doc], None]:
    def fn(d: Doc) -> None:
        node: Any = d
        for p in path[:-1]:
            node = node[p]
        node[path[-1]] = value
    return fn


NAN, INF = math.nan, math.inf
# case: (mutation, key path in the one-line error, words of the reason)
BAD: dict[str, tuple[Callable[[Doc], None], str, str]] = {
    "node x nan": (setitem(("nodes", 1, "xy", 0), NAN), "nodes[1].xy[0]",
                   "must be a finite number in [-10000, 10000] m, got nan"),
    "node far away": (setitem(("nodes", 1, "xy", 0), 1e9), "nodes[1].xy[0]",
                      "in [-10000, 10000] m, got 1000000000.0"),
    "node x beyond float": (setitem(("nodes", 1, "xy", 0), 10**400), "nodes[1].xy[0]",
                            "must be a finite number"),
    "road width nan": (setitem(("roads", 0, "width"), NAN), "roads[0].width",
                       "in (0, 100] m, got nan"),
    "polyline point inf": (setitem(("roads", 0, "polyline", 1, 1), INF),
                           "roads[0].polyline[1][1]", "got inf"),
    "heading nan": (lambda d: d["roads"].__setitem__(0, {
        "id": "cw", "from": "c", "to": "w", "width": 6, "heading": NAN,
        "segments": [{"line": 30}]}), "roads[0].heading", "in [-6.28319, 6.28319] rad, got nan"),
    "segment line huge": (lambda d: d["roads"].__setitem__(0, {
        "id": "cw", "from": "c", "to": "w", "width": 6, "heading": math.pi,
        "segments": [{"line": 1e7}]}), "roads[0].segments[0].line", "in (0, 30000] m"),
    "arc radius inf": (lambda d: d["roads"].__setitem__(0, {
        "id": "cw", "from": "c", "to": "w", "width": 6, "heading": math.pi,
        "segments": [{"arc": {"radius": INF, "angle": 1.0}}]}),
        "roads[0].segments[0].arc.radius", "got inf"),
    "zone yaw nan": (setitem(("intersections", 0), {"id": "z", "node": "c", "size": [8, 8],
                                                    "yaw": NAN}),
                     "intersections[0].yaw", "got nan"),
    "zone size inf": (setitem(("intersections", 0), {"id": "z", "node": "c",
                                                     "size": [8, INF]}),
                      "intersections[0].size[1]", "in (0, 1000] m, got inf"),
    "zone polygon -inf": (setitem(("intersections", 0, "polygon", 0, 0), -INF),
                          "intersections[0].polygon[0][0]", "got -inf"),
    "obstacle size 1e6": (setitem(("obstacles", 0, "size"), [1e6, 1e6]), "obstacles[0].size[0]",
                          "must be a finite number in [0.05, 200] m, got 1000000.0"),
    "obstacle size nan": (setitem(("obstacles", 0, "size", 0), NAN), "obstacles[0].size[0]",
                          "in [0.05, 200] m, got nan"),
    "obstacle pose nan": (setitem(("obstacles", 0, "pose", 1), NAN), "obstacles[0].pose[1]",
                          "got nan"),
    "obstacle yaw inf": (setitem(("obstacles", 0, "pose", 2), INF), "obstacles[0].pose[2]",
                         "rad, got inf"),
    "obstacle height nan": (setitem(("obstacles", 0, "height"), NAN), "obstacles[0].height",
                            "in (0, 50] m, got nan"),
    "obstacle colour nan": (setitem(("obstacles", 0, "colour"), [NAN, 0, 0]),
                            "obstacles[0].colour", "a colour is [r, g, b] in 0..1"),
    "start pose nan": (setitem(("starts", 0, "pose", 0), NAN), "starts[0].pose[0]", "got nan"),
    "start yaw inf": (setitem(("starts", 0, "pose", 2), INF), "starts[0].pose[2]", "got inf"),
    "marking dash tiny": (setitem(("markings", 0, "dash"), [1e-9, 1e-9]),
                          "markings[0].dash[0]", "in [0.1, 100] m"),
    "marking width nan": (setitem(("markings", 0, "width"), NAN), "markings[0].width", "got nan"),
    "markings too long": (lambda d: d["markings"].__setitem__(0, {
        "kind": "lane_line", "polyline": [[-9000.0 * (-1) ** i, 9000.0 * (i % 2)]
                                          for i in range(10)]}),
        "markings[0]", "add up to more than 100000 m"),
    "area polygon nan": (setitem(("area",), {"add": [[[0, 0], [NAN, 0], [1, 1]]]}),
                         "area.add[0][1][0]", "got nan"),
}


def write(tmp_path: Path, d: Doc, name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(d, sort_keys=False))  # .nan, .inf as YAML writes them
    return path


def one_error_line(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and len(err[0]) < 400
    return err[0]


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_numbers_are_refused_by_the_loader_and_every_scene_command(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], case: str) -> None:
    fn, key, reason = BAD[case]
    d = doc()
    fn(d)
    path = write(tmp_path, d)
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert (err.value.file, err.value.key) == (str(path), key)
    assert reason in err.value.reason
    png = tmp_path / "map.png"
    for cmd in (["scene", "validate", str(path)], ["scene", "show", str(path), "-o", str(png)],
                ["scene", "camera", str(path), "-o", str(png)],
                ["scene", "export", str(path), "-o", str(tmp_path / "again.yaml")]):
        assert main(cmd) == 2, cmd
        line = one_error_line(capsys)
        assert f"{path}: {key}: " in line and reason in line
    assert not png.exists() and not (tmp_path / "again.yaml").exists()


def test_the_doc_itself_is_valid(tmp_path: Path) -> None:
    assert load_scene(write(tmp_path, doc())).obstacles[0].length_m == pytest.approx(0.4)


def test_a_value_in_an_error_is_quoted_as_an_excerpt(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    cases = {
        "obstacles": {"k": list(range(20_000))},  # the message quoted all of it (110 kB)
        "name": "x" * 10_000,
        "description": list(range(10_000)),
    }
    for key, value in cases.items():
        d = doc()
        d[key] = value
        path = write(tmp_path, d, f"{key}.yaml")
        assert main(["scene", "validate", str(path)]) == 2
        line = one_error_line(capsys)
        assert f"{path}: {key}: " in line
    d = doc()
    d["y" * 10_000] = 1
    assert main(["scene", "validate", str(write(tmp_path, d, "key.yaml"))]) == 2
    assert "unknown key ('yyyy" in one_error_line(capsys)


def test_hostile_yaml_is_refused_by_scene_validate(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    base = scene_to_yaml(corridor())
    assert "obstacles: []\n" in base
    items = ["&a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    items += [f"&a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)]
    cases = {
        "bomb6.yaml": ("obstacles: [" + ", ".join(items[:6]) + "]\n", "more than 250,000"),
        "bomb9.yaml": ("obstacles: [" + ", ".join(items) + "]\n", "more than 250,000"),
        "deep.yaml": ("obstacles: " + "[" * 100_000 + "]" * 100_000 + "\n", "nested more"),
        "loop.yaml": ("obstacles: &x [*x]\n", "recursive alias"),
    }
    for name, (obstacles, reason) in cases.items():
        path = tmp_path / name
        path.write_text(base.replace("obstacles: []\n", obstacles))
        assert main(["scene", "validate", str(path)]) == 2
        line = one_error_line(capsys)
        assert line.startswith(f"cildrive: error: {path}: refused at line ") and reason in line


def test_no_start_poses_is_one_line_where_a_start_is_needed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    d = doc()
    d["starts"] = []
    path = write(tmp_path, d, "nostarts.yaml")
    scene = load_scene(path)  # a scene to look at, not to drive in
    assert main(["scene", "validate", str(path)]) == 0
    capsys.readouterr()
    with pytest.raises(SceneError, match=r"nostarts.yaml: starts: scene 'junction' has no st"):
        load_scene(path, need_starts=True)
    with pytest.raises(SceneError, match="starts: scene 'junction' has no start poses"):
        DriveBatch(scene, 1, SimConfig(render=False))
    with pytest.raises(SceneError, match=r"nostarts\.yaml: starts: "):
        CILDriveEnv(scene=str(path))
    assert main(["scene", "camera", str(path), "-o", str(tmp_path / "c.png")]) == 2
    assert "nostarts.yaml: starts: scene 'junction' has no start poses" in one_error_line(capsys)
    assert main(["scene", "camera", "narrow_track", "--start", "nope", "-o",
                 str(tmp_path / "c.png")]) == 2
    assert "narrow_track: scene 'narrow_track' has no start pose 'nope' (it has " in \
        one_error_line(capsys)
    assert not (tmp_path / "c.png").exists()


def test_scene_text_from_a_dataset_is_read_by_the_bounded_loader() -> None:
    text = scene_to_yaml(corridor())
    assert scene_to_dict(scene_from_yaml(text)) == scene_to_dict(corridor())
    with pytest.raises(SceneError, match=r"^d\.h5:scenes\[0\]: refused at line"):
        scene_from_yaml(text.replace("obstacles: []", "obstacles: &x [*x]"),
                        file="d.h5:scenes[0]")


def test_custom_reset_poses_are_finite() -> None:
    batch = DriveBatch(corridor(), 1, SimConfig(render=False))
    rng = [np.random.default_rng(0)]
    for opt in ({"pose": [2.0, NAN, 0.0]}, {"pose": [2.0, 0.0]}, {"route_length_m": INF}):
        with pytest.raises(ValueError, match="options"):
            batch.reset([0], rng, [opt])
    batch.reset([0], rng, [{"pose": [2.0, 0.0, 0.0], "route_length_m": 30.0}])
    assert batch.start_id[0] == "custom"


@pytest.mark.parametrize("command", ["show", "camera"])
def test_show_and_camera_keep_an_existing_output_without_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str) -> None:
    png = tmp_path / "out.png"
    png.write_bytes(b"precious")
    small = ["--width", "32", "--height", "16"] if command == "camera" else ["--dpi", "10"]
    assert main(["scene", command, "narrow_track", "-o", str(png), *small]) == 2
    assert "exists; pass --force to overwrite it" in one_error_line(capsys)
    assert png.read_bytes() == b"precious"
    # the request is checked before anything is written: a bad scene with --force keeps it
    assert main(["scene", command, str(tmp_path / "none.yaml"), "-o", str(png), "--force"]) == 2
    assert "no such file" in one_error_line(capsys)
    assert png.read_bytes() == b"precious"
    assert main(["scene", command, "narrow_track", "-o", str(png), "--force", *small]) == 0
    assert png.read_bytes().startswith(b"\x89PNG")


@pytest.mark.slow
def test_the_bounds_hold_for_every_shipped_scene() -> None:
    for name, build in BUILTIN_SCENES.items():
        scene_from_dict(scene_to_dict(build()), file=name)
    for kind in ("parking_lot", "narrow_track"):
        for seed in range(3):
            scene_from_dict(scene_to_dict(generate_scene(kind, seed)), file=f"{kind}/{seed}")


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["parking_lot", "narrow_track"])
def test_the_bounds_hold_for_every_generated_scene(kind: str) -> None:
    for seed in range(51):
        scene_from_dict(scene_to_dict(generate_scene(kind, seed)), file=f"{kind}/{seed}")
