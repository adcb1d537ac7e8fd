"""The bounded YAML loader: hostile documents are refused fast, in one line, in little
memory; documents within the limits load exactly as ``yaml.safe_load`` loads them."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import pytest
import yaml

from cildrive.core.config import SHIPPED_CONFIG_DIR, apply_override, read_yaml_mapping
from cildrive.core.errors import ConfigError
from cildrive.core.yaml_io import (
    MAX_YAML_BYTES,
    YamlError,
    YamlTooLarge,
    excerpt,
    parse_yaml,
    read_yaml,
)

SCENE_DIR = Path(__file__).resolve().parents[2] / "src" / "cildrive" / "sim" / "scenes"


def alias_bomb(levels: int, key: str = "obstacles") -> str:
    """``levels`` levels of nine aliases of the level below: 9**levels values."""
    items = ["&a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    items += [f"&a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return f"{key}: [{', '.join(items)}]\n"


def refused_fast(text: str) -> YamlError:
    """Refused in little memory (which also bounds the time: nothing is expanded)."""
    tracemalloc.start()
    try:
        with pytest.raises(YamlTooLarge) as err:
            parse_yaml(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * 2**20
    assert "\n" not in err.value.reason and len(err.value.reason) < 300
    return err.value


def test_an_alias_bomb_is_refused_before_it_expands() -> None:
    # 9**9 = 387 million values from 800 bytes: yaml.safe_load shares them, and the
    # schema check or an error message then walked them all (minutes, GBs).
    err = refused_fast(alias_bomb(9))
    assert "more than 250,000 values" in err.reason and "at line 1" in err.reason


def test_deep_nesting_is_refused_not_a_recursion_error() -> None:
    err = refused_fast("a: " + "[" * 100_000 + "]" * 100_000 + "\n")
    assert "nested more than 64 levels deep" in err.reason


def test_a_recursive_alias_is_refused() -> None:
    err = refused_fast("a: &x [1, *x]\n")
    assert "recursive alias" in err.reason


def test_the_limits_are_exact() -> None:
    text = "a: &x [1, 2, 3]\nb: [*x, *x]\n"  # 1 + (1 + 4) + (1 + (1 + 4 + 4)) = 16 values
    assert parse_yaml(text, max_nodes=16) == {"a": [1, 2, 3], "b": [[1, 2, 3], [1, 2, 3]]}
    with pytest.raises(YamlTooLarge, match="more than 15 values"):
        parse_yaml(text, max_nodes=15)
    assert parse_yaml("[[[1]]]", max_depth=4) == [[[1]]]
    with pytest.raises(YamlTooLarge, match="nested more than 3 levels"):
        parse_yaml("[[[1]]]", max_depth=3)


def test_documents_within_the_limits_load_as_safe_load_loads_them() -> None:
    texts = [p.read_text() for p in sorted(SCENE_DIR.glob("*.yaml"))]
    texts += [p.read_text() for p in sorted(SHIPPED_CONFIG_DIR.glob("*.yaml"))]
    texts += ["base: &b {x: 1, y: [1, 2]}\nover:\n  <<: *b\n  y: 3\n", "", "- 1e6\n- 1.0e+6\n"]
    assert len(texts) > 5
    for text in texts:
        assert parse_yaml(text) == yaml.safe_load(text)


def test_a_file_over_the_size_cap_is_refused_without_reading_it(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    with big.open("wb") as f:
        f.truncate(MAX_YAML_BYTES + 1)  # sparse: nothing to read fast, if it were read
    tracemalloc.start()
    try:
        with pytest.raises(YamlTooLarge, match="MiB"):
            read_yaml(big)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 2**20


def test_read_errors_are_one_line(tmp_path: Path) -> None:
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(YamlError, match=r"not UTF-8 text \(byte 0xe9 at offset 9\)"):
        read_yaml(latin)
    with pytest.raises(YamlError, match="cannot read"):
        read_yaml(tmp_path / "missing.yaml")
    crlf = tmp_path / "crlf.yaml"
    crlf.write_bytes(b"a: 1\r\nb: [1,\r\n  2\r\nc: 3\r\n")
    with pytest.raises(YamlError, match="not valid YAML at line 4, column 2") as err:
        read_yaml(crlf)  # lines counted as Path.read_text counts them
    assert "\n" not in str(err.value)


def test_config_files_use_the_bounded_loader(tmp_path: Path) -> None:
    cases = {
        "bomb.yaml": alias_bomb(9, key="optim"),
        "deep.yaml": "optim: " + "[" * 100_000 + "]" * 100_000 + "\n",
        "syntax.yaml": "optim:\n  lr: [1,\n  x: 2\n",
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ConfigError) as err:
            read_yaml_mapping(path)
        assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)
        assert len(str(err.value)) < 300 + len(str(path))
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ConfigError, match=r"latin\.yaml: cannot read: not UTF-8"):
        read_yaml_mapping(latin)


def test_a_set_value_beyond_the_limits_is_refused() -> None:
    raw: dict[str, object] = {}
    value = alias_bomb(9, key="x").split(": ", 1)[1]
    with pytest.raises(ConfigError, match=r"--set optim\.lr: refused"):
        apply_override(raw, f"optim.lr={value}")
    apply_override(raw, "data.path=a: b: c")  # not YAML: kept as text, as before
    assert raw == {"data": {"path": "a: b: c"}}


def test_excerpt_is_short_whatever_the_value() -> None:
    shared = [1] * 9
    for _ in range(8):
        shared = [shared] * 9  # 9**9 leaves, shared: a full repr would never end
    for value in (shared, "x" * 10**6, 10**400, {str(i): i for i in range(10**5)}):
        assert len(excerpt(value)) <= 80
    assert excerpt([1, 2.5, "a"]) == "[1, 2.5, 'a']"
