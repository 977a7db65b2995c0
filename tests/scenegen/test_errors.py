"""scenegen's exceptions: one root, built-in types as mixins."""

import numpy as np
import pytest

import scenegen
from scenegen.cli import main
from scenegen.errors import (
    OracleError,
    Retry,
    SamplerError,
    SceneFormatError,
    ScenegenError,
    SettleError,
    UnknownOracleError,
)
from scenegen.io import save_scenes
from scenegen.oracles import ORACLES, holds
from scenegen.scene import Query, Scene, SceneObject
from scenegen.shapes import Box


@pytest.mark.parametrize(
    ("error", "builtin"),
    [
        (SceneFormatError, ValueError),
        (OracleError, ValueError),
        (UnknownOracleError, KeyError),
        (UnknownOracleError, OracleError),
        (SamplerError, RuntimeError),
        (SettleError, RuntimeError),
        (Retry, ScenegenError),
    ],
)
def test_every_error_is_a_scenegen_error_and_its_builtin_kind(error, builtin):
    assert issubclass(error, ScenegenError) and issubclass(error, builtin)


def test_the_package_exports_the_root():
    assert scenegen.ScenegenError is ScenegenError
    assert scenegen.SceneFormatError is SceneFormatError


def test_an_unknown_symbol_is_an_unknown_oracle_error_and_a_key_error():
    scene = Scene((SceneObject("X", Box((0.05, 0.05, 0.05)), np.array([0.0, 0.0, 0.025])),))
    with pytest.raises(UnknownOracleError, match="no oracle for symbol 'under'") as info:
        holds("under", scene, "X")
    assert str(info.value).startswith("no oracle")  # one plain line, not KeyError's quotes
    with pytest.raises(KeyError, match="known: \\['close', 'inside', 'on', 'upright'\\]"):
        ORACLES["under"]
    assert "under" not in ORACLES and ORACLES.get("under") is None


def test_check_reports_an_unknown_query_symbol(tmp_path, capsys):
    box = SceneObject("X", Box((0.05, 0.05, 0.05)), np.array([0.0, 0.0, 0.025]))
    path = tmp_path / "s.jsonl"
    save_scenes(path, [Scene((box,), query=Query("under", ("X",)))])
    assert main(["check", str(path), "--json"]) == 1  # a scene whose query cannot be answered
    out = capsys.readouterr().out
    assert '"holds": null' in out and "no oracle for symbol 'under'" in out
    assert main(["check", str(path)]) == 1
    out, err = capsys.readouterr()
    assert "no oracle for symbol 'under'" in out and "1 scenes, 0 ok, 1 with problems" in err
