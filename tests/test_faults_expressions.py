"""The condition grammar of fault scripts: precedence, functions, types, NaN, and clear errors."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil_plant.faults.expressions import ExpressionError, parse_condition

NAMES = {"speed_rad_s", "p_motor_in_bar", "p_motor_out_bar", "valve_current_mA", "t"}


def holds(source: str, **values: float) -> bool:
    return parse_condition(source, NAMES).evaluate(values)


@pytest.mark.parametrize(
    ("source", "values", "expected"),
    [
        ("speed_rad_s > 40", {"speed_rad_s": 40.5}, True),
        ("speed_rad_s > 40", {"speed_rad_s": 40.0}, False),
        ("speed_rad_s >= 40", {"speed_rad_s": 40.0}, True),
        ("t == 1", {"t": 1.0}, True),
        ("t != 1", {"t": 1.0}, False),
        ("speed_rad_s < 1e2 and t <= .5", {"speed_rad_s": 99.0, "t": 0.5}, True),
        # and binds tighter than or
        ("t > 5 or t > 1 and t < 2", {"t": 1.5}, True),
        ("(t > 5 or t > 1) and t < 2", {"t": 3.0}, False),
        ("not t > 1", {"t": 0.5}, True),
        ("not not t > 1", {"t": 0.5}, False),
        # * and / before + and -, unary minus
        ("2 + 3 * t == 11", {"t": 3.0}, True),
        ("(2 + 3) * t == 15", {"t": 3.0}, True),
        ("-t * 2 == -6", {"t": 3.0}, True),
        ("10 - 4 - 3 == 3", {}, True),
        ("12 / 3 / 2 == 2", {}, True),
        (
            "abs(p_motor_in_bar - p_motor_out_bar) < 5",
            {"p_motor_in_bar": 30.0, "p_motor_out_bar": 33.0},
            True,
        ),
        ("min(t, 2, 3) == 2 and max(t, 2) == 4", {"t": 4.0}, True),
    ],
)
def test_conditions_evaluate_like_arithmetic(source: str, values: dict[str, float], expected: bool) -> None:
    assert holds(source, **values) is expected


def test_names_used_are_reported() -> None:
    condition = parse_condition("speed_rad_s > 40 and t > 1", NAMES)
    assert condition.names == {"speed_rad_s", "t"}
    assert str(condition) == "speed_rad_s > 40 and t > 1"


def test_evaluation_never_raises_division_by_zero_is_nan_and_false() -> None:
    assert holds("speed_rad_s / t > 1", speed_rad_s=1.0, t=0.0) is False
    assert holds("speed_rad_s / t < 1", speed_rad_s=1.0, t=0.0) is False
    assert holds("not speed_rad_s / t < 1", speed_rad_s=1.0, t=0.0) is True


def test_a_name_without_a_value_is_nan_so_comparisons_are_false() -> None:
    assert holds("speed_rad_s > 40") is False
    assert holds("speed_rad_s <= 40") is False
    assert holds("max(speed_rad_s, 3) > 1") is False


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("speed > 40", "unknown name 'speed' at column 1; did you mean 'speed_rad_s'?"),
        ("speed_rad_s >> 40", "expected a number, a name or '(', found '>' at column 14"),
        ("speed_rad_s > 40 &&  t > 1", "unexpected character '&' at column 18 (use 'and')"),
        ("speed_rad_s = 40", "unexpected character '=' at column 13 (use '==' to compare)"),
        ("0 < t < 5", "comparisons do not chain"),
        ("speed_rad_s", "is a number, not a comparison"),
        ("t + (t > 1) > 0", "expected a number here, not a condition, found '(' at column 5"),
        ("t > 1 and 3", "expected a condition (a comparison) here, not a number, found '3' at column 11"),
        ("(t > 1", "expected ')', found the end at column 7"),
        ("abs(t, t) > 1", "abs() takes one argument"),
        ("min(t) > 1", "min() takes two or more arguments"),
        ("abs t > 1", "expected '(' after abs"),
        ("t > 1 t", "expected an operator or the end of the condition, found 't' at column 7"),
        ("t > and", "expected a number or a name, found 'and' at column 5"),
        ("", "is empty"),
        ("   ", "is empty"),
        ("__import__('os') > 1", 'unexpected character "\'" at column 12'),
        ("__import__ > 1", "unknown name '__import__'"),
        ("t.real > 1", "unexpected character '.' at column 2"),
        ("t[0] > 1", "unexpected character '['"),
    ],
)
def test_bad_conditions_say_what_and_where(source: str, message: str) -> None:
    with pytest.raises(ExpressionError) as err:
        parse_condition(source, NAMES)
    assert message in str(err.value)


def test_non_string_condition_is_refused() -> None:
    with pytest.raises(ExpressionError, match="must be a string"):
        parse_condition(40, NAMES)  # type: ignore[arg-type]


def test_deep_nesting_is_an_error_not_a_crash() -> None:
    with pytest.raises(ExpressionError):
        parse_condition("(" * 5000 + "t" + ")" * 5000 + " > 1", NAMES)


_numbers = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False).map(lambda x: round(x, 3))


@st.composite
def arithmetic(draw: st.DrawFn, depth: int = 0) -> str:
    """A random arithmetic expression on numbers and t, with Python's own syntax."""
    if depth > 3 or draw(st.booleans()):
        return draw(st.sampled_from(["t", repr(draw(_numbers))]))
    op = draw(st.sampled_from(["+", "-", "*", "abs"]))
    left = draw(arithmetic(depth + 1))
    if op == "abs":
        return f"abs({left})"
    right = draw(arithmetic(depth + 1))
    return f"({left} {op} {right})"


@given(arithmetic(), st.floats(min_value=-100, max_value=100, allow_nan=False))
def test_arithmetic_agrees_with_python(expression: str, t: float) -> None:
    expected = eval(expression, {"abs": abs}, {"t": t})  # reference only: the grammar never evals
    assert not math.isnan(expected)
    assert holds(f"{expression} >= {expected!r}", t=t) is (expected >= expected)
    assert holds(f"{expression} > {expected!r}", t=t) is False
