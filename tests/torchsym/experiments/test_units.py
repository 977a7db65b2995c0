"""The journal of finished units and the comparison of configurations."""

import json

import pytest

from torchsym.errors import InputDataError
from torchsym.experiments.units import Unit, UnitJournal, UnitOutcome, config_difference

UNITS = {f"u{i}": Unit(key=f"u{i}", params={"x": i, "seed": 7}) for i in range(3)}


def _done(key, value):
    return UnitOutcome(key=key, payload={"value": value}, seconds=0.25, worker="here:1")


def test_the_journal_reads_back_what_was_appended(tmp_path):
    j = UnitJournal(tmp_path / "units.jsonl")
    j.start()
    j.append(UNITS["u0"], _done("u0", 0.1 + 0.2))  # a float that must round-trip exactly
    j.append(UNITS["u2"], _done("u2", [1, 2]))
    done = j.read(UNITS)
    assert sorted(done) == ["u0", "u2"]
    assert done["u0"]["payload"] == {"value": 0.1 + 0.2} and done["u2"]["seconds"] == 0.25


def test_a_line_torn_by_a_kill_is_dropped_and_cut_before_new_lines(tmp_path):
    path = tmp_path / "units.jsonl"
    j = UnitJournal(path)
    j.start()
    j.append(UNITS["u0"], _done("u0", 1))
    with open(path, "a") as f:
        f.write('{"key":"u1","params":{"x":1,')  # the kill came mid-line
    assert list(j.read(UNITS)) == ["u0"]
    j.append(UNITS["u1"], _done("u1", 2))
    assert [json.loads(line)["key"] for line in path.read_text().splitlines()] == ["u0", "u1"]


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("not json", r"units.jsonl:2: not a unit record"),
        ('{"no": "key"}', r"units.jsonl:2: not a unit record \(no key\)"),
        ('{"key": "u9", "params": {}, "payload": {}}', r"units.jsonl:2: unit 'u9' is not in"),
        ('{"key": "u1", "params": {"x": 5, "seed": 7}, "payload": {}}', "other parameters"),
        ('{"key": "u1", "params": {"x": 1, "seed": 7}}', r"unit 'u1' has no payload"),
    ],
)
def test_a_damaged_journal_is_refused_naming_file_and_line(tmp_path, line, message):
    j = UnitJournal(tmp_path / "units.jsonl")
    j.start()
    j.append(UNITS["u0"], _done("u0", 1))
    with open(j.path, "a") as f:
        f.write(line + "\n")
    with pytest.raises(InputDataError, match=message):
        j.read(UNITS)


def test_config_difference_names_keys_and_ignores_how_a_run_went():
    old = {"runs": 10, "symbols": ["on"], "seconds": {"wall": 3}, "threads": 2, "finished": True}
    new = {"runs": 10, "symbols": ("on",), "seconds": {}, "threads": 1, "executor": "ray"}
    assert config_difference(old, new) == []  # a tuple is the list it is written as
    assert config_difference(old, {**new, "runs": 20, "seed": 1}) == ["runs", "seed"]
