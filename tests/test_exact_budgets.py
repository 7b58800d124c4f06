"""Budgets on exact and symbolic work (issues 22 and 24): estimated before the work starts,
refused in one line naming the budget and its environment variable; and the entropy
witness whose exact value involves a transcendental function (issue 23, defect 3).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import sympy

from rpgeom import algebras
from rpgeom.algebras.graph import describe
from rpgeom.core.limits import ExactWorkBudgetError, LimitsError, scoped_limits
from rpgeom.dynamics.admissibility import VIOLATED
from rpgeom.geometry.brackets import MetriplecticBracket
from rpgeom.geometry.connection import ContravariantLeviCivita
from rpgeom.geometry.metric import EuclideanMetric
from rpgeom.geometry.poisson import LiePoisson
from rpgeom.io.system_file import load_system

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(ROOT / "systems")])}
    return subprocess.run([sys.executable, "-m", "rpgeom", *args], capture_output=True,
                          text=True, timeout=300, cwd=cwd, env=env)


def _euclidean(spec: str) -> ContravariantLeviCivita:
    alg = algebras.parse_spec(spec)
    return ContravariantLeviCivita(LiePoisson(alg), EuclideanMetric(alg.dim))


def test_the_error_is_a_value_error_defined_once() -> None:
    assert issubclass(ExactWorkBudgetError, ValueError)
    assert not issubclass(ExactWorkBudgetError, LimitsError)


@pytest.mark.parametrize(("spec", "per_component"), [("su:n=16", 1000),
                                                       ("heisenberg:m=249", 1000),
                                                       ("so:n=32", 1000)])
def test_the_hung_cli_cases_are_refused_within_2_s(spec: str, per_component: int) -> None:
    conn = _euclidean(spec)  # the algebra's table: bounded by max_algebra_dim, not here
    start = time.process_time()
    with pytest.raises(ExactWorkBudgetError) as err:
        conn.check_exact_work("derivative", per_component=per_component)
    assert time.process_time() - start < 2.0
    text = str(err.value)
    assert "\n" not in text and "RPGEOM_MAX_EXACT_WORK" in text and "max_exact_work" in text
    assert 'curvature(kind="operator")' in text


def test_the_budget_is_checked_by_exact_and_can_be_raised() -> None:
    conn = _euclidean("so:n=5")
    with scoped_limits(max_exact_work=1), pytest.raises(ExactWorkBudgetError,
                                                        match="exact Christoffel symbols"):
        conn.exact("christoffel")
    conn.exact("christoffel")
    with scoped_limits(max_exact_work=1), pytest.raises(ExactWorkBudgetError,
                                                        match="exact curvature in dim"):
        conn.exact("endomorphism")
    with scoped_limits(max_exact_work=10**9):
        assert conn.curvature().check_bianchi_first().holds


def test_the_cli_refuses_in_one_line(tmp_path: Path) -> None:
    r = _run("curvature", "su:n=16", cwd=tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "RPGEOM_MAX_EXACT_WORK" in lines[0]


def test_algebra_descriptions_are_budgeted() -> None:
    start = time.process_time()
    with pytest.raises(ExactWorkBudgetError, match="RPGEOM_MAX_EXACT_WORK"):
        describe(algebras.parse_spec("so:n=32"))
    assert time.process_time() - start < 2.0
    assert describe(algebras.get("so3")).semisimple  # a small one still answers


# -- symbolic work -----------------------------------------------------------------------------
def test_a_high_degree_hamiltonian_is_refused_before_differentiating() -> None:
    conn = _euclidean("so3")
    l1, l2, _ = conn.poisson.coords
    bracket = MetriplecticBracket(conn.curvature(), l1**200 + l2**2)
    start = time.process_time()
    with pytest.raises(ExactWorkBudgetError, match="RPGEOM_MAX_SYMBOLIC_WORK"):
        bracket.matrix()
    assert time.process_time() - start < 2.0
    low = MetriplecticBracket(conn.curvature(), l1**4 + l2**2).matrix()
    assert low == low.T  # a low degree answers (and is symmetric)


def _system_file(tmp_path: Path, hamiltonian: str, entropy: str, metric: str) -> Path:
    path = tmp_path / "p.toml"
    path.write_text(f'''name = "p"
algebra = "so3"
coordinates = ["L1", "L2", "L3"]

[expressions]
hamiltonian = "{hamiltonian}"
entropy = "{entropy}"

[metric]
kind = "constant"
matrix = {metric}
''', encoding="utf-8")
    return path


def test_check_refuses_a_huge_exponent_in_one_line(tmp_path: Path) -> None:
    path = _system_file(tmp_path, "L1**200 + L2**2", "(L1**2 + L2**2 + L3**2)/2",
                        "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]")
    start = time.monotonic()
    r = _run("check", str(path), cwd=tmp_path)
    assert time.monotonic() - start < 60  # was > 60 s building the dissipation matrix
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "RPGEOM_MAX_SYMBOLIC_WORK" in lines[0]


# -- the entropy witness with a transcendental value (issue 23, defect 3) ------------------------
def test_a_negative_entropy_rate_involving_cos_is_a_violated_witness(tmp_path: Path) -> None:
    path = _system_file(tmp_path, "L1**2/2 + L2**2/4 + L3**2/6", "sin(L1**2 + L2**2 + L3**2)",
                        "[[1, 0, 0], [0, 1, 0], [0, 0, 5]]")
    system = load_system(path)
    adm = system.admissibility
    assert adm.verdict == VIOLATED
    w = adm.witness
    assert w is not None and w.entropy_state is not None and w.entropy_rate is not None
    rate = sympy.sympify(w.entropy_rate)
    assert not rate.is_Rational and rate.has(sympy.cos)
    # independently: the rate at the witness state, from the definition dS/dt = dS . Mdh
    point = dict(zip(system.coords, w.entropy_state, strict=True))
    again = sympy.sympify(system.entropy_production).subs(point)
    assert sympy.simplify(again - rate) == 0
    assert float(sympy.N(rate, 30)) < 0
    assert "dS/dt = " in adm.summary()


def test_check_reports_and_codegen_gets_past_with_allow_indefinite(tmp_path: Path) -> None:
    path = _system_file(tmp_path, "L1**2/2 + L2**2/4 + L3**2/6", "sin(L1**2 + L2**2 + L3**2)",
                        "[[1, 0, 0], [0, 1, 0], [0, 0, 5]]")
    r = _run("check", str(path), cwd=tmp_path)
    assert "invalid input" not in r.stderr and "dissipation violated" in r.stdout, r.stderr
    refused = _run("codegen", "--file", str(path), "--out", "o1", cwd=tmp_path)
    assert refused.returncode != 0 and "--allow-indefinite" in refused.stderr
    ok = _run("codegen", "--file", str(path), "--allow-indefinite", "--out", "o2", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "o2" / "p.c").exists()


def test_validation_lists_every_budget_in_one_table() -> None:
    from dataclasses import fields

    from rpgeom.core.limits import Limits, environment_variable

    text = (ROOT / "docs" / "validation.rst").read_text(encoding="utf-8")
    table = text.split("Every budget, in one table", 1)[1].split("\n\n", 3)[2]
    for f in fields(Limits):
        var = environment_variable(f.name)
        row = f"   * - ``{f.name}``\n     - ``{var}``\n     - {f.default:,}"
        assert row in table, f.name
