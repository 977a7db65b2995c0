"""Running units into a folder: in order whatever the finishing order, resume, failures."""

import json

import pytest

from torchsym.errors import InputDataError
from torchsym.experiments.executors import LocalExecutor
from torchsym.experiments.sweep import FAILED, prepare_folder, run_units
from torchsym.experiments.units import JOURNAL, Unit, UnitsFailedError
from torchsym.testing.units import attempts, flaky_unit, square_unit

UNITS = [Unit(key=f"u{i}", params={"x": i}) for i in range(6)]


class Lines:
    """An assembler writing one line per unit to out.txt."""

    def __init__(self, out):
        self.path = out / "out.txt"
        self.finished = False

    def start(self):
        self.path.write_text("")

    def add(self, unit, payload):
        with open(self.path, "a") as f:
            f.write(f"{unit.key}={payload['value']}\n")

    def finish(self):
        self.finished = True


class Backwards(LocalExecutor):
    """Finishes the units in the reverse order; stops after ``stop`` of them (a kill)."""

    def __init__(self, stop=None):
        super().__init__()
        self.stop = stop
        self.ran = []

    def run(self, fn, units, started=None):
        for n, outcome in enumerate(super().run(fn, list(reversed(units)), started)):
            if n == self.stop:
                raise KeyboardInterrupt
            self.ran.append(outcome.key)
            yield outcome


EXPECTED = "".join(f"u{i}={i * i}\n" for i in range(6))


def test_rows_are_assembled_in_the_units_order_whatever_order_they_finish(tmp_path):
    config = {"what": "squares"}
    out = prepare_folder(tmp_path / "run", "test", config)
    progress = []
    asm = Lines(out)
    run_units(out, config, UNITS, square_unit, asm, Backwards(), progress.append)
    assert asm.path.read_text() == EXPECTED and asm.finished
    assert json.loads((out / "config.json").read_text())["finished"] is True
    assert progress[-1].done == 6 and progress[-1].running == 0 and progress[-1].total == 6


def test_a_resumed_run_computes_only_what_the_journal_lacks(tmp_path):
    config = {"what": "squares"}
    out = prepare_folder(tmp_path / "run", "test", config)
    with pytest.raises(KeyboardInterrupt):
        run_units(out, config, UNITS, square_unit, Lines(out), Backwards(stop=2))
    assert json.loads((out / "config.json").read_text())["finished"] is False
    assert len((out / JOURNAL).read_text().splitlines()) == 2
    with pytest.raises(InputDataError, match="holds an earlier run"):
        prepare_folder(out, "test", {"what": "squares"})
    config = {"what": "squares"}
    prepare_folder(out, "test", config, resume=True)
    again = Backwards()
    run_units(out, config, UNITS, square_unit, Lines(out), again)
    assert sorted(again.ran) == ["u0", "u1", "u2", "u3"]  # u5, u4 came from the journal
    assert (out / "out.txt").read_text() == EXPECTED
    keys = [json.loads(line)["key"] for line in (out / JOURNAL).read_text().splitlines()]
    assert sorted(keys) == sorted(u.key for u in UNITS)  # none twice


def test_resume_refuses_another_configuration_naming_the_keys(tmp_path):
    out = prepare_folder(tmp_path / "run", "test", {"runs": 10, "seed": 0, "threads": 2})
    with pytest.raises(InputDataError, match=r"differs in runs \(was 10, now 20\)$"):
        prepare_folder(out, "test", {"runs": 20, "seed": 0, "threads": 1}, resume=True)
    with pytest.raises(InputDataError, match="holds no run to resume"):
        prepare_folder(tmp_path / "empty", "test", {}, resume=True)
    with pytest.raises(InputDataError, match="exclude each other"):
        prepare_folder(out, "test", {}, resume=True, overwrite=True)


def test_a_failing_unit_is_reported_with_its_parameters_and_retried_on_resume(tmp_path):
    marker = str(tmp_path / "m")
    units = [Unit(key=f"u{i}", params={"x": i, "marker": f"{marker}{i}", "how": "raise",
                                       "times": 2 if i == 1 else 0}) for i in range(3)]  # fmt: skip
    config = {"what": "flaky"}
    out = prepare_folder(tmp_path / "run", "test", config)
    with pytest.raises(UnitsFailedError, match=r"1 of 3 units failed \(first: u1: RuntimeError"):
        run_units(out, config, units, flaky_unit, Lines(out), LocalExecutor())
    (failed,) = [json.loads(line) for line in (out / FAILED).read_text().splitlines()]
    assert failed["key"] == "u1" and failed["params"]["x"] == 1 and failed["attempts"] == 2
    assert (out / "out.txt").read_text() == "u0=0\n"  # u2 waits for u1, in the journal
    saved = json.loads((out / "config.json").read_text())
    assert saved["failed"] == ["u1"] and saved["finished"] is False
    config = {"what": "flaky"}
    prepare_folder(out, "test", config, resume=True)
    run_units(out, config, units, flaky_unit, Lines(out), LocalExecutor())
    assert (out / "out.txt").read_text() == "u0=0\nu1=1\nu2=4\n"
    assert not (out / FAILED).exists() and attempts(f"{marker}2") == 1  # u2 was not rerun
