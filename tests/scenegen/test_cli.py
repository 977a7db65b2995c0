"""The scenegen command line: sample, check, render, and clear one-line errors."""

import json
import os
import signal
import subprocess
import sys
import time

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
        (["sample", "-n", "-3"], "must be >= 1"),
        (["sample", "-n", "0"], "argument -n: must be >= 1"),
        (["sample", "--workers", "0"], "argument --workers: must be >= 1"),
        (["sample", "--seed", "-5"], "argument --seed: must be >= 0"),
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


# ----------------------------------------------------------- nothing lost, one-line errors
def test_a_bad_seed_leaves_an_existing_output_as_it_was(tmp_path):
    keep = tmp_path / "keep.jsonl"
    keep.write_text("precious\n")
    r = run("sample", "--seed", "-5", "-o", str(keep))
    assert r.returncode == 2 and "--seed" in r.stderr.strip().splitlines()[-1]
    assert keep.read_text() == "precious\n"


def test_an_existing_output_is_replaced_only_with_overwrite(tmp_path):
    out = tmp_path / "on.jsonl"
    out.write_text("precious\n")
    r = run("sample", "-n", "2", "-o", str(out))
    assert r.returncode == 2 and "exists; pass --overwrite" in r.stderr.strip().splitlines()[-1]
    assert out.read_text() == "precious\n"
    assert main(["sample", "-n", "2", "-o", str(out), "--overwrite"]) == 0
    assert len(load_scenes(out)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["on.jsonl"]  # no temporary left
    png = tmp_path / "s.png"
    png.write_bytes(b"old")
    assert main(["render", str(out), "-o", str(png)]) == 2 and png.read_bytes() == b"old"
    assert main(["render", str(out), "-o", str(png), "--overwrite"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_output_folder_is_one_line(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        r = run("sample", "-n", "1", "-o", str(ro / "x.jsonl"))
    finally:
        ro.chmod(0o700)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "Permission denied" in r.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("where", ["folder", "under_a_file"])
def test_outputs_that_cannot_be_files_are_one_line(tmp_path, where):
    (tmp_path / "f").write_text("x")
    out = tmp_path if where == "folder" else tmp_path / "f" / "x.jsonl"
    for cmd in (["sample", "-n", "1", "-o", str(out)], ["render", "none.jsonl", "-o", str(out)]):
        r = run(*cmd)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert lines[0].startswith("scenegen: error: ") and str(out) in lines[0]


def _scene_line(**ball):
    obj = {"name": "s1", "shape": "ball", "radius": 0.03, "position": [0, 0, 0.03], **ball}
    return json.dumps({"objects": [obj]})


@pytest.mark.parametrize(
    ("line", "needle"),
    [
        (_scene_line(radius=1e300), "objects[0].radius' must be at most 10 m"),
        (_scene_line(position=[0, 0, 1e6]), "objects[0].position' must be within 100 m"),
        ('{"objects": ' + "[" * 100_000 + "]" * 100_000 + "}", "JSON nested too deeply"),
    ],
)
def test_out_of_range_and_deeply_nested_scenes_are_refused_naming_the_line(tmp_path, line, needle):
    f = tmp_path / "s.jsonl"
    f.write_text(_scene_line() + "\n" + line + "\n")
    for cmd in ("check", "render"):
        r = run(cmd, str(f), *(["-o", str(tmp_path / "x.png"), "--index", "1"] * (cmd == "render")))
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
        last = r.stderr.strip().splitlines()[-1]
        assert f"{f}, line 2" in last and needle.replace("' ", "': ") in last, last


def test_ctrl_c_keeps_what_was_sampled_and_the_old_output(tmp_path):
    out = tmp_path / "on.jsonl"
    out.write_text("precious\n")
    p = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "scenegen.cli",
            "sample",
            "-n",
            "100000",
            "-o",
            str(out),
            "--overwrite",
            "--quiet",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    partial = tmp_path / "on.jsonl.partial"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not any(
        p.name.startswith(".on.jsonl.") and p.stat().st_size > 0 for p in tmp_path.iterdir()
    ):
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 130 and "Traceback" not in err, err
    assert f"of 100000 done, kept in {partial}" in err.strip().splitlines()[-1]
    assert out.read_text() == "precious\n"
    assert len(load_scenes(partial)) >= 1
