"""The documentation site: every public name in the API reference, pages current, a strict build.

The API reference (``docs/reference/*.md``) is mkdocstrings directives ``::: module`` with their
``members`` options; these tests walk the three packages and check that every name of every
public module's ``__all__`` is rendered there (a re-exported name where it is defined), that
the generated pages and the rendered examples are current, that the nav lists every page, and
that the griffe extension turns Sphinx roles into links. The strict build itself
(``mkdocs build --strict``) is a slow test; CI runs it on its own.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import pkgutil
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PACKAGES = ("torchsym", "scenegen", "kinematics")


def _load(name: str) -> ModuleType:
    """A script of ``docs/`` as a module (they are not a package)."""
    spec = importlib.util.spec_from_file_location(f"_docs_{name}", DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _public_modules() -> list[str]:
    names = []
    for top in PACKAGES:
        pkg = importlib.import_module(top)
        names.append(top)
        names += [
            i.name
            for i in pkgutil.walk_packages(pkg.__path__, f"{top}.")
            if not any(p.startswith("_") for p in i.name.split("."))
        ]
    return names


def _optional_missing(error: ModuleNotFoundError) -> bool:
    """An import that failed for want of an optional extra (not one of our modules)."""
    return (error.name or "").split(".")[0] not in PACKAGES


def _static_all(name: str) -> list[str]:
    """``__all__`` read from the source, for a module whose optional extra is not installed."""
    spec = importlib.util.find_spec(name)
    tree = ast.parse(Path(spec.origin).read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets
        ):
            return list(ast.literal_eval(node.value))
    return []


def _directives() -> dict[str, list[str] | None]:
    """``module -> members`` of every ``::: module`` of the reference (None: all of __all__)."""
    out: dict[str, list[str] | None] = {}
    for page in sorted((DOCS / "reference").glob("*.md")):
        lines = page.read_text().splitlines()
        for i, line in enumerate(lines):
            m = re.fullmatch(r":::\s+(\S+)\s*", line)
            if m is None:
                continue
            block = []
            for opt in lines[i + 1 :]:
                if opt.strip() and not opt.startswith(" "):
                    break
                block.append(opt)
            members: list[str] | None = None
            for j, opt in enumerate(block):
                mm = re.fullmatch(r"\s+members:\s*(\S*)\s*", opt)
                if mm is None:
                    continue
                if mm.group(1) in ("false", "False", "[]"):
                    members = []
                else:
                    members = []
                    for item in block[j + 1 :]:
                        im = re.fullmatch(r"\s+-\s+(\S+)\s*", item)
                        if im is None:
                            break
                        members.append(im.group(1))
            out[m.group(1)] = members
    return out


def test_every_public_module_has_a_directive_in_the_reference():
    directives = _directives()
    missing = [m for m in _public_modules() if m not in directives]
    assert not missing, f"no '::: module' in docs/reference for {missing}"


def test_every_public_name_is_rendered_in_the_reference():
    directives = _directives()
    modules: dict[str, ModuleType] = {}
    static: dict[str, list[str]] = {}
    for name in _public_modules():
        try:
            modules[name] = importlib.import_module(name)
        except ModuleNotFoundError as error:
            if not _optional_missing(error):
                raise
            static[name] = _static_all(name)

    rendered: list[tuple[str, str]] = []  # (module, name) pairs a directive renders
    for mod, members in directives.items():
        if mod in modules:
            names = getattr(modules[mod], "__all__", []) if members is None else members
        else:
            names = static.get(mod, []) if members is None else members
        rendered += [(mod, n) for n in names]
    rendered_objects = {
        id(getattr(modules[m], n)) for m, n in rendered if m in modules and hasattr(modules[m], n)
    }
    rendered_pairs = set(rendered)

    missing = []
    for name, mod in modules.items():
        assert hasattr(mod, "__all__"), f"{name} has no __all__"
        for n in mod.__all__:
            obj = getattr(mod, n)
            if isinstance(obj, ModuleType):
                ok = obj.__name__ in directives
            elif isinstance(obj, (str, bytes, int, float, bool, tuple, frozenset, type(None))):
                # immutable values can be equal by accident: same object under the same name
                ok = (name, n) in rendered_pairs or any(
                    rn == n and getattr(modules[rm], rn, None) is obj
                    for rm, rn in rendered
                    if rm in modules
                )
            else:
                ok = id(obj) in rendered_objects
            if not ok:
                missing.append(f"{name}.{n}")
    for name, names in static.items():
        missing += [f"{name}.{n}" for n in names if (name, n) not in rendered_pairs]
    assert not missing, f"not rendered in docs/reference: {missing}"


def test_the_directive_parser_reads_the_members_option():
    """The check reads the members option: a directive that lists no members renders none."""
    directives = _directives()
    assert directives["torchsym.acquisition"] == [], "a package page renders its exports elsewhere"
    assert directives["torchsym"] == ["__version__"]
    assert directives["torchsym.acquisition.entropy"] is None


def test_reference_pages_are_what_gen_reference_writes():
    gen = _load("gen_reference")
    try:
        want = gen.pages()
    except ModuleNotFoundError as error:
        if not _optional_missing(error):
            raise
        pytest.skip(f"an optional extra is not installed ({error.name}): pages cannot be made")
    have = {p.name: p.read_text() for p in (DOCS / "reference").glob("*.md")}
    stale = sorted(n for n in set(want) | set(have) if want.get(n) != have.get(n))
    assert not stale, f"stale reference pages {stale}: run python docs/gen_reference.py"


def _nav_pages(nav) -> list[str]:
    if isinstance(nav, str):
        return [nav]
    if isinstance(nav, list):
        return [p for item in nav for p in _nav_pages(item)]
    if isinstance(nav, dict):
        return [p for v in nav.values() for p in _nav_pages(v)]
    return []


def test_the_nav_lists_every_page_and_every_listed_page_exists():
    yaml = pytest.importorskip("yaml", reason="PyYAML (a dependency of mkdocs) is not installed")
    text = (ROOT / "mkdocs.yml").read_text()
    config = yaml.safe_load(text)
    listed = _nav_pages(config["nav"])
    pages = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md"))
    unlisted = sorted(set(pages) - set(listed))
    assert not unlisted, f"pages missing from the nav of mkdocs.yml: {unlisted}"
    absent = sorted(set(listed) - set(pages))
    assert not absent, f"nav entries of mkdocs.yml without a page: {absent}"


def test_every_example_is_rendered_from_its_current_source():
    stale = []
    for example in sorted((ROOT / "examples").glob("*.py")):
        page = DOCS / "examples" / f"{example.stem}.md"
        if not page.exists() or example.read_text().rstrip() not in page.read_text():
            stale.append(example.name)
    assert not stale, f"run python docs/render_examples.py --only NAME for {stale}"


def test_every_rendered_figure_exists():
    for page in (DOCS / "examples").glob("*.md"):
        for target in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", page.read_text()):
            assert (page.parent / target).is_file(), f"{page.name}: missing figure {target}"


def test_render_examples_runs_each_and_names_the_one_that_fails(tmp_path, monkeypatch):
    render = _load("render_examples")
    examples, out = tmp_path / "examples", tmp_path / "out"
    examples.mkdir()
    (examples / "good.py").write_text(
        '"""Writes a picture and a file."""\n'
        "import sys\nfrom pathlib import Path\n"
        "out = Path(sys.argv[1])\nout.mkdir(parents=True, exist_ok=True)\n"
        "(out / 'fig.png').write_bytes(b'png')\n(out / 'model.pt').write_bytes(b'pt')\n"
        "print('wrote', out / 'fig.png', 'from', Path.cwd().name)\n"
    )
    (examples / "bad.py").write_text(
        '"""Fails."""\nimport sys\nprint("line one", file=sys.stderr)\nraise SystemExit(3)\n'
    )
    monkeypatch.setattr(render, "EXAMPLES", examples)
    monkeypatch.setattr(render, "OUT", out)
    assert render.main([]) == 1
    page = (out / "good.md").read_text()
    assert "wrote docs/examples/good/fig.png from cwd" in page  # the staging path, as shown
    assert "Writes a picture and a file." in page and "![fig.png](good/fig.png)" in page
    assert (out / "good" / "fig.png").read_bytes() == b"png"
    assert not (out / "good" / "model.pt").exists()  # only the figures are kept
    assert not (out / "bad.md").exists()
    index = (out / "index.md").read_text()
    assert "[`good.py`](good.md)" in index and "`bad.py` (not rendered yet)" in index
    assert render.main(["--only", "good"]) == 0


def test_render_examples_reports_stderr_of_a_failure(tmp_path, monkeypatch, capsys):
    render = _load("render_examples")
    examples = tmp_path / "examples"
    examples.mkdir()
    (examples / "bad.py").write_text('import sys\nsys.exit("the last words")\n')
    monkeypatch.setattr(render, "EXAMPLES", examples)
    monkeypatch.setattr(render, "OUT", tmp_path / "out")
    assert render.main(["--only", "bad.py"]) == 1
    err = capsys.readouterr().err
    assert "bad: FAILED (exit status 1)" in err and "the last words" in err
    with pytest.raises(SystemExit):
        render.main(["--only", "nothing"])


@pytest.fixture(scope="module")
def roles():
    griffe = pytest.importorskip("griffe", reason="griffe (the docs extra) is not installed")
    ext = _load("griffe_roles")
    loader = griffe.GriffeLoader(docstring_parser="google")
    for name in ext.PACKAGES:
        loader.load(name)
    loader.resolve_aliases(implicit=False, external=False)
    return ext, ext._Index(loader.modules_collection), loader.modules_collection


def test_roles_to_our_objects_become_links_to_their_canonical_paths(roles):
    ext, index, collection = roles
    learner = collection["torchsym.active.learner.Learner"]
    text = (
        ":class:`~torchsym.acquisition.LocalEntropy`, :func:`first_positive`, "
        ":meth:`Learner.ask`, :mod:`scenegen.io`, :class:`Scene`"
    )
    assert ext.rewrite(text, learner, index) == (
        "[`LocalEntropy`][torchsym.acquisition.entropy.LocalEntropy], "
        "[`first_positive`][torchsym.active.learner.first_positive], "
        "[`Learner.ask`][torchsym.active.learner.Learner.ask], "
        "[`scenegen.io`][scenegen.io], [`Scene`][scenegen.scene.Scene]"
    )


def test_roles_to_other_libraries_and_private_names_become_code(roles):
    ext, index, collection = roles
    module = collection["torchsym.models.base"]
    text = ":class:`~gpytorch.distributions.MultivariateNormal` :class:`KeyError` :func:`_x`"
    assert ext.rewrite(text, module, index) == "`MultivariateNormal` `KeyError` `_x`"


def test_math_literal_blocks_examples_and_tables_become_markdown(roles):
    ext, index, collection = roles
    module = collection["torchsym.models.base"]
    text = (
        "The sum\n\n.. math::\n\n    a + b\n\nand a block::\n\n    x = 1\n\n"
        "Example:\n    >>> 1\n    1\n\n"
        "=====  =====\nkey    value\n=====  =====\na      1\n       more\nb      2\n=====  =====\n"
    )
    assert ext.rewrite(text, module, index) == (
        "The sum\n\n```latex\na + b\n```\n\nand a block:\n\n    x = 1\n\n"
        "Examples:\n    >>> 1\n    1\n\n\n| key | value |\n| --- | --- |\n"
        "| a | 1 more |\n| b | 2 |\n\n"
    )


@pytest.mark.slow
def test_mkdocs_build_strict(tmp_path):
    pytest.importorskip("mkdocs", reason="mkdocs (the docs extra) is not installed")
    pytest.importorskip("mkdocstrings", reason="mkdocstrings (the docs extra) is not installed")
    mkdocs = shutil.which("mkdocs") or str(Path(sys.executable).parent / "mkdocs")
    proc = subprocess.run(
        [mkdocs, "build", "--strict", "-d", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (tmp_path / "site" / "reference" / "torchsym.models" / "index.html").is_file()
