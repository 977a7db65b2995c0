"""Symbolic states by the oracles, and the torchsym command line."""

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

from scenegen import Ball, Box, Cylinder, Scene, SceneObject, Tray, save_scenes
from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.cli import main
from torchsym.symbols.state import ground_atoms, oracle_state


def _scene():
    b = SceneObject("b1", Box((0.06, 0.06, 0.06)), np.array([0.0, 0.0, 0.03]))
    s = SceneObject("s1", Ball(0.03), np.array([0.0, 0.0, 0.09]))
    c = SceneObject("c1", Cylinder(0.02, 0.12), np.array([0.3, 0.0, 0.06]))
    t = SceneObject("t1", Tray((0.3, 0.2, 0.05), 0.01), np.array([-0.3, 0.0, 0.025]))
    return Scene((b, s, c, t))


def test_state_of_a_hand_made_scene():
    assert oracle_state(_scene()) == {
        "on(s1,b1)",
        "close(s1,b1)",
        "close(b1,s1)",
        "upright(c1)",
    }
    assert oracle_state(_scene(), ["upright"]) == {"upright(c1)"}


def test_ground_atoms_skip_undefined():
    assert list(ground_atoms(_scene(), "upright")) == [("c1",)]
    pairs = list(ground_atoms(_scene(), "on"))
    assert len(pairs) == 12 and ("b1", "b1") not in pairs
    with pytest.raises(KeyError, match="no oracle"):
        list(ground_atoms(_scene(), "left_of"))


def test_state_matches_brute_force_over_sampled_scenes():
    for s in sample_scenes("inside", 10, seed=3):
        want = set()
        for x, y in itertools.permutations(s.names, 2):
            for sym in ("on", "close", "inside"):
                if holds(sym, s, x, y):
                    want.add(f"{sym}({x},{y})")
        for x in s.names:
            if s[x].tilt() is not None and holds("upright", s, x):
                want.add(f"upright({x})")
        assert oracle_state(s) == want


def test_cli_state(tmp_path, capsys):
    f = tmp_path / "s.jsonl"
    save_scenes(f, [_scene(), _scene()])
    assert main(["state", str(f), "--index", "1", "--json"]) == 0
    atoms = json.loads(capsys.readouterr().out)
    assert atoms == sorted(oracle_state(_scene()))
    assert main(["state", str(f), "--symbols", "upright"]) == 0
    assert capsys.readouterr().out.splitlines() == ["0: upright(c1)", "1: upright(c1)"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["state", "/no/such.jsonl"], "no such file"),
        (["state", "{f}", "--symbols", "left_of"], "no oracle"),
        (["state", "{f}", "--index", "7"], "no such scene"),
        (["nope"], "invalid choice"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, args, needle):
    f = tmp_path / "s.jsonl"
    save_scenes(f, [_scene()])
    r = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", *(a.format(f=f) for a in args)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert needle in r.stderr.strip().splitlines()[-1] and "Traceback" not in r.stderr


def test_cli_learn_small(tmp_path):
    out = tmp_path / "close.pt"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "torchsym.cli",
            "learn",
            "close",
            "--strategy",
            "global",
            "--queries",
            "3",
            "--pool",
            "120",
            "--test",
            "100",
            "--reference",
            "40",
            "--candidates",
            "30",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stdout.splitlines() if x.startswith("query")]
    assert len(lines) == 4 and "test rate" in lines[-1]
    from torchsym.symbols.symbol import Symbol

    sym = Symbol.load(out)
    assert sym.name == "close" and sym.classifier.train_X.shape == (4, 18)
    bad = subprocess.run(
        [sys.executable, "-m", "torchsym.cli", "learn", "left_of"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "invalid choice" in bad.stderr.strip().splitlines()[-1]
