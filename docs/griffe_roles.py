"""A griffe extension: Sphinx roles in our docstrings become mkdocstrings cross-references.

The docstrings of ``torchsym``, ``scenegen`` and ``kinematics`` are Google style with Sphinx
roles in the text (``:class:`~torchsym.models.LatentPosterior```, ``:func:`holds```,
``:meth:`Learner.ask```, ``:mod:`scenegen.io```, ``:attr:``, ``:data:``) and ``.. math::``
blocks. When the three packages are loaded, this extension rewrites every docstring once:

* a role whose target is a *rendered* object of our packages (a public module, a name in a
  public module's ``__all__``, or a public member of one) becomes an autorefs link
  ``[`Y`][torchsym.x.Y]`` to its canonical path, so that ``mkdocs build --strict`` fails on a
  reference that no page renders;
* any other role (``torch.Tensor``, ``gpytorch``, ``KeyError``, a private helper) becomes a
  plain code span, since no inventory of those libraries is fetched at build time;
* ``.. math::`` blocks become fenced ``latex`` code blocks, and a paragraph's closing ``::``
  (a reStructuredText literal block follows) becomes ``:``;
* a reStructuredText simple table (rows between ``=====  =====`` rules) becomes a Markdown
  table;
* an ``Example:`` section is read as ``Examples:`` (napoleon takes both; griffe would render
  the singular as an admonition, its doctest as prose);
* a class whose constructor comes from a library griffe does not load (a subclass of a
  ``linear_operator`` operator, say) documents that constructor's ``Args:`` without griffe
  seeing its signature; for that one docstring the parser does not warn about parameters it
  cannot match.

Targets are looked up as Sphinx does: a dotted path from one of our packages as it is, a
short name in the scope of the documented object (its class, its module, the enclosing
packages), and last a name that ends exactly one public path of the three packages. ``~``
shows the last component only. Load it through mkdocstrings' ``extensions:`` option
(``mkdocs.yml``); the packages are named in ``preload_modules`` so that a reference from one
package into another resolves whichever page is built first.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

__all__ = ["PACKAGES", "SphinxRoles", "rewrite"]

PACKAGES = ("scenegen", "kinematics", "torchsym")

_ROLE = re.compile(
    r":(?:py:)?(?P<role>class|func|meth|mod|attr|data|exc|obj|const):`(?P<body>[^`]+)`"
)
_MATH = re.compile(r"^(?P<indent>[ \t]*)\.\. math::[ \t]*$")
_RULE = re.compile(r"^(?P<indent>[ \t]*)={2,}(?:[ ]+={2,})+[ \t]*$")
_EXAMPLE = re.compile(r"^(?P<indent>[ \t]*)Example:[ \t]*$", re.MULTILINE)


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


class _Index:
    """Lookups in the loaded packages: canonical paths, and which of them a page renders."""

    def __init__(self, collection: griffe.ModulesCollection) -> None:
        self.collection = collection
        self._suffixes: dict[str, list[str]] | None = None

    def get(self, path: str) -> griffe.Object | None:
        """The object at ``path`` with aliases followed, or None."""
        try:
            obj = self.collection.get_member(path)
        except (KeyError, ValueError, griffe.AliasResolutionError, griffe.CyclicAliasError):
            return None
        if obj is None:
            return None
        if obj.is_alias:
            try:
                obj = obj.final_target
            except (griffe.AliasResolutionError, griffe.CyclicAliasError):
                return None
        return obj

    def rendered(self, obj: griffe.Object) -> bool:
        """Whether the API reference renders ``obj`` (under its canonical path)."""
        parts = obj.path.split(".")
        if parts[0] not in PACKAGES:
            return False
        module = obj if obj.is_module else obj.module
        if any(_private(p) for p in module.path.split(".")):
            return False
        if obj.is_module:
            return True
        inner = parts[len(module.path.split(".")) :]
        exports = module.exports
        if exports is not None and inner[0] not in {str(e) for e in exports}:
            return False
        if any(p.startswith("_") for p in inner[1:]):
            return False
        return not (len(inner) == 1 and _private(inner[0]) and inner[0] != "__version__")

    def suffix_matches(self, name: str) -> list[str]:
        """Rendered canonical paths that end with ``.name``."""
        if self._suffixes is None:
            self._suffixes = {}
            for pkg in PACKAGES:
                if pkg in self.collection.members:
                    self._walk(self.collection.members[pkg])
        return self._suffixes.get(name, [])

    def _walk(self, obj: griffe.Object) -> None:
        for member in obj.members.values():
            if member.is_alias:
                continue
            if self.rendered(member):
                parts = member.path.split(".")
                for i in range(1, len(parts)):
                    self._suffixes.setdefault(".".join(parts[i:]), []).append(member.path)
            if member.is_module or member.is_class:
                self._walk(member)


def _scopes(obj: griffe.Object) -> list[griffe.Object]:
    """The documented object's own scope (class or module) and every enclosing one."""
    chain = []
    cur: Any = obj if (obj.is_class or obj.is_module) else obj.parent
    while cur is not None:
        chain.append(cur)
        cur = cur.parent
    return chain


def _resolve(index: _Index, target: str, context: griffe.Object) -> str | None:
    """The canonical path of a role's target seen from ``context``, if a page renders it."""
    if target.split(".")[0] in PACKAGES:
        candidates = [target]
    else:
        candidates = [f"{scope.path}.{target}" for scope in _scopes(context)]
    for path in candidates:
        obj = index.get(path)
        if obj is not None:
            return obj.path if index.rendered(obj) else None
    matches = index.suffix_matches(target)
    return matches[0] if len(matches) == 1 else None


def rewrite(text: str, context: griffe.Object, index: _Index) -> str:
    """One docstring's text with roles as links or code spans and math as code blocks."""

    def role(m: re.Match[str]) -> str:
        body = m.group("body").strip()
        # an explicit title: :class:`the learner <torchsym.active.Learner>`
        title_match = re.fullmatch(r"(?P<title>.+?)\s*<(?P<target>[^<>]+)>", body)
        if title_match:
            title, target = title_match.group("title"), title_match.group("target")
        else:
            short = body.startswith("~")
            target = body.lstrip("~")
            title = target.split(".")[-1] if short else target
        target = target.lstrip(".").removesuffix("()")
        path = _resolve(index, target, context)
        code = f"`{title}`"
        return f"[{code}][{path}]" if path else code

    text = _ROLE.sub(role, text)
    # napoleon reads "Example:" as the examples section, griffe as an admonition
    text = _EXAMPLE.sub(r"\g<indent>Examples:", text)
    return _math_and_literals(_simple_tables(text))


def _simple_tables(text: str) -> str:
    """Simple tables of reStructuredText (``===  ===`` rules) as Markdown tables."""
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _RULE.match(lines[i])
        rules = [j for j in range(i, len(lines)) if _RULE.match(lines[j])][:3]
        if m is None or len(rules) < 3 or any(not lines[j].strip() for j in range(i, rules[2])):
            out.append(lines[i])
            i += 1
            continue
        spans = [(c.start(), c.end()) for c in re.finditer(r"=+", lines[i])]

        def cells(line: str, spans: list[tuple[int, int]] = spans) -> list[str]:
            parts = re.split(r"\s{2,}", line.strip())
            if line[: spans[0][0] + 1].strip() and len(parts) == len(spans):
                return parts  # a cell that runs past its rule still ends at a gap
            bounds = [a for a, _ in spans[1:]] + [None]
            return [line[a:b].strip() for (a, _), b in zip(spans, bounds, strict=True)]

        header = [cells(lines[j]) for j in range(rules[0] + 1, rules[1])]
        rows: list[list[str]] = []
        for j in range(rules[1] + 1, rules[2]):
            row = cells(lines[j])
            if rows and not row[0]:
                rows[-1] = [f"{a} {b}".strip() for a, b in zip(rows[-1], row, strict=True)]
            else:
                rows.append(row)
        pad = m.group("indent")
        head = [" ".join(col).strip() for col in zip(*header, strict=True)] if header else []
        out.append("")
        out.append(pad + "| " + " | ".join(head) + " |")
        out.append(pad + "|" + " --- |" * len(spans))
        out.extend(pad + "| " + " | ".join(r) + " |" for r in rows)
        out.append("")
        i = rules[2] + 1
    return "\n".join(out)


def _math_and_literals(text: str) -> str:
    lines = text.split("\n")
    out: list[str] = []
    i = 0
    while i < len(lines):
        m = _MATH.match(lines[i])
        if m is None:
            line = lines[i]
            if line.rstrip().endswith("::") and line.strip() != "::":
                line = line.rstrip()[:-1]
            elif line.strip() == "::":
                line = ""
            out.append(line)
            i += 1
            continue
        indent = len(m.group("indent").expandtabs())
        i += 1
        block: list[str] = []
        while i < len(lines) and (
            not lines[i].strip() or len(lines[i]) - len(lines[i].lstrip()) > indent
        ):
            block.append(lines[i])
            i += 1
        while block and not block[-1].strip():
            block.pop()
        while block and not block[0].strip():
            block.pop(0)
        body = [b for b in block if b.strip()]
        cut = min((len(b) - len(b.lstrip()) for b in body), default=0)
        pad = " " * indent
        out.append(f"{pad}```latex")
        out.extend(pad + b[cut:] if b.strip() else "" for b in block)
        out.append(f"{pad}```")
        if i < len(lines) and lines[i].strip():
            out.append("")
    return "\n".join(out)


def _constructor_unseen(cls: griffe.Class) -> bool:
    """Whether ``cls`` inherits ``__init__`` from a base outside the three packages."""
    try:
        if "__init__" in cls.all_members:
            return False
    except (griffe.AliasResolutionError, griffe.CyclicAliasError):
        pass
    paths = [getattr(base, "canonical_path", str(base)) for base in cls.bases]
    return any(path.split(".")[0] not in PACKAGES for path in paths)


class SphinxRoles(griffe.Extension):
    """Rewrite the Sphinx roles of our three packages' docstrings once all three are loaded."""

    def __init__(self) -> None:
        super().__init__()
        self._done: set[int] = set()

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        """Rewrite every docstring of the three packages when the last of them is loaded."""
        members = loader.modules_collection.members
        if pkg.name not in PACKAGES or not all(p in members for p in PACKAGES):
            return
        index = _Index(loader.modules_collection)
        for name in PACKAGES:
            top = members[name]
            if id(top) not in self._done:
                self._done.add(id(top))
                self._rewrite_all(top, index)

    def _rewrite_all(self, obj: griffe.Object, index: _Index) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rewrite(obj.docstring.value, obj, index)
            obj.docstring.__dict__.pop("parsed", None)
            if obj.is_class and _constructor_unseen(obj):
                options = dict(obj.docstring.parser_options or {})
                options.update(warn_unknown_params=False, warn_missing_types=False)
                obj.docstring.parser_options = options
        for member in obj.members.values():
            if not member.is_alias:
                self._rewrite_all(member, index)
