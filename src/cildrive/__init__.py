"""cildrive: camera-based conditional imitation learning with an embedded CPU simulator.

Importing the package registers the Gymnasium environments ``cildrive/NarrowTrack-v0``,
``cildrive/ParkingLot-v0`` and ``cildrive/Scene-v0``. The code is layered
(``docs/architecture.md``): ``core`` < ``sim`` < ``navigation`` < ``expert`` <
``policy``, ``data`` < ``training``, ``rollout`` < ``viz`` < ``pipelines`` < ``cli``.
"""

from __future__ import annotations

from cildrive.core.provenance import VERSION as __version__
from cildrive.sim.registration import register_envs as _register_envs

__all__ = ["__version__"]

_register_envs()
