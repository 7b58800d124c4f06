"""Tests of the restricted expression parser :mod:`rpgeom.io.expressions`."""

import builtins
import pickle
import re
from pathlib import Path

import pytest
import sympy

from rpgeom.io import expressions as expressions
from rpgeom.io.expressions import ExpressionError, parse_expression

L1, L2, L3, I1, x = sympy.symbols("L1 L2 L3 I1 x")
NAMES = {"L1": L1, "L2": L2, "L3": L3, "I1": I1}
XN = {"x": x}


# -- accepted input -------------------------------------------------------

def test_rigid_body_hamiltonian_matches_hand_built():
    got = parse_expression("L1**2/(2*I1) + L2**2/(2*I1)", NAMES)
    assert got == L1**2 / (2 * I1) + L2**2 / (2 * I1)


def test_float_literals_are_exact_rationals():
    got = parse_expression("0.1*x", XN)
    assert got == sympy.Rational(1, 10) * x
    assert not got.atoms(sympy.Float)
    assert parse_expression("1e-3", {}) == sympy.Rational(1, 1000)
    assert parse_expression("2.5E2", {}) == 250
    assert parse_expression("1_000.5", {}) == sympy.Rational(2001, 2)
    assert parse_expression("0.1 + 0.2", {}) == sympy.Rational(3, 10)


@pytest.mark.parametrize("name, func", [
    ("sqrt", sympy.sqrt), ("exp", sympy.exp), ("log", sympy.log), ("sin", sympy.sin),
    ("cos", sympy.cos), ("tan", sympy.tan), ("sinh", sympy.sinh), ("cosh", sympy.cosh),
    ("tanh", sympy.tanh), ("atan", sympy.atan), ("asin", sympy.asin), ("acos", sympy.acos),
    ("abs", sympy.Abs),
])
def test_functions_map_to_sympy(name, func):
    assert parse_expression(f"{name}(x)", XN) == func(x)


def test_unary_operators_precedence_and_constants():
    assert parse_expression("-x**2", XN) == -(x**2)
    assert parse_expression("+x - -x", XN) == 2 * x
    assert parse_expression("2**3**2", {}) == 512  # right associative
    assert parse_expression("x/2/2", XN) == x / 4  # left associative
    assert parse_expression("x - 1 - 1", XN) == x - 2
    assert parse_expression("2*pi*x", XN) == 2 * sympy.pi * x
    assert parse_expression("E**x", XN) == sympy.exp(x)
    assert parse_expression("cos(pi)", {}) == -1


def test_declared_name_shadows_constant_and_values_may_be_expressions():
    E_sym = sympy.Symbol("E")
    assert parse_expression("E", {"E": E_sym}) == E_sym
    assert parse_expression("r**2", {"r": L1 + L2}) == (L1 + L2) ** 2


def test_whitespace_newlines_and_long_sums():
    assert parse_expression("  x + 1\n", XN) == x + 1
    assert parse_expression("(x +\n 1)", XN) == x + 1
    # chains of + and * are flattened, so their length is not a nesting depth
    assert parse_expression("+".join(["x"] * 500), XN) == 500 * x
    assert parse_expression("*".join(["x"] * 500), XN) == x**500


def test_moderate_powers_are_allowed():
    assert parse_expression("(x + 1)**1000", XN) == (x + 1) ** 1000
    assert parse_expression("2**1000", {}) == 2**1000


# -- rejected input -------------------------------------------------------

REJECTED = [
    ("__import__('os').system('touch MARKER')", "attribute access is not allowed ('.system')"),
    ("x.real", "attribute access is not allowed"),
    ("x[0]", "subscripts (indexing) are not allowed"),
    ("lambda: 1", "lambda is not allowed"),
    ("[x for x in ()]", "comprehensions are not allowed"),
    ("(y for y in x)", "comprehensions are not allowed"),
    ("[x]", "lists are not allowed"),
    ("(x, 1)", "tuples are not allowed"),
    ("{x: 1}", "dicts are not allowed"),
    ("y", "unknown name 'y' (declared: x)"),
    ("__builtins__", "unknown name '__builtins__'"),
    ("eval('1')", "function 'eval' is not allowed (allowed: sqrt, exp, log,"),
    ("x(1)", "function 'x' is not allowed"),
    ("(lambda: 1)()", "only named functions can be called"),
    ("sin(x=1)", "keyword arguments are not allowed in call of 'sin'"),
    ("sin(*x)", "starred arguments are not allowed"),
    ("sin(x, 2)", "function 'sin' takes exactly 1 argument (2 given)"),
    ("log(x, 10)", "function 'log' takes exactly 1 argument (2 given)"),
    ("sqrt()", "function 'sqrt' takes exactly 1 argument (0 given)"),
    ("True", "boolean literal True is not allowed"),
    ("False + 1", "boolean literal False is not allowed"),
    ("'abc'", "strings are not allowed"),
    ("b'abc'", "bytes are not allowed"),
    ("f'{x}'", "f-strings are not allowed"),
    ("1j", "complex numbers are not allowed"),
    ("2 + 3j", "complex numbers are not allowed"),
    ("None", "None is not allowed"),
    ("x < 1", "comparisons are not allowed"),
    ("x and x", "boolean operators (and/or) are not allowed"),
    ("not x", "operator 'not' is not allowed"),
    ("~x", "operator '~' is not allowed"),
    ("x // 2", "operator '//' is not allowed"),
    ("x % 2", "operator '%' is not allowed"),
    ("x @ x", "operator '@' is not allowed"),
    ("x << 1", "operator '<<' is not allowed"),
    ("x & 1", "operator '&' is not allowed"),
    ("x ^ 2", "operator '^' is not allowed (use ** for powers)"),
    ("x if x else 1", "conditional expressions are not allowed"),
    ("(x := 1)", "assignment expressions (:=) are not allowed"),
    ("await x", "await is not allowed"),
    ("L1 + * 2", "syntax error (invalid syntax) at column 6"),
    ("x +", "syntax error"),
    ("", "empty expression"),
    ("   ", "empty expression"),
    ("1/0", "division by zero at column 3"),
    ("x/(x - x)", "division by zero"),
    ("log(0)", "expression is undefined"),
    ("x**1001", "exponent '1001' is too large (limit 1000)"),
    ("9**9**9**9", "exponent '387420489' is too large (limit 1000)"),
    ("2**(10**4)", "exponent '10000' is too large"),
    ("((2**1000)**1000)**1000", "power of a number is too large"),
    ("*".join(["2**1000"] * 20), "number is too large"),
    ("9" * 101, "number has more than 100 digits"),
    ("0x" + "f" * 400, "number has more than 100 digits"),
    ("0." + "1" * 101, "is too long or too large"),
    ("1e999999999", "is too long or too large"),
    ("-" * 150 + "x", "expression is nested too deeply (limit 100)"),
]


@pytest.mark.parametrize("text, fragment", REJECTED)
def test_rejected_constructs(text, fragment):
    with pytest.raises(ExpressionError) as info:
        parse_expression(text, XN)
    assert fragment in str(info.value)
    assert fragment in info.value.reason


def test_unknown_name_lists_declared_names_and_column():
    with pytest.raises(ExpressionError) as info:
        parse_expression("L1 + x", NAMES, source="rigid.toml", line=12)
    err = info.value
    assert str(err) == ("rigid.toml:12: unknown name 'x' (declared: L1, L2, L3, I1) "
                        "at column 6 in 'L1 + x'")
    assert (err.source, err.line, err.column, err.expression) == ("rigid.toml", 12, 6, "L1 + x")
    assert isinstance(err, ValueError)


def test_columns_count_characters_and_leading_whitespace():
    theta = sympy.Symbol("θ")
    with pytest.raises(ExpressionError) as info:
        parse_expression("  θθ + y", {"θθ": theta})
    assert info.value.column == 8
    assert str(info.value).startswith("<string>: unknown name 'y'")
    with pytest.raises(ExpressionError) as info:
        parse_expression("(x +\n   y)", XN)
    assert "at line 2, column 4" in info.value.reason


def test_keyword_used_as_declared_name_gets_a_hint():
    with pytest.raises(ExpressionError, match="'lambda' is a Python keyword"):
        parse_expression("2*lambda", {"lambda": x})


def test_too_long_and_too_large_inputs():
    too_long = r"too long \(10001 characters, limit 10000\)"
    with pytest.raises(ExpressionError, match=too_long) as info:
        parse_expression("x" * 10_001, XN)
    assert len(str(info.value)) < 200  # the message does not echo the whole input
    balanced = "+".join("(" + "*".join(["x"] * 50) + ")" for _ in range(60))
    with pytest.raises(ExpressionError, match=r"too large \(\d+ nodes, limit 5000\)"):
        parse_expression(balanced, XN)


def test_error_is_picklable():
    with pytest.raises(ExpressionError) as info:
        parse_expression("y", XN, source="f.toml", line=3)
    copy = pickle.loads(pickle.dumps(info.value))
    assert str(copy) == str(info.value) and copy.line == 3 and copy.column == 1


def test_bad_argument_types():
    with pytest.raises(TypeError):
        parse_expression(b"x", XN)
    with pytest.raises(TypeError):
        parse_expression("x", {"x": 1.5})


# -- nothing is ever executed ---------------------------------------------

def _malicious(marker: Path) -> list[str]:
    m = repr(str(marker))
    return [
        f"__import__('os').system('touch ' + {m})",
        f"open({m}, 'w').write('x')",
        f"exec(\"open({m}, 'w')\")",
        f"eval(\"open({m}, 'w')\")",
        f"getattr(__import__('os'), 'system')('touch ' + {m})",
        f"(lambda: open({m}, 'w'))()",
        f"[open({m}, 'w') for x in ()]",
        f"[x for x in (open({m}, 'w'),)]",
        "x.__class__",
        "().__class__.__bases__[0].__subclasses__()",
        f"__builtins__['open']({m}, 'w')",
        f"f'{{open({m}, \"w\")}}'",
        f"(y := open({m}, 'w'))",
        f"sin(open({m}, 'w'))",
        f"x if open({m}, 'w') else x",
        f"{{open({m}, 'w')}}",
        f"compile(\"open({m}, 'w')\", 'f', 'exec')",
        f"__import__('subprocess').run(['touch', {m}])",
        f"sqrt(x) + open({m}, 'w').close()",
        f"x[open({m}, 'w')]",
    ]


def test_malicious_strings_are_not_executed(tmp_path, monkeypatch):
    marker = tmp_path / "MARKER"
    monkeypatch.chdir(tmp_path)

    def forbidden(*args, **kwargs):
        raise AssertionError("eval/exec/sympify called")

    # (compile stays: ast.parse itself calls it, with the AST-only flag)
    for name in ("eval", "exec"):
        monkeypatch.setattr(builtins, name, forbidden)
    monkeypatch.setattr(sympy, "sympify", forbidden)
    monkeypatch.setattr(sympy, "parse_expr", forbidden)

    attempts = _malicious(marker) + ["__import__('os').system('touch MARKER')",
                                     "open('MARKER', 'w')"]
    assert len(attempts) == 22
    for text in attempts:
        with pytest.raises(ExpressionError):
            parse_expression(text, XN)
    # valid input still parses with those functions disabled
    assert parse_expression("sin(x)**2 + 0.5", XN) == sympy.sin(x) ** 2 + sympy.Rational(1, 2)
    assert not marker.exists()
    assert list(tmp_path.iterdir()) == []


def test_module_source_has_no_eval_exec_or_sympify():
    from rpgeom.io import expression_limits

    for module in (expressions, expression_limits):
        source = Path(module.__file__).read_text(encoding="utf-8")
        for token in ("eval(", "exec(", "sympify(", "parse_expr("):
            assert token not in source, token
        imports = set(re.findall(r"^(?:from|import) ([\w.]+)", source, flags=re.M))
        assert imports <= {"__future__", "ast", "keyword", "os", "re", "unicodedata",
                           "collections.abc",
                           "sympy", "rpgeom.io.expression_limits", "rpgeom.core.limits",
                           "rpgeom.io.lookalikes"}


def test_expansion_and_call_budgets_refuse_before_expanding():
    import time

    y, z = sympy.symbols("y z")
    names = {"L1": x, "L2": y, "L3": z}
    start = time.monotonic()
    for text, reason in (("(L1+L2+L3+1)**1000", "expand to more than"),
                         ("*".join(["(L1+L2+L3+1)"] * 400), "expand to more than"),
                         ("+".join(f"sqrt(10**99+{i})" for i in range(200)), "function calls")):
        with pytest.raises(ExpressionError, match=reason):
            parse_expression(text, names)
    assert time.monotonic() - start < 5
    assert expressions.expanded_terms(sympy.expand((x + y + 1) ** 3), 10**6) == 10
    assert expressions.expanded_terms((x + y + 1) ** 3, 10**6) == 10  # C(5, 3), not expanded
    assert parse_expression("(L1+L2+1)**20", names) == (x + y + 1) ** 20


@pytest.mark.parametrize("text", ["sqrt(-1)*L1", "acos(2)*L1", "log(-1)*L1", "(-1)**(1/2)"])
def test_non_real_values_are_refused(text):
    with pytest.raises(ExpressionError, match="non-real"):
        parse_expression(text, {"L1": x})


@pytest.mark.parametrize("text, folded", [
    ("Ｌ1**2 + L2**2", "'L1'"),   # full-width L
    ("L1 + ℓam", "'lam'"),        # script small l
    ("ｓｉｎ(L1)", "'sin'"),       # full-width function name
    ("𝐋1", "'L1'"),               # mathematical bold capital L
    ("L1 + lam\u0301", "'la\u1e3f'"),  # m + combining acute: NFKC composes it to one letter
])
def test_identifiers_that_nfkc_changes_are_refused(text, folded):
    """Python's tokenizer folds identifiers by NFKC; the parser must refuse, not fold."""
    L1, L2, lam = sympy.symbols("L1 L2 lam")
    with pytest.raises(ExpressionError, match="is not plain text") as info:
        parse_expression(text, {"L1": L1, "L2": L2, "lam": lam})
    assert "column" in str(info.value)
    assert f"read it as {folded}" in str(info.value)


def test_plain_unicode_letters_are_not_refused_for_folding():
    """NFKC leaves a precomposed letter alone: it is an unknown name, not a folded one."""
    with pytest.raises(ExpressionError, match="unknown name 'é'"):
        parse_expression("é + 1", {})
