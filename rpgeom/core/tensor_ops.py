"""Dense symbolic tensor helpers over numpy object arrays of sympy expressions.

The general (non-constant) path of rpgeom writes each formula once as an
``einsum`` over object arrays; entries are brought to a canonical form with
:func:`canonical` (``cancel`` decides rational functions exactly).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import sympy

__all__ = ["as_object_array", "derivative", "canonical", "nonzero_dict", "to_sympy_array",
           "einsum", "ExprScalars", "FieldScalars", "scalars_for"]


def as_object_array(m: Any) -> np.ndarray:
    """sympy Matrix / Array / nested list -> numpy object array."""
    if isinstance(m, sympy.MatrixBase):
        return np.array(m.tolist(), dtype=object)
    if isinstance(m, sympy.NDimArray):
        return np.array(m.tolist(), dtype=object)
    return np.array(m, dtype=object)


def derivative(t: np.ndarray, coords: Sequence[sympy.Symbol]) -> np.ndarray:
    """``D[a, ...] = d t[...] / d z^a`` (derivative index first)."""
    out = np.empty((len(coords),) + t.shape, dtype=object)
    for a, z in enumerate(coords):
        out[a] = np.vectorize(lambda e, z=z: sympy.diff(e, z), otypes=[object])(t)
    return out


def _canon(e: Any) -> Any:
    e = sympy.sympify(e)
    if e.is_Number:
        return e
    e = sympy.cancel(sympy.expand(e))
    return e


canonical = np.vectorize(_canon, otypes=[object])


def einsum(spec: str, *ops: np.ndarray) -> np.ndarray:
    """``numpy.einsum`` on object arrays (exact sympy arithmetic)."""
    return np.einsum(spec, *ops, optimize=False)


def nonzero_dict(t: np.ndarray) -> dict[tuple[int, ...], Any]:
    """``{index: value}`` of the nonzero entries of a canonical object array."""
    out = {}
    for idx in np.ndindex(t.shape):
        v = t[idx]
        if v:
            out[tuple(int(i) for i in idx)] = v
    return out


def to_sympy_array(t: np.ndarray) -> sympy.Array:
    return sympy.Array(t.tolist())


class ExprScalars:
    """Scalars as sympy expressions (any functions: exp, log, sqrt, ...).

    ``cancel`` canonicalizes.
    """

    def __init__(self, coords: Sequence[sympy.Symbol]) -> None:
        self.coords = tuple(coords)

    def array(self, m: Any) -> np.ndarray:
        return as_object_array(m)

    def derivative(self, t: np.ndarray) -> np.ndarray:
        return derivative(t, self.coords)

    def canonical(self, t: np.ndarray) -> np.ndarray:
        return canonical(t)

    def to_expr(self, t: np.ndarray) -> np.ndarray:
        return t

    def half(self) -> Any:
        return sympy.Rational(1, 2)


class FieldScalars:
    """Scalars in the rational function field :math:`\\mathbb{Q}(z, \\text{parameters})`.

    Field elements are kept in canonical (reduced) form by construction, so sums and
    products of rational functions never need a separate simplification, and zero is
    decided exactly; this is much faster than ``cancel`` on expression trees.
    """

    def __init__(self, coords: Sequence[sympy.Symbol], extra: Sequence[sympy.Symbol]) -> None:
        from sympy.polys.domains import QQ
        from sympy.polys.fields import field

        self.coords = tuple(coords)
        self.field, *gens = field(list(self.coords) + list(extra), QQ)
        self.gens = gens[:len(self.coords)]

    def array(self, m: Any) -> np.ndarray:
        a = as_object_array(m)
        conv = np.vectorize(lambda e: self.field.from_expr(sympy.sympify(e)), otypes=[object])
        return conv(a)

    def derivative(self, t: np.ndarray) -> np.ndarray:
        out = np.empty((len(self.gens),) + t.shape, dtype=object)
        for a, x in enumerate(self.gens):
            out[a] = np.vectorize(lambda e, x=x: e.diff(x), otypes=[object])(t)
        return out

    def canonical(self, t: np.ndarray) -> np.ndarray:
        return t

    def to_expr(self, t: np.ndarray) -> np.ndarray:
        return np.vectorize(lambda e: e.as_expr() if hasattr(e, "as_expr") else sympy.sympify(e),
                            otypes=[object])(t)

    def half(self) -> Any:
        return self.field(sympy.Rational(1, 2))


def scalars_for(coords: Sequence[sympy.Symbol], *matrices: Any) -> ExprScalars | FieldScalars:
    """The fastest exact scalar backend able to hold every entry of ``matrices``.

    Rational functions of the coordinates (and of any other symbols, e.g. parameters)
    go to :class:`FieldScalars`; anything else (``exp``, ``sqrt``, ...) to
    :class:`ExprScalars`.
    """
    entries = [sympy.sympify(e) for m in matrices for e in as_object_array(m).flat]
    extra = sorted({s for e in entries for s in e.free_symbols} - set(coords), key=str)
    if all(e.is_rational_function(*coords, *extra) for e in entries):
        try:
            fs = FieldScalars(coords, extra)
            for m in matrices:
                fs.array(m)
            return fs
        except (ValueError, TypeError, sympy.PolynomialError, sympy.CoercionFailed):
            pass
    return ExprScalars(coords)
