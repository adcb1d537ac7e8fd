"""``cildrive collect --generated``: data from a distribution of generated scenes, the
benchmark's reserved generator seeds refused, the same bytes whatever the worker count."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import pytest

from cildrive.cli.main import main
from cildrive.data.reader import Dataset
from cildrive.sim.generator import TEST_GENERATOR_SEEDS
from support import assert_same_storage

SMALL = ["--width", "64", "--height", "24", "--route-length", "15", "--no-progress",
         "--episodes", "1", "--seed", "3"]


def collect(out: Path, *extra: str) -> int:
    return main(["collect", "--out", str(out), *SMALL, *extra])


@pytest.mark.slow
def test_generated_ranges_become_scenes_in_order(tmp_path: Path) -> None:
    out = tmp_path / "g.h5"
    assert collect(out, "--generated", "narrow_track:2-3", "--any-materials",
                   "--scene", "parking_lot") == 0
    with Dataset(out) as ds:
        assert ds.num_episodes == 3
    with h5py.File(out, "r") as f:
        meta = json.loads(f.attrs["metadata_json"])
    assert meta["seeds"]["scenes"] == ["parking_lot",
                                       "generated:narrow_track:2:any-materials",
                                       "generated:narrow_track:3:any-materials"]


def test_the_benchmark_seeds_are_refused_before_anything_is_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "g.h5"
    first = TEST_GENERATOR_SEEDS.start
    assert collect(out, "--generated", f"parking_lot:{first - 1}-{first + 2}") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cildrive: error: collect: generated:parking_lot:{first} (and 2 "
                          f"more): generator seeds {first}..{TEST_GENERATOR_SEEDS.stop - 1} "
                          "are reserved"), err
    assert len(err.splitlines()) == 1 and not out.exists()


@pytest.mark.parametrize(("args", "reason"), [
    (["--any-materials", "--scene", "narrow_track"], "--any-materials applies to --generated"),
    (["--generated", "narrow_track:1-3", "--generated", "narrow_track:3-4"], "overlap"),
    (["--generated", "river:1-3"], "unknown scene kind 'river'"),
])
def test_bad_generated_requests_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             args: list[str], reason: str) -> None:
    assert collect(tmp_path / "g.h5", *args) == 2
    err = capsys.readouterr().err.strip()
    assert reason in err and len(err.splitlines()) == 1


@pytest.mark.slow  # two spawned workers, each building its own scenes' renderers
def test_whole_scenes_per_worker_store_the_same_bytes(tmp_path: Path) -> None:
    """Four scenes and two workers: each worker drives whole scenes (one renderer per
    scene), and the file is still that of one process."""
    spec = ["--generated", "narrow_track:0-3"]
    assert collect(tmp_path / "one.h5", *spec) == 0
    assert collect(tmp_path / "two.h5", *spec, "--workers", "2") == 0
    assert_same_storage(tmp_path / "one.h5", tmp_path / "two.h5")
