"""Episodes spread over a Ray cluster: ``--ray auto|local|ADDRESS`` of collect, evaluate
and benchmark.

A :class:`Cluster` is a connection to Ray (``pip install 'cildrive[ray]'``). Work goes to
it as tasks, each in its own worker process with its own OpenGL context and renderer:

- :meth:`Cluster.run_episodes` splits the runs of one evaluation over the cluster's CPUs
  and returns every :class:`~cildrive.rollout.harness.EpisodeResult` in run order;
- :meth:`Cluster.stream` runs generator tasks (a collection's shares of episodes) and
  yields what they yield as it arrives, so that no task's output waits whole in memory.

Every run draws from its own generators (``SeedSequence(seed).spawn(runs)[r]``), whatever
batch or process drives it, so a cluster run gives the same results and the same dataset
bytes as a single-machine run with the same seeds. A task's learned policy runs on one
torch thread (as collection workers do), so its forward passes are the same bits as a
single-machine run on one thread (``--threads 1``; the test suite runs that way).

Addresses: ``auto`` joins the cluster that ``ray start`` made on this machine (or
``RAY_ADDRESS``), ``local`` starts a private instance of this machine's CPUs for this
command, anything else (``ray://host:10001``, ``host:6379``) is passed to ``ray.init``. If
Ray is already initialised in this process (a notebook, the test suite), that connection
is used. Every machine of the cluster needs cildrive installed, and the scene files and
checkpoints are sent with the tasks: nothing is read from a worker's disk.
"""

from __future__ import annotations

import importlib
import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import torch

from cildrive.core.errors import CildriveError
from cildrive.navigation.purpose import PurposeConfig
from cildrive.rollout.drivers import make_driver
from cildrive.rollout.harness import Driver, EpisodeResult, run_episodes
from cildrive.sim.config import SimConfig
from cildrive.sim.scene import Scene

log = logging.getLogger(__name__)

INSTALL_HINT = "pip install 'cildrive[ray]'"

__all__ = ["Cluster", "connect", "split_runs"]


def _ray() -> ModuleType:
    """The ``ray`` module. Imported on first use, by name: Ray is an optional extra, and
    importing it costs about a second that no command without ``--ray`` should pay."""
    try:
        return importlib.import_module("ray")
    except ImportError:
        raise CildriveError(f"--ray: Ray is not installed; {INSTALL_HINT}") from None


def split_runs(run_ids: Sequence[int], shares: int) -> list[list[int]]:
    """``run_ids`` dealt round-robin into at most ``shares`` non-empty lists (so that long
    and short runs mix in every share)."""
    shares = max(1, min(int(shares), len(run_ids)))
    return [list(run_ids[k::shares]) for k in range(shares) if run_ids[k::shares]]


def _drive_share(scene: Scene, driver: str, driver_options: dict[str, Any], runs: int,
                 seed: int, sim_config: SimConfig, purpose_config: PurposeConfig,
                 batch_size: int, run_ids: list[int]) -> list[EpisodeResult]:
    """A task: drive ``run_ids`` of an evaluation in this worker."""
    torch.set_num_threads(1)

    def make(s: Scene, cfg: SimConfig) -> Driver:
        return make_driver(driver, s, cfg, **driver_options)

    return run_episodes(scene, make, runs=runs, seed=seed, sim_config=sim_config,
                        purpose_config=purpose_config, batch_size=batch_size,
                        run_ids=run_ids, progress=False)


@dataclass
class Cluster:
    """A connection to Ray; ``workers`` is the number of CPUs its tasks may use."""

    address: str
    workers: int
    _ray: ModuleType

    def run_episodes(self, scene: Scene, driver: str, driver_options: dict[str, Any], *,
                     runs: int, seed: int, sim_config: SimConfig,
                     purpose_config: PurposeConfig, batch_size: int,
                     on_share_done: Callable[[int], None] | None = None,
                     ) -> list[EpisodeResult]:
        """What :func:`~cildrive.rollout.harness.run_episodes` returns for the ``runs`` runs,
        driven in one task per share of :func:`split_runs` (at most ``workers``).
        ``on_share_done(n)`` is called with each finished share's run count."""
        ray = self._ray
        task = ray.remote(num_cpus=1, max_retries=0)(_drive_share)
        scene_ref, options_ref = ray.put(scene), ray.put(driver_options)
        pending = {task.remote(scene_ref, driver, options_ref, runs, seed, sim_config,
                               purpose_config, batch_size, share): len(share)
                   for share in split_runs(range(runs), self.workers)}
        results: list[EpisodeResult] = []
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    results.extend(self._get(ref))
                    count = pending.pop(ref)
                    if on_share_done is not None:
                        on_share_done(count)
        finally:
            self._cancel(list(pending))  # after a failure: the other shares are not wanted
        return sorted(results, key=lambda r: r.run_id)

    def stream(self, fn: Callable[..., Iterator[Any]], jobs: Sequence[tuple[Any, ...]]
               ) -> Iterator[Any]:
        """Run ``fn(*job)`` for every job as a Ray generator task and yield every item they
        yield, in the order they arrive."""
        ray = self._ray
        task = ray.remote(num_cpus=1, max_retries=0, num_returns="streaming")(fn)
        generators = [task.remote(*job) for job in jobs]
        try:
            while generators:
                ready, _ = ray.wait(generators, num_returns=1)
                for gen in ready:
                    try:
                        ref = next(gen)
                    except StopIteration:
                        generators.remove(gen)
                        continue
                    yield self._get(ref)
        finally:  # a failure here or in a task, or the consumer stopped: end the rest
            self._cancel(generators)

    def _cancel(self, refs: Sequence[Any]) -> None:
        for ref in refs:
            try:
                self._ray.cancel(ref, force=True)
            except Exception:  # already finished, or the cluster is gone: nothing to end
                log.debug("ray: could not cancel a task", exc_info=True)

    def _get(self, ref: Any) -> Any:
        try:
            return self._ray.get(ref)
        except self._ray.exceptions.RayTaskError as exc:  # the task's own error, in one line
            cause = exc.cause if getattr(exc, "cause", None) is not None else exc
            if isinstance(cause, CildriveError):
                raise CildriveError(f"--ray: a task failed: {cause}") from None
            raise CildriveError(f"--ray: a task failed: {type(cause).__name__}: "
                                f"{str(cause).strip().splitlines()[-1] if str(cause) else ''}"
                                ) from None
        except self._ray.exceptions.RayError as exc:  # a worker died, the cluster went away
            raise CildriveError(f"--ray: {type(exc).__name__}: "
                                f"{str(exc).strip().splitlines()[0]}") from None


def connect(address: str) -> Cluster:
    """Join (``auto``, an address) or start (``local``) a Ray cluster; see the module."""
    if not isinstance(address, str) or not address.strip():
        raise CildriveError("--ray: give auto, local or a cluster address")
    ray = _ray()
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "logging_level": logging.WARNING}
        try:
            if address == "local":
                ray.init(**kwargs)
            else:
                ray.init(address=address, **kwargs)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            hint = (" (is a cluster running? `ray start --head` makes one, or use --ray "
                    "local)" if address == "auto" else "")
            raise CildriveError(f"--ray {address}: cannot connect: "
                                f"{str(exc).strip().splitlines()[0]}{hint}") from None
    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < 1:
        raise CildriveError(f"--ray {address}: the cluster has no CPUs for tasks")
    log.info("ray: %s, %d CPUs", address, cpus)
    return Cluster(address=address, workers=cpus, _ray=ray)
