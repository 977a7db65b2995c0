"""Device and dtype follow the tensors: the learner, the criterion and the planner, on CPU and CUDA.

Each test runs once per device: ``cpu`` everywhere, ``cuda`` only where a CUDA device exists
(skipped with the reason otherwise). The CUDA results are compared with the CPU ones.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch.testing import assert_close

from torchsym.acquisition import GlobalEntropyReduction, LocalEntropy
from torchsym.active import Learner, SituationBank
from torchsym.models import GPSymbolClassifier
from torchsym.symbols import Symbol, symbol_spec

DEVICES = [
    "cpu",
    pytest.param(
        "cuda",
        marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here"),
    ),
]


def _problem(n=30, d=3, batch=(), seed=0, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    X = torch.randn(*batch, n, d, generator=g, dtype=dtype)
    y = (X[..., 0] - 0.5 * X[..., 1] > 0).to(dtype)
    return X, y


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("n", [20, 70])  # 70 > max_inducing = 32 below: a greedy subset
def test_classifier_follows_the_inputs(device, dtype, n):
    X, y = _problem(n=n, batch=(3,), dtype=dtype)
    Xt, _ = _problem(n=40, seed=1, dtype=dtype)
    clf = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0, max_inducing=32)
    clf.fit(X.to(device), y.to(device))
    p = clf.predict_proba(Xt.to(device))
    mean, var = clf.marginals(Xt.to(device))
    cov = clf.cross_covariance(Xt[:5].to(device), Xt.to(device))
    for t in (p, mean, var, cov):
        assert t.device.type == device and t.dtype == dtype
    assert clf.last_fit.converged
    ref = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0, max_inducing=32).fit(X, y)
    atol = 1e-3 if dtype == torch.float32 else 1e-7
    assert_close(p.cpu(), ref.predict_proba(Xt), atol=atol, rtol=0)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_criteria_follow_the_model(device, dtype):
    X, y = _problem(n=15, batch=(2,), dtype=dtype)
    cand, _ = _problem(n=50, batch=(2,), seed=2, dtype=dtype)
    ref, _ = _problem(n=30, batch=(2,), seed=3, dtype=dtype)
    scores = {}
    for dev in ("cpu", device):
        clf = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0).fit(X.to(dev), y.to(dev))
        g = GlobalEntropyReduction(clf, ref.to(dev))(cand.to(dev))
        loc = LocalEntropy(clf)(cand.to(dev))
        assert g.device.type == loc.device.type == dev
        assert g.dtype == loc.dtype == dtype and g.shape == loc.shape == (2, 50)
        scores[dev] = (g.cpu(), loc.cpu())
    atol = 1e-4 if dtype == torch.float32 else 1e-9
    for a, b in zip(scores["cpu"], scores[device], strict=True):
        assert_close(b, a, atol=atol, rtol=0)


@pytest.mark.parametrize("device", DEVICES)
def test_the_learner_runs_where_its_bank_lies(device):
    """A batched learner over a bank on the device asks and refits there, as on the CPU."""
    X, y = _problem(n=300, d=4, seed=4)
    choices = {}
    for dev in ("cpu", device):
        bank = SituationBank(X.to(dev), runs=3, candidates=40, references=40)
        model = GPSymbolClassifier(lengthscale=1.0, outputscale=4.0)
        sym = Symbol("upright", 1, symbol_spec("upright").feature_map(), model)
        learner = Learner(sym, "global", bank, seed=7)
        first = bank.first_positive_index(learner.generator, y.to(dev))
        learner.tell(learner.show(bank.offer(first)), y.to(dev)[first])
        picks = []
        for _ in range(4):
            p = learner.ask()
            picks.append(p.index.cpu().tolist())
            learner.tell(p, y.to(dev)[p.index])
        assert model.train_X.device.type == dev
        choices[dev] = picks
    assert choices[device] == choices["cpu"]


@pytest.mark.parametrize("device", DEVICES)
def test_the_planner_plans_on_the_robots_device(device):
    from kinematics.planning import PlannerConfig, plan_pick_place
    from kinematics.robot import Robot
    from scenegen.poses import pose_matrix
    from scenegen.scene import Scene, SceneObject
    from scenegen.shapes import Ball, Box

    scene = Scene(
        (
            SceneObject("b1", Box((0.05, 0.04, 0.06)), np.array([0.15, 0.0, 0.03])),
            SceneObject("s1", Ball(0.03), np.array([-0.25, 0.2, 0.03])),
        )
    )
    target = pose_matrix(scene["b1"].moved(np.array([-0.1, 0.1, 0.03])))
    robot = Robot.default(device=device)
    plan = plan_pick_place(robot, scene, "b1", target, config=PlannerConfig(seeds=8))
    assert plan.success, plan.reason
    assert plan.reach.device.type == device and plan.reach.dtype == torch.float64
