import pytest

from torchsym.models import GPSymbolClassifier

# make_pins.py wrote data/ with the code as it was before the re-cut (kept for the record).
collect_ignore = ["make_pins.py", "make_pins_nodemo.py"]


@pytest.fixture()
def adam_fit(monkeypatch):
    """Classifiers made without a ``fit_method`` fit by Adam, as every one did when the pins were
    written (issue 14 made Newton steps the default for fixed hyperparameters): the pins keep
    checking that the re-cut kept behaviour, with the optimiser it had."""
    monkeypatch.setitem(GPSymbolClassifier.__init__.__kwdefaults__, "fit_method", "adam")
