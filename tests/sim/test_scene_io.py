"""Scene files: every loader error path names file, key and reason; round trips."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from cildrive.cli.main import main
from cildrive.core.errors import SceneError
from cildrive.sim.scene import ArcSegment, ObstacleShape
from cildrive.sim.scene_io import dump_scene, load_scene, scene_from_dict, scene_to_dict


def minimal_doc() -> dict[str, Any]:
    """An L-shaped pair of roads: a straight and a quarter arc, one obstacle, one start."""
    return {
        "format": "cildrive-scene",
        "version": 1,
        "name": "tiny",
        "nodes": [
            {"id": "a", "xy": [0, 0]},
            {"id": "b", "xy": [20, 0]},
            {"id": "c", "xy": [30, 10]},
        ],
        "roads": [
            {"id": "ab", "from": "a", "to": "b", "width": 6, "polyline": [[0, 0], [20, 0]]},
            {"id": "bc", "from": "b", "to": "c", "width": 6, "heading": 0.0,
             "segments": [{"arc": {"radius": 10, "angle": math.pi / 2}}]},
        ],
        "intersections": [{"id": "zb", "node": "b", "size": [6, 6]}],
        "obstacles": [{"id": "cone1", "kind": "cone", "pose": [10, 2, 0], "size": [0.4, 0.4]}],
        "starts": [{"id": "s0", "pose": [2, 0, 0]}],
        "markings": [{"kind": "lane_line", "polyline": [[0, 0], [20, 0]], "dash": [3, 3]}],
        "ground": {"offroad": "gravel"},
    }


def write(tmp_path: Path, doc: Any, name: str = "scene.yaml") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return p


def test_minimal_scene_loads(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, minimal_doc()))
    assert [r.id for r in scene.roads] == ["ab", "bc"]
    assert isinstance(scene.roads[1].segments[0], ArcSegment)
    # The arc ends where node c is, and its sampled points lie on the circle.
    pts = scene.centerlines["bc"]
    assert pts[-1] == pytest.approx([30.0, 10.0], abs=1e-9)
    r = ((pts[:, 0] - 20.0) ** 2 + (pts[:, 1] - 10.0) ** 2) ** 0.5
    assert r == pytest.approx(10.0, abs=1e-9)
    assert scene.obstacles[0].shape is ObstacleShape.CONE
    assert scene.obstacles[0].height_m == pytest.approx(0.7)
    assert scene.drivable.covers(scene.intersections[0].shape.centroid)


def mutate(fn):  # type: ignore[no-untyped-def]
    doc = minimal_doc()
    fn(doc)
    return doc


BAD_DOCS = {
    "missing roads": (lambda d: d.pop("roads"), "(top level)", "'roads' is a required"),
    "wrong format": (lambda d: d.update(format="other"), "format", "cildrive-scene"),
    "unknown top key": (lambda d: d.update(colour="red"), "(top level)", "unknown key"),
    "unknown road key": (lambda d: d["roads"][0].update(lanes=2), "roads[0]", "unknown key"),
    "width not a number": (lambda d: d["roads"][0].update(width="wide"), "roads[0].width",
                           "not of type 'number'"),
    "negative width": (lambda d: d["roads"][0].update(width=-1), "roads[0].width",
                       "must be a finite number in (0, 100] m, got -1"),
    "unknown node": (lambda d: d["roads"][0].update(to="zz"), "roads[0].to", "unknown node 'zz'"),
    "polyline far from node": (lambda d: d["roads"][0].update(polyline=[[0, 0], [19, 0]]),
                               "roads[0].polyline[1]", "from node 'b'"),
    "segments miss node": (lambda d: d["roads"][1]["segments"][0]["arc"].update(radius=9),
                           "roads[1].segments", "from node 'c'"),
    "both geometries": (lambda d: d["roads"][0].update(heading=0.0, segments=[{"line": 20}]),
                        "roads[0]", "either 'polyline', or 'segments'"),
    "zero arc angle": (lambda d: d["roads"][1]["segments"][0]["arc"].update(angle=0),
                       "roads[1].segments[0].arc.angle", "must not be 0"),
    "duplicate id": (lambda d: d["nodes"].append({"id": "a", "xy": [5, 5]}), "nodes[3].id",
                     "duplicate id 'a'"),
    "unused node": (lambda d: d["nodes"].append({"id": "lonely", "xy": [5, 5]}), "nodes[3]",
                    "not the end of any road"),
    "bow-tie polygon": (lambda d: d["intersections"].__setitem__(0, {
        "id": "zb", "node": "b", "polygon": [[17, -3], [23, 3], [23, -3], [17, 3]]}),
        "intersections[0].polygon", "not a valid polygon"),
    "zone misses node": (lambda d: d["intersections"].__setitem__(0, {
        "id": "zb", "node": "a", "polygon": [[17, -3], [23, -3], [23, 3], [17, 3]]}),
        "intersections[0]", "does not contain its node 'a'"),
    "start off road": (lambda d: d["starts"].__setitem__(0, {"id": "s0", "pose": [5, 30, 0]}),
                       "starts[0].pose", "off the drivable area"),
    "bad colour": (lambda d: d["obstacles"][0].update(colour="#12345"),
                   "obstacles[0].colour", "a colour is [r, g, b]"),
    "bad obstacle kind": (lambda d: d["obstacles"][0].update(kind="tree"),
                          "obstacles[0].kind", "is not one of"),
    "pose too short": (lambda d: d["obstacles"][0].update(pose=[1, 2]), "obstacles[0].pose",
                       "too short"),
    "repeated point": (lambda d: d["roads"][0].update(polyline=[[0, 0], [10, 0], [10, 0], [20, 0]]),
                       "roads[0].polyline[2]", "repeats the previous point"),
    "bad material": (lambda d: d["ground"].update(offroad="lava"), "ground.offroad",
                     "is not one of"),
}


@pytest.mark.parametrize("case", sorted(BAD_DOCS))
def test_every_bad_document_names_file_key_and_reason(tmp_path: Path, case: str) -> None:
    fn, key, reason = BAD_DOCS[case]
    path = write(tmp_path, mutate(fn))
    with pytest.raises(SceneError) as err:
        load_scene(path)
    assert err.value.file == str(path)
    assert err.value.key == key
    assert reason in err.value.reason
    assert str(path) in str(err.value) and key in str(err.value)


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("nodes: [a, b\n  roads: 1\n", "not valid YAML at line"),
        ("- 1\n- 2\n", "must be a mapping"),
        ("", "must be a mapping"),
    ],
)
def test_unparseable_files(tmp_path: Path, text: str, reason: str) -> None:
    with pytest.raises(SceneError, match=reason):
        load_scene(write(tmp_path, text))


def test_missing_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="no such file, and not a built-in scene"):
        load_scene(tmp_path / "nope.yaml")
    with pytest.raises(SceneError, match="is a directory"):
        load_scene(tmp_path)


def test_binary_file(tmp_path: Path) -> None:
    p = tmp_path / "scene.yaml"
    p.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(p)


def test_cli_reports_one_line_and_nonzero_exit(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = write(tmp_path, mutate(lambda d: d["roads"][0].update(width=-1)))
    assert main(["scene", "validate", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert str(path) in err[0] and "roads[0].width" in err[0]
    assert "Traceback" not in err[0]


def test_round_trip_is_exact(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, minimal_doc()))
    out = dump_scene(scene, tmp_path / "again.yaml")
    again = load_scene(out)
    assert scene_to_dict(again) == scene_to_dict(scene)
    assert again.drivable.equals(scene.drivable)


def test_dump_never_overwrites_without_force(tmp_path: Path) -> None:
    scene = load_scene(write(tmp_path, minimal_doc()))
    target = tmp_path / "keep.yaml"
    target.write_text("precious")
    with pytest.raises(SceneError, match="exists"):
        dump_scene(scene, target)
    assert target.read_text() == "precious"
    dump_scene(scene, target, force=True)
    assert load_scene(target).name == "tiny"


def test_scene_from_dict_does_not_modify_input() -> None:
    doc = minimal_doc()
    before = copy.deepcopy(doc)
    scene_from_dict(doc)
    assert doc == before
