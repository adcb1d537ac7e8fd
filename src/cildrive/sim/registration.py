"""Gymnasium registration of the cildrive environments (done on ``import cildrive``)."""

from __future__ import annotations

import gymnasium as gym

ENTRY_POINT = "cildrive.sim.env:CILDriveEnv"
VECTOR_ENTRY_POINT = "cildrive.sim.vector_env:CILDriveVectorEnv"

ENV_IDS: dict[str, str | None] = {
    "cildrive/NarrowTrack-v0": "narrow_track",
    "cildrive/ParkingLot-v0": "parking_lot",
    "cildrive/NarrowTrackDynamic-v0": "narrow_track_dynamic",  # with moving agents
    "cildrive/ParkingLotDynamic-v0": "parking_lot_dynamic",
    "cildrive/Scene-v0": None,  # any scene: gymnasium.make("cildrive/Scene-v0", scene=PATH)
}


def register_envs() -> None:
    """Register every cildrive env id with Gymnasium, once."""
    for env_id, scene in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs={"scene": scene} if scene else {},
        )
