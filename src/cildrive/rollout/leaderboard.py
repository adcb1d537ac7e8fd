"""The benchmark's numbers, from the ``per_run`` entries of evaluation reports.

:func:`leaderboard_metrics` turns a list of run summaries (``per_run`` of
:func:`cildrive.rollout.evaluate.run_evaluation`'s report, pooled over the scenes of a
split, or one scene's) into the leaderboard's numbers; ``docs/benchmark.md`` gives every
formula. The driving score follows the CARLA leaderboard: per run
``DS_i = RC_i * P_i``, with ``RC_i`` the route completion in [0, 1] and ``P_i`` the product
of the penalty coefficients of the run's infractions (:data:`PENALTY`); the split's score
is ``100 * mean(DS_i)``. A run here ends at its first collision, so ``P_i`` has at most one
factor; a route deviation ends the route (its ``RC_i`` is what was driven before) with no
further penalty, as in CARLA.

Reads keys that other parts add with defaults: ``route_deviation`` outcomes and a run's
``crossings`` (``commanded``, ``taken``, ``correct`` per intersection crossed).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from cildrive.core.outcomes import Outcome

# CARLA leaderboard penalty coefficients, by what was hit
PENALTY_PEDESTRIAN = 0.50  # a walking agent
PENALTY_VEHICLE = 0.60  # a parked car, or a moving one
PENALTY_STATIC = 0.65  # anything else: pillar, wall, cone, curb, the drivable area's edge
PENALTY: dict[str, float] = {"parked_car": PENALTY_VEHICLE, "pedestrian": PENALTY_PEDESTRIAN}
ROUTE_DEVIATION = Outcome.ROUTE_DEVIATION.label


def penalty(run: Mapping[str, Any]) -> float:
    """``P_i``: 1 without an infraction; the collision's coefficient after a crash."""
    if run.get("outcome") != "crash":
        return 1.0
    crash = run.get("crash") or {}
    if crash.get("kind") == "agent":
        return PENALTY_PEDESTRIAN if crash.get("agent_kind") == "pedestrian" else PENALTY_VEHICLE
    return PENALTY.get(str(crash.get("obstacle_kind")), PENALTY_STATIC)


def driving_score(run: Mapping[str, Any]) -> float:
    """``DS_i = RC_i * P_i`` in [0, 1]."""
    return float(run.get("route_completion", 0.0)) * penalty(run)


def _per_100(k: int, n: int) -> float:
    return 100.0 * k / n if n else 0.0


def command_accuracy(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Correct exits over decided crossings, pooled and per purpose, as in
    ``cildrive evaluate``'s report: a crossing the run ended inside (``correct`` None: it
    finished, crashed or timed out in the zone) took no exit and does not count. ``None``
    where no run reports ``crossings`` or none was decided."""
    commanded: dict[str, int] = {}
    correct: dict[str, int] = {}
    seen = False
    for run in runs:
        crossings = run.get("crossings")
        if crossings is None:
            continue
        seen = True
        for c in crossings:
            if c.get("correct") is None:
                continue
            p = str(c.get("commanded"))
            commanded[p] = commanded.get(p, 0) + 1
            correct[p] = correct.get(p, 0) + int(bool(c.get("correct")))
    total = sum(commanded.values())
    return {
        "command_accuracy": (sum(correct.values()) / total) if seen and total else None,
        "commanded_crossings": total if seen else None,
        "command_accuracy_by_purpose": {
            p: {"commanded": n, "correct": correct[p], "accuracy": correct[p] / n}
            for p, n in sorted(commanded.items())} if seen else None,
    }


def leaderboard_metrics(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The leaderboard's numbers for a set of run summaries (see the module docstring)."""
    n = len(runs)
    outcomes = [str(r.get("outcome")) for r in runs]
    crashes = outcomes.count("crash")
    deviations = outcomes.count(ROUTE_DEVIATION)
    distance_km = sum(float(r.get("distance_m", 0.0)) for r in runs) / 1000.0
    infractions = crashes + deviations
    return {
        "runs": n,
        "successes": outcomes.count("success"),
        "crashes": crashes,
        "route_deviations": deviations,
        "timeouts": outcomes.count("timeout"),
        "success_pct": _per_100(outcomes.count("success"), n),
        "crashes_per_100": _per_100(crashes, n),
        "route_deviations_per_100": _per_100(deviations, n),
        "timeouts_per_100": _per_100(outcomes.count("timeout"), n),
        "route_completion": (sum(float(r.get("route_completion", 0.0)) for r in runs) / n
                             if n else None),
        "distance_km": distance_km,
        "infractions": infractions,
        "infractions_per_km": infractions / distance_km if distance_km > 0 else None,
        **command_accuracy(runs),
        "driving_score": 100.0 * sum(driving_score(r) for r in runs) / n if n else None,
    }
