r"""The exact-tensor curvature: components, orbits, identity checks and :math:`DR`.

The tensors are those of the connection's exact backend (sparse integer arrays for a
Lie–Poisson structure with a constant rational metric, rational functions otherwise; see
:mod:`rpgeom.geometry.backend`); conventions as in :mod:`rpgeom.geometry.curvature`.

Two views of the same exact components: :meth:`TensorCurvature.components` (a read-only
mapping of sympy values, lazy on the sparse backend: nothing is built until an entry is
asked for) and :meth:`TensorCurvature.component_arrays` (int64 indices, and numerators over
one denominator: int64, or Python ints when they exceed it; no sympy objects). On the
sparse backend the library's own numerical uses (float :meth:`~TensorCurvature.action`,
orbit counts, the symmetry checks) work on the integer arrays; a Python dict of a large
tensor costs more than its arithmetic.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, cast, final

import numpy as np
import sympy

from rpgeom.core import display
from rpgeom.core.checks import CheckResult
from rpgeom.core.sparse_rational import ExactArrays
from rpgeom.geometry import tensor_formulas as tf
from rpgeom.geometry.curvature import Curvature, Index4, canonical_index

if TYPE_CHECKING:
    from rpgeom.geometry.connection import ContravariantConnection

__all__ = ["TensorCurvature"]


@final
@dataclass(frozen=True, eq=False)
class TensorCurvature(Curvature):
    r"""The curvature of a contravariant connection as exact tensors (final; wraps it).

    :math:`R^{ijk}_l` (:meth:`endomorphism`) and :math:`R^{ijkl} = R^{ijl}_a g^{ak}`
    (:meth:`four_tensor`, :meth:`components`) are computed once, in the connection's exact
    backend; :meth:`action` contracts the endomorphism with the covectors.
    """

    connection: ContravariantConnection

    def _exact(self, quantity: str) -> tuple[Any, Any]:
        t = self.connection.exact(quantity)  # first: an overflow switches the backend
        return t, self.connection.backend

    def _shape(self, rank: int) -> tuple[int, ...]:
        return (self.dim,) * rank

    @cached_property
    def _endo_items(self) -> list[tuple[int, int, int, int, Any]]:
        return [(*idx, v) for idx, v in self.endomorphism_components().items()]

    def action(self, alpha: Any, beta: Any, gamma: Any) -> np.ndarray:
        r""":math:`(R(\alpha,\beta)\gamma)_l = R^{ijk}_l\alpha_i\beta_j\gamma_k`.

        Float covectors on the sparse backend contract the exact integer arrays directly
        (no sympy objects); exact covectors give expanded sympy expressions.
        """
        vecs = [np.asarray(x) for x in (alpha, beta, gamma)]
        numeric = all(v.dtype.kind in "fc" for v in vecs)
        if numeric and self.connection.backend.sparse:
            arrays = self.endomorphism_arrays()
            i, j, k, l = arrays.indices.T
            w = arrays.floats() * vecs[0][i] * vecs[1][j] * vecs[2][k]
            out = np.zeros(self.dim, dtype=w.dtype)
            np.add.at(out, l, w)
            return out
        a, b, c = vecs if numeric else [np.asarray(x, dtype=object) for x in vecs]
        out = np.zeros(self.dim, dtype=float if numeric else object)
        for i, j, k, l, v in self._endo_items:
            out[l] += (float(v) if numeric else v) * a[i] * b[j] * c[k]
        return out if numeric else np.array([sympy.expand(e) for e in out], dtype=object)

    def component_arrays(self) -> ExactArrays:
        r"""Nonzero :math:`R^{ijkl}` (4-bracket convention) as exact integer arrays.

        ``indices[p] = (i, j, k, l)`` holds :math:`R^{ijkl}` = ``numerators[p] /
        denominator`` (int64 numerators, or an ``object`` array of Python ints when they
        exceed int64); sorted row-major. No sympy objects are built on the sparse backend
        (the cheap view for numerical callers; :meth:`components` gives sympy Rationals).

        Raises
        ------
        ValueError
            On the symbolic backend, if a component is not a rational number.
        """
        t, b = self._exact("lowered")
        return b.arrays(t)

    def endomorphism_arrays(self) -> ExactArrays:
        """Nonzero :math:`R^{ijk}_l` as exact integer arrays (as :meth:`component_arrays`)."""
        t, b = self._exact("endomorphism")
        return b.arrays(t)

    def ricci_matrix(self) -> sympy.Matrix:
        r"""The exact :math:`\mathrm{Ric}^{jk} = R^{ijk}_i` (as :meth:`Curvature.ricci_matrix`).

        On the sparse backend it is the trace of the endomorphism's integer arrays (the
        entries with :math:`i = l`, summed by :math:`(j, k)`, exact at any size); cached.
        """
        if not self.connection.backend.sparse:
            return super().ricci_matrix()
        return self._ricci_of_arrays.copy()

    @cached_property
    def _ricci_of_arrays(self) -> sympy.Matrix:
        arrays = self.endomorphism_arrays()
        i, j, k, l = arrays.indices.T
        trace = i == l
        n = self.dim
        sums: dict[tuple[int, int], int] = {}
        for jj, kk, v in zip(j[trace].tolist(), k[trace].tolist(),
                             arrays.numerators[trace].tolist(), strict=True):
            sums[(jj, kk)] = sums.get((jj, kk), 0) + int(v)
        den = arrays.denominator
        return sympy.Matrix(n, n, lambda a, b: sympy.Rational(sums.get((a, b), 0), den))

    # -- components --------------------------------------------------------------------
    def endomorphism_components(self) -> dict[Index4, Any]:
        """Nonzero :math:`R^{ijk}_l` as ``{(i, j, k, l): exact value}``."""
        t, b = self._exact("endomorphism")
        return cast("dict[Index4, Any]", b.components(t))

    def components(self) -> Mapping[Index4, Any]:
        """Nonzero :math:`R^{ijkl}` (4-bracket convention) as a read-only mapping
        ``{(i, j, k, l): exact value}``.

        On the sparse backend nothing is built up front and no dense :math:`n^4` array ever
        is: iteration (``items()``) creates the index tuples and sympy Rationals as it goes,
        and the first lookup builds the dict once (a Python dict of a large tensor costs
        more than its arithmetic; :meth:`component_arrays` gives the exact integers with no
        sympy objects). Equal (``==``) to the dict of the same entries.
        """
        t, b = self._exact("lowered")
        return cast("Mapping[Index4, Any]", b.view(t))

    def endomorphism_array(self) -> np.ndarray:
        """Object array ``E[i,j,k,l]`` :math:`= R^{ijk}_l` (standard endomorphism)."""
        return self._endo_array

    @cached_property
    def _endo_array(self) -> np.ndarray:
        t, b = self._exact("endomorphism")
        return b.to_array(t, self._shape(4))

    def four_tensor_array(self) -> np.ndarray:
        """Object array ``R[i,j,k,l]`` :math:`= R^{ijkl} = R^{ijl}_a g^{ak}`."""
        return self._four_array

    @cached_property
    def _four_array(self) -> np.ndarray:
        t, b = self._exact("lowered")
        return b.to_array(t, self._shape(4))

    def endomorphism(self) -> sympy.Array:
        """:math:`R^{ijk}_l` as a rank-4 sympy Array ``[i, j, k, l]``."""
        return sympy.Array(self.endomorphism_array().tolist())

    def four_tensor(self) -> sympy.Array:
        """:math:`R^{ijkl}` in the 4-bracket convention, a rank-4 sympy Array."""
        return sympy.Array(self.four_tensor_array().tolist())

    def covariant_derivative_array(self) -> np.ndarray:
        r"""``DR[m,i,j,k,l]`` :math:`= (D_{dz^m}R)^{ijk}_l = J^{mb}\partial_b R^{ijk}_l
        + R^{ijk}_a\Gamma^{ma}_l - \Gamma^{mi}_a R^{ajk}_l - \Gamma^{mj}_a R^{iak}_l
        - \Gamma^{mk}_a R^{ija}_l`."""
        t, b = self._exact("derivative")
        return b.to_array(t, self._shape(5))

    def covariant_derivative_components(self) -> dict[tuple[int, ...], Any]:
        """Nonzero :math:`(D_{dz^m}R)^{ijk}_l` as ``{(m, i, j, k, l): exact value}``."""
        t, b = self._exact("derivative")
        return b.components(t)

    def orbits(self) -> dict[Index4, list[tuple[Index4, int]]]:
        """Nonzero components grouped into orbits of the symmetries of :func:`canonical_index`.

        ``{representative: [(index, sign), ...]}`` with ``R[index] = sign * R[representative]``
        (when the symmetries hold; see :meth:`check_pair_symmetry`).
        """
        out: dict[Index4, list[tuple[Index4, int]]] = {}
        for idx in self.components():
            rep, sign = canonical_index(idx)
            out.setdefault(rep, []).append((idx, sign))
        return out

    def independent_components(self) -> int:
        """Number of symmetry orbits among the nonzero components."""
        if not self.connection.backend.sparse:
            return len(self.orbits())
        # the representatives of canonical_index, computed on the index arrays
        i, j, k, l = self.component_arrays().indices.T
        lo1, hi1, lo2, hi2 = np.minimum(i, j), np.maximum(i, j), np.minimum(k, l), np.maximum(k, l)
        n = self.dim
        first, second = lo1 * n + hi1, lo2 * n + hi2
        return int(np.unique(np.minimum(first, second) * n * n
                             + np.maximum(first, second)).size)

    def _repr_latex_(self) -> str:
        r"""The nonzero :math:`R^{ijkl}` (1-based), one per symmetry orbit with its size."""
        comps = self.components()
        orbits = sorted(self.orbits().items())
        rows = [rf"R^{{{display.index_string(rep)}}} &= {display.latex(comps[rep])}"
                rf"\quad \text{{({len(members)} components)}}"
                for rep, members in orbits[:display.MAX_ROWS]]
        if len(orbits) > display.MAX_ROWS:
            rows.append(display.text(f"... and {len(orbits) - display.MAX_ROWS} more orbits"))
        head = display.text(f"curvature 4-tensor, dimension {self.dim}: {len(comps)} nonzero "
                            f"components in {len(orbits)} orbits")
        return r"$$\begin{aligned}" + r"\\".join([head, *rows]) + r"\end{aligned}$$"

    # -- identities ---------------------------------------------------------------------
    def check_antisymmetry(self) -> CheckResult:
        """Residuals :math:`R^{ijkl} + R^{jikl}` and :math:`R^{ijkl} + R^{ijlk}`.

        Their keys are tagged 0 and 1 respectively, at the indices of nonzero components.
        """
        return cast(CheckResult, self.connection.evaluate("lowered", self._antisymmetry))

    def _antisymmetry(self, t: Any, b: Any) -> CheckResult:
        res: dict[tuple[int, ...], Any] = {}
        formula = "R^{ijkl} + R^{jikl} (tag 0), R^{ijkl} + R^{ijlk} (tag 1)"
        if b.sparse:  # exact integer residual tensors; sympy only for a failing check
            for tag, spec in ((0, "jikl->ijkl"), (1, "ijlk->ijkl")):
                r = b.components(t + b.einsum(spec, t))
                if r:
                    comp = self.components()
                    res.update({(tag, *idx): v for idx, v in r.items() if idx in comp})
            return CheckResult("antisymmetry", res, formula)
        comp = self.components()
        for (i, j, k, l), v in comp.items():
            for tag, other in ((0, (j, i, k, l)), (1, (i, j, l, k))):
                r = _canon(v + comp.get(other, 0))
                if r != 0:
                    res[(tag, i, j, k, l)] = r
        return CheckResult("antisymmetry", res, formula)

    def check_pair_symmetry(self) -> CheckResult:
        """Residual :math:`R^{ijkl} - R^{klij}`."""
        return cast(CheckResult, self.connection.evaluate("lowered", self._pair_symmetry))

    def _pair_symmetry(self, t: Any, b: Any) -> CheckResult:
        if b.sparse:  # the residual tensor, exact on integers
            return CheckResult("pair symmetry", b.components(t - b.einsum("klij->ijkl", t)),
                               "R^{ijkl} - R^{klij}")
        comp = self.components()
        res = {}
        for (i, j, k, l), v in comp.items():
            r = _canon(v - comp.get((k, l, i, j), 0))
            if r != 0:
                res[(i, j, k, l)] = r
        for (i, j, k, l) in comp:
            if (k, l, i, j) not in comp and (k, l, i, j) not in res:
                res[(k, l, i, j)] = _canon(-comp[(i, j, k, l)])
        return CheckResult("pair symmetry", {k: v for k, v in res.items() if v != 0},
                           "R^{ijkl} - R^{klij}")

    def check_bianchi_first(self) -> CheckResult:
        r"""Residual :math:`R^{ijk}_l + R^{jki}_l + R^{kij}_l` (first Bianchi identity).

        For a torsion-free connection it equals :math:`+\partial_l \mathrm{Jac}^{ijk}` of
        the Jacobiator, so it vanishes for Poisson tensors (and for almost-Poisson
        ones with a constant Jacobiator).
        """
        return cast(CheckResult, self.connection.evaluate("endomorphism", lambda t, b: CheckResult(
            "Bianchi I", b.components(tf.bianchi_first(b, t)),
            "R^{ijk}_l + R^{jki}_l + R^{kij}_l")))

    def check_bianchi_second(self) -> CheckResult:
        """Residual :math:`(D_m R)^{ijk}_l + (D_i R)^{jmk}_l + (D_j R)^{mik}_l` (second Bianchi)."""
        return cast(CheckResult, self.connection.evaluate("derivative", lambda t, b: CheckResult(
            "Bianchi II", b.components(tf.bianchi_second(b, t)),
            "(D_m R)^{ijk}_l + (D_i R)^{jmk}_l + (D_j R)^{mik}_l")))


def _canon(e: Any) -> Any:
    e = sympy.sympify(e)
    return e if e.is_Number else sympy.cancel(sympy.expand(e))
