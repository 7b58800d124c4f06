"""Notebook representations: what they show, 1-based, and that long listings are cut."""

from __future__ import annotations

import re

import sympy

from rpgeom import (
    CheckResult,
    ContravariantLeviCivita,
    EuclideanMetric,
    LieAlgebra,
    LiePoisson,
    algebras,
)
from rpgeom.core import display


def test_algebra_lists_its_brackets_one_based():
    text = algebras.get("so3")._repr_latex_()
    # so3: [e_i, e_j] = eps_ijk e_k
    for row in ("[L_{1}, L_{2}] &= L_{3}", "[L_{1}, L_{3}] &= -L_{2}", "[L_{2}, L_{3}] &= L_{1}"):
        assert row in text
    assert text.startswith("$$") and text.endswith("$$")
    abelian = LieAlgebra({}, ("a", "b"), name="r_2")._repr_latex_()
    assert r"\text{abelian}" in abelian and r"r\_2" in abelian


def test_connection_shows_the_hand_computed_christoffels():
    conn = ContravariantLeviCivita(LiePoisson(algebras.get("so3")), EuclideanMetric(3))
    text = conn._repr_latex_()
    # Gamma^{ij}_k = (C^{ij}_k - C^{jk}_i + C^{ki}_j)/2 with C^{ij}_k = -eps_ijk:
    # Gamma^{12}_3 = (-1 + 1 - 1)/2 = -1/2 and Gamma^{13}_2 = (1 - 1 + 1)/2 = 1/2.
    assert r"\Gamma^{12}_{3} &= - \frac{1}{2}" in text
    assert r"\Gamma^{13}_{2} &= \frac{1}{2}" in text
    assert len(re.findall(r"\\Gamma\^", text)) == 6


def test_check_result_table_names_the_failing_components():
    bad = CheckResult("Jacobi", {(0, 1, 2): sympy.Rational(1, 2)}, "J^{ia}d_a J^{jk} + cyc")
    html = bad._repr_html_()
    assert "fails at 1 components" in html and "<td>123</td><td>1/2</td>" in html
    assert "holds" in CheckResult("Jacobi")._repr_html_()


def test_long_listings_are_cut():
    comps = {(i, 0, 0, 0): i + 1 for i in range(display.MAX_ROWS + 5)}
    text = display.latex_components("R", comps, upper=4)
    assert text.count("&=") == display.MAX_ROWS and "5 more" in text
    rows = [(i,) for i in range(display.MAX_ROWS + 3)]
    assert "3 more" in display.html_table("t", ["i"], rows)


def test_index_string_uses_commas_past_nine():
    assert display.index_string((0, 1, 0, 1)) == "1212"
    assert display.index_string((0, 9)) == "1,10"


def test_curvature_lists_one_component_per_orbit():
    conn = ContravariantLeviCivita(LiePoisson(algebras.get("so3")), EuclideanMetric(3))
    text = conn.curvature()._repr_latex_()
    # so3 Euclidean: R^{1212} = R^{1313} = R^{2323} = 1/4, each orbit R^{ijij}, R^{jiji},
    # -R^{ijji}, -R^{jiij} has 4 members: 12 nonzero components in 3 orbits
    assert "12 nonzero components in 3 orbits" in text
    for rep in ("1212", "1313", "2323"):
        assert rf"R^{{{rep}}} &= \frac{{1}}{{4}}\quad \text{{(4 components)}}" in text


def test_system_displays_its_equations_of_motion():
    from rpgeom import systems

    text = systems.get("rigid_body")._repr_latex_()
    # the Hamiltonian part of the rigid body, L-dot = L x omega: L2 L3 / I3 - L2 L3 / I2
    assert r"\dot{L_{1}} &= \frac{L_{2} L_{3}}{I_{3}} - \frac{L_{2} L_{3}}{I_{2}}" in text
    assert text.count(r"\dot{") == 3


def test_trajectory_and_map_draw_themselves():
    from matplotlib.figure import Figure

    from rpgeom import systems

    top = systems.get("heavy_top")
    traj = top.simulate([1, 0, 4.2, 1, 0, 2.8], 5.0, n_out=51)
    fig = traj.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 6
    # each panel holds exactly that component of the computed states
    for k, ax in enumerate(fig.axes):
        x, y = ax.lines[0].get_data()
        assert list(x) == list(traj.t) and list(y) == list(traj.z[:, k])
    assert fig.axes[0].get_xscale() == "linear"
    assert traj.plot(log_time=True).axes[0].get_xscale() == "log"
