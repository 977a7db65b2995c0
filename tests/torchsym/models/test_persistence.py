"""load_state: torchsym's saved dicts, nothing else."""

import pytest
import torch

from torchsym.errors import InputDataError
from torchsym.models import load_state


def test_load_state_reads_the_format_asked_for(tmp_path):
    path = tmp_path / "s.pt"
    torch.save({"format": "torchsym.Thing/1", "x": torch.ones(2)}, path)
    d = load_state(path, "torchsym.Thing/1", "thing")
    assert d["format"] == "torchsym.Thing/1" and torch.equal(d["x"], torch.ones(2))
    with pytest.raises(InputDataError, match=r"s\.pt: not a saved other thing$"):
        load_state(path, "torchsym.Other/1", "other thing")


def test_load_state_refuses_a_text_file(tmp_path):
    path = tmp_path / "t.pt"
    path.write_text("hello\n")
    with pytest.raises(InputDataError, match="not a saved thing"):
        load_state(path, "torchsym.Thing/1", "thing")
