"""One entry point per concept: the curvature of a connection, the verdict vocabulary, the
solver table, the status enum."""

from __future__ import annotations

import json
import pathlib
import re

import numpy as np
import pytest
import sympy

from rpgeom import (
    ConstantMetric,
    ContravariantLeviCivita,
    LiePoisson,
    OperatorCurvature,
    TensorCurvature,
    algebras,
)
from rpgeom.core.verdict import Verdict
from rpgeom.dynamics.status import BATCH_STATUSES, TRAJECTORY_STATUSES, Status

ROOT = pathlib.Path(__file__).resolve().parents[1] / "rpgeom"


@pytest.fixture(scope="module")
def conn() -> ContravariantLeviCivita:
    # a non-bi-invariant metric: the two kinds differ from the double bracket
    return ContravariantLeviCivita(LiePoisson(algebras.get("so3")),
                                   ConstantMetric(sympy.diag(1, 2, 5)))


def test_one_curvature_entry_point_two_kinds_that_agree(conn):
    exact, fast = conn.curvature(), conn.curvature("operator")
    assert isinstance(exact, TensorCurvature) and isinstance(fast, OperatorCurvature)
    assert conn.curvature("tensor").components() == exact.components()
    assert fast.connection is conn  # the back-reference it holds is real
    rng = np.random.default_rng(3)
    for _ in range(5):
        a, b, c = (rng.integers(-3, 4, 3) for _ in range(3))
        want = exact.action([sympy.Integer(int(x)) for x in a], [sympy.Integer(int(x)) for x in b],
                            [sympy.Integer(int(x)) for x in c])
        got = fast.action(a.astype(float), b.astype(float), c.astype(float))
        # exact rationals against floats of O(10) entries: agreement to rounding
        np.testing.assert_allclose(got, np.array(want, dtype=float), rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="unknown curvature kind 'fast'"):
        conn.curvature("fast")  # type: ignore[call-overload]


def test_a_matrix_backend_holds_no_connection_and_says_so():
    curv = OperatorCurvature.for_matrices(algebras.get("su", n=3))
    assert curv.connection is None
    assert curv.dim == 8
    # the exact metric comes from the operator itself, not from a connection
    assert curv.metric.dim == 8


def test_verdicts_are_one_vocabulary(conn):
    from rpgeom import systems

    verdict = systems.get("rigid_body").admissibility.verdict
    op = conn.curvature("operator").dissipation_verdict().verdict
    assert isinstance(verdict, Verdict) and isinstance(op, Verdict)
    assert verdict == "certified" and json.dumps(verdict) == '"certified"'
    assert {v.value for v in Verdict} == {"certified", "violated", "undecided"}


def test_statuses_are_one_enum():
    assert set(TRAJECTORY_STATUSES) | set(BATCH_STATUSES) == set(Status)
    assert all(isinstance(s, Status) for s in (*TRAJECTORY_STATUSES, *BATCH_STATUSES))
    assert f"{Status.LEFT_DOMAIN}" == str(Status.LEFT_DOMAIN) == "left_domain"


def test_no_second_method_table_or_verdict_words():
    """grep, as the issue asks: one table of solvers, the verdict words defined once."""
    tables, words = [], []
    for path in ROOT.rglob("*.py"):
        text = path.read_text()
        rel = path.relative_to(ROOT).as_posix()
        if re.search(r"^(METHODS|SIMULATE_METHODS|BATCH_METHODS)\b", text, re.M):
            tables.append(rel)
        if re.search(r'^(CERTIFIED|VIOLATED|UNDECIDED) = "', text, re.M):
            words.append(rel)
    assert words == []  # the words are the enum's, in core/verdict.py
    assert tables == [], tables


def test_relax_has_one_meaning():
    """``relax`` is defined once (to an Equilibrium); the system's method delegates to it."""
    defined = sorted(p.relative_to(ROOT).as_posix() for p in ROOT.rglob("*.py")
                     if re.search(r"^def relax\(", p.read_text(), re.M))
    assert defined == ["dynamics/stability.py"]


def test_the_api_page_documents_every_module():
    api = (ROOT.parent / "docs" / "api.rst").read_text()
    documented = set(re.findall(r"automodule:: (\S+)", api))
    modules = {".".join(p.relative_to(ROOT.parent).with_suffix("").parts)
               for p in ROOT.rglob("*.py") if p.name not in ("__init__.py", "__main__.py")}
    assert sorted(modules - documented) == []
    assert sorted(documented - modules - {"rpgeom", "rpgeom.testing", "rpgeom.systems"}) == []


def test_one_metric_two_number_types():
    """``metric.operator(rep)`` is the float form of the exact metric: the operator curvature
    built from it equals the exact curvature of the same metric (to rounding)."""
    rep = algebras.get("so", n=4).representation
    g = sympy.Matrix(6, 6, lambda i, j: sympy.Rational(2 if i == j else 0) + (i == 0 and j == 0))
    exact_metric = ConstantMetric(g)
    op = exact_metric.operator(rep)
    np.testing.assert_array_equal(op.cometric(rep), np.array(g, dtype=float))
    fast = OperatorCurvature.for_matrices(rep, op)
    exact = ContravariantLeviCivita(LiePoisson(algebras.get("so", n=4)), exact_metric).curvature()
    e = [[sympy.Integer(int(a == i)) for a in range(6)] for i in range(6)]
    for i, j, k in [(0, 1, 0), (0, 2, 3), (1, 4, 5)]:
        want = np.array(exact.action(e[i], e[j], e[k]), dtype=float)
        got = fast.action(*(np.array(v, dtype=float) for v in (e[i], e[j], e[k])))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    from rpgeom.geometry.metric import MetricField

    x = sympy.Symbol("L1")
    with pytest.raises(ValueError, match="only a constant metric"):
        MetricField(sympy.diag(1 + x**2, *([1] * 5)), coords=(x,)).operator(rep)


def test_the_euler2d_command_offers_every_field_solver():
    from rpgeom.app.euler2d_command import FIELD_SOLVER_NAMES
    from rpgeom.euler2d.integrators import FIELD_SOLVERS

    assert FIELD_SOLVER_NAMES == list(FIELD_SOLVERS)
