"""Tests of rpgeom.simulate_batch: accuracy against CVODES, statuses, parameter
batches, interrupts, threads/chunks, the uncompiled reference and the dask path."""

from __future__ import annotations

import pickle
import shutil
import warnings

import numpy as np
import pytest

from rpgeom import simulate_batch, systems
from rpgeom.batch import (
    CONVERGED,
    DIVERGED,
    INTERRUPTED,
    LEFT_DOMAIN,
    NOT_CONVERGED,
    STATUSES,
    BatchSettings,
)
from rpgeom.dynamics.system import MetriplecticSystem

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="simulate_batch compiles C: needs gcc or cc on PATH")

FIG1 = [1, 0, 4.2, 1, 0, 2.8]
FIG2 = [0.5, 0, 5.2, 0.3, 0, 3]
FIG6 = [1, 0, 2.8, 1, 0, 4.2]


@pytest.fixture(scope="module")
def linear():
    return systems.get("heavy_top", entropy="linear")


@pytest.fixture(scope="module")
def log():
    return systems.get("heavy_top", entropy="log")


def states(k: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.asarray(FIG1) + rng.normal(scale=0.2, size=(k, 6))


def small_gamma_dot_l() -> np.ndarray:
    """A state with Γ·L = 1e-3 > 0, where the log entropy's field (∝ 1/Γ·L) is stiff."""
    L = np.array([-3.682, -0.815, -2.411])
    G = np.array([0.388, -0.523, -0.416])
    G = G - (L @ G - 1e-3) / (L @ L) * L
    return np.concatenate([L, G])


# -- accuracy ---------------------------------------------------------------------------------
@pytest.mark.parametrize("method, tol", [("rk4", 2e-7), ("erk", 2e-8)])
def test_final_states_and_samples_match_cvodes(linear, method, tol):
    z0 = np.vstack([FIG1, FIG2, FIG6, states(1)[0]])
    res = simulate_batch(linear, z0, 20.0, method=method, dt=0.01, n_samples=10)
    assert res.samples.shape == (4, 11, 6) and res.t_samples.shape == (11,)
    np.testing.assert_allclose(res.t_samples, np.linspace(0, 20, 11))
    assert res.completed == 4 and not res.interrupted
    for i, z in enumerate(z0):
        ref = linear.simulate(z, 20.0, n_out=10, rtol=1e-12, atol=1e-14)
        assert ref.ok
        np.testing.assert_allclose(res.z_final[i], ref.final, rtol=0, atol=tol)
        np.testing.assert_allclose(res.samples[i], ref.z, rtol=0, atol=tol)
        np.testing.assert_array_equal(res.samples[i, 0], z)
        assert res.t_end[i] == 20.0
        # drift reported = max over the samples of |I(t) - I(0)| of the batch's own samples
        inv = np.array([linear.evaluate_invariants(s)["H"] for s in res.samples[i]])
        assert res.invariant_drift["H"][i] == pytest.approx(np.abs(inv - inv[0]).max(),
                                                            abs=1e-13)
    assert set(res.invariant_drift) == set(linear.conserved) == {"H", "Gamma^2"}


def test_midpoint_keeps_quadratic_invariants(linear):
    z0 = np.vstack([FIG1, FIG2])
    mid = simulate_batch(linear, z0, 20.0, method="midpoint_unrolled", dt=0.02, n_samples=10)
    rk4 = simulate_batch(linear, z0, 20.0, method="rk4", dt=0.02, n_samples=10)
    for name in ("H", "Gamma^2"):
        assert np.all(mid.invariant_drift[name] < 1e-12)
        assert np.all(rk4.invariant_drift[name] > 100 * mid.invariant_drift[name])
    ref = [linear.simulate(z, 20.0, n_out=10).z for z in z0]
    # second order: close to the reference, but far less so than RK4 at the same step
    err_mid = max(np.abs(mid.samples[i] - ref[i]).max() for i in range(2))
    err_rk4 = max(np.abs(rk4.samples[i] - ref[i]).max() for i in range(2))
    assert err_mid < 1e-2 and err_rk4 < 1e-6 < err_mid


def test_uncompiled_reference_is_identical(linear):
    z0 = states(3)
    a = simulate_batch(linear, z0, 5.0, dt=0.01, n_samples=5)
    b = simulate_batch(linear, z0, 5.0, dt=0.01, n_samples=5, compile=False)
    assert a.timing["backend"] == "compiled" and b.timing["backend"] == "uncompiled"
    np.testing.assert_array_equal(a.samples, b.samples)
    np.testing.assert_array_equal(a.status, b.status)


def test_threads_and_chunks_do_not_change_results(linear):
    z0 = states(37, seed=3)
    base = simulate_batch(linear, z0, 5.0, dt=0.01, threads=1, chunk_size=37)
    for threads, chunk in [(2, 8), (2, 37), (1, 5)]:
        other = simulate_batch(linear, z0, 5.0, dt=0.01, threads=threads, chunk_size=chunk)
        np.testing.assert_array_equal(other.z_final, base.z_final)
        np.testing.assert_array_equal(other.invariant_drift["H"], base.invariant_drift["H"])
        assert other.timing["chunks"] == -(-37 // chunk)


# -- statuses ---------------------------------------------------------------------------------
def test_statuses_converged_not_converged_diverged(linear):
    # FIG1 relaxes by t = 100 at lam = 0.1; at lam = 1e-3 it is far from relaxed; a spin of
    # L3 = 300 (|ω| dt = 15 at dt = 0.1) is beyond RK4's stability region and blows up.
    z0 = np.array([FIG1, FIG1, [0, 0, 300.0, 0.1, 0, 1]])
    lam = np.array([0.1, 1e-3, 0.1])
    res = simulate_batch(linear, z0, 100.0, dt=0.1, params={"lam": lam}, n_samples=50)
    assert list(res.status) == [CONVERGED, NOT_CONVERGED, DIVERGED]
    assert res.field_norm[0] < 1e-6 <= res.field_norm[1]
    # the diverged trajectory keeps its last finite sample, never NaN
    assert np.all(np.isfinite(res.z_final))
    assert res.t_end[2] < 100.0 and np.linalg.norm(res.z_final[2]) < 1e8
    k = int(round(res.t_end[2] / 2.0))
    np.testing.assert_array_equal(res.samples[2, k], res.z_final[2])
    assert np.all(np.isnan(res.samples[2, k + 1:]))
    assert np.all(np.isfinite(res.samples[:2]))
    # converged matches the CVODES endpoint and the relaxed state
    ref = linear.simulate(FIG1, 100.0)
    np.testing.assert_allclose(res.z_final[0], ref.final, atol=1e-6)
    assert res.counts() == {**{s: 0 for s in STATUSES}, CONVERGED: 1, NOT_CONVERGED: 1,
                            DIVERGED: 1}
    np.testing.assert_array_equal(res.mask(DIVERGED), [False, False, True])


def test_left_domain_for_log_entropy(log):
    z = small_gamma_dot_l()
    res = simulate_batch(log, np.vstack([z, FIG1]), 10.0, dt=0.01, n_samples=10)
    assert list(res.status) == [LEFT_DOMAIN, NOT_CONVERGED]
    kept = res.z_final[0]
    assert res.t_end[0] < 10.0 and np.all(np.isfinite(kept))
    assert kept[:3] @ kept[3:] > 0  # the state kept is inside the domain
    log.check_state(kept)
    # the exact flow stays inside (Γ·L only grows); adaptive CVODES shows it
    assert log.simulate(z, 10.0).ok
    # an initial state outside the domain: refused by default, marked on request
    bad = np.array([1, 0, 0, -1, 0, 0.0])
    with pytest.raises(ValueError, match="domain"):
        simulate_batch(log, np.vstack([FIG1, bad]), 10.0, dt=0.01, n_samples=10)
    marked = simulate_batch(log, np.vstack([FIG1, bad]), 10.0, dt=0.01, n_samples=10,
                            on_invalid="mark")
    assert list(marked.status) == [NOT_CONVERGED, LEFT_DOMAIN]
    assert marked.t_end[1] == 0 and np.array_equal(marked.z_final[1], bad)
    np.testing.assert_array_equal(marked.z_final[0], res.z_final[1])


# -- parameters -------------------------------------------------------------------------------
def test_parameter_batches_match_single_runs(linear):
    names = linear.parameter_names
    assert names == ["I1", "I3", "xi", "lam"]
    p = np.array([[1, 2, 1, 0.05], [1, 2, 0.5, 0.2], [1.5, 2, 1, 0.1]])
    z0 = np.array([FIG1, FIG1, FIG2])
    res = simulate_batch(linear, z0, 20.0, params=p, dt=0.01)
    np.testing.assert_array_equal(res.params, p)
    for i in range(3):
        ref = linear.simulate(z0[i], 20.0, params=dict(zip(names, p[i], strict=True)))
        np.testing.assert_allclose(res.z_final[i], ref.final, atol=2e-8)
    # a single vector, a mapping and the default are broadcast the same way
    one = simulate_batch(linear, z0, 20.0, params=p[0], dt=0.01)
    mapping = simulate_batch(linear, z0, 20.0, params={"lam": 0.05}, dt=0.01)
    default = simulate_batch(linear.with_parameters(lam=0.05), z0, 20.0, dt=0.01)
    np.testing.assert_array_equal(one.z_final, mapping.z_final)
    np.testing.assert_array_equal(one.z_final, default.z_final)
    with pytest.raises(ValueError, match="I1 > 0"):
        simulate_batch(linear, z0, 20.0, params={"I1": [1, -1, 1]}, dt=0.01)
    with pytest.raises(KeyError, match="no parameter"):
        simulate_batch(linear, z0, 20.0, params={"mass": 1.0})
    with pytest.raises(ValueError, match="shape"):
        simulate_batch(linear, z0, 20.0, params=np.ones((2, 4)))


def test_input_validation(linear):
    with pytest.raises(ValueError, match="shape"):
        simulate_batch(linear, np.ones((3, 5)), 1.0)
    with pytest.raises(ValueError, match="not finite"):
        simulate_batch(linear, [[1, 0, np.nan, 1, 0, 1]], 1.0)
    with pytest.raises(ValueError, match="method"):
        simulate_batch(linear, [FIG1], 1.0, method="euler")
    with pytest.raises(ValueError, match="t_final"):
        simulate_batch(linear, [FIG1], -1.0)
    with pytest.raises(ValueError, match="relax IEEE"):
        from rpgeom.batch import batch_function

        batch_function(linear, 1.0, flags=("-O3", "-ffast-math"))


# -- interrupts -------------------------------------------------------------------------------
def test_interrupt_keeps_finished_chunks(linear):
    z0 = states(40, seed=5)
    full = simulate_batch(linear, z0, 5.0, dt=0.01, chunk_size=16, progress=False)
    calls = []

    def stop_after_first(done, total):
        calls.append((done, total))
        raise KeyboardInterrupt

    with pytest.warns(RuntimeWarning, match="interrupted: 16 of 40"):
        part = simulate_batch(linear, z0, 5.0, dt=0.01, chunk_size=16,
                              progress=stop_after_first)
    assert calls == [(16, 40)]
    assert part.completed == 16 and part.interrupted and len(part) == 40
    np.testing.assert_array_equal(part.z_final[:16], full.z_final[:16])
    np.testing.assert_array_equal(part.status[:16], full.status[:16])
    assert np.all(part.status[16:] == INTERRUPTED)
    np.testing.assert_array_equal(part.z_final[16:], z0[16:])  # state at t_end = 0
    assert np.all(part.t_end[16:] == 0) and np.all(np.isnan(part.field_norm[16:]))
    assert part.counts()[INTERRUPTED] == 24


def test_interrupt_inside_a_chunk_via_monkeypatch(linear, monkeypatch):
    from rpgeom.batch import run as batch
    z0 = states(30, seed=6)
    calls = {"n": 0}
    original = batch.BatchFunction.run

    def flaky(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(batch.BatchFunction, "run", flaky)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        part = simulate_batch(linear, z0, 5.0, dt=0.01, chunk_size=10)
    assert part.completed == 20
    assert list(part.counts().values())[-1] == 10


# -- dask ---------------------------------------------------------------------------------------
def _without_origin(system):
    """The same system built directly (no registry recipe): it pickles by its fields."""
    declared = ("name", "poisson", "metric", "hamiltonian", "entropy", "parameters",
                "dissipation_scale", "casimirs", "state_constraints", "parameter_constraints",
                "blocks", "controls")
    return MetriplecticSystem(**{k: getattr(system, k) for k in declared})


@pytest.mark.parametrize("by", ["recipe", "fields"])
def test_systems_pickle_and_rebuild_the_same_system(log, by):
    system = log.with_parameters(lam=0.3)
    if by == "fields":
        system = _without_origin(system)
    assert (system.origin is not None) == (by == "recipe")
    system.rhs  # noqa: B018  (the CasADi caches do not pickle; pickling must skip them)
    copy = pickle.loads(pickle.dumps(system))
    assert copy.source_hash == system.source_hash
    assert copy.parameter_vector.tolist() == system.parameter_vector.tolist()
    np.testing.assert_array_equal(copy.vector_field(FIG1), system.vector_field(FIG1))


def test_settings_object_equals_keywords(linear):
    z0 = states(10, seed=3)
    a = simulate_batch(linear, z0, 2.0, dt=0.01, n_samples=4, threads=1)
    b = simulate_batch(linear, z0, 2.0, settings=BatchSettings(dt=0.01, n_samples=4, threads=1))
    c = simulate_batch(linear, z0, 2.0, settings=BatchSettings(dt=0.5), dt=0.01, n_samples=4,
                       threads=1)
    for other in (b, c):
        np.testing.assert_array_equal(other.samples, a.samples)
        np.testing.assert_array_equal(other.status, a.status)
    with pytest.raises(ValueError, match="unknown method"):
        BatchSettings(method="euler")


def test_dask_local_cluster_equals_in_process(linear):
    distributed = pytest.importorskip(
        "distributed",
        reason='dask path: needs the optional extra, pip install "dask[distributed]"')
    z0 = states(24, seed=7)
    p = {"lam": np.linspace(0.05, 0.3, 24)}
    local = simulate_batch(linear, z0, 5.0, dt=0.01, n_samples=5, params=p, chunk_size=7)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        pickled = simulate_batch(_without_origin(linear), z0, 5.0, dt=0.01, n_samples=5,
                                 params=p, chunk_size=7, dask=client)
        recipe = simulate_batch(linear, z0, 5.0, dt=0.01, n_samples=5, params=p, chunk_size=7,
                                dask=client)
    for other in (pickled, recipe):
        assert other.timing["backend"] == "dask" and other.completed == 24
        np.testing.assert_array_equal(other.z_final, local.z_final)
        np.testing.assert_array_equal(other.samples, local.samples)
        np.testing.assert_array_equal(other.status, local.status)
        np.testing.assert_array_equal(other.invariant_drift["H"], local.invariant_drift["H"])
