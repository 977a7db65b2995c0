"""Tests of the scene dictionary form and of scene files (scenegen.scene, scenegen.io)."""

from __future__ import annotations

import io
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from scenegen.errors import OutputExistsError, SceneFormatError
from scenegen.io import SceneWriter, dumps_scene, iter_scenes, load_scenes, save_scenes
from scenegen.scene import MAX_COORDINATE, Query, Scene, SceneObject, Table
from scenegen.shapes import Ball, Box, Cylinder, Tray

SETTINGS = settings(
    max_examples=150,
    deadline=None,
    derandomize=True,  # seeded: the same examples on every run
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
FILE_SETTINGS = settings(SETTINGS, max_examples=40)
"""Fewer examples where each writes files: the values are covered by the dict round trip."""

OBJECT_KEYS = {"name", "shape", "position", "quaternion", "color", "radius", "height"}
OBJECT_KEYS |= {"extents", "wall"}
SCENE_KEYS = {"objects", "table", "query"}
TABLE_KEYS = {"extents"}
QUERY_KEYS = {"symbol", "args"}
PARAM_KEYS = {
    "ball": ["radius"],
    "box": ["extents"],
    "cylinder": ["radius", "height"],
    "tray": ["extents", "wall"],
}


# ------------------------------------------------------------------------------ strategies
def _fixed_point(q: np.ndarray) -> np.ndarray | None:
    """``q`` normalised until ``q / |q|`` reproduces it bit for bit (``None`` if it cycles).

    SceneObject normalises its quaternion on construction and normalisation is not idempotent
    in floating point (see test_roundtrip_of_any_unit_quaternion_is_exact below), so the exact
    round-trip properties use quaternions that are already a fixed point.
    """
    for _ in range(8):
        n = q / np.linalg.norm(q)
        if np.array_equal(n, q):
            return q
        q = n
    return None


lengths = st.floats(min_value=1e-3, max_value=5.0, allow_nan=False, allow_subnormal=False)
coords = st.floats(min_value=-MAX_COORDINATE, max_value=MAX_COORDINATE, allow_nan=False)
raw_quaternions = (
    st.tuples(*[st.floats(-1.0, 1.0)] * 4).map(np.array).filter(lambda q: np.linalg.norm(q) > 0.1)
)
unit_quaternions = raw_quaternions.map(_fixed_point).filter(lambda q: q is not None)

json_scalars = (
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=8)
)
json_values = st.recursive(
    json_scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=6,
)


def extras(reserved: set[str]) -> st.SearchStrategy[dict]:
    """Unknown keys (none of ``reserved``) with JSON-able values."""
    keys = st.text(min_size=1, max_size=8).filter(lambda k: k not in reserved)
    return st.dictionaries(keys, json_values, max_size=2)


@st.composite
def shapes(draw):
    kind = draw(st.sampled_from(["ball", "box", "cylinder", "tray"]))
    if kind == "ball":
        return Ball(draw(lengths))
    if kind == "box":
        return Box(tuple(draw(st.tuples(lengths, lengths, lengths))))
    if kind == "cylinder":
        return Cylinder(draw(lengths), draw(lengths))
    ext = draw(st.tuples(lengths, lengths, lengths))
    fraction = draw(st.floats(min_value=0.01, max_value=0.9))
    wall = fraction * min(ext[0] / 2, ext[1] / 2, ext[2])
    return Tray(ext, wall)


@st.composite
def scene_objects(draw, name, quaternions=unit_quaternions):
    color = draw(st.none() | st.sampled_from(["red", "tab:blue", "#00ff00"]) | st.text())
    return SceneObject(
        name,
        draw(shapes()),
        np.array(draw(st.tuples(coords, coords, coords))),
        draw(quaternions),
        color,
        draw(extras(OBJECT_KEYS)),
    )


@st.composite
def scenes(draw, quaternions=unit_quaternions):
    names = draw(st.lists(st.text(min_size=1, max_size=6), max_size=4, unique=True))
    objects = tuple(draw(scene_objects(n, quaternions)) for n in names)
    table = draw(
        st.just(Table()) | st.builds(Table, st.tuples(lengths, lengths), extras(TABLE_KEYS))
    )
    query = None
    if draw(st.booleans()):
        args = draw(st.lists(st.sampled_from(names), max_size=3)) if names else []
        query = Query(draw(st.text(min_size=1, max_size=6)), tuple(args), draw(extras(QUERY_KEYS)))
    return Scene(objects, table, query, draw(extras(SCENE_KEYS)))


def _expected_dict(s: Scene) -> dict:
    """The documented dictionary form, built independently of Scene.to_dict (keys in order)."""
    objects = []
    for o in s.objects:
        d = {"name": o.name, "shape": o.kind}
        sh = o.shape
        if isinstance(sh, Ball):
            d["radius"] = sh.radius
        elif isinstance(sh, Cylinder):
            d["radius"], d["height"] = sh.radius, sh.height
        elif isinstance(sh, Tray):
            d["extents"], d["wall"] = list(sh.extents), sh.wall
        else:
            d["extents"] = list(sh.extents)
        d["position"] = [float(v) for v in o.position]
        d["quaternion"] = [float(v) for v in o.quaternion]
        if o.color is not None:
            d["color"] = o.color
        d.update(o.extra)
        objects.append(d)
    out = {"objects": objects, "table": {"extents": list(s.table.extents), **s.table.extra}}
    if s.query is not None:
        out["query"] = {"symbol": s.query.symbol, "args": list(s.query.args), **s.query.extra}
    out.update(s.extra)
    return out


# ------------------------------------------------------------------------------ round trips
@SETTINGS
@given(scenes())
def test_dict_roundtrip_is_exact(s):
    assert Scene.from_dict(s.to_dict()) == s
    # Through JSON text too (floats are written with repr, so exactly).
    assert Scene.from_dict(json.loads(dumps_scene(s))) == s


@FILE_SETTINGS
@given(st.lists(scenes(), max_size=4))
def test_file_roundtrip_is_exact(tmp_path_factory, ss):
    path = tmp_path_factory.mktemp("rt") / "scenes.jsonl"
    assert save_scenes(path, ss) == len(ss)
    assert load_scenes(path) == ss
    assert list(iter_scenes(path)) == ss
    # One line per scene, each the exact dumps_scene() text.
    text = path.read_text(encoding="utf-8")
    assert text == "".join(dumps_scene(s) + "\n" for s in ss)
    # Writing what was read gives the same bytes.
    again = path.with_name("again.jsonl")
    save_scenes(again, load_scenes(path))
    assert again.read_bytes() == path.read_bytes()


@SETTINGS
@given(scenes())
def test_json_line_has_documented_form(s):
    line = dumps_scene(s)
    assert "\n" not in line
    assert line == json.dumps(_expected_dict(s), separators=(", ", ": "), allow_nan=False)
    pairs = json.loads(line, object_pairs_hook=lambda kv: kv)
    top = [k for k, _ in pairs]
    assert top[: 3 if s.query is not None else 2] == (
        ["objects", "table", "query"] if s.query is not None else ["objects", "table"]
    )
    objects = dict(pairs)["objects"]
    for o, kv in zip(s.objects, objects, strict=True):
        keys = [k for k, _ in kv]
        known = ["name", "shape", *PARAM_KEYS[o.kind], "position", "quaternion"]
        if o.color is not None:
            known.append("color")
        assert keys[: len(known)] == known
        assert set(keys[len(known) :]) == set(o.extra)
    table_keys = [k for k, _ in dict(pairs)["table"]]
    assert table_keys[0] == "extents"


@SETTINGS
@given(scenes(quaternions=raw_quaternions))
def test_roundtrip_of_any_unit_quaternion_is_close(s):
    """With arbitrary quaternions everything survives exactly but the quaternion's last bit."""
    back = Scene.from_dict(json.loads(dumps_scene(s)))
    assert (back.table, back.query, back.extra) == (s.table, s.query, s.extra)
    assert back.names == s.names
    for a, b in zip(s.objects, back.objects, strict=True):
        assert (b.shape, b.color, b.extra) == (a.shape, a.color, a.extra)
        assert np.array_equal(b.position, a.position)
        assert_allclose(b.quaternion, a.quaternion, rtol=0, atol=4e-16)


def test_roundtrip_of_any_unit_quaternion_is_exact():
    rng = np.random.default_rng(0)
    failures = 0
    for _ in range(2000):
        q = rng.normal(size=4)
        o = SceneObject("a", Ball(0.1), np.zeros(3), q / np.linalg.norm(q))
        failures += SceneObject.from_dict(json.loads(json.dumps(o.to_dict()))) != o
    assert failures == 0


def test_minimal_scene_dict_and_defaults():
    d = {"objects": [{"name": "b", "shape": "ball", "radius": 0.05, "position": [0, 0, 0.05]}]}
    s = Scene.from_dict(d)
    assert s.table == Table()
    assert s.query is None
    assert_allclose(s["b"].quaternion, [1.0, 0.0, 0.0, 0.0])
    assert s.to_dict() == {
        "objects": [
            {
                "name": "b",
                "shape": "ball",
                "radius": 0.05,
                "position": [0.0, 0.0, 0.05],
                "quaternion": [1.0, 0.0, 0.0, 0.0],
            }
        ],
        "table": {"extents": [1.2, 0.8]},
    }


def test_docstring_example_line():
    line = (
        '{"objects": [{"name": "b1", "shape": "box", "extents": [0.06, 0.06, 0.06], '
        '"position": [0.1, 0.0, 0.03], "quaternion": [1.0, 0.0, 0.0, 0.0], "color": "red"}, '
        '{"name": "s1", "shape": "tray", "extents": [0.3, 0.2, 0.05], "wall": 0.01, '
        '"position": [-0.2, 0.0, 0.025], "quaternion": [1.0, 0.0, 0.0, 0.0]}], '
        '"table": {"extents": [1.2, 0.8]}, "query": {"symbol": "on", "args": ["s1", "b1"]}}'
    )
    s = Scene.from_dict(json.loads(line))
    assert dumps_scene(s) == line
    assert s.query.atom() == "on(s1,b1)"
    assert isinstance(s["s1"].shape, Tray)


def test_writer_append_and_stdio(tmp_path, capsys, monkeypatch):
    a = Scene((SceneObject("a", Ball(0.1), np.array([0.0, 0.0, 0.1])),))
    b = Scene((SceneObject("b", Box((0.1, 0.2, 0.3)), np.array([0.0, 0.0, 0.15])),))
    path = tmp_path / "sub" / "dir" / "s.jsonl"  # parents are created
    with SceneWriter(path) as w:
        w.write(a)
        # Flushed line by line: readable before the writer is closed, beside the output
        assert load_scenes(w.file) == [a] and not path.exists()
        assert Path(w.file).parent == path.parent
    with SceneWriter(path, append=True) as w:
        w.write(b)
        assert w.count == 1
    assert load_scenes(path) == [a, b]
    assert save_scenes("-", [a, b]) == 2
    out = capsys.readouterr().out
    assert out == dumps_scene(a) + "\n" + dumps_scene(b) + "\n"
    monkeypatch.setattr(sys, "stdin", io.StringIO(out))
    assert load_scenes("-") == [a, b]


def test_an_interrupted_writer_keeps_the_old_file_and_a_partial_one(tmp_path):
    a = Scene((SceneObject("a", Ball(0.1), np.array([0.0, 0.0, 0.1])),))
    path = tmp_path / "s.jsonl"
    path.write_text("precious\n")
    with pytest.raises(KeyboardInterrupt), SceneWriter(path) as w:
        w.write(a)
        raise KeyboardInterrupt
    assert path.read_text() == "precious\n" and w.partial == f"{path}.partial"
    assert load_scenes(w.partial) == [a]
    with pytest.raises(OutputExistsError, match="pass --overwrite"):
        SceneWriter(path, overwrite=False)
    assert save_scenes(path, [a, a]) == 2 and load_scenes(path) == [a, a]  # the default replaces
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.jsonl", "s.jsonl.partial"]
    mask = os.umask(0o022)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # as a plain open() makes it


def test_blank_lines_are_skipped(tmp_path):
    a = Scene((SceneObject("a", Ball(0.1), np.array([0.0, 0.0, 0.1])),))
    path = tmp_path / "s.jsonl"
    path.write_text("\n" + dumps_scene(a) + "\n   \n\n" + dumps_scene(a) + "\n\n")
    assert load_scenes(path) == [a, a]


# ------------------------------------------------------------------------------ bad files
GOOD_OBJECT = {"name": "a", "shape": "ball", "radius": 0.05, "position": [0.0, 0.0, 0.05]}
GOOD = json.dumps({"objects": [GOOD_OBJECT]})


def _obj(**changes) -> dict:
    d = {**GOOD_OBJECT, **changes}
    return {k: v for k, v in d.items() if v is not ...}


def _bad_file(tmp_path, bad_line: str, lineno: int):
    """A file whose line ``lineno`` is ``bad_line`` and whose other lines are good."""
    lines = [GOOD] * (lineno - 1) + [bad_line, GOOD]
    path = tmp_path / "bad.jsonl"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _error(tmp_path, bad: dict | str, lineno: int = 2) -> SceneFormatError:
    line = bad if isinstance(bad, str) else json.dumps(bad)
    path = _bad_file(tmp_path, line, lineno)
    with pytest.raises(SceneFormatError) as info:
        load_scenes(path)
    e = info.value
    assert e.path == str(path)
    assert e.line == lineno
    assert str(path) in str(e)
    assert f"line {lineno}" in str(e)
    if e.field is not None:
        assert f"field '{e.field}'" in str(e)
    return e


def test_invalid_json_on_line_3(tmp_path):
    e = _error(tmp_path, '{"objects": [', lineno=3)
    assert e.field is None
    assert e.message.startswith("invalid JSON")
    assert "column" in e.message


def test_iter_scenes_yields_good_lines_before_the_bad_one(tmp_path):
    path = _bad_file(tmp_path, "not json", 3)
    it = iter_scenes(path)
    assert len(next(it)) == 1
    assert len(next(it)) == 1
    with pytest.raises(SceneFormatError) as info:
        next(it)
    assert info.value.line == 3


def test_line_numbers_count_blank_lines(tmp_path):
    path = tmp_path / "bad.jsonl"
    path.write_text(GOOD + "\n\n\nnot json\n")
    with pytest.raises(SceneFormatError) as info:
        load_scenes(path)
    assert info.value.line == 4


def test_missing_radius(tmp_path):
    bad = {"objects": [GOOD_OBJECT, _obj(name="b", radius=...)]}
    e = _error(tmp_path, bad, lineno=2)
    assert e.field is not None and e.field.startswith("objects[1]")
    assert e.message == "missing required key 'radius'"


def test_missing_radius_names_the_key(tmp_path):
    bad = {"objects": [GOOD_OBJECT, _obj(name="b", radius=...)]}
    e = _error(tmp_path, bad, lineno=2)
    assert e.field == "objects[1].radius"


def test_negative_box_extents(tmp_path):
    bad = {"objects": [_obj(shape="box", radius=..., extents=[0.1, -0.2, 0.1])]}
    e = _error(tmp_path, bad)
    assert e.field == "objects[0].extents"
    assert "must be positive" in e.message


def test_negative_table_extents(tmp_path):
    bad = {"objects": [GOOD_OBJECT], "table": {"extents": [1.2, -0.8]}}
    e = _error(tmp_path, bad)
    assert e.field == "table.extents"
    assert "must be positive" in e.message


def test_zero_radius(tmp_path):
    e = _error(tmp_path, {"objects": [_obj(radius=0.0)]})
    assert e.field == "objects[0].radius"
    assert e.message == "must be positive, got 0.0"


def test_tray_wall_too_thick(tmp_path):
    bad = {"objects": [_obj(shape="tray", radius=..., extents=[0.2, 0.1, 0.05], wall=0.05)]}
    e = _error(tmp_path, bad)
    assert e.field == "objects[0].wall"
    assert "too thick" in e.message


@pytest.mark.parametrize("position", [[0.0, 0.0], [0.0, 0.0, 0.0, 0.0], "abc", 1.0])
def test_wrong_length_position(tmp_path, position):
    e = _error(tmp_path, {"objects": [_obj(position=position)]})
    assert e.field == "objects[0].position"
    assert e.message.startswith("must be a list of 3 numbers")


def test_non_number_in_position(tmp_path):
    e = _error(tmp_path, {"objects": [_obj(position=[0.0, "x", 0.0])]})
    assert e.field == "objects[0].position[1]"
    assert e.message == "must be a number, got 'x'"


def test_bool_is_not_a_number(tmp_path):
    e = _error(tmp_path, {"objects": [_obj(radius=True)]})
    assert e.field == "objects[0].radius"
    assert e.message.startswith("must be a number")


def test_non_unit_quaternion(tmp_path):
    e = _error(tmp_path, {"objects": [_obj(quaternion=[1.0, 0.1, 0.0, 0.0])]})
    assert e.field == "objects[0].quaternion"
    assert e.message.startswith("not a unit quaternion (norm 1.00499")


def test_nearly_unit_quaternion_is_accepted_and_normalised():
    q = [1.0 + 5e-5, 0.0, 0.0, 0.0]
    s = Scene.from_dict({"objects": [_obj(quaternion=q)]})
    assert_allclose(s["a"].quaternion, [1.0, 0.0, 0.0, 0.0], rtol=0, atol=1e-15)


def test_unknown_shape(tmp_path):
    e = _error(tmp_path, {"objects": [_obj(shape="cone")]})
    assert e.field == "objects[0].shape"
    assert e.message.startswith("unknown shape 'cone'")
    assert "['ball', 'box', 'cylinder', 'tray']" in e.message


def test_duplicate_names(tmp_path):
    e = _error(tmp_path, {"objects": [GOOD_OBJECT, _obj(), _obj(name="c")]})
    assert e.field == "objects[1].name"
    assert e.message == "duplicate object name 'a'"


def test_query_names_missing_object(tmp_path):
    bad = {"objects": [GOOD_OBJECT], "query": {"symbol": "on", "args": ["a", "zz"]}}
    e = _error(tmp_path, bad)
    assert e.field == "query.args[1]"
    assert e.message == "names no object of the scene ('zz')"


def test_query_without_symbol(tmp_path):
    e = _error(tmp_path, {"objects": [GOOD_OBJECT], "query": {"args": ["a"]}})
    assert e.field == "query.symbol"
    assert e.message == "missing required key 'symbol'"


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_position(tmp_path, token):
    line = GOOD.replace('"position": [0.0, 0.0, 0.05]', f'"position": [0.0, {token}, 0.05]')
    assert token in line
    e = _error(tmp_path, line)
    assert e.field == "objects[0].position[1]"
    assert e.message.startswith("must be finite")


def test_not_an_object(tmp_path):
    e = _error(tmp_path, "[1, 2, 3]")
    assert e.field is None
    assert e.message == "a scene must be a JSON object, got list"
    e = _error(tmp_path, json.dumps({"objects": {"a": 1}}))
    assert e.field == "objects"
    e = _error(tmp_path, json.dumps({"objects": [5]}))
    assert e.field == "objects[0]"


def test_non_string_name_and_colour(tmp_path):
    e = _error(tmp_path, {"objects": [_obj(name=3)]})
    assert e.field == "objects[0].name"
    e = _error(tmp_path, {"objects": [_obj(name="")]})
    assert e.field == "objects[0].name"
    e = _error(tmp_path, {"objects": [_obj(color=[1, 0, 0])]})
    assert e.field == "objects[0].color"


def test_huge_integer_is_a_format_error(tmp_path):
    line = GOOD.replace('"radius": 0.05', '"radius": 1' + "0" * 400)
    _error(tmp_path, line)


def test_errors_from_dict_have_no_location():
    with pytest.raises(SceneFormatError) as info:
        Scene.from_dict({"objects": [_obj(radius=-1.0)]})
    e = info.value
    assert (e.path, e.line, e.field) == (None, None, "objects[0].radius")
    assert str(e) == "field 'objects[0].radius': must be positive, got -1.0"
    assert isinstance(e, ValueError)


def test_located_keeps_message_and_field():
    e = SceneFormatError("bad", "objects[0].radius").located("f.jsonl", 7)
    assert (e.message, e.field, e.path, e.line) == ("bad", "objects[0].radius", "f.jsonl", 7)
    assert str(e) == "f.jsonl, line 7, field 'objects[0].radius': bad"


def test_strategy_sanity():
    # The fixed-point helper really returns fixed points (or None).
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = _fixed_point(rng.normal(size=4))
        if q is not None:
            assert np.array_equal(q / np.linalg.norm(q), q)
            assert math.isclose(float(np.linalg.norm(q)), 1.0, abs_tol=1e-15)
