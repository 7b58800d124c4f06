r"""Inertia of a symmetric matrix by completing squares, exactly or with certified balls.

Lagrange's reduction: while some diagonal entry :math:`a_{ii} > 0` remains, eliminate its
row and column (:math:`x_j \leftarrow x_j - (a_{ij}/a_{ii})x_i`, a congruence); a diagonal
entry :math:`a_{ii} < 0` of the reduced form is a *witness*: the tracked column
:math:`v` of the congruence has :math:`v^TAv = a_{ii} < 0`. When every remaining diagonal
entry vanishes but some :math:`a_{ij} \ne 0`, the change :math:`x_i \leftarrow x_i \pm x_j`
makes :math:`a_{ii} = \pm 2a_{ij}` and the reduction goes on. By Sylvester's law of inertia
the eliminated positive pivots, a witness, or the vanishing remainder decide whether the form
is positive definite, indefinite/negative, or only semi-definite.

The entries are :class:`fractions.Fraction` (decided exactly) or ``flint.arb`` balls (decided
where each ball excludes 0; a ball containing 0 makes the answer ``"undecided"`` with that
said).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, final

import flint

__all__ = ["Reduction", "reduce_form", "sign_of"]


@final
@dataclass(frozen=True)
class Reduction:
    """Outcome of :func:`reduce_form`.

    ``kind`` is ``"definite"`` (all pivots > 0: positive definite), ``"negative"`` (a witness
    ``witness`` with ``value`` :math:`= v^TAv < 0`), ``"degenerate"`` (positive semi-definite
    with ``zeros`` null directions; ``witness`` one of them) or ``"uncertain"`` (a ball pivot
    contained 0). ``pivots`` are the positive pivots eliminated before stopping.
    """

    kind: str
    pivots: tuple[Any, ...]
    witness: tuple[Any, ...] | None = None
    value: Any = None
    zeros: int = 0


def sign_of(x: Any) -> int | None:
    """Sign of a Fraction (exact) or an arb ball (None when the ball contains 0)."""
    if isinstance(x, flint.arb):
        if x > 0:
            return 1
        if x < 0:
            return -1
        return 0 if x.is_exact() and x == 0 else None
    return (x > 0) - (x < 0)


def _congruence(a: list[list[Any]], v: list[list[Any]], i: int, j: int, f: Any) -> None:
    """``x_i += f x_j`` as a congruence: column/row i += f * column/row j, and V likewise."""
    n = len(a)
    for k in range(n):
        a[k][i] += f * a[k][j]
    for k in range(n):
        a[i][k] += f * a[j][k]
    for k in range(n):
        v[k][i] += f * v[k][j]


def reduce_form(matrix: Sequence[Sequence[Any]]) -> Reduction:
    """Reduce the symmetric ``matrix`` (Fractions or arb balls); see the module docstring."""
    a = [list(row) for row in matrix]
    n = len(a)
    one, zero = (flint.arb(1), flint.arb(0)) if any(
        isinstance(x, flint.arb) for row in a for x in row) else (Fraction(1), Fraction(0))
    v = [[one if i == j else zero for j in range(n)] for i in range(n)]
    active = list(range(n))
    pivots: list[Any] = []
    while active:
        signs = {i: sign_of(a[i][i]) for i in active}
        neg = [i for i in active if signs[i] == -1]
        if neg:
            i = neg[0]
            return Reduction("negative", tuple(pivots), tuple(v[k][i] for k in range(n)),
                             a[i][i])
        pos = [i for i in active if signs[i] == 1]
        if not pos:
            if any(s is None for s in signs.values()):
                return Reduction("uncertain", tuple(pivots))
            off = [(i, j) for i in active for j in active if i < j and sign_of(a[i][j]) != 0]
            if not off:
                k = active[0]
                return Reduction("degenerate", tuple(pivots), tuple(v[r][k] for r in range(n)),
                                 zeros=len(active))
            i, j = off[0]
            if sign_of(a[i][j]) is None:
                return Reduction("uncertain", tuple(pivots))
            # a_ii = a_jj = 0: x_i -> x_i - sign(a_ij) x_j makes a_ii = -2|a_ij| < 0
            _congruence(a, v, i, j, -one if sign_of(a[i][j]) == 1 else one)
            continue
        p = pos[0]
        pivots.append(a[p][p])
        active.remove(p)
        for j in active:
            _congruence(a, v, j, p, -a[p][j] / a[p][p])
    return Reduction("definite", tuple(pivots))
