"""The tensor representation of a grounding (torchsym.relational.prada.compiled)."""

import torch

from torchsym.relational import ground_actions, parse_atom
from torchsym.relational.prada.compiled import compile_rules
from torchsym.relational.prada.frontier import applicability, exclusive_prod


def test_layout_and_slots_of_the_gripper(gripper):
    objects = ["a", "b", "t"]
    actions = ground_actions(gripper, objects)  # grab(a|b|t), putin(a|b|t)
    c = compile_rules(gripper, objects, actions, 1.0, [], torch.device("cpu"), torch.float64)
    assert c.actions == tuple(actions)
    n_ground = len(c.ground)  # grab: 1 per object, putin: 2 references per object
    assert n_ground == 3 + 3 * 2
    assert c.layout.shape == (6, 1, 2)  # G x J x S
    putin_t = actions.index(parse_atom("putin(t)"))
    assert sorted(dict(c.ground[int(k)].sigma)["Y"] for k in c.layout[putin_t, 0]) == ["a", "b"]
    grab_a = actions.index(parse_atom("grab(a)"))
    assert c.layout[grab_a, 0, 1] == n_ground  # the padding rule
    assert c.slot_atom.shape == c.slot_t.shape == (n_ground + 1, c.slot_atom.shape[1])
    assert c.n_cols == len(c.index) + 1
    # The default rules change nothing: their slots are empty.
    torch.testing.assert_close(c.def_t, torch.zeros_like(c.def_t))


def test_applicability_of_a_certain_state(gripper):
    objects = ["a", "t"]
    actions = ground_actions(gripper, objects)
    c = compile_rules(gripper, objects, actions, 1.0, [], torch.device("cpu"), torch.float64)
    b = torch.zeros(1, len(c.index) + 1, dtype=torch.float64)
    b[0, 0] = 1.0
    b[0, c.index["clear(a)"] + 1] = 1.0
    p = applicability(c, b).sum((-1, -2))[0]  # per action
    want = torch.tensor([a == parse_atom("grab(a)") for a in actions], dtype=torch.float64)
    torch.testing.assert_close(p, want)


def test_exclusive_prod_with_zeros():
    q = torch.tensor([[2.0, 0.0, 3.0], [1.0, 2.0, 4.0]], dtype=torch.float64)
    want = torch.tensor([[0.0, 6.0, 0.0], [8.0, 4.0, 2.0]], dtype=torch.float64)
    torch.testing.assert_close(exclusive_prod(q), want)
