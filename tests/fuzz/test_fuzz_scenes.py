"""Random mutations of a valid scene file: loading it succeeds or raises a CildriveError,
never another exception, in bounded time and memory; ``scene validate`` exits 0 or 2 with
at most one line on stderr; a scene that loads also draws and writes back.

A short profile (50 examples) runs by default and in CI; ``CILDRIVE_FUZZ=long`` runs 2,000.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import time
import tracemalloc
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cildrive.cli.main import main
from cildrive.core.errors import CildriveError
from cildrive.sim.scene_io import load_scene, scene_from_dict, scene_to_dict, scene_to_yaml
from cildrive.sim.testing import junction

LONG = os.environ.get("CILDRIVE_FUZZ", "") == "long"
FUZZ = settings(max_examples=2000 if LONG else 50, deadline=None, database=None,
                print_blob=True, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                        HealthCheck.too_slow])
MAX_SECONDS = 10.0  # per example, for each of loading and validating
MAX_PEAK_BYTES = 500 * 2**20


def base_doc() -> dict[str, Any]:
    """The test junction with one of each optional section, an arc road among them."""
    d = scene_to_dict(junction())
    d["nodes"][4]["xy"] = [20, 30]  # n: north 10 m, then a right turn of radius 20 m
    d["roads"][3] = {"id": "cn", "from": "c", "to": "n", "width": 6, "heading": math.pi / 2,
                     "segments": [{"line": 10}, {"arc": {"radius": 20, "angle": -math.pi / 2}}]}
    d["obstacles"] = [{"id": "cone1", "kind": "cone", "pose": [10, 2, 0.5], "size": [0.4, 0.4],
                       "colour": "orange"},
                      {"kind": "parked_car", "pose": [-20, -2, 0], "size": [4.5, 1.8],
                       "height": 1.5, "colour": [0.2, 0.3, 0.4], "shape": "box"}]
    d["markings"] = [{"kind": "lane_line", "polyline": [[-30, 0], [30, 0]], "width": 0.12,
                      "colour": "#ffcc00", "dash": [3, 3]}]
    d["ground"] = {"offroad": "gravel",
                   "patches": [{"material": "dirt", "polygon": [[5, 5], [9, 5], [9, 9]]}]}
    d["area"] = {"add": [[[-4, -4], [4, -4], [4, 4], [-4, 4]]],
                 "subtract": [[[20, 2.5], [21, 2.5], [21, 3], [20, 3]]]}
    d["starts"].append({"id": "s2", "pose": [25, 0, math.pi]})
    return d


NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -0.0, -1, 1e-300, 1e6, -1e6, 1e300, 10**400, -(10**30), 2**63]),
    st.integers(-100, 100),
)
VALUES = st.one_of(
    NUMBERS, st.none(), st.booleans(), st.text(max_size=12),
    st.sampled_from(["1e6", ".nan", "#12345", "cone", "c", "w", "asphalt", "", "*x"]),
    st.lists(NUMBERS, max_size=4), st.dictionaries(st.text(max_size=4), NUMBERS, max_size=2),
)


def pick(data: st.DataObject, doc: Any) -> tuple[Any, Any]:
    """A (container, key) somewhere in ``doc``, found by a random walk from the top."""
    parent, key = None, None
    node = doc
    while isinstance(node, dict | list) and node:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        k = data.draw(st.sampled_from(keys))
        parent, key, node = node, k, node[k]
        if not data.draw(st.booleans()):  # stop here, half the time
            break
    return parent, key


def mutate(data: st.DataObject, doc: Any) -> None:
    parent, key = pick(data, doc)
    if parent is None:
        return
    value = parent[key]
    op = data.draw(st.sampled_from(["set", "delete", "duplicate", "nest", "retype",
                                    "scale", "share"]))
    if op == "set":
        parent[key] = data.draw(VALUES)
    elif op == "delete":
        del parent[key]
    elif op == "duplicate":
        if isinstance(parent, list):
            parent.insert(key, copy.deepcopy(value))
        else:
            parent[f"{key}_copy"] = copy.deepcopy(value)
    elif op == "nest":
        parent[key] = data.draw(st.sampled_from([[value], {"value": value}, [[value]]]))
    elif op == "retype":  # a mapping as a list, a list as a mapping, a number as text
        if isinstance(value, dict):
            parent[key] = list(value.values())
        elif isinstance(value, list):
            parent[key] = {str(i): v for i, v in enumerate(value)}
        else:
            parent[key] = str(value)
    elif op == "scale" and isinstance(value, int | float) and not isinstance(value, bool):
        parent[key] = value * data.draw(st.sampled_from([-1, 1e3, 1e9, 1e-9, math.inf]))
    elif op == "share":  # the same object at two places: YAML writes an anchor and an alias
        other_parent, other_key = pick(data, doc)
        if other_parent is not None and other_parent is not value:
            other_parent[other_key] = value


def text_of(data: st.DataObject, doc: Any) -> str:
    text = yaml.safe_dump(doc, sort_keys=False)
    if data.draw(st.integers(0, 9)) == 0:  # now and then, break the text itself
        at = data.draw(st.integers(0, len(text)))
        text = text[:at] + data.draw(st.sampled_from(["", "[", "{", ": ", "\t", "&a ", "*a",
                                                      "\x00", "- ", "!!python/object "]))
    return text


def bounded(fn: Any) -> Any:
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        return fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert time.perf_counter() - t0 < MAX_SECONDS
        assert peak < MAX_PEAK_BYTES


def test_the_base_document_is_valid() -> None:
    scene = scene_from_dict(base_doc())
    assert len(scene.obstacles) == 2 and scene.roads[3].segments


@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_mutated_scene_files_load_or_fail_cleanly(tmp_path: Path, data: st.DataObject) -> None:
    doc = base_doc()
    for _ in range(data.draw(st.integers(1, 4))):
        mutate(data, doc)
    path = tmp_path / "fuzz.yaml"
    path.write_text(text_of(data, doc), encoding="utf-8")

    def load() -> Any:
        try:
            return load_scene(path)
        except CildriveError as exc:
            assert "\n" not in str(exc) and len(str(exc)) < 400 + len(str(path)), str(exc)
            return exc

    result = bounded(load)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = bounded(lambda: main(["scene", "validate", str(path)]))
    lines = err.getvalue().splitlines()
    assert rc == (2 if isinstance(result, CildriveError) else 0), (rc, lines)
    assert len(lines) <= 1, lines
    if isinstance(result, CildriveError):
        assert lines and lines[0].startswith(f"cildrive: error: {path}: ")
        return
    # A scene that loads is usable: it writes back to an equal scene, and it draws.
    again = scene_from_dict(yaml.safe_load(scene_to_yaml(result)))
    assert scene_to_dict(again) == scene_to_dict(result)
    png = tmp_path / "fuzz.png"
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert main(["scene", "show", str(path), "-o", str(png), "--dpi", "10", "--force"]) == 0
