r"""Tables of structure constants: normalising user tables, and lazy tables of matrix families.

A :class:`~rpgeom.algebras.lie_algebra.LieAlgebra` stores :math:`C^{ij}_k` as a sparse mapping
``{(i, j, k): value}`` (zero-based, nonzero entries only, both orders). For a table given by
the user, :func:`normalize_table` builds that mapping. For an algebra built from a
:class:`~rpgeom.algebras.matrix_family.MatrixRepresentation`, :class:`RepresentationConstants`
is the same mapping, materialised with sympy numbers only on first access, and only below the
exact budget ``limits().max_algebra_dim`` (:mod:`rpgeom.core.limits`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from typing import Any, final

import sympy

from rpgeom.algebras.matrix_family import MatrixRepresentation
from rpgeom.core.exact import to_exact
from rpgeom.core.limits import limits

__all__ = ["normalize_table", "disjoint_names", "RepresentationConstants", "LieAlgebraError"]

Index3 = tuple[int, int, int]


class LieAlgebraError(ValueError):
    """An invalid table of structure constants (shape, index, antisymmetry or Jacobi).

    Re-exported by :mod:`rpgeom.algebras.lie_algebra`, where it is documented.
    """


def normalize_table(table: Any, dim: int | None) -> tuple[int, dict[Index3, sympy.Expr]]:
    """Dense nested ``n x n x n`` table or sparse ``{(i, j, k): value}`` -> sparse dict."""
    out: dict[Index3, sympy.Expr] = {}
    if isinstance(table, Mapping):
        if dim is None:
            idx = [i for key in table for i in key]
            dim = max(idx) + 1 if idx else 0
        for key, value in table.items():
            if len(key) != 3 or not all(isinstance(i, int) and 0 <= i < dim for i in key):
                raise LieAlgebraError(
                    f"structure-constant index {key!r} is not a triple in 0..{dim - 1}")
            v = to_exact(value, f"C{key}")
            if v != 0:
                out[tuple(key)] = v  # type: ignore[index]
        return dim, out
    arr = sympy.Array(table) if not isinstance(table, sympy.NDimArray) else table
    shape = tuple(int(s) for s in arr.shape)  # sympy Integers: dim stays an int
    if len(shape) != 3 or len(set(shape)) != 1:
        raise LieAlgebraError(f"structure constants must have shape (n, n, n), got {shape}")
    n = shape[0]
    if dim is not None and dim != n:
        raise LieAlgebraError(f"structure constants have dimension {n}, basis has {dim}")
    for i in range(n):
        for j in range(n):
            for k in range(n):
                v = to_exact(arr[i, j, k], f"C[{i},{j},{k}]")
                if v != 0:
                    out[(i, j, k)] = v
    return n, out


def disjoint_names(a: Iterable[str], b: Iterable[str]) -> tuple[str, ...]:
    """``a + b``, suffixed ``_1`` / ``_2`` when the two share a name."""
    a, b = tuple(a), tuple(b)
    if set(a) & set(b):
        return tuple(f"{x}_1" for x in a) + tuple(f"{x}_2" for x in b)
    return a + b


@final
class RepresentationConstants(Mapping[Index3, sympy.Expr]):
    r"""Read-only :math:`\{(i, j, k): C^{ij}_k\}` of a matrix family, built on first access.

    The values are sympy ``Integer`` / ``Rational`` from
    :meth:`MatrixRepresentation.structure_constants`. Antisymmetry and the Jacobi identity
    hold by construction (a commutator algebra), so nothing is re-proved.

    Raises
    ------
    ValueError
        On first access when the dimension exceeds ``limits().max_algebra_dim``: large matrix
        algebras are meant to be used through their matrix representation (commutators,
        ``representation.structure_constants()``) and the operator curvature.
    """

    __slots__ = ("representation", "_table")

    def __init__(self, representation: MatrixRepresentation) -> None:
        self.representation = representation
        self._table: dict[Index3, sympy.Expr] | None = None

    def materialised(self) -> bool:
        """Whether the sympy table has been built."""
        return self._table is not None

    def _get(self) -> dict[Index3, sympy.Expr]:
        if self._table is None:
            rep = self.representation
            most = limits().max_algebra_dim
            if rep.dim > most:
                raise ValueError(
                    f"the exact structure-constant table of {rep.family}({rep.n}) (dimension "
                    f"{rep.dim}) is above the limit max_algebra_dim = {most} "
                    "(env RPGEOM_MAX_ALGEBRA_DIM); use algebra.representation (matrix "
                    "commutators, representation.structure_constants() as int64 arrays) or the "
                    "operator curvature instead")
            sc = rep.structure_constants()
            numbers: dict[tuple[int, int], sympy.Expr] = {}
            table: dict[Index3, sympy.Expr] = {}
            for i, j, k, p, q in zip(*(x.tolist() for x in sc), strict=True):
                v = numbers.get((p, q))
                if v is None:
                    v = numbers[(p, q)] = sympy.Rational(p, q)
                table[(i, j, k)] = v
            self._table = table
        return self._table

    def __getitem__(self, key: Index3) -> sympy.Expr:
        return self._get()[key]

    def __iter__(self) -> Iterator[Index3]:
        return iter(self._get())

    def __len__(self) -> int:
        return len(self._get())

    def __repr__(self) -> str:
        rep = self.representation
        state = "materialised" if self.materialised() else "not materialised"
        return f"RepresentationConstants({rep.family}({rep.n}), dim={rep.dim}, {state})"
