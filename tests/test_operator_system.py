"""OperatorSystem: a metriplectic system on a large matrix algebra through the operator curvature.

References, each independent of the CasADi graph under test:

* the exact :class:`rpgeom.MetriplecticSystem` (sympy derivation from the exact Lie–Poisson
  structure and metric) on so(3), su(2) (default) and so(4), su(3) (slow): rhs and jac;
* the structure-constant backend (:meth:`OperatorCurvature.for_algebra`, bincounts over the
  exact table; checked against the exact tensors in ``test_operator_curvature.py``) on
  so(6), su(4), u(3) with three kinds of metric;
* for the trace form, the hand-derived Euler–Arnold + double-bracket field
  :math:`\\dot M = [M, \\Omega] + \\tfrac{s\\varphi'(C)}{4}[[\\Omega, M], \\Omega]` in numpy.

Tolerance 1e-12 relative to the size of the reference: both sides sum O(N^3) products of
O(1) numbers in different orders, so they differ by ~dim x 1e-16 (dim <= 35 here); a wrong
sign or coefficient is an O(1) difference. The Jacobian against central differences (so(6),
su(3)) is checked to 1e-6: with step 1e-5 the truncation error is ~1e-10 and the rounding
error ~1e-11 relative.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import sympy

from rpgeom import (
    BasisWeight,
    Family,
    MetriplecticSystem,
    OperatorCurvature,
    OperatorSystem,
    TraceForm,
    algebras,
    simulate_batch,
)
from rpgeom.app.stability_map import stability_map
from rpgeom.dynamics import integrate
from rpgeom.dynamics.admissibility import CERTIFIED, UNDECIDED
from rpgeom.dynamics.model import NumericModel
from rpgeom.geometry.metric_operator import CoordinateMetric

TOL = 1e-12
PARAMS = {"s": 0.5, "lam": 0.3}
ENTROPY = "-C - lam*C**2"  # phi'' != 0: the Jacobian's s phi''(C) f_D (z/g)^T term counts


def _close(x, ref, tol=TOL):
    x, ref = np.asarray(x, dtype=float), np.asarray(ref, dtype=float)
    assert np.abs(x - ref).max() <= tol * max(1.0, float(np.abs(ref).max())), \
        f"max |diff| {np.abs(x - ref).max():.3g}, reference size {np.abs(ref).max():.3g}"


def _shrunk(rep, block: int, t: float = 0.5) -> np.ndarray:
    """Basis weights t on the elements living in the top-left ``block`` x ``block`` corner
    (a subalgebra), 1 elsewhere: Cheeger's deformation of the bi-invariant metric, whose
    sectional curvature stays >= 0 for 0 < t <= 1, so dS/dt >= 0 although the metric is not
    bi-invariant."""
    w = np.ones(rep.dim)
    for k in range(rep.dim):
        e = rep.basis_matrix(k)
        if not np.any(e[block:, :]) and not np.any(e[:, block:]):
            w[k] = t
    return w


def _model(family, n, weights=None, entropy=ENTROPY, seed=1, metric=None, a=None, **kw):
    alg = algebras.get(family, n=n)
    rep = alg.representation
    rng = np.random.default_rng(seed)
    if metric is None:
        metric = BasisWeight(rep, rng.integers(1, 5, size=rep.dim) / 2 if weights is None
                             else weights)
    if a is None:
        a = rng.integers(1, 7, size=rep.dim) / 4  # H = 1/2 sum a_k z_k^2 (Manakov-type)
    kw.setdefault("parameters", PARAMS)
    kw.setdefault("dissipation_scale", "s")
    return OperatorSystem(f"{family}{n}", alg, metric, a, entropy=entropy, **kw), a


def _exact(model: OperatorSystem, a: np.ndarray) -> MetriplecticSystem:
    """The same system derived exactly: rational H, C and the exact metric of the cometric."""
    rep = model.representation
    curv = OperatorCurvature.for_matrices(rep, model.metric, model.sign)
    z = curv.poisson.coords
    ham = sum((sympy.Rational(str(ai)) * zi**2 for ai, zi in zip(a, z, strict=True)),
              sympy.Integer(0)) / 2
    c = sum((zi**2 / int(g) for zi, g in zip(z, rep.gram, strict=True)), sympy.Integer(0)) / 2
    lam, s = sympy.symbols("lam s")
    return MetriplecticSystem("exact", curv.poisson, curv.metric, ham, -c - lam * c**2,
                              parameters=PARAMS, dissipation_scale=s)


def _compare_with_exact(family, n, weights=None):
    model, a = _model(family, n, weights)
    exact = _exact(model, a)
    assert model.state_names == exact.state_names
    rng = np.random.default_rng(7)
    p = model.parameter_vector
    for _ in range(3):
        z = rng.normal(size=model.dim)
        _close(model.rhs(z, p), exact.rhs(z, p))
        _close(model.jac(z, p), exact.jac(z, p))
        inv, ref = model.evaluate_invariants(z), exact.evaluate_invariants(z)
        assert abs(inv["H"] - ref["H"]) <= TOL * max(1, abs(ref["H"]))
        assert abs(inv["S"] - ref["S"]) <= TOL * max(1, abs(ref["S"]))
    assert set(model.conserved) == set(exact.conserved) == {"H"}
    return model, exact


@pytest.mark.parametrize("family, n, weights", [("so", 3, None), ("su", 2, (1, 1, 0.5))])
def test_rhs_and_jac_match_the_exact_system(family, n, weights):
    model, exact = _compare_with_exact(family, n, weights)
    # a bi-invariance-free metric: the operator verdict is undecided; where the exact path
    # certifies, no sampled state may have dS/dt < 0, where it finds a witness, ours warns
    assert model.admissibility.verdict == UNDECIDED
    if exact.admissibility.verdict == CERTIFIED:
        assert model.admissibility.evidence["min_entropy_rate"] >= 0
        assert not model.admissibility.warnings
    else:
        assert model.admissibility.evidence["min_entropy_rate"] < 0
        assert "dS/dt" in model.admissibility.warnings[0]


@pytest.mark.slow
@pytest.mark.parametrize("family, n, shrink", [("so", 4, False), ("su", 3, True)])
def test_rhs_and_jac_match_the_exact_system_larger(family, n, shrink):
    # one exact build each (the exact admissibility search costs 10-60 s here)
    rep = algebras.get(family, n=n).representation
    _compare_with_exact(family, n, _shrunk(rep, n - 1) if shrink else None)


# -- an independent backend at larger sizes -----------------------------------------------------
def _metrics(rep, rng):
    g = rng.normal(size=(rep.dim, rep.dim))
    return [TraceForm(), BasisWeight(rep, rng.uniform(0.5, 2.0, size=rep.dim)),
            CoordinateMetric(rep, g @ g.T / rep.dim + np.diag(rep.gram))]


def _reference_field(model, alg, z, lam=0.3, s=0.5):
    """zdot from the structure-constant backend: J dH + s phi'(C) M(dH, dC)."""
    rep = model.representation
    sc = OperatorCurvature.for_algebra(alg, model.curvature.operations.cometric(), model.sign)
    c = 0.5 * float(z @ (z / rep.gram))
    dphi = -1.0 - 2.0 * lam * c
    a = model.hamiltonian
    dh = a * z if a.ndim == 1 else a @ z
    return sc.vector_field(z, dh, dphi * z / rep.gram, s)


@pytest.mark.parametrize("family, n", [("so", 6), ("su", 4), ("u", 3)])
def test_field_matches_the_structure_constant_backend(family, n):
    alg = algebras.get(family, n=n)
    rng = np.random.default_rng(4)
    for metric in _metrics(alg.representation, rng):
        model, _ = _model(family, n, metric=metric)
        for _ in range(2):
            z = rng.normal(size=model.dim)
            _close(model.vector_field(z), _reference_field(model, alg, z))


def test_dense_hamiltonian_matrix():
    alg = algebras.get("su", n=3)
    rng = np.random.default_rng(6)
    b = rng.normal(size=(alg.dim, alg.dim))
    model, _ = _model("su", 3, a=b @ b.T / alg.dim + np.eye(alg.dim))
    z = rng.normal(size=model.dim)
    _close(model.vector_field(z), _reference_field(model, alg, z))
    assert model.evaluate_invariants(z)["H"] == pytest.approx(0.5 * z @ model.hamiltonian @ z,
                                                              rel=1e-14)
    assert abs(model.invariant_rates(z)["H"]) <= 1e-12 * np.linalg.norm(z) ** 4


@pytest.mark.parametrize("family, n", [("so", 6), ("su", 3)])
def test_jacobian_matches_central_differences(family, n):
    model, _ = _model(family, n, weights=_shrunk(algebras.get(family, n=n).representation, 2))
    z = np.random.default_rng(9).normal(size=model.dim)
    h = 1e-5
    fd = np.column_stack([(model.vector_field(z + h * e) - model.vector_field(z - h * e)) / (2 * h)
                          for e in np.eye(model.dim)])
    _close(model.jac(z, model.parameter_vector), fd, 1e-6)


@pytest.mark.parametrize("family, n", [("so", 10), ("su", 4)])
def test_trace_form_field_is_euler_arnold_plus_double_bracket(family, n):
    model, a = _model(family, n, metric=TraceForm())
    rep = model.representation
    z = np.random.default_rng(2).normal(size=model.dim)
    m, omega = rep.dual_to_matrix(z), rep.to_matrix(a * z)
    c = 0.5 * float(np.real(np.vdot(m, m)))
    dphi = -1.0 - 2.0 * PARAMS["lam"] * c

    def br(x, y):
        return x @ y - y @ x

    mdot = br(m, omega) + PARAMS["s"] * dphi / 4 * br(br(omega, m), omega)
    _close(model.vector_field(z), rep.dual_from_matrix(mdot))
    assert model.admissibility.verdict == CERTIFIED  # bi-invariant: the double bracket


# -- conserved and driven -----------------------------------------------------------------------
@pytest.mark.parametrize("family, n", [("so", 5), ("su", 3), ("u", 2)])
def test_conserved_is_h_and_the_casimirs_are_driven(family, n):
    model, _ = _model(family, n, weights=_shrunk(algebras.get(family, n=n).representation, 2))
    assert list(model.conserved) == ["H"]
    assert set(model.driven) == {f"c{k}" for k in model.casimir_orders}
    z = np.random.default_rng(3).normal(size=model.dim)
    rates = model.invariant_rates(z)
    size = np.linalg.norm(model.vector_field(z)) * np.linalg.norm(z)
    assert abs(rates["H"]) <= 1e-13 * size
    assert rates["S"] > 0
    for name in model.driven:  # a driven Casimir moves: far above rounding
        assert abs(rates[name]) > 1e-6 * size, name
    # c_2 = 2C exactly, and dS/dt = phi'(C) dC/dt
    c = 0.5 * float(z @ (z / model.representation.gram))
    assert rates["S"] == pytest.approx((-1 - 2 * PARAMS["lam"] * c) * rates["c2"] / 2, rel=1e-10)


def test_without_entropy_every_casimir_is_conserved():
    model, _ = _model("su", 3, entropy=None)
    assert list(model.conserved) == ["H", "c2", "c3", "c4"] and not model.driven
    assert model.admissibility.verdict == CERTIFIED
    z = np.random.default_rng(5).normal(size=model.dim)
    rates = model.invariant_rates(z)
    size = np.linalg.norm(model.vector_field(z)) * np.linalg.norm(z) ** 3
    assert all(abs(v) <= 1e-12 * size for v in rates.values())


# -- the doors: so(10) --------------------------------------------------------------------------
def _axis_family(dim: int) -> Family:
    """Perturbations (size b along a fixed direction) of the equilibria a e_0: M along one
    basis element commutes with DH = a_0 z_0 E_0, and R(DH, DS)DH = 0 for DS parallel to DH."""
    v = np.random.default_rng(11).normal(size=dim)
    v[0] = 0.0
    v /= np.linalg.norm(v)

    def states(a, b):
        eq = np.zeros((a.size, dim))
        eq[:, 0] = a
        return eq + b[:, None] * v, eq

    return Family("axis", "a", "b", states, "perturbed rotations about the first axis",
                  aligned=lambda z, tol: np.linalg.norm(z[:, 1:], axis=1)
                  <= tol * np.linalg.norm(z, axis=1),
                  side=lambda z: z[:, 0], target="axis", other="elsewhere")


def _so(n: int) -> OperatorSystem:
    """A Manakov-type body on so(n) with a non-bi-invariant (Cheeger-shrunk) metric."""
    alg = algebras.get("so", n=n)
    rep = alg.representation
    a = np.random.default_rng(3).uniform(0.5, 2.0, size=rep.dim)
    return OperatorSystem(f"manakov{n}", alg, BasisWeight(rep, _shrunk(rep, n // 2)), a,
                          parameters={"s": 0.1}, dissipation_scale="s",
                          families={"axis": _axis_family(rep.dim)})


def _through_the_doors(model: OperatorSystem, t_final: float, dt: float) -> None:
    assert isinstance(model, NumericModel)
    rng = np.random.default_rng(8)
    z0 = rng.normal(size=model.dim) / np.sqrt(model.dim)
    h0 = model.evaluate_invariants(z0)["H"]
    ends = {}
    for method in ("cvodes", "rk4"):
        traj = integrate.simulate(model, z0, t_final, method=method, n_out=20, dt=dt / 2)
        assert traj.status == "completed", traj.message
        inv = traj.invariants
        assert np.abs(inv["H"] - h0).max() <= 1e-7 * abs(h0)  # RK4's O(dt^4) drift included
        assert np.diff(inv["S"]).min() >= 0  # the entropy increases along the flow
        assert inv["S"][-1] > inv["S"][0]
        ends[method] = traj.z[-1]
    _close(ends["rk4"], ends["cvodes"], 1e-7)
    # simulate_batch: the compiled fixed-step RK4 graph, one step per check (dt = t / checks)
    z0s = z0 + 0.01 * rng.normal(size=(3, model.dim))
    res = simulate_batch(model, z0s, t_final, method="rk4", dt=dt, n_checks=20, threads=1)
    assert list(res.status) == ["not_converged"] * 3 and res.completed == 3
    assert np.all(res.invariant_drift["H"] <= 1e-6 * abs(h0))
    one = integrate.simulate(model, z0s[0], t_final, method="cvodes", n_out=20)
    _close(res.z_final[0], one.z[-1], 1e-5)  # RK4 at dt against CVODES at 1e-10
    # a stability map: the same batch graph (memo), linear stability at the equilibria
    smap = stability_map(model, "axis", [0.5, 1.0], [0.0, 0.02], t_final, dt=dt,
                         threads=1, n_checks=20)
    assert smap.status.shape == (2, 2)
    assert set(smap.linear.ravel()) <= {"stable", "unstable", "marginal"}
    assert np.all(smap.status[:, 0] == "converged")  # b = 0: the equilibrium itself


def test_so10_enters_every_door():
    _through_the_doors(_so(10), 2.0, 0.1)


@pytest.mark.slow
def test_so30_enters_every_door():
    model = _so(30)
    assert model.dim == 435
    _through_the_doors(model, 2.0, 0.1)


# -- declarations, copies, hashing --------------------------------------------------------------
def test_parameters_hash_and_pickle():
    model, _ = _model("so", 5)
    other = model.with_parameters(s=2.0)
    assert other.rhs is model.rhs and other.source_hash == model.source_hash
    z = np.random.default_rng(1).normal(size=model.dim)
    assert not np.allclose(other.vector_field(z), model.vector_field(z))
    _close(model.vector_field(z, {"s": 2.0}), other.vector_field(z))
    again = pickle.loads(pickle.dumps(model))
    assert again.source_hash == model.source_hash
    _close(again.vector_field(z), model.vector_field(z), 0)
    for changed in (_model("so", 5, seed=2)[0], _model("so", 5, entropy="-C")[0],
                    _model("so", 5, metric=TraceForm())[0], _model("so", 5, sign=1)[0]):
        assert changed.source_hash != model.source_hash
    _close(model.from_matrix(model.to_matrix(z)), z)


@pytest.mark.parametrize("kwargs, message", [
    ({"algebra": "sl"}, "skew-Hermitian"),
    ({"entropy": "-C - q"}, "undeclared symbol"),
    ({"dissipation_scale": -1}, "must be positive"),
    ({"dissipation_scale": "C"}, "parameters only"),
    ({"casimir_orders": (2, 3)}, "odd k"),
    ({"hamiltonian": np.ones(4)}, "shape"),
    ({"sign": 2}, "sign"),
])
def test_bad_declarations_are_refused(kwargs, message):
    alg = algebras.get("sl" if kwargs.get("algebra") == "sl" else "so", n=3)
    args = {"name": "m", "algebra": alg, "metric": TraceForm(),
            "hamiltonian": np.ones(alg.dim), "parameters": {"s": 1.0}}
    args.update({k: v for k, v in kwargs.items() if k != "algebra"})
    with pytest.raises(ValueError, match=message):
        OperatorSystem(**args)
    model = OperatorSystem("m", algebras.get("so", n=3), TraceForm(), np.ones(3),
                           parameters={"s": 1.0}, dissipation_scale="s")
    with pytest.raises(KeyError, match="no parameter"):
        model.with_parameters(q=1.0)
    with pytest.raises(ValueError, match="must be positive"):
        model.with_parameters(s=0.0)
    with pytest.raises(ValueError, match="3 entries"):
        model.vector_field(np.ones(4))
