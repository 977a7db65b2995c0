"""The one learner: ask / tell / skip, a first positive by tell, and R runs as a batch."""

import pytest
import torch

from tests.torchsym.active.lockstep import assert_lockstep
from torchsym.active import (
    Learner,
    NoPositiveError,
    OracleTeacher,
    SituationBank,
    classification_rate,
    first_positive,
)
from torchsym.errors import InputDataError, NotFittedError, TorchsymError, UnknownStrategyError
from torchsym.symbols import Symbol, symbol_data, symbol_spec

FAST = {"iterations": 30, "warm_iterations": 20}


@pytest.fixture(scope="module")
def close_data():
    return symbol_data("close", 300, 200, seed=4)


def _symbol(name="close"):
    return symbol_spec(name).symbol(**FAST)


def _single(data, strategy, seed, candidates=20, references=25):
    """One run as a plain single learner: seed ``seed``, bank labels as the teacher."""
    symbol = _symbol(data.symbol)
    bank = SituationBank(data.X_bank, candidates=candidates, references=references)
    learner = Learner(symbol, strategy, bank, seed=seed)
    first = bank.first_positive_index(learner.generator, data.y_bank)
    learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    return learner


@pytest.mark.parametrize("strategy", ["random", "local", "global"])
def test_a_batch_of_runs_makes_the_choices_of_single_learners_with_the_same_seeds(
    close_data, strategy
):
    runs, queries, seed = 3, 5, 11
    symbol = _symbol()
    bank = SituationBank(close_data.X_bank, runs=runs, candidates=20, references=25)
    batched = Learner(symbol, strategy, bank, seed=seed)
    first = bank.first_positive_index(batched.generator, close_data.y_bank)
    batched.tell(batched.show(bank.offer(first)), close_data.y_bank[first])
    singles = [_single(close_data, strategy, seed + r) for r in range(runs)]
    assert first.tolist() == [int(s.history[0].index) for s in singles]
    assert_lockstep(batched, singles, close_data.y_bank, queries)
    rates = classification_rate(batched.model, close_data.X_test, close_data.y_test)
    single_rates = torch.stack(
        [classification_rate(s.model, close_data.X_test, close_data.y_test) for s in singles]
    )
    torch.testing.assert_close(rates, single_rates, rtol=0, atol=1e-12)
    for r, s in enumerate(singles):
        torch.testing.assert_close(batched.X[r], s.X, rtol=0, atol=0)


def test_the_constructor_fits_nothing(close_data):
    symbol = _symbol()
    bank = SituationBank(close_data.X_bank, candidates=10)
    learner = Learner(symbol, "local", bank, seed=0)
    assert not symbol.classifier.fitted and learner.labels == 0
    with pytest.raises(NotFittedError, match="no label yet"):
        learner.ask()


def test_ask_tell_skip_protocol(close_data):
    learner = _single(close_data, "global", seed=1)
    p = learner.ask()
    with pytest.raises(TorchsymError, match="has not been answered"):
        learner.ask()
    with pytest.raises(InputDataError, match="label has shape"):
        learner.tell(p, torch.tensor([True, False]))
    learner.skip(p)
    assert not bool(learner.source.available[p.index])
    with pytest.raises(TorchsymError, match="not the one asked last"):
        learner.tell(p, True)
    q = learner.ask()
    assert int(q.index) != int(p.index)
    rec = learner.tell(q, False)
    assert rec.proposal is q and learner.labels == 2 and learner.y.tolist() == [1.0, 0.0]
    # the belief was the model's before the answer, the score the acquisition value
    assert 0.0 <= float(q.belief) <= 1.0 and float(q.score) >= 0.0


def test_step_is_ask_label_tell(close_data):
    teacher = OracleTeacher("close")
    from scenegen.samplers import sample_scenes
    from torchsym.symbols import situations

    pool = situations(sample_scenes("close", 120, seed=3))

    def make():
        sym = _symbol()
        bank = SituationBank(sym.features(pool), pool, candidates=15)
        learner = Learner(sym, "local", bank, seed=5)
        first_positive(learner, teacher)
        return learner

    a, b = make(), make()
    recs = a.run(teacher, 3)
    for rec in recs:
        p = b.ask()
        assert int(p.index) == int(rec.index)
        b.tell(p, teacher.label(p.situation))
    torch.testing.assert_close(a.X, b.X, rtol=0, atol=0)
    assert [bool(r.label) for r in recs] == [bool(r.label) for r in b.history[1:]]


def test_first_positive_skips_the_noes_without_learning_them(close_data):
    from scenegen.samplers import sample_scenes
    from torchsym.symbols import situations

    pool = situations(sample_scenes("close", 60, seed=8))
    sym = _symbol()
    bank = SituationBank(sym.features(pool), pool, candidates=10)
    learner = Learner(sym, "random", bank, seed=0)
    rec = first_positive(learner, OracleTeacher("close"))
    assert bool(rec.label) and learner.labels == 1
    assert int(bank.available.sum()) == len(pool) - 1

    class No:
        def label(self, situation):
            return False

    other = Learner(_symbol(), "random", SituationBank(sym.features(pool), pool), seed=0)
    with pytest.raises(NoPositiveError, match="said no to all 60"):
        first_positive(other, No())


def test_bad_arguments_raise_the_package_errors(close_data):
    bank = SituationBank(close_data.X_bank)
    with pytest.raises(UnknownStrategyError, match="unknown strategy"):
        Learner(_symbol(), "best", bank)
    with pytest.raises(InputDataError, match="2 seeds for 3 runs"):
        Learner(_symbol(), "local", SituationBank(close_data.X_bank, runs=3), seed=[1, 2])
    with pytest.raises(InputDataError, match="N x d"):
        SituationBank(close_data.X_bank[0])


def test_symbol_and_strategy_errors_are_one_family():
    from torchsym.errors import UnknownSymbolError

    with pytest.raises(UnknownSymbolError) as e:
        symbol_spec("left_of")
    assert isinstance(e.value, KeyError) and "registered" in str(e.value)


# ------------------------------------------------------------ ported from test_learning.py
def _upright_learner(pool, seed):
    from torchsym.models.gp_classifier import GPSymbolClassifier
    from torchsym.symbols import feature_map

    fmap = feature_map("unary")
    sym = Symbol("upright", 1, fmap, GPSymbolClassifier(iterations=60))
    learner = Learner(sym, "local", SituationBank(fmap(pool), pool), seed=seed)
    return learner


def test_a_learner_over_a_bank_is_reproducible():
    from scenegen.samplers import sample_scenes
    from torchsym.symbols import situations

    pool = situations(sample_scenes("close", 300, seed=1))
    teacher = OracleTeacher("close")
    runs = []
    for _ in range(2):
        sym = _symbol()
        learner = Learner(sym, "local", SituationBank(sym.features(pool), pool), seed=5)
        first_positive(learner, teacher)
        runs.append([int(r.index) for r in learner.run(teacher, 4)])
    assert runs[0] == runs[1]


def test_active_learning_learns_upright():
    from scenegen.samplers import sample_scenes
    from torchsym.symbols import labelled, situations

    pool = situations(sample_scenes("upright", 400, seed=1))
    X, y = labelled("upright", 400, seed=2)
    teacher = OracleTeacher("upright")
    learner = _upright_learner(pool, seed=0)
    first_positive(learner, teacher)
    before = float(classification_rate(learner.model, X, y))
    learner.run(teacher, 15)
    after = float(classification_rate(learner.model, X, y))
    assert after > 0.8 and after > before, (before, after)


def test_a_failed_fit_leaves_the_learner_as_it_was_and_the_answer_can_be_told_again(
    close_data, monkeypatch
):
    learner = _single(close_data, "local", seed=3)
    p = learner.ask()
    before = (learner.labels, len(learner.history), int(learner.source.available.sum()))
    fit = type(learner.model).fit

    def failing(self, X, y):
        raise RuntimeError("the optimiser diverged")

    monkeypatch.setattr(type(learner.model), "fit", failing)
    with pytest.raises(RuntimeError, match="diverged"):
        learner.tell(p, True)
    assert (learner.labels, len(learner.history), int(learner.source.available.sum())) == before
    assert learner.pending is p
    monkeypatch.setattr(type(learner.model), "fit", fit)
    learner.tell(p, True)
    assert learner.labels == before[0] + 1 and learner.pending is None


def test_a_taken_situation_cannot_be_shown_again(close_data):
    learner = _single(close_data, "random", seed=2)
    taken = int(learner.history[0].index)
    with pytest.raises(InputDataError, match="already asked about"):
        learner.show(learner.source.offer(taken))
    assert learner.pending is None
    learner.ask()  # the learner is not stuck


def test_step_on_a_batch_refuses_before_asking(close_data):
    bank = SituationBank(close_data.X_bank, runs=2, candidates=10, references=10)
    learner = Learner(_symbol(), "local", bank, seed=0)
    first = bank.first_positive_index(learner.generator, close_data.y_bank)
    learner.tell(learner.show(bank.offer(first)), close_data.y_bank[first])
    with pytest.raises(InputDataError, match="batch of runs"):
        learner.step(OracleTeacher("close"))
    assert learner.pending is None


def test_global_without_references_fails_at_construction(close_data):
    class NoReferences(SituationBank):
        def reference(self, generator, needed=True):
            return None

    with pytest.raises(InputDataError, match="'global' needs references"):
        Learner(_symbol(), "global", NoReferences(close_data.X_bank), seed=0)


# ------------------------------------------------------------------ the stopping rule
def test_the_estimated_rate_is_the_expected_accuracy_over_the_references(close_data):
    learner = _single(close_data, "global", seed=3)
    for _ in range(3):
        p = learner.ask()
        learner.tell(p, close_data.y_bank[int(p.index)])
    est = learner.estimated_rate()
    p_ref = learner.model.predict_proba(learner.X_ref)
    brute = torch.tensor([max(float(v), 1.0 - float(v)) for v in p_ref], dtype=est.dtype)
    torch.testing.assert_close(est, brute.mean())
    assert 0.5 <= float(est) <= 1.0
    fresh = Learner(_symbol(), "global", SituationBank(close_data.X_bank, references=25))
    with pytest.raises(NotFittedError, match="no label yet"):
        fresh.estimated_rate()


def test_run_stops_once_the_best_question_is_not_worth_asking():
    teacher = OracleTeacher("close")
    from scenegen.samplers import sample_scenes
    from torchsym.symbols import situations

    pool = situations(sample_scenes("close", 120, seed=3))

    def make():
        sym = _symbol()
        learner = Learner(sym, "global", SituationBank(sym.features(pool), pool, candidates=15))
        first_positive(learner, teacher)
        return learner

    everything = make().run(teacher, 4, stop_when_gain_below=0.0)  # every gain is above 0
    assert len(everything) == 4
    nothing = make()
    assert nothing.run(teacher, 4, stop_when_gain_below=10.0) == []  # no question gains 10 nats
    assert nothing.pending is None and nothing.labels == 1  # the last proposal was let go
    # the same seeds ask the same questions: it stops at the first one gaining less
    gains = [float(r.proposal.score) for r in everything]
    threshold = sorted(gains)[1] + 1e-12
    stopped = make().run(teacher, 4, stop_when_gain_below=threshold)
    expected = next(i for i, g in enumerate(gains) if g < threshold)
    assert [float(r.proposal.score) for r in stopped] == gains[:expected]
