"""Plain helpers shared by the test modules (no fixtures: those live in ``conftest.py``).

Test modules import from here with ``from helpers import ...`` (pytest puts ``tests/``
on ``sys.path``); no test module imports another test module, and ``conftest`` is never
imported as a module. The hypothesis strategies and profiles stay in ``strategies.py``
and ``conftest_hypothesis.py``.

* **Algebra cases** -- every registered algebra with its factory defaults (straight from
  ``rpgeom.algebras.names()``) plus a few extra parameter values, and three constant
  metrics: Euclidean, a positive-definite tridiagonal one and an indefinite one.
* **Independent helpers** -- written from scratch (plain loops, Fractions, Levi-Civita
  symbols) so that they are a second method, not a re-use of the library's code.
* **Hand-built CasADi systems** -- the heavy top and the free rigid body typed directly in
  CasADi (used by the step, codegen and compiled-integration tests, so that all of them
  test the same expressions).
* **The paper's stability formulas** -- as printed and as corrected (derived in
  ``test_paper_formulas.py``).
* **Cached registry systems and a connection with given symbols** (to make checks fail).
* **The reproduction report's claims** -- checked alike on the console script's run
  (``test_cli.py``) and on the in-process one without figures (``test_reproduction_report.py``).
"""

from __future__ import annotations

import cmath
import functools
import itertools
import json
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import sympy
from scipy.integrate import solve_ivp

import rpgeom.systems as rs
from rpgeom import (
    ConstantMetric,
    ContravariantConnection,
    ContravariantLeviCivita,
    EuclideanMetric,
    LiePoisson,
)
from rpgeom.algebras import get, names
from rpgeom.geometry.metric import Metric
from rpgeom.geometry.poisson import PoissonStructure

HALF = sympy.Rational(1, 2)
THIRD = sympy.Rational(1, 3)

#: Extra parameter values beyond each registered algebra's defaults.
EXTRA_CASES = [
    ("so", {"n": 4}),
    ("so", {"n": 5}),
    ("heisenberg", {"m": 2}),
    ("bianchi_VI", {"h": 2}),
    ("bianchi_VI", {"h": sympy.Rational(-1, 2)}),
    ("bianchi_VII", {"h": 1}),
]

ALGEBRA_CASES = [(name, {}) for name in names()] + EXTRA_CASES


def case_id(case: tuple[str, dict]) -> str:
    name, params = case
    return name + "".join(f"-{k}={v}" for k, v in params.items())


def key(case: tuple[str, dict]) -> tuple:
    """Hashable form of a case (for the caches below)."""
    name, params = case
    return (name, tuple(sorted(params.items())))


def algebra_params(max_dim: int | None = None):
    """``pytest.param`` list of the algebra cases (optionally only up to ``max_dim``)."""
    out = []
    for case in ALGEBRA_CASES:
        if max_dim is not None and algebra(key(case)).dim > max_dim:
            continue
        out.append(pytest.param(key(case), id=case_id(case)))
    return out


#: The algebras whose general (symbolic) path is also checked with the indefinite metric in
#: the quick run: compact semisimple, non-compact semisimple, solvable non-unimodular. The
#: other algebras run it in CI step 3 (``-m slow``); random algebras with random indefinite
#: metrics are drawn by ``test_properties.py`` in both runs.
INDEFINITE_IN_QUICK_RUN = ("so3", "sl2", "bianchi_IV")


def general_path_params(max_dim: int, slow_from_dim: int | None = None) -> list:
    """``pytest.param(key, metric_kind)`` of every algebra up to ``max_dim`` with every metric
    kind, for the exact general-path comparisons. Marked ``slow``: the indefinite metric
    except on :data:`INDEFINITE_IN_QUICK_RUN`, and every non-diagonal metric from dimension
    ``slow_from_dim`` on."""
    out = []
    for p in algebra_params(max_dim):
        k = p.values[0]
        for kind in METRIC_KINDS:
            slow = kind == "indefinite" and k[0] not in INDEFINITE_IN_QUICK_RUN or (
                slow_from_dim is not None and kind != "euclidean"
                and algebra(k).dim >= slow_from_dim)
            out.append(pytest.param(k, kind, id=f"{p.id}-{kind}",
                                    marks=[pytest.mark.slow] if slow else []))
    return out


@functools.cache
def algebra(k: tuple):
    name, params = k
    return get(name, **dict(params))


# -- metrics -------------------------------------------------------------------------------
def tridiagonal_matrix(n: int) -> sympy.Matrix:
    """Identity plus 1/2 on the first off-diagonals; its leading minors are D_k = (k+1)/2^k > 0."""
    return sympy.Matrix(n, n, lambda i, j: 1 if i == j else (HALF if abs(i - j) == 1 else 0))


def indefinite_matrix(n: int) -> sympy.Matrix:
    """diag(1, ..., 1, -1) plus 1/3 on the first off-diagonals.

    Leading minors: D_k = D_{k-1} - D_{k-2}/9 > 0 for k < n, and
    D_n = -D_{n-1} - D_{n-2}/9 < 0, so (Sylvester/Jacobi) exactly one negative eigenvalue.
    """
    return sympy.Matrix(
        n,
        n,
        lambda i, j: (-1 if i == n - 1 else 1) if i == j else (THIRD if abs(i - j) == 1 else 0),
    )


def leading_minors_tridiagonal(diag, off) -> list:
    """D_0 = 1, D_1 = a_1, D_k = a_k D_{k-1} - off^2 D_{k-2} (continuant recurrence)."""
    d = [sympy.Integer(1), sympy.sympify(diag[0])]
    for a in diag[1:]:
        d.append(a * d[-1] - off**2 * d[-2])
    return d[1:]


METRIC_KINDS = ("euclidean", "tridiagonal", "indefinite")


def make_metric(kind: str, n: int):
    if kind == "euclidean":
        return EuclideanMetric(n)
    if kind == "tridiagonal":
        return ConstantMetric(tridiagonal_matrix(n))
    if kind == "indefinite":
        return ConstantMetric(indefinite_matrix(n))
    raise ValueError(kind)


@functools.cache
def connection(k: tuple, metric_kind: str = "euclidean", fast: bool = True):
    """Cached ContravariantLeviCivita of LiePoisson(algebra) (sign -1) and a metric."""
    alg = algebra(k)
    return ContravariantLeviCivita(LiePoisson(alg), make_metric(metric_kind, alg.dim), fast=fast)


# -- independent helpers ---------------------------------------------------------------------
def eps(*idx: int) -> int:
    """Levi-Civita symbol on zero-based indices (computed from the permutation parity)."""
    if len(set(idx)) != len(idx):
        return 0
    sign = 1
    p = list(idx)
    for a in range(len(p)):
        for b in range(a + 1, len(p)):
            if p[a] > p[b]:
                sign = -sign
    return sign


def delta(i: int, j: int) -> int:
    return 1 if i == j else 0


def hand_christoffel_euclidean(coeffs: dict, n: int) -> dict:
    """Γ^{ij}_k = ½(c^{ij}_k − c^{jk}_i + c^{ki}_j) by a direct loop (Fractions), nonzero only."""
    c = {k: Fraction(int(sympy.Rational(v).p), int(sympy.Rational(v).q)) for k, v in coeffs.items()}
    out = {}
    for i, j, k in itertools.product(range(n), repeat=3):
        v = Fraction(1, 2) * (c.get((i, j, k), 0) - c.get((j, k, i), 0) + c.get((k, i, j), 0))
        if v:
            out[(i, j, k)] = sympy.Rational(v.numerator, v.denominator)
    return out


def hand_endomorphism_constant(coeffs: dict, gamma: dict, n: int) -> dict:
    """R^{ijk}_l = Γ^{jk}_a Γ^{ia}_l − Γ^{ik}_a Γ^{ja}_l − c^{ij}_a Γ^{ak}_l (constant Γ), loops."""
    out = {}
    for i, j, k, l in itertools.product(range(n), repeat=4):
        v = sympy.Integer(0)
        for a in range(n):
            v += (
                gamma.get((j, k, a), 0) * gamma.get((i, a, l), 0)
                - gamma.get((i, k, a), 0) * gamma.get((j, a, l), 0)
                - coeffs.get((i, j, a), 0) * gamma.get((a, k, l), 0)
            )
        v = sympy.expand(v)
        if v != 0:
            out[(i, j, k, l)] = v
    return out


def as_array(t) -> np.ndarray:
    """sympy Array / Matrix / nested list -> numpy object array."""
    return np.array(t.tolist() if hasattr(t, "tolist") else t, dtype=object)


def transform(
    t: np.ndarray,
    p: np.ndarray,
    axes_inverse: tuple[int, ...] = (),
    p_inv: np.ndarray | None = None,
) -> np.ndarray:
    """Apply ``p`` (``T'[..i..] = P[i, a] T[..a..]``) on every axis but ``axes_inverse``.

    For a lower index, ``T'[..k..] = T[..c..] Pinv[c, k]``.
    """
    out = t
    for ax in range(t.ndim):
        if ax in axes_inverse:
            out = np.moveaxis(np.tensordot(p_inv.T, out, axes=([1], [ax])), 0, ax)
        else:
            out = np.moveaxis(np.tensordot(p, out, axes=([1], [ax])), 0, ax)
    return np.vectorize(sympy.expand, otypes=[object])(out)


def polynomial_span_equal(a: list, b: list, coords) -> bool:
    """Whether two lists of polynomials span the same vector space (rank test over monomials)."""
    polys = [sympy.Poly(sympy.expand(p), *coords) for p in list(a) + list(b)]
    monos = sorted({m for p in polys for m in p.monoms()})
    rows = [[p.coeff_monomial(m) for m in monos] for p in polys]
    ma = sympy.Matrix(rows[: len(a)]) if a else sympy.zeros(0, len(monos))
    mb = sympy.Matrix(rows[len(a) :]) if b else sympy.zeros(0, len(monos))
    ra, rb = ma.rank(), mb.rank()
    return ra == rb == sympy.Matrix.vstack(ma, mb).rank()


# -- registry systems and a connection with given symbols -------------------------------------
@functools.cache
def cached_system(name: str, **options):
    """One instance per (name, options) for the whole session: the exact derivation is cached
    on the instance and costs seconds for so4_top. Shared by the system, dynamics and
    stability tests."""
    return rs.get(name, **options)


@dataclass(frozen=True, eq=False)
class GivenConnection(ContravariantConnection):
    """A connection with prescribed (possibly wrong) symbols, to make the checks fail."""

    poisson: PoissonStructure
    metric: Metric
    gamma: dict

    def christoffel_array(self):
        n = self.poisson.dim
        out = np.full((n, n, n), sympy.Integer(0), dtype=object)
        for idx, v in self.gamma.items():
            out[idx] = sympy.sympify(v)
        return out


# -- hand-built CasADi systems -----------------------------------------------------------
# Figure-1 initial state and parameters of the heavy top: L, Gamma; (I1, I3, xi, lam).
HEAVY_TOP_Z0 = np.array([1.0, 0.0, 4.2, 1.0, 0.0, 2.8])
HEAVY_TOP_P = np.array([1.0, 2.0, 1.0, 0.1])
RIGID_BODY_Z0 = np.array([1.0, 0.5, 2.0])
RIGID_BODY_P = np.array([1.0, 2.0, 3.0, 0.05])


def _system(name, z, p, zdot_h, zdot_d, invariants, state, parameters):
    """The function set of a system, as documented for rpgeom systems: inputs (z, p)."""
    zdot = zdot_h + zdot_d
    io = (["z", "p"],)
    inv_names = list(invariants)
    return {
        "name": name,
        "state": state,
        "parameters": parameters,
        "functions": {
            "rhs": ca.Function("rhs", [z, p], [zdot], *io, ["zdot"]),
            # "jac" itself is a reserved CasADi function name.
            "jac": ca.Function("jacobian", [z, p], [ca.densify(ca.jacobian(zdot, z))], *io, ["J"]),
            "hamiltonian_part": ca.Function("ham", [z, p], [zdot_h], *io, ["zdot_H"]),
            "dissipative_part": ca.Function("dis", [z, p], [zdot_d], *io, ["zdot_D"]),
            "invariants": ca.Function(
                "invariants", [z, p], [invariants[k] for k in inv_names], *io, inv_names
            ),
        },
    }


def heavy_top():
    r"""Metriplectic heavy top, z = (L, Gamma), p = (I1, I3, xi, lam).

    omega = (L1/I1, L2/I1, L3/I3), C(x) = lam x with x = Gamma.L, and
    dL/dt = L x omega + xi (G2, -G1, 0) + lam (|omega|^2 Gamma - (omega.Gamma) omega),
    dGamma/dt = Gamma x omega.
    """
    z = ca.SX.sym("z", 6)
    p = ca.SX.sym("p", 4)
    L, G = z[0:3], z[3:6]
    i1, i3, xi, lam = p[0], p[1], p[2], p[3]
    w = ca.vertcat(L[0] / i1, L[1] / i1, L[2] / i3)
    dl_h = ca.cross(L, w) + xi * ca.vertcat(G[1], -G[0], 0)
    dl_d = lam * (ca.dot(w, w) * G - ca.dot(w, G) * w)
    zdot_h = ca.vertcat(dl_h, ca.cross(G, w))
    zdot_d = ca.vertcat(dl_d, ca.SX.zeros(3))
    H = 0.5 * (L[0] ** 2 / i1 + L[1] ** 2 / i1 + L[2] ** 2 / i3) + xi * G[2]
    inv = {"H": H, "S": lam * ca.dot(G, L), "C1": ca.dot(G, G), "C2": ca.dot(G, L)}
    return _system(
        "heavy_top", z, p, zdot_h, zdot_d, inv,
        ["L1", "L2", "L3", "G1", "G2", "G3"], ["I1", "I3", "xi", "lam"],
    )


def rigid_body():
    r"""Free rigid body with double-bracket dissipation, z = L, p = (I1, I2, I3, lam).

    dL/dt = L x omega + lam (|omega|^2 L - (omega.L) omega); H conserved, |L|^2 grows.
    """
    z = ca.SX.sym("z", 3)
    p = ca.SX.sym("p", 4)
    w = z / p[0:3]
    zdot_h = ca.cross(z, w)
    zdot_d = p[3] * (ca.dot(w, w) * z - ca.dot(w, z) * w)
    inv = {"H": 0.5 * ca.dot(z, w), "S": p[3] * ca.dot(z, z), "C1": ca.dot(z, z)}
    return _system("rigid_body", z, p, zdot_h, zdot_d, inv, ["L1", "L2", "L3"],
                   ["I1", "I2", "I3", "lam"])


def random_points(system, count, seed):
    """Random states and physically sensible parameters (positive inertias, |lam| small)."""
    rng = np.random.default_rng(seed)
    n = len(system["state"])
    zs = rng.normal(size=(count, n)) * 2
    ps = rng.uniform(0.5, 3.0, size=(count, 4))
    ps[:, 3] = rng.uniform(-0.3, 0.3, size=count)
    return zs, ps


def run_steps(step, z0, p, dt, n):
    z = ca.DM(z0)
    for _ in range(n):
        z = step(z, p, dt)
    return np.array(z).ravel()


def reference(system, z0, p, t_end):
    rhs = system["functions"]["rhs"]
    sol = solve_ivp(lambda t, z: np.array(rhs(z, p)).ravel(), (0, t_end), z0,
                    method="DOP853", rtol=1e-13, atol=1e-14)
    assert sol.success
    return sol.y[:, -1]


# -- the formulas as printed in the paper (typed from the tex) -----------------------------
def paper_ab_linear(L, G, lam, I1, xi):
    r = cmath.sqrt(-4 * I1**2 * L**2 + G**2 * L**2 * lam**2 + 16 * G * I1**3 * xi)
    return (-G * L * lam - r) / (4 * I1**2), (-G * L * lam + r) / (4 * I1**2)


def paper_ab_log(L, G, lam, I1, xi):
    r = cmath.sqrt(-4 * G**2 * I1**2 * L**2 + G**2 * lam**2 + 16 * G * I1**3 * xi)
    return (-G * lam - r) / (4 * I1**2 * G), (-G * lam + r) / (4 * I1**2 * G)


# -- corrected (derived in test_paper_formulas.test_block_characteristic_polynomial) --------
def kappa(entropy, L, G, lam):
    """C'(x*) at x* = L*Γ*."""
    return {"linear": lam, "log": lam / (L * G), "quadratic": lam * L * G}[entropy]


def corrected_ab(entropy, L, G, lam, I1, xi):
    b = kappa(entropy, L, G, lam) * L * G
    r = cmath.sqrt(b**2 - 4 * I1**2 * L**2 + 16 * G * I1**3 * xi)
    return (-b - r) / (4 * I1**2), (-b + r) / (4 * I1**2)


def corrected_stable(entropy, L, G, lam, I1, xi):
    return kappa(entropy, L, G, lam) * L * G > 0 and L**2 > 4 * G * I1 * xi


def match_multiset(got, want, atol):
    """Greedy nearest matching of two lists of complex numbers; returns the max distance."""
    got = list(got)
    worst = 0.0
    for w in want:
        k = int(np.argmin([abs(g - w) for g in got]))
        worst = max(worst, abs(got[k] - w))
        got.pop(k)
    return worst


# -- the reproduction report ---------------------------------------------------------------
def check_reproduction_report(out: Path, resolution: int, figures: bool) -> dict:
    """Every claim of ``out/report.json`` written by ``rpgeom reproduce``: the seven figures
    with a verdict (and their PNGs iff ``figures``), the eigenvalue pairing where the state
    relaxed, the curvature count, the errata, one ``resolution`` x ``resolution`` map per
    entropy with its files, and the Markdown report."""
    rep = json.loads((out / "report.json").read_text())
    figs = {f["figure"]: f for f in rep["figures"]}
    assert sorted(figs) == [1, 2, 3, 4, 5, 6, 7]
    for n, f in figs.items():
        pngs = [out / f"figure{n}.png", out / f"figure{n}_invariants.png"]
        assert [p.exists() for p in pngs] == [figures, figures], n
        assert f["verdict"]
        if f["printed_eigenvalues"] is not None and f["relaxed"]["converged"]:
            assert len(f["printed_vs_relaxed"]) == 6
    assert rep["curvature"]["heavy_top"]["nonzero"] == 12
    assert {e["topic"] for e in rep["errata"]} >= {"Hamiltonians", "curvature sign"}
    maps = {m["entropy"]: m for m in rep["maps"]}
    assert sorted(maps) == ["linear", "log", "quadratic"]
    for m in maps.values():
        assert m["shape"] == [resolution, resolution]
        assert abs(sum(m["fractions"].values()) - 1) < 1e-12
        assert all((out / f).exists() for f in m["files"])
    md = (out / "report.md").read_text()
    assert "Errata" in md and "figure" in md.lower()
    return rep
