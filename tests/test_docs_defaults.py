"""What ``docs/architecture.md`` quotes from the code still holds.

The page quotes no numeric defaults (those live in tables checked elsewhere, e.g.
``docs/training.md`` by ``tests/test_config.py``); what it does quote is names: the layer
order, dotted ``cildrive...`` names, the modules each package holds, and files. Code
moves; these tests fail when a quoted name no longer exists, so the page is corrected in
the same change.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

import cildrive

ROOT = Path(__file__).resolve().parents[1]
SRC = Path(cildrive.__file__).resolve().parent
DOC = ROOT / "docs" / "architecture.md"
TEXT = DOC.read_text(encoding="utf-8")
DOTTED = sorted(set(re.findall(r"`(cildrive(?:\.\w+)+)`", TEXT)))


def _resolve(dotted: str) -> object:
    """The module or attribute ``dotted`` names: the longest importable prefix, then attrs."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        for attr in parts[cut:]:
            obj = getattr(obj, attr)  # AttributeError: the name is stale
        return obj
    raise ModuleNotFoundError(dotted)


def test_the_page_quotes_names() -> None:
    assert len(DOTTED) > 20, "the extraction of dotted names found almost nothing"


@pytest.mark.parametrize("dotted", DOTTED)
def test_dotted_name_resolves(dotted: str) -> None:
    try:
        _resolve(dotted)
    except (ImportError, AttributeError) as exc:
        pytest.fail(f"docs/architecture.md names `{dotted}`, which does not resolve: {exc}")


def _doc_layers() -> list[tuple[str, ...]]:
    """The layer picture's first code block, top to bottom: a rank per line of names."""
    block = TEXT.split("```", 2)[1]
    ranks = []
    for line in block.splitlines():
        m = re.match(r"\s*([a-z]+(?:\s*\|\s*[a-z]+)*)\s{2,}", line + "  ")
        if m:
            ranks.append(tuple(sorted(n.strip() for n in m.group(1).split("|"))))
    return ranks


def _test_layers() -> list[tuple[str, ...]]:
    """``LAYERS`` of tests/test_architecture.py (read from its syntax tree, not imported)."""
    tree = ast.parse((ROOT / "tests" / "test_architecture.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.AnnAssign | ast.Assign):
            targets = [node.target] if isinstance(node, ast.AnnAssign) else node.targets
            if any(isinstance(t, ast.Name) and t.id == "LAYERS" for t in targets):
                assert node.value is not None
                return [tuple(sorted(rank)) for rank in ast.literal_eval(node.value)]
    raise AssertionError("tests/test_architecture.py has no LAYERS")


def test_layer_picture_matches_the_enforced_layers() -> None:
    assert _doc_layers() == list(reversed(_test_layers()))


@pytest.mark.parametrize("package", sorted(p.name for p in SRC.iterdir()
                                           if (p / "__init__.py").is_file()))
def test_modules_listed_for_a_package_exist(package: str) -> None:
    bullet = re.search(rf"^- `cildrive\.{package}`:(.*?)(?=^- |^\S|\Z)", TEXT,
                       flags=re.M | re.S)
    assert bullet, f"docs/architecture.md has no bullet for cildrive.{package}"
    named = set(re.findall(r"`([a-z_]+)`", bullet.group(1))) - {"cildrive"}  # the script
    missing = sorted(n for n in named if not (SRC / package / f"{n}.py").is_file()
                     and not (SRC / package / n).is_dir())
    assert not missing, f"cildrive.{package} has no modules {missing}"


def test_quoted_files_exist() -> None:
    files = set(re.findall(r"`([\w./-]+\.(?:py|md|json|yaml))`", TEXT))
    files |= {f.rstrip("/") for f in re.findall(r"`([\w/]+/)`", TEXT)}
    assert files
    missing = sorted(f for f in files if not any(
        (base / f).exists() for base in (ROOT, ROOT / "docs", SRC.parent, SRC, SRC / "sim")))
    assert not missing, f"docs/architecture.md names files that do not exist: {missing}"
