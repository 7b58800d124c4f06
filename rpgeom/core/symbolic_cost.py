r"""The cost of a symbolic derivation, estimated before it starts.

The dissipation matrix :math:`M^{ik} = R^{ijkl}\,\partial_jH\,\partial_lH` is built by
differentiating :math:`H`, multiplying and bringing every entry to a canonical form
(``expand``, ``cancel``, ``factor``). Its cost is not bounded by the expression limits
(:mod:`rpgeom.io.expression_limits`): ``L1**200`` is a short expression whose entries are
polynomials of degree 398, and factoring them is cubic in the degree. The estimate, per
entry of the :math:`n \times n` matrix:

* :math:`H` a polynomial in the coordinates (coefficients may hold parameters) of total
  degree :math:`d` with :math:`t` terms: :math:`t^2\,(2d)^3` (products of two gradients,
  then a factorisation cubic in their degree);
* otherwise: :math:`\text{nodes} \times \text{depth}^2` of :math:`H`'s tree: a
  derivative by the chain rule has about nodes x depth nodes (each node's derivative
  carries the derivatives of the nodes above it), and canonicalising it walks it about
  depth times.

Measured on this machine, about :math:`10^7` such operations take a second; the budget is
:attr:`rpgeom.core.limits.Limits.max_symbolic_work` (``RPGEOM_MAX_SYMBOLIC_WORK``).
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy

from rpgeom.core.limits import check_work

__all__ = ["tree_size", "derivation_work", "check_derivation"]


def tree_size(expr: sympy.Basic) -> tuple[int, int]:
    """``(nodes, depth)`` of ``expr``'s tree, without recursion (deep trees are fine)."""
    nodes, depth = 0, 0
    stack = [(expr, 1)]
    while stack:
        e, d = stack.pop()
        nodes += 1
        depth = max(depth, d)
        stack.extend((a, d + 1) for a in e.args)
    return nodes, depth


def _polynomial(expr: sympy.Expr, coords: Sequence[sympy.Symbol]) -> tuple[int, int] | None:
    """``(total degree, terms)`` if ``expr`` is a polynomial in ``coords``, else None."""
    try:
        p = sympy.Poly(expr, *coords)
    except (sympy.PolynomialError, sympy.GeneratorsNeeded, ValueError):
        return None
    if any(g not in coords for g in p.gens):
        return None
    return p.total_degree(), len(p.terms())


def derivation_work(hamiltonian: sympy.Expr, coords: Sequence[sympy.Symbol]) -> int:
    """Estimated operations of the dissipation matrix of ``hamiltonian`` (module docstring)."""
    n = len(coords)
    nodes, depth = tree_size(hamiltonian)
    if depth <= 200:  # sympy's own traversals recurse: a deeper tree is a polynomial of no one
        poly = _polynomial(hamiltonian, coords)
        if poly is not None:
            degree, terms = poly
            return n * n * terms * terms * (2 * degree) ** 3
    return n * n * nodes * depth * depth


def check_derivation(hamiltonian: sympy.Expr, coords: Sequence[sympy.Symbol],
                     what: str = "the dissipation matrix") -> None:
    """Refuse the derivation if its estimate is above ``max_symbolic_work`` (one line)."""
    check_work("max_symbolic_work", derivation_work(hamiltonian, coords),
               f"{what} of H ({len(coords)} coordinates)",
               "simplify H (a lower degree or a shallower expression)")
