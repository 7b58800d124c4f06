r"""The cost of an exact curvature, estimated before the work starts.

One model for every exact tensor of a connection on the sparse backend
(:mod:`rpgeom.geometry.backend`), in *operations*: the products the integer contractions
form, weighted by the number of machine words of the numbers (the number of primes of the
multi-modular product, :mod:`rpgeom.core.multimodular`; 1 while they fit int64).
Measured on this machine, about :math:`10^7` operations take a second.

* Γ (Koszul): :math:`\operatorname{nnz}(c)\,w_g\,w_{g^{-1}}` times three, :math:`w` the
  largest number of nonzeros in a row of the metric and of its inverse.
* :math:`R^{ijk}_l`: the exact product count of its contractions, read from Γ's pattern,
  :math:`\sum_a \#\{(j,k) : \Gamma^{jk}_a \ne 0\}\,\#\{(i,l) : \Gamma^{ia}_l \ne 0\}`
  (and the same for :math:`\partial_a J^{ij}\,\Gamma^{ak}_l`), weighted by the words of a
  product of two entries of Γ; the number of nonzero components is at most that count
  and at most :math:`n^4`.
* :math:`R^{ijkl}`: that bound on the components times :math:`w_g`.
* :math:`DR`: four contractions of R with Γ, about
  :math:`4\,\operatorname{nnz}(R)\,\operatorname{nnz}(\Gamma)/n` products.

The budget is :attr:`rpgeom.core.limits.Limits.max_exact_work`; above it the work is
refused (:class:`~rpgeom.core.limits.ExactWorkBudgetError`) with the operator curvature
(``connection.curvature(kind="operator")``: floats, no Γ or R arrays) as the alternative.
"""

from __future__ import annotations

import math

import numpy as np

from rpgeom.core.integer_coo import digits
from rpgeom.core.limits import check_work
from rpgeom.core.sparse_rational import SparseRational

__all__ = ["christoffel_work", "curvature_work", "check_exact_work", "ALTERNATIVE"]

#: What a refusal suggests instead.
ALTERNATIVE = ("the operator curvature connection.curvature(kind=\"operator\") works in "
               "floats without these tensors")

#: The exact tensors in the order they are built from one another.
_ORDER = ("christoffel", "endomorphism", "lowered", "derivative")


def _row_width(t: SparseRational) -> int:
    """The largest number of nonzeros in a row of a rank-2 ``t`` (1 for an empty one)."""
    if t.nnz == 0:
        return 1
    return int(np.bincount(digits(t.keys, t.shape)[0]).max())


def _words(bits: int) -> int:
    """Machine words (primes of the multi-modular product) of integers of ``bits`` bits."""
    return 1 if bits < 62 else math.ceil((bits + 1) / 27)


def _bits(t: SparseRational) -> int:
    return max(t.max_abs().bit_length(), t.reduced.denominator.bit_length())


def christoffel_work(dj: SparseRational, metric: SparseRational,
                     inverse: SparseRational) -> int:
    """Estimated operations of Γ by the Koszul formula (module docstring)."""
    return 3 * max(dj.nnz, 1) * _row_width(metric) * _row_width(inverse)


def _axis_counts(t: SparseRational, axis: int) -> np.ndarray:
    return np.bincount(digits(t.keys, t.shape)[axis], minlength=t.shape[axis])


def curvature_work(quantity: str, gam: SparseRational, dj: SparseRational,
                   metric: SparseRational, per_component: int = 0) -> int:
    """Estimated operations of the exact ``quantity`` (and of those it needs), given Γ;
    ``per_component`` operations more for each curvature component (bounded as above)."""
    n = gam.shape[0]
    products = int(np.dot(_axis_counts(gam, 2), _axis_counts(gam, 1))
                   + np.dot(_axis_counts(dj, 0), _axis_counts(gam, 0)))
    bits = _bits(gam)  # an entry of R is a sum of products of two entries of Γ
    work = products * _words(2 * bits)
    n_r = min(n ** 4, products)
    work += per_component * n_r
    if quantity in ("lowered", "derivative"):
        work += n_r * _row_width(metric) * _words(2 * bits + _bits(metric))
    if quantity == "derivative":
        work += 4 * n_r * max(gam.nnz // n, 1) * _words(3 * bits)
    return work


def check_exact_work(quantity: str, estimate: int, dim: int) -> None:
    """Refuse the exact ``quantity`` if ``estimate`` is above ``max_exact_work``."""
    what = {"christoffel": "the exact Christoffel symbols", "endomorphism":
            "the exact curvature", "lowered": "the exact curvature 4-tensor",
            "derivative": "the exact covariant derivative DR of the curvature"}[quantity]
    check_work("max_exact_work", estimate, f"{what} in dimension {dim}", ALTERNATIVE)
