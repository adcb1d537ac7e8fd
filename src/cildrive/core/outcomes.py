"""How an episode stands or ended: one enum for the simulator, the harness, reports and files.

The integer values are the codes stored in a dataset's ``episodes`` table
(``docs/dataset.md``): 0 success, 1 crash, 2 timeout, 3 route deviation. ``RUNNING`` (-1)
exists only while an episode is being driven and is never written.
"""

from __future__ import annotations

import enum


class Outcome(enum.IntEnum):
    """An episode's state; the values of the ended ones are the on-disk codes."""

    RUNNING = -1  # still driving (never stored)
    SUCCESS = 0  # the route was finished without a crash
    CRASH = 1  # a collision with an obstacle or the drivable edge
    TIMEOUT = 2  # neither, within the time limit
    ROUTE_DEVIATION = 3  # left the planned route: a wrong exit, or onto a road off the route

    @property
    def label(self) -> str:
        """The lower-case name used in reports and JSON (``"crash"``)."""
        return self.name.lower()

    @classmethod
    def parse(cls, value: Outcome | str | int) -> Outcome:
        """An outcome from itself, its name (any case) or its code; ValueError otherwise."""
        if isinstance(value, cls):
            return value
        if isinstance(value, str):
            try:
                return cls[value.upper()]
            except KeyError:
                raise ValueError(f"unknown outcome {value!r}; one of "
                                 f"{[o.label for o in ENDED]}") from None
        return cls(int(value))


ENDED: tuple[Outcome, ...] = (Outcome.SUCCESS, Outcome.CRASH, Outcome.TIMEOUT,
                              Outcome.ROUTE_DEVIATION)
OUTCOME_NAMES: tuple[str, ...] = tuple(o.label for o in ENDED)  # index = on-disk code
