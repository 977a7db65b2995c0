"""Write the API reference pages ``docs/reference/*.md`` from the packages' ``__all__``.

    python docs/gen_reference.py           # rewrite the pages
    python docs/gen_reference.py --check   # exit 1 (naming the stale pages) if they differ

One page per subpackage of ``torchsym`` (``torchsym.symbols``, ``torchsym.models``, ...), one
for ``torchsym`` itself with its top-level modules (``errors``, ``seeds``), and one each
for ``scenegen``, ``scenegen.samplers`` and ``kinematics``. A page holds one mkdocstrings
directive ``::: module`` per public module (no ``_`` in its path), each rendering the names of
the module's ``__all__`` that the module defines; a name it re-exports from another module is
rendered where it is defined and listed in the module's table of exports with a link there.
Run it after adding a module or a name to an ``__all__``; ``tests/test_docs.py`` checks that
every public name is rendered.
"""

from __future__ import annotations

import argparse
import ast
import importlib
import inspect
import pkgutil
import sys
from pathlib import Path
from types import ModuleType

__all__ = ["PACKAGES", "main", "pages", "public_modules"]

PACKAGES = ("torchsym", "scenegen", "kinematics")
REFERENCE = Path(__file__).resolve().parent / "reference"


def public_modules() -> list[str]:
    """Every public module of the three packages, packages first, in a stable order."""
    names: list[str] = []
    for top in PACKAGES:
        pkg = importlib.import_module(top)
        names.append(top)
        for info in pkgutil.walk_packages(pkg.__path__, f"{top}.", onerror=_raise):
            if not any(p.startswith("_") for p in info.name.split(".")):
                names.append(info.name)
    return sorted(names, key=lambda n: n.split("."))


def _raise(name: str) -> None:
    raise ImportError(f"cannot import {name}")


def _page_of(module: str) -> str:
    """The reference page (file stem) that renders ``module``."""
    parts = module.split(".")
    if parts[0] == "torchsym":
        return "torchsym" if len(parts) == 1 or not _is_package(parts[:2]) else ".".join(parts[:2])
    if parts[0] == "scenegen" and len(parts) > 1 and parts[1] == "samplers":
        return "scenegen.samplers"
    return parts[0]


def _is_package(parts: list[str]) -> bool:
    return hasattr(importlib.import_module(".".join(parts)), "__path__")


def _home(mod: ModuleType, name: str, modules: dict[str, ModuleType]) -> tuple[str, str]:
    """Where ``mod.name`` is defined: (module, name there); ``mod`` itself if nowhere else."""
    obj = getattr(mod, name)
    if inspect.ismodule(obj):
        return obj.__name__, ""
    if inspect.isclass(obj) or inspect.isfunction(obj):
        home = getattr(obj, "__module__", None)
        if home in modules and getattr(modules[home], obj.__name__, None) is obj:
            return home, obj.__name__
    if _defines(mod, name):
        return mod.__name__, name
    for other, m in modules.items():
        if other == mod.__name__ or name not in getattr(m, "__all__", ()):
            continue
        if getattr(m, name) is obj and _defines(m, name):
            return other, name
    return mod.__name__, name


def _defines(mod: ModuleType, name: str) -> bool:
    """Whether ``name`` is assigned at the top level of ``mod``'s source (not imported)."""
    tree = ast.parse(inspect.getsource(mod))
    for node in tree.body:
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets = [node.target]
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return True
    return False


def pages() -> dict[str, str]:
    """The text of every reference page, by file name (``torchsym.models.md``, ...)."""
    names = public_modules()
    modules = {n: importlib.import_module(n) for n in names}
    by_page: dict[str, list[str]] = {}
    for n in names:
        by_page.setdefault(_page_of(n), []).append(n)
    out: dict[str, str] = {}
    for page, mods in by_page.items():
        lines = [f"# `{page}`", ""]
        lines.append(
            f"The API of `{page}`, generated from the docstrings (`python docs/gen_reference.py`)."
        )
        lines.append("")
        for n in mods:
            lines.extend(_directive(modules[n], modules))
        out[f"{page}.md"] = "\n".join(lines).rstrip() + "\n"
    out["index.md"] = _index(by_page)
    return out


def _directive(mod: ModuleType, modules: dict[str, ModuleType]) -> list[str]:
    exported = list(getattr(mod, "__all__", []))
    local, elsewhere = [], []
    for name in exported:
        home, there = _home(mod, name, modules)
        (local if home == mod.__name__ else elsewhere).append((name, home, there))
    lines = [f"::: {mod.__name__}"]
    if len(local) != len(exported):
        lines.append("    options:")
        if local:
            lines.append("      members:")
            lines.extend(f"        - {name}" for name, _, _ in local)
        else:
            lines.append("      members: false")
    lines.append("")
    if elsewhere:
        lines.append(f"Exported by `{mod.__name__}` and documented where they are defined:")
        lines.append("")
        lines.append("| name | defined in |")
        lines.append("| --- | --- |")
        for name, home, there in elsewhere:
            target = f"{home}.{there}" if there else home
            lines.append(f"| [`{name}`][{target}] | [`{home}`][{home}] |")
        lines.append("")
    return lines


def _index(by_page: dict[str, list[str]]) -> str:
    lines = [
        "# API reference",
        "",
        "Every public name (each name in the `__all__` of a public module of `torchsym`, "
        "`scenegen` and `kinematics`), generated from the Google-style docstrings. A package's "
        "page opens with the package and lists the names it re-exports; each name is documented "
        "once, in the module that defines it. The letters in the shapes (`R`, `n`, `N`, `K`, "
        "`d`, `q`) are those of the [shape glossary](../index.md#shapes).",
        "",
        "| page | modules |",
        "| --- | --- |",
    ]
    for page, mods in by_page.items():
        listed = ", ".join(f"[`{m}`][{m}]" for m in mods)
        lines.append(f"| [`{page}`]({page}.md) | {listed} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the reference pages; the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing")
    args = parser.parse_args(argv)
    want = pages()
    have = {p.name: p.read_text() for p in REFERENCE.glob("*.md")} if REFERENCE.is_dir() else {}
    stale = sorted(n for n in set(want) | set(have) if want.get(n) != have.get(n))
    if args.check:
        if stale:
            stale_list = ", ".join(stale)
            sys.stdout.write(f"stale: {stale_list}; run python docs/gen_reference.py\n")
        return 1 if stale else 0
    REFERENCE.mkdir(exist_ok=True)
    for name in stale:
        if name in want:
            (REFERENCE / name).write_text(want[name])
        else:
            (REFERENCE / name).unlink()
    sys.stdout.write(f"{len(want)} pages, {len(stale)} written or removed\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
