"""Safe parsing of user expressions into sympy.

System files (TOML) give Hamiltonians, Casimirs, metric entries, ... as
strings.  :func:`parse_expression` turns such a string into a sympy
expression **without executing anything**: the text is parsed by
``ast.parse(text, mode="eval")`` and the syntax tree is walked with an
explicit whitelist.  Python's evaluator, ``exec``, sympy's string
conversion functions and ``parse_expr`` are never used, so a string such as
``__import__('os').system('rm -rf ~')`` is only ever data.

Grammar
-------
::

    expr     := expr ("+" | "-") expr
              | expr ("*" | "/") expr
              | expr "**" expr
              | ("+" | "-") expr
              | "(" expr ")"
              | FUNCTION "(" expr ")"
              | NAME
              | NUMBER
    FUNCTION := sqrt | exp | log | sin | cos | tan | sinh | cosh | tanh
              | asin | acos | atan | abs
    NAME     := a key of ``names`` | pi | E
    NUMBER   := decimal int or float literal (Python syntax, e.g. 3, 0.25, 1e-3)

Operator precedence is Python's (``-x**2`` is ``-(x**2)``, ``**`` is right
associative).  ``^`` is *not* a power: it is rejected with a hint to use
``**``.  Each function takes exactly one positional argument (``log`` is
the natural logarithm; no base argument).  ``abs`` maps to ``sympy.Abs``,
``pi`` and ``E`` to ``sympy.pi`` and ``sympy.E``; a declared name shadows
these two constants.

Everything else is rejected with an :class:`ExpressionError`: attribute
access, subscripts, calls of other names or of non-names, keyword or
starred arguments, lambda, comprehensions, containers, strings and
f-strings, bytes, booleans, None, complex literals, comparisons, ``and``/
``or``/``not``, ``//``, ``%``, ``@``, bitwise operators, conditional
expressions, ``:=``, ``await``, ``yield``.

Exactness
---------
Numbers are exact.  An integer literal becomes ``sympy.Integer``; a float
literal becomes ``sympy.Rational`` of its *source text*, so ``0.1`` is
exactly ``1/10`` (not the binary double nearest to 0.1) and ``1e-3`` is
``1/1000``.  No ``sympy.Float`` is ever created.

Resource limits
---------------
The limits are fields of :class:`rpgeom.core.limits.Limits`, read when an
expression is parsed.  Parsing is cheap and bounded: at most
``max_expression_length`` characters, ``max_expression_nodes`` expression nodes and
a nesting depth of ``max_expression_depth`` (chains of ``+ -`` and of ``* /`` count
as one level, so long sums are fine).  A literal has at most
``max_expression_digits`` digits and a float literal a decimal exponent of at most
that size.  A numeric exponent must satisfy ``|k| <= max_expression_exponent``, and
a power of a number is refused *before* sympy computes it when its result would
exceed ``max_expression_number_bits`` bits; so is any numeric intermediate larger
than that.  ``9**9**9**9`` is therefore refused at once.  Results containing
``zoo``, ``nan`` or infinities (``1/0``, ``log(0)``) are refused too.  The
expanded size is bounded before anything is expanded: at most
``max_expanded_terms`` monomials (estimated by :func:`expanded_terms`) and
``max_function_calls`` function calls.  Complex values (``sqrt(-1)``,
``acos(2)``, ``I``) are refused: every quantity is real.

Identifiers
-----------
Python's parser applies Unicode NFKC normalisation to identifiers, so ``Ｌ1`` (a full-width
L), ``𝐋1``, ``ℓam`` and ``ｓｉｎ`` would silently read as ``L1``, ``lam`` and ``sin``. An
identifier that NFKC changes is refused before parsing, naming it, its column and what it
would have become: a name is the characters typed.

Examples
--------
>>> import sympy
>>> L1, I1 = sympy.symbols("L1 I1")
>>> parse_expression("L1**2/(2*I1) + 0.1*sin(L1)", {"L1": L1, "I1": I1})
sin(L1)/10 + L1**2/(2*I1)
"""

from __future__ import annotations

import ast
import keyword
import re
from collections.abc import Mapping

import sympy

from rpgeom.core.limits import limits
from rpgeom.io.expression_limits import ExpressionError, expanded_terms, shorten
from rpgeom.io.lookalikes import folded_identifiers

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "ExpressionError",
    "parse_expression",
    "expanded_terms",
]

FUNCTIONS = {
    "sqrt": sympy.sqrt,
    "exp": sympy.exp,
    "log": sympy.log,
    "sin": sympy.sin,
    "cos": sympy.cos,
    "tan": sympy.tan,
    "sinh": sympy.sinh,
    "cosh": sympy.cosh,
    "tanh": sympy.tanh,
    "asin": sympy.asin,
    "acos": sympy.acos,
    "atan": sympy.atan,
    "abs": sympy.Abs,
}
CONSTANTS = {"pi": sympy.pi, "E": sympy.E}

_OPERATORS = {
    ast.FloorDiv: "//", ast.Mod: "%", ast.MatMult: "@", ast.LShift: "<<",
    ast.RShift: ">>", ast.BitOr: "|", ast.BitXor: "^", ast.BitAnd: "&",
    ast.Not: "not", ast.Invert: "~",
}
_FORBIDDEN = {
    ast.Attribute: "attribute access",
    ast.Subscript: "subscripts (indexing)",
    ast.Lambda: "lambda",
    ast.ListComp: "comprehensions", ast.SetComp: "comprehensions",
    ast.DictComp: "comprehensions", ast.GeneratorExp: "comprehensions",
    ast.List: "lists", ast.Tuple: "tuples", ast.Set: "sets", ast.Dict: "dicts",
    ast.JoinedStr: "f-strings",
    ast.Starred: "starred expressions",
    ast.NamedExpr: "assignment expressions (:=)",
    ast.IfExp: "conditional expressions",
    ast.Compare: "comparisons",
    ast.BoolOp: "boolean operators (and/or)",
    ast.Await: "await", ast.Yield: "yield", ast.YieldFrom: "yield",
}
_FLOAT = re.compile(r"(?P<mant>[0-9_]*\.?[0-9_]*)(?:[eE](?P<exp>[+-]?[0-9_]+))?")
_UNDEFINED = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo)



class _Converter:
    def __init__(self, text, names, source, line):
        self.text, self.names, self.source, self.line = text, names, source, line
        self.limits = limits()  # one set of limits for the whole parse
        self.stripped = text.strip()
        prefix = text[: len(text) - len(text.lstrip())]
        self.line_shift = prefix.count("\n")
        self.col_shift = len(prefix.rsplit("\n", 1)[-1])

    # -- errors -----------------------------------------------------------
    def error(self, reason, lineno=None, column=None):
        """Build an error; lineno/column (1-based chars) refer to ``stripped``."""
        if column is not None:
            if lineno in (None, 1):
                column += self.col_shift
            lineno = (lineno or 1) + self.line_shift
            where = f"column {column}" if lineno == 1 else f"line {lineno}, column {column}"
            reason = f"{reason} at {where}"
        return ExpressionError(reason, self.text, self.source, self.line, column)

    def node_error(self, node, reason):
        lineno = getattr(node, "lineno", None)
        if lineno is None:
            return self.error(reason)
        raw = self.stripped.split("\n")[lineno - 1].encode("utf-8")
        column = len(raw[: node.col_offset].decode("utf-8", "replace")) + 1
        return self.error(reason, lineno, column)

    # -- driver -----------------------------------------------------------
    def parse(self):
        lim = self.limits
        if len(self.text) > lim.max_expression_length:
            size = len(self.text)
            raise self.error(f"expression is too long ({size} characters, limit "
                             f"{lim.max_expression_length})")
        if not self.stripped:
            raise self.error("empty expression")
        self.refuse_folded_identifiers()
        try:
            tree = ast.parse(self.stripped, mode="eval")
        except SyntaxError as exc:
            raise self.syntax_error(exc) from None
        except (RecursionError, MemoryError):
            reason = "expression is too complex for the parser (nested too deeply)"
            raise self.error(reason) from None
        except ValueError as exc:
            raise self.error(f"syntax error ({exc})") from None
        count = sum(isinstance(node, ast.expr) for node in ast.walk(tree))
        if count > lim.max_expression_nodes:
            raise self.error(f"expression is too large ({count} nodes, limit "
                             f"{lim.max_expression_nodes})")
        calls = sum(isinstance(node, ast.Call) for node in ast.walk(tree))
        if calls > lim.max_function_calls:
            raise self.error(f"expression has {calls} function calls (limit "
                             f"{lim.max_function_calls}, RPGEOM_MAX_FUNCTION_CALLS)")
        result = self.convert(tree.body, 0)
        terms = expanded_terms(result, lim.max_expanded_terms)
        if terms > lim.max_expanded_terms:
            raise self.error(f"expression would expand to more than {lim.max_expanded_terms} terms "
                             "(RPGEOM_MAX_EXPANDED_TERMS)")
        if result.has(*_UNDEFINED):
            raise self.error("expression is undefined (division by zero or similar)")
        for node in sympy.preorder_traversal(result):
            if isinstance(node, sympy.Expr) and not node.free_symbols and node.is_real is False:
                raise self.error(f"expression has the non-real value {shorten(str(node), 30)} "
                                 "(every quantity is real)")
        return result

    def refuse_folded_identifiers(self):
        """Refuse an identifier that NFKC normalisation would change (see the module doc)."""
        for start, word, folded in folded_identifiers(self.stripped):
            head = self.stripped[:start]
            lineno = head.count("\n") + 1
            column = start - (head.rfind("\n") + 1) + 1
            raise self.error(f"identifier {shorten(word, 30)} is not plain text: Python "
                             f"would read it as {shorten(folded, 30)} (look-alike "
                             "characters are not folded; type the name as declared)",
                             lineno, column)

    def syntax_error(self, exc):
        reason = f"syntax error ({exc.msg})"
        hits = [n for n in self.names
                if keyword.iskeyword(n) and re.search(rf"\b{n}\b", self.stripped)]
        if hits:
            reason += (f"; {', '.join(map(repr, hits))} is a Python keyword"
                       " and cannot be used as a name")
        if exc.offset:
            return self.error(reason, exc.lineno, exc.offset)
        return self.error(reason)

    # -- tree walk --------------------------------------------------------
    def convert(self, node, depth):
        if depth > self.limits.max_expression_depth:
            raise self.node_error(node, "expression is nested too deeply (limit "
                                        f"{self.limits.max_expression_depth})")
        if isinstance(node, ast.Constant):
            return self.constant(node)
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.BinOp):
            return self.binop(node, depth)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return -self.convert(node.operand, depth + 1)
            if isinstance(node.op, ast.UAdd):
                return self.convert(node.operand, depth + 1)
            raise self.node_error(node, f"operator '{_OPERATORS[type(node.op)]}' is not allowed")
        if isinstance(node, ast.Call):
            return self.call(node, depth)
        what = _FORBIDDEN.get(type(node), f"{type(node).__name__} expressions")
        verb = "is" if what in ("attribute access", "lambda", "await", "yield") else "are"
        raise self.node_error(node, f"{what} {verb} not allowed")

    def constant(self, node):
        value = node.value
        if isinstance(value, bool):
            raise self.node_error(node, f"boolean literal {value} is not allowed")
        if isinstance(value, int):
            most = self.limits.max_expression_digits
            if abs(value) >= 10**most:
                raise self.node_error(node, f"number has more than {most} digits")
            return sympy.Integer(value)
        if isinstance(value, float):
            literal = (ast.get_source_segment(self.stripped, node) or "").replace("_", "")
            match = _FLOAT.fullmatch(literal)
            if match is None:
                raise self.node_error(node, f"unsupported number {literal!r}")
            digits = sum(c.isdigit() for c in match["mant"])
            exp = (match["exp"] or "0").lstrip("+-").lstrip("0") or "0"
            most = self.limits.max_expression_digits
            if digits > most or len(exp) > 3 or int(exp) > most:
                raise self.node_error(node, f"number {shorten(literal, 30)} is too long or too "
                                            f"large (limit {most} digits and exponent)")
            return sympy.Rational(literal)
        kind = {complex: "complex numbers", str: "strings", bytes: "bytes"}.get(type(value))
        if kind is None:
            raise self.node_error(node, f"{value!r} is not allowed")
        raise self.node_error(node, f"{kind} are not allowed")

    def name(self, node):
        if node.id in self.names:
            return self.names[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        declared = ", ".join(self.names) or "none"
        raise self.node_error(node, f"unknown name '{node.id}' (declared: {declared})")

    def binop(self, node, depth):
        op = type(node.op)
        if op in (ast.Add, ast.Sub, ast.Mult, ast.Div):
            # flatten the left spine of a chain of + - (or * /) iteratively
            group = (ast.Add, ast.Sub) if op in (ast.Add, ast.Sub) else (ast.Mult, ast.Div)
            top, items = node, []
            while isinstance(node, ast.BinOp) and isinstance(node.op, group):
                right = self.convert(node.right, depth + 1)
                if isinstance(node.op, ast.Sub):
                    right = -right
                elif isinstance(node.op, ast.Div):
                    if right == 0:
                        raise self.node_error(node.right, "division by zero")
                    right = self.power(node.right, right, sympy.Integer(-1))
                items.append(right)
                node = node.left
            items.append(self.convert(node, depth + 1))
            items.reverse()
            combine = sympy.Add if group[0] is ast.Add else sympy.Mul
            return self.check_size(top, combine(*items))
        if op is ast.Pow:
            base = self.convert(node.left, depth + 1)
            exponent = self.convert(node.right, depth + 1)
            return self.power(node, base, exponent)
        hint = " (use ** for powers)" if op is ast.BitXor else ""
        raise self.node_error(node, f"operator '{_OPERATORS[op]}' is not allowed{hint}")

    def power(self, node, base, exponent):
        if exponent.is_Number:
            if abs(exponent) > self.limits.max_expression_exponent:
                raise self.node_error(node, f"exponent {shorten(str(exponent), 30)} is too large "
                                            f"(limit {self.limits.max_expression_exponent})")
            if base.is_Rational:
                bits = max(abs(base.p).bit_length(), base.q.bit_length())
                most = self.limits.max_expression_number_bits
                if bits * abs(float(exponent)) > most:
                    raise self.node_error(node, "power of a number is too large "
                                                f"(limit {most} bits)")
        return self.check_size(node, sympy.Pow(base, exponent))

    def check_size(self, node, value):
        most = self.limits.max_expression_number_bits
        if value.is_Rational and max(abs(value.p), value.q).bit_length() > most:
            raise self.node_error(node, f"number is too large (limit {most} bits)")
        return value

    def call(self, node, depth):
        func = node.func
        if isinstance(func, ast.Attribute):
            raise self.node_error(func, f"attribute access is not allowed ('.{func.attr}')")
        allowed = ", ".join(FUNCTIONS)
        if not isinstance(func, ast.Name):
            raise self.node_error(func, f"only named functions can be called (allowed: {allowed})")
        if func.id not in FUNCTIONS:
            raise self.node_error(func, f"function '{func.id}' is not allowed (allowed: {allowed})")
        if node.keywords:
            raise self.node_error(node, f"keyword arguments are not allowed in call of '{func.id}'")
        starred = [arg for arg in node.args if isinstance(arg, ast.Starred)]
        if starred:
            raise self.node_error(starred[0], "starred arguments are not allowed")
        if len(node.args) != 1:
            raise self.node_error(node, f"function '{func.id}' takes exactly 1 argument "
                                        f"({len(node.args)} given)")
        return self.check_size(node, FUNCTIONS[func.id](self.convert(node.args[0], depth + 1)))


def parse_expression(text: str, names: Mapping[str, sympy.Basic], *,
                     source: str = "<string>", line: int | None = None) -> sympy.Expr:
    """Parse ``text`` into a sympy expression using the restricted grammar.

    Parameters
    ----------
    text : str
        The expression, e.g. ``"L1**2/(2*I1) + L2**2/(2*I2)"``.  Leading and
        trailing whitespace is ignored.
    names : Mapping[str, sympy.Basic]
        The declared names (coordinates, parameters) and the sympy
        expressions (usually symbols) they stand for.  Values must be
        ``sympy.Expr`` instances.
    source : str, optional
        Origin used in error messages, e.g. the TOML file name.
    line : int, optional
        Line of the expression in ``source``, used in error messages.

    Returns
    -------
    sympy.Expr
        The expression, built with sympy's ordinary automatic evaluation.

    Raises
    ------
    ExpressionError
        If the text is not valid Python syntax, uses anything outside the
        whitelist, or exceeds a resource limit.
    TypeError
        If ``text`` is not a string or a value of ``names`` is not a sympy
        expression.
    """
    if not isinstance(text, str):
        raise TypeError(f"expression must be a string, not {type(text).__name__}")
    for key, value in names.items():
        if not isinstance(key, str) or not isinstance(value, sympy.Expr):
            raise TypeError(f"names[{key!r}] must map a string to a sympy expression, "
                            f"got {value!r}")
    return _Converter(text, dict(names), source, line).parse()
