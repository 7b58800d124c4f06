r"""The bracket graph of a structure-constant table, and what it shows about the algebra.

Two graphs on the basis :math:`e_1, \dots, e_n` (nodes are zero-based indices):

* the **bracket graph** (undirected): for every nonzero :math:`C^{ij}_k`, edges
  :math:`i - j`, :math:`i - k` and :math:`j - k`;
* the **ideal graph** (directed): an arc :math:`i \to k` for every nonzero :math:`C^{ij}_k`
  (some :math:`j`), i.e. ":math:`e_k` occurs in :math:`[e_i, \cdot]`".

**Claim 1 (direct summands).** Let :math:`A_1, \dots, A_r` be the connected components of the
bracket graph. Then :math:`\mathfrak g = \bigoplus_s \mathrm{span}\{e_a : a \in A_s\}` is a
direct sum of ideals, and it is the finest decomposition of :math:`\mathfrak g` into ideals
spanned by subsets of the basis.
*Proof.* If :math:`C^{ij}_k \ne 0` then :math:`i, j, k` lie in one component. For
:math:`i \in A_s`, :math:`j \in A_t`, :math:`s \ne t`, every :math:`C^{ij}_k` vanishes, so
:math:`[e_i, e_j] = 0`; for :math:`i, j \in A_s` every :math:`k` with :math:`C^{ij}_k \ne 0`
is in :math:`A_s`. So each span is a subalgebra commuting with the others: an ideal, and the
sum is direct. Conversely, if a
partition :math:`S \sqcup T` of the basis spans two ideals with :math:`\mathfrak g =
\mathrm{span}\,S \oplus \mathrm{span}\,T`, then :math:`[e_i, e_j] \in \mathrm{span}\,S \cap
\mathrm{span}\,T = 0` for :math:`i \in S, j \in T`, and :math:`C^{ij}_k = 0` for
:math:`i, j \in S, k \in T`: no edge joins :math:`S` and :math:`T`, so each component lies in one
part. :math:`\square`

**Claim 2 (coordinate ideals).** :math:`\mathrm{span}\{e_a : a \in S\}` is an ideal iff
:math:`S` is closed under the arcs of the ideal graph; so the smallest ideal spanned by basis
elements and containing :math:`e_i` is spanned by the nodes reachable from :math:`i`
(:math:`i` included).
*Proof.* :math:`\mathrm{span}\,S` is an ideal iff :math:`[e_i, e_j] \in \mathrm{span}\,S` for all
:math:`i \in S` and all :math:`j`, i.e. iff :math:`C^{ij}_k \ne 0, i \in S \Rightarrow k \in S`:
closure under :math:`i \to k`. The reachable set from :math:`i` is the smallest closed set
containing :math:`i`. :math:`\square`

Both depend on the basis: so3 ⊕ sl2 in a mixed basis may show one component. The
exact, basis-free invariants (centre, derived algebra, semisimplicity) are in :func:`describe`.

Use for curvature: with a metric that is block diagonal for the summands the curvature of a
direct sum is the direct sum of the curvatures (no component of :math:`R^{ijkl}` mixes two
summands). The sparse backend already skips the zero cross terms, so rpgeom does not compute
blockwise; the tests check the decoupling.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, final

import networkx as nx
import sympy

from rpgeom.algebras.lie_algebra import LieAlgebra
from rpgeom.core.limits import check_work

__all__ = ["bracket_graph", "ideal_graph", "direct_summands", "coordinate_ideals", "centre",
           "derived_algebra", "AlgebraDescription", "describe"]


def bracket_graph(alg: LieAlgebra) -> nx.Graph:
    """Undirected graph: nodes ``0..n-1``, edges i–j, i–k, j–k for each nonzero C^{ij}_k."""
    g = nx.Graph()
    g.add_nodes_from(range(alg.dim))
    for i, j, k in alg.constants:
        g.add_edges_from(((i, j), (i, k), (j, k)))
    g.remove_edges_from(nx.selfloop_edges(g))
    return g


def ideal_graph(alg: LieAlgebra) -> nx.DiGraph:
    """Directed graph: an arc i -> k for each nonzero C^{ij}_k."""
    g = nx.DiGraph()
    g.add_nodes_from(range(alg.dim))
    g.add_edges_from((i, k) for i, _, k in alg.constants if i != k)
    return g


def direct_summands(alg: LieAlgebra) -> list[tuple[int, ...]]:
    """The basis index sets of the finest basis-visible direct sum of ideals (Claim 1),
    sorted by their smallest index."""
    parts = [tuple(sorted(c)) for c in nx.connected_components(bracket_graph(alg))]
    return sorted(parts)


def coordinate_ideals(alg: LieAlgebra) -> list[tuple[int, ...]]:
    """The distinct smallest coordinate ideals containing one basis element (Claim 2),
    as sorted index tuples, smallest first (the whole algebra included when it occurs)."""
    g = ideal_graph(alg)
    found = {tuple(sorted(nx.descendants(g, i) | {i})) for i in range(alg.dim)}
    return sorted(found, key=lambda s: (len(s), s))


def centre(alg: LieAlgebra) -> list[sympy.Matrix]:
    r"""A basis of the centre :math:`\{x : [x, e_j] = 0\ \forall j\}` (exact column vectors)."""
    n = alg.dim
    rows: dict[tuple[int, int], dict[int, Any]] = {}
    for (i, j, k), v in alg.constants.items():
        rows.setdefault((j, k), {})[i] = v  # row (j, k): sum_i x_i C^{ij}_k = 0
    m = sympy.Matrix([[r.get(i, 0) for i in range(n)] for r in rows.values()]) if rows \
        else sympy.zeros(1, n)
    return [sympy.Matrix(v) for v in m.nullspace()]


def derived_algebra(alg: LieAlgebra) -> list[sympy.Matrix]:
    r"""A basis (reduced row echelon) of the derived algebra.

    :math:`[\mathfrak g, \mathfrak g] = \mathrm{span}\{[e_i, e_j]\}`, as exact column vectors.
    """
    n = alg.dim
    cols: dict[tuple[int, int], dict[int, Any]] = {}
    for (i, j, k), v in alg.constants.items():
        if i < j:
            cols.setdefault((i, j), {})[k] = v
    if not cols:
        return []
    m = sympy.Matrix([[c.get(k, 0) for k in range(n)] for c in cols.values()])
    reduced, pivots = m.rref()
    return [reduced.row(r).T for r in range(len(pivots))]


@final
@dataclass(frozen=True)
class AlgebraDescription:
    """Structure of a Lie algebra: centre, derived algebra, coordinate ideals, summands."""

    name: str
    basis: tuple[str, ...]
    centre: tuple[tuple[Any, ...], ...]
    derived: tuple[tuple[Any, ...], ...]
    coordinate_ideals: tuple[tuple[str, ...], ...]
    direct_summands: tuple[tuple[str, ...], ...]
    semisimple: bool

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (exact numbers as strings)."""
        def vecs(vs: tuple[tuple[Any, ...], ...]) -> list[list[str]]:
            return [[str(x) for x in v] for v in vs]
        return {"name": self.name, "dim": len(self.basis), "basis": list(self.basis),
                "centre": vecs(self.centre), "centre_dim": len(self.centre),
                "derived": vecs(self.derived), "derived_dim": len(self.derived),
                "coordinate_ideals": [list(s) for s in self.coordinate_ideals],
                "direct_summands": [list(s) for s in self.direct_summands],
                "semisimple": self.semisimple}

    def text(self) -> str:
        """A short human-readable report."""
        def span(vs: tuple[tuple[Any, ...], ...]) -> str:
            if not vs:
                return "0"
            if len(vs) == len(self.basis):
                return "the whole algebra"
            terms = [" + ".join(f"{c}*{b}" if c != 1 else b
                                for c, b in zip(v, self.basis, strict=True) if c != 0) for v in vs]
            return "span(" + ", ".join(terms) + ")"
        lines = [f"{self.name}: dimension {len(self.basis)}, basis {', '.join(self.basis)}",
                 f"  centre: {span(self.centre)} (dim {len(self.centre)})",
                 f"  derived algebra: {span(self.derived)} (dim {len(self.derived)})",
                 "  coordinate ideals: " + "; ".join("{" + ", ".join(s) + "}"
                                                     for s in self.coordinate_ideals),
                 "  direct summands: " + " + ".join("{" + ", ".join(s) + "}"
                                                    for s in self.direct_summands),
                 f"  semisimple: {'yes' if self.semisimple else 'no'}"]
        return "\n".join(lines)


def describe(alg: LieAlgebra) -> AlgebraDescription:
    """Centre, derived algebra, coordinate ideals, direct summands, semisimplicity (exact).

    Refused before it starts (:class:`~rpgeom.core.limits.ExactWorkBudgetError`) if the
    estimated work is above ``max_exact_work``: the two exact eliminations (rows x dim^2
    each) and the Killing form (dim x nnz(C) sympy products, ~30 operations each).
    """
    n = alg.dim
    rows = len(alg.constants)
    check_work("max_exact_work", 2 * rows * n * n + 30 * n * rows,
               f"the exact description of a {n}-dimensional algebra")
    def names(idx: tuple[int, ...]) -> tuple[str, ...]:
        return tuple(alg.basis[i] for i in idx)
    return AlgebraDescription(
        name=alg.name or "algebra", basis=alg.basis,
        centre=tuple(tuple(v) for v in centre(alg)),
        derived=tuple(tuple(v) for v in derived_algebra(alg)),
        coordinate_ideals=tuple(names(s) for s in coordinate_ideals(alg)),
        direct_summands=tuple(names(s) for s in direct_summands(alg)),
        semisimple=alg.is_semisimple())
