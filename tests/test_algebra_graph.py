"""The bracket graph: direct summands, coordinate ideals, and the exact structure report.

Expected values are worked out by hand from the brackets (not from the library's code):
heavy_top = so3 ⋉ R3 has trivial centre, [g, g] = g (so3 is perfect and [L_i, Γ_j] = ε Γ_k
spans R3) and R3 = span(Γ) as an abelian ideal; heisenberg has centre = [g, g] = span(z);
so3 ⊕ sl2 splits into its two summands; so3 is semisimple, heisenberg is not.
"""

from __future__ import annotations

import dataclasses

import sympy

from rpgeom import ContravariantLeviCivita, EuclideanMetric, LiePoisson
from rpgeom.algebras import get
from rpgeom.algebras.graph import (
    centre,
    coordinate_ideals,
    derived_algebra,
    describe,
    direct_summands,
)
from rpgeom.algebras.lie_algebra import LieAlgebra


def test_heavy_top_structure():
    d = describe(get("heavy_top"))
    assert d.centre == () and len(d.derived) == 6
    assert ("Gamma1", "Gamma2", "Gamma3") in d.coordinate_ideals
    assert d.coordinate_ideals[-1] == get("heavy_top").basis  # e_L generates everything
    assert d.direct_summands == (get("heavy_top").basis,)
    assert not d.semisimple


def test_heisenberg_centre_equals_derived():
    alg = get("heisenberg")
    assert [list(v) for v in centre(alg)] == [[0, 0, 1]]
    assert [list(v) for v in derived_algebra(alg)] == [[0, 0, 1]]
    assert coordinate_ideals(alg)[0] == (2,)
    d = describe(alg)
    assert not d.semisimple and d.direct_summands == (("x", "y", "z"),)
    assert "centre: span(z) (dim 1)" in d.text()


def test_direct_sum_splits_into_its_summands():
    alg = LieAlgebra.direct_sum(get("so3"), get("sl2"))
    assert direct_summands(alg) == [(0, 1, 2), (3, 4, 5)]
    d = describe(alg)
    assert d.semisimple and d.centre == () and len(d.derived) == 6
    assert d.as_dict()["direct_summands"] == [list(alg.basis[:3]), list(alg.basis[3:])]


def test_abelian_algebra_is_all_centre_and_one_summand_per_basis_element():
    alg = get("bianchi_I")
    assert direct_summands(alg) == [(0,), (1,), (2,)]
    assert len(centre(alg)) == 3 and derived_algebra(alg) == []
    assert describe(get("so3")).semisimple


def test_curvature_of_a_direct_sum_decouples():
    """With the Euclidean (block-diagonal) metric no R^{ijkl} mixes two summands, and each
    block is the curvature of the summand (the reason blockwise computation would be exact)."""
    a, b = get("so3"), get("sl2")
    alg = LieAlgebra.direct_sum(a, b)

    def comps(x):
        conn = ContravariantLeviCivita(LiePoisson(x), EuclideanMetric(x.dim))
        return conn.curvature().components()

    shifted = {tuple(i + 3 for i in idx): v for idx, v in comps(b).items()}
    assert comps(alg) == {**comps(a), **shifted}
    for idx in comps(alg):
        assert len({i // 3 for i in idx}) == 1


def test_lie_algebra_fields_are_normalized_and_replace_works():
    alg = get("so3")
    assert isinstance(alg.dim, int) and alg.dim == 3
    renamed = dataclasses.replace(alg, name="rigid")
    assert renamed.name == "rigid" and renamed.constants == alg.constants
    assert renamed.basis == alg.basis
    dense = LieAlgebra(sympy.Array(get("so3").structure_tensor().tolist()))
    assert dense.constants == alg.constants and not hasattr(dense, "structure_constants")


def test_cli_describe(capsys):
    import json

    from rpgeom.app.cli import main

    main(["algebras", "--describe", "heisenberg", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert out["centre"] == [["0", "0", "1"]] and out["derived_dim"] == 1
    assert out["semisimple"] is False
    main(["algebras", "--describe", "so3"])
    assert "semisimple: yes" in capsys.readouterr().out
