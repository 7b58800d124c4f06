"""Zeitlin's su(N) Euler model with metriplectic relaxation (rpgeom.euler2d, rpgeom euler2d)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy

from rpgeom.algebras.matrix_family import MatrixRepresentation
from rpgeom.euler2d.dissipation import curvature_field, double_bracket
from rpgeom.euler2d.evolution import evolve
from rpgeom.euler2d.hoppe_yau import HoppeYauLaplacian, spin_matrices
from rpgeom.euler2d.initial import (
    check_vorticity,
    default_enstrophy,
    load_vorticity,
    project_modes,
    random_vorticity,
)
from rpgeom.euler2d.integrators import (
    EntropyDecreaseError,
    cayley_conjugate,
    isospectral_step,
    midpoint_step,
    predict,
)
from rpgeom.euler2d.render import sphere_grid, symbol
from rpgeom.euler2d.zeitlin import ZeitlinModel, pairing

bracket = MatrixRepresentation.bracket  # the commutator AB - BA

def _su(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    w = z - z.conj().T
    return w - np.trace(w) / n * np.eye(n)


def _model(n: int, scale: float = 1.0) -> ZeitlinModel:
    field, source = curvature_field(n)
    return ZeitlinModel(n, field, scale=scale, source=source)


# -- the Hoppe–Yau Laplacian ------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 3, 4, 7])
def test_spin_matrices(n):
    s1, s2, s3 = spin_matrices(n)
    s = (n - 1) / 2
    for a, b, c in ((s1, s2, s3), (s2, s3, s1), (s3, s1, s2)):
        assert np.allclose(bracket(a, b), 1j * c, atol=1e-13)
        assert np.allclose(a, a.conj().T)
    assert np.allclose(s1 @ s1 + s2 @ s2 + s3 @ s3, s * (s + 1) * np.eye(n), atol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 9])
def test_laplacian_is_minus_the_adjoint_casimir(n):
    w = _su(n, 1)
    ref = -sum(bracket(s, bracket(s, w)) for s in spin_matrices(n))
    assert np.allclose(HoppeYauLaplacian(n).apply(w), ref, atol=1e-12 * np.linalg.norm(ref))


@pytest.mark.parametrize("n", [2, 3, 4, 6, 8])
def test_laplacian_spectrum(n):
    lap = HoppeYauLaplacian(n)
    dense = np.array([lap.apply(e.reshape(n, n)).ravel() for e in np.eye(n * n)]).T
    assert np.array_equal(dense, dense.T)  # real symmetric: self-adjoint
    expected = np.sort(np.concatenate([[-l * (l + 1)] * (2 * l + 1) for l in range(n)]))
    assert np.max(np.abs(np.sort(np.linalg.eigvalsh(dense)) - expected)) < 1e-12 * n * n
    for d in range(-(n - 1), n):
        got = np.sort(-np.linalg.eigvalsh(lap.diagonal_block(d)))
        want = np.array([l * (l + 1) for l in range(abs(d), n)], dtype=float)
        assert np.max(np.abs(got - want)) < 1e-11 * n * n


@pytest.mark.parametrize("n", [2, 3, 8, 17, 40])
def test_laplacian_inverse_on_su(n):
    lap = HoppeYauLaplacian(n)
    w = _su(n, 2)
    p = lap.solve(w)
    assert abs(np.trace(p)) < 1e-12 * np.linalg.norm(p)
    assert np.linalg.norm(lap.apply(p) - w) < 1e-12 * np.linalg.norm(w)
    assert np.linalg.norm(lap.solve(lap.apply(w)) - w) < 1e-12 * np.linalg.norm(w)
    # the identity (l = 0) is dropped: solve is the pseudo-inverse
    assert np.linalg.norm(lap.solve(w + 3j * np.eye(n)) - p) < 1e-12 * np.linalg.norm(p)


@pytest.mark.parametrize("n", [3, 10])
def test_laplacian_self_adjoint_and_commutes_with_dagger(n):
    lap = HoppeYauLaplacian(n)
    rng = np.random.default_rng(3)
    x = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    y = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    assert abs(np.vdot(x, lap.apply(y)) - np.vdot(lap.apply(x), y)) < 1e-12 * n ** 4
    assert np.allclose(lap.apply(x.conj().T), lap.apply(x).conj().T, atol=1e-12)
    assert np.allclose(lap.solve(x.conj().T), lap.solve(x).conj().T, atol=1e-12)


# -- initial states -----------------------------------------------------------------------
def test_random_vorticity():
    n, modes = 12, 3
    w = random_vorticity(n, seed=5, modes=modes)
    assert np.array_equal(w, random_vorticity(n, seed=5, modes=modes))
    assert not np.array_equal(w, random_vorticity(n, seed=6, modes=modes))
    assert np.allclose(w, -w.conj().T) and abs(np.trace(w)) < 1e-12
    assert np.isclose(np.linalg.norm(w) ** 2, default_enstrophy(n))
    assert np.allclose(project_modes(w, modes), w, atol=1e-12)  # only l <= L
    assert np.linalg.norm(project_modes(w, 1)) > 0
    # -Δ has eigenvalues l(l+1) in [2, L(L+1)] on the field
    lap = HoppeYauLaplacian(n)
    ratio = pairing(w, -lap.apply(w)) / pairing(w, w)
    assert 2 - 1e-12 <= ratio <= modes * (modes + 1) + 1e-12
    x = _su(n)
    assert np.allclose(project_modes(x, n - 1), x, atol=1e-11)


def test_load_vorticity(tmp_path):
    w = random_vorticity(6, seed=1)
    good = tmp_path / "w.npy"
    np.save(good, w)
    assert np.allclose(load_vorticity(good), w)
    bad = {"shape": np.zeros((3, 4)), "finite": np.full((3, 3), np.nan),
           "skew-Hermitian": np.eye(3) + w[:3, :3], "traceless": 1j * np.eye(3),
           "zero": np.zeros((3, 3))}
    for problem, value in bad.items():
        path = tmp_path / f"{problem}.npy"
        np.save(path, value)
        with pytest.raises(ValueError, match=str(path)):
            load_vorticity(path)
    (tmp_path / "junk.npy").write_text("not numpy")
    with pytest.raises(ValueError, match="cannot be read"):
        load_vorticity(tmp_path / "junk.npy")
    with pytest.raises(ValueError, match="not skew-Hermitian"):
        check_vorticity(np.ones((2, 2)))
    np.save(tmp_path / "big.npy", np.zeros((5, 5)))
    with pytest.raises(ValueError, match="exceeds the limit"):
        load_vorticity(tmp_path / "big.npy", max_n=4)


# -- the model --------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [2, 4, 9, 16])
def test_curvature_field_is_the_double_bracket(n):
    field, _ = curvature_field(n)
    w = random_vorticity(n, seed=n, modes=min(3, n - 1))
    p = HoppeYauLaplacian(n).solve(w)
    got, want = field(-p, -w), double_bracket(-p, -w)
    assert np.linalg.norm(got - want) <= 1e-12 * np.linalg.norm(want)
    a, b = _su(n, 7), _su(n, 8)  # and at arbitrary gradients
    assert np.linalg.norm(field(a, b) - double_bracket(a, b)) <= 1e-12 * np.linalg.norm(
        double_bracket(a, b))


@pytest.mark.parametrize("n", [2, 3])
def test_curvature_field_matches_the_exact_tensors(n):
    """The matrix field against rpgeom's exact rational tensors (Γ, R of the Lie–Poisson
    structure of su(N) in the representation's Frobenius-orthogonal basis, cometric
    g^{ij} = <E_i, E_j>), in dual coordinates z_i = <M, E_i>."""
    import sympy

    from rpgeom import algebras
    from rpgeom.geometry.connection import ContravariantLeviCivita
    from rpgeom.geometry.metric import ConstantMetric
    from rpgeom.geometry.poisson import LiePoisson

    algebra = algebras.get("su", n=n)
    rep = algebra.representation
    cometric = ConstantMetric(sympy.diag(*[int(x) for x in rep.gram]))
    exact = ContravariantLeviCivita(LiePoisson(algebra), cometric).curvature()
    field, _ = curvature_field(n)
    dh, ds = _su(n, 4), _su(n, 5)
    want = np.array(exact.metriplectic_field(rep.from_matrix(dh), rep.from_matrix(ds)),
                    dtype=float)
    got = rep.dual_from_matrix(field(dh, ds))
    assert np.linalg.norm(got - want) <= 1e-12 * np.linalg.norm(want)
    assert np.linalg.norm(want) > 0


def test_model_rates():
    n = 10
    m = _model(n, scale=2.0)
    w = random_vorticity(n, seed=3, modes=4)
    p = m.stream(w)
    f = m.field(w)
    assert m.energy(w) > 0
    assert abs(pairing(-p, f)) < 1e-12 * np.linalg.norm(p) * np.linalg.norm(f)  # dH/dt = 0
    assert np.isclose(pairing(-w, f), m.entropy_rate(w), rtol=1e-10)  # dS/dt = s (S, S)
    assert m.entropy_rate(w) > 0
    assert np.allclose(m.dissipative_field(w), 0.5 * bracket(p, bracket(p, w)))
    c = m.casimirs(w)
    assert np.isclose(c[0], -2 * m.entropy(w))
    # the second method: the bi-invariant closed forms (the trace form's double bracket)
    assert np.isclose(m.entropy_rate(w), 0.25 * 2.0 * np.linalg.norm(bracket(p, w)) ** 2,
                      rtol=1e-10)
    for k in (3, 4):
        closed = 0.25 * 2.0 * pairing(bracket(m.casimir_gradient(w, k), -p), bracket(-w, -p))
        assert np.isclose(m.casimir_rate(w, k), closed, rtol=1e-9)
    assert abs(m.casimir_rate(w, 3)) > 1e-8  # not a conserved quantity of the dissipation
    # the rates follow the injected field, not the closed form: twice the field, twice the rate
    twice = ZeitlinModel(n, lambda dh, ds: 2.0 * double_bracket(dh, ds), scale=2.0)
    assert np.isclose(twice.entropy_rate(w), 2.0 * m.entropy_rate(w), rtol=1e-12)
    assert np.isclose(twice.casimir_rate(w, 3), 2.0 * m.casimir_rate(w, 3), rtol=1e-12)
    with pytest.raises(ValueError, match="scale"):
        ZeitlinModel(n, double_bracket, scale=-1.0)


# -- integrators --------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [8, 12, 16])
def test_midpoint_conserves_energy_and_raises_entropy(n):
    m = _model(n, scale=1.0)
    w = random_vorticity(n, seed=n, modes=4)
    h0, s_prev = m.energy(w), m.entropy(w)
    for _ in range(25):
        w, info = midpoint_step(m, w, 0.2)
        s_new = m.entropy(w)
        assert s_new - s_prev >= 0  # every step
        assert info.entropy_change >= 0
        s_prev = s_new
        assert abs(m.energy(w) - h0) <= 1e-10 * h0
    assert s_prev > -0.5 * default_enstrophy(n)


def test_isospectral_keeps_casimirs():
    n = 12
    m = _model(n, scale=0.0)
    w = random_vorticity(n, seed=2, modes=4)
    c0, h0 = m.casimirs(w), m.energy(w)
    spectrum = np.linalg.eigvalsh(-1j * w)
    for _ in range(30):
        w, _info = isospectral_step(m, w, 0.5)
    assert np.max(np.abs(m.casimirs(w) - c0) / np.abs(c0)) < 1e-10
    assert np.max(np.abs(np.linalg.eigvalsh(-1j * w) - spectrum)) < 1e-12 * np.linalg.norm(w)
    assert 0 < abs(m.energy(w) - h0) < 1e-2 * h0  # O(h^2), not exact
    with pytest.raises(ValueError, match="scale"):
        isospectral_step(_model(n, 1.0), w, 0.1)


def test_casimir_change_matches_the_prediction():
    """Δc_3 measured along a dissipative run equals ∫ s (c_3, S) dt: consistency, the
    dissipation does not conserve c_3."""
    n, dt, steps = 8, 0.02, 100
    m = _model(n, scale=3.0)
    w = random_vorticity(n, seed=11, modes=3)
    c_start = m.casimirs(w)[1]
    rates = [m.casimir_rate(w, 3)]
    hamiltonian = ZeitlinModel(n, double_bracket, scale=0.0)
    for _ in range(steps):
        w, _info = midpoint_step(m, w, dt)
        rates.append(m.casimir_rate(w, 3))
    measured = m.casimirs(w)[1] - c_start
    # the Hamiltonian part conserves c_3 only up to the midpoint rule's O(h^2) error:
    # subtract a pure-Euler run's change from the same state
    w_h = random_vorticity(n, seed=11, modes=3)
    for _ in range(steps):
        w_h, _info = midpoint_step(hamiltonian, w_h, dt)
    euler_error = hamiltonian.casimirs(w_h)[1] - c_start
    predicted = float(np.trapezoid(rates, dx=dt))
    assert abs(measured) > 10 * abs(euler_error)
    assert abs(measured - predicted) <= 1e-3 * abs(predicted) + 2 * abs(euler_error)


def test_entropy_decrease_is_an_error():
    n = 6

    def anti(dh, ds):  # the wrong sign: entropy would decrease
        return -double_bracket(dh, ds)

    m = ZeitlinModel(n, anti, scale=1.0)
    with pytest.raises(EntropyDecreaseError, match="decreased"):
        midpoint_step(m, random_vorticity(n, seed=1, modes=3), 0.1)


# -- relaxation ---------------------------------------------------------------------------------
def steady_state(n):
    return 1j * spin_matrices(n)[2]


def test_relax_records_and_stops_at_steady_state():
    n = 8
    m = _model(n, scale=5.0)
    run = evolve(m, random_vorticity(n, seed=4, modes=3), t_final=3.0, dt=0.1)
    assert run.steps == 30 and run.t[-1] == 3.0
    assert run.energy_drift() < 1e-10 and np.all(np.diff(run.entropy) >= 0)
    # recorded at the start and every RECORD_EVERY = 10 steps (the last included)
    assert run.casimirs.shape == (4, 4)
    np.testing.assert_allclose(run.t, [0.0, 1.0, 2.0, 3.0], rtol=1e-15)
    every = evolve(m, random_vorticity(n, seed=4, modes=3), t_final=3.0, dt=0.1,
                   record_every=1)
    assert every.casimirs.shape == (31, 4) and every.steps == 30
    # the same run, recorded more often: the rows it shares are the same numbers
    np.testing.assert_array_equal(every.casimirs[::10], run.casimirs)
    np.testing.assert_array_equal(every.final, run.final)
    with pytest.raises(ValueError, match="record_every"):
        evolve(m, steady_state(n), 1.0, 0.1, record_every=0)
    run = evolve(m, random_vorticity(n, seed=4, modes=3), t_final=2.55, dt=0.1)
    assert run.steps == 26 and run.t[-1] == 2.55 and run.t[-2] == pytest.approx(2.0)
    steady = 1j * spin_matrices(n)[2]  # l = 1: solid-body rotation, [P, W] = 0
    run = evolve(m, steady, t_final=10.0, dt=0.1, steady_tol=1e-10)
    assert run.converged and run.steps == 1
    with pytest.raises(ValueError, match="non-finite"):
        evolve(m, np.full((n, n), np.nan), 1.0, 0.1)
    with pytest.raises(ValueError, match="dt"):
        evolve(m, steady, 1.0, 0.0)


def test_symbol_of_spin_matrices():
    n = 7
    theta, phi = sphere_grid(12)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    s = (n - 1) / 2
    refs = (np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t))
    for mat, ref in zip(spin_matrices(n), refs, strict=True):
        assert np.allclose(symbol(1j * mat, theta, phi), n * s * ref, atol=1e-12)


# -- the command ----------------------------------------------------------------------------------
def _run(argv, capsys):
    from rpgeom.app.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_writes_everything(tmp_path, capsys):
    out = tmp_path / "run"
    code, stdout, err = _run(["euler2d", "--n", "6", "--t-final", "400", "--dt", "0.2",
                              "--scale", "20", "--steady-tol", "1e-4", "--grid", "12",
                              "--out", str(out), "--json", "--quiet"], capsys)
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["status"] == "relaxed" and summary["run"]["converged"]
    assert "OperatorCurvature" in summary["dissipation"]
    names = {"initial.png", "relaxed.png", "series.png", "scatter.png", "series.csv",
             "final_state.npy", "summary.json"}
    assert names == {p.name for p in out.iterdir()}
    assert json.loads((out / "summary.json").read_text())["N"] == 6
    w = np.load(out / "final_state.npy")
    assert w.shape == (6, 6) and np.allclose(w, -w.conj().T)
    rows = (out / "series.csv").read_text().splitlines()
    # a header, then records at the start, after every RECORD_EVERY-th step and after the last
    from rpgeom.euler2d.evolution import RECORD_EVERY

    steps = summary["run"]["steps"]
    records = 1 + steps // RECORD_EVERY + (1 if steps % RECORD_EVERY else 0)
    assert rows[0].startswith("t,H,S,c2") and len(rows) == 1 + records
    assert (out / "initial.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_not_relaxed_is_exit_1(capsys):
    code, stdout, _ = _run(["euler2d", "--n", "6", "--t-final", "0.3", "--dt", "0.1",
                            "--quiet"], capsys)
    assert code == 1 and "not relaxed" in stdout


@pytest.mark.parametrize("argv, message", [
    (["--n", "1"], "--n must be between"),
    (["--n", "1000"], "--n must be between"),
    (["--dt", "-1"], "--dt"),
    (["--t-final", "0"], "--t-final"),
    (["--scale", "-2"], "--scale"),
    (["--modes", "9", "--n", "6"], "--modes"),
    (["--method", "isospectral"], "--scale 0"),
    (["--initial", "missing.npy"], "no such file"),
    (["--initial", "x.npy", "--seed", "1"], "do not combine"),
    (["--grid", "3"], "--grid"),
    (["--dt", "1e-9"], "budget"),
    (["--n", "256", "--t-final", "1e5", "--dt", "1"], "work budget"),
    (["--initial", "."], "not a regular file"),
])
def test_cli_refuses_bad_input(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = _run(["euler2d", "--quiet", *argv], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_cli_refuses_bad_initial_file(tmp_path, capsys):
    path = tmp_path / "w.npy"
    np.save(path, np.ones((6, 6)))
    code, _, err = _run(["euler2d", "--n", "6", "--initial", str(path), "--quiet"], capsys)
    assert code == 2 and "skew-Hermitian" in err
    np.save(path, random_vorticity(5, seed=0))
    code, _, err = _run(["euler2d", "--n", "6", "--initial", str(path), "--quiet"], capsys)
    assert code == 2 and "--n is 6" in err


@pytest.mark.parametrize("n", [3, pytest.param(4, marks=pytest.mark.slow)])  # su(4): ~30 s exact
def test_laplacian_weighted_metric_matches_the_exact_tensors(n):
    """The metric weighted by -Δ_N (positive on su(N), not bi-invariant): the matrix-form
    operator curvature against the exact Koszul tensors of the same metric. -Δ_N has
    integer entries in rpgeom's su(N) basis here, so the exact metric is the float one
    read off exactly (checked); 1e-12 relative is float rounding of O(dim) sums."""
    from rpgeom import ConstantMetric, ContravariantLeviCivita, LiePoisson, algebras
    from rpgeom.geometry.metric_operator import CallableMetric
    from rpgeom.geometry.operator_curvature import OperatorCurvature

    alg = algebras.get("su", n=n)
    rep = alg.representation
    lap = HoppeYauLaplacian(n)
    metric = CallableMetric(lambda a: -lap.apply(a), lambda a: -lap.solve(a), positive=True,
                            name="-Laplacian")
    g = metric.cometric(rep)
    g_exact = sympy.Matrix(*g.shape, lambda i, j: sympy.nsimplify(g[i, j], rational=True,
                                                                   tolerance=1e-12))
    assert np.abs(np.array(g_exact, dtype=float) - g).max() < 1e-12
    exact = ContravariantLeviCivita(LiePoisson(alg), ConstantMetric(g_exact)).curvature()
    op = OperatorCurvature.for_matrices(rep, metric)
    assert op.dissipation_verdict().verdict == "undecided"  # not bi-invariant
    rng = np.random.default_rng(n)
    for _ in range(3):
        a, b, c = rng.standard_normal((3, rep.dim))
        for got, ref in ((op.action(a, b, c), exact.action(a, b, c)),
                         (op.metriplectic_field(a, b), exact.metriplectic_field(a, b))):
            ref = np.asarray(ref, dtype=float)
            assert np.abs(np.asarray(got) - ref).max() <= 1e-12 * np.abs(ref).max()


def test_the_progress_bar_measures_the_nearer_goal():
    """Steadiness from 0.5 toward 1e-4: halfway on a log scale is sqrt(0.5e-4) ~ 7.07e-3;
    a run that reaches the goal early shows a full bar, not its share of --t-final."""
    from rpgeom.app.euler2d_command import _ProgressBar

    bar = _ProgressBar(False, 1e-4)
    assert bar.fraction(1, 600, 0.5) == pytest.approx(1 / 600)
    assert bar.fraction(10, 600, (0.5 * 1e-4) ** 0.5) == pytest.approx(0.5)
    assert bar.fraction(100, 600, 1e-4) == 1.0
    assert _ProgressBar(False, None).fraction(300, 600, 1e-9) == 0.5  # pure Euler: time only


# -- the fast paths: compiled Poisson solve, Cayley conjugation, Casimirs, predictor ----------
@pytest.mark.parametrize("n", [2, 3, 8, 64])
def test_compiled_poisson_solve_is_the_laplacian_inverse(n):
    m = _model(n, scale=0.0)
    w = random_vorticity(n, seed=1, modes=min(4, n - 1))
    p = m.stream(w)
    np.testing.assert_allclose(p, m.laplacian.solve(w), rtol=0, atol=1e-13 * np.abs(p).max())
    np.testing.assert_allclose(m.laplacian.apply(p), w, rtol=0, atol=1e-12 * np.abs(w).max())
    assert abs(np.trace(p)) < 1e-13 * np.abs(p).max()
    np.testing.assert_array_equal(p, -p.conj().T)  # the lower half is written from the upper
    with pytest.raises(ValueError, match="expected an"):
        m.stream(np.zeros((n + 1, n + 1), dtype=complex))


def test_cayley_conjugation_is_the_unitary_conjugation():
    n = 12
    w = random_vorticity(n, seed=3, modes=4)
    a = 0.05 * _model(n, scale=0.0).stream(random_vorticity(n, seed=5, modes=4))
    eye = np.eye(n)
    c = (eye + a) @ np.linalg.inv(eye - a)
    np.testing.assert_allclose(c @ c.conj().T, eye, atol=1e-14)
    want = c @ w @ c.conj().T
    got = cayley_conjugate(w, a)
    np.testing.assert_allclose(got, want, atol=1e-13 * np.abs(w).max())
    np.testing.assert_allclose(np.linalg.eigvalsh(-1j * got), np.linalg.eigvalsh(-1j * w),
                               atol=1e-13 * np.abs(w).max())


def test_casimirs_from_the_spectrum_equal_the_traces_of_powers():
    n = 10
    m = _model(n, scale=0.0)
    w = random_vorticity(n, seed=6, modes=4)
    x = -1j * w
    want = [np.trace(np.linalg.matrix_power(x, k)).real for k in range(2, 6)]
    np.testing.assert_allclose(m.casimirs(w), want, rtol=1e-12, atol=1e-12 * abs(want[0]))


def test_the_extrapolated_guess_saves_iterations_and_not_accuracy():
    """The same steps started from the three-iterate extrapolation and from the two-state
    guess converge to the same states (within the solver tolerance), in fewer iterations
    (measured: 7.0 -> 6.0 a step at N = 64, dt = 0.1; none saved at N = 32)."""
    n, dt = 64, 0.1
    m = _model(n, scale=0.0)
    w0 = random_vorticity(n, seed=0, modes=4)
    counts, finals = {}, {}
    for depth in (0, 3):
        w, prev, hist, its = w0, None, [], 0
        for _ in range(20):
            new, info = isospectral_step(m, w, dt, previous=prev, history=hist[:depth])
            prev, w, its = w, new, its + info.iterations
            hist = [info.iterate, *hist][:3]
        counts[depth], finals[depth] = its, w
    assert counts[3] < counts[0]
    np.testing.assert_allclose(finals[3], finals[0], atol=1e-12 * np.abs(w0).max())
    np.testing.assert_allclose(predict(w0, None, [3 * w0, 2 * w0, w0]), 4 * w0)  # linear: exact
