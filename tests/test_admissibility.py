"""Admissibility of metriplectic systems: verdicts, witnesses (checked exactly), refusals."""

from __future__ import annotations

import numpy as np
import pytest
import sympy

from rpgeom import (
    ConstantMetric,
    EuclideanMetric,
    LiePoisson,
    MetriplecticSystem,
    algebras,
    systems,
)
from rpgeom.dynamics import admissibility as adm
from rpgeom.dynamics.status import COMPLETED, ENTROPY_DECREASED


def _so3(diag: tuple[int, int, int], **kw: object) -> MetriplecticSystem:
    j = LiePoisson(algebras.get("so3"))
    l1, l2, l3 = j.coords
    options = {"entropy": (l1**2 + l2**2 + l3**2) / 2, **kw}
    return MetriplecticSystem("so3_test", j, ConstantMetric(sympy.diag(*diag)),
                              hamiltonian=l1**2 / 2 + l2**2 / 4 + l3**2 / 6, **options)


@pytest.mark.parametrize("diag", [(1, 1, 5), (1, 2, 3)])
def test_unequal_moments_are_violated_with_an_exact_witness(diag: tuple[int, int, int]) -> None:
    s = _so3(diag)
    a = s.admissibility
    assert a.verdict == adm.VIOLATED and not a.metriplectic
    w = a.witness
    assert w is not None and w.value < 0
    point = dict(zip(s.coords, w.state, strict=True))
    m = s.bracket.matrix().subs(point)
    alpha = sympy.Matrix(w.covector)
    assert (alpha.T * m * alpha)[0, 0] == w.value  # exact, independently of the search
    assert w.entropy_state is not None
    rate = s.entropy_production.subs(dict(zip(s.coords, w.entropy_state, strict=True)))
    assert rate == w.entropy_rate and rate < 0
    assert "violated" in a.summary() and "(F,F)" in a.summary()


@pytest.mark.parametrize("name", ["rigid_body", "heavy_top", "kirchhoff", "so4_top"])
def test_registered_systems_are_certified(name: str) -> None:
    a = systems.get(name).admissibility
    assert a.verdict == adm.CERTIFIED and a.metriplectic and not a.warnings


def test_so3_euclidean_certified() -> None:
    assert _so3((1, 1, 1)).admissibility.verdict == adm.CERTIFIED


def test_flat_e2_warns_zero_dissipation() -> None:
    j = LiePoisson(algebras.get("e2"))
    jj, p1, p2 = j.coords
    s = MetriplecticSystem("e2_test", j, EuclideanMetric(3), hamiltonian=jj**2 / 2 + p1**2 / 2
                           + p2**2 / 3, entropy=p1**2 + p2**2)
    a = s.admissibility
    assert a.verdict == adm.CERTIFIED
    assert any("identically zero" in w and "flat" in w for w in a.warnings)
    assert all(sympy.simplify(f) == 0 for f in s.dissipative_field)


@pytest.mark.parametrize("scale", [-1, 0])
def test_non_positive_scale_refused(scale: int) -> None:
    with pytest.raises(ValueError, match="dissipation scale must be positive"):
        _so3((1, 1, 1), dissipation_scale=scale)


def test_non_casimir_entropy_refused_unless_allowed() -> None:
    l1, l2, _ = LiePoisson(algebras.get("so3")).coords
    with pytest.raises(ValueError, match="not a Casimir"):
        _so3((1, 1, 1), entropy=l1 * l2)
    s = _so3((1, 1, 1), entropy=l1 * l2, allow_non_casimir_entropy=True)
    assert not s.admissibility.entropy_is_casimir and not s.admissibility.metriplectic
    assert "not metriplectic" in s.admissibility.summary()


@pytest.mark.parametrize(("matrix", "psd"), [
    ([[1, 0], [0, 0]], True), ([[1, 1], [1, 1]], True), ([[0, 1], [1, 0]], False),
    ([[1, 2], [2, 1]], False), ([[2, -1, 0], [-1, 2, -1], [0, -1, 2]], True),
    ([[0, 0], [0, -1]], False)])
def test_ldl(matrix: list[list[int]], psd: bool) -> None:
    assert adm.ldl_positive_semidefinite(matrix) is psd
    assert psd == bool(np.linalg.eigvalsh(np.array(matrix, float)).min() > -1e-12)


def test_entropy_decrease_gets_a_status() -> None:
    s = _so3((1, 1, 5))
    w = s.admissibility.witness
    assert w is not None and w.entropy_state is not None
    traj = s.simulate([float(x) for x in w.entropy_state], 1.0, n_out=50, allow_indefinite=True)
    assert traj.status == ENTROPY_DECREASED and "t = " in traj.message
    assert _so3((1, 1, 1)).simulate([1.0, 0.5, 0.2], 1.0, n_out=50).status == COMPLETED


def test_cli_refuses_a_violated_system(tmp_path, capsys, monkeypatch):  # type: ignore[no-untyped-def]
    from rpgeom.app import system_commands
    from rpgeom.app.cli import main

    violated = _so3((1, 1, 5))
    monkeypatch.setattr(system_commands, "system_from_args", lambda args: violated)
    name = "rigid_body"  # parsed, then replaced by the violated system above
    common = ["--z0", "1.25,2,-0.75", "--t-final", "1", "--n-out", "50"]
    assert main(["simulate", name, *common]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "violated" in err and "--allow-indefinite" in err
    assert main(["codegen", name, "--out", str(tmp_path / "c")]) == 2
    assert main(["map", name, "--a", "0,1,2", "--b", "0,1,2", "--out", str(tmp_path)]) == 2
    capsys.readouterr()
    with pytest.raises(SystemExit) as ex:
        main(["simulate", name, *common, "--allow-indefinite"])
    assert ex.value.code == 1
    assert "entropy_decreased" in capsys.readouterr().out


def test_kulkarni_nomizu_remedy_is_certified_where_the_curvature_is_not() -> None:
    from rpgeom import KulkarniNomizuBracket

    curvature = _so3((1, 1, 5))
    w = curvature.admissibility.witness
    assert w is not None
    g = sympy.diag(1, 1, 5)
    kn = _so3((1, 1, 5), four_bracket=KulkarniNomizuBracket(g, g, curvature.coords))
    assert kn.admissibility.verdict == adm.CERTIFIED and "Kulkarni" in kn.admissibility.reason
    m = kn.bracket.matrix().subs(dict(zip(kn.coords, w.state, strict=True)))
    assert adm.ldl_positive_semidefinite(m.tolist())
    assert kn.source_hash != curvature.source_hash
    indefinite = KulkarniNomizuBracket(sympy.diag(1, -1, 1), g, curvature.coords)
    assert _so3((1, 1, 5), four_bracket=indefinite).admissibility.verdict != adm.CERTIFIED
