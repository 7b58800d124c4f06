r"""Constant metrics on a matrix Lie algebra as linear operators on matrices.

With :math:`\mathfrak g^*` identified with :math:`\mathfrak g` by the Frobenius pairing
:math:`\langle X, Y\rangle_F = \mathrm{Re\,tr}(X^\dagger Y)`, a constant cometric is a
self-adjoint invertible operator :math:`\mathcal G` on :math:`\mathfrak g`:
:math:`g^\sharp A = \mathcal G A` and

.. math::
   g^{ij} = \langle E_i, \mathcal G E_j\rangle_F .

:class:`MetricOperator` has two abstract methods, :meth:`~MetricOperator.apply`
(:math:`\mathcal G A`) and :meth:`~MetricOperator.solve` (:math:`\mathcal G^{-1} A`), on
matrices of shape ``(N, N)`` or batches ``(..., N, N)``; the coordinate matrix, the
positivity and the bi-invariance are derived (and overridden where they are known exactly).

Final classes: :class:`TraceForm` (:math:`\mathcal G = 1`: the Frobenius form itself,
positive-definite, bi-invariant exactly when the algebra consists of skew-Hermitian
matrices: so, su, u), :class:`BasisWeight` (:math:`\mathcal G E_k = w_k E_k`),
:class:`CoordinateMetric` (any constant :math:`g^{ij}` given in coordinates) and
:class:`CallableMetric` (user-supplied apply and solve, e.g. a Laplacian for 2-D Euler).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, final

import numpy as np

from rpgeom.core.limits import limits

__all__ = ["MetricOperator", "TraceForm", "BasisWeight", "CoordinateMetric", "CallableMetric",
           "as_float_matrix"]

_SEED = 4711  # fixed: the validation probes are reproducible


def as_float_matrix(g: Any, n: int, what: str) -> np.ndarray:
    """``g`` as a finite, symmetric, invertible float ``(n, n)`` array, or a ValueError."""
    try:
        m = np.array(g, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what} must be a real (n, n) array: {exc}") from None
    if m.shape != (n, n):
        raise ValueError(f"{what} has shape {m.shape}, the algebra dimension is {n}: "
                         f"expected ({n}, {n})")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{what} has non-finite entries")
    scale = max(float(np.abs(m).max()), 1e-300)
    if np.abs(m - m.T).max() > 1e-12 * scale:
        raise ValueError(f"{what} is not symmetric (max |g - g^T| = "
                         f"{np.abs(m - m.T).max():.3g})")
    if np.linalg.matrix_rank(m) < n:
        raise ValueError(f"{what} is singular (rank {np.linalg.matrix_rank(m)} < {n})")
    return (m + m.T) / 2


def _batched(fn: Callable[[np.ndarray], np.ndarray], a: np.ndarray) -> np.ndarray:
    """Apply a single-matrix map over the leading axes of ``a`` (shape ``(..., N, N)``)."""
    if a.ndim == 2:
        return fn(a)
    flat = a.reshape(-1, *a.shape[-2:])
    return np.stack([fn(x) for x in flat]).reshape(*a.shape[:-2], *a.shape[-2:])


class MetricOperator(ABC):
    r"""A constant metric on a matrix Lie algebra: :math:`A \mapsto \mathcal G A`.

    Abstract: :meth:`apply` and :meth:`solve`. Derived (overridable): :meth:`cometric`,
    :meth:`is_positive`, :meth:`is_bi_invariant`, :meth:`check`, :meth:`describe`.
    """

    @abstractmethod
    def apply(self, a: Any) -> np.ndarray:
        r""":math:`\mathcal G A` (the dual matrix of :math:`g^\sharp A`), shape of ``a``."""

    @abstractmethod
    def solve(self, a: Any) -> np.ndarray:
        r""":math:`\mathcal G^{-1} A`, shape of ``a``."""

    def describe(self) -> str:
        """A one-line description for reports."""
        return type(self).__name__

    def cometric(self, rep: Any) -> np.ndarray:
        r""":math:`g^{ij} = \langle E_i, \mathcal G E_j\rangle_F`, a float ``(n, n)`` array.

        Costs ``dim`` applications; refused above ``limits().max_cometric_dim``.
        """
        n = int(rep.dim)
        most = limits().max_cometric_dim  # dim^2 numbers
        if n > most:
            raise ValueError(f"the coordinate matrix of a metric of dimension {n} is above the "
                             f"budget max_cometric_dim = {most} (RPGEOM_MAX_COMETRIC_DIM)")
        cols = [np.asarray(rep.dual_from_matrix(self.apply(rep.to_matrix(e))), dtype=float)
                for e in np.eye(n)]
        return np.array(cols).T

    def is_positive(self, rep: Any) -> bool | None:
        """Whether the metric is positive-definite (``None`` above the cometric budget)."""
        if int(rep.dim) > limits().max_cometric_dim:
            return None
        return bool(np.linalg.eigvalsh(self.cometric(rep)).min() > 0)

    def is_bi_invariant(self, rep: Any) -> bool | None:
        """Whether the metric is ad-invariant, if known structurally (``None``: probe it)."""
        return None

    def check(self, rep: Any) -> None:
        r"""Validate against ``rep``: shape kept, finite values,
        :math:`\mathcal G^{-1}\mathcal G = 1`.

        Raises
        ------
        ValueError
            Naming the failed property.
        """
        a = np.asarray(rep.to_matrix(np.random.default_rng(_SEED).normal(size=int(rep.dim))))
        ga = np.asarray(self.apply(a))
        if ga.shape != a.shape:
            raise ValueError(f"{self.describe()}: apply maps an {a.shape} matrix to shape "
                             f"{ga.shape}")
        if not np.all(np.isfinite(ga)):
            raise ValueError(f"{self.describe()}: apply returned non-finite values")
        back = np.asarray(self.solve(ga))
        if back.shape != a.shape or not np.allclose(back, a, rtol=1e-9, atol=1e-9 *
                                                    float(np.abs(a).max())):
            raise ValueError(f"{self.describe()}: solve is not the inverse of apply "
                             "(solve(apply(A)) != A)")


@final
@dataclass(frozen=True)
class TraceForm(MetricOperator):
    r""":math:`\mathcal G = 1`: :math:`g(A, B) = \langle A, B\rangle_F
    = \mathrm{Re\,tr}(A^\dagger B)`.

    Positive-definite. Bi-invariant exactly when every element is skew-Hermitian
    (:math:`\langle [X, A], B\rangle_F = \langle A, [X^\dagger, B]\rangle_F`, and
    :math:`X^\dagger = -X`): so(N), su(N), u(N).
    """

    def apply(self, a: Any) -> np.ndarray:
        return np.asarray(a)

    def solve(self, a: Any) -> np.ndarray:
        return np.asarray(a)

    def describe(self) -> str:
        return "the trace form Re tr(A^dagger B)"

    def is_positive(self, rep: Any) -> bool | None:
        return True

    def is_bi_invariant(self, rep: Any) -> bool | None:
        # A -> A + A^dagger is linear and exact in floats (negation, conjugation): it
        # vanishes on a generic element exactly when it vanishes on the whole algebra
        a = np.asarray(rep.to_matrix(np.random.default_rng(_SEED).normal(size=int(rep.dim))))
        return bool(np.all(a + np.asarray(rep.dagger(a)) == 0))


@final
@dataclass(frozen=True, eq=False)
class BasisWeight(MetricOperator):
    r""":math:`\mathcal G E_k = w_k E_k`, so :math:`g^{ij} = w_j\langle E_i, E_j\rangle_F`.

    Applied on matrices entrywise (:func:`_entrywise_form`, built once per direction) when
    the basis allows it, else through coordinates.

    Parameters
    ----------
    representation : MatrixRepresentation
        Its basis must be Frobenius-orthogonal (else :math:`g^{ij}` is not symmetric).
    weights : array_like
        ``(dim,)`` finite nonzero reals.
    """

    representation: Any
    weights: np.ndarray = field(repr=False)
    _fast: tuple[_Entrywise | None, _Entrywise | None] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = int(self.representation.dim)
        w = np.array(self.weights, dtype=float).reshape(-1)
        if w.size != n:
            raise ValueError(f"BasisWeight has {w.size} weights, the algebra dimension is {n}")
        if not np.all(np.isfinite(w)) or np.any(w == 0):
            raise ValueError("BasisWeight weights must be finite and nonzero")
        object.__setattr__(self, "weights", w)

        fast = _entrywise_form(self.representation, w), _entrywise_form(self.representation, 1 / w)
        object.__setattr__(self, "_fast", fast)

    def _scale(self, a: np.ndarray, w: np.ndarray, fast: _Entrywise | None) -> np.ndarray:
        real_input = a.dtype.kind in "biuf" or self.representation.dtype is not np.float64
        if fast is not None and real_input and a.shape[-2:] == fast.shape:
            return fast(a)
        rep = self.representation
        return _batched(lambda x: np.asarray(rep.to_matrix(
            w * np.asarray(rep.from_matrix(x), dtype=float))), a)

    def apply(self, a: Any) -> np.ndarray:
        return self._scale(np.asarray(a), self.weights, self._fast[0])

    def solve(self, a: Any) -> np.ndarray:
        return self._scale(np.asarray(a), 1.0 / self.weights, self._fast[1])

    def describe(self) -> str:
        return f"basis weights in [{self.weights.min():.3g}, {self.weights.max():.3g}]"

    def is_positive(self, rep: Any) -> bool | None:
        return bool(np.all(self.weights > 0))

    def is_bi_invariant(self, rep: Any) -> bool | None:
        if np.all(self.weights == self.weights[0]):
            return TraceForm().is_bi_invariant(rep)
        return None

    def check(self, rep: Any) -> None:
        if rep is not self.representation and int(rep.dim) != int(self.representation.dim):
            raise ValueError("BasisWeight was built for another representation")
        gram = np.asarray(getattr(rep, "gram", np.zeros((0, 0))))
        if gram.ndim != 1 and int(rep.dim) <= limits().max_cometric_dim:  # diagonal: orthogonal
            as_float_matrix(self.cometric(rep), int(rep.dim), "the BasisWeight cometric "
                            "(needs a Frobenius-orthogonal basis)")
        super().check(rep)


@final
@dataclass(frozen=True, eq=False)
class CoordinateMetric(MetricOperator):
    r"""A constant cometric :math:`g^{ij}` in coordinates: :math:`\mathcal G B =`
    ``dual_to_matrix(g @ from_matrix(B))`` (:math:`O(\dim^2)` per application).

    Parameters
    ----------
    representation : MatrixRepresentation
    g : array_like
        ``(dim, dim)``, symmetric, invertible, finite (pseudo-metrics allowed).
    """

    representation: Any
    g: np.ndarray = field(repr=False)
    _inverse: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        n = int(self.representation.dim)
        most = limits().max_cometric_dim
        if n > most:
            raise ValueError(f"a coordinate metric of dimension {n} is above the budget "
                             f"max_cometric_dim = {most} (RPGEOM_MAX_COMETRIC_DIM): use an "
                             "operator metric")
        g = as_float_matrix(self.g, n, "CoordinateMetric g")
        object.__setattr__(self, "g", g)
        object.__setattr__(self, "_inverse", np.linalg.inv(g))

    def apply(self, a: Any) -> np.ndarray:
        rep = self.representation
        return _batched(lambda x: np.asarray(rep.dual_to_matrix(
            self.g @ np.asarray(rep.from_matrix(x), dtype=float))), np.asarray(a))

    def solve(self, a: Any) -> np.ndarray:
        rep = self.representation
        return _batched(lambda x: np.asarray(rep.to_matrix(
            self._inverse @ np.asarray(rep.dual_from_matrix(x), dtype=float))), np.asarray(a))

    def describe(self) -> str:
        return f"a coordinate metric of dimension {self.g.shape[0]}"

    def cometric(self, rep: Any) -> np.ndarray:
        return self.g.copy()


@final
@dataclass(frozen=True, eq=False)
class CallableMetric(MetricOperator):
    r"""A user-supplied metric operator (e.g. a Laplacian weight for 2-D Euler).

    Parameters
    ----------
    apply_fn, solve_fn : callable
        :math:`A \mapsto \mathcal G A` and its inverse, on ``(N, N)`` matrices of the algebra;
        :math:`\mathcal G` must be Frobenius-self-adjoint.
    bi_invariant : bool
        Claim ad-invariance (taken as stated, reported as the user's claim); ``False``
        leaves it to a numerical probe.
    positive : bool or None
        Claim positive-definiteness; ``None``: decided from the cometric (small dims).
    name : str
    """

    apply_fn: Callable[[np.ndarray], np.ndarray]
    solve_fn: Callable[[np.ndarray], np.ndarray]
    bi_invariant: bool = False
    positive: bool | None = None
    name: str = "operator metric"

    def __post_init__(self) -> None:
        for what, fn in (("apply", self.apply_fn), ("solve", self.solve_fn)):
            if not callable(fn):
                raise TypeError(f"CallableMetric {what} must be callable, got "
                                f"{type(fn).__name__}")

    def apply(self, a: Any) -> np.ndarray:
        return np.asarray(self.apply_fn(np.asarray(a)))

    def solve(self, a: Any) -> np.ndarray:
        return np.asarray(self.solve_fn(np.asarray(a)))

    def describe(self) -> str:
        claim = " (bi-invariant by the user's claim)" if self.bi_invariant else ""
        return f"{self.name}{claim}"

    def is_positive(self, rep: Any) -> bool | None:
        return self.positive if self.positive is not None else super().is_positive(rep)

    def is_bi_invariant(self, rep: Any) -> bool | None:
        return True if self.bi_invariant else None


@final
@dataclass(frozen=True, eq=False)
class _Entrywise:
    r"""A basis-weight operator in matrix form: :math:`W_r\circ\mathrm{Re}A
    + i\,W_i\circ\mathrm{Im}A` off the diagonal, a dense ``d`` on the diagonal.

    ``w`` is :math:`W_r` (real family) or the pairs :math:`(W_r, W_i)`, shape ``(N, N, 2)``
    (complex family: one real product on the float view of the matrix). ``d`` acts on the
    real (``imaginary_diagonal`` false) or imaginary part of the diagonal; ``None``: no
    basis element lives on the diagonal.
    """

    w: np.ndarray
    d: np.ndarray | None
    imaginary_diagonal: bool

    @property
    def shape(self) -> tuple[int, int]:
        return (self.w.shape[0], self.w.shape[1])

    def __call__(self, a: np.ndarray) -> np.ndarray:
        if self.w.ndim == 2:
            out = self.w * a
            parts = out
        else:
            a = np.ascontiguousarray(a, dtype=np.complex128)
            parts = a.view(np.float64).reshape(*a.shape, 2) * self.w
            out = parts.view(np.complex128).reshape(a.shape)
        if self.d is not None:
            diag = np.diagonal(a, axis1=-2, axis2=-1)
            part = 1 if self.imaginary_diagonal else 0
            target = parts if parts.ndim == a.ndim else parts[..., part]
            np.einsum("...ii->...i", target)[...] = (diag.imag if part else diag.real) @ self.d
        return out


def _entrywise_form(rep: Any, w: np.ndarray) -> _Entrywise | None:
    r"""The matrix form of :math:`E_k \mapsto w_k E_k`, or ``None`` when it has none.

    Off the diagonal, the weight of the real (imaginary) part at a position is the weight
    of every basis element with a real (imaginary) entry there -- they must agree; each
    element lies wholly on or wholly off the diagonal, and the diagonal elements are all
    real or all imaginary. Checked entry by entry, so the form is exact on the basis.
    """
    b = getattr(rep, "_basis", None)
    if b is None or b.size != rep.n or len(w) != rep.dim:
        return None
    n, on = rep.n, b.row == b.col
    diag_elems = np.zeros(rep.dim, dtype=bool)
    diag_elems[b.elem[on]] = True
    if np.any(diag_elems[b.elem[~on]]) or (np.any(b.re[on]) and np.any(b.im[on])):
        return None
    pos, wt = b.row * n + b.col, w[b.elem]
    wr, wi = np.zeros(n * n), np.zeros(n * n)
    for part, m in ((b.re, wr), (b.im, wi)):
        sel = (part != 0) & ~on
        m[pos[sel]] = wt[sel]
        if np.any(m[pos[sel]] != wt[sel]):
            return None
    complex_ = rep.dtype is np.complex128
    if not complex_ and np.any(b.im):
        return None
    d, imaginary = None, bool(np.any(b.im[on]))
    if np.any(on):
        v = np.zeros((rep.dim, n))
        v[b.elem[on], b.row[on]] = (b.im if imaginary else b.re)[on]
        v = v[diag_elems]
        d = v.T @ ((w[diag_elems] / rep.gram[diag_elems])[:, None] * v)
    pairs = np.stack([wr.reshape(n, n), wi.reshape(n, n)], axis=-1)
    return _Entrywise(pairs if complex_ else wr.reshape(n, n), d, imaginary)
