r"""Differential test of the C export: random metriplectic systems, compiled C vs CasADi.

Each example draws a random system from :mod:`strategies`:

* ``LiePoisson(algebra)`` for a non-abelian random algebra of dimension 2-4 (registered,
  direct sum or semidirect product, after a random integer basis change);
* a random constant metric (Euclidean, definite ``A A^T + I`` or indefinite ``P diag P^T``);
* :math:`H = \tfrac12 z^T Q z + a\, b^T z` with ``Q = A A^T + I`` (positive definite) and
  ``A``, ``b`` small rationals; ``a`` is a parameter;
* :math:`S = \lambda\, C` for a Casimir ``C`` drawn from ``poisson.casimirs(2)``, or
  :math:`S = \lambda\, c^T z` (random ``c``) if there is none; ``lam`` is a parameter;

then exports it with ``system.codegen`` in double and single precision, compiles both with
``gcc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -fPIC -shared`` and compares every
exported function (rhs, jac, hamiltonian_field, dissipative_field, invariants, step_rk4,
step_midpoint) with the Python-side CasADi function on 12 inputs: 4 moderate states
(entries ~U(-2, 2)), the singular point ``z = 0`` of the Lie-Poisson tensor, tiny states
(scale 1e-9 and 1e-100 in double, 1e-5 in single) and large ones (scale 1e6). Parameters
are drawn in +-[0.5, 2]; steps use ``dt = 0.01 / (1 + |jac(z)|_inf)`` so that
``|dt J| <= 0.01`` at every scale (Newton in the midpoint step converges and RK4 stays
stable, even at 1e6).

Tolerances
----------
Double (loaded with ``rpgeom.compile.codegen.load``, i.e. ``casadi.external``):
``|c - py| <= 1e-12 * max_i |py_i| + 1e-300`` per output and input point, the maximum
taken over the entries of that output; the absolute floor 1e-300 only matters for
outputs that are identically zero. (C and CasADi's virtual machine execute the same
instruction sequence, so in practice the results are bit-identical.)

Single (casadi_int = int, called through ``ctypes``): a first-order *running error
bound* (Wilkinson, :func:`rpgeom.compile.float_error.running_error_bound`) computed along
the function's own instruction list
(``Function.instruction_*``): inputs and constants carry their float rounding error
``|x - fl32(x)|``; every ``+ - * /``, square, sqrt, inverse adds ``u |result|``
(``u = 2^-24``, the unit roundoff of float) to the propagated errors of its operands
(``|a| e_b + |b| e_a`` for a product, ``(e_a + |a/b| e_b) / |b|`` for a quotient),
integer powers add ``2u`` (libm ``powf``). For a chain of depth ``D`` this is the
classical ``gamma_D * (|a| evaluation)`` bound, ``D u / (1 - D u)``, but evaluated
point by point, so cancellation (e.g. an indefinite Casimir near its null cone, or
``M grad S`` at z ~ 0) is accounted for rather than hidden behind a loose global rtol.
The test asserts ``|c32 - py| <= 2 * bound + n_instr * 2^-149`` (factor 2 for the
neglected second-order terms and the double-precision reference; the last term covers
gradual underflow). Observed (40 systems): error/bound at most 0.2-0.5 for rhs, jac, the
two parts and the invariants, and exactly 1 for the steps, whose output ``z + O(dt)``
inherits the input rounding ``|z - fl32(z)|`` that the bound charges exactly; measured
norm-wise, the single-precision error reaches ~1e-5 of ``max |output|`` (the bound ~5e-5),
which a fixed rtol would have to match for the worst system and state.
Double: all compared outputs were bit-identical.

Examples: ``ci`` 2 systems (4 compilations; the README's quick run), ``thorough`` 40
(80 compilations, ~100 s; .ci/run step 3). The C export of every registered system is
compiled and compared in the quick run as well (``test_system_codegen.py``).
Skipped only when gcc is not on PATH.
"""

from __future__ import annotations

import ctypes
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import sympy
from conftest_hypothesis import examples
from hypothesis import given
from hypothesis import strategies as st
from strategies import constant_metrics, lie_algebras, small_rationals

from rpgeom import LiePoisson
from rpgeom.compile.codegen import c_identifier, compile_shared, load
from rpgeom.compile.float_error import running_error_bound
from rpgeom.dynamics.gate import AdmissibilityWarning
from rpgeom.dynamics.system import MetriplecticSystem, parameter_symbols

GCC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(GCC is None, reason="gcc not on PATH: the C differential "
                                                   "test compiles the exported code")
STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]
DOUBLE_RTOL = 1e-12
DOUBLE_ATOL = 1e-300
SINGLE_SAFETY = 2.0
NEWTON = 4


# -- the random system -------------------------------------------------------------------------
@st.composite
def systems(draw, max_dim=4):
    case = draw(lie_algebras(max_dim).filter(lambda c: c.dim >= 2 and c.algebra.constants))
    n = case.dim
    mcase = draw(constant_metrics(n))
    poisson = LiePoisson(case.algebra)
    z = sympy.Matrix(poisson.coords)
    a_sym, lam_sym = parameter_symbols(["a", "lam"])
    am = sympy.Matrix(n, n, draw(st.lists(small_rationals(2, 2), min_size=n * n,
                                          max_size=n * n)))
    q = am * am.T + sympy.eye(n)
    b = sympy.Matrix(draw(st.lists(small_rationals(), min_size=n, max_size=n)))
    h = sympy.expand((z.T * q * z)[0] / 2 + a_sym * (b.T * z)[0])
    casimirs = poisson.casimirs(2)
    if casimirs:
        c = draw(st.sampled_from(casimirs))
        entropy, what = lam_sym * c, f"lam * Casimir {c}"
    else:
        cvec = sympy.Matrix(draw(st.lists(small_rationals(nonzero=True), min_size=n,
                                          max_size=n)))
        entropy, what = lam_sym * (cvec.T * z)[0], f"lam * {(cvec.T * z)[0]}"
    params = {"a": draw(st.floats(0.5, 2.0)) * draw(st.sampled_from([1, -1])),
              "lam": draw(st.floats(0.5, 2.0)) * draw(st.sampled_from([1, -1]))}
    # without a Casimir the linear S is not one: the export is compared all the same, and
    # such a system must be asked for explicitly (it is not metriplectic)
    system = MetriplecticSystem(
        "rand_sys", poisson, mcase.metric, h, entropy, params,
        casimirs={f"C{i + 1}": c for i, c in enumerate(casimirs)},
        allow_non_casimir_entropy=not casimirs)
    return SystemCase(system, f"{case!r}; {mcase!r}; H = {h}; S = {what}; p = {params}")


class SystemCase:
    def __init__(self, system, recipe):
        self.system, self.recipe = system, recipe

    def __repr__(self):
        return f"SystemCase({self.recipe})"


def sample_points(system, rng, precision):
    """(z, p, dt) triples: moderate, zero, tiny and large states (see the docstring)."""
    n = system.dim
    tiny = (1e-9, 1e-100) if precision == "double" else (1e-5,)
    states = [rng.uniform(-2, 2, n) for _ in range(4)] + [np.zeros(n)]
    states += [s * rng.uniform(-2, 2, n) for s in tiny for _ in range(2)]
    states += [1e6 * rng.uniform(-2, 2, n) for _ in range(12 - len(states))]
    out = []
    for zz in states:
        p = np.array([rng.uniform(0.5, 2.0) * rng.choice([-1, 1]) for _ in range(2)])
        jac = np.array(system.jac(zz, p))
        dt = 0.01 / (1.0 + np.abs(jac).sum(axis=1).max())
        out.append((zz, p, dt))
    return out


def call_args(fun, point):
    return list(point[: fun.n_in()])


def py_outputs(fun, args):
    return [np.array(o, dtype=float).reshape(-1, order="F") for o in fun.call(args)]


# -- single precision: ctypes caller and running error bound ----------------------------------
class CFunction:
    """``<name>(arg, res, iw, w, 0)`` of a library built with casadi_int = int."""

    def __init__(self, lib, full_name, c_real):
        self.c_real = c_real
        self.fn = getattr(lib, full_name)
        ptr = ctypes.POINTER(c_real)
        self.fn.argtypes = [ctypes.POINTER(ptr), ctypes.POINTER(ptr),
                            ctypes.POINTER(ctypes.c_int), ptr, ctypes.c_int]
        self.fn.restype = ctypes.c_int
        work = getattr(lib, full_name + "_work")
        work.restype = ctypes.c_int
        sizes = [ctypes.c_int() for _ in range(4)]
        assert work(*[ctypes.byref(s) for s in sizes]) == 0
        self.sz = [max(s.value, 1) for s in sizes]
        n_out = getattr(lib, full_name + "_n_out")
        n_out.restype = ctypes.c_int
        sp = getattr(lib, full_name + "_sparsity_out")
        sp.restype = ctypes.POINTER(ctypes.c_int)
        self.out_sizes = []
        for i in range(n_out()):
            s = sp(i)
            assert s[2] == 1, "outputs are exported dense"
            self.out_sizes.append(s[0] * s[1])

    def __call__(self, args):
        dtype = np.float32 if self.c_real is ctypes.c_float else np.float64
        ins = [np.ascontiguousarray(np.ravel(a, order="F"), dtype=dtype) for a in args]
        outs = [np.zeros(k, dtype=dtype) for k in self.out_sizes]
        ptr = ctypes.POINTER(self.c_real)
        arg = (ptr * self.sz[0])(*[a.ctypes.data_as(ptr) for a in ins])
        res = (ptr * self.sz[1])(*[o.ctypes.data_as(ptr) for o in outs])
        iw = (ctypes.c_int * self.sz[2])()
        w = (self.c_real * self.sz[3])()
        assert self.fn(arg, res, iw, w, 0) == 0
        return [o.astype(float) for o in outs]


# -- the test ----------------------------------------------------------------------------------
def _export_and_compile(system, out_dir, precision):
    # random systems may be violated or (opted in) not metriplectic: the export's numerics are
    # tested here, not the gate, so its warning about them is expected
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AdmissibilityWarning)
        paths = system.codegen(out_dir, precision=precision, newton_iterations=NEWTON,
                               allow_indefinite=True)
    return compile_shared(paths, out_dir, flags=STRICT,
                          casadi_int="long long" if precision == "double" else None)


@examples(ci=2, thorough=40)
@given(systems(), st.integers(0, 2 ** 32 - 1))
def test_compiled_c_matches_casadi(case, seed):
    system = case.system
    funs = system.export_functions(newton_iterations=NEWTON)
    cname = c_identifier(system.name)
    with tempfile.TemporaryDirectory(prefix="rpgeom-diff-") as tmp:
        so64 = _export_and_compile(system, Path(tmp) / "double", "double")
        so32 = _export_and_compile(system, Path(tmp) / "single", "single")
        lib32 = ctypes.CDLL(str(so32))
        rng = np.random.default_rng(seed)
        pts64, pts32 = sample_points(system, rng, "double"), sample_points(system, rng, "single")
        for suffix, fun in funs.items():
            full = f"{cname}_{suffix}"
            cfun64 = load(so64, full)
            for point in pts64:
                args = call_args(fun, point)
                want = py_outputs(fun, args)
                got = [np.array(o, dtype=float).reshape(-1, order="F")
                       for o in cfun64.call(args)]
                for i, (w, g) in enumerate(zip(want, got, strict=True)):
                    assert np.all(np.isfinite(w)), (suffix, point)
                    tol = DOUBLE_RTOL * np.abs(w).max() + DOUBLE_ATOL
                    worst = np.abs(g - w).max()
                    assert worst <= tol, (f"double {full} output {fun.name_out(i)} at "
                                          f"z={point[0]!r}, p={point[1]!r}: |err| {worst:.3g} "
                                          f"> {tol:.3g}")
            cfun32 = CFunction(lib32, full, ctypes.c_float)
            floor = fun.n_instructions() * 2.0 ** -149
            for point in pts32:
                args = call_args(fun, point)
                want, bound = running_error_bound(fun, args)
                ref = py_outputs(fun, args)
                for w, r in zip(want, ref, strict=True):  # the interpreter is faithful
                    np.testing.assert_allclose(w, r, rtol=1e-13, atol=1e-300)
                got = cfun32(args)
                for i, (w, g, bd) in enumerate(zip(want, got, bound, strict=True)):
                    err = np.abs(g - w)
                    tol = SINGLE_SAFETY * bd + floor
                    assert np.all(err <= tol), (
                        f"single {full} output {fun.name_out(i)} at z={point[0]!r}, "
                        f"p={point[1]!r}: |err| {err.max():.3g} > bound {tol.max():.3g} "
                        f"(entries {np.flatnonzero(err > tol).tolist()})")
