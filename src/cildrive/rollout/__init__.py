"""Putting a driver into the simulator: the closed-loop harness, the driver factory,
recording datasets (``collect``) and closed-loop evaluation (``evaluate``).

The only layer that runs a driver in a simulator. :func:`run_episodes` is the harness's
entry point.
"""

from __future__ import annotations

from cildrive.rollout.harness import Driver, EpisodeResult, run_episodes

__all__ = ["Driver", "EpisodeResult", "run_episodes"]
