"""Tests for the SimTwo expression evaluator and constant tables (spec §1.4)."""

import ast
import math
from pathlib import Path

import pytest

from scenes import expressions
from scenes.expressions import Defines, ExpressionError, evaluate


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("1-2-3", -4.0),
        ("8/4/2", 1.0),
        ("2+3*4", 14.0),
        ("2*3+4", 10.0),
        ("(2+3)*4", 20.0),
        ("-2*3", -6.0),
        ("2*-3", -6.0),
        ("-2-3", -5.0),
        ("2 - -3", 5.0),
        ("2 - +3", -1.0),
        ("+2", 2.0),
        ("-(2+3)", -5.0),
        ("1+2<4", 1.0),
        ("1+2>4", 0.0),
        ("2*3=6", 1.0),
        ("3>2>1", 0.0),  # (3>2)>1 -> 1>1
        ("1<2<3", 1.0),  # (1<2)<3 -> 1<3
        ("3>2=1", 1.0),
        ("2>=2", 1.0),
        ("2<=1", 0.0),
        ("2<>1", 1.0),
        ("2<>2", 0.0),
        ("1<2 .and 3<4", 1.0),
        ("1<2 .and 4<3", 0.0),
        ("0 .or 2", 1.0),
        ("0 .or 0", 0.0),
        ("1 .xor 1", 0.0),
        ("1 .xor 0", 1.0),
        ("-1 .and 0.5", 1.0),
        ("1 .or 0 .and 0", 0.0),  # one level, left-assoc: (1 .or 0) .and 0
        ("0 .and 0 .or 1", 1.0),
        ("1 .or 1 .xor 1", 0.0),
        ("1+1 .and 2-2", 0.0),
        ("(1 .or 0)*5", 5.0),
        ("1 .AND 1", 1.0),
        ("1 .Or 0", 1.0),
        ("1.5 .xor 0", 1.0),
        ("max(1 .and 1, 0.5)", 1.0),
        ("a.and b", 1.0),
    ],
)
def test_precedence_and_associativity(text: str, expected: float) -> None:
    assert evaluate(text, {"a": 1, "b": 2}) == expected


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("pi()", math.pi),
        ("e()", math.e),
        ("sqrt(16)", 4.0),
        ("sqr(-3)", 9.0),
        ("pow(2, 10)", 1024.0),
        ("pow(-2, 3)", -8.0),
        ("dist2d(3, 4)", 5.0),
        ("sin(pi()/2)", 1.0),
        ("cos(pi())", -1.0),
        ("tan(pi()/4)", 1.0),
        ("atan(1)", math.pi / 4),
        ("arcsin(1)", math.pi / 2),
        ("arccos(-1)", math.pi),
        ("deg(pi())", 180.0),
        ("rad(90)", math.pi / 2),
        ("not(0)", 1.0),
        ("not(3)", 0.0),
        ("not(1<2)", 0.0),
        ("max(2, 7)", 7.0),
        ("min(2, 7)", 2.0),
        ("int(2.4)", 2.0),
        ("int(2.6)", 3.0),
        ("int(2.5)", 2.0),  # half to even, like Pascal's Round
        ("int(3.5)", 4.0),
        ("int(-2.5)", -2.0),
        ("abs(-4.5)", 4.5),
        ("sign(-3)", -1.0),
        ("sign(0)", 0.0),
        ("sign(0.2)", 1.0),
        ("exp(0)", 1.0),
        ("exp(1)", math.e),
        ("frac(2.75)", 0.75),
        ("frac(-2.75)", -0.75),
        ("ln(e())", 1.0),
        ("log10(1000)", 3.0),
        ("max(1, min(5, 3)) + 1", 4.0),
        ("sin (0)", 0.0),
    ],
)
def test_functions(text: str, expected: float) -> None:
    assert evaluate(text) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("text", ["SIN(0)", "Sin(0)", "sin(0)"])
def test_function_names_are_case_insensitive(text: str) -> None:
    assert evaluate(text) == 0.0


@pytest.mark.parametrize("text", ["Pi()", "PI()", "pI()"])
def test_pi_any_case(text: str) -> None:
    assert evaluate(text) == math.pi


@pytest.mark.parametrize("text", ["width/2", "WIDTH/2", "Width/2"])
def test_constant_names_are_case_insensitive(text: str) -> None:
    assert evaluate(text, {"wIdTh": 3.0}) == 1.5


def test_constants_and_functions_are_separate_namespaces() -> None:
    assert evaluate("sin + sin(0)", {"SIN": 2.0}) == 2.0
    assert evaluate("pi", {"PI": 3.0}) == 3.0


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("0", 0.0),
        ("42", 42.0),
        ("0.25", 0.25),
        (".5", 0.5),
        ("-.5", -0.5),
        ("1e-3", 0.001),
        ("2E+2", 200.0),
        ("2e2", 200.0),
        ("1.5e1", 15.0),
        (".5e1", 5.0),
        ("  -1.5e2\t", -150.0),
        ("+7", 7.0),
        ("007", 7.0),
        ("\n 1 +\t2 \r\n", 3.0),
    ],
)
def test_numbers(text: str, expected: float) -> None:
    assert evaluate(text) == expected


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1.", "expected a digit after '.' at position 3, found end of text"),
        ("1.+2", "expected a digit after '.' at position 3, found '+'"),
        ("0,5", "expected an operator or end of text at position 2, found ','"),
        ("1..2", "expected a digit after '.' at position 3, found '.'"),
        ("1.2.3", "unexpected '.' after number '1.2' at position 4"),
        ("1e", "expected a digit in the exponent at position 3, found end of text"),
        ("1e+", "expected a digit in the exponent at position 4, found end of text"),
        ("2E-x", "expected a digit in the exponent at position 4, found 'x'"),
        ("1e999", "number '1e999' out of range at position 1"),
        ("1_000", "expected an operator or end of text at position 2, found '_'"),
        (".", "expected a number, name or '(' at position 1, found '.'"),
    ],
)
def test_bad_numbers(text: str, fragment: str) -> None:
    with pytest.raises(ExpressionError) as info:
        evaluate(text)
    assert fragment in str(info.value)
    assert f'in "{text}"' in str(info.value)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("--a", "expected a number, name or '(' at position 2, found '-'"),
        ("+-a", "expected a number, name or '(' at position 2, found '-'"),
        ("2*--3", "expected a number, name or '(' at position 4, found '-'"),
        ("a .and. b", "expected a number, name or '(' at position 7, found '.'"),
        ("a .andb 1", "expected '.and', '.or' or '.xor' at position 3, found '.andb'"),
        ("a .not b", "expected '.and', '.or' or '.xor' at position 3, found '.not'"),
        ("a and b", "expected an operator or end of text at position 3, found name 'and'"),
        ("2^3", "expected an operator or end of text at position 2, found '^'"),
        ("2**3", "expected a number, name or '(' at position 3, found '*'"),
        ("pi", "unknown constant 'pi' at position 1"),
        ("e", "unknown constant 'e' at position 1"),
        ("if(1,2,3)", "unknown function 'if' at position 1"),
        ("IF(1,2,3)", "unknown function 'IF' at position 1"),
        ("2*foo(1)", "unknown function 'foo' at position 3"),
        ("WIDHT/2", "unknown constant 'WIDHT' at position 1"),
        ("1 + x", "unknown constant 'x' at position 5"),
        ("pow(1)", "'pow' takes 2 arguments, got 1 at position 1"),
        ("sin()", "'sin' takes 1 argument, got 0 at position 1"),
        ("sin(1, 2)", "'sin' takes 1 argument, got 2 at position 1"),
        ("pi(1)", "'pi' takes 0 arguments, got 1 at position 1"),
        ("max(1,)", "expected a number, name or '(' at position 7, found ')'"),
        ("max(1 2)", "expected ')' at position 7, found number '2'"),
        ("1/0", "division by zero at position 2"),
        ("1/(2-2)", "division by zero at position 2"),
        ("0/0", "division by zero at position 2"),
        ("sqrt(-1)", "'sqrt(-1)' is undefined or too large at position 1"),
        ("ln(0)", "'ln(0)' is undefined or too large at position 1"),
        ("ln(-1)", "'ln(-1)' is undefined or too large"),
        ("log10(0)", "'log10(0)' is undefined or too large"),
        ("arcsin(2)", "'arcsin(2)' is undefined or too large"),
        ("arccos(-1.5)", "'arccos(-1.5)' is undefined or too large"),
        ("pow(0, -1)", "'pow(0, -1)' is undefined or too large"),
        ("pow(-8, 1/3)", "is undefined or too large"),
        ("exp(1000)", "'exp(1000)' is undefined or too large"),
        ("sqr(1e200)", "'sqr(1e+200)' is undefined or too large"),
        ("1e308*10", "overflow in '*' at position 6"),
        ("1e308+1e308", "overflow in '+' at position 6"),
        ("-1e308-1e308", "overflow in '-' at position 7"),
        ("1e300/1e-300", "overflow in '/' at position 6"),
        ("0 .and 1/0", "division by zero"),  # no short-circuit
        ("", "expected a number, name or '(' at position 1, found end of text"),
        ("   ", "expected a number, name or '(' at position 4, found end of text"),
        ("1 2", "expected an operator or end of text at position 3, found number '2'"),
        ("3)", "expected an operator or end of text at position 2, found ')'"),
        ("1+", "expected a number, name or '(' at position 3, found end of text"),
        ("(1+2*3", "expected ')' at position 7, found end of text"),
        ("((1)", "expected ')' at position 5, found end of text"),
        ("(1))", "expected an operator or end of text at position 4, found ')'"),
        ("()", "expected a number, name or '(' at position 2, found ')'"),
        (")", "expected a number, name or '(' at position 1, found ')'"),
        ("1 = = 1", "expected a number, name or '(' at position 5, found '='"),
        ("1 # 2", "expected an operator or end of text at position 3, found '#'"),
        ("_a", "expected a number, name or '(' at position 1, found '_'"),
    ],
)
def test_errors(text: str, fragment: str) -> None:
    with pytest.raises(ExpressionError) as info:
        evaluate(text, {"a": 1.0, "b": 2.0})
    assert fragment in str(info.value)
    assert str(info.value).endswith(f'in "{text}"')


def test_error_example_messages() -> None:
    with pytest.raises(ExpressionError, match=r"^expected '\)' at position 7, found end of text"):
        evaluate("(1+2*3")
    with pytest.raises(ExpressionError, match=r"^unknown constant 'WIDHT' at position 1"):
        evaluate("WIDHT/2", {"WIDTH": 1.0})


def test_expression_error_is_a_value_error() -> None:
    assert issubclass(ExpressionError, ValueError)


def test_non_finite_constant_is_rejected() -> None:
    with pytest.raises(ExpressionError, match="not a finite number"):
        evaluate("x", {"x": math.inf})


def test_repeated_text_with_different_constants() -> None:
    # Compiled forms are cached per text; the constants must still be read on every call.
    assert evaluate("w/2 + 1", {"w": 4.0}) == 3.0
    assert evaluate("w/2 + 1", {"w": 10.0}) == 6.0
    with pytest.raises(ExpressionError, match="unknown constant 'w'"):
        evaluate("w/2 + 1")


def test_parse_errors_are_raised_every_time() -> None:
    for _ in range(3):
        with pytest.raises(ExpressionError, match="unknown function"):
            evaluate("nope(1)")


def test_fast_path_agrees_with_parser() -> None:
    # Padding with '+0' forces the full parser; the results must be identical.
    for text in ["1", "-2.5", "+.5", "3e2", "-4.25E-1", "0.1"]:
        assert evaluate(text) == evaluate(f"{text}+0")


def test_defines_const_overwrites_and_keeps_place() -> None:
    table = Defines()
    table.const("width", 1.0)
    table.const("height", 2.0)
    table.const("WIDTH", 3.0)
    assert table.get("width") == 3.0
    assert len(table) == 2
    assert table.as_dict() == {"WIDTH": 3.0, "HEIGHT": 2.0}
    assert list(table.as_dict()) == ["WIDTH", "HEIGHT"]


def test_defines_arg_does_not_overwrite() -> None:
    table = Defines({"speed": 1.0})
    assert table.arg("SPEED", 5.0) is False
    assert table.get("speed") == 1.0
    assert table.arg("length", 2.0) is True
    assert table.get("LENGTH") == 2.0
    assert table.arg("Length", 9.0) is False
    assert table.get("length") == 2.0


def test_defines_copy_is_independent() -> None:
    outer = Defines({"a": 1.0})
    inner = outer.copy()
    inner.const("a", 10.0)
    inner.const("b", 2.0)
    outer.const("c", 3.0)
    assert outer.as_dict() == {"A": 1.0, "C": 3.0}
    assert inner.as_dict() == {"A": 10.0, "B": 2.0}
    assert inner.evaluate("a+b") == 12.0
    with pytest.raises(ExpressionError, match="unknown constant 'b'"):
        outer.evaluate("a+b")


def test_defines_case_insensitive_lookup() -> None:
    table = Defines({"Wheel_Radius": 0.05})
    assert "wheel_radius" in table
    assert "WHEEL_RADIUS" in table
    assert "wheel" not in table
    assert 3 not in table
    assert table.get("wHeEl_rAdIuS") == 0.05
    assert table.get("missing") is None
    assert table.get("missing", 7.0) == 7.0
    assert table.as_dict() == {"WHEEL_RADIUS": 0.05}
    assert table.evaluate("2*wheel_radius") == 0.1


def test_defines_constants_refer_to_earlier_constants() -> None:
    table = Defines()
    table.const("field_w", table.evaluate("2.5"))
    table.const("half_w", table.evaluate("FIELD_W/2"))
    table.const("wall", table.evaluate("half_w + 0.05 * sign(field_w)"))
    assert table.get("wall") == pytest.approx(1.3)
    table.const("field_w", table.evaluate("field_w*2"))  # a later <const> may use the old value
    assert table.get("field_w") == 5.0
    assert table.get("half_w") == 1.25  # values are stored, not re-evaluated


def test_defines_values_are_floats() -> None:
    table = Defines({"n": 3})
    table.const("m", 4)
    assert isinstance(table.get("n"), float)
    assert isinstance(table.get("m"), float)
    assert table.evaluate("n/2") == 1.5


def test_defines_evaluate_raises_expression_error() -> None:
    with pytest.raises(ExpressionError):
        Defines().evaluate("1+")


def test_module_never_calls_eval_exec_or_compile() -> None:
    source = Path(expressions.__file__).read_text(encoding="utf-8")
    tree = ast.parse(source)
    names = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
    assert not names & {"eval", "exec", "compile", "__import__", "getattr"}
    # re.compile is fine; builtins.eval or ast.literal_eval reached as attributes are not.
    attributes = {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
    assert not attributes & {"eval", "exec", "literal_eval", "__import__"}
    imported = {
        alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    }
    assert "ast" not in imported
