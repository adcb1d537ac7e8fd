"""Looking at data: the summary's numbers, the montage, the episode video, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import imageio_ffmpeg  # a required dependency (pyproject.toml): no skip
import numpy as np
import pytest
from PIL import Image

from cildrive.cli.main import main
from cildrive.core.errors import CildriveError, DatasetError
from cildrive.core.purposes import PURPOSE_ORDER
from cildrive.data.inspect import format_summary, inspect_dataset
from cildrive.data.synthetic import synthetic_episode
from cildrive.data.writer import DatasetWriter
from cildrive.sim.builtin import narrow_track, parking_lot
from cildrive.viz.draw import save_montage
from cildrive.viz.episode_video import make_video
from cildrive.viz.video import VideoWriter

SHAPE = (32, 96, 3)
LENGTHS = (12, 7, 9)


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    path = tmp_path / "d.h5"
    with DatasetWriter(path, metadata={"configs": {}, "seeds": {"seed": 1}}, image_shape=SHAPE,
                       scenes=[narrow_track(), parking_lot()]) as w:
        for r, n in enumerate(LENGTHS):
            w.write_episode(synthetic_episode(r, n, SHAPE, scene_index=r % 2))
    return path


def _expected() -> dict[str, np.ndarray]:
    eps = [synthetic_episode(r, n, SHAPE) for r, n in enumerate(LENGTHS)]
    return {k: np.concatenate([np.asarray(e.frames[k]) for e in eps])
            for k in ("purpose", "steer_label_wheel_deg", "crashed")}


def test_inspect_counts_match_the_data(dataset: Path) -> None:
    want = _expected()
    s = inspect_dataset(dataset)
    assert s["episodes"] == 3 and s["frames"] == sum(LENGTHS)
    assert s["frames_per_purpose"] == {
        name: int((want["purpose"] == i).sum()) for i, name in enumerate(PURPOSE_ORDER)}
    assert s["outcomes"] == {"success": 1, "crash": 1, "timeout": 1,  # runs 0, 1, 2
                             "route_deviation": 0}
    assert s["noise_episodes"] == 1 and s["crash_frames"] == int(want["crashed"].sum())
    h = s["steering_histogram"]
    assert sum(h["counts"]) == sum(LENGTHS) and len(h["edges_wheel_deg"]) == 19
    edges = np.asarray(h["edges_wheel_deg"])
    expect, _ = np.histogram(want["steer_label_wheel_deg"].astype(np.float32), bins=edges)
    assert h["counts"] == expect.tolist()
    assert [(sc["name"], sc["episodes"], sc["frames"]) for sc in s["scenes"]] == \
        [("narrow_track", 2, 21), ("parking_lot", 1, 7)]
    assert s["episode_frames"] == {"min": 7, "mean": pytest.approx(28 / 3), "max": 12}
    text = format_summary(s)
    assert "3 episodes, 28 frames" in text and "crash 1" in text and "#" in text
    json.dumps(s)  # all plain values


def test_montage_png_is_written_with_one_tile_per_frame(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "m.png"
    assert save_montage(dataset, out, frames=6) == out
    with Image.open(out) as im:
        w, h = im.size
        pixels = np.asarray(im.convert("RGB"))
    assert w >= 4 * SHAPE[1] and h >= 2 * SHAPE[0]  # 4 columns, 2 rows of tiles
    assert pixels.std() > 10  # not a blank canvas


def test_gif_has_one_labelled_frame_per_step(dataset: Path, tmp_path: Path) -> None:
    out = make_video(dataset, 1, tmp_path / "ep1.gif", scale=2)
    with Image.open(out) as im:
        assert im.n_frames == LENGTHS[1]
        assert im.size[0] == 2 * SHAPE[1] and im.size[1] > 2 * SHAPE[0]  # image + caption band


def test_mp4_is_written(dataset: Path, tmp_path: Path) -> None:
    out = make_video(dataset, 0, tmp_path / "ep0.mp4")
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == LENGTHS[0]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_video_refuses_a_bad_episode_or_type(dataset: Path, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no episode 9"):
        make_video(dataset, 9, tmp_path / "x.gif")
    with pytest.raises(DatasetError, match="unknown video type"):
        make_video(dataset, 0, tmp_path / "x.avi")
    assert not (tmp_path / "x.gif").exists()


def test_video_writer_pads_odd_sizes_and_leaves_nothing_on_error(tmp_path: Path) -> None:
    frames = np.random.default_rng(0).integers(0, 256, (4, 33, 47, 3), dtype=np.uint8)
    with VideoWriter(tmp_path / "odd.mp4", fps=10.0) as video:
        for f in frames:
            video.send(f)
    assert imageio_ffmpeg.count_frames_and_secs(str(video.path))[0] == 4
    (tmp_path / "keep.gif").write_bytes(b"old")
    with pytest.raises(RuntimeError), VideoWriter(tmp_path / "keep.gif", fps=10.0) as video:
        video.send(frames[0])
        raise RuntimeError("the run failed")
    with pytest.raises(CildriveError, match="frame 1 is"), \
            VideoWriter(tmp_path / "mixed.mp4", fps=10.0) as video:
        video.send(frames[0])
        video.send(frames[0][:32])
    assert (tmp_path / "keep.gif").read_bytes() == b"old"  # the old file stays as it was
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.gif", "odd.mp4"]


def test_cli_data_inspect_and_video(dataset: Path, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "m.png"
    assert main(["data", "inspect", str(dataset), "--montage", str(png), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["frames"] == sum(LENGTHS) and png.stat().st_size > 0
    assert main(["data", "inspect", str(dataset)]) == 0
    assert "steering label" in capsys.readouterr().out
    gif = tmp_path / "e.gif"
    assert main(["data", "video", str(dataset), "--episode", "2", "-o", str(gif)]) == 0
    assert f"wrote {gif}" in capsys.readouterr().out
    assert main(["data", "video", str(dataset), "--episode", "2", "-o", str(gif)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["data", "inspect", str(tmp_path / "none.h5")]) == 2
    assert "no such file" in capsys.readouterr().err
