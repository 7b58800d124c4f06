r"""Certified paths on a level set :math:`\Sigma = \{G(z) = g\}` along which a function stays
above a threshold (the connectedness step of :mod:`.basin`).

A polyline :math:`w_0, \dots, w_K` near :math:`\Sigma` (a numerical trajectory, say) is lifted
to :math:`\Sigma`: on each piece :math:`s \in [s_0, s_1]` of a segment
:math:`\ell(s) = w_k + s(w_{k+1} - w_k)` the point of :math:`\Sigma` is
:math:`z(s) = \ell(s) + \nabla G(\ell(s))^T y(s)` with :math:`y(s)` the solution of
:math:`F(s, y) = G(z(s)) - g = 0`. The Krawczyk operator

.. math:: K(Y) = y_m - C F(s, y_m) + (I - C\,\partial_yF(s, Y))(Y - y_m),

evaluated in ball arithmetic for the whole interval of :math:`s`, proves when
:math:`K(Y) \subset \mathrm{int}\,Y` that for every :math:`s` there is exactly one solution
:math:`y(s) \in Y`, continuous in :math:`s` (implicit function theorem and uniqueness). Where
two pieces meet the same test at the joint on the hull of their boxes proves the two
solutions coincide, so the lifted path is one continuous curve in :math:`\Sigma`. The threshold
test is an enclosure of :math:`p(z(s))` over the box :math:`\ell(S) + \nabla G(\ell(S))^TY`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, final

import flint
import numpy as np

__all__ = ["LevelFunctions", "PathResult", "certify_path"]

Ball = Any  # flint.arb


@final
@dataclass(frozen=True)
class LevelFunctions:
    """Ball-arithmetic closures: ``g[a](*z)``, ``grad[a][i](*z)``, ``p(*z)``; ``levels`` g_a."""

    g: tuple[Callable[..., Ball], ...]
    grad: tuple[tuple[Callable[..., Ball], ...], ...]
    p: Callable[..., Ball]
    levels: tuple[Ball, ...]


@final
@dataclass(frozen=True)
class PathResult:
    """``ok``: the lifted path is certified with :math:`p >` threshold; ``reason`` otherwise;
    ``pieces``: the number of certified pieces; ``lowest``: the least lower bound of p met."""

    ok: bool
    reason: str
    pieces: int
    lowest: float


def _balls(x: Sequence[float] | np.ndarray, rad: float = 0.0) -> list[Ball]:
    return [flint.arb(float(v), rad) for v in x]


def _residual_jac(f: LevelFunctions, ell: list[Ball], nrm: list[list[Ball]], y: list[Ball]
                  ) -> tuple[list[Ball], list[list[Ball]], list[Ball]]:
    """F(s, y), dF/dy and the enclosure of z, all in balls."""
    n, m = len(ell), len(y)
    z = [ell[i] + sum((nrm[a][i] * y[a] for a in range(m)), flint.arb(0)) for i in range(n)]
    res = [f.g[a](*z) - f.levels[a] for a in range(m)]
    gz = [[f.grad[a][i](*z) for i in range(n)] for a in range(m)]
    jac = [[sum((gz[a][i] * nrm[b][i] for i in range(n)), flint.arb(0)) for b in range(m)]
           for a in range(m)]
    return res, jac, z


def _krawczyk(f: LevelFunctions, ell: list[Ball], nrm: list[list[Ball]], ym: np.ndarray,
              cinv: np.ndarray, box: list[Ball]) -> bool:
    m = len(box)
    res_m, _, _ = _residual_jac(f, ell, nrm, _balls(ym))
    _, jac, _ = _residual_jac(f, ell, nrm, box)
    c = [[flint.arb(float(cinv[a, b])) for b in range(m)] for a in range(m)]
    for a in range(m):
        k = flint.arb(float(ym[a])) - sum((c[a][b] * res_m[b] for b in range(m)), flint.arb(0))
        for b in range(m):
            cj = sum((c[a][e] * jac[e][b] for e in range(m)), flint.arb(0))
            k += ((1 if a == b else 0) - cj) * (box[b] - float(ym[b]))
        if not box[a].contains_interior(k):
            return False
    return True


def _frame(f: LevelFunctions, ell: list[Ball]) -> list[list[Ball]]:
    n = len(ell)
    return [[f.grad[a][i](*ell) for i in range(n)] for a in range(len(f.g))]


def _newton(f: LevelFunctions, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Float Newton for y at the point ``point`` of a segment; returns (y, C = J^-1)."""
    ell = _balls(point)
    nrm = _frame(f, ell)
    y = np.zeros(len(f.g))
    cinv = np.eye(len(f.g))
    for _ in range(8):
        res, jac, _ = _residual_jac(f, ell, nrm, _balls(y))
        r = np.array([float(x.mid()) for x in res])
        j = np.array([[float(x.mid()) for x in row] for row in jac])
        cinv = np.linalg.inv(j)
        y = y - cinv @ r
    return y, cinv


def _piece(f: LevelFunctions, w0: np.ndarray, w1: np.ndarray, s0: float, s1: float
           ) -> tuple[list[Ball], Ball] | None:
    """The certified box of y over ``s in [s0, s1]`` and the enclosure of p, or None."""
    sm, sr = (s0 + s1) / 2, (s1 - s0) / 2
    ym, cinv = _newton(f, w0 + sm * (w1 - w0))
    s = flint.arb(sm, sr)
    ell = [flint.arb(float(a)) + s * (float(b) - float(a)) for a, b in zip(w0, w1, strict=True)]
    nrm = _frame(f, ell)
    scale = max(1e-12, float(np.abs(w1 - w0).max()) * sr * 4)
    for rho in (scale, 4 * scale, 16 * scale):
        box = [flint.arb(float(v), rho) for v in ym]
        if _krawczyk(f, ell, nrm, ym, cinv, box):
            _, _, z = _residual_jac(f, ell, nrm, box)
            return box, f.p(*z)
    return None


def certify_path(f: LevelFunctions, points: np.ndarray, threshold: Ball, *,
                 max_pieces: int = 4000) -> PathResult:
    """Certify that the lift of the polyline ``points`` (rows) to Σ keeps ``p > threshold``.

    Each segment is split in pieces (halved where the Krawczyk test or the threshold test
    fails, down to 2^-12 of the segment); at most ``max_pieces`` pieces in all.
    """
    pieces, lowest = 0, float("inf")
    prev: tuple[np.ndarray, np.ndarray, list[Ball]] | None = None
    for k in range(len(points) - 1):
        w0, w1 = points[k], points[k + 1]
        stack = [(0.0, 1.0)]
        while stack:
            s0, s1 = stack.pop()
            got = _piece(f, w0, w1, s0, s1)
            ok = got is not None and got[1] > threshold
            if not ok:
                if s1 - s0 < 2.0 ** -12 or pieces >= max_pieces:
                    why = ("the lift to the level set could not be certified" if got is None
                           else f"p dips to {float(got[1].lower()):.6g} <= the threshold")
                    return PathResult(False, f"segment {k}, s in [{s0:g}, {s1:g}]: {why}",
                                      pieces, lowest)
                stack += [((s0 + s1) / 2, s1), (s0, (s0 + s1) / 2)]
                continue
            assert got is not None
            box, pval = got
            if prev is not None and not _joint(f, prev, w0, w1, s0, box):
                return PathResult(False, f"segment {k}: pieces do not join", pieces, lowest)
            prev = (w0, np.array([s1]), box) if s1 < 1.0 else (w1, np.array([0.0]), box)
            pieces += 1
            lowest = min(lowest, float(pval.lower()))
    return PathResult(True, "", pieces, lowest)


def _joint(f: LevelFunctions, prev: tuple[np.ndarray, np.ndarray, list[Ball]],
           w0: np.ndarray, w1: np.ndarray, s0: float, box: list[Ball]) -> bool:
    r"""Both pieces' solutions at the shared point are the unique one in the hull of boxes.

    ``prev`` is ``(start of its segment, [s where it ended], box)``; the shared point is the
    same exact point :math:`\ell(s_0)` of this segment (``s0 = 0``: the vertex ``w0``)."""
    same = (np.array_equal(prev[0], w0) and float(prev[1][0]) == s0)
    if not same:
        return False
    hull = [a.union(b) for a, b in zip(prev[2], box, strict=True)]
    s = flint.arb(s0)
    ell = [flint.arb(float(a)) + s * (float(b) - float(a)) for a, b in zip(w0, w1, strict=True)]
    ym, cinv = _newton(f, w0 + s0 * (w1 - w0))
    return _krawczyk(f, ell, _frame(f, ell), ym, cinv, hull)
