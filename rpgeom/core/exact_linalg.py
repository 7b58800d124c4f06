r"""Exact rational linear algebra through FLINT (:mod:`flint`, python-flint).

Rational matrices become :class:`flint.fmpq_mat`; determinants, inverses and
characteristic polynomials are FLINT's (fraction-free and multi-modular algorithms over
arbitrary-precision integers), not loops over sympy or :class:`fractions.Fraction`.
Entries are converted exactly: ints, :class:`~fractions.Fraction`, sympy Rationals and
strings that denote rationals; anything else is a :class:`ValueError` or
:class:`TypeError` as from ``Fraction(str(x))``.

Positive semi-definiteness of a symmetric :math:`A` is decided from its characteristic
polynomial (all eigenvalues :math:`\lambda_i` are real): every :math:`\lambda_i \ge 0` iff the
coefficients of :math:`\det(yI + A) = \prod_i (y + \lambda_i)` are all :math:`\ge 0` (if
some :math:`\lambda < 0`, then :math:`y = -\lambda > 0` is a root of a polynomial whose
coefficients, were they all non-negative with leading one, would make it positive there).
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import flint
import sympy
from sympy.matrices.exceptions import NonInvertibleMatrixError

__all__ = ["to_fmpq", "fmpq_matrix", "is_positive_semidefinite", "rational_inverse",
           "rational_determinant", "is_rational_matrix"]


def to_fmpq(x: Any) -> flint.fmpq:
    """``x`` (int, Fraction, sympy Rational, fmpq or a rational's text) as an exact fmpq."""
    if isinstance(x, flint.fmpq):
        return x
    if isinstance(x, bool):
        raise TypeError(f"a bool {x!r} is not a rational number")
    if isinstance(x, int):
        return flint.fmpq(x)
    if isinstance(x, sympy.Rational):
        return flint.fmpq(int(x.p), int(x.q))
    f = x if isinstance(x, Fraction) else Fraction(str(x))
    return flint.fmpq(f.numerator, f.denominator)


def fmpq_matrix(rows: Sequence[Sequence[Any]] | sympy.MatrixBase) -> flint.fmpq_mat:
    """An exact :class:`flint.fmpq_mat` of a rectangular table of rationals."""
    table = rows.tolist() if isinstance(rows, sympy.MatrixBase) else [list(r) for r in rows]
    n = len(table)
    m = len(table[0]) if n else 0
    if any(len(r) != m for r in table):
        raise ValueError("the rows of the matrix have different lengths")
    return flint.fmpq_mat(n, m, [to_fmpq(x) for r in table for x in r])


def is_positive_semidefinite(a: flint.fmpq_mat) -> bool:
    r"""Whether the symmetric part :math:`(A + A^T)/2` of ``a`` is positive semi-definite.

    Exact: the coefficients of :math:`\det(yI + S)` are all non-negative (module
    docstring). For a symmetric ``a`` (the intended use) the symmetric part is ``a``.
    """
    n = a.nrows()
    if n != a.ncols():
        raise ValueError(f"a {n} x {a.ncols()} matrix is not square")
    if n == 0:
        return True
    s = (a + a.transpose()) * flint.fmpq(1, 2)
    coeffs = (-s).charpoly().coeffs()  # det(yI + S), lowest degree first
    return all(c >= 0 for c in coeffs)


def is_rational_matrix(m: sympy.MatrixBase) -> bool:
    """Whether every entry of the sympy matrix ``m`` is a rational number."""
    return all(isinstance(x, sympy.Rational) for x in m)


def rational_inverse(m: sympy.MatrixBase) -> sympy.Matrix:
    """The exact inverse of a rational sympy matrix, computed by FLINT.

    Raises
    ------
    sympy.matrices.exceptions.NonInvertibleMatrixError
        If ``m`` is singular (a :class:`ValueError`, as sympy's own ``inv`` raises).
    """
    try:
        inv = fmpq_matrix(m).inv()
    except ZeroDivisionError:
        raise NonInvertibleMatrixError("Matrix det == 0; not invertible.") from None
    n = inv.nrows()
    out = [sympy.Rational(int(x.p), int(x.q)) for x in inv.entries()]
    return sympy.Matrix(n, inv.ncols(), out)


def rational_determinant(m: sympy.MatrixBase) -> sympy.Rational:
    """The exact determinant of a square rational sympy matrix, computed by FLINT."""
    d = fmpq_matrix(m).det()
    return sympy.Rational(int(d.p), int(d.q))
