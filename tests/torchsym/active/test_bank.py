"""The simulated bank as a candidate source: queries leave it, draws are seeded, runs batch."""

import dataclasses

import pytest
import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.active import (
    Learner,
    NoPositiveError,
    OracleTeacher,
    SituationBank,
    first_positive,
)
from torchsym.errors import (
    InputDataError,
    PoolExhaustedError,
    TorchsymError,
    UnknownStrategyError,
)
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.symbols import Symbol, feature_map, situations


@pytest.fixture(scope="module")
def close_pool():
    return situations(sample_scenes("close", 300, seed=1))


def _symbol(name="close"):
    """The old tests' uncalibrated classifier, with few steps: nothing here needs a good fit."""
    fmap = feature_map("binary" if name != "upright" else "unary")
    return Symbol(name, fmap.arity, fmap, GPSymbolClassifier(iterations=30, warm_iterations=20))


def _learner(pool, strategy, seed=0, candidates=200, symbol=None):
    symbol = _symbol() if symbol is None else symbol
    bank = SituationBank(symbol.features(pool), pool, candidates=candidates)
    return Learner(symbol, strategy, bank, seed=seed), bank


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_learner_starts_positive_and_queries_leave_the_bank(strategy, close_pool):
    teacher = OracleTeacher("close")
    learner, bank = _learner(close_pool, strategy, seed=3, candidates=50)
    first = first_positive(learner, teacher)
    assert learner.history[0] is first and bool(first.label) is True
    recs = learner.run(teacher, 5)
    idx = [int(r.index) for r in learner.history]
    assert len(set(idx)) == 6
    assert not bank.available[idx].any() and int(bank.available.sum()) == len(close_pool) - 6
    assert learner.X.shape == (6, 18) and learner.y.shape == (6,)
    assert learner.labels == 6
    for r in recs:
        assert r.index.shape == () and r.label.shape == () and r.label.dtype == torch.bool
        assert bool(r.label) == holds("close", r.situation.scene, *r.situation.args)
        assert r.situation is close_pool[int(r.index)]
        assert 0.0 <= float(r.proposal.belief) <= 1.0
    torch.testing.assert_close(learner.X, bank.X[idx], rtol=0, atol=0)


def test_the_first_positive_of_the_bank_is_the_teachers(close_pool):
    """``SituationBank.first_positive`` with labels finds what a teacher answering them finds."""
    teacher = OracleTeacher("close")
    labels = torch.tensor([teacher.label(s) for s in close_pool])
    for seed in (0, 1, 7):
        a, _ = _learner(close_pool, "random", seed=seed)
        b, bank = _learner(close_pool, "random", seed=seed)
        by_teacher = first_positive(a, teacher)
        index = bank.first_positive_index(b.generator, labels)
        assert index.shape == () and int(index) == int(by_teacher.index)
        assert bool(labels[index])


def test_a_small_bank_is_exhausted(close_pool):
    teacher = OracleTeacher("close")
    learner, bank = _learner(close_pool[:3], "random")
    # a given initial situation, told as a yes without asking (the old ``initial=0``)
    learner.tell(learner.show(bank.offer(0)), True)
    learner.run(teacher, 2)
    assert bank.exhausted()
    with pytest.raises(PoolExhaustedError, match="every situation") as e:
        learner.step(teacher)
    assert isinstance(e.value, RuntimeError)


def test_a_situation_is_asked_about_once(close_pool):
    learner, bank = _learner(close_pool[:20], "local")
    learner.tell(learner.show(bank.offer(4)), True)
    with pytest.raises(InputDataError, match=r"situation 4 of the bank was already asked about"):
        learner.tell(learner.show(bank.offer(4)), False)
    assert learner.labels == 1


def test_a_proposal_that_is_not_pending_is_refused_and_leaves_the_bank_as_it_was(close_pool):
    learner, bank = _learner(close_pool[:30], "local", candidates=10)
    learner.tell(learner.show(bank.offer(0)), True)
    p = learner.ask()
    learner.skip(p)
    free = next(i for i in range(30) if bool(bank.available[i]))
    stale = dataclasses.replace(p, number=99, offer=bank.offer(free))
    before = bank.available.clone()
    with pytest.raises(TorchsymError, match="not the one asked last"):
        learner.tell(stale, True)
    with pytest.raises(TorchsymError, match="not the one asked last"):
        learner.skip(stale)
    torch.testing.assert_close(bank.available, before, rtol=0, atol=0)
    # and a skipped proposal told afterwards is refused as not pending
    with pytest.raises(TorchsymError, match="not the one asked last"):
        learner.tell(p, True)


def test_bad_input(close_pool):
    X = feature_map("binary")(close_pool[:20])
    with pytest.raises(InputDataError, match="N >= 1"):
        SituationBank(X[:0])  # the old "pool is empty"
    with pytest.raises(InputDataError, match="N x d"):
        SituationBank(X[0])
    with pytest.raises(InputDataError, match="19 situations for 20 features"):
        SituationBank(X, close_pool[:19])
    with pytest.raises(InputDataError, match="runs must be >= 1"):
        SituationBank(X, runs=0)
    with pytest.raises(InputDataError, match="candidates must be >= 1"):
        SituationBank(X, candidates=0)
    bank = SituationBank(X, close_pool[:20])
    with pytest.raises(InputDataError, match=r"outside 0\.\.19"):
        bank.offer(20)
    with pytest.raises(InputDataError, match="index has shape"):
        bank.offer(torch.tensor([1, 2]))
    with pytest.raises(UnknownStrategyError, match="unknown strategy") as e:
        Learner(_symbol(), "clever", bank)
    assert isinstance(e.value, ValueError)

    class Never:
        def label(self, situation):
            return False

    learner = Learner(_symbol(), "local", bank, seed=0)
    with pytest.raises(NoPositiveError, match="said no to all 20 situations"):
        first_positive(learner, Never())
    assert learner.labels == 0 and bool(bank.available.all())
    runs = SituationBank(X, runs=2)
    with pytest.raises(InputDataError, match="first_positive"):
        next(runs.initial([torch.Generator(), torch.Generator()]))
    with pytest.raises(InputDataError, match="1 generator"):
        runs.draw(torch.Generator())
    with pytest.raises(InputDataError, match="no situation of the bank is labelled true"):
        bank.first_positive_index(torch.Generator(), torch.zeros(20))


def test_draws_references_and_batches_of_runs(close_pool):
    X = feature_map("binary")(close_pool[:40])
    g = torch.Generator().manual_seed(2)
    single = SituationBank(X, candidates=10, references=15)
    cand, index = single.draw(g)
    assert cand.shape == (10, 18) and index.shape == (10,)
    torch.testing.assert_close(cand, X[index], rtol=0, atol=0)
    assert single.reference(g).shape == (15, 18)
    # candidates=None scores the whole remaining bank
    whole = SituationBank(X, candidates=None)
    whole.commit(whole.offer(3), torch.tensor(True))
    _, left = whole.draw(g)
    assert sorted(left.tolist()) == [i for i in range(40) if i != 3]
    # R runs: one remaining bank and one generator per run, as R single banks
    seeds = (5, 6, 7)
    runs = SituationBank(X, runs=3, candidates=10, references=15)
    gens = [torch.Generator().manual_seed(s) for s in seeds]
    ref = runs.reference(gens)
    cand, index = runs.draw(gens)
    assert ref.shape == (3, 15, 18) and cand.shape == (3, 10, 18) and index.shape == (3, 10)
    for r, s in enumerate(seeds):
        g = torch.Generator().manual_seed(s)
        torch.testing.assert_close(ref[r], single.reference(g), rtol=0, atol=0)
        torch.testing.assert_close(index[r], single.draw(g)[1], rtol=0, atol=0)
    offer = runs.realise(index, torch.tensor([0, 1, 2]))
    assert offer.situation is None and offer.features.shape == (3, 18)
    assert offer.index.tolist() == [int(index[r, r]) for r in range(3)]
    runs.commit(offer, torch.tensor([True, False, True]))
    assert runs.available.shape == (3, 40) and int(runs.available.sum()) == 3 * 39
    for r in range(3):
        assert not bool(runs.available[r, offer.index[r]])
