"""The layering contract of ``docs/architecture.md``, checked on the source's syntax trees.

Each layer imports only from layers below it (and from itself); layers of one rank are
siblings and do not import each other; there are no import cycles among modules; imports
inside functions live only in ``cildrive.cli`` (for a fast ``--help``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import cildrive

SRC = Path(cildrive.__file__).resolve().parent
# lowest first; a tuple is one rank of sibling layers
LAYERS: tuple[tuple[str, ...], ...] = (
    ("core",), ("sim",), ("navigation",), ("expert",), ("policy", "data"),
    ("training", "rollout"), ("viz",), ("pipelines",), ("cli",),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def _module_name(path: Path) -> str:
    parts = ["cildrive", *path.relative_to(SRC).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in SRC.rglob("*.py")}


def _imports(path: Path, name: str, source: str | None = None
             ) -> list[tuple[str, int, bool]]:
    """(imported module, line, inside a function?) for every import statement; a
    ``from M import a`` gives ``M`` and ``M.a`` (``a`` may be a submodule)."""
    tree = ast.parse(source if source is not None else path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    base = name if is_pkg else name.rpartition(".")[0]
    out: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                out.extend((a.name, child.lineno, in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    parts = base.split(".")[: len(base.split(".")) - (child.level - 1)]
                    mod = ".".join(parts + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                out.append((mod, child.lineno, in_function))
                out.extend((f"{mod}.{a.name}", child.lineno, in_function) for a in child.names)
            visit(child, inside)

    visit(tree, False)
    return out


def _resolve(target: str, known: set[str]) -> str | None:
    while target and target not in known:
        target = target.rpartition(".")[0]
    return target or None


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def _targets(imports: list[tuple[str, int, bool]], module: str, known: set[str]) -> set[str]:
    return {t for imp, _, _ in imports
            if imp.startswith("cildrive") and (t := _resolve(imp, known)) and t != module}


def _upward(module: str, targets: set[str]) -> list[str]:
    """The targets that ``module`` may not import: up a layer or across to a sibling."""
    layer = _layer(module)
    bad = []
    for target in targets:
        if layer is None or layer == "__main__":  # cildrive/__init__ and __main__
            allowed = target.startswith(("cildrive.core", "cildrive.sim.registration",
                                         "cildrive.cli"))
        else:
            t_layer = _layer(target)
            allowed = t_layer == layer or (t_layer in RANK and RANK[t_layer] < RANK[layer])
        if not allowed:
            bad.append(target)
    return sorted(bad)


MODULES = _modules()
GRAPH = {m: _targets(_imports(p, m), m, set(MODULES)) for m, p in MODULES.items()}


def test_every_module_sits_in_a_layer() -> None:
    loose = sorted(m for m, p in MODULES.items() if _layer(m) is None and p.name != "__init__.py"
                   and m != "cildrive.__main__")
    assert not loose, f"modules outside every layer: {loose}"
    unknown = sorted({_layer(m) for m in MODULES} - set(RANK) - {None, "__main__"})
    assert not unknown, f"packages missing from LAYERS: {unknown}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_go_down_the_layers(module: str) -> None:
    bad = _upward(module, GRAPH[module])
    assert not bad, f"{module} imports {bad}: up or across a layer"


def test_no_import_cycles() -> None:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def _function_imports(path: Path, module: str, source: str | None = None) -> list[str]:
    return sorted({f"line {line}: {imp}" for imp, line, inside in
                   _imports(path, module, source) if inside})


def test_imports_inside_functions_only_in_the_cli() -> None:
    inner = [f"{MODULES[m].relative_to(SRC)} {hit}" for m in sorted(MODULES)
             if _layer(m) != "cli" for hit in _function_imports(MODULES[m], m)]
    assert not inner, "imports inside functions outside cildrive.cli:\n" + "\n".join(inner)


def test_the_checks_catch_violations() -> None:
    """The checks are not vacuous: synthetic modules that break each rule are caught."""
    known = set(MODULES)
    up = "from cildrive.policy.network import BranchedPolicy\n"
    across = "import cildrive.rollout.harness\n"
    lazy = "def f():\n    from cildrive.core import errors\n    return errors\n"
    sim_mod = "cildrive.sim.fake"
    assert _upward(sim_mod, _targets(_imports(SRC, sim_mod, up), sim_mod, known)) == [
        "cildrive.policy.network"]
    train_mod = "cildrive.training.fake"
    assert _upward(train_mod, _targets(_imports(SRC, train_mod, across), train_mod, known)) \
        == ["cildrive.rollout.harness"]
    assert _upward("cildrive.viz.fake", _targets(_imports(SRC, "x", across), "x", known)) == []
    assert _function_imports(SRC, "cildrive.sim.fake", lazy) == ["line 2: cildrive.core",
                                                                 "line 2: cildrive.core.errors"]


def _reachable(start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for target in GRAPH.get(todo.pop(), ()):
            if target not in seen:
                seen.add(target)
                todo.append(target)
    return seen


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _layer(m) == "policy"))
def test_the_policy_never_reaches_the_simulator(module: str) -> None:
    """Not even through another layer: a learned policy sees what a real car's would."""
    sim = sorted(m for m in _reachable(module) if _layer(m) == "sim")
    assert not sim, f"{module} reaches {sim}"
