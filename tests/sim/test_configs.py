"""Every config of sim, navigation and expert loads through the one typed config loader."""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml

from cildrive.core.config import build, load_typed, to_plain
from cildrive.core.errors import ConfigError
from cildrive.expert.avoidance import AvoidanceConfig
from cildrive.expert.driver import ExpertConfig
from cildrive.expert.noise import NoiseConfig
from cildrive.expert.speed import SpeedRule
from cildrive.navigation.purpose import PurposeConfig
from cildrive.sim.camera import Appearance, CameraConfig
from cildrive.sim.config import ActionMode, SimConfig
from cildrive.sim.env import make_config
from cildrive.sim.vehicle import VehicleParams

# class, a numeric key (dotted through sections), an override and the field it must change
CASES: list[tuple[type, str, str, Any]] = [
    (SimConfig, "route_length_m", "vehicle.max_speed_mps=7.5", ("vehicle", "max_speed_mps")),
    (CameraConfig, "hfov_deg", "ground_filter=bilinear", ("ground_filter",)),
    (Appearance, "ground_noise", "sun_rgb=[0.5, 0.5, 0.5]", ("sun_rgb",)),
    (VehicleParams, "wheelbase_m", "steer_lag_s=0.0", ("steer_lag_s",)),
    (ExpertConfig, "lookahead_gain_s", "avoidance.margin_m=0.7", ("avoidance", "margin_m")),
    (AvoidanceConfig, "probe_m", "lead_m=2.0", ("lead_m",)),
    (SpeedRule, "min_speed_mps", "steer_at_floor=0.5", ("steer_at_floor",)),
    (NoiseConfig, "max_steer", "min_duration_s=1.0", ("min_duration_s",)),
    (PurposeConfig, "alpha_m", "beta_rad=0.3", ("beta_rad",)),
]
IDS = [c[0].__name__ for c in CASES]


def _nested(key: str, value: Any) -> dict[str, Any]:
    head, _, rest = key.partition(".")
    return {head: _nested(rest, value) if rest else value}


@pytest.mark.parametrize(("cls", "key", "override", "changed"), CASES, ids=IDS)
def test_defaults_round_trip(cls: type, key: str, override: str, changed: tuple) -> None:
    assert build(cls, to_plain(cls())) == cls()
    assert load_typed(cls, None) == cls()
    assert load_typed(cls, yaml.safe_load(yaml.safe_dump(to_plain(cls())))) == cls()


@pytest.mark.parametrize(("cls", "key", "override", "changed"), CASES, ids=IDS)
def test_unknown_key_names_the_file_and_key(cls: type, key: str, override: str, changed: tuple,
                                            tmp_path: Path) -> None:
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump({**to_plain(cls()), "bogus_key": 1}), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_typed(cls, path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: bogus_key: unknown key")


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "fast", True, None],
                         ids=["nan", "inf", "-inf", "string", "bool", "null"])
@pytest.mark.parametrize(("cls", "key", "override", "changed"), CASES, ids=IDS)
def test_bad_number_names_the_key(cls: type, key: str, override: str, changed: tuple,
                                  bad: Any, tmp_path: Path) -> None:
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(_nested(key, bad)), encoding="utf-8")
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: .*{re.escape(key)}: "):
        load_typed(cls, path)
    with pytest.raises(ConfigError, match=rf"{re.escape(key)}: "):
        load_typed(cls, None, [f"{key}={yaml.safe_dump(bad).splitlines()[0]}"])


@pytest.mark.parametrize(("cls", "key", "override", "changed"), CASES, ids=IDS)
def test_override_changes_exactly_that_field(cls: type, key: str, override: str,
                                             changed: tuple) -> None:
    default, got = to_plain(cls()), to_plain(load_typed(cls, None, [override]))
    want = yaml.safe_load(override.partition("=")[2])
    node_default, node_got = default, got
    for part in changed[:-1]:
        node_default, node_got = node_default[part], node_got[part]
    assert node_got[changed[-1]] == want != node_default[changed[-1]]
    node_got[changed[-1]] = node_default[changed[-1]]
    assert got == default  # nothing else moved


def test_optional_and_enum_sections() -> None:
    cfg = load_typed(ExpertConfig, {"avoidance": None, "speed": {"min_speed_mps": 2.0}})
    assert cfg.avoidance is None and cfg.speed == SpeedRule(min_speed_mps=2.0)
    assert build(ExpertConfig, to_plain(cfg)) == cfg
    sim = load_typed(SimConfig, None, ["action_mode=steer", "timeout_s=30", "camera.width=96"])
    assert sim.action_mode is ActionMode.STEER and sim.timeout_s == 30.0
    assert sim.camera == CameraConfig(width=96)
    with pytest.raises(ConfigError, match=r"action_mode: must be one of"):
        load_typed(SimConfig, {"action_mode": "throttle"})
    with pytest.raises(ConfigError, match=r"sun_rgb: must have 3 items"):
        load_typed(Appearance, {"sun_rgb": [1.0, 1.0]})


def test_post_init_checks_reach_the_loader() -> None:
    with pytest.raises(ConfigError, match=r"^<config>: vehicle\.wheelbase_m: "):
        load_typed(SimConfig, {"vehicle": {"wheelbase_m": -1.0}})
    with pytest.raises(ConfigError, match=r"expert\.avoidance\.station_step_m: must be > 0"):
        load_typed(ExpertConfig, {"avoidance": {"station_step_m": 0.0}})
    with pytest.raises(ConfigError, match=r"camera\.far_m: must be greater than near_m"):
        load_typed(CameraConfig, {"near_m": 5.0, "far_m": 1.0})


def test_make_config_merges_sections_over_a_base() -> None:
    base = SimConfig(render=False, camera=CameraConfig(width=48, height=16))
    cfg = make_config(base, camera={"height": 32}, route_length_m=40)
    assert cfg.camera == CameraConfig(width=48, height=32)
    assert cfg.render is False and cfg.route_length_m == 40.0
    assert make_config(base) == base
    with pytest.raises(ConfigError, match=r"sim\.camera\.widht: unknown key"):
        make_config({"camera": {"widht": 3}})
