"""DAgger collection (``collect --checkpoint``): the policy drives, the expert labels; with
``--expert-share`` the expert drives that share of the episodes instead."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cildrive.data.reader import open_dataset
from cildrive.rollout.collect import CollectRequest, collect
from cildrive.sim.scene_io import dump_scene
from cildrive.sim.testing import junction


def _dagger(tmp_path: Path, run: Path, share: float, name: str) -> Path:
    scene = dump_scene(junction(), tmp_path / f"{name}.yaml")
    out = tmp_path / f"{name}.h5"
    collect(CollectRequest(scenes=(str(scene),), episodes=4, seed=9, out=str(out),
                           route_length_m=30.0, width=96, height=32, progress=False,
                           checkpoint=str(run / "best.pt"), expert_share=share))
    return out


@pytest.mark.slow  # two DAgger collections, the policy driving
def test_the_expert_share_decides_who_drives_each_episode(tiny_run: Path,
                                                          tmp_path: Path) -> None:
    expert = _dagger(tmp_path, tiny_run, 1.0, "expert")
    policy = _dagger(tmp_path, tiny_run, 0.0, "policy")
    with open_dataset(expert) as ds:
        assert ds.metadata["learner"]["expert_share"] == 1.0
        for e in range(ds.num_episodes):  # the expert drove: what was applied is the label
            f = ds.frames(e)
            np.testing.assert_allclose(f["applied_steer_wheel_deg"], f["steer_label_wheel_deg"],
                                       atol=1e-3)
    with open_dataset(policy) as ds:
        assert ds.metadata["learner"]["checkpoint"].endswith("best.pt")
        differs = [not np.allclose(ds.frames(e)["applied_steer_wheel_deg"],
                                   ds.frames(e)["steer_label_wheel_deg"], atol=1e-3)
                   for e in range(ds.num_episodes)]
        assert all(differs)  # the one-epoch policy steers unlike the expert it imitates


@pytest.mark.slow  # three DAgger collections, two of them with spawned workers
def test_a_dagger_file_is_the_same_bytes_whatever_the_workers(tiny_run: Path,
                                                              tmp_path: Path) -> None:
    """The learner runs on one torch thread in every collecting process (and the caller's
    thread count is restored after), so workers change no stored byte."""
    import torch

    from support import assert_same_storage

    scene = dump_scene(junction(), tmp_path / "j.yaml")
    outs = []
    before = torch.get_num_threads()
    for workers in (1, 2):
        out = tmp_path / f"w{workers}.h5"
        collect(CollectRequest(scenes=(str(scene),), episodes=4, seed=9, out=str(out),
                               route_length_m=30.0, width=96, height=32, progress=False,
                               checkpoint=str(tiny_run / "best.pt"), workers=workers))
        outs.append(out)
        assert torch.get_num_threads() == before
    assert_same_storage(*outs)
