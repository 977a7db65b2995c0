"""The ``torchsym`` command.

::

    torchsym state scenes.jsonl [--index I] [--symbols on,close]   # the oracles' symbolic state
    torchsym --version
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    from torchsym import __version__

    p = _Parser(prog="torchsym", description="Active learning of grounded relational symbols.")
    p.add_argument("--version", action="version", version=f"torchsym {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("state", help="print the symbolic state of scenes, by the oracles")
    s.add_argument("file", help="a scene file (JSON lines), '-' for standard input")
    s.add_argument("--index", type=int, default=None, help="only this 0-based scene")
    s.add_argument("--symbols", default=None, help="comma-separated (default: all)")
    s.add_argument("--json", action="store_true", help="one JSON list of atoms per line")
    return p


def _cmd_state(a: argparse.Namespace) -> int:
    from scenegen.io import iter_scenes
    from scenegen.oracles import ORACLES
    from torchsym.state import oracle_state

    symbols = None
    if a.symbols:
        symbols = [s.strip() for s in a.symbols.split(",") if s.strip()]
        unknown = [s for s in symbols if s not in ORACLES]
        if unknown:
            print(
                f"torchsym: error: --symbols: no oracle for {unknown}; known: {sorted(ORACLES)}",
                file=sys.stderr,
            )
            return 2
    found = False
    for i, scene in enumerate(iter_scenes(a.file)):
        if a.index is not None and i != a.index:
            continue
        found = True
        atoms = sorted(oracle_state(scene, symbols))
        print(json.dumps(atoms) if a.json else f"{i}: {' '.join(atoms)}")
    if a.index is not None and not found:
        print(f"torchsym: error: --index {a.index}: no such scene in {a.file}", file=sys.stderr)
        return 2
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``torchsym`` command line; returns the exit status."""
    from scenegen.scene import SceneFormatError

    a = _parser().parse_args(argv)
    try:
        return {"state": _cmd_state}[a.command](a)
    except SceneFormatError as e:
        print(f"torchsym: error: {e}", file=sys.stderr)
        return 2
    except FileNotFoundError as e:
        print(f"torchsym: error: no such file: {e.filename}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
