"""The tree is the architecture: imports run one way, no cycles, modules of one concept.

Read from the sources with :mod:`ast`: every import of our packages, lazy ones inside
functions included (a cycle hidden behind a lazy import is still a cycle), except those under
``TYPE_CHECKING``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("scenegen", "kinematics", "torchsym")
LONG = 700  # lines


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


MODULES = _modules()


def _imports(path: Path) -> set[str]:
    """Every import of our packages in a module, lazy ones in functions included."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = {
        id(sub)
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
        for sub in ast.walk(node)
    }
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found.update(f"{node.module}.{a.name}" for a in node.names)
    return {m for m in found if m.split(".")[0] in PACKAGES}


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


GRAPH = {
    mod: {r for r in map(_resolve, _imports(path)) if r and r != mod}
    for mod, path in MODULES.items()
}


def test_imports_run_one_way():
    rank = {"scenegen": 0, "kinematics": 1, "torchsym": 2}
    bad = []
    for path in MODULES.values():
        src = path.read_text(encoding="utf-8")
        own = rank[path.relative_to(ROOT).parts[0]]
        for node in ast.walk(ast.parse(src)):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module]
            for n in names:
                top = n.split(".")[0]
                if top in rank and rank[top] > own:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {n}")
    assert bad == []


def test_no_import_cycle():
    # a package's __init__ importing its own modules is how it re-exports; a module that
    # imports an ancestor package's __init__ is skipped (that is import order, not design)
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(GRAPH[m]):
            if MODULES[n].name == "__init__.py" and m.startswith(n + "."):
                continue  # a module importing its own package's __init__: re-export order
            if state.get(n) == 1:
                cycles.append([*stack[stack.index(n) :], n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)
    assert cycles == []


@pytest.mark.parametrize("pkg", PACKAGES)
def test_no_module_over_700_lines(pkg):
    long = {
        str(p.relative_to(ROOT)): n
        for p in (ROOT / pkg).rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > LONG
    }
    assert long == {}


def test_every_subpackage_opens_with_a_docstring_and_exports():
    missing = []
    for mod, path in MODULES.items():
        if path.name != "__init__.py":
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        has_all = any(
            (
                isinstance(n, ast.Assign)
                and any(getattr(t, "id", "") == "__all__" for t in n.targets)
            )
            or (isinstance(n, ast.AnnAssign) and getattr(n.target, "id", "") == "__all__")
            for n in tree.body
        )
        if not ast.get_docstring(tree) or not has_all:
            missing.append(mod)
    assert missing == []


def test_torchsyms_lazy_names_are_its_all_and_its_type_checking_imports():
    """``_LAZY`` (what ``__getattr__`` imports), ``__all__`` and the static imports agree."""
    import ast
    import importlib
    from pathlib import Path

    import torchsym

    tree = ast.parse(Path(torchsym.__file__).read_text())
    static = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                static.update({a.name: imp.module for a in imp.names})
    assert static == torchsym._LAZY
    assert set(torchsym.__all__) == set(torchsym._LAZY) | {"__version__"}
    for name, module in torchsym._LAZY.items():
        assert getattr(torchsym, name) is getattr(importlib.import_module(module), name)
    assert "importlib" not in dir(torchsym) and "Learner" in dir(torchsym)
