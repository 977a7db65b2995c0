"""Atoms, literals, states, transitions and signatures (torchsym.relational.atoms)."""

import pytest

from torchsym.errors import TorchsymError
from torchsym.relational import (
    Atom,
    Literal,
    RelationalError,
    Signature,
    objects_of,
    parse_atom,
    parse_literal,
    parse_state,
    parse_transition,
)


def test_atom_and_literal_round_trip():
    for text in ["on(b1,t2)", "inhand(X)", "empty()", "-inhand(Y)", "-on(X,Y)"]:
        assert str(parse_literal(text)) == text
    assert parse_atom("  on ( a , b ) ") == Atom("on", ("a", "b"))
    assert parse_atom("empty") == Atom("empty", ())
    assert parse_literal("¬p(a)") == Literal(Atom("p", ("a",)), False)


@pytest.mark.parametrize("bad", ["on(a,", "on(a,,b)", "(a)", "on(a b)", "-on(a)"])
def test_bad_atoms_are_relational_errors_with_location(bad):
    with pytest.raises(RelationalError, match="transition 7, state"):
        parse_transition(([bad], "a(x)", []), where="transition 7")


def test_relational_error_is_a_torchsym_value_error():
    for kind in (RelationalError, TorchsymError, ValueError):
        with pytest.raises(kind):
            parse_atom("on(a,")


def test_state_atoms_must_be_ground_and_action_too():
    with pytest.raises(RelationalError, match="has a variable"):
        parse_state(["on(X,b)"])
    with pytest.raises(RelationalError, match="transition 2, action"):
        parse_transition(([], "grab(X)", []), where="transition 2")
    with pytest.raises(RelationalError, match="not one string"):
        parse_state("on(a,b)")


def test_objects_of_skips_variables():
    assert objects_of(parse_state(["on(a,b)"]), parse_atom("grab(X)"), parse_atom("p(c)")) == {
        "a",
        "b",
        "c",
    }


def test_signature_infer_and_check():
    t0 = parse_transition((["on(a,b)"], "grab(a)", ["inhand(a)"]))
    t1 = parse_transition((["on(a)"], "grab(a)", []))
    with pytest.raises(RelationalError, match="transition 1, state"):
        Signature.infer([t0, t1])
    sig = Signature.infer([t0])
    assert dict(sig.predicates) == {"on": 2, "inhand": 1}
    assert dict(sig.actions) == {"grab": 1}
    with pytest.raises(RelationalError, match="unknown predicate 'box'"):
        sig.check(parse_transition((["box(a)"], "grab(a)", [])), where="transition 3")
    with pytest.raises(TypeError):
        Signature({"on": 2}, {"grab": 1})  # keyword-only
