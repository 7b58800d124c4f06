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
           "einsum"]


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
        if v != 0:
            out[tuple(int(i) for i in idx)] = v
    return out


def to_sympy_array(t: np.ndarray) -> sympy.Array:
    return sympy.Array(t.tolist())
