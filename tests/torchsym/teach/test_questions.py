"""A session's questions: readable object names, the question in words, text and pictures."""

import math

import numpy as np
import pytest
import torch

from scenegen import Ball, Box, Scene, SceneObject
from scenegen.samplers import sample_scenes
from torchsym.active import Build, Offer
from torchsym.symbols import feature_map, situations
from torchsym.teach.questions import (
    VIEWS,
    Question,
    describe_situation,
    object_labels,
    render_question,
)


@pytest.fixture(scope="module")
def sit():
    return situations(sample_scenes("on", 1, seed=0))[0]


def _question(sit, build=None, number=1):
    offer = Offer(index=torch.tensor(0), situation=sit, features=feature_map("binary")([sit])[0])
    if build is not None:
        offer = Offer(index=offer.index, situation=sit, features=offer.features, build=build)
    return Question(
        id=f"q{number}-0", number=number, phase="query", index=0, situation=sit, symbol="on",
        belief=0.5, gain=0.1, asked=0.0, offer=offer,
    )  # fmt: skip


def test_questions_in_words(sit):
    labels = object_labels(sit.scene)
    assert len(set(labels.values())) == len(labels)
    assert all(v.split()[0] in ("ball", "box", "cylinder", "tray") for v in labels.values())
    q = _question(sit)
    a, b = (labels[n] for n in sit.args)
    assert q.names == (a, b)
    assert q.text == f"Is on({a}, {b}) true here?"
    assert q.build is None and q.build_text is None and q.proposal is None
    with pytest.raises(TypeError):  # keyword-only
        Question("q1-0", 1, "query", 0, sit, "on", 0.5, 0.1, 0.0)  # type: ignore[misc]


def test_object_labels_number_per_kind():
    def ball(name, x):
        return SceneObject(name, Ball(0.03), np.array([x, 0.0, 0.03]))

    box = SceneObject("b7", Box((0.06, 0.06, 0.06)), np.array([0.3, 0.3, 0.03]))
    named = Scene((ball("s2", 0.0), ball("s5", 0.2), box))
    assert object_labels(named) == {"s2": "ball 2", "s5": "ball 5", "b7": "box 7"}
    clash = Scene((ball("s1", 0.0), ball("x1", 0.2), ball("ball", -0.2)))
    assert object_labels(clash) == {"s1": "ball 1", "x1": "ball 2", "ball": "ball 3"}


def test_describe_situation_marks_the_arguments(sit):
    lines = describe_situation(sit)
    labels = object_labels(sit.scene)
    assert len(lines) == len(sit.scene.objects)
    for line, o in zip(lines, sit.scene.objects, strict=True):
        assert line.startswith("*" if o.name in sit.args else " ")
        assert labels[o.name] in line and f"({o.name}" in line and " cm" in line


def test_a_built_question_says_how_it_was_built(sit):
    build = Build(
        planned=sit, built=sit, sensed=sit, feature_error=0.125, operations=3,
        failed_operations=1, seconds=2.5, rng_state={},
    )  # fmt: skip
    q = _question(sit, build)
    assert q.build is build
    assert q.build_text == (
        "the robot built this in 3 operations (1 failed, 2.5 s); what it sensed is 0.125 "
        "(feature distance) from what it planned"
    )


def test_render_question_draws_each_view_once(sit, tmp_path):
    q = _question(sit, number=3)
    paths = render_question(q, tmp_path / "pics")
    assert [p.name for p in paths] == [f"q0003-{name}.png" for name, _, _ in VIEWS]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    mtimes = [p.stat().st_mtime_ns for p in paths]
    assert render_question(q, tmp_path / "pics") == paths
    assert [p.stat().st_mtime_ns for p in paths] == mtimes  # rendered once
    assert all(-90 <= e <= 90 and math.isfinite(a) for _, e, a in VIEWS)
