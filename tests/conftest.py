"""Shared fixtures: a tiny dataset recorded once by the real collector, and a tiny trained
run, so that training, checkpoint and export tests run in seconds on two cores. Recording and
then training in one process also checks that the camera loads Triton's LLVM before
Mesa's (``cildrive.sim.camera``; the other order segfaults)."""

from __future__ import annotations

from pathlib import Path

import pytest

from support import TINY_SET


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Three expert episodes (about 320 frames, 96 x 32 camera) through a junction."""
    from cildrive.rollout.collect import CollectRequest, collect
    from cildrive.sim.scene_io import dump_scene
    from cildrive.sim.testing import junction

    folder = tmp_path_factory.mktemp("tiny_data")
    scene = dump_scene(junction(), folder / "junction.yaml")
    out = folder / "tiny.h5"
    collect(CollectRequest(scenes=(str(scene),), episodes=3, seed=0, out=str(out),
                           route_length_m=40.0, width=96, height=32, progress=False))
    return out


@pytest.fixture(scope="session")
def tiny_run(tiny_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of a one-epoch training run on ``tiny_dataset`` (read it, never write)."""
    from cildrive.training.config import load_config
    from cildrive.training.train import train

    out = tmp_path_factory.mktemp("tiny_run") / "run"
    train([tiny_dataset], load_config("cpu", TINY_SET), out, progress=False,
          say=lambda _line: None)
    return out
