"""Tests of rpgeom.app.stability_map.stability_map: classes vs relax, linear boundary vs linearize,
printed criteria, fractions, files, determinism."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from rpgeom import systems
from rpgeom.app.stability_map import NOT_AVAILABLE, printed_criteria, stability_map
from rpgeom.dynamics.stability import STABLE, UNSTABLE, linear_classification, linearize

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None,
                                reason="stability maps run compiled batches: need gcc or cc")

TILTS = np.linspace(0.1, 2.9, 8)
SPINS = np.linspace(-6.0, 6.0, 8)


@pytest.fixture(scope="module")
def linear():
    return systems.get("heavy_top", entropy="linear")


@pytest.fixture(scope="module")
def tilt_map(linear):
    return stability_map(linear, "tilt_spin", TILTS, SPINS, 60.0)


@pytest.fixture(scope="module")
def eq_map(linear):
    return stability_map(linear, "equilibrium", np.linspace(-6, 6, 8), np.linspace(-3, 3, 8),
                         30.0)


def test_family_states_are_as_documented(tilt_map, eq_map):
    th, l3 = TILTS[2], SPINS[5]
    np.testing.assert_allclose(tilt_map.z0[2, 5], [0.1, 0, l3, 3 * np.sin(th), 0, 3 * np.cos(th)])
    a, b = eq_map.grid_a[1], eq_map.grid_b[6]
    np.testing.assert_allclose(eq_map.z0[1, 6], [0.05, 0, a, b * np.sin(0.05), 0,
                                                 b * np.cos(0.05)])
    assert np.linalg.norm(eq_map.z0[1, 6, 3:]) == pytest.approx(abs(b))


def test_classes_consistent_with_relax(linear, tilt_map):
    fr = tilt_map.fractions()
    assert set(fr) == set(tilt_map.outcomes) and sum(fr.values()) == pytest.approx(1.0, abs=1e-15)
    assert fr["upright"] > 0 and fr["inverted/other"] > 0
    rng = np.random.default_rng(0)
    relaxed = np.argwhere(np.isin(tilt_map.outcome, ("upright", "inverted/other")))
    for i, j in relaxed[rng.choice(len(relaxed), 4, replace=False)]:
        eq = linear.relax(tilt_map.z0[i, j], t_max=400.0)
        assert eq.converged
        np.testing.assert_allclose(tilt_map.z_final[i, j], eq.z, atol=1e-4)
        upright = eq.z[5] > 0 and np.hypot(eq.z[3], eq.z[4]) < 1e-3 * np.linalg.norm(eq.z[3:])
        assert (tilt_map.outcome[i, j] == "upright") == upright
    for i, j in np.argwhere(tilt_map.outcome == "not_converged")[:2]:
        f = linear.vector_field(tilt_map.z_final[i, j])
        assert np.linalg.norm(f) >= 1e-6


def test_linear_boundary_agrees_with_linearize(linear, eq_map, tilt_map):
    assert np.all(eq_map.linear != NOT_AVAILABLE)
    assert {STABLE, UNSTABLE} <= set(eq_map.linear.ravel())
    for i, j in [(0, 0), (1, 6), (6, 6), (7, 2), (3, 4), (5, 1)]:
        zs = [0, 0, eq_map.grid_a[i], 0, 0, eq_map.grid_b[j]]
        assert eq_map.linear[i, j] == linearize(linear, zs).classification
    for i, j in np.argwhere(tilt_map.linear != NOT_AVAILABLE)[:3]:
        lin = linearize(linear, tilt_map.z_final[i, j])
        assert tilt_map.linear[i, j] == lin.classification
    cls, mr = linear_classification(linear, [[0, 0, 5.0, 0, 0, 3.0], [0, 0, -5.0, 0, 0, 3.0]])
    assert list(cls) == [STABLE, UNSTABLE] and mr[0] < 0 < mr[1]


def at(L3, G3):
    """Equilibria (0, 0, L3*, 0, 0, G3*) of the heavy top."""
    z = np.zeros((len(L3), 6))
    z[:, 2], z[:, 5] = L3, G3
    return z


def test_printed_criteria(linear, eq_map):
    crit = printed_criteria(linear, at([5.0, 1.0], [3.0, 3.0]))
    ineq, applies = crit["(L3*)^2 >= 4 G3* I1 xi"]
    assert list(ineq) == [True, False] and applies.all()  # 25 >= 12, 1 < 12
    logsys = systems.get("heavy_top", entropy="log")
    (val, app), = printed_criteria(logsys, at([1.0, 2.0, -2.0], [5.0, 0.5, -1.0])).values()
    assert list(val) == [True, False, False] and list(app) == [True, True, False]
    assert printed_criteria(systems.get("heavy_top", entropy="quadratic"), at([1.0], [1.0])) == {}
    assert printed_criteria(linear.with_parameters(I3=3.0), at([1.0], [1.0])) == {}
    # the map's disagreement count is recomputed from its own arrays
    d = eq_map.criterion_disagreements()["(L3*)^2 >= 4 G3* I1 xi"]
    expect = eq_map.criteria["(L3*)^2 >= 4 G3* I1 xi"] != (eq_map.linear == STABLE)
    np.testing.assert_array_equal(d, expect)


def test_save_writes_all_files_and_is_deterministic(linear, eq_map, tmp_path):
    paths = eq_map.save(tmp_path, "eq")
    assert sorted(p.name for p in paths) == ["eq.csv", "eq.npz", "eq.png", "eq_summary.txt"]
    assert all(p.stat().st_size > 0 for p in paths)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = np.load(tmp_path / "eq.npz")
    np.testing.assert_array_equal(data["outcome"], eq_map.outcome)
    np.testing.assert_array_equal(data["z_final"], eq_map.z_final)
    rows = (tmp_path / "eq.csv").read_text().splitlines()
    assert len(rows) == 1 + 64 and rows[0].startswith("i,j,a,b,outcome")
    text = (tmp_path / "eq_summary.txt").read_text()
    assert "outcome fractions" in text and "printed criterion" in text
    again = stability_map(linear, "equilibrium", eq_map.grid_a, eq_map.grid_b, 30.0,
                          threads=1, chunk_size=5)
    np.testing.assert_array_equal(again.z_final, eq_map.z_final)
    np.testing.assert_array_equal(again.outcome, eq_map.outcome)
    again.save(tmp_path, "eq2")
    assert (tmp_path / "eq2.csv").read_bytes() == (tmp_path / "eq.csv").read_bytes()


def test_log_entropy_cells_outside_the_domain_are_invalid():
    logsys = systems.get("heavy_top", entropy="log")
    m = stability_map(logsys, "equilibrium", np.linspace(-4, 4, 4), np.linspace(-2, 2, 4), 5.0)
    outside = m.z0[..., 2] * m.z0[..., 5] + m.z0[..., 0] * m.z0[..., 3] <= 0
    assert outside.any()
    assert np.all(m.outcome[outside] == "invalid") and np.all(m.linear[outside] == NOT_AVAILABLE)
    assert sum(m.fractions().values()) == pytest.approx(1.0)


def test_bad_arguments(linear):
    with pytest.raises(ValueError, match="unknown family"):
        stability_map(linear, "spiral", [1], [1], 1.0)
    with pytest.raises(ValueError, match="defines no state families"):
        stability_map(systems.get("rigid_body"), "equilibrium", [1], [1], 1.0)
    with pytest.raises(ValueError, match="no option"):
        stability_map(linear, "tilt_spin", [1], [1], 1.0, family_options={"mass": 1})


def test_families_and_criteria_are_hooks_of_the_system(linear):
    """A system of one's own supplies families and criteria; the map uses only the hooks."""
    import dataclasses

    from rpgeom import Family

    def states(a, b, *, spin=1.0):
        z = np.zeros((a.size, 6))
        z[:, 2], z[:, 3], z[:, 5] = spin * a, 0.1, b
        return z, None

    fam = Family(name="mine", a_label="a", b_label="b", states=states, description="test",
                 aligned=lambda z, tol: np.ones(z.shape[0], dtype=bool),
                 side=lambda z: np.ones(z.shape[0]), defaults={"spin": 1.0}, target="here")
    calls = []

    def criteria(system, z, p):
        calls.append(z.shape)
        return {"always": (np.ones(z.shape[0], dtype=bool), np.ones(z.shape[0], dtype=bool))}

    mine = dataclasses.replace(linear, families={"mine": fam}, criteria=criteria,
                               casimirs=linear.casimirs)
    m = stability_map(mine, "mine", [1.0, 2.0], [3.0], 5.0, family_options={"spin": 2.0})
    assert m.outcomes[0] == "here" and set(m.fractions()) == set(m.outcomes)
    np.testing.assert_allclose(m.z0[1, 0, 2], 4.0)
    assert calls == [(2, 6)] and list(m.criteria) == ["always"]
