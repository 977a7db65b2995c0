"""Run every ``examples/*.py`` and write its page for the docs: source, output and figures.

    python docs/render_examples.py                       # all examples, with this Python
    python docs/render_examples.py --only learn_a_symbol # one of them (name with or without .py)
    python docs/render_examples.py --python /tmp/wheel-venv/bin/python   # another interpreter

Each example runs in a fresh subprocess whose working directory is an empty temporary folder
(so it reads nothing from the checkout but the installed packages), with its output folder
argument pointing at a staging folder for ``docs/examples/<name>/``. Its stdout is kept, the
PNG files it writes are copied to ``docs/examples/<name>/`` (other files, such as saved
symbols, are left behind), and ``docs/examples/<name>.md`` is written: the example's docstring,
the command, the source, the output and the figures. ``docs/examples/index.md`` lists every
example. The staging folder's path is shown in the output as ``docs/examples/<name>``.

An example that fails (non-zero exit status, or longer than ``--timeout`` seconds) makes the
script exit with status 1 after the others ran, naming it and printing the last lines of its
stderr; its page is left as it was.
"""

from __future__ import annotations

import argparse
import ast
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Rendered", "main", "render", "write_index"]

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
OUT = ROOT / "docs" / "examples"
_TAIL = 20


@dataclass(frozen=True, kw_only=True)
class Rendered:
    """One example's run: its name, exit status, stdout, stderr, seconds and figures."""

    name: str
    returncode: int
    stdout: str
    stderr: str
    seconds: float
    figures: tuple[str, ...]


def _docstring(path: Path) -> str:
    return ast.get_docstring(ast.parse(path.read_text())) or ""


def _summary(path: Path) -> str:
    doc = _docstring(path)
    return doc.split("\n\n")[0].replace("\n", " ").strip() if doc else path.stem


def render(path: Path, python: str, timeout: float) -> Rendered:
    """Run one example in a temporary folder; copy its PNGs; write its page if it succeeded."""
    name = path.stem
    with tempfile.TemporaryDirectory(prefix=f"example-{name}-") as tmp:
        stage = Path(tmp) / "out"
        cwd = Path(tmp) / "cwd"
        cwd.mkdir()
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                [python, str(path), str(stage)],
                cwd=cwd,
                capture_output=True,
                text=True,
                timeout=timeout,
                env=_env(),
                check=False,
            )
            code, stdout, stderr = proc.returncode, proc.stdout, proc.stderr
        except subprocess.TimeoutExpired as err:
            code = 124
            stdout = _text(err.stdout)
            stderr = _text(err.stderr) + f"\ntimed out after {timeout:.0f} s"
        seconds = time.perf_counter() - t0
        if code != 0:
            return Rendered(
                name=name,
                returncode=code,
                stdout=stdout,
                stderr=stderr,
                seconds=seconds,
                figures=(),
            )
        shown = f"docs/examples/{name}"
        stdout = stdout.replace(str(stage), shown).replace(str(cwd), ".")
        target = OUT / name
        if target.exists():
            shutil.rmtree(target)
        pngs = sorted(stage.rglob("*.png")) if stage.exists() else []
        figures = []
        for png in pngs:
            rel = png.relative_to(stage)
            (target / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(png, target / rel)
            figures.append(rel.as_posix())
    result = Rendered(
        name=name,
        returncode=0,
        stdout=stdout,
        stderr=stderr,
        seconds=seconds,
        figures=tuple(figures),
    )
    (OUT / f"{name}.md").write_text(_page(path, result))
    return result


def _text(data: str | bytes | None) -> str:
    if data is None:
        return ""
    return data.decode(errors="replace") if isinstance(data, bytes) else data


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)  # the interpreter's own installed packages, not the checkout
    return env


def _fence(text: str, lang: str) -> str:
    ticks = "```"
    while ticks in text:
        ticks += "`"
    return f"{ticks}{lang}\n{text.rstrip()}\n{ticks}"


def _page(path: Path, result: Rendered) -> str:
    doc = _docstring(path)
    lines = [f"# `{path.name}`", ""]
    if doc:
        lines += [doc.split("\n\n")[0].strip(), ""]
    lines += [
        f"Run it with `python examples/{path.name} OUT_DIR`; the output below is from "
        f"`python docs/render_examples.py` ({result.seconds:.0f} s), which writes this page.",
        "",
        "## Source",
        "",
        _fence(path.read_text(), "python"),
        "",
        "## Output",
        "",
        _fence(result.stdout or "(no output)", "text"),
        "",
    ]
    if result.figures:
        lines += ["## Figures", ""]
        for fig in result.figures:
            lines += [f"![{fig}]({result.name}/{fig})", ""]
    return "\n".join(lines).rstrip() + "\n"


def write_index(paths: list[Path]) -> None:
    """``docs/examples/index.md``: every example with the first paragraph of its docstring."""
    lines = [
        "# Examples",
        "",
        "Short scripts to copy from, in `examples/`. Each page shows the source, the output "
        "of a run and the figures it wrote; `python docs/render_examples.py` reruns them all "
        "and rewrites these pages (CI does, before it builds the site). Each takes its output "
        "folder as its only argument.",
        "",
        "| example | what it does |",
        "| --- | --- |",
    ]
    for p in paths:
        rendered = (OUT / f"{p.stem}.md").exists()
        shown = f"[`{p.name}`]({p.stem}.md)" if rendered else f"`{p.name}` (not rendered yet)"
        lines.append(f"| {shown} | {_summary(p)} |")
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "index.md").write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    """Render the examples; the exit status (1 if any failed)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--python", default=sys.executable, help="interpreter to run them with")
    parser.add_argument("--only", action="append", default=[], help="render only NAME")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per example")
    args = parser.parse_args(argv)
    paths = sorted(EXAMPLES.glob("*.py"))
    names = {p.stem for p in paths}
    only = [n.removesuffix(".py") for n in args.only]
    unknown = sorted(set(only) - names)
    if unknown:
        parser.error(f"--only: no example {unknown[0]!r}; expected one of {sorted(names)}")
    chosen = [p for p in paths if not only or p.stem in only]
    OUT.mkdir(parents=True, exist_ok=True)
    failed = []
    for p in chosen:
        r = render(p, args.python, args.timeout)
        if r.returncode == 0:
            sys.stdout.write(f"{r.name}: {r.seconds:.1f} s, {len(r.figures)} figures\n")
        else:
            failed.append(r)
            tail = "\n".join(r.stderr.rstrip().splitlines()[-_TAIL:])
            sys.stderr.write(f"{r.name}: FAILED (exit status {r.returncode})\n{tail}\n")
    write_index(paths)
    if failed:
        sys.stderr.write(f"failed: {', '.join(r.name for r in failed)}\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
