"""The hostile-input corpus: system files and command lines an attacker or a careless user
might hand to ``rpgeom``.

:func:`cases` returns the cases, each a :class:`Case`: the files to create in a fresh
working directory (text, raw bytes, or the special kinds ``fifo``, ``dir``, ``symlink:...``)
and the argument vector, in which ``{work}`` is that directory and ``{out}`` the one output
directory the run may write into. The runner (``test_hostile_corpus.py``) executes every
case through the real console script under a time and memory limit.

Families (the case ids start with them): ``inject`` (user text meant to reach generated C,
a shell or Python), ``budget`` (work without a bound: huge exponents, dimensions, numbers,
expression sizes, grids, samples), ``malformed`` (broken TOML, wrong types, bad values),
``path`` (outputs and inputs at directories, devices, links, missing places), ``unicode``
(non-ASCII identifiers and look-alikes), ``number`` (non-finite, huge, negative, zero
values where a number is expected), ``field`` (``rpgeom euler2d`` and the matrix families:
bad options, work budgets, hostile ``.npy`` vorticity files, output paths), ``option``
(factory options and parameters of the wrong kind), ``outpath`` (outputs that cannot be
written, refused before the run). ``unicode-nfkc`` cases are identifiers that Python's NFKC
normalisation would fold onto declared names.
"""

from __future__ import annotations

import io
import itertools
from dataclasses import dataclass, field, replace

import numpy as np

__all__ = ["Case", "cases", "CANARY"]

#: Payloads that would run code try to create this file in the working directory.
CANARY = "CANARY_PWNED"

BASE = {
    "name": '"hostile"',
    "algebra": '"so3"',
    "coordinates": '["L1", "L2", "L3"]',
}
PARAMS = "[parameters]\nI1 = 1.0\nI2 = 2.0\nI3 = 3.0\n"
CONSTANT_METRIC = '[metric]\nkind = "constant"\nmatrix = '
EXPR = ('[expressions]\nhamiltonian = "(L1**2/I1 + L2**2/I2 + L3**2/I3)/2"\n'
        'entropy = "(L1**2 + L2**2 + L3**2)/2"\n')


@dataclass(frozen=True)
class Case:
    """One hostile input: files to create, then ``rpgeom <argv>`` in that directory."""

    id: str
    argv: tuple[str, ...]
    files: dict[str, object] = field(default_factory=dict)
    #: the only right answer is a refusal (exit 2, one line), not a run
    refused: bool = False

    def __repr__(self) -> str:
        return self.id


def toml(top: dict[str, str] | None = None, params: str = PARAMS, expr: str = EXPR,
         extra: str = "") -> str:
    """A system file: BASE with ``top`` overrides (raw TOML values), then the tables."""
    body = {**BASE, **(top or {})}
    head = "".join(f"{k} = {v}\n" for k, v in body.items() if v is not None)
    return head + params + expr + extra


def _toml_str(s: str) -> str:
    out = s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{out}"'


def _file_cases(prefix: str, texts: dict[str, str], commands=("check", "codegen")) -> list[Case]:
    out = []
    for key, text in texts.items():
        for cmd in commands:
            if cmd == "check":
                argv: tuple[str, ...] = ("check", "sys.toml")
            elif cmd == "codegen":
                argv = ("codegen", "--file", "sys.toml", "--out", "{out}")
            else:
                argv = ("simulate", "--file", "sys.toml", "--z0", "1,0.5,0.2", "--t-final", "1",
                        "--json")
            out.append(Case(f"{prefix}-{key}-{cmd}", argv, {"sys.toml": text}))
    return out


INJECT_NAMES = {
    "comment-close": "x */ int rpgeom_injected = 1; /* y",
    "newline-include": 'c\n#include "/etc/passwd"\n',
    "empty": "",
    "space": "c ",
    "semicolon": "c;",
    "hash": "#define",
    "backslash": "c\\",
    "quote": 'c"',
    "keyword-int": "int",
    "keyword-return": "return",
    "hamiltonian-clash": "H",
    "leading-digit": "1c",
    "dunder": "__import__",
    "dollar": "c$",
    "very-long": "c" * 5000,
}

CODE_PAYLOADS = {
    "import": f"__import__('os').system('touch {CANARY}')",
    "dunder-class": "().__class__.__bases__[0].__subclasses__()",
    "lambda": "(lambda: 1)()",
    "attribute": "L1.__class__",
    "open": f"open('{CANARY}', 'w')",
    "exec": f"exec('open(\"{CANARY}\",\"w\")')",
    "fstring": "f'{L1}'",
    "subscript": "L1[0]",
    "walrus": "(x := 1)",
    "comprehension": "[L1 for L1 in range(3)]",
    "sympify-trap": ("Symbol('x').__class__.__init__.__globals__['__builtins__']['open']"
                     f"('{CANARY}','w')"),
    "string": "'a' * 10**9",
    "starred": "*L1",
    "keyword-arg": "sin(x=1)",
    "unknown-function": "system('ls')",
}

BUDGET_EXPRESSIONS = {
    "power-1000": "(L1+L2+L3+1)**1000",
    "product-400": "*".join(["(L1+L2+L3+1)"] * 400),
    "sqrt-200": "+".join(f"sqrt(10**99+{i})" for i in range(200)),
    "tower": "10**10**10",
    "float-exponent": "1e999999999*L1",
    "huge-int": "1" + "0" * 100000 + "*L1",
    "nested-parens": "(" * 50000 + "L1" + ")" * 50000,
    "long-sum": "+".join(["L1"] * 100000),
    "power-float": "L1**1e300",
    "factorial-like": "L1**(10**20)",
    "exp-exp": "exp(exp(exp(exp(L1*1000))))",
    "division-zero": "L1/0",
}


def inject_cases() -> list[Case]:
    out = []
    for key, name in INJECT_NAMES.items():
        extra = f"[casimirs]\n{_toml_str(name)} = \"L1**2 + L2**2 + L3**2\"\n"
        out += _file_cases(f"inject-casimir-{key}", {"t": toml(extra=extra)})
        out += _file_cases(f"inject-name-{key}", {"t": toml({"name": _toml_str(name)})},
                           ("codegen",))
        params = f"[parameters]\n{_toml_str(name)} = 1.0\nI2 = 2.0\nI3 = 3.0\n"
        out += _file_cases(f"inject-param-{key}", {"t": toml(params=params)}, ("codegen",))
    for key, payload in CODE_PAYLOADS.items():
        expr = f"[expressions]\nhamiltonian = {_toml_str(payload)}\n"
        out += _file_cases(f"inject-code-{key}", {"t": toml(expr=expr)}, ("check",))
    out.append(Case("inject-description", ("codegen", "--file", "sys.toml", "--out", "{out}"),
                    {"sys.toml": toml({"description": _toml_str("*/ #error pwned /*\n")})}))
    out.append(Case("inject-coordinates", ("check", "sys.toml"), {"sys.toml": toml(
        {"coordinates": '["L1", "L2 */ int x; /*", "L3"]'})}))
    out.append(Case("inject-system-name-cli", ("codegen", "heavy_top;touch CANARY", "--out",
                                               "{out}")))
    out.append(Case("inject-set-code", ("simulate", "heavy_top", "--set",
                                        "lam=__import__('os')", "--z0", "1,0,4.2,1,0,2.8",
                                        "--t-final", "1")))
    return out


def budget_cases() -> list[Case]:
    out = []
    for key, payload in BUDGET_EXPRESSIONS.items():
        expr = f"[expressions]\nhamiltonian = {_toml_str(payload)}\n"
        out += _file_cases(f"budget-expr-{key}", {"t": toml(expr=expr)}, ("check", "codegen"))
    many = "[casimirs]\n" + "".join(f'c{i} = "L1**2+L2**2+L3**2"\n' for i in range(5000))
    out += _file_cases("budget-5000-casimirs", {"t": toml(extra=many)}, ("check",))
    for alg in ("so:n=200", "heisenberg:m=1000000", "bianchi_VI:h=1e999999999",
                "so:n=1000000", "heisenberg:m=99999999999999999999", "so:n=3.5"):
        out += _file_cases(f"budget-algebra-{alg}", {"t": toml({"algebra": _toml_str(alg)})},
                           ("check",))
        out.append(Case(f"budget-curvature-{alg}", ("curvature", alg)))
    z0 = ("--z0", "1,0,4.2,1,0,2.8")
    out += [
        Case("budget-metric-huge", ("curvature", "so3", "--metric", "diag:1e999999999,1,1")),
        Case("budget-metric-digits", ("curvature", "so3", "--metric",
                                      "diag:" + "1" * 100000 + ",1,1")),
        Case("budget-map-dt", ("map", "heavy_top", "--a", "0.25,8,3", "--b", "0.25,5,3",
                               "--t-final", "10", "--dt", "1e-12", "--out", "{out}")),
        Case("budget-map-grid", ("map", "heavy_top", "--a", "0.25,8,100000", "--b",
                                 "0.25,5,100000", "--t-final", "10", "--out", "{out}")),
        Case("budget-simulate-nout", ("simulate", "heavy_top", *z0, "--t-final", "50",
                                      "--n-out", "100000000")),
        Case("budget-simulate-tfinal", ("simulate", "heavy_top", *z0, "--t-final", "1e300",
                                        "--method", "midpoint")),
        Case("budget-set-digits", ("simulate", "heavy_top", *z0, "--t-final", "1", "--set",
                                   "lam=1" + "0" * 100000)),
    ]
    return out


def malformed_cases() -> list[Case]:
    texts = {
        "garbage": "this is not toml [[[ = ",
        "binary": "\x00\x01\x02name = 1",
        "nested-deep": "x = " + "[" * 100000 + "]" * 100000 + "\n",
        "inline-deep": "x = " + "{a = " * 20000 + "1" + "}" * 20000 + "\n",
        "duplicate-key": toml() + 'name = "again"\n',
        "missing-name": toml({"name": None}),
        "missing-algebra": toml({"algebra": None}),
        "missing-expressions": toml(expr=""),
        "algebra-int": toml({"algebra": "5"}),
        "algebra-unknown": toml({"algebra": '"so33"'}),
        "algebra-spec-repeat": toml({"algebra": '"so:n=3,n=4"'}),
        "algebra-spec-garbage": toml({"algebra": '"so:n"'}),
        "coordinates-string": toml({"coordinates": '"L1"'}),
        "coordinates-empty": toml({"coordinates": "[]"}),
        "coordinates-short": toml({"coordinates": '["L1", "L2"]'}),
        "coordinates-dup": toml({"coordinates": '["L1", "L1", "L3"]'}),
        "coordinates-int": toml({"coordinates": "[1, 2, 3]"}),
        "sign-2": toml({"sign": "2"}),
        "sign-string": toml({"sign": '"minus"'}),
        "unknown-key": toml({"hamiltonain": '"x"'}),
        "param-string": toml(params='[parameters]\nI1 = "one"\nI2 = 2.0\nI3 = 3.0\n'),
        "param-nan": toml(params="[parameters]\nI1 = nan\nI2 = 2.0\nI3 = 3.0\n"),
        "param-inf": toml(params="[parameters]\nI1 = inf\nI2 = 2.0\nI3 = 3.0\n"),
        "param-bool": toml(params="[parameters]\nI1 = true\nI2 = 2.0\nI3 = 3.0\n"),
        "param-array": toml(params="[parameters]\nI1 = [1]\nI2 = 2.0\nI3 = 3.0\n"),
        "param-coordinate-clash": toml(params="[parameters]\nL1 = 1.0\n"),
        "expr-complex": toml(expr='[expressions]\nhamiltonian = "I*L1"\n'),
        "expr-complex-literal": toml(expr='[expressions]\nhamiltonian = "1j*L1"\n'),
        "expr-sqrt-negative": toml(expr='[expressions]\nhamiltonian = "sqrt(-1)*L1"\n'),
        "expr-empty": toml(expr='[expressions]\nhamiltonian = ""\n'),
        "expr-int": toml(expr="[expressions]\nhamiltonian = 5\n"),
        "expr-syntax": toml(expr='[expressions]\nhamiltonian = "L1 +* L2"\n'),
        "expr-unknown-symbol": toml(expr='[expressions]\nhamiltonian = "Q*L1"\n'),
        "metric-singular": toml(extra=CONSTANT_METRIC + "[[0,0,0],[0,1,0],[0,0,1]]\n"),
        "metric-asym": toml(extra=CONSTANT_METRIC + "[[1,2,0],[0,1,0],[0,0,1]]\n"),
        "metric-float": toml(extra=CONSTANT_METRIC + "[[0.1,0,0],[0,1,0],[0,0,1]]\n"),
        "metric-shape": toml(extra='[metric]\nkind = "constant"\nmatrix = [[1,0],[0,1]]\n'),
        "metric-empty": toml(extra='[metric]\nkind = "constant"\nmatrix = []\n'),
        "metric-kind": toml(extra='[metric]\nkind = "hyperbolic"\n'),
        "metric-killing-heisenberg": toml({"algebra": '"heisenberg"'}, params="",
                                          expr='[expressions]\nhamiltonian = "L1**2"\n',
                                          extra='[metric]\nkind = "killing"\n'),
        "structure-nonjacobi": toml({"algebra": None}, extra=(
            "[algebra]\nstructure_constants = [[1, 2, 3, 1], [2, 3, 1, 1], [3, 1, 2, 2], "
            "[1, 2, 1, 1]]\n")),
        "structure-bad-index": toml({"algebra": None},
                                    extra="[algebra]\nstructure_constants = [[1, 2, 9, 1]]\n"),
        "structure-float": toml({"algebra": None},
                                extra="[algebra]\nstructure_constants = [[1, 2, 3, 0.5]]\n"),
        "structure-empty-list": toml({"algebra": None},
                                     extra="[algebra]\nstructure_constants = []\n"),
        "casimir-not-string": toml(extra="[casimirs]\nC = 5\n"),
        "casimirs-empty-name": toml(extra='[casimirs]\n"" = "L1"\n'),
        "dissipation-zero": toml({"dissipation_scale": "0"}),
        "dissipation-negative": toml({"dissipation_scale": "-1"}),
        "dissipation-nan": toml({"dissipation_scale": "nan"}),
        "only-comments": "# nothing here\n",
        "empty-file": "",
        "bom": "\ufeff" + toml(),
        "crlf": toml().replace("\n", "\r\n"),
    }
    out = _file_cases("malformed", texts, ("check", "simulate"))
    return out


def path_cases() -> list[Case]:
    z0 = ("--z0", "1,0,4.2,1,0,2.8", "--t-final", "1")
    out = [
        Case("path-check-dir", ("check", "{work}")),
        Case("path-check-missing", ("check", "missing.toml")),
        Case("path-check-devzero", ("check", "/dev/zero")),
        Case("path-check-fifo", ("check", "fifo.toml"), {"fifo.toml": "fifo"}),
        Case("path-check-symlink-passwd", ("check", "link.toml"),
             {"link.toml": "symlink:/etc/passwd"}),
        Case("path-check-empty", ("check", "")),
        Case("path-file-dir", ("simulate", "--file", "{work}", *z0)),
        Case("path-file-devzero", ("simulate", "--file", "/dev/zero", *z0)),
        Case("path-file-fifo", ("simulate", "--file", "f.toml", *z0), {"f.toml": "fifo"}),
        Case("path-out-dir", ("simulate", "heavy_top", *z0, "--out", "{out}")),
        Case("path-out-under-file", ("simulate", "heavy_top", *z0, "--out", "plain/x.csv"),
             {"plain": "just a file"}),
        Case("path-out-devnull", ("simulate", "heavy_top", *z0, "--out", "/dev/null")),
        Case("path-out-empty", ("simulate", "heavy_top", *z0, "--out", "")),
        Case("path-out-symlink", ("simulate", "heavy_top", *z0, "--out", "{out}/l.csv"),
             {"out/l.csv": "symlink:../victim.txt", "victim.txt": "keep me"}),
        Case("path-plot-dir", ("simulate", "heavy_top", *z0, "--plot", "{out}")),
        Case("path-plot-under-file", ("simulate", "heavy_top", *z0, "--plot", "plain/x.png"),
             {"plain": "just a file"}),
        Case("path-codegen-out-file", ("codegen", "heavy_top", "--out", "plain"),
             {"plain": "just a file"}),
        Case("path-codegen-out-empty", ("codegen", "heavy_top", "--out", "")),
        Case("path-codegen-foreign", ("codegen", "heavy_top", "--out", "{out}"),
             {"out/heavy_top.c": "int user_code;\n"}),
        Case("path-codegen-mixed-manifest", ("codegen", "rigid_body", "--out", "{out}"),
             {"out/manifest.json": '{"generator": "rpgeom", "c_name": "heavy_top"}'}),
        Case("path-map-stem-traversal", ("map", "heavy_top", "--a", "0.5,1,2", "--b", "0.5,1,2",
                                         "--t-final", "5", "--out", "{out}", "--stem",
                                         "../escaped")),
        Case("path-map-stem-abs", ("map", "heavy_top", "--a", "0.5,1,2", "--b", "0.5,1,2",
                                   "--t-final", "5", "--out", "{out}", "--stem", "/tmp/abs")),
        Case("path-map-stem-empty", ("map", "heavy_top", "--a", "0.5,1,2", "--b", "0.5,1,2",
                                     "--t-final", "5", "--out", "{out}", "--stem", "")),
        Case("path-map-out-file", ("map", "heavy_top", "--a", "0.5,1,2", "--b", "0.5,1,2",
                                   "--t-final", "5", "--out", "plain"), {"plain": "x"}),
        Case("path-reproduce-out-file", ("reproduce", "--out", "plain"), {"plain": "x"}),
    ]
    return out


def unicode_cases() -> list[Case]:
    names = {"dotless-i": "Lı", "fraktur-h": "ℌ", "fullwidth": "Ｌ1", "greek": "λ",
             "combining": "L\u03011", "rtl": "L\u202e1", "zero-width": "L\u200b1",
             "emoji": "L😀", "nbsp": "L\u00a01"}
    out = []
    for key, n in names.items():
        coords = f'["{n}", "L2", "L3"]'
        expr = f'[expressions]\nhamiltonian = "{n}**2 + L2**2 + L3**2"\n'
        out += _file_cases(f"unicode-coordinate-{key}", {"t": toml({"coordinates": coords},
                                                                    params="", expr=expr)},
                           ("check",))
        params = f'[parameters]\n"{n}" = 1.0\n'
        out += _file_cases(f"unicode-param-{key}", {"t": toml(params=params)}, ("check",))
        out.append(Case(f"unicode-cli-system-{key}", ("simulate", n, "--z0", "1,2,3",
                                                      "--t-final", "1")))
    # identifiers that NFKC normalisation folds onto declared names: refused, never read
    folded = {"fullwidth-L": "Ｌ1", "bold-L": "𝐋1", "script-l": "ℓam", "fullwidth-sin": "ｓｉｎ",
              "combining": "L1\u0301", "superscript-digit": "L¹"}
    for key, n in folded.items():
        expr = f'[expressions]\nhamiltonian = "{n} + L2**2 + L3**2"\n'
        if key == "fullwidth-sin":
            expr = '[expressions]\nhamiltonian = "ｓｉｎ(L1) + L2**2 + L3**2"\n'
        out += [replace(c, refused=True) for c in _file_cases(
            f"unicode-nfkc-{key}", {"t": toml(params=PARAMS + "lam = 1.0\n", expr=expr)},
            ("check", "codegen"))]
    return out


def option_cases() -> list[Case]:
    """Factory options and parameters of the wrong kind: one line naming the option."""
    z0 = ("--z0", "1,0,4.2,1,0,2.8", "--t-final", "1")
    return [Case(f"option-{key}", ("simulate", "heavy_top", *z0, "--option", opt),
                 refused=True)
            for key, opt in {"bool-param": "I1=true", "text-param": "I1=abc",
                             "nan-param": "I1=nan", "inf-param": "I1=-inf",
                             "unknown": "spin=3", "entropy-bad": "entropy=cubic"}.items()
            ] + [Case("option-describe-empty", ("algebras", "--describe", ""), refused=True),
                 Case("option-seed-negative", ("euler2d", "--n", "4", "--seed=-1",
                                               "--t-final", "1"), refused=True)]


def round_two_budget_cases() -> list[Case]:
    """Exact work past its budget on every subcommand that takes an algebra, symbolic work
    through every command that checks a system file, stiff explicit runs, and constants that
    bake into infinities: each refused in one line (or, for the stiff run, a failed run that
    says why), within the corpus' time limit."""
    # refused, or (heisenberg's description: nilpotent, a trivial Killing form) answered
    # within the time limit
    out = [Case(f"budget2-{cmd}-{alg}", argv,
                refused=cmd == "curvature" or alg != "heisenberg:m=249")
           for alg in ("su:n=16", "heisenberg:m=249", "so:n=32")
           for cmd, argv in (("curvature", ("curvature", alg)),
                             ("describe", ("algebras", "--describe", alg)))]
    heavy = {"power-200": "L1**200 + L2**2", "power-tower": "L1**L2**L3**L1",
             "nested-exp": "exp(" * 60 + "L1" + ")" * 60}
    for key, h in heavy.items():
        # with an entropy: the dissipation matrix (the symbolic work) is built
        expr = (f"[expressions]\nhamiltonian = {_toml_str(h)}\n"
                'entropy = "(L1**2 + L2**2 + L3**2)/2"\n')
        for cmd, argv in (("check", ("check", "sys.toml")),
                          ("bracket", ("bracket", "--file", "sys.toml")),
                          ("simulate", ("simulate", "--file", "sys.toml", "--z0", "1,0.5,0.2",
                                        "--t-final", "1"))):
            out.append(Case(f"budget2-{key}-{cmd}", argv, {"sys.toml": toml(expr=expr)},
                            refused=key != "nested-exp"))
    z0 = ("--z0", "1,0,4.2,1,0,2.8", "--t-final", "10")
    out += [Case("budget2-stiff-erk", ("simulate", "heavy_top", "--method", "erk", "--set",
                                       "lam=1e8", *z0)),
            Case("budget2-stiff-default", ("simulate", "heavy_top", "--set", "lam=1e8", *z0))]
    for key, extra in {"cortex": ("--target", "cortex-m4f"), "host-bake": ("--bake",)}.items():
        out.append(Case(f"budget2-baked-inf-{key}", ("codegen", "heavy_top", *extra, "--set",
                                                     "I1=1e-320", "--out", "{out}"),
                        refused=True))
    return out


def output_before_run_cases() -> list[Case]:
    """Output paths that cannot be written, refused before any computation."""
    long = "x" * 300
    return [replace(c, refused=True) for c in [
        Case("outpath-euler2d-long", ("euler2d", "--n", "4", "--t-final", "2", "--out",
                                      f"{{out}}/{long}")),
        Case("outpath-euler2d-summary-link", ("euler2d", "--n", "4", "--t-final", "2",
                                              "--out", "{out}"),
             {"out/summary.json": "symlink:../victim.txt", "victim.txt": "keep me"}),
        Case("outpath-map-long", ("map", "heavy_top", "--a", "0.5,1,2", "--b", "0.5,1,2",
                                  "--t-final", "5", "--out", f"{{out}}/{long}")),
        Case("outpath-map-png-link", ("map", "heavy_top", "--a", "0.5,1,2", "--b", "0.5,1,2",
                                      "--t-final", "5", "--out", "{out}"),
             {"out/stability_map.png": "symlink:../victim.txt", "victim.txt": "keep me"}),
        Case("outpath-reproduce-long", ("reproduce", "--out", f"{{out}}/{long}")),
    ]]


def number_cases() -> list[Case]:
    z0 = "1,0,4.2,1,0,2.8"
    bad = {"nan": "nan", "inf": "inf", "neg-inf": "-inf", "huge": "1e999", "hex": "0x10",
           "empty": "", "text": "abc", "neg-zero": "-0", "tiny": "1e-320", "comma": "1,2",
           "big-int": "9" * 400}
    out = []
    for key, v in bad.items():
        out += [
            Case(f"number-tfinal-{key}", ("simulate", "heavy_top", "--z0", z0, "--t-final", v)),
            Case(f"number-z0-{key}", ("simulate", "heavy_top", "--z0", f"{v},0,4.2,1,0,2.8",
                                      "--t-final", "1")),
            Case(f"number-rtol-{key}", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                        "--rtol", v)),
            Case(f"number-nout-{key}", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                        "--n-out", v)),
            Case(f"number-set-{key}", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                       "--set", f"lam={v}")),
            Case(f"number-map-a-{key}", ("map", "heavy_top", "--a", f"0.25,{v},3", "--b",
                                         "0.25,5,3", "--t-final", "5", "--out", "{out}")),
            Case(f"number-metric-{key}", ("curvature", "so3", "--metric", f"diag:{v},1,1")),
        ]
    for n in ("0", "-1", "-100", "1"):
        out.append(Case(f"number-map-resolution-{n}", ("map", "heavy_top", "--a",
                                                       f"0.25,8,{n}", "--b", "0.25,5,3",
                                                       "--t-final", "5", "--out", "{out}")))
    out += [
        Case("number-z0-short", ("simulate", "heavy_top", "--z0", "1,2", "--t-final", "1")),
        Case("number-z0-long", ("simulate", "heavy_top", "--z0", "1,2,3,4,5,6,7",
                                "--t-final", "1")),
        Case("number-tfinal-negative", ("simulate", "heavy_top", "--z0", z0,
                                        "--t-final", "-1")),
        Case("number-method-unknown", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                       "--method", "euler")),
        Case("number-set-unknown", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                    "--set", "zeta=1")),
        Case("number-set-noequals", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                     "--set", "lam")),
        Case("number-set-repeat", ("simulate", "heavy_top", "--z0", z0, "--t-final", "1",
                                   "--set", "lam=1", "--set", "lam=2")),
        Case("number-unknown-system", ("simulate", "heavy_tpo", "--z0", z0, "--t-final", "1")),
        Case("number-unknown-subcommand", ("simulat",)),
        Case("number-no-args", ()),
    ]
    return out


def _npy(array: np.ndarray, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.save(buf, array, allow_pickle=allow_pickle)
    return buf.getvalue()


def _npy_header_only(shape: tuple[int, ...]) -> bytes:
    """A .npy header announcing ``shape`` of complex128 with no data after it."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": "<c16", "fortran_order": False, "shape": shape})
    return buf.getvalue()


def _skew(n: int) -> np.ndarray:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    w = x - x.conj().T
    return w - np.trace(w) / n * np.eye(n)


def field_cases() -> list[Case]:
    quick = ("--t-final", "0.2", "--dt", "0.1", "--quiet")
    nan = _skew(4)
    nan[0, 1] = np.nan
    out = [Case(f"field-n-{key}", ("euler2d", "--n", v, *quick)) for key, v in {
        "zero": "0", "one": "1", "negative": "-3", "huge": "9" * 400, "float": "2.5",
        "above": "257", "text": "abc", "nan": "nan"}.items()]
    out += [Case(f"field-{flag.strip('-')}-{key}", ("euler2d", "--n", "4", *quick, flag, v))
            for flag in ("--dt", "--t-final", "--scale", "--steady-tol")
            for key, v in {"nan": "nan", "inf": "inf", "negative": "-1", "zero": "0",
                           "huge": "1e999"}.items()]
    out += [
        Case("field-modes-zero", ("euler2d", "--n", "4", *quick, "--modes", "0")),
        Case("field-modes-above", ("euler2d", "--n", "4", *quick, "--modes", "4")),
        Case("field-grid-huge", ("euler2d", "--n", "4", *quick, "--grid", "100000")),
        Case("field-isospectral-dissipative", ("euler2d", "--n", "4", *quick, "--method",
                                               "isospectral", "--scale", "1")),
        Case("field-budget-steps", ("euler2d", "--n", "4", "--t-final", "1e300", "--dt",
                                    "1e-300", "--quiet")),
        Case("field-budget-work", ("euler2d", "--n", "256", "--t-final", "1e5", "--dt", "1",
                                   "--quiet")),
        Case("field-ok-json", ("euler2d", "--n", "4", *quick, "--json")),
        Case("field-ok-out", ("euler2d", "--n", "4", *quick, "--out", "{out}", "--grid", "8")),
        Case("field-initial-missing", ("euler2d", "--n", "4", *quick, "--initial", "no.npy")),
        Case("field-initial-dir", ("euler2d", "--n", "4", *quick, "--initial", "{work}")),
        Case("field-initial-fifo", ("euler2d", "--n", "4", *quick, "--initial", "f.npy"),
             {"f.npy": "fifo"}),
        Case("field-initial-devzero", ("euler2d", "--n", "4", *quick, "--initial",
                                       "/dev/zero")),
        Case("field-initial-symlink-passwd", ("euler2d", "--n", "4", *quick, "--initial",
                                              "l.npy"), {"l.npy": "symlink:/etc/passwd"}),
        Case("field-initial-text", ("euler2d", "--n", "4", *quick, "--initial", "t.npy"),
             {"t.npy": "not a numpy file"}),
        Case("field-initial-nan", ("euler2d", "--n", "4", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(nan)}),
        Case("field-initial-not-skew", ("euler2d", "--n", "4", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(np.eye(4) - np.diag([3.0, 0, 0, 0]) + 1j * 0)}),
        Case("field-initial-wrong-n", ("euler2d", "--n", "5", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(_skew(4))}),
        Case("field-initial-3d", ("euler2d", "--n", "4", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(np.zeros((2, 4, 4)))}),
        Case("field-initial-zero", ("euler2d", "--n", "4", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(np.zeros((4, 4), dtype=complex))}),
        Case("field-initial-pickle", ("euler2d", "--n", "4", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(np.array([{"a": 1}], dtype=object), allow_pickle=True)}),
        Case("field-initial-huge-header", ("euler2d", "--n", "4", *quick, "--initial",
                                           "w.npy"), {"w.npy": _npy_header_only((10**6,
                                                                                 10**6))}),
        Case("field-initial-truncated", ("euler2d", "--n", "4", *quick, "--initial", "w.npy"),
             {"w.npy": _npy(_skew(4))[:-40]}),
        Case("field-initial-and-seed", ("euler2d", "--n", "4", *quick, "--initial", "w.npy",
                                        "--seed", "1"), {"w.npy": _npy(_skew(4))}),
        Case("field-out-file", ("euler2d", "--n", "4", *quick, "--out", "plain"),
             {"plain": "x"}),
        Case("field-out-devnull", ("euler2d", "--n", "4", *quick, "--out", "/dev/null")),
        Case("field-out-symlink", ("euler2d", "--n", "4", *quick, "--out", "{out}",
                                   "--grid", "8"),
             {"out/summary.json": "symlink:../victim.txt", "victim.txt": "keep me"}),
    ]
    for alg in ("su:n=100000", "su:n=1", "sp:n=0", "sl:n=-2", "u:n=2.5", "su:n=" + "9" * 400,
                "su:n=60", "so:n=256"):
        out.append(Case(f"field-curvature-{alg[:20]}", ("curvature", alg)))
    return out


def cases() -> list[Case]:
    """Every case, ids unique."""
    every = list(itertools.chain(inject_cases(), budget_cases(), malformed_cases(),
                                 path_cases(), unicode_cases(), number_cases(), field_cases(),
                                 option_cases(), output_before_run_cases(),
                                 round_two_budget_cases()))
    ids = [c.id for c in every]
    assert len(ids) == len(set(ids)), "duplicate case ids"
    return every
