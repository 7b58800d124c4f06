"""One gate: every door applies the same admissibility rule, with one opt-in.

The reference is the exact verdict of :mod:`rpgeom.dynamics.admissibility` (its witness is
checked exactly in tests/test_admissibility.py): so(3) with the cometric diag(1, 1, 5) is
``violated`` (Milnor's unequal principal moments), diag(1, 1, 1) is ``certified``.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import sympy

from rpgeom import ConstantMetric, LiePoisson, MetriplecticSystem, algebras, simulate_batch
from rpgeom.app.stability_map import stability_map
from rpgeom.dynamics import admissibility as adm
from rpgeom.dynamics.gate import AdmissibilityWarning, IndefiniteDissipationError, admit_run
from rpgeom.dynamics.status import COMPLETED, CONVERGED, ENTROPY_DECREASED, NOT_CONVERGED
from rpgeom.testing import assert_system, check_system


def _so3(diag: tuple[int, int, int], **kw: object) -> MetriplecticSystem:
    j = LiePoisson(algebras.get("so3"))
    l1, l2, l3 = j.coords
    options = {"entropy": (l1**2 + l2**2 + l3**2) / 2, **kw}
    return MetriplecticSystem(f"so3_{''.join(map(str, diag))}", j,
                              ConstantMetric(sympy.diag(*diag)),
                              hamiltonian=l1**2 / 2 + l2**2 / 4 + l3**2 / 6, **options)


@pytest.fixture(scope="module")
def violated() -> MetriplecticSystem:
    s = _so3((1, 1, 5))
    assert s.admissibility.verdict == adm.VIOLATED
    return s


@pytest.fixture(scope="module")
def start(violated: MetriplecticSystem) -> list[float]:
    """The exact state of the witness where dS/dt < 0."""
    w = violated.admissibility.witness
    assert w is not None and w.entropy_state is not None and w.entropy_rate < 0
    return [float(x) for x in w.entropy_state]


DOORS = {
    "simulate": lambda s, z, **kw: s.simulate(z, 1.0, n_out=20, **kw),
    "relax": lambda s, z, **kw: s.relax(z, t_max=1.0, chunk=1.0, **kw),
    "linearize": lambda s, z, **kw: s.linearize(z, require_equilibrium=False, **kw),
    "simulate_batch": lambda s, z, **kw: simulate_batch(s, [z], 1.0, dt=0.01, **kw),
    "stability_map": lambda s, z, **kw: stability_map(s, "none", [0.0, 1.0], [0.0, 1.0], 1.0,
                                                      **kw),
}


@pytest.mark.parametrize("door", sorted(DOORS))
def test_every_door_refuses_a_violated_model(door, violated, start):
    with pytest.raises(IndefiniteDissipationError, match=r"violated.*allow_indefinite=True"):
        DOORS[door](violated, start)


def test_codegen_refuses_and_writes_nothing(violated, tmp_path):
    out = tmp_path / "gen"
    with pytest.raises(IndefiniteDissipationError, match="codegen"):
        violated.codegen(out)
    assert not out.exists()
    assert {p.name for p in violated.codegen(out, allow_indefinite=True)} >= {
        f"{violated.name}.c", f"{violated.name}.h"}


def test_the_testing_helpers_apply_the_same_rule(violated):
    report = check_system(violated, 4, exact=False)
    failed = [r.name for r in report.results if not r.holds]
    assert failed[0] == "dissipation not proven indefinite"
    with pytest.raises(AssertionError, match="dissipation not proven indefinite"):
        assert_system(violated, 4, exact=False)
    opted = check_system(violated, 4, exact=False, allow_indefinite=True)
    assert opted.results[0].holds


def test_the_opt_in_runs_and_the_entropy_monitor_reports_the_same_at_each_door(violated, start):
    traj = violated.simulate(start, 1.0, n_out=50, allow_indefinite=True)
    assert traj.status == ENTROPY_DECREASED
    # the independent check: the entropy along the returned samples does fall
    s = traj.invariants["S"]
    assert np.min(s - np.maximum.accumulate(s)) < -1e-6
    res = simulate_batch(violated, [start], 1.0, dt=0.001, n_checks=50, allow_indefinite=True)
    assert res.status[0] == ENTROPY_DECREASED
    assert res.completed == 1


def test_certified_models_run_and_keep_their_statuses():
    ok = _so3((1, 1, 1))
    assert ok.admissibility.verdict == adm.CERTIFIED
    z = [1.0, 0.5, 0.2]
    assert ok.simulate(z, 1.0, n_out=20).status == COMPLETED
    res = simulate_batch(ok, [z, [0.3, 0.2, 1.0]], 1.0, dt=0.01)
    assert set(res.status) <= {CONVERGED, NOT_CONVERGED}


def test_flat_and_non_casimir_notes_are_warned_at_the_door():
    e2 = LiePoisson(algebras.get("e2"))
    t, x, y = e2.coords
    flat = MetriplecticSystem("flat", e2, ConstantMetric(sympy.eye(3)),
                              hamiltonian=t**2 / 2 + x**2 / 2 + y**2 / 2,
                              entropy=(x**2 + y**2) / 2)
    assert flat.admissibility.warnings  # the verdict carries the note
    with pytest.warns(AdmissibilityWarning, match="identically zero"):
        admit_run(flat, "simulate")
    j = LiePoisson(algebras.get("so3"))
    l1, l2, l3 = j.coords
    odd = MetriplecticSystem("odd", j, ConstantMetric(sympy.eye(3)),
                             hamiltonian=(l1**2 + l2**2 + l3**2) / 2, entropy=l1,
                             allow_non_casimir_entropy=True)
    with pytest.warns(AdmissibilityWarning, match="not a Casimir"):
        odd.simulate([1.0, 0.5, 0.2], 0.5, n_out=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", AdmissibilityWarning)
        admit_run(_so3((1, 1, 1)), "simulate")  # certified: silent


# ---------------------------------------------------------------------- the command line


def _so3_file(tmp_path, diag: str) -> str:
    path = tmp_path / f"so3_{diag.replace(',', '')}.toml"
    entries = diag.split(",")
    rows = [[entries[i] if i == j else "0" for j in range(3)] for i in range(3)]
    matrix = ", ".join("[" + ", ".join(r) + "]" for r in rows)
    path.write_text(f"""
name = "so3_file"
algebra = "so3"
coordinates = ["L1", "L2", "L3"]

[expressions]
hamiltonian = "L1**2/2 + L2**2/4 + L3**2/6"
entropy = "(L1**2 + L2**2 + L3**2)/2"

[metric]
kind = "constant"
matrix = [{matrix}]
""")
    return str(path)


def test_cli_every_door_the_same_verdict(tmp_path, capsys):
    from rpgeom.app.cli import main

    bad, good = _so3_file(tmp_path, "1,1,5"), _so3_file(tmp_path, "1,1,1")
    assert main(["check", good]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as ex:
        main(["check", bad, "--json"])
    assert ex.value.code == 1
    verdict = json.loads(capsys.readouterr().out)["admissibility"]
    assert verdict["verdict"] == "violated"
    falling = ",".join(str(float(sympy.Rational(x))) for x in verdict["witness"]["entropy_state"])
    z = ["--z0", "1,0.5,0.2"]
    runs = {"simulate": [*z, "--t-final", "1", "--n-out", "10"],
            "stability": ["--equilibrium", "0,0,1"],
            "codegen": ["--out", str(tmp_path / "gen")],
            "map": ["--a", "0,1,2", "--b", "0,1,2", "--t-final", "1",
                    "--out", str(tmp_path / "map")]}
    for command, rest in runs.items():
        assert main([command, "--file", bad, *rest]) == 2, command
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "violated" in err and "--allow-indefinite" in err
    assert not (tmp_path / "gen").exists() and not (tmp_path / "map").exists()
    # the opt-in is accepted by every door that runs a model
    assert main(["stability", "--file", bad, "--equilibrium", "0,0,1", "--allow-indefinite"]) == 0
    capsys.readouterr()
    with pytest.raises(SystemExit) as ex:
        main(["simulate", "--file", bad, "--z0", falling, "--t-final", "0.5",
              "--n-out", "200", "--allow-indefinite", "--json"])
    assert ex.value.code == 1  # ran, and did not complete: the entropy fell
    assert json.loads(capsys.readouterr().out)["status"] == ENTROPY_DECREASED


def test_a_nan_invariant_stops_a_batch_as_it_stops_a_trajectory():
    """A log-entropy heavy top with its domain taken away, started at Gamma.L < 0: the state is
    finite but S = lam log(Gamma.L) is NaN, so both doors say left_domain (never completed)."""
    from dataclasses import replace

    from rpgeom import systems
    from rpgeom.dynamics.status import LEFT_DOMAIN

    top = systems.get("heavy_top", entropy="log")
    bare = replace(top, name="bare_top", state_constraints=())
    z0 = [-1.0, 0.0, 4.2, 1.0, 0.0, -2.8]  # Gamma.L = -1 - 11.76 < 0
    assert sum(a * b for a, b in zip(z0[:3], z0[3:], strict=True)) < 0
    traj = bare.simulate(z0, 1.0, n_out=10)
    assert traj.status == LEFT_DOMAIN and "S" in traj.message
    res = simulate_batch(bare, [z0], 1.0, dt=0.01, n_checks=5)
    assert res.status[0] == LEFT_DOMAIN and res.t_end[0] == 0.0
