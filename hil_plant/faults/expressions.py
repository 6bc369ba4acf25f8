"""Conditions of fault scripts: a small, safe expression grammar on canonical signal names.

A condition such as ``"speed_rad_s > 40 and abs(p_motor_in_bar - p_motor_out_bar) < 5"`` is parsed
once, at load, into a tree of closures; nothing is ever handed to ``eval``. Grammar (lowest
precedence first)::

    condition   := or_expr                               must be true/false
    or_expr     := and_expr ("or" and_expr)*
    and_expr    := not_expr ("and" not_expr)*
    not_expr    := "not" not_expr | comparison
    comparison  := sum [("<" | "<=" | ">" | ">=" | "==" | "!=") sum]
    sum         := product (("+" | "-") product)*
    product     := unary (("*" | "/") unary)*
    unary       := ("-" | "+") unary | primary
    primary     := NUMBER | NAME | FUNCTION "(" sum ("," sum)* ")" | "(" or_expr ")"

Numbers are decimal (``40``, ``2.5``, ``1e-3``); names are the canonical readings and commands of
the plant and ``t``, the plant time in s; functions are ``abs(x)``, ``min(a, b, ...)`` and
``max(a, b, ...)``. Comparisons do not chain (``0 < x < 5`` is an error: write ``0 < x and x < 5``),
and the parser checks types: ``and``/``or``/``not`` take conditions, arithmetic takes numbers.

Evaluation never raises: a division by zero gives NaN, a name without a value yet is NaN, and every
comparison with NaN is false (IEEE 754), so a condition on a reading is false until the first
reading exists.
"""

from __future__ import annotations

import difflib
import math
import operator
import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass

__all__ = ["Condition", "ExpressionError", "parse_condition"]

Values = Mapping[str, float]
NumberFn = Callable[[Values], float]
BoolFn = Callable[[Values], bool]

_TOKEN = re.compile(
    r"\s*(?:"
    r"(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z0-9_]*)"
    r"|(?P<op><=|>=|==|!=|<|>|\+|-|\*|/|\(|\)|,)"
    r")"
)
_KEYWORDS = frozenset({"and", "or", "not"})
_COMPARISONS: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
}
_HINTS = {"&": "use 'and'", "|": "use 'or'", "!": "use 'not' or '!='", "=": "use '==' to compare"}
_FUNCTIONS = ("abs", "min", "max")
MAX_LENGTH = 1000


class ExpressionError(ValueError):
    """A condition that does not parse; the message names the column."""


@dataclass(frozen=True)
class _Token:
    kind: str  # "number", "name", "op", "end"
    text: str
    column: int  # 1-based


def _tokenize(source: str) -> list[_Token]:
    tokens: list[_Token] = []
    position = 0
    while position < len(source):
        if source[position:].strip() == "":
            break
        match = _TOKEN.match(source, position)
        if match is None or match.end() == position:
            column = position + len(source[position:]) - len(source[position:].lstrip()) + 1
            char = source[column - 1]
            hint = _HINTS.get(char)
            raise ExpressionError(
                f"unexpected character {char!r} at column {column}" + (f" ({hint})" if hint else "")
            )
        kind = match.lastgroup or "op"
        text = match.group(kind)
        tokens.append(_Token(kind, text, match.start(kind) + 1))
        position = match.end()
    tokens.append(_Token("end", "", len(source) + 1))
    return tokens


def _safe_divide(numerator: float, denominator: float) -> float:
    # A condition in the loop must never raise: x / 0 is NaN, and NaN compares false.
    return numerator / denominator if denominator != 0.0 else math.nan


def _binary(op: Callable[[float, float], float], left: NumberFn, right: NumberFn) -> NumberFn:
    """A closure of its own per operator node (a lambda in a loop would share its variables)."""

    def apply(values: Values) -> float:
        return op(left(values), right(values))

    return apply


@dataclass(frozen=True)
class _Node:
    """A parsed sub-expression: a number-valued or a condition-valued closure."""

    number: NumberFn | None = None
    condition: BoolFn | None = None


class _Parser:
    def __init__(self, source: str, names: Collection[str]) -> None:
        self.source = source
        self.names = names
        self.tokens = _tokenize(source)
        self.position = 0
        self.used: set[str] = set()

    # -------------------------------------------------------------------------- helpers

    @property
    def token(self) -> _Token:
        return self.tokens[self.position]

    def advance(self) -> _Token:
        token = self.tokens[self.position]
        self.position += 1
        return token

    def at(self, text: str) -> bool:
        token = self.token
        return token.kind in ("op", "name") and token.text == text

    def fail(self, what: str, token: _Token | None = None) -> ExpressionError:
        token = token or self.token
        found = "the end" if token.kind == "end" else repr(token.text)
        return ExpressionError(f"{what}, found {found} at column {token.column}")

    def expect(self, text: str) -> None:
        if not self.at(text):
            raise self.fail(f"expected {text!r}")
        self.advance()

    def as_number(self, node: _Node, token: _Token) -> NumberFn:
        if node.number is None:
            raise self.fail("expected a number here, not a condition", token)
        return node.number

    def as_condition(self, node: _Node, token: _Token) -> BoolFn:
        if node.condition is None:
            raise self.fail("expected a condition (a comparison) here, not a number", token)
        return node.condition

    # -------------------------------------------------------------------------- grammar

    def parse(self) -> BoolFn:
        first = self.token
        node = self.or_expr()
        if self.token.kind != "end":
            raise self.fail("expected an operator or the end of the condition")
        if node.condition is None:
            raise ExpressionError(
                f"the condition starting at column {first.column} is a number, not a comparison "
                "(write e.g. 'speed_rad_s > 40')"
            )
        return node.condition

    def or_expr(self) -> _Node:
        first = self.token
        node = self.and_expr()
        if not self.at("or"):
            return node
        parts = [self.as_condition(node, first)]
        while self.at("or"):
            self.advance()
            token = self.token
            parts.append(self.as_condition(self.and_expr(), token))
        terms = tuple(parts)
        return _Node(condition=lambda values: any(term(values) for term in terms))

    def and_expr(self) -> _Node:
        first = self.token
        node = self.not_expr()
        if not self.at("and"):
            return node
        parts = [self.as_condition(node, first)]
        while self.at("and"):
            self.advance()
            token = self.token
            parts.append(self.as_condition(self.not_expr(), token))
        terms = tuple(parts)
        return _Node(condition=lambda values: all(term(values) for term in terms))

    def not_expr(self) -> _Node:
        if self.at("not"):
            self.advance()
            token = self.token
            inner = self.as_condition(self.not_expr(), token)
            return _Node(condition=lambda values: not inner(values))
        return self.comparison()

    def comparison(self) -> _Node:
        first = self.token
        left = self.sum()
        if not (self.token.kind == "op" and self.token.text in _COMPARISONS):
            return left
        op_token = self.advance()
        compare = _COMPARISONS[op_token.text]
        left_fn = self.as_number(left, first)
        token = self.token
        right_fn = self.as_number(self.sum(), token)
        if self.token.kind == "op" and self.token.text in _COMPARISONS:
            raise self.fail("comparisons do not chain (write 'a < x and x < b')")
        return _Node(condition=lambda values: compare(left_fn(values), right_fn(values)))

    def sum(self) -> _Node:
        first = self.token
        node = self.product()
        while self.token.kind == "op" and self.token.text in ("+", "-"):
            left = self.as_number(node, first)
            op = self.advance().text
            token = self.token
            right = self.as_number(self.product(), token)
            node = _Node(number=_binary(operator.add if op == "+" else operator.sub, left, right))
        return node

    def product(self) -> _Node:
        first = self.token
        node = self.unary()
        while self.token.kind == "op" and self.token.text in ("*", "/"):
            left = self.as_number(node, first)
            op = self.advance().text
            token = self.token
            right = self.as_number(self.unary(), token)
            node = _Node(number=_binary(operator.mul if op == "*" else _safe_divide, left, right))
        return node

    def unary(self) -> _Node:
        if self.token.kind == "op" and self.token.text in ("-", "+"):
            op = self.advance().text
            token = self.token
            inner = self.as_number(self.unary(), token)
            if op == "-":
                return _Node(number=lambda values: -inner(values))
            return _Node(number=inner)
        return self.primary()

    def primary(self) -> _Node:
        token = self.token
        if token.kind == "number":
            self.advance()
            value = float(token.text)
            if not math.isfinite(value):
                raise self.fail("number out of range", token)
            return _Node(number=lambda values: value)
        if token.kind == "name":
            if token.text in _KEYWORDS:
                raise self.fail("expected a number or a name")
            self.advance()
            if token.text in _FUNCTIONS:
                return self.call(token)
            return self.name(token)
        if self.at("("):
            self.advance()
            node = self.or_expr()
            self.expect(")")
            return node
        raise self.fail("expected a number, a name or '('")

    def name(self, token: _Token) -> _Node:
        name = token.text
        if name not in self.names:
            close = difflib.get_close_matches(name, list(self.names), n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            known = ", ".join(sorted(self.names))
            raise ExpressionError(f"unknown name {name!r} at column {token.column}{hint} (known: {known})")
        self.used.add(name)
        return _Node(number=lambda values: values.get(name, math.nan))

    def call(self, function: _Token) -> _Node:
        if not self.at("("):
            raise self.fail(f"expected '(' after {function.text}")
        self.advance()
        arguments: list[NumberFn] = []
        while True:
            token = self.token
            arguments.append(self.as_number(self.sum(), token))
            if self.at(","):
                self.advance()
                continue
            break
        self.expect(")")
        args = tuple(arguments)
        if function.text == "abs":
            if len(args) != 1:
                raise self.fail("abs() takes one argument", function)
            inner = args[0]
            return _Node(number=lambda values: abs(inner(values)))
        if len(args) < 2:
            raise self.fail(f"{function.text}() takes two or more arguments", function)
        pick = min if function.text == "min" else max

        def extreme(values: Values) -> float:
            numbers = [arg(values) for arg in args]
            # min/max with a NaN depend on argument order; NaN in, NaN out.
            return math.nan if any(n != n for n in numbers) else pick(numbers)

        return _Node(number=extreme)


@dataclass(frozen=True)
class Condition:
    """A parsed condition: ``evaluate(values)`` with values by canonical name (and ``t``)."""

    source: str
    names: frozenset[str]
    _fn: BoolFn

    def evaluate(self, values: Values) -> bool:
        return bool(self._fn(values))

    def __str__(self) -> str:
        return self.source


def parse_condition(source: str, names: Collection[str]) -> Condition:
    """Parse ``source``; ``names`` are the names it may use. ``ExpressionError`` when it is bad."""
    if not isinstance(source, str):
        raise ExpressionError(f"must be a string such as 'speed_rad_s > 40', got {source!r}")
    if not source.strip():
        raise ExpressionError("is empty")
    if len(source) > MAX_LENGTH:
        raise ExpressionError(f"is longer than {MAX_LENGTH} characters")
    parser = _Parser(source, frozenset(names))
    try:
        fn = parser.parse()
    except RecursionError:
        raise ExpressionError("is nested too deeply") from None
    return Condition(source.strip(), frozenset(parser.used), fn)
