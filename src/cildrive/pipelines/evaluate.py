"""``cildrive evaluate``: an evaluation and its report files.

:func:`evaluate` runs :func:`cildrive.rollout.evaluate.run_evaluation` and writes, into
the output folder:

* ``report.json``: the report (metrics, every run, what made it; see
  :mod:`cildrive.rollout.evaluate` and ``docs/evaluation.md``), written last, so its
  presence means the others are complete; ``files`` names the other two;
* ``report.md``: the metrics as a table, the figure, the crashes and route deviations
  (:func:`cildrive.viz.report.evaluation_markdown`);
* ``trajectories.png``: the paper's figure 2 for these runs
  (:func:`cildrive.viz.report.plot_trajectories`).

Nothing is written unless every run finished; an existing report is kept unless
``force``. Before driving, the runs are checked against the checkpoint's training data
(:mod:`cildrive.rollout.leakage`): runs that repeat a training episode are named in one
line on stderr and in ``report.json``'s ``leakage``; with ``strict`` the evaluation is
refused instead (:class:`~cildrive.rollout.leakage.LeakageError`), nothing written.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cildrive.core.errors import CildriveError
from cildrive.core.io import write_json, write_text_atomic
from cildrive.navigation.purpose import PurposeConfig
from cildrive.policy.predictor import Predictor
from cildrive.policy.runtime import RuntimeConfig
from cildrive.rollout.cluster import connect
from cildrive.rollout.evaluate import (
    FIGURE_NAME,
    MARKDOWN_NAME,
    REPORT_NAME,
    run_evaluation,
)
from cildrive.rollout.harness import EpisodeResult
from cildrive.rollout.leakage import assess_checkpoint
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene
from cildrive.sim.scene_io import load_scene
from cildrive.viz.report import evaluation_markdown, save_trajectory_figure


def evaluate(
    scene: str,
    *,
    driver: str | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    predictor: Predictor | None = None,
    runtime_config: RuntimeConfig | None = None,
    device: str = "cpu",
    decode: str | None = None,
    runs: int,
    seed: int,
    out_dir: str | os.PathLike[str],
    batch_size: int = 16,
    render: bool | None = None,
    force: bool = False,
    sim_config: SimConfig | None = None,
    sim_overrides: dict[str, Any] | None = None,
    purpose_config: PurposeConfig | None = None,
    progress: bool = True,
    strict: bool = False,
    warn: Callable[[str], None] | None = None,
    ray: str | None = None,
    **driver_options: Any,
) -> tuple[dict[str, Any], Path]:
    """Run the evaluation and write its reports; returns (report, report.json's path).

    The arguments are :func:`cildrive.rollout.evaluate.run_evaluation`'s, plus
    ``out_dir``, ``force`` (replace an existing report), ``strict`` (refuse runs that
    repeat training episodes, see the module docstring), ``warn`` (where the leakage
    line goes; default: stderr) and ``ray`` (an address for
    :func:`cildrive.rollout.cluster.connect`: the runs go to that Ray cluster).
    """
    out = Path(out_dir) / REPORT_NAME
    if out.exists() and not force:
        raise CildriveError(f"{out}: exists; pass --force to overwrite it")
    if out.parent.exists() and not out.parent.is_dir():
        raise CildriveError(f"{out.parent}: exists and is not a folder")
    leakage = assess_checkpoint(
        checkpoint, load_scene(scene, need_starts=True), seed, range(runs),
        driver="expert" if checkpoint is None and predictor is None else "policy")
    leakage.enforce(strict)
    if leakage.message is not None:
        (warn or _stderr)(leakage.message)
    cluster = connect(ray) if ray is not None else None
    ev = run_evaluation(scene, driver=driver, checkpoint=checkpoint, predictor=predictor,
                        runtime_config=runtime_config, device=device, decode=decode,
                        runs=runs, seed=seed, batch_size=batch_size, render=render,
                        sim_config=sim_config, sim_overrides=sim_overrides,
                        purpose_config=purpose_config, progress=progress, cluster=cluster,
                        **driver_options)
    ev.report["leakage"] = leakage.to_json()
    write_evaluation(ev.report, ev.results, ev.scene, out)
    return ev.report, out


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def write_evaluation(report: dict[str, Any], results: Sequence[EpisodeResult], scene: Scene,
                     path: Path) -> None:
    """The figure, report.md, then report.json (last: it vouches for the other two)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    title = (f"{report['scene']}: {report['driver']}, {report['runs']} runs, "
             f"{report['crashes']} crashes, {report.get('route_deviations', 0)} route deviations")
    save_trajectory_figure(scene, results, path.parent / FIGURE_NAME, title=title)
    write_text_atomic(path.parent / MARKDOWN_NAME, evaluation_markdown(report,
                                                                      figure=FIGURE_NAME))
    write_report(report, path)


def write_report(report: dict[str, Any], path: Path) -> None:
    """Write ``report`` as JSON atomically: a reader never sees half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, report)
