r"""The export's stable C API: named entry points, a fixed ABI, no boilerplate symbols.

Every exported function ``<name>_<f>`` gets a named entry point beside CasADi's
argument-table one::

    int <name>_<f>_eval(const float z[6], const float p[4], float dt,
                        float z_next[6], float *residual);

one argument per input (a scalar by value, a block as a dense column-major array), then
one per output, in the order of the CasADi function, which does not change with baking:
a baked parameter vector ``p`` stays an input the code never reads (pass ``NULL``).
A function with an output ``residual`` (the implicit-midpoint step) returns
``<NAME>_NOT_CONVERGED`` when that residual exceeds ``<NAME>_<F>_TOL``, else 0.

The argument-table entry point takes ``const float *const *arg`` and ``float *const
*res``, so a table of input pointers can be ``const`` (in flash).

For a target other than the host (:func:`embedded_c`), the export is cut down to what a
firmware links: CasADi's fourteen boilerplate functions per exported function (reference
counting, names, sparsity, work sizes: the header's macros say all of it) are removed,
``casadi_real``/``casadi_int`` become ``float``/``int`` (no macro an include or a ``-D``
can change), the unused sparsity tables are dropped, and the null-pointer test on every
input and output is removed (every pointer must be valid, as the named API guarantees).
The host keeps CasADi's full convention, which :func:`casadi.external` needs.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import casadi as ca

from rpgeom.compile.c_output import marker_line, postprocess_h, size_macros
from rpgeom.compile.identifiers import CASADI_API

__all__ = ["read_only_tables", "const_tables", "embedded_c", "named_api", "embedded_h",
           "raw_prototypes", "tolerance", "parameter_macros", "assemble", "c_parameter_names"]

_ROUNDOFF = {"single": 2.0 ** -24, "double": 2.0 ** -53}


def tolerance(precision: str) -> float:
    """Convergence tolerance of a scaled residual: 128 unit roundoffs of ``precision``."""
    return 128 * _ROUNDOFF[precision]


def _c_type(precision: str) -> str:
    return "float" if precision == "single" else "double"


def read_only_tables(c_text: str) -> bool:
    """Whether no generated body writes through ``arg``/``res`` (SX functions never do; an
    MX call node builds sub-tables ``arg1``/``res1`` in the work arrays)."""
    return re.search(r"\b(?:arg|res)\d+\b", c_text) is None


def const_tables(text: str, read_only: bool) -> str:
    """``const casadi_real** arg`` -> ``const casadi_real*const* arg`` (and ``res``) when
    the tables are ``read_only`` (:func:`read_only_tables` of the C file)."""
    if not read_only:
        return text
    text = text.replace("const casadi_real** arg", "const casadi_real*const* arg")
    return text.replace("casadi_real** res", "casadi_real*const* res")


def _boilerplate_names(cname: str, suffixes: Sequence[str]) -> list[str]:
    return ([f"{cname}_{s}_{api}" for s in suffixes for api in CASADI_API]
            + [f"{cname}_casadi_{x}" for x in ("version", "int_size", "real_size")])


def _drop_definition(text: str, name: str) -> str:
    m = re.search(rf"^CASADI_SYMBOL_EXPORT [^\n]*?\b{name}\([^)]*\)\s*\{{", text, re.M)
    if m is None:
        return text
    depth, j = 0, m.end() - 1
    for j in range(m.end() - 1, len(text)):
        depth += {"{": 1, "}": -1}.get(text[j], 0)
        if depth == 0:
            break
    return text[:m.start()] + text[j + 1:].lstrip("\n")


def embedded_c(text: str, cname: str, suffixes: Sequence[str], precision: str) -> str:
    """The post-processed C for a microcontroller target (see the module docstring)."""
    for name in _boilerplate_names(cname, suffixes):
        text = _drop_definition(text, name)
    for table in re.findall(r"^static const casadi_int (casadi_s\d+)\[", text, re.M):
        if len(re.findall(rf"\b{table}\b", text)) <= 2:  # its #define and its definition
            text = re.sub(rf"^static const casadi_int {table}\[[^;]*;\n", "", text, flags=re.M)
            text = re.sub(rf"^#define {table} CASADI_PREFIX\({table[7:]}\)\n", "", text,
                          flags=re.M)
    text = _resolved_prefix(text, cname)
    text = re.sub(r"arg\[(\d+)\]\? (arg\[\1\]\[\d+\]) : 0", r"\2", text)
    text = re.sub(r"if \(res\[\d+\]!=0\) ", "", text)
    text = re.sub(r"#ifndef casadi_(real|int)\n#define casadi_\1 [^\n]*\n#endif\n", "", text)
    text = re.sub(r"\bcasadi_real\b", _c_type(precision), text)
    text = re.sub(r"\bcasadi_int\b", "int", text)
    # one declarator per declaration (MISRA C:2012 12.3 reads the commas as operators)
    return re.sub(r"^( +)(float|double|int) ((?:\w+, )+\w+);$",
                  lambda m: "\n".join(f"{m.group(1)}{m.group(2)} {v};"
                                      for v in m.group(3).split(", ")), text, flags=re.M)


def _resolved_prefix(text: str, cname: str) -> str:
    """``casadi_f0`` -> ``<cname>_f0`` written out, without CasADi's ``##`` prefix macros
    (a ``-DCASADI_CODEGEN_PREFIX`` cannot rename them, MISRA C:2012 20.10 is clean)."""
    define = re.compile(r"^#define casadi_(\w+) CASADI_PREFIX\(\1\)\n", re.M)
    names = define.findall(text)
    text = define.sub("", text)
    text = re.sub(r"/\* How to prefix internal symbols \*/\n#ifdef CASADI_CODEGEN_PREFIX\n"
                  r".*?#endif\n", "", text, flags=re.S)
    for name in names:
        text = re.sub(rf"\bcasadi_{name}\b", f"{cname}_{name}", text)
    if "CASADI_PREFIX" in text:
        raise RuntimeError("unexpected CasADi output: CASADI_PREFIX left after resolving it")
    return text


def raw_prototypes(cname: str, suffixes: Sequence[str], precision: str,
                   read_only: bool = True) -> str:
    real, c = _c_type(precision), "const " if read_only else ""
    return "".join(f"int {cname}_{s}(const {real} *{c}*arg, {real} *{c}*res, int *iw, "
                   f"{real} *w, int mem);\n" for s in suffixes)


_LOCALS = frozenset({"arg", "res", "iw", "w"})
_KEYWORDS = frozenset("""auto break case char const continue default do double else enum extern
    float for goto if inline int long register restrict return short signed sizeof static
    struct switch typedef union unsigned void volatile while""".split())


def c_parameter_names(names: Sequence[str]) -> list[str]:
    """C parameter names for CasADi input/output names (``Gamma^2`` -> ``Gamma_2``).

    Characters other than letters, digits and ``_`` become ``_``; a name that is a C
    keyword, one of the entry point's locals (``arg res iw w``), starts with a digit or
    repeats an earlier one gets a trailing ``_`` (until it is unique).
    """
    out: list[str] = []
    for name in names:
        c = re.sub(r"\W", "_", name, flags=re.ASCII) or "x"
        c = "_" + c if c[0].isdigit() else c
        while c in _LOCALS or c in _KEYWORDS or c in out or c.startswith("__"):
            c = c.lstrip("_") + "_" if c.startswith("__") else c + "_"
        out.append(c)
    return out


def _arguments(f: ca.Function, real: str) -> tuple[list[str], list[str], list[str]]:
    """C parameters of the named entry point, and the expressions for arg[] and res[]."""
    names = c_parameter_names([*f.name_in(), *f.name_out()])
    params, args, ress = [], [], []
    for i in range(f.n_in()):
        n, name = f.nnz_in(i), names[i]
        params.append(f"{real} {name}" if n == 1 else f"const {real} {name}[{n}]")
        args.append(f"&{name}" if n == 1 else name)
    for i in range(f.n_out()):
        n, name = f.nnz_out(i), names[f.n_in() + i]
        params.append(f"{real} *{name}" if n == 1 else f"{real} {name}[{n}]")
        ress.append(name)
    return params, args, ress


def _describe(f: ca.Function, metadata: Mapping) -> str:
    ins = []
    for i in range(f.n_in()):
        name = f.name_in(i)
        what = {"z": metadata.get("state"), "p": metadata.get("parameters")}.get(name)
        note = f" ({' '.join(what)})" if what else ""
        if name == "p" and metadata.get("baked_parameters"):
            note += ": ignored, the parameters are baked in (may be NULL)"
        ins.append(f"{name}[{f.nnz_in(i)}]{note}")
    outs = [f"{name}[{f.nnz_out(i)}]" for i, name in
            enumerate(c_parameter_names([*f.name_in(), *f.name_out()])[f.n_in():])]
    return f"in: {', '.join(ins)}; out: {', '.join(outs)}"


def named_api(cname: str, funs: Sequence[tuple[str, ca.Function]], sizes: Mapping[str, dict],
              precision: str, metadata: Mapping) -> tuple[str, str]:
    """C definitions and header declarations of the named entry points ``<name>_<f>_eval``.

    ``sizes`` are the work sizes (:func:`rpgeom.compile.c_output.c_work_sizes`) by full
    function name; the work arrays are locals of the entry point (no static state: the
    functions are reentrant).
    """
    real, up = _c_type(precision), cname.upper()
    defs, decls = [], [f"\n/* Named entry points (rpgeom's stable API, docs/embedded.rst). "
                       f"Arrays are dense, column-major. */\n#define {up}_NOT_CONVERGED 1\n"]
    for suffix, f in funs:
        params, args, ress = _arguments(f, real)
        proto = f"int {f.name()}_eval({', '.join(params)})"
        residual = "residual" in f.name_out()
        doc = f"/* {f.name()}: {_describe(f, metadata)}"
        if residual:
            decls.append(f"#define {up}_{suffix.upper()}_TOL {tolerance(precision)!r}"
                         f"{'f' if precision == 'single' else ''}\n")
            doc += (f"; returns {up}_NOT_CONVERGED if *residual > {up}_{suffix.upper()}_TOL"
                    ", else 0")
        decls.append(f"{doc} */\n{proto};\n")
        w = sizes[f.name()]
        # not const-qualified tables: they convert to both CasADi signatures (SX and MX)
        body = [f"  const {real} *arg[{max(len(args), 1)}] = {{{', '.join(args) or '0'}}};",
                f"  {real} *res[{max(len(ress), 1)}] = {{{', '.join(ress) or '0'}}};"]
        body += [f"  casadi_int iw[{w['sz_iw']}];"] if w["sz_iw"] else []
        body += [f"  {real} w[{w['sz_w']}];"] if w["sz_w"] else []
        call = (f"{f.name()}(arg, res, {'iw' if w['sz_iw'] else '0'}, "
                f"{'w' if w['sz_w'] else '0'}, 0)")
        if residual:  # one exit, explicit precedence (MISRA C:2012 15.5, 12.1)
            body += [f"  int flag = {call};",
                     # !(r <= tol): a NaN residual is not converged
                     f"  if ((flag == 0) && !(*residual <= {up}_{suffix.upper()}_TOL)) {{\n"
                     f"    flag = {up}_NOT_CONVERGED;\n  }}",
                     "  return flag;"]
        else:
            body.append(f"  return {call};")
        defs.append(proto + " {\n" + "\n".join(body) + "\n}\n")
    return "\n" + "\n".join(defs), "".join(decls)


def _literal(v: float, precision: str) -> str:
    return repr(float(v)) + ("f" if precision == "single" else "")


def parameter_macros(cname: str, metadata: Mapping, precision: str) -> str:
    """Index macros of the state and parameter entries, and the parameters' defaults."""
    up, lines = cname.upper(), [""]
    state, params = metadata.get("state") or [], metadata.get("parameters") or []
    values = metadata.get("parameter_values") or {}
    if state:
        lines.append(f"/* State z, in this order: {' '.join(state)}. */")
        lines += [f"#define {up}_Z_{n} {k}" for k, n in enumerate(state)]
    if params:
        baked = bool(metadata.get("baked_parameters"))
        lines.append(f"/* Parameters p, in this order: {' '.join(params)}; "
                     + ("baked in (the code ignores p): these are the values it was built with."
                        if baked else "passed at run time; the system's own values:") + " */")
        lines += [f"#define {up}_P_{n} {k}" for k, n in enumerate(params)]
        if all(n in values for n in params):
            lines.append(f"#define {up}_P_DEFAULTS {{"
                         + ", ".join(_literal(values[n], precision) for n in params) + "}")
        lines.append(f"#define {up}_PARAMETERS_BAKED {int(baked)}")
    return "\n".join(lines) + "\n"


def embedded_h(cname: str, marker: str, suffixes: Sequence[str], precision: str,
               macros: str, api: str, read_only: bool = True) -> str:
    """The whole header of a microcontroller export (CasADi's declares the boilerplate)."""
    guard = f"{cname.upper()}_H_INCLUDED"
    return (f"{marker}#ifndef {guard}\n#define {guard}\n\n#ifdef __cplusplus\nextern \"C\" {{\n"
            f"#endif\n\n/* Argument-table entry points (CasADi's convention, fixed types). */\n"
            + raw_prototypes(cname, suffixes, precision, read_only) + macros + api
            + f"\n#ifdef __cplusplus\n}} /* extern \"C\" */\n#endif\n\n#endif /* {guard} */\n")


def assemble(c_text: str, h_raw: str, cname: str, funs: Sequence[tuple[str, ca.Function]],
             work: Mapping[str, dict], precision: str, metadata: Mapping,
             embedded: bool) -> tuple[str, str]:
    """The final ``.c`` and ``.h`` from the post-processed C and CasADi's header.

    Adds the named entry points and the parameter macros; for an ``embedded`` target
    also cuts the export down (:func:`embedded_c`) and writes the whole header
    (:func:`embedded_h`).
    """
    suffixes = [s for s, _ in funs]
    defs, decls = named_api(cname, funs, work, precision, metadata)
    macros = size_macros(cname, list(funs), dict(work), metadata) + parameter_macros(
        cname, metadata, precision)
    read_only = read_only_tables(c_text)
    c_text = const_tables(c_text + defs, read_only)
    if embedded:
        h_text = embedded_h(cname, marker_line(precision), suffixes, precision, macros, decls,
                            read_only)
        return embedded_c(c_text, cname, suffixes, precision), h_text
    h_text = postprocess_h(const_tables(h_raw, read_only), cname, precision, "")
    close = '#ifdef __cplusplus\n} /* extern "C" */\n#endif\n'
    at = h_text.rfind(close)  # the named API inside CasADi's extern "C" block
    if at < 0:
        raise RuntimeError("unexpected CasADi header: no closing extern \"C\" block")
    return c_text, h_text[:at] + macros + decls + "\n" + h_text[at:]
