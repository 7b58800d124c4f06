r"""Exact sparse integer matrix products of any size, by residues modulo word-size primes.

When a product :math:`C = AB` of integer sparse matrices could exceed the int64 range
(:data:`rpgeom.core.integer_coo.LIMIT`), it is computed modulo primes :math:`p_1, \dots,
p_k` with :mod:`scipy.sparse` int64 products and reconstructed by the Chinese remainder
theorem:

* each prime satisfies :math:`w\,(p-1)^2 < 2^{62}` (:math:`w` the largest number of
  nonzeros in a row of :math:`A`), so every residue product sums exactly in int64;
* :math:`M = \prod p_i > 2B` for a bound :math:`B \ge \max|C_{rc}|`, so the symmetric
  residue :math:`x \in (-M/2, M/2]` of :math:`C_{rc} \bmod M` *is* :math:`C_{rc}`;
* an entry is nonzero iff it is nonzero modulo some :math:`p_i` (else :math:`M \mid C_{rc}`
  with :math:`|C_{rc}| < M/2`), so the nonzero pattern is the union of the residues'.

The cost is :math:`k` int64 products, :math:`k \approx \log_2(2B)/\log_2 p`: linear in the
size of the numbers, and the products themselves stay in compiled code. Only the inputs'
reduction modulo :math:`p` (for Python-int entries) and the reconstruction touch Python
integers. The result's values are Python ints (an ``object`` array).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import scipy.sparse as sp
import sympy

__all__ = ["primes_below", "sparse_product"]


@cache
def _primes(bits: int) -> list[int]:
    """The primes below :math:`2^{bits}` found so far, in decreasing order (grown on use)."""
    return []


def primes_below(bits: int, count: int) -> tuple[int, ...]:
    """The ``count`` largest primes below :math:`2^{bits}`, in decreasing order."""
    found = _primes(bits)
    while len(found) < count:
        found.append(int(sympy.prevprime(found[-1] if found else 1 << bits)))
    return tuple(found[:count])


def _residues(values: np.ndarray, p: int) -> np.ndarray:
    """``values mod p`` in ``[0, p)`` as int64 (Python-int entries reduced one by one)."""
    if values.dtype == object:
        return (values % p).astype(np.int64)
    return values % p


def _moduli(width: int, bound: int) -> tuple[int, ...]:
    """Primes with ``width * (p - 1)**2 < 2**62`` whose product exceeds ``2 * bound``."""
    bits = (62 - max(width, 1).bit_length()) // 2
    if bits < 8:
        raise OverflowError(f"a row of {width} entries is too wide for the modular product")
    # each prime exceeds 2**(bits - 1): enough of them for a product above 2 * bound
    count = max(1, -(-(2 * bound + 1).bit_length() // (bits - 1)))
    primes = primes_below(bits, count)
    if primes[-1] < 1 << (bits - 1):  # only for absurd widths: too few primes that large
        raise OverflowError(f"a row of {width} entries is too wide for the modular product")
    return primes


def _reconstruct(primes: tuple[int, ...], residues: list[np.ndarray]) -> np.ndarray:
    r"""The integers of symmetric range :math:`(-M/2, M/2]` with the given residues.

    :math:`x = \sum_i ((r_i y_i) \bmod p_i)\, M_i \bmod M` with :math:`M_i = M/p_i` and
    :math:`y_i = M_i^{-1} \bmod p_i`; the products :math:`r_i y_i < 2^{62}` are int64.
    """
    m = int(np.prod(np.array(primes, dtype=object)))
    acc = np.zeros(residues[0].size, dtype=object)
    for p, r in zip(primes, residues, strict=True):
        mi = m // p
        t = (r * pow(mi, -1, p)) % p
        acc += t.astype(object) * mi
    acc %= m
    return np.where(acc > m // 2, acc - m, acc)


def sparse_product(a: tuple[np.ndarray, np.ndarray, np.ndarray],
                   b: tuple[np.ndarray, np.ndarray, np.ndarray],
                   shape: tuple[int, int, int], bound: int) -> tuple[np.ndarray, np.ndarray,
                                                                     np.ndarray]:
    """Exact :math:`C = AB` of COO integer matrices of any size.

    Parameters
    ----------
    a, b : (rows, columns, values)
        Distinct positions (int64) and integer values (int64 or Python ints in an object
        array) of :math:`A` (``shape[0] x shape[1]``) and :math:`B` (``shape[1] x shape[2]``).
    shape : (rows of A, inner dimension, columns of B)
    bound : int
        An upper bound of :math:`\\max |C_{rc}|`.

    Returns
    -------
    rows, columns, values
        The nonzero entries of :math:`C`, sorted row-major; values Python ints (object).
    """
    nrows, ninner, ncols = shape
    width = int(np.bincount(a[0], minlength=1).max()) if a[0].size else 0
    primes = _moduli(width, bound)
    # the structural pattern (positive entries: no cancellation) holds every nonzero
    ones_a = sp.csr_matrix((np.ones(a[0].size, dtype=np.int64), (a[0], a[1])),
                           shape=(nrows, ninner))
    ones_b = sp.csr_matrix((np.ones(b[0].size, dtype=np.int64), (b[0], b[1])),
                           shape=(ninner, ncols))
    pattern = (ones_a @ ones_b).tocoo()
    union = np.sort(pattern.row.astype(np.int64) * ncols + pattern.col.astype(np.int64))
    aligned = []
    for p in primes:
        ma = sp.csr_matrix((_residues(a[2], p), (a[0], a[1])), shape=(nrows, ninner))
        mb = sp.csr_matrix((_residues(b[2], p), (b[0], b[1])), shape=(ninner, ncols))
        c = (ma @ mb).tocoo()
        full = np.zeros(union.size, dtype=np.int64)
        full[np.searchsorted(union, c.row.astype(np.int64) * ncols + c.col)] = c.data % p
        aligned.append(full)
    values = _reconstruct(primes, aligned) if union.size else np.zeros(0, dtype=object)
    keep = values != 0
    return union[keep] // ncols, union[keep] % ncols, values[keep]
