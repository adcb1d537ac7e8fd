"""Driving purposes (the paper's d) and their explicit order.

The integer value of each purpose is its index in observations, datasets and network
branches. The order is written down here once and stored with every artifact, never
implied by position elsewhere (CIL and CILRS disagree on it).
"""

from __future__ import annotations

import enum


class DrivingPurpose(enum.IntEnum):
    """What the vehicle is asked to do: follow the road, or take a way through a junction."""

    FOLLOW = 0  # d_f: away from intersections
    STRAIGHT = 1  # d_s
    LEFT = 2  # d_l
    RIGHT = 3  # d_r


PURPOSE_ORDER: tuple[str, ...] = tuple(p.name.lower() for p in DrivingPurpose)
