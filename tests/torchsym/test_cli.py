"""The ``torchsym`` command: experiment and calibrate arguments, one-line errors."""

import json

import pytest

from torchsym.cli import main


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--candidates", "6000"], "candidates (6000) must be at least 1 and below bank (100)"),
        (["--references", "200"], "references (200) must be between 1 and bank (100)"),
        (["--symbols", "left_of"], "--symbols: unknown ['left_of']"),
        (["--strategies", "greedy"], "--strategies: unknown ['greedy']"),
        (["-o", "{file}"], "exists and is not a folder"),
    ],
)
def test_experiment_bad_input_is_one_line_before_any_work(tmp_path, capsys, extra, needle):
    f = tmp_path / "a_file"
    f.write_text("keep me\n")
    args = ["experiment", "-o", str(tmp_path / "out"), "--bank", "100", "--candidates", "50"]
    code = main(args + [x.format(file=f) for x in extra])
    err = capsys.readouterr().err
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert f.read_text() == "keep me\n" and not (tmp_path / "out" / "curves.csv").exists()


def test_calibrate_prints_the_hyperparameters(capsys):
    assert main(["calibrate", "upright", "-n", "60", "--iterations", "20"]) == 0
    got = json.loads(capsys.readouterr().out)["upright"]
    assert len(got["lengthscale"]) == 6 and got["n"] == 60 and got["outputscale"] > 0


def test_calibrate_rejects_a_tiny_set(capsys):
    with pytest.raises(SystemExit):
        main(["calibrate", "upright", "-n", "1"])
    assert "-n: must be >= 2" in capsys.readouterr().err
