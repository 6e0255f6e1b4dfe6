"""Safe evaluator for SimTwo scene expressions and ``<defines>`` constant tables (spec §1.4)."""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from functools import lru_cache

__all__ = ["Defines", "ExpressionError", "evaluate"]


class ExpressionError(ValueError):
    """An expression that SimTwo's parser would reject or fail to evaluate."""


# A compiled expression: takes the upper-cased constant table, returns the value.
_Node = Callable[[Mapping[str, float]], float]

_WHITESPACE = " \t\r\n"
_NUMBER = re.compile(r"(?:[0-9]+(?:\.[0-9]+)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_PLAIN_NUMBER = re.compile(
    r"[ \t\r\n]*[+-]?(?:[0-9]+(?:\.[0-9]+)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?[ \t\r\n]*"
)
_WORD = re.compile(r"[A-Za-z][A-Za-z0-9_]*")
_WORD_TAIL = re.compile(r"[A-Za-z0-9_]*")
# Pascal's UpperCase only maps ASCII letters; str.upper() would also fold e.g. 'ß' to 'SS'.
_ASCII_UPPER = str.maketrans("abcdefghijklmnopqrstuvwxyz", "ABCDEFGHIJKLMNOPQRSTUVWXYZ")
_LOGIC_OPS = ("AND", "OR", "XOR")
_RELATION_OPS = (">=", "<=", "<>", ">", "<", "=")


def _upper(name: str) -> str:
    return name.translate(_ASCII_UPPER)


def _char_at(text: str, pos: int) -> str:
    return f"'{text[pos]}'" if pos < len(text) else "end of text"


def _sign(x: float) -> float:
    return float((x > 0) - (x < 0))


# Name -> (arity, implementation); mirrors TSimpleParser.Create.  'if' is deliberately absent:
# SimTwo registers it as " if", which no identifier can spell.
_FUNCTIONS: dict[str, tuple[int, Callable[..., float]]] = {
    "PI": (0, lambda: math.pi),
    "E": (0, lambda: math.e),
    "SQRT": (1, math.sqrt),
    "SQR": (1, lambda x: x * x),
    "POW": (2, math.pow),
    "DIST2D": (2, math.hypot),
    "SIN": (1, math.sin),
    "COS": (1, math.cos),
    "TAN": (1, math.tan),
    "ATAN": (1, math.atan),
    "ARCSIN": (1, math.asin),
    "ARCCOS": (1, math.acos),
    "DEG": (1, math.degrees),
    "RAD": (1, math.radians),
    "NOT": (1, lambda x: 1.0 if x == 0 else 0.0),
    "MAX": (2, max),
    "MIN": (2, min),
    "INT": (1, lambda x: float(round(x))),  # Pascal Round and Python round both round half to even
    "ABS": (1, abs),
    "SIGN": (1, _sign),
    "EXP": (1, math.exp),
    "FRAC": (1, lambda x: math.modf(x)[0]),
    "LN": (1, math.log),
    "LOG10": (1, math.log10),
}

_ARITHMETIC: dict[str, Callable[[float, float], float]] = {
    "+": lambda a, b: a + b,
    "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
    "/": lambda a, b: a / b,
}
_COMPARE: dict[str, Callable[[float, float], bool]] = {
    ">": lambda a, b: a > b,
    "<": lambda a, b: a < b,
    "=": lambda a, b: a == b,
    ">=": lambda a, b: a >= b,
    "<=": lambda a, b: a <= b,
    "<>": lambda a, b: a != b,
}
_LOGIC: dict[str, Callable[[bool, bool], bool]] = {
    "AND": lambda a, b: a and b,
    "OR": lambda a, b: a or b,
    "XOR": lambda a, b: a != b,
}


class _Token:
    __slots__ = ("kind", "pos", "text")

    def __init__(self, kind: str, text: str, pos: int) -> None:
        self.kind = kind  # 'number', 'name', 'logic', 'op', 'char' (unknown) or 'end'
        self.text = text
        self.pos = pos  # 0-based index into the expression text

    def describe(self) -> str:
        if self.kind == "end":
            return "end of text"
        if self.kind in ("number", "name"):
            return f"{self.kind} '{self.text}'"
        return f"'{self.text}'"


class _Parser:
    """Tokenizes and parses one expression into a tree of closures."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.tokens = self._tokenize()
        self.index = 0

    def error(self, message: str, pos: int, found: str | None = None) -> ExpressionError:
        return _error(self.text, message, pos, found)

    def _tokenize(self) -> list[_Token]:
        text, pos, tokens = self.text, 0, []
        while True:
            while pos < len(text) and text[pos] in _WHITESPACE:
                pos += 1
            if pos == len(text):
                tokens.append(_Token("end", "", pos))
                return tokens
            ch = text[pos]
            nxt = text[pos + 1] if pos + 1 < len(text) else ""
            if ch.isascii() and (ch.isdigit() or (ch == "." and nxt.isascii() and nxt.isdigit())):
                token = self._number(pos)
            elif ch.isascii() and ch.isalpha():
                word = _WORD.match(text, pos)
                assert word is not None  # the first character is a letter
                token = _Token("name", word.group(), pos)
            elif ch == "." and nxt.isascii() and nxt.isalpha():
                word = _WORD_TAIL.match(text, pos + 1)
                assert word is not None  # the pattern also matches the empty string
                if _upper(word.group()) not in _LOGIC_OPS:
                    raise self.error("expected '.and', '.or' or '.xor'", pos, f"'.{word.group()}'")
                token = _Token("logic", "." + word.group(), pos)
            elif text.startswith(("<=", ">=", "<>"), pos):
                token = _Token("op", text[pos : pos + 2], pos)
            elif ch in "+-*/<>=(),":
                token = _Token("op", ch, pos)
            else:  # left for the parser to report with what it expected there
                token = _Token("char", ch, pos)
            tokens.append(token)
            pos += len(token.text)

    def _number(self, pos: int) -> _Token:
        text = self.text
        match = _NUMBER.match(text, pos)
        assert match is not None  # the caller checked for a digit
        end = match.end()
        follow = text[end] if end < len(text) else ""
        # Reject the forms the regex stops short of, rather than splitting them into two tokens.
        if follow == ".":
            if "." in match.group() or "e" in match.group().lower():
                raise self.error(f"unexpected '.' after number '{match.group()}'", end)
            raise self.error("expected a digit after '.'", end + 1, _char_at(text, end + 1))
        if follow in ("e", "E"):
            digit = end + 2 if text[end + 1 : end + 2] in ("+", "-") else end + 1
            raise self.error("expected a digit in the exponent", digit, _char_at(text, digit))
        if not math.isfinite(float(match.group())):
            raise self.error(f"number '{match.group()}' out of range", pos)
        return _Token("number", match.group(), pos)

    # -- recursive descent: BoolExpression > Relation > Expression > Term > SignedFactor > Factor

    @property
    def token(self) -> _Token:
        return self.tokens[self.index]

    def _accept(self, *symbols: str) -> _Token | None:
        token = self.token
        if token.kind == "op" and token.text in symbols:
            self.index += 1
            return token
        return None

    def _expect(self, symbol: str) -> None:
        if self._accept(symbol) is None:
            raise self.error(f"expected '{symbol}'", self.token.pos, self.token.describe())

    def parse(self) -> _Node:
        node = self._bool_expression()
        if self.token.kind != "end":
            token = self.token
            raise self.error("expected an operator or end of text", token.pos, token.describe())
        return node

    def _bool_expression(self) -> _Node:
        node = self._relation()
        while self.token.kind == "logic":
            fn = _LOGIC[_upper(self.token.text[1:])]
            self.index += 1
            node = _logic_node(fn, node, self._relation())
        return node

    def _relation(self) -> _Node:
        node = self._expression()
        while (token := self._accept(*_RELATION_OPS)) is not None:
            node = _compare_node(_COMPARE[token.text], node, self._expression())
        return node

    def _expression(self) -> _Node:
        node = self._term()
        while (token := self._accept("+", "-")) is not None:
            node = self._arithmetic_node(token, node, self._term())
        return node

    def _term(self) -> _Node:
        node = self._signed_factor()
        while (token := self._accept("*", "/")) is not None:
            node = self._arithmetic_node(token, node, self._signed_factor())
        return node

    def _signed_factor(self) -> _Node:
        token = self._accept("+", "-")
        node = self._factor()
        if token is not None and token.text == "-":
            return _negate_node(node)
        return node

    def _factor(self) -> _Node:
        token = self.token
        if token.kind == "number":
            self.index += 1
            value = float(token.text)
            return lambda _constants: value
        if token.kind == "name":
            self.index += 1
            if self._accept("("):
                return self._call(token)
            return self._constant_node(token)
        if self._accept("("):
            node = self._bool_expression()
            self._expect(")")
            return node
        raise self.error("expected a number, name or '('", token.pos, token.describe())

    def _call(self, name: _Token) -> _Node:
        key = _upper(name.text)
        if key not in _FUNCTIONS:
            raise self.error(f"unknown function '{name.text}'", name.pos)
        arity, fn = _FUNCTIONS[key]
        args: list[_Node] = []
        if self._accept(")") is None:
            args.append(self._bool_expression())
            while self._accept(","):
                args.append(self._bool_expression())
            self._expect(")")
        if len(args) != arity:
            plural = "argument" if arity == 1 else "arguments"
            raise self.error(f"'{name.text}' takes {arity} {plural}, got {len(args)}", name.pos)
        text = self.text

        def call(constants: Mapping[str, float]) -> float:
            values = [arg(constants) for arg in args]
            try:
                result = fn(*values)
            except (ValueError, OverflowError, ZeroDivisionError):
                result = math.nan
            if not math.isfinite(result):
                shown = ", ".join(f"{v:g}" for v in values)
                raise _error(text, f"'{name.text}({shown})' is undefined or too large", name.pos)
            return result

        return call

    def _constant_node(self, name: _Token) -> _Node:
        key, text = _upper(name.text), self.text

        def constant(constants: Mapping[str, float]) -> float:
            try:
                return constants[key]
            except KeyError:
                raise _error(text, f"unknown constant '{name.text}'", name.pos) from None

        return constant

    def _arithmetic_node(self, op: _Token, left: _Node, right: _Node) -> _Node:
        fn, text = _ARITHMETIC[op.text], self.text

        def arithmetic(constants: Mapping[str, float]) -> float:
            a, b = left(constants), right(constants)
            if b == 0 and op.text == "/":
                raise _error(text, "division by zero", op.pos)
            result = fn(a, b)
            if not math.isfinite(result):
                raise _error(text, f"overflow in '{op.text}'", op.pos)
            return result

        return arithmetic


def _error(text: str, message: str, pos: int, found: str | None = None) -> ExpressionError:
    # Positions are reported 1-based, as an editor shows columns.
    found_part = "" if found is None else f", found {found}"
    return ExpressionError(f'{message} at position {pos + 1}{found_part} in "{text}"')


def _negate_node(node: _Node) -> _Node:
    return lambda constants: -node(constants)


def _compare_node(fn: Callable[[float, float], bool], left: _Node, right: _Node) -> _Node:
    return lambda constants: 1.0 if fn(left(constants), right(constants)) else 0.0


def _logic_node(fn: Callable[[bool, bool], bool], left: _Node, right: _Node) -> _Node:
    # Both sides are always evaluated, as SimTwo's parser computes values while it parses.
    def logic(constants: Mapping[str, float]) -> float:
        a, b = left(constants) != 0, right(constants) != 0
        return 1.0 if fn(a, b) else 0.0

    return logic


@lru_cache(maxsize=4096)
def _compile(text: str) -> _Node:
    return _Parser(text).parse()


def _evaluate(text: str, constants: Mapping[str, float]) -> float:
    if _PLAIN_NUMBER.fullmatch(text):  # most attributes are plain numbers
        value = float(text)
        if math.isfinite(value):
            return value
    try:
        value = _compile(text)(constants)
    except RecursionError:  # parsed and evaluated by recursion: Python's stack is the limit
        raise ExpressionError(f'expression nested too deeply in "{text[:80]}"') from None
    if not math.isfinite(value):  # only reachable through a non-finite caller-supplied constant
        raise ExpressionError(f'result is not a finite number in "{text}"')
    return value


def evaluate(text: str, constants: Mapping[str, float] | None = None) -> float:
    """Value of a SimTwo expression; `constants` keys are looked up case-insensitively.

    Raises ExpressionError for text SimTwo's parser rejects or cannot evaluate.
    """
    table = {_upper(name): float(value) for name, value in (constants or {}).items()}
    return _evaluate(text, table)


class Defines:
    """A SimTwo constant table (one parser's variables): names are case-insensitive."""

    def __init__(self, values: Mapping[str, float] | None = None) -> None:
        self._values: dict[str, float] = {}
        for name, value in (values or {}).items():
            self.const(name, value)

    def copy(self) -> Defines:
        """An independent copy, as SimTwo's CopyVarList makes for each robot/things/track file."""
        clone = Defines()
        clone._values = dict(self._values)
        return clone

    def evaluate(self, text: str) -> float:
        """Value of `text` with this table's constants; raises ExpressionError."""
        return _evaluate(text, self._values)

    def const(self, name: str, value: float) -> None:
        """Define or overwrite `name` (a later ``<const>`` wins; it keeps its original place)."""
        self._values[_upper(name)] = float(value)

    def arg(self, name: str, value: float) -> bool:
        """Define `name` only if absent (``<arg>``); True when this call defined it."""
        key = _upper(name)
        if key in self._values:
            return False
        self._values[key] = float(value)
        return True

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and _upper(name) in self._values

    def get(self, name: str, default: float | None = None) -> float | None:
        """Value of `name` (any case), or `default` when it is not defined."""
        return self._values.get(_upper(name), default)

    def __len__(self) -> int:
        return len(self._values)

    def as_dict(self) -> dict[str, float]:
        """Upper-case names -> values, in definition order."""
        return dict(self._values)

    def __repr__(self) -> str:
        return f"Defines({self._values!r})"
