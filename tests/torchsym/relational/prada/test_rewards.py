"""Rewards on ground states and under beliefs (torchsym.relational.prada.rewards)."""

import torch

from torchsym.relational import AtomCountReward, AtomIndex, PatternReward, parse_atom, parse_state


def _atoms(*names):
    return [parse_atom(a) for a in names]


def test_rewards_on_states_and_beliefs():
    state = parse_state(
        ["ball(s1)", "blue(t2)", "inside(s1,t2)", "box(b1)", "red(t1)", "inside(b1,t2)"]
    )
    count = AtomCountReward(["inside(s1,t2)", "inside(b1,t1)"], weight=2.0)
    assert count(state) == 2.0
    pattern = PatternReward("inside(X,Y)", where=["ball(X)", "blue(Y)"])
    assert pattern(state) == 1.0
    index = AtomIndex(sorted(state) + _atoms("inside(b1,t1)"))
    beliefs = torch.zeros(2, len(index), dtype=torch.float64)
    for a in state:
        beliefs[:, index[a]] = 1.0
    beliefs[1, index["inside(s1,t2)"]] = 0.25
    beliefs[1, index["inside(b1,t1)"]] = 0.5
    torch.testing.assert_close(
        count.expected(beliefs, index), torch.tensor([2.0, 1.5], dtype=torch.float64)
    )
    torch.testing.assert_close(
        pattern.expected(beliefs, index), torch.tensor([1.0, 0.25], dtype=torch.float64)
    )
