"""Beliefs and their tensor columns (torchsym.relational.prada.belief)."""

import pytest

from torchsym.errors import TorchsymError
from torchsym.relational import AtomIndex, RelationalError, parse_atom, parse_belief
from torchsym.relational.prada.belief import AtomDict


def test_a_set_of_atoms_is_a_01_belief():
    assert parse_belief({"on(a,b)", "ball(a)"}) == {
        parse_atom("on(a,b)"): 1.0,
        parse_atom("ball(a)"): 1.0,
    }
    assert parse_belief({"on(a,b)": 1, parse_atom("ball(a)"): 0.25}) == {
        parse_atom("on(a,b)"): 1.0,
        parse_atom("ball(a)"): 0.25,
    }


@pytest.mark.parametrize("p", [1.5, -0.1, float("nan"), "high"])
def test_bad_probability_names_the_atom(p):
    with pytest.raises(RelationalError, match=r"clear\(b1\)"):
        parse_belief({"clear(b1)": p})


@pytest.mark.parametrize(
    ("belief", "match"),
    [
        ("on(a,b)", "expected a mapping"),
        ({"on(X,b)": 1.0}, "has a variable"),
        ({"on(a,b)": 1.0, parse_atom("on(a,b)"): 0.5}, "given twice"),
        ({"on(a,": 1.0}, "not an atom"),
    ],
)
def test_bad_beliefs_are_relational_errors(belief, match):
    with pytest.raises(RelationalError, match=match) as err:
        parse_belief(belief)
    assert isinstance(err.value, TorchsymError) and isinstance(err.value, ValueError)


def test_atom_index_columns():
    idx = AtomIndex([parse_atom("on(a,b)"), parse_atom("ball(a)"), parse_atom("on(a,b)")])
    assert len(idx) == 2 and idx["on(a,b)"] == 0 and idx[parse_atom("ball(a)")] == 1
    assert idx.get("box(a)") is None and "box(a)" not in idx
    more = idx.extended([parse_atom("box(a)"), parse_atom("ball(a)")])
    assert more.atoms == (*idx.atoms, parse_atom("box(a)"))
    with pytest.raises(KeyError):
        idx["box(a)"]


def test_atom_dict_takes_strings():
    d = AtomDict({parse_atom("on(a,b)"): 0.5})
    assert d["on(a,b)"] == d[parse_atom("on(a,b)")] == 0.5
    assert d.get("on(b,a)", 0.0) == 0.0
