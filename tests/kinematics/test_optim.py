"""Tests of kinematics.optim: the batched optimisers on a problem with a closed-form minimum."""

from __future__ import annotations

import torch

from kinematics.optim import adam, lbfgs
from kinematics.planning import PlannerConfig

F64 = torch.float64


def test_optimisers_solve_a_batched_quadratic() -> None:
    """Both optimisers find the minimum of sum (x - c_b)^2 (inside the bounds) of every seed,
    and a batch gives the results of the seeds one at a time."""
    centre = torch.tensor([[0.3, -0.2, 0.1], [1.5, 0.0, -0.4], [-0.7, 0.2, 0.9]], dtype=F64)
    x0 = torch.zeros(3, 3, dtype=F64)

    def make(idx: torch.Tensor):
        return lambda xs: (xs[0] - centre[idx]).square().sum(-1)

    def project(xs: list[torch.Tensor]) -> list[torch.Tensor]:
        return [xs[0].clamp(-1.0, 1.0)]

    expect = centre.clamp(-1.0, 1.0)
    cfg = PlannerConfig(rel_tol=1e-6, patience=3)
    (x,), _, _ = lbfgs([x0], make, project, cfg, 50, 0.1)
    torch.testing.assert_close(x, expect, atol=1e-5, rtol=0.0)
    adam_cfg = PlannerConfig(rel_tol=1e-6, patience=50)
    (xa,), _, _ = adam([x0], make(torch.arange(3)), project, adam_cfg, 400, 0.05)
    torch.testing.assert_close(xa, expect, atol=1e-2, rtol=0.0)
    ones = [
        lbfgs(
            [x0[i : i + 1]], lambda sub, i=i: make(torch.tensor([i])[sub]), project, cfg, 50, 0.1
        )[0][0]
        for i in range(3)
    ]
    torch.testing.assert_close(torch.cat(ones), x, atol=1e-12, rtol=0.0)
