"""cildrive: camera-based conditional imitation learning with an embedded CPU simulator.

Importing the package registers the Gymnasium environments ``cildrive/NarrowTrack-v0``,
``cildrive/ParkingLot-v0`` and ``cildrive/Scene-v0``.
"""

from __future__ import annotations

__version__ = "0.1.0"

from cildrive.sim.registration import register_envs as _register_envs

_register_envs()
