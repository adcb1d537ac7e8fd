"""The core anchors: the outcome codes on disk, atomic writes, the JSON policy, provenance,
number checks and the typed loader's defaults merge."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from cildrive.core import checks
from cildrive.core.config import load_typed, merge
from cildrive.core.errors import ConfigError, DatasetError
from cildrive.core.io import atomic_path, canonical_json, to_jsonable, write_json
from cildrive.core.outcomes import ENDED, OUTCOME_NAMES, Outcome
from cildrive.core.provenance import VERSION, code_version
from cildrive.core.units import FULL_LOCK_WHEEL_DEG, FULL_LOCK_WHEEL_RAD


def test_the_outcome_codes_are_the_ones_datasets_store() -> None:
    # docs/dataset.md: 0 success, 1 crash, 2 timeout, 3 route_deviation; files written
    # before still read
    assert [int(o) for o in ENDED] == [0, 1, 2, 3]
    assert OUTCOME_NAMES == ("success", "crash", "timeout", "route_deviation")
    assert Outcome.parse("route_deviation") is Outcome.ROUTE_DEVIATION
    assert Outcome.RUNNING not in ENDED and int(Outcome.RUNNING) == -1
    assert Outcome.parse("CRASH") is Outcome.CRASH and Outcome.parse(2) is Outcome.TIMEOUT
    with pytest.raises(ValueError, match="unknown outcome"):
        Outcome.parse("crashed")


def test_an_atomic_write_that_fails_leaves_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "report.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        assert tmp.suffix == ".json" and tmp.parent == tmp_path
        raise RuntimeError("the writer failed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json"]
    write_json(target, {"a": 1})
    assert json.loads(target.read_text()) == {"a": 1}


def test_one_json_policy_for_non_finite_numbers_and_numpy() -> None:
    @dataclass
    class D:
        x: float = math.nan
        ys: tuple[float, ...] = (1.0, math.inf)

    value = {"d": D(), "a": np.arange(3), "s": {3, 1}, "n": np.float32(0.5), "p": Path("f")}
    assert to_jsonable(value) == {"d": {"x": None, "ys": [1.0, None]}, "a": [0, 1, 2],
                                  "s": [1, 3], "n": 0.5, "p": "f"}
    assert canonical_json({"b": 1, "a": math.nan}) == '{"a":null,"b":1}'
    with pytest.raises(TypeError, match="object"):
        to_jsonable(object())


def test_provenance_names_the_release() -> None:
    cv = code_version()
    assert set(cv) == {"version", "git_commit", "git_dirty"} and cv["version"] == VERSION
    assert FULL_LOCK_WHEEL_RAD == pytest.approx(math.radians(FULL_LOCK_WHEEL_DEG))


def test_number_checks_name_the_key_and_refuse_bools_and_nan() -> None:
    assert checks.positive(2, "a") == 2.0
    for bad in (math.nan, math.inf, True, "1", None):
        with pytest.raises(ConfigError, match=r"^a: must be a finite number"):
            checks.finite(bad, "a")
    with pytest.raises(ConfigError, match=r"^b: must be in \[0, 1\], got 2"):
        checks.in_range(2, "b", low=0, high=1)
    with pytest.raises(DatasetError, match="c: 1 of 3 values are not finite"):
        checks.all_finite([0.0, math.nan, 1.0], "c", error=DatasetError)


@dataclass(frozen=True, kw_only=True)
class _Inner:
    a: float = 1.0
    b: int = 2


@dataclass(frozen=True, kw_only=True)
class _Outer:
    inner: _Inner = field(default_factory=lambda: _Inner(a=5.0))
    name: str = "x"


def test_a_file_that_sets_one_key_keeps_the_sections_other_defaults(tmp_path: Path) -> None:
    f = tmp_path / "c.yaml"
    f.write_text("inner:\n  b: 7\n")
    cfg = load_typed(_Outer, f, ["name=y"], defaults=_Outer())
    assert cfg == _Outer(inner=_Inner(a=5.0, b=7), name="y")
    assert merge({"a": {"b": 1, "c": 2}}, {"a": {"c": 3}}) == {"a": {"b": 1, "c": 3}}
    f.write_text("inner:\n  z: 1\n")
    with pytest.raises(ConfigError, match=rf"^{f}: inner.z: unknown key"):
        load_typed(_Outer, f, defaults=_Outer())
