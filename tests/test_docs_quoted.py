"""Defaults that the docs and the command-line help quote are the code's defaults.

A default lives in a config dataclass; a doc or a ``--help`` line that states it is
checked here, so that changing the code without the prose fails.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from cildrive.cli.main import build_parser
from cildrive.expert.noise import NoiseConfig
from cildrive.policy.runtime import RuntimeConfig
from cildrive.rollout.harness import EVAL_START_LATERAL_NOISE_M, EVAL_START_YAW_NOISE_RAD
from cildrive.rollout.settings import CollectionConfig, EvaluationConfig
from cildrive.training.config import load_config

DOCS = Path(__file__).resolve().parents[1] / "docs"
EVAL = EvaluationConfig()
COLLECT = CollectionConfig()

# flag -> the default it documents, read from the code
EVALUATE_FLAGS = {
    "--runs": EVAL.runs, "--seed": EVAL.seed, "--batch-size": EVAL.batch_size,
    "--route-length": EVAL.sim.route_length_m,
    "--start-lateral-noise": EVAL.sim.start_lateral_noise_m,
    "--start-yaw-noise": EVAL.sim.start_yaw_noise_rad,
    "--filter-cutoff-hz": EVAL.runtime.filter_cutoff_hz,
}
COLLECT_FLAGS = {
    "--workers": COLLECT.workers, "--batch-size": COLLECT.batch_size,
    "--route-length": COLLECT.sim.route_length_m, "--width": COLLECT.sim.camera.width,
    "--height": COLLECT.sim.camera.height,
    "--noise-probability": NoiseConfig().episode_probability,
}


def _subparser(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def _help_defaults(command: str) -> dict[str, float]:
    out = {}
    for action in _subparser(command)._actions:
        m = re.search(r"default (-?[0-9.]+)", action.help or "")
        if m and action.option_strings:
            out[action.option_strings[-1]] = float(m.group(1))
    return out


@pytest.mark.parametrize(("command", "flags"), [("evaluate", EVALUATE_FLAGS),
                                                ("collect", COLLECT_FLAGS)])
def test_help_quotes_the_configs_defaults(command: str, flags: dict[str, float]) -> None:
    quoted = _help_defaults(command)
    assert set(quoted) == set(flags), f"{command}: flags quoting a default: {sorted(quoted)}"
    for flag, value in flags.items():
        assert quoted[flag] == pytest.approx(value), f"{command} {flag}"


def test_evaluation_md_quotes_the_runtime_and_evaluation_defaults() -> None:
    text = (DOCS / "evaluation.md").read_text(encoding="utf-8")
    rt = RuntimeConfig()
    fields = re.search(r"`RuntimeConfig` fields: (.*?)\. The runtime", text, re.S)
    assert fields, "the RuntimeConfig fields paragraph"
    quoted = dict(re.findall(r"`(\w+)` \(([0-9.]+)", fields.group(1)))
    assert set(quoted) == {"filter_cutoff_hz", "cruise_speed_kmh", "min_speed_mps",
                           "steer_at_floor", "stop_below_mps"}
    assert f"`speed_source` (`{rt.speed_source}`" in fields.group(1)
    for key, value in quoted.items():
        assert float(value) == pytest.approx(getattr(rt, key)), key
    assert f"`fc` = {rt.filter_cutoff_hz:g} Hz" in text
    assert f"RuntimeConfig(filter_cutoff_hz={rt.filter_cutoff_hz})" in text
    assert (f"N(0, {EVAL_START_LATERAL_NOISE_M:g} m) sideways and "
            f"N(0, {EVAL_START_YAW_NOISE_RAD:g} rad)") in text
    assert f"random routes of {EVAL.sim.route_length_m:g} m" in text
    synopsis = re.search(r"```\ncildrive evaluate (.*?)```", text, re.S)
    assert synopsis
    assert f"[--runs {EVAL.runs}] [--seed {EVAL.seed}]" in synopsis.group(1)
    assert f"[--batch-size {EVAL.batch_size}]" in synopsis.group(1)


def test_the_cpu_config_decodes_as_the_docs_say() -> None:
    text = (DOCS / "evaluation.md").read_text(encoding="utf-8")
    assert load_config("cpu").model.decode.value == "argmax"
    assert "argmax decoding and 4 Hz" in text and RuntimeConfig().filter_cutoff_hz == 4.0
