"""``--ray``: collect, evaluate and benchmark on a local Ray instance of two workers give
what they give on one machine; Ray's absence and a failing task are one clear line."""

from __future__ import annotations

import importlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from cildrive.cli.main import main
from cildrive.core.errors import CildriveError
from cildrive.rollout import cluster as cluster_mod
from cildrive.rollout.cluster import connect, split_runs
from support import assert_same_storage

TIMING_KEYS = ("wall_time_s", "created_utc", "elapsed_s")


def test_split_runs_deals_round_robin_into_non_empty_shares() -> None:
    assert split_runs(range(7), 3) == [[0, 3, 6], [1, 4], [2, 5]]
    assert split_runs(range(2), 8) == [[0], [1]]
    assert split_runs([4, 9], 1) == [[4, 9]]
    shares = split_runs(range(100), 6)
    assert sorted(r for s in shares for r in s) == list(range(100))
    assert max(map(len, shares)) - min(map(len, shares)) <= 1


def test_without_ray_installed_the_flag_says_how_to_get_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.import_module

    def no_ray(name: str, *args: Any) -> Any:
        if name == "ray":
            raise ImportError("No module named 'ray'")
        return real(name, *args)

    monkeypatch.setattr(cluster_mod.importlib, "import_module", no_ray)
    with pytest.raises(CildriveError, match=r"^--ray: Ray is not installed; pip install "
                                            r"'cildrive\[ray\]'$"):
        connect("auto")


def _without_timings(report: Any) -> Any:
    if isinstance(report, dict):
        return {k: _without_timings(v) for k, v in report.items() if k not in TIMING_KEYS}
    if isinstance(report, list):
        return [_without_timings(v) for v in report]
    return report


def _fails_in_a_task() -> Iterator[int]:
    yield 1
    raise CildriveError("scene.yaml: roads[0].width_m: must be > 0")


@pytest.mark.slow
def test_ray_gives_the_single_machine_results(tmp_path: Path) -> None:
    """One local Ray instance of two CPUs for every check (starting one takes seconds)."""
    import ray  # the [ray] extra, which the test extra includes (here: not at import time)

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             object_store_memory=200 * 2**20)
    try:
        cluster = connect("auto")  # Ray is initialised here, so that instance is used
        assert cluster.workers == 2

        # collect: two shares of runs, one per worker; the same stored bytes
        small = ["--scene", "narrow_track", "--episodes", "4", "--seed", "5", "--width",
                 "96", "--height", "32", "--route-length", "25", "--no-progress"]
        assert main(["collect", *small, "--out", str(tmp_path / "one.h5")]) == 0
        assert main(["collect", *small, "--out", str(tmp_path / "ray.h5"), "--ray",
                     "auto"]) == 0
        assert_same_storage(tmp_path / "one.h5", tmp_path / "ray.h5")

        # evaluate: every metric and every run's summary, but the times
        runs = ["--scene", "parking_lot", "--runs", "5", "--seed", "7", "--route-length",
                "30", "--no-progress"]
        assert main(["evaluate", *runs, "--out", str(tmp_path / "e1")]) == 0
        assert main(["evaluate", *runs, "--out", str(tmp_path / "e2"), "--ray", "auto"]) == 0
        one, two = (json.loads((tmp_path / d / "report.json").read_text())
                    for d in ("e1", "e2"))
        assert one["runs"] == 5 and [r["run_id"] for r in two["per_run"]] == list(range(5))
        assert _without_timings(one) == _without_timings(two)

        # benchmark: a scaled-down split of several scenes, all in flight at once
        bench = ["benchmark", "--driver", "expert", "--splits", "trained", "--runs-scale",
                 "0.05", "--no-progress"]
        assert main([*bench, "--out", str(tmp_path / "b1")]) == 0
        assert main([*bench, "--out", str(tmp_path / "b2"), "--ray", "auto"]) == 0
        one, two = (json.loads((tmp_path / d / "report.json").read_text())
                    for d in ("b1", "b2"))
        assert one["rows"][0]["scenes"] > 1
        assert _without_timings(one) == _without_timings(two)

        # a task's own error arrives as one line, what the task said (this module is sent
        # by value: the workers cannot import the tests)
        ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
        with pytest.raises(CildriveError, match=r"^--ray: a task failed: scene\.yaml: "
                                                r"roads\[0\]\.width_m: must be > 0$"):
            list(cluster.stream(_fails_in_a_task, [()]))
    finally:
        ray.shutdown()
