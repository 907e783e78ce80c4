"""
Properties of the YAML numbers (snake_common.yaml_values).

A number or an arithmetic expression with pi, written into a YAML document, parses to the value a
reference evaluator gives, or fails with a ValueError naming the field; never another exception.

The reference value of a generated expression is computed while the expression is built, with
Python's float arithmetic (no parsing): numbers, pi, + - * / ** and parentheses.
"""
import math

from hypothesis import example, given
from hypothesis import strategies as st
import pytest
from snake_common.errors import ConfigValueError
from snake_common.yaml_values import number, numbers
import yaml

FIELD = 'robot.initial_q[3]'


def _apply(operator, left, right):
    """
    ``left operator right`` with Python's float arithmetic; ``None``.

    No real finite value comes out (division by zero, overflow of ``**``, a complex power; checked
    at the end).
    """
    if left is None or right is None:
        return None
    try:
        value = {'+': lambda: left + right, '-': lambda: left - right,
                 '*': lambda: left * right, '/': lambda: left / right,
                 '**': lambda: left ** right}[operator]()
    except (ZeroDivisionError, OverflowError):
        return None
    return None if isinstance(value, complex) else value


#: (text, value): integers (as the paper's pi/90), floats in repr form, and pi
literals = st.one_of(
    st.integers(0, 1000).map(lambda n: (str(n), float(n))),
    st.floats(0, 1e6, allow_nan=False).map(lambda x: (repr(x), x)),
    st.just(('pi', math.pi)))


def expressions():
    """
    ``(text, value)``: an expression tree and its value, computed while it is built.

    Every sub-expression parenthesized, so the text's precedence is the tree's.
    """
    return st.recursive(
        literals,
        lambda inner: st.one_of(
            st.tuples(inner, st.sampled_from(['+', '-', '*', '/', '**']), inner).map(
                lambda t: (f'({t[0][0]}) {t[1]} ({t[2][0]})', _apply(t[1], t[0][1], t[2][1]))),
            inner.map(lambda e: (f'-({e[0]})', None if e[1] is None else -e[1]))),
        max_leaves=6)


def finite_or_none(value):
    return value if value is not None and math.isfinite(value) else None


#: characters that no number or arithmetic expression of numbers and pi contains.  Not '#':
#: the parser reads it as Python does, as a comment ('0 # note' is 0), so the texts around the
#: forbidden character hold none.
FORBIDDEN = 'ghklmnqrstuvwyz%@[];,&|<>~^!?$=`"{}'


def from_yaml(text):
    """
    Return the value YAML gives for ``value: <text>`` quoted as a string.

    As the configs write it.
    """
    return yaml.safe_load(f'value: {yaml.safe_dump(text, default_style=chr(34)).strip()}')['value']


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_a_plain_number_in_yaml_is_itself(value):
    loaded = yaml.safe_load(f'value: {value!r}')['value']
    assert number(loaded, FIELD) == value


@given(expressions())
@example(('pi / 90', math.pi / 90))             # the paper's initial states
@example(('(pi) - (0.05)', math.pi - 0.05))
@example(('(-(1)) ** (pi)', None))              # complex: once a TypeError, not a ValueError
@example(('(1e300) * (1e300)', None))
def test_an_expression_parses_to_its_value_or_fails_naming_the_field(expression):
    text, value = expression
    expected = finite_or_none(value)
    if expected is None:
        with pytest.raises(ConfigValueError, match=r'^robot\.initial_q\[3\]: '):
            number(from_yaml(text), FIELD)
    else:
        assert number(from_yaml(text), FIELD) == expected


@given(st.text(st.characters(blacklist_characters='#'), max_size=10), st.sampled_from(FORBIDDEN),
       st.text(st.characters(blacklist_characters='#'), max_size=10))
def test_anything_else_fails_naming_the_field(before, forbidden, after):
    with pytest.raises(ConfigValueError, match=r'^robot\.initial_q\[3\]: '):
        number(before + forbidden + after, FIELD)


@given(st.lists(expressions(), max_size=5), st.integers(0, 6))
def test_a_list_names_the_index_of_its_first_bad_entry(items, length):
    values = [from_yaml(text) for text, _ in items]
    expected = [finite_or_none(value) for _, value in items]
    if length != len(values):
        with pytest.raises(ConfigValueError, match=rf'^w0: expected {length} values'):
            numbers(values, 'w0', length)
    elif None in expected:
        with pytest.raises(ConfigValueError, match=rf'^w0\[{expected.index(None)}\]: '):
            numbers(values, 'w0', length)
    else:
        assert numbers(values, 'w0', length) == expected


@given(st.one_of(st.booleans(), st.none(), st.lists(st.integers(), max_size=2),
                 st.dictionaries(st.text(max_size=3), st.integers(), max_size=2)))
def test_a_value_of_another_yaml_type_fails_naming_the_field(value):
    with pytest.raises(ConfigValueError, match=r'^robot\.initial_q\[3\]: .* is not a number'):
        number(value, FIELD)
