"""Watching one run: the video has one frame per step (and a held last one), shows a crash,
repeats run R of an evaluation, and the CLI reports bad input in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cildrive.cli.main import main
from cildrive.pipelines.drive import FPS, HOLD_S, drive
from cildrive.pipelines.evaluate import evaluate

HOLD = round(HOLD_S * FPS)


class Straight:
    """A fake predictor: always straight on."""

    camera_hw = (20, 60)
    info = {"checkpoint": "fake.pt"}  # noqa: RUF012

    def predict(self, images: np.ndarray, purposes: np.ndarray,
                speeds_mps: np.ndarray) -> np.ndarray:
        return np.zeros(len(images))


@pytest.mark.slow
def test_the_expert_video_is_run_r_of_the_evaluation(tmp_path: Path) -> None:
    from PIL import Image

    overrides = {"route_length_m": 20.0}
    summary = drive("narrow_track", tmp_path / "run.gif", seed=5, run=1, scale=1,
                    sim_overrides=overrides)
    report, _ = evaluate("narrow_track", runs=2, seed=5, out_dir=tmp_path / "ev",
                         sim_overrides=overrides, progress=False)
    theirs = report["per_run"][1]
    assert summary["run"] == {k: v for k, v in theirs.items() if k != "steering_smoothness"}
    assert summary["description"].startswith(f"run 1 from {theirs['start']}: success")
    assert summary["frames"] == theirs["steps"]
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.size == (360, 120 + 200)  # the camera above the map and the text
        durations = []
        for k in range(gif.n_frames):
            gif.seek(k)
            durations.append(gif.info["duration"])
    # Real time, with the last frame held (Pillow merges the held copies into one frame).
    assert sum(durations) == pytest.approx((summary["frames"] + HOLD) * 1000 / FPS, abs=1)
    assert durations[-1] >= HOLD * 1000 / FPS
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_a_policy_video_shows_the_crash(tmp_path: Path) -> None:
    import imageio_ffmpeg

    from cildrive.sim.scene_io import dump_scene
    from cildrive.sim.testing import corridor

    scene = dump_scene(corridor(wall_at_m=12.0), tmp_path / "corridor.yaml")
    out = tmp_path / "run.mp4"
    summary = drive(str(scene), out, predictor=Straight(), scale=4,
                    sim_overrides={"route_length_m": 25.0})
    assert summary["run"]["outcome"] == "crash" and "into wall" in summary["description"]
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    w, h = meta["size"]
    assert (w, h) == (240, 80 + 200)
    frames = [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]
    assert len(frames) == summary["frames"] + HOLD
    first, last = frames[0], frames[-1]

    def red_border(f: np.ndarray) -> bool:  # the top edge of the camera view
        r, g, b = (f[1, 20:220].astype(int)[:, c].mean() for c in range(3))
        return r > 180 and g < 90 and b < 90

    assert red_border(last) and not red_border(first)


def test_cli_drive_reports_bad_input_in_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    base = ["drive", "--scene", "narrow_track", "--route-length", "10"]
    assert main([*base, "-o", str(tmp_path / "run.avi")]) == 2
    assert "unknown video type" in capsys.readouterr().err
    assert main([*base, "-o", str(tmp_path / "run.gif"), "--checkpoint",
                 str(tmp_path / "no.pt")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("no.pt: no such file") and len(err.splitlines()) == 1
    (tmp_path / "old.gif").write_bytes(b"x")
    assert main([*base, "-o", str(tmp_path / "old.gif")]) == 2
    assert "--force" in capsys.readouterr().err
    assert main([*base, "-o", str(tmp_path / "neg.gif"), "--run", "-1"]) == 2
    assert not (tmp_path / "run.avi").exists() and not (tmp_path / "run.gif").exists()


@pytest.mark.slow
def test_cli_drive_writes_and_says_so(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "run.gif"
    assert main(["drive", "--driver", "expert", "--scene", "narrow_track", "--route-length",
                 "8", "--scale", "1", "-o", str(out)]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed.startswith(f"wrote {out} (") and "run 0 from" in printed
    assert out.stat().st_size > 1000


def test_the_overlay_draws_agents_and_their_metrics() -> None:
    import dataclasses

    from cildrive.sim.scene import Agent, AgentKind
    from cildrive.sim.testing import corridor
    from cildrive.viz.overlay import AGENT_RGB, OverlayFrames

    ped = Agent(id="ped", kind=AgentKind.PEDESTRIAN, path=((20.0, -3.0), (20.0, 3.0)),
                speeds_mps=(1.0,), length_m=0.45, width_m=0.6, height_m=1.75,
                colour=(0.1, 0.2, 0.6))
    scene = dataclasses.replace(corridor(length_m=40.0), agents=(ped,))

    class Sink:
        frames: list[np.ndarray] = []  # noqa: RUF012

        def send(self, frame: np.ndarray) -> None:
            self.frames.append(frame)

    class Watched:
        route_xy = None

    sink = Sink()
    over = OverlayFrames(scene, (20, 60), 4, Watched(), None, sink)
    speeds = [0.0, 2.0, 2.0, 1.0, 0.0, 0.0, 1.0]
    gaps = [10.0, 8.0, 6.0, 5.0, 4.5, 4.5, 5.0]
    lines = []
    for k, (v, g) in enumerate(zip(speeds, gaps, strict=True)):
        step = {"image": np.zeros((20, 60, 3), np.uint8), "pose": np.array([2.0 * k, 0, 0]),
                "purpose": 0, "time_s": 0.1 * k, "speed_mps": v, "target_speed_mps": v,
                "steer_applied_wheel_deg": 0.0, "crashed": False, "agent_gap_m": g,
                "agents_xy": np.array([[20.0, -3.0 + k]])}
        over(0, step)
        lines.append(over.gaps[-1])
    assert lines == gaps and len(sink.frames) == len(gaps)
    # the last frame's metrics, recomputed by the evaluation's own functions
    over.speeds, over.gaps, over.last_time_s = speeds[:-1], gaps[:-1], 0.5
    last = over._agent_lines({"time_s": 0.6, "speed_mps": 1.0, "agent_gap_m": 5.0})
    assert last[0] == "agent  5.0 m  TTC -"  # the gap grows: no collision ahead
    assert last[1] == "stops 1 (0.2 s)  least 4.5 m, TTC 0.3 s"  # 6 m closing at 20 m/s
    # an orange dot on the map inset, where the agent stood
    inset = sink.frames[-1][80:, :120].reshape(-1, 3).astype(int)
    assert (np.abs(inset - np.array(AGENT_RGB)).sum(axis=1) < 30).sum() >= 9
    no_agents = over._agent_lines({"time_s": 0.7, "speed_mps": 1.0, "agent_gap_m": None})
    assert no_agents == []
