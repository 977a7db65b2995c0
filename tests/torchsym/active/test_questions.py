"""Several questions per built scene: the scene's questions, the build choice, tell_many."""

import pytest
import torch
from torch.testing import assert_close

from scenegen.samplers import sample_scene, scene_rng
from scenegen.samplers.common import fresh_objects
from torchsym.acquisition.joint import greedy_question_set, question_moments
from torchsym.active import Learner, SituationBank
from torchsym.active.questions import (
    QuestionsPerBuild,
    parse_questions_per_build,
    scene_questions,
    stack_questions,
)
from torchsym.errors import InputDataError, ProtocolError
from torchsym.symbols import symbol_data, symbol_spec

FAST = {"iterations": 30, "warm_iterations": 20}


@pytest.fixture(scope="module")
def close_data():
    return symbol_data("close", 200, 50, seed=4)


@pytest.fixture(scope="module")
def scenes():
    out = []
    for i in range(5):
        rng = scene_rng(3, "close-questions-test", i)
        k = 4 + i % 2
        objs = fresh_objects(rng, ["box"] + ["ball"] * (k - 1))
        out.append(sample_scene("close", rng, objects=objs))
    return out


def _learner(data):
    symbol = symbol_spec("close").symbol(**FAST)
    bank = SituationBank(data.X_bank, candidates=None, references=30)
    learner = Learner(symbol, "global", bank, seed=0)
    first = bank.first_positive_index(learner.generator, data.y_bank)
    learner.tell(learner.show(bank.offer(first)), data.y_bank[first])
    return learner


def test_a_scene_asks_about_every_ordered_pair(scenes):
    sym = symbol_spec("close").symbol()
    q = scene_questions(sym, scenes[0])
    n = len(scenes[0].objects)
    assert len(q.args) == n * (n - 1) and q.features.shape == (n * (n - 1), 18)
    assert_close(q.features[3], sym.features([q.situation(3)])[0])


def test_stacking_pads_and_masks(scenes):
    sym = symbol_spec("close").symbol()
    qs = [scene_questions(sym, s) for s in scenes[:2]]  # 4 and 5 objects: 12 and 20
    X, mask = stack_questions(qs)
    assert X.shape == (2, 20, 18) and mask.sum(-1).tolist() == [12, 20]
    assert_close(X[0, :12], qs[0].features)


def test_the_build_is_the_scene_with_the_best_set(close_data, scenes):
    learner = _learner(close_data)
    sym = learner.symbol
    qs = [scene_questions(sym, s) for s in scenes]
    qpb = QuestionsPerBuild(learner, 3)
    c = qpb.ask(qs)
    assert len(c.questions) == 3 and len(set(c.questions)) == 3
    for i, q in enumerate(qs):  # each scene alone gives its own set's value
        alone = greedy_question_set(question_moments(learner.model, q.features, learner.X_ref), 3)
        assert_close(c.totals[i], alone.total, rtol=1e-6, atol=1e-9)
    assert c.scene == int(c.totals.argmax())
    n = learner.labels
    labels = torch.tensor([True, False, False])
    qpb.tell(qs, c, labels)
    assert learner.labels == n + 3
    assert_close(learner.X[-3:], qs[c.scene].features[list(c.questions)])
    assert learner.y[-3:].tolist() == [1.0, 0.0, 0.0]


def test_all_asks_every_question_of_the_chosen_scene(close_data, scenes):
    learner = _learner(close_data)
    qs = [scene_questions(learner.symbol, s) for s in scenes]
    c = QuestionsPerBuild(learner, None).ask(qs)
    assert sorted(c.questions) == list(range(len(qs[c.scene].args)))


def test_tell_many_refuses_while_a_proposal_waits_and_bad_shapes(close_data):
    learner = _learner(close_data)
    p = learner.ask()
    with pytest.raises(ProtocolError):
        learner.tell_many(close_data.X_bank[:2], torch.tensor([True, False]))
    learner.skip(p)
    with pytest.raises(InputDataError):
        learner.tell_many(close_data.X_bank[:2], torch.tensor([True]))
    n = learner.labels
    learner.tell_many(close_data.X_bank[:2], torch.tensor([True, False]))
    assert learner.labels == n + 2


@pytest.mark.parametrize("text, want", [("all", None), (None, None), ("2", 2), (5, 5)])
def test_parse(text, want):
    assert parse_questions_per_build(text) == want


@pytest.mark.parametrize("bad", ["0", "x", -1])
def test_parse_refuses(bad):
    with pytest.raises(InputDataError):
        parse_questions_per_build(bad)
