"""Shared fixtures: a tiny dataset recorded once by the real collector, and a tiny trained
run, so that training, checkpoint and export tests run in seconds on two cores. Recording and
then training in one process also checks that the camera loads Triton's LLVM before
Mesa's (``cildrive.sim.camera``; the other order segfaults)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from support import TINY_SET

# Under pytest-xdist (``-n`` in pyproject's addopts) each worker process gets an equal share
# of the CPUs for torch's intra-op threads (read when torch is first imported, which is
# after this file), instead of every worker starting one thread per CPU and all of them
# contending for the same cores. Subprocesses the tests start inherit it. An explicit
# OMP_NUM_THREADS is left as it is.
if "PYTEST_XDIST_WORKER_COUNT" in os.environ and "OMP_NUM_THREADS" not in os.environ:
    _cpus = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count() or 1)
    _workers = int(os.environ["PYTEST_XDIST_WORKER_COUNT"])
    os.environ["OMP_NUM_THREADS"] = str(max(1, _cpus // _workers))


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
