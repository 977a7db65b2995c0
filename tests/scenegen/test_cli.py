"""The scenegen command line: sample, check, render, and clear one-line errors."""

import json
import subprocess
import sys

import pytest

from scenegen import load_scenes
from scenegen.cli import main


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "scenegen.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_sample_writes_steady_scenes_with_queries(tmp_path):
    out = tmp_path / "on.jsonl"
    assert main(["sample", "--task", "on", "-n", "20", "--seed", "1", "-o", str(out)]) == 0
    scenes = load_scenes(out)
    assert len(scenes) == 20
    assert all(s.query is not None and s.query.symbol == "on" for s in scenes)


def test_sample_to_stdout_is_the_same_bytes_as_to_a_file(tmp_path, capsys):
    out = tmp_path / "c.jsonl"
    assert main(["sample", "--task", "close", "-n", "5", "--seed", "2", "-o", str(out)]) == 0
    capsys.readouterr()
    assert main(["sample", "--task", "close", "-n", "5", "--seed", "2", "-o", "-"]) == 0
    assert capsys.readouterr().out == out.read_text()


def test_workers_do_not_change_the_output(tmp_path):
    a, b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    assert main(["sample", "--task", "inside", "-n", "40", "-o", str(a), "--quiet"]) == 0
    r = run("sample", "--task", "inside", "-n", "40", "-o", str(b), "--workers", "2", "--quiet")
    assert r.returncode == 0, r.stderr
    assert a.read_bytes() == b.read_bytes()


def test_check_reports_each_line(tmp_path, capsys):
    out = tmp_path / "u.jsonl"
    main(["sample", "--task", "upright", "-n", "4", "-o", str(out)])
    capsys.readouterr()
    assert main(["check", str(out), "--json"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [x["line"] for x in lines] == [1, 2, 3, 4]
    assert all(x["steady"] and x["penetrations"] == [] and "holds" in x for x in lines)


def test_check_flags_an_unsteady_scene(tmp_path, capsys):
    bad = {
        "objects": [
            {
                "name": "b1",
                "shape": "box",
                "extents": [0.06, 0.06, 0.06],
                "position": [0, 0, 0.05],
                "quaternion": [1, 0, 0, 0],
            }
        ]
    }
    f = tmp_path / "bad.jsonl"
    f.write_text(json.dumps(bad) + "\n")
    assert main(["check", str(f)]) == 1
    out = capsys.readouterr().out
    assert "NOT STEADY" in out and "does not rest on anything" in out


def test_check_with_physics(tmp_path, capsys):
    pytest.importorskip("mujoco")
    out = tmp_path / "o.jsonl"
    main(["sample", "--task", "on", "-n", "3", "-o", str(out)])
    capsys.readouterr()
    assert main(["check", str(out), "--physics"]) == 0
    assert capsys.readouterr().out.count("physics=steady") == 3
    assert main(["check", str(out), "--physics", "--json"]) == 0
    recs = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    for r, s in zip(recs, load_scenes(out), strict=True):
        assert r["physics_steady"] and set(r["motions"]) == set(s.names)
        assert all(m["translation_mm"] < 10 for m in r["motions"].values())


def test_render_writes_a_png(tmp_path):
    out = tmp_path / "on.jsonl"
    main(["sample", "--task", "on", "-n", "2", "-o", str(out)])
    png = tmp_path / "scene.png"
    assert main(["render", str(out), "--index", "1", "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["render", str(out), "--index", "5", "-o", str(png)]) == 2


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["sample", "--task", "nope"], "invalid choice"),
        (["sample", "-n", "-3"], "must be >= 0"),
        (["sample", "-n", "many"], "expected a whole number"),
        (["check", "/no/such/file.jsonl"], "no such file"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_nonzero_with_one_line(args, needle):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert needle in lines[-1], r.stderr
    assert "Traceback" not in r.stderr


def test_bad_file_names_file_line_and_field(tmp_path):
    f = tmp_path / "bad.jsonl"
    good = {"objects": [{"name": "s", "shape": "ball", "radius": 0.03, "position": [0, 0, 0.03]}]}
    bad = {"objects": [{"name": "s", "shape": "ball", "position": [0, 0, 0.03]}]}
    f.write_text(json.dumps(good) + "\n" + json.dumps(bad) + "\n")
    r = run("check", str(f))
    assert r.returncode == 2
    assert str(f) in r.stderr and "line 2" in r.stderr and "objects[0].radius" in r.stderr


def test_sample_rearranges_the_objects_of_a_given_scene(tmp_path):
    base = tmp_path / "base.jsonl"
    main(["sample", "--task", "inside", "-n", "2", "--seed", "4", "-o", str(base)])
    ref = load_scenes(base)[1]
    out = tmp_path / "on.jsonl"
    spec = f"{base}:1"
    assert main(["sample", "--task", "close", "-n", "4", "--objects", spec, "-o", str(out)]) == 0
    for s in load_scenes(out):
        assert sorted(s.names) == sorted(ref.names)
        assert all(s[n].shape == ref[n].shape for n in s.names)


def test_sample_refuses_objects_that_cannot_make_the_task(tmp_path):
    f = tmp_path / "balls.jsonl"
    ball = {"name": "s1", "shape": "ball", "radius": 0.03, "position": [0, 0, 0.03]}
    f.write_text(json.dumps({"objects": [ball]}) + "\n")
    out = tmp_path / "out.jsonl"
    r = run("sample", "--task", "upright", "-n", "3", "--objects", str(f), "-o", str(out))
    assert r.returncode == 2 and "no object with a main axis" in r.stderr.strip().splitlines()[-1]
    assert not out.exists()  # nothing half-written
    r = run("sample", "--task", "upright", "--objects", f"{f}:3", "-o", str(out))
    assert r.returncode == 2 and "no scene with index 3" in r.stderr
