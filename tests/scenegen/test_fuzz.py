"""Fuzzing the scene file reader: any input loads or raises SceneFormatError naming the line."""

import json

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from scenegen.errors import SceneFormatError
from scenegen.io import dumps_scene, load_scenes
from scenegen.scene import Query, Scene, SceneObject
from scenegen.shapes import Ball, Box, Tray
from tests.fuzzing import FUZZ, damaged_bytes, damaged_json

VALID = json.loads(
    dumps_scene(
        Scene(
            (
                SceneObject("b1", Box((0.05, 0.04, 0.06)), np.array([0.15, 0.0, 0.03])),
                SceneObject("s1", Ball(0.03), np.array([0.15, 0.0, 0.09])),
                SceneObject("t1", Tray((0.3, 0.2, 0.05), 0.01), np.array([-0.2, 0.1, 0.025])),
            ),
            query=Query("on", ("s1", "b1")),
        )
    )
)


def _loads_or_names_the_line(tmp_path, data: bytes) -> None:
    f = tmp_path / "fuzz.jsonl"
    f.write_bytes(data)
    try:
        load_scenes(f)
    except SceneFormatError as e:
        assert str(f) in str(e) and "line " in str(e), str(e)


@FUZZ
@given(text=damaged_json(VALID))
def test_damaged_values_load_or_name_file_and_line(tmp_path_factory, text):
    _loads_or_names_the_line(
        tmp_path_factory.mktemp("j"), (json.dumps(VALID) + "\n" + text).encode()
    )


@FUZZ
@given(data=damaged_bytes((json.dumps(VALID) + "\n") * 2))
def test_damaged_bytes_load_or_name_file_and_line(tmp_path_factory, data):
    _loads_or_names_the_line(tmp_path_factory.mktemp("b"), data)


@FUZZ
@given(data=st.binary(max_size=300))
def test_random_bytes_load_or_name_file_and_line(tmp_path_factory, data):
    _loads_or_names_the_line(tmp_path_factory.mktemp("r"), data)
