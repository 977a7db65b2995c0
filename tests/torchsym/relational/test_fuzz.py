"""Fuzzing the rule text reader: any text parses or raises RelationalError naming its line."""

from hypothesis import given
from hypothesis import strategies as st

from tests.fuzzing import FUZZ, damaged_bytes
from torchsym.errors import RelationalError
from torchsym.relational.rules import parse_rules

VALID = """# rules of the clean-up world
grab(X): on(X, Y), clear(X) -> 0.9: inhand(X), -on(X, Y) | 0.1: noise

puton(X): inhand(Y), clear(X) -> 0.7: on(Y, X), -inhand(Y) | 0.2: no change | 0.1: noise

noop()[default]: true -> 1.0: no change
"""


def _parses_or_names_the_line(text: str) -> None:
    try:
        parse_rules(text)
    except RelationalError as e:
        assert "line " in str(e), str(e)


def test_the_valid_text_parses():
    assert len(parse_rules(VALID)) == 2  # and the default rule, kept apart


@FUZZ
@given(data=damaged_bytes(VALID))
def test_damaged_rules_parse_or_name_the_line(data):
    _parses_or_names_the_line(data.decode("utf-8", "replace"))


@FUZZ
@given(text=st.text(max_size=200))
def test_random_text_parses_or_names_the_line(text):
    _parses_or_names_the_line(text)
