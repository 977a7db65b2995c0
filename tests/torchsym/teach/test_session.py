"""The teaching session core: exact resume, answers counted once, stale answers refused."""

import dataclasses
import io
import json
import threading

import pytest
import torch

from tests.torchsym.fakes import noisy_builder
from torchsym.active import Learner, OracleTeacher, SituationBank, first_positive
from torchsym.errors import InputDataError
from torchsym.symbols import SYMBOLS, Symbol, symbol_spec
from torchsym.teach.records import SessionError, read_session
from torchsym.teach.session import (
    StaleQuestionError,
    TeachingConfig,
    TeachingSession,
    open_session,
    prepare,
)
from torchsym.teach.web import session_state

SMALL = {"pool": 150, "candidates": 30, "reference": 30, "test": 150}
FAST = {"iterations": 30, "warm_iterations": 20}


@pytest.fixture(scope="module")
def demo_setup():
    config = TeachingConfig(symbol="on", queries=4, **SMALL)
    return config, prepare(config)


def _fresh(setup):
    """The same bank with a new, unfitted symbol (a learner refits its symbol in place)."""
    return dataclasses.replace(setup, symbol=symbol_spec(setup.symbol.name).symbol(**FAST))


_OPEN: list[TeachingSession] = []


@pytest.fixture(autouse=True)
def _close_sessions():
    """Every session a test opens is closed after it (a test may stop half-way, as a kill)."""
    yield
    while _OPEN:
        _OPEN.pop().close()


def _opened(session):
    _OPEN.append(session)
    return session


def _start(setup, config, path, **kw):
    config, prev = open_session(path, config, resume=False)
    return _opened(TeachingSession(_fresh(setup), config, path, prev, **kw))


def _resume(setup, config, path):
    config, prev = open_session(path, config, resume=True)
    return _opened(TeachingSession(_fresh(setup), config, path, prev))


def _answer(session, answers):
    ids = []
    for a in answers:
        q = session.current_question()
        ids.append(q.id)
        session.answer(q.id, a)
    return ids


def test_resume_reproduces_the_model_and_the_next_question(demo_setup, tmp_path):
    config, setup = demo_setup
    cut = 2
    answers = ["yes", "skip", "no", "no", "yes"]  # 4 labels and one skip
    whole = _start(setup, config, tmp_path / "whole.jsonl")
    assert isinstance(whole.learner, Learner) and whole.robot_source is None
    whole_ids = _answer(whole, answers)
    assert whole.finished and whole.current_question() is None

    part = _start(setup, config, tmp_path / "part.jsonl")
    _answer(part, answers[:cut])
    part.close()  # or a kill: every answer is on disk already
    resumed = _resume(setup, config, tmp_path / "part.jsonl")
    assert resumed.current_question().id == whole_ids[cut]
    assert len(resumed.records) == cut
    _answer(resumed, answers[cut:])

    a, b = whole.learner, resumed.learner
    assert [int(r.index) for r in a.history] == [int(r.index) for r in b.history]
    torch.testing.assert_close(b.X, a.X, rtol=0, atol=0)
    torch.testing.assert_close(b.y, a.y, rtol=0, atol=0)
    X = setup.X_test
    torch.testing.assert_close(b.model.predict_proba(X), a.model.predict_proba(X))
    torch.testing.assert_close(
        torch.tensor([r for _, r in resumed.rates]), torch.tensor([r for _, r in whole.rates])
    )
    # and the question after that, too
    pa, pb = a.ask(), b.ask()
    assert int(pa.index) == int(pb.index)
    torch.testing.assert_close(pb.score, pa.score)


def test_demo_session_matches_the_learner_answered_by_the_oracle(demo_setup, tmp_path):
    config, setup = demo_setup
    session = _start(setup, config, tmp_path / "s.jsonl")
    oracle = OracleTeacher("on")
    s = _fresh(setup)
    bank = SituationBank(s.symbol.features(s.pool), s.pool, candidates=config.candidates)
    plain = Learner(s.symbol, "global", bank, seed=0, reference=s.reference)
    first_positive(plain, OracleTeacher("on"))
    for _ in range(config.queries):
        q = session.current_question()
        rec = plain.step(oracle)
        assert q.index == int(rec.index)
        torch.testing.assert_close(q.belief, float(rec.proposal.belief))
        torch.testing.assert_close(q.gain, float(rec.proposal.score))
        session.answer(q.id, "yes" if oracle.label(q.situation) else "no")
    torch.testing.assert_close(
        session.learner.model.predict_proba(setup.X_test), plain.model.predict_proba(setup.X_test)
    )


def test_answers_count_once_and_stale_answers_are_refused(demo_setup, tmp_path):
    config, setup = demo_setup
    session = _start(setup, config, tmp_path / "s.jsonl")
    q1 = session.current_question()
    assert session.answer(q1.id, "yes").counted
    again = session.answer(q1.id, "yes")  # a second tab, or a retried request
    assert not again.counted and again.record.question == 1
    with pytest.raises(StaleQuestionError, match=f"question {q1.id} is not the one on screen"):
        session.answer(q1.id, "no")
    with pytest.raises(StaleQuestionError):
        session.answer("q99-1", "yes")
    with pytest.raises(InputDataError, match="answer must be one of") as e:
        session.answer(session.current_question().id, "maybe")
    assert isinstance(e.value, ValueError)
    # two tabs answering the same question at once: exactly one counts
    q2 = session.current_question()
    results = []

    def tab(answer):
        try:
            results.append(session.answer(q2.id, answer).counted)
        except StaleQuestionError:
            results.append("refused")

    threads = [threading.Thread(target=tab, args=("no",)) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(map(str, results)) == ["False", "False", "False", "True"]
    recs = read_session(tmp_path / "s.jsonl").records
    assert [r.answer for r in recs] == ["yes", "no"] and len(session.records) == 2


def test_the_session_file_holds_what_the_issue_asks(demo_setup, tmp_path):
    config, setup = demo_setup
    times = iter(float(t) for t in range(100, 200))
    session = _start(
        setup,
        config,
        tmp_path / "s.jsonl",
        symbol_path=tmp_path / "on.pt",
        clock=lambda: next(times),
    )
    q = session.current_question()
    session.answer(q.id, "no")
    (rec,) = read_session(tmp_path / "s.jsonl", "on", "binary").records
    assert (rec.question, rec.phase, rec.index, rec.answer) == (1, "query", q.index, "no")
    assert rec.asked < rec.answered
    from scenegen.scene import Scene

    assert Scene.from_dict(rec.situation).names == q.situation.scene.names
    assert rec.args == q.situation.args
    torch.testing.assert_close(
        torch.tensor(rec.features, dtype=torch.float64), session.learner.source.X[q.index]
    )
    assert 0.0 < rec.belief < 1.0 and rec.gain == q.gain
    loaded = Symbol.load(tmp_path / "on.pt")
    torch.testing.assert_close(
        loaded.classifier.predict_proba(setup.X_test),
        session.learner.model.predict_proba(setup.X_test),
    )


def _without_oracle(monkeypatch, name):
    """The symbol as one only a person can teach (the registry's spec without an oracle)."""
    monkeypatch.setitem(SYMBOLS, name, dataclasses.replace(SYMBOLS[name], oracle=None))


def test_without_demo_the_teacher_gives_the_first_positive_too(tmp_path, monkeypatch):
    _without_oracle(monkeypatch, "on")  # adapted: was a monkeypatched scenegen ORACLES
    with pytest.raises(InputDataError, match="has no oracle, and demo mode needs one"):
        TeachingConfig(symbol="on", **SMALL)
    config = TeachingConfig(symbol="on", queries=2, demo=False, **SMALL)
    setup = prepare(config)
    assert setup.X_test is None
    answers = ["no", "skip", "yes", "no", "skip", "yes"]
    whole = _start(setup, config, tmp_path / "w.jsonl")
    phases = []
    for a in answers:
        q = whole.current_question()
        phases.append(q.phase)
        assert (q.belief is None) == (q.phase == "initial")
        whole.answer(q.id, a)
    assert phases == ["initial"] * 3 + ["query"] * 3 and whole.finished and not whole.rates
    # the initial phase's no is kept as a label; its skip left the pool unlabelled
    assert whole.learner.y.tolist() == [1.0, 0.0, 0.0, 1.0]
    part = _start(setup, config, tmp_path / "p.jsonl")
    _answer(part, answers[:2])
    part.close()
    resumed = _resume(setup, config, tmp_path / "p.jsonl")
    _answer(resumed, answers[2:])
    torch.testing.assert_close(resumed.learner.X, whole.learner.X, rtol=0, atol=0)
    X = whole.learner.source.X[:20]
    torch.testing.assert_close(
        resumed.learner.model.predict_proba(X), whole.learner.model.predict_proba(X)
    )


def test_a_session_that_does_not_replay_is_refused(demo_setup, tmp_path):
    config, setup = demo_setup
    path = tmp_path / "s.jsonl"
    session = _start(setup, config, path)
    _answer(session, ["yes", "no"])
    session.close()
    other = TeachingConfig(symbol="on", seed=1, **SMALL)
    with pytest.raises(SessionError, match="question 1: the learner asks about situation"):
        TeachingSession(prepare(other), other, path, read_session(path))
    with pytest.raises(SessionError, match="never overwritten"):
        open_session(path, config, resume=False)
    with pytest.raises(SessionError, match="--resume: no session file"):
        open_session(tmp_path / "none.jsonl", config, resume=True)


def test_the_config_is_keyword_only_and_checked():
    with pytest.raises(TypeError):
        TeachingConfig("on")  # type: ignore[misc]
    with pytest.raises(InputDataError, match="queries must be at least 1"):
        TeachingConfig(symbol="on", queries=0)
    with pytest.raises(KeyError, match="unknown symbol 'left_of'"):
        TeachingConfig(symbol="left_of")
    with pytest.raises(ValueError, match="unknown strategy"):
        TeachingConfig(symbol="on", strategy="clever")  # type: ignore[arg-type]
    c = TeachingConfig(symbol="close", seed=4, robot=True)
    assert c.features == "binary"
    assert TeachingConfig.from_header(c.header(), queries=7) == dataclasses.replace(c, queries=7)


# ------------------------------------------------------------------------------ the robot
ROBOT = {"pool": 60, "candidates": 10, "reference": 30, "test": 150}


class CountingBuilder:
    """A fake robot: the built scene jitters the target by the noise generator, and so does
    what it senses (no planner runs); counts its builds."""

    def __init__(self):
        self.calls = 0

    def __call__(self, robot, scene, target, noise=None, rng=None):
        self.calls += 1
        result = noisy_builder(robot, scene, target, noise, rng)
        result.operations = [1, 2]
        return result


@pytest.fixture(scope="module")
def robot_setup():
    config = TeachingConfig(symbol="close", queries=3, robot=True, **ROBOT)
    return config, prepare(config)


def _robot(setup, config, path, resume=False, builder=None):
    config, prev = open_session(path, config, resume=resume)
    return _opened(
        TeachingSession(
            _fresh(setup), config, path, prev, robot=object(), builder=builder or CountingBuilder()
        )
    )


def test_a_robot_session_asks_about_built_scenes_and_resumes_exactly(robot_setup, tmp_path):
    from torchsym.teach.terminal import ask

    config, setup = robot_setup
    answers = ["yes", "skip", "no", "yes"]  # 3 labels and a skip
    whole = _robot(setup, config, tmp_path / "whole.jsonl")
    q = whole.current_question()
    assert q.build is not None and q.situation is q.build.built and q.phase == "query"
    assert q.proposal is not None and q.proposal.build is q.build
    out = io.StringIO()
    assert ask(whole, q, read=lambda _: "y", out=out, pictures=False) == "yes"
    assert "the robot built this in 2 operations (1 failed" in out.getvalue()
    state = session_state(whole)
    assert state["robot"] and state["question"]["build"]["operations"] == 2
    whole_qs = []
    for a in answers:
        q = whole.current_question()
        whole_qs.append(q)
        whole.answer(q.id, a)
    assert whole.finished and whole.labels_given == 3 and len(whole.rates) == 4
    recs = read_session(tmp_path / "whole.jsonl", "close", "binary").records
    assert [r.answer for r in recs] == answers
    for r, q in zip(recs, whole_qs, strict=True):
        assert r.build is not None and r.build.operations == 2 and r.build.failed_operations == 1
        assert r.situation == q.build.built.scene.to_dict()  # the person labelled the built scene
        assert r.build.sensed == q.build.sensed.scene.to_dict()
        assert r.build.planned == q.build.planned.scene.to_dict()
        assert r.build.planned != r.situation and r.build.feature_error > 0
        torch.testing.assert_close(
            torch.tensor(r.features, dtype=torch.float64), q.offer.features, rtol=0, atol=0
        )
        torch.testing.assert_close(r.belief, q.belief)
        assert r.gain == q.gain and r.asked <= r.answered
    # the learner learned the sensed features of the labelled builds (the skip: nothing)
    sensed = [q.offer.features for q, a in zip(whole_qs, answers, strict=True) if a != "skip"]
    torch.testing.assert_close(whole.learner.X[1:], torch.stack(sensed), rtol=0, atol=0)
    assert whole.learner.y.tolist() == [1.0, 1.0, 0.0, 1.0]

    part = _robot(setup, config, tmp_path / "part.jsonl")
    _answer(part, answers[:2])  # a yes and a skip
    part.close()
    builder = CountingBuilder()
    resumed = _robot(setup, config, tmp_path / "part.jsonl", resume=True, builder=builder)
    assert builder.calls == 1  # only the question on screen was built: the rest replayed
    q3 = resumed.current_question()
    assert q3.number == 3 and q3.id == whole_qs[2].id
    assert q3.situation.scene.to_dict() == whole_qs[2].situation.scene.to_dict()
    torch.testing.assert_close(q3.offer.features, whole_qs[2].offer.features, rtol=0, atol=0)
    _answer(resumed, answers[2:])
    a, b = whole.learner, resumed.learner
    torch.testing.assert_close(b.X, a.X, rtol=0, atol=0)
    torch.testing.assert_close(
        b.model.predict_proba(setup.X_test), a.model.predict_proba(setup.X_test)
    )
    sa, sb = whole.robot_source, resumed.robot_source
    assert sb.scene.to_dict() == sa.scene.to_dict()
    assert sb.rng.bit_generator.state == sa.rng.bit_generator.state


def test_a_robot_session_that_does_not_replay_is_refused(robot_setup, tmp_path):
    config, setup = robot_setup
    path = tmp_path / "s.jsonl"
    session = _robot(setup, config, path)
    _answer(session, ["no", "yes"])
    session.close()
    lines = path.read_text().splitlines()
    rec = json.loads(lines[2])
    rec["features"][0] += 0.01
    bad = tmp_path / "bad.jsonl"
    bad.write_text("\n".join([*lines[:2], json.dumps(rec)]) + "\n")
    with pytest.raises(SessionError, match="line 3, question 2: the recorded features differ"):
        _robot(setup, config, bad, resume=True)
    other = TeachingConfig(symbol="close", queries=3, robot=True, seed=1, **ROBOT)
    with pytest.raises(SessionError, match=r"line 2, question 1: .*cannot be replayed"):
        TeachingSession(
            _fresh(prepare(other)), other, path, read_session(path), robot=object(),
            builder=CountingBuilder(),
        )  # fmt: skip


def test_a_robot_session_without_demo_starts_from_the_teachers_yes(tmp_path):
    config = TeachingConfig(symbol="close", queries=2, robot=True, demo=False, **ROBOT)
    setup = prepare(config)
    answers = ["no", "skip", "yes", "no", "yes"]
    whole = _robot(setup, config, tmp_path / "w.jsonl")
    phases = []
    for a in answers:
        q = whole.current_question()
        phases.append((q.phase, q.build is not None))
        whole.answer(q.id, a)
    assert phases == [("initial", False)] * 3 + [("query", True)] * 2 and whole.finished
    # the yes is the table the robot starts from; the initial no is a label too
    assert whole.learner.y.tolist() == [1.0, 0.0, 0.0, 1.0] and not whole.rates
    part = _robot(setup, config, tmp_path / "p.jsonl")
    _answer(part, answers[:4])
    part.close()
    resumed = _robot(setup, config, tmp_path / "p.jsonl", resume=True)
    _answer(resumed, answers[4:])
    torch.testing.assert_close(resumed.learner.X, whole.learner.X, rtol=0, atol=0)
    X = setup.symbol.features(setup.pool[:20])
    torch.testing.assert_close(
        resumed.learner.model.predict_proba(X), whole.learner.model.predict_proba(X)
    )


def test_a_failed_build_keeps_the_answers_and_resume_retries(robot_setup, tmp_path):
    config, setup = robot_setup
    good = CountingBuilder()

    def fails_second(*args, **kwargs):
        if good.calls == 1:
            raise RuntimeError("planner crashed")
        return good(*args, **kwargs)

    path = tmp_path / "s.jsonl"
    session = _robot(setup, config, path, builder=fails_second)
    out = session.answer(session.current_question().id, "yes")
    assert out.next is None and "build the next situation" in session.finished_reason
    session.close()
    assert [r.answer for r in read_session(path).records] == ["yes"]
    resumed = _robot(setup, config, path, resume=True)
    assert resumed.current_question().number == 2 and not resumed.finished


def test_an_answer_the_learner_cannot_take_is_on_disk_once_and_resume_retries(
    demo_setup, tmp_path, monkeypatch
):
    config, setup = demo_setup
    path = tmp_path / "s.jsonl"
    session = _start(setup, config, path)
    q = session.current_question()
    model = type(session.learner.model)
    fit = model.fit

    def failing(self, X, y):
        raise RuntimeError("the optimiser diverged")

    monkeypatch.setattr(model, "fit", failing)
    out = session.answer(q.id, "no")
    assert out.counted and out.next is None and session.finished
    assert "resume with --resume" in session.finished_reason
    # a retry of the same answer is acknowledged, not written again
    assert not session.answer(q.id, "no").counted
    session.close()
    assert [r.answer for r in read_session(path).records] == ["no"]
    monkeypatch.setattr(model, "fit", fit)
    resumed = _resume(setup, config, path)
    assert resumed.current_question().number == 2 and resumed.learner.labels == 2


# ------------------------------------------------------------------------------ undo
def test_undo_asks_again_and_equals_a_session_without_the_answer(demo_setup, tmp_path):
    config, setup = demo_setup
    path = tmp_path / "s.jsonl"
    session = _start(setup, config, path)
    with pytest.raises(StaleQuestionError, match="no answer to take back"):
        session.undo()
    first, second = _answer(session, ["yes", "no"])
    with pytest.raises(StaleQuestionError, match="not the last one answered"):
        session.undo(first)
    back = session.undo(second)
    assert back.id == second and session.current_question().id == second
    assert len(session.records) == 1 and session.labels_given == 1
    _answer(session, ["yes", "no"])  # a different answer this time, then one more

    # the same answers without the mistake, in a session of their own
    clean = _start(setup, config, tmp_path / "clean.jsonl")
    assert _answer(clean, ["yes", "yes", "no"])[1] == second
    a, b = clean.learner, session.learner
    torch.testing.assert_close(b.X, a.X, rtol=0, atol=0)
    torch.testing.assert_close(b.y, a.y, rtol=0, atol=0)
    torch.testing.assert_close(
        b.model.predict_proba(setup.X_test), a.model.predict_proba(setup.X_test)
    )
    assert session.current_question().id == clean.current_question().id
    assert [r for _, r in session.rates] == [r for _, r in clean.rates][: len(session.rates)]

    # on disk: an undo line appended, never an edit; read and resumed as the answers standing
    lines = path.read_text().splitlines()
    assert json.loads(lines[3])["undo"] == 2 and len(lines) == 6
    f = read_session(path)
    assert [r.answer for r in f.records] == ["yes", "yes", "no"] and f.undone == 1
    session.close()
    resumed = _resume(setup, config, path)
    assert resumed.current_question().id == clean.current_question().id
    torch.testing.assert_close(
        resumed.learner.model.predict_proba(setup.X_test), a.model.predict_proba(setup.X_test)
    )


def test_a_finished_session_can_take_its_last_answer_back(demo_setup, tmp_path):
    config, setup = demo_setup
    session = _start(setup, config, tmp_path / "s.jsonl")
    ids = _answer(session, ["yes", "no", "no", "yes"])
    assert session.finished
    assert session.undo().id == ids[-1] and not session.finished
    assert session.labels_given == config.queries - 1


def test_a_bad_undo_line_is_refused_naming_the_line(demo_setup, tmp_path):
    config, setup = demo_setup
    path = tmp_path / "s.jsonl"
    session = _start(setup, config, path)
    _answer(session, ["yes", "no"])
    session.close()
    text = path.read_text()
    path.write_text(text + '{"undo": 1, "at": 0}\n' + text.splitlines()[-1] + "\n")
    with pytest.raises(SessionError, match=r"line 4: undo of question 1, but the last answer"):
        read_session(path)


def test_undo_in_a_robot_session_keeps_the_built_scene(robot_setup, tmp_path):
    config, setup = robot_setup
    builder = CountingBuilder()
    session = _robot(setup, config, tmp_path / "s.jsonl", builder=builder)
    _answer(session, ["yes"])
    built = builder.calls
    q = session.current_question()
    session.answer(q.id, "no")
    back = session.undo()
    assert builder.calls == built + 1  # the next build was made, the re-asked one was not rebuilt
    assert back.id == q.id
    assert back.situation.scene.to_dict() == q.situation.scene.to_dict()
    torch.testing.assert_close(back.offer.features, q.offer.features, rtol=0, atol=0)
