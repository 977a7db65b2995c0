"""The clean-up task's goal, its reward and the optimal behaviour."""

import torch

from tests.torchsym.cleanup.tables import EXACT, table
from torchsym.cleanup import (
    CleanupWorld,
    cumulative_rewards,
    goal_atoms,
    objects_in_place,
    optimal_actions,
    optimal_curve,
)
from torchsym.relational.atoms import Atom


def test_optimal_plan_and_its_closed_form_curve():
    scene = table()
    plan = optimal_actions(scene)
    assert [str(a) for a in plan] == [
        "closeHandAround(b2)",  # the highest first: b2 rests on b1
        "openHandOver(t1)",
        "closeHandAround(b1)",
        "openHandOver(t1)",
        "closeHandAround(s1)",
        "openHandOver(t2)",
    ]
    w = CleanupWorld(scene, noise=EXACT)
    counts = [objects_in_place(w)]
    for a in [*plan, Atom("openHandAt", ("b1",)), Atom("fly", ())]:  # then two no-ops
        w.step(a)
        counts.append(objects_in_place(w))
    gamma = 0.9
    got = torch.tensor(cumulative_rewards(counts, gamma), dtype=torch.float64)
    want = torch.tensor(optimal_curve(3, 8, gamma), dtype=torch.float64)
    closed = torch.tensor(
        [sum(gamma ** (k - 1) for k in range(2, t + 1, 2) if k <= 6) for t in range(9)],
        dtype=torch.float64,
    )
    torch.testing.assert_close(want, closed)
    torch.testing.assert_close(got, want)
    assert goal_atoms(scene) == [
        Atom("inside", ("b1", "t1")),
        Atom("inside", ("b2", "t1")),
        Atom("inside", ("s1", "t2")),
    ]


def test_cumulative_rewards_pay_for_putting_and_charge_for_taking_out():
    torch.testing.assert_close(
        torch.tensor(cumulative_rewards([0, 0, 1, 0, 1], 0.5)),
        torch.tensor([0.0, 0.0, 0.5, 0.25, 0.375]),
    )
