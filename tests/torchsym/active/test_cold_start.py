"""Held-out references and a start with no label at all (issue 15, items 1 and 5)."""

import math

import pytest
import torch

from tests.torchsym.active.lockstep import assert_lockstep
from torchsym.active import Learner, SituationBank, classification_rate
from torchsym.errors import InputDataError, NotFittedError
from torchsym.symbols import symbol_data, symbol_spec

FAST = {"iterations": 30, "warm_iterations": 20}
F64 = torch.float64


@pytest.fixture(scope="module")
def close_data():
    return symbol_data("close", 300, 200, seed=4)


def _rows_of(X, rows):
    """Indices of ``X``'s rows equal to each of ``rows`` (brute force)."""
    return [int((r == X).all(-1).nonzero()[0]) for r in rows]


def test_held_out_references_leave_the_bank_and_are_never_candidates(close_data):
    X = close_data.X_bank
    gens = [torch.Generator().manual_seed(s) for s in (0, 1)]
    bank = SituationBank(X, runs=2, candidates=None, references=40, reference_draw="held_out")
    ref = bank.reference(gens)
    assert ref.shape == (2, 40, X.shape[-1])
    _, index = bank.draw(gens)
    for r in range(2):
        held = sorted(_rows_of(X, ref[r]))
        assert held == (~bank.available[r]).nonzero().squeeze(-1).tolist()
        assert not set(index[r].tolist()) & set(held)
        assert len(index[r]) == len(X) - 40
    # the same draw left in the bank (the default): the same references, nothing taken out
    old = SituationBank(X, runs=2, references=40)
    same = old.reference([torch.Generator().manual_seed(s) for s in (0, 1)])
    torch.testing.assert_close(same, ref, rtol=0, atol=0)
    assert bool(old.available.all())


def test_the_first_positive_and_the_initial_order_pass_over_held_out_references(close_data):
    X = close_data.X_bank
    bank = SituationBank(X, references=30, reference_draw="held_out")
    assert bool(bank.available.all())
    bank.reference(torch.Generator().manual_seed(3))
    held = (~bank.available).nonzero().squeeze(-1)
    labels = torch.zeros(len(X))
    labels[held] = 1.0
    with pytest.raises(InputDataError, match="no situation left in the bank"):
        bank.first_positive_index(torch.Generator().manual_seed(0), labels)
    free = int(bank.available.nonzero()[7])
    labels[free] = 1.0
    assert int(bank.first_positive_index(torch.Generator().manual_seed(0), labels)) == free
    shown = [int(o.index) for o in bank.initial(torch.Generator().manual_seed(0))]
    assert len(shown) == len(X) - 30 and not set(shown) & set(held.tolist())


def test_references_from_a_separate_pool_leave_the_bank_whole(close_data):
    X, pool = close_data.X_bank, close_data.X_test
    bank = SituationBank(X, references=25, reference_pool=pool)
    ref = bank.reference(torch.Generator().manual_seed(5))
    pick = torch.randperm(len(pool), generator=torch.Generator().manual_seed(5))[:25]
    torch.testing.assert_close(ref, pool[pick], rtol=0, atol=0)
    assert bool(bank.available.all())
    with pytest.raises(InputDataError, match="reference_pool must be"):
        SituationBank(X, reference_pool=pool[:, :3])
    with pytest.raises(InputDataError, match="reference_draw"):
        SituationBank(X, reference_draw="test")  # type: ignore[arg-type]


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_a_learner_with_no_label_asks_on_the_prior_and_then_learns(close_data, strategy):
    runs = 3
    symbol = symbol_spec("close").symbol(**FAST)
    bank = SituationBank(close_data.X_bank, runs=runs, candidates=20, references=25)
    learner = Learner(symbol, strategy, bank, seed=2, start="none")
    assert learner.labels == 0 and not symbol.classifier.fitted
    rate0 = classification_rate(learner.latent, close_data.X_test, close_data.y_test)
    negatives = float((close_data.y_test == 0).double().mean())
    torch.testing.assert_close(rate0, torch.full((runs,), negatives, dtype=rate0.dtype))
    p = learner.ask()
    assert p.index.shape == (runs,) and bool(p.belief.isnan().all())
    if strategy == "local":  # every candidate ties at log 2: the first drawn is asked
        torch.testing.assert_close(p.score, torch.full((runs,), math.log(2.0), dtype=F64))
    learner.tell(p, close_data.y_bank[p.index])
    assert learner.labels == 1 and symbol.classifier.fitted
    for _ in range(3):
        q = learner.ask()
        learner.tell(q, close_data.y_bank[q.index])
    assert learner.X.shape == (runs, 4, close_data.X_bank.shape[-1])


def test_a_batch_cold_start_makes_the_choices_of_single_cold_learners(close_data):
    seeds = (4, 5)
    batched = Learner(
        symbol_spec("close").symbol(**FAST),
        "global",
        SituationBank(close_data.X_bank, runs=2, candidates=20, references=25),
        seed=list(seeds),
        start="none",
    )
    singles = [
        Learner(
            symbol_spec("close").symbol(**FAST),
            "global",
            SituationBank(close_data.X_bank, candidates=20, references=25),
            seed=s,
            start="none",
        )
        for s in seeds
    ]
    assert_lockstep(batched, singles, close_data.y_bank, 3)


def test_the_papers_start_still_needs_a_first_label_and_start_is_checked(close_data):
    symbol = symbol_spec("close").symbol(**FAST)
    learner = Learner(symbol, "global", SituationBank(close_data.X_bank, references=10))
    with pytest.raises(NotFittedError, match="no label yet"):
        learner.ask()
    with pytest.raises(InputDataError, match="start must be"):
        Learner(symbol, "local", SituationBank(close_data.X_bank), start="first")  # type: ignore[arg-type]
    cold = Learner(symbol, "global", SituationBank(close_data.X_bank), start="none", method="refit")
    with pytest.raises(InputDataError, match="refit"):
        cold.ask()
