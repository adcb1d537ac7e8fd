"""The dataset format round trip: every field, the metadata, the scenes; modes and errors."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from cildrive.core.errors import DatasetError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.format import (
    EPISODE_DTYPE,
    FRAME_FIELDS,
    INPUT_FIELDS,
    SCHEMA_VERSION,
    EpisodeBuffer,
    EpisodeData,
    parse_outcome,
)
from cildrive.data.reader import Dataset, open_dataset
from cildrive.data.shards import merge_shards
from cildrive.data.synthetic import bench_writer, synthetic_episode, synthetic_images
from cildrive.data.writer import DatasetWriter
from cildrive.sim.builtin import narrow_track, parking_lot
from cildrive.sim.scene_io import scene_from_dict, scene_to_yaml

SHAPE = (32, 96, 3)
META = {
    "configs": {"sim": {"control_dt_s": 0.1, "mode": "steer_speed"},
                "camera": {"width": 96, "height": 32}, "noise": {"enabled": False}},
    "seeds": {"seed": 7},
    "command_line": "cildrive collect --scene narrow_track --episodes 4 --seed 7",
}


def _ep(run: int, n: int | None = None, scene_index: int = 0) -> EpisodeData:
    return synthetic_episode(run, n or 10 + 3 * run, SHAPE, scene_index=scene_index)


def _write(path: Path, runs, scenes=None, **kw) -> Path:  # type: ignore[no-untyped-def]
    with DatasetWriter(path, metadata=META, image_shape=SHAPE,
                       scenes=scenes if scenes is not None else [narrow_track()], **kw) as w:
        for r in runs:
            w.write_episode(_ep(r))
    return path


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with Dataset(path) as ds:
        out = {f.name: ds.field(f.name) for f in FRAME_FIELDS}
        out["episodes"] = ds.episodes.copy()
        return out


# ------------------------------------------------------------------------------ round trip
def test_round_trip_of_every_field_metadata_and_scene(tmp_path: Path) -> None:
    track = narrow_track()
    path = _write(tmp_path / "d.h5", range(4), scenes=[track])
    with open_dataset(path) as ds:
        assert ds.clean and ds.schema_version == SCHEMA_VERSION
        assert ds.num_episodes == 4 and ds.num_frames == sum(10 + 3 * r for r in range(4))
        assert ds.image_shape == SHAPE
        start = 0
        for e in range(4):
            want = _ep(e)
            got = ds.frames(e)
            assert set(got) == {f.name for f in FRAME_FIELDS}
            for name in INPUT_FIELDS:
                np.testing.assert_array_equal(
                    got[name], np.asarray(want.frames[name]).astype(got[name].dtype), name)
            assert got["image"].dtype == np.uint8 and got["crashed"].dtype == bool
            np.testing.assert_allclose(got["steer_label_norm"],
                                       want.frames["steer_label_wheel_deg"] / 540.0, rtol=1e-6)
            assert (got["episode_index"] == e).all()
            np.testing.assert_array_equal(got["frame_index"], np.arange(want.length))
            row = ds.episode(e)
            assert row == {"episode": e, "start": start, "length": want.length, "run_id": e,
                           "scene_index": 0, "scene": "narrow_track",
                           "outcome": parse_outcome(want.outcome).label,
                           "noise": want.noise, "route_length_m": want.route_length_m,
                           "seed_entropy": want.seed_entropy, "spawn_key": want.spawn_key}
            start += want.length
        # metadata: the caller's, exactly, and what the writer adds
        assert ds.metadata == META
        assert ds.attrs["purpose_order"] == list(PURPOSE_ORDER)
        assert ds.attrs["outcome_names"] == ["success", "crash", "timeout",
                                             "route_deviation"]
        assert ds.attrs["code_version"]["version"]
        assert ds.attrs["command_line"] == META["command_line"]
        assert ds.attrs["steer_norm_wheel_deg"] == 540.0 and ds.attrs["frame_rate_hz"] == 10.0
        # the embedded scene re-creates the scene
        assert ds.scene_names == ["narrow_track"]
        assert ds.scene_yaml(0) == scene_to_yaml(track)
        again = ds.scene(0)
        assert scene_to_yaml(again) == scene_to_yaml(track)
        assert scene_to_yaml(scene_from_dict(yaml.safe_load(ds.scene_yaml(0)))) == \
            scene_to_yaml(track)
        # random access by global frame index, in any order
        imgs = ds.field("image")
        np.testing.assert_array_equal(ds.images([30, 2, 30, 0]), imgs[[30, 2, 30, 0]])
        np.testing.assert_array_equal(ds.images(slice(5, 9)), imgs[5:9])
        fr = ds.frame(11)
        assert fr["episode_index"] == 1 and fr["frame_index"] == 1
        np.testing.assert_array_equal(fr["image"], imgs[11])


LZ4_FILTER_ID = 32004  # HDF5's registered id of the LZ4 filter (hdf5plugin.LZ4)


def _filters(ds: h5py.Dataset) -> list[tuple[int, tuple[int, ...]]]:
    """The dataset's filter pipeline, in order: (filter id, parameters) of each."""
    plist = ds.id.get_create_plist()
    return [(int(fid), tuple(int(v) for v in values))
            for fid, _flags, values, _name in (plist.get_filter(i)
                                               for i in range(plist.get_nfilters()))]


def test_file_is_documented_hdf5_chunked_and_compressed(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.h5", range(2))
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "cildrive-dataset"
        img = f["frames/image"]
        assert img.chunks == (1, *SHAPE) and img.maxshape[0] is None
        # docs/dataset.md, "Chunking and compression": images LZ4 (HDF5 filter 32004),
        # the other frame fields gzip level 1 with shuffle, in 1024-frame chunks, the
        # episode and scene tables unfiltered, the scenes' YAML gzip 1 (with shuffle,
        # which on bytes changes nothing).
        assert _filters(img) == [(LZ4_FILTER_ID, (0,))]  # 0: hdf5plugin's default block
        for fld in FRAME_FIELDS:
            ds = f[f"frames/{fld.name}"]
            assert ds.dtype == np.dtype(fld.dtype) and ds.attrs["unit"] == fld.unit
            if fld.name != "image":
                assert ds.chunks == (1024,) and _filters(ds) == [
                    (h5py.h5z.FILTER_SHUFFLE, (ds.dtype.itemsize,)),
                    (h5py.h5z.FILTER_DEFLATE, (1,))], fld.name
        assert f["episodes"].chunks == (256,) and _filters(f["episodes"]) == []
        assert f["scenes/table"].chunks == (64,) and _filters(f["scenes/table"]) == []
        yaml_ds = f["scenes/yaml_bytes"]
        assert yaml_ds.chunks == (1 << 16,) and _filters(yaml_ds) == [
            (h5py.h5z.FILTER_SHUFFLE, (1,)), (h5py.h5z.FILTER_DEFLATE, (1,))]
        assert f["episodes"].dtype == EPISODE_DTYPE
        assert json.loads(f.attrs["metadata_json"]) == META
    doc = (Path(__file__).resolve().parents[2] / "docs" / "dataset.md").read_text()
    for fld in FRAME_FIELDS:
        assert f"`{fld.name}`" in doc, fld.name
    for name in EPISODE_DTYPE.names:
        assert f"`{name}`" in doc, name


@pytest.mark.slow
def test_several_scenes_each_stored_once(tmp_path: Path) -> None:
    path = tmp_path / "d.h5"
    lot, track = parking_lot(), narrow_track()
    with DatasetWriter(path, metadata=META, image_shape=SHAPE) as w:
        a, b = w.add_scene(lot), w.add_scene(track)
        assert (a, b) == (0, 1) and w.add_scene(parking_lot()) == 0  # deduplicated
        for r, si in enumerate([1, 0, 1]):
            w.write_episode(_ep(r, scene_index=si))
        with pytest.raises(DatasetError, match="scene_index 5"):
            w.write_episode(_ep(9, scene_index=5))
    with Dataset(path) as ds:
        assert ds.scene_names == ["parking_lot", "narrow_track"]
        assert list(ds.episodes["scene_index"]) == [1, 0, 1]
        assert ds.scene(0).name == "parking_lot" and ds.scene(1).name == "narrow_track"
        assert ds.num_episodes == 3  # the refused episode left nothing behind
        assert ds.num_frames == sum(_ep(r).length for r in range(3))


def test_episode_buffer_collects_steps_into_an_episode(tmp_path: Path) -> None:
    want = _ep(2)
    buf = EpisodeBuffer()
    for t in range(want.length):
        buf.add(**{k: v[t] for k, v in want.frames.items()})
    got = buf.finish(run_id=2, scene_index=0, outcome=want.outcome, route_length_m=52.0,
                     noise=False, seed_entropy=0, spawn_key=(2,))
    assert len(buf) == 0 and got.length == want.length
    for k in INPUT_FIELDS:
        np.testing.assert_array_equal(got.frames[k], np.asarray(want.frames[k]).astype(
            got.frames[k].dtype))
    with pytest.raises(DatasetError, match="missing"):
        buf.add(image=want.frames["image"][0])


@pytest.mark.parametrize(("field", "value", "match"), [
    ("purpose", 7, "frames/purpose"),
    ("steer_label_wheel_deg", 600.0, "540"),
    ("speed_mps", np.nan, "NaN"),
    ("crashed", 2, "frames/crashed"),
])
def test_bad_frames_are_refused_and_leave_nothing(tmp_path: Path, field: str, value,  # type: ignore[no-untyped-def]
                                                 match: str) -> None:
    path = tmp_path / "d.h5"
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, scenes=[narrow_track()]) as w:
        w.write_episode(_ep(0))
        ep = _ep(1)
        frames = {k: np.array(v, copy=True) for k, v in ep.frames.items()}
        frames[field] = frames[field].astype(np.float64)
        frames[field][3] = value
        with pytest.raises(DatasetError, match=match):
            w.write_episode(EpisodeData(**{**ep.__dict__, "frames": frames}))
        with pytest.raises(DatasetError, match="run 0 is already"):
            w.write_episode(_ep(0))
        with pytest.raises(DatasetError, match="frames/image"):
            w.write_episode(synthetic_episode(5, 4, (16, 16, 3)))
    with Dataset(path) as ds:
        assert ds.completed_runs() == {0} and ds.num_frames == _ep(0).length


# ------------------------------------------------------------------------------ modes
def test_existing_output_is_never_overwritten_without_force(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.h5", [0, 1])
    before = path.read_bytes()
    with pytest.raises(DatasetError, match="exists; pass --force"):
        DatasetWriter(path, metadata=META, image_shape=SHAPE)
    assert path.read_bytes() == before
    with pytest.raises(DatasetError, match="exists; pass --force"):
        merge_shards([path], path)
    assert path.read_bytes() == before


def test_force_replaces_whole_and_a_failed_force_leaves_the_old_file(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.h5", [0, 1])
    before = path.read_bytes()
    with pytest.raises(DatasetError, match="longer than"):
        DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="force",
                      scenes=[("x" * 200, "name: x\n")])
    assert path.read_bytes() == before  # the failed replacement touched nothing
    assert [p.name for p in tmp_path.iterdir()] == ["d.h5"]  # and left no temporary file
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="force",
                       scenes=[narrow_track()]) as w:
        assert path.read_bytes() == before  # the old file stays until the first episode
        w.write_episode(_ep(5))
        with Dataset(path) as ds:  # then the new one is in place, crash-safe, resumable
            assert ds.completed_runs() == {5}
        w.write_episode(_ep(6))
    with Dataset(path) as ds:
        assert ds.completed_runs() == {5, 6}
    assert [p.name for p in tmp_path.iterdir()] == ["d.h5"]


def test_a_force_that_fails_before_its_first_episode_keeps_the_old_file(
        tmp_path: Path) -> None:
    path = _write(tmp_path / "d.h5", [0, 1])
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="the driving failed"):
        with DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="force",
                           scenes=[narrow_track()]):
            raise RuntimeError("the driving failed")  # e.g. a bad seed, found late
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["d.h5"]  # no temporary file left
    with pytest.raises(DatasetError, match="exists; pass --force"):  # and it is still guarded
        DatasetWriter(path, metadata=META, image_shape=SHAPE)
    # a replacement that closes without error and without episodes is the user's request
    DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="force",
                  scenes=[narrow_track()]).close()
    with Dataset(path) as ds:
        assert ds.num_episodes == 0


def test_resume_continues_and_equals_an_uninterrupted_file(tmp_path: Path) -> None:
    whole = _write(tmp_path / "whole.h5", range(6))
    part = _write(tmp_path / "part.h5", range(3))
    with DatasetWriter(part, metadata=META, image_shape=SHAPE, mode="resume",
                       scenes=[narrow_track()]) as w:
        assert w.completed_runs() == {0, 1, 2}
        for r in range(6):
            if r not in w.completed_runs():
                w.write_episode(_ep(r))
    a, b = _arrays(whole), _arrays(part)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], k)
    with Dataset(part) as ds:
        assert ds.attrs["history"][0]["episodes_kept"] == 3
        assert ds.metadata == META


def test_resume_without_a_file_starts_one(tmp_path: Path) -> None:
    path = tmp_path / "new.h5"
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="resume",
                       scenes=[narrow_track()]) as w:
        assert w.completed_runs() == frozenset()
        w.write_episode(_ep(0))
    with Dataset(path) as ds:
        assert ds.num_episodes == 1


@pytest.mark.parametrize(("change", "match"), [
    ({"seeds": {"seed": 8}}, r"seeds\.seed: file has 7, request has 8"),
    ({"configs": {**META["configs"], "camera": {"width": 96, "height": 33}}},
     r"configs\.camera\.height"),
    ({"configs": {k: v for k, v in META["configs"].items() if k != "noise"}},
     r"configs\.noise"),
])
def test_resume_refuses_a_different_request(tmp_path: Path, change, match: str) -> None:  # type: ignore[no-untyped-def]
    path = _write(tmp_path / "d.h5", [0])
    before = path.read_bytes()
    with pytest.raises(DatasetError, match=match):
        DatasetWriter(path, metadata={**META, **change}, image_shape=SHAPE, mode="resume")
    with pytest.raises(DatasetError, match="scenes\\[0\\]"):
        DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="resume",
                      scenes=[parking_lot()])
    with pytest.raises(DatasetError, match="image_shape"):
        DatasetWriter(path, metadata=META, image_shape=(32, 64, 3), mode="resume")
    assert path.read_bytes() == before


# ------------------------------------------------------------------------------ bad files
def test_bad_files_raise_dataset_error_naming_file_and_key(tmp_path: Path) -> None:
    text = tmp_path / "notes.h5"
    text.write_text("not hdf5 at all")
    with pytest.raises(DatasetError, match=r"notes\.h5: not an HDF5 file"):
        Dataset(text)
    with pytest.raises(DatasetError, match="no such file"):
        Dataset(tmp_path / "missing.h5")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(DatasetError, match=r"other\.h5: format: not a cildrive dataset"):
        Dataset(other)

    good = _write(tmp_path / "good.h5", range(3))
    newer = tmp_path / "newer.h5"
    newer.write_bytes(good.read_bytes())
    with h5py.File(newer, "r+") as f:
        f.attrs["schema_version"] = SCHEMA_VERSION + 1
    with pytest.raises(DatasetError, match="schema_version: schema version 2"):
        Dataset(newer)
    missing = tmp_path / "missing_field.h5"
    missing.write_bytes(good.read_bytes())
    with h5py.File(missing, "r+") as f:
        del f["frames/speed_mps"]
    with pytest.raises(DatasetError, match="frames/speed_mps: missing dataset"):
        Dataset(missing)
    short = tmp_path / "short.h5"
    short.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(DatasetError, match=r"short\.h5"):
        Dataset(short).field("image")


def test_a_corrupt_row_in_the_middle_is_an_error_not_a_silent_cut(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.h5", range(4))
    with h5py.File(path, "r+") as f:
        row = f["episodes"][1]
        row["length"] += 1  # the checksum no longer holds
        f["episodes"][1] = row
    with pytest.raises(DatasetError, match=r"d.h5: episodes\[1\]: bad row"):
        Dataset(path)


def test_corrupt_image_bytes_are_reported_on_read(tmp_path: Path) -> None:
    path = _write(tmp_path / "d.h5", range(2))
    with h5py.File(path, "r") as f:
        offset = f["frames/image"].id.get_chunk_info(3).byte_offset
    raw = bytearray(path.read_bytes())
    raw[offset:offset + 64] = b"\xff" * 64  # the LZ4 header of frame 3's chunk
    path.write_bytes(bytes(raw))
    with Dataset(path) as ds, pytest.raises(DatasetError, match="frames/image: cannot read"):
        ds.images([3])


# ------------------------------------------------------------------------------ determinism, shards
def test_same_inputs_give_identical_arrays_and_compressed_bytes(tmp_path: Path) -> None:
    a = _write(tmp_path / "a.h5", range(4))
    b = _write(tmp_path / "b.h5", range(4))
    x, y = _arrays(a), _arrays(b)
    for k in x:
        np.testing.assert_array_equal(x[k], y[k], k)
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        ia, ib = fa["frames/image"].id, fb["frames/image"].id
        for i in range(ia.shape[0]):
            assert ia.read_direct_chunk((i, 0, 0, 0)) == ib.read_direct_chunk((i, 0, 0, 0))
    c = _write(tmp_path / "c.h5", [0, 1, 2, 5])
    assert not np.array_equal(_arrays(c)["pose_x_m"][-3:], x["pose_x_m"][-3:])


def test_merged_shards_equal_a_single_worker_file(tmp_path: Path) -> None:
    single = _write(tmp_path / "single.h5", range(8))
    shards = [_write(tmp_path / f"shard{k}.h5", range(k, 8, 3)) for k in range(3)]
    merged = merge_shards(list(reversed(shards)), tmp_path / "merged.h5")
    x, y = _arrays(single), _arrays(merged)
    for k in x:
        np.testing.assert_array_equal(x[k], y[k], k)
    with Dataset(merged) as ds:
        assert ds.clean and ds.metadata == META and ds.scene_names == ["narrow_track"]
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        ["merged.h5", "shard0.h5", "shard1.h5", "shard2.h5", "single.h5"]


def test_merge_refuses_overlapping_or_different_shards(tmp_path: Path) -> None:
    a = _write(tmp_path / "a.h5", [0, 1])
    b = _write(tmp_path / "b.h5", [1, 2])
    with pytest.raises(DatasetError, match="run 1 is in both"):
        merge_shards([a, b], tmp_path / "m.h5")
    c = tmp_path / "c.h5"
    with DatasetWriter(c, metadata={**META, "seeds": {"seed": 9}}, image_shape=SHAPE,
                       scenes=[narrow_track()]) as w:
        w.write_episode(_ep(3))
    with pytest.raises(DatasetError, match=r"seeds\.seed"):
        merge_shards([a, c], tmp_path / "m.h5")
    assert not (tmp_path / "m.h5").exists()


def test_bench_writer_reports_rate_and_size() -> None:
    r = bench_writer(frames=60, image_shape=SHAPE, episode_frames=25, repeats=1)
    assert r["frames_per_s"] > 0 and r["frames"] == 60
    raw = np.prod(SHAPE)
    assert 0 < r["bytes_per_frame"] < raw  # compressed
    imgs = synthetic_images(3, SHAPE)
    assert imgs.shape == (3, *SHAPE) and imgs.dtype == np.uint8 and imgs.std() > 10


def test_rollout_recorder_writes_runs_in_run_order_whatever_order_they_end(
        tmp_path: Path) -> None:
    from types import SimpleNamespace

    from cildrive.data.writer import RolloutRecorder

    def steps(r: int):  # type: ignore[no-untyped-def]
        ep = _ep(r)
        f = ep.frames
        for t in range(ep.length):
            yield {"image": f["image"][t], "purpose": int(f["purpose"][t]),
                   "speed_mps": float(f["speed_mps"][t]),
                   "pose": np.array([f["pose_x_m"][t], f["pose_y_m"][t], f["pose_yaw_rad"][t]]),
                   "steer_label_wheel_deg": float(f["steer_label_wheel_deg"][t]),
                   "steer_applied_wheel_deg": float(f["applied_steer_wheel_deg"][t]),
                   "target_speed_mps": float(f["applied_target_speed_mps"][t]),
                   "target_speed_label_mps": float(f["target_speed_label_mps"][t]),
                   "crashed": bool(f["crashed"][t]), "frame": t, "time_s": float(f["time_s"][t])}

    path = tmp_path / "rec.h5"
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, scenes=[narrow_track()]) as w:
        rec = RolloutRecorder(w, scene_index=0, run_ids=range(4))
        gens = {r: steps(r) for r in range(5)}
        for r in (2, 0, 4, 3, 1):  # runs ending out of order; run 4 is not wanted
            for step in gens[r]:
                rec.on_step(r, step)
            ep = _ep(r)
            rec.on_episode_end(r, SimpleNamespace(outcome=ep.outcome, noisy=ep.noise,
                                                  route_length_m=ep.route_length_m, seed=0))
            if r == 0:
                assert w.completed_runs() == {0}  # 2 waits for 1
        rec.close()
    ref = _write(tmp_path / "ref.h5", range(4))
    x, y = _arrays(ref), _arrays(path)
    for k in x:
        np.testing.assert_array_equal(x[k], y[k], k)


def test_an_interrupted_write_is_rolled_back_and_writing_goes_on(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "d.h5"
    calls = {"n": 0}
    setitem = h5py.Dataset.__setitem__

    def flaky(self, key, value):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt  # Ctrl-C half-way through an episode's fields
        setitem(self, key, value)

    with DatasetWriter(path, metadata=META, image_shape=SHAPE, scenes=[narrow_track()]) as w:
        w.write_episode(_ep(0))
        monkeypatch.setattr(h5py.Dataset, "__setitem__", flaky)
        calls["n"] = 0
        with pytest.raises(KeyboardInterrupt):
            w.write_episode(_ep(1))
        monkeypatch.setattr(h5py.Dataset, "__setitem__", setitem)
        assert w.completed_runs() == {0}
    with h5py.File(path, "r") as f:  # nothing of the interrupted attempt is left
        assert {f[f"frames/{n}"].shape[0] for n in INPUT_FIELDS} == {_ep(0).length}
    with DatasetWriter(path, metadata=META, image_shape=SHAPE, mode="resume") as w:
        w.write_episode(_ep(1))
        w.write_episode(_ep(2))
    x, y = _arrays(path), _arrays(_write(tmp_path / "ref.h5", range(3)))
    for k in x:
        np.testing.assert_array_equal(x[k], y[k], k)
