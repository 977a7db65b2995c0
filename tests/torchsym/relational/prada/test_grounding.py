"""Grounding NID rules for planning (torchsym.relational.prada.grounding)."""

from torchsym.relational import ground_rules, parse_atom


def _atoms(*names):
    return [parse_atom(a) for a in names]


def test_grounding_expands_universal_negations(gripper):
    ground = ground_rules(gripper, ["a", "b", "t"], _atoms("grab(a)", "putin(t)"))
    grab = [g for g in ground if g.action == parse_atom("grab(a)")]
    assert len(grab) == 1
    assert {str(lit) for lit in grab[0].context} == {"-inhand(b)", "-inhand(t)", "clear(a)"}
    putin = [g for g in ground if g.action == parse_atom("putin(t)")]
    assert sorted(dict(g.sigma)["Y"] for g in putin) == ["a", "b"]
    assert {str(lit) for lit in putin[0].outcomes[0]} == {"inside(a,t)", "-inhand(a)"}
