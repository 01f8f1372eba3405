"""Dot products of short vectors with one fixed rounding order, the same bits on every CPU.

numpy hands a 1-D ``np.dot`` (and ``np.linalg.norm`` of a 1-D vector, which is
``sqrt(dot(v, v))``) to OpenBLAS, whose kernel the CPU chooses at load time: the ``SkylakeX``
kernel (Intel Xeon with AVX-512) computes a 3-term dot product as the fused multiply-add
chain ``fma(x2, y2, fma(x1, y1, x0 * y0))``; the ``Haswell`` kernel (AMD EPYC, or wherever
``OPENBLAS_CORETYPE=Haswell`` is set) as ``(x0 * y0 + x1 * y1) + x2 * y2``, two roundings
more. Measured on 3,000 random pairs each, n = 2, 3 and 4 (commit 4cf60ad): each kernel matches
its own formula on all of them, and the two differ on about a third. A camera's look-at matrix
built with ``np.linalg.norm`` therefore had a different last bit on the two machine kinds, and
so did the stage that records it.

The generator's scene-level geometry (camera frames, light placement) uses :func:`dot`, :func:`norm` and
:func:`vector_matrix` instead: the ``SkylakeX`` formula (the kernel every golden dataset of generators
0.1.0-0.5.0 was made with), evaluated exactly in integer arithmetic, so the result is the
correctly rounded fused multiply-add on any CPU, with or without FMA hardware, and whatever
BLAS is loaded. They are for the few per-scene short vectors, not for arrays (about 1 us per fused
multiply-add, 3 us per 3-vector dot).

Examples
--------
>>> dot((1.0, 2.0, 3.0), (4.0, 5.0, 6.0))
32.0
>>> norm((3.0, 4.0, 12.0))
13.0
"""

from __future__ import annotations

import math
from collections.abc import Sequence
import numpy as np


def fused_multiply_add(a: float, b: float, c: float) -> float:
    """``a * b + c`` rounded once (IEEE 754 fusedMultiplyAdd, round to nearest even).

    Parameters
    ----------
    a, b, c
        Finite or non-finite floats.

    Returns
    -------
    float
        The exact ``a * b + c`` rounded to the nearest float64. An exact zero result is ``+0.0``
        unless both ``a * b`` and ``c`` are negative zeros (IEEE's rule). Where any operand is
        NaN or infinite, or the exact result overflows, the result is the unfused ``a * b + c``
        (the same NaN / infinity IEEE gives for these cases, except where the product overflows and
        ``c`` cancels it, which no 3-vector of scene geometry reaches).
    """
    a, b, c = float(a), float(b), float(c)
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    # exact in integers: every float is n / d with d a power of two (cheaper than Fraction, which
    # reduces by gcd at each step); the one rounding is the true division of two ints (correctly rounded)
    na, da = a.as_integer_ratio()
    nb, db = b.as_integer_ratio()
    nc, dc = c.as_integer_ratio()
    numerator = na * nb * dc + nc * da * db
    if numerator == 0:
        product_negative_zero = (a * b == 0.0) and (math.copysign(1.0, a) * math.copysign(1.0, b) < 0)
        return -0.0 if product_negative_zero and math.copysign(1.0, c) < 0 and c == 0.0 else 0.0
    try:
        return numerator / (da * db * dc)
    except OverflowError:
        return a * b + c


MAX_LENGTH = 4
"""Longest vector :func:`dot` takes: up to 4 terms the ``SkylakeX`` ``ddot`` is the plain FMA chain
(checked for n = 2, 3, 4 on 3,000 random pairs each); longer ones it splits over vector lanes."""


def dot(x: Sequence[float], y: Sequence[float]) -> float:
    """The dot product of two short vectors as the chain ``fma(x[n-1], y[n-1], ... fma(x1, y1, x0 * y0))``.

    Parameters
    ----------
    x, y
        1 to :data:`MAX_LENGTH` floats each, the same number (tuples, lists, numpy arrays).

    Returns
    -------
    float
        The OpenBLAS ``SkylakeX`` kernel's ``ddot`` (what ``np.dot`` / a 1-D ``@`` gives there), bit
        for bit, on any machine. NaN and infinities propagate as in IEEE arithmetic (see
        :func:`fused_multiply_add`).

    Raises
    ------
    ValueError
        Lengths differ, are 0, or exceed :data:`MAX_LENGTH`.
    """
    xs = [float(v) for v in x]
    ys = [float(v) for v in y]
    if len(xs) != len(ys) or not 1 <= len(xs) <= MAX_LENGTH:
        raise ValueError(f"fixed_order.dot needs two vectors of equal length 1..{MAX_LENGTH}, got {len(xs)} and {len(ys)}")
    acc = xs[0] * ys[0]
    for a, b in zip(xs[1:], ys[1:]):
        acc = fused_multiply_add(a, b, acc)
    return acc


def norm(v: Sequence[float]) -> float:
    """The Euclidean length of a short vector, ``sqrt(dot(v, v))`` (``np.linalg.norm`` of a 1-D vector with ``SkylakeX``).

    Returns
    -------
    float
        ``>= 0``; ``0.0`` for the zero vector; NaN when a component is NaN; ``inf`` for an infinite
        component; components beyond about 1e154 overflow the square to ``inf`` (as numpy's does).
    """
    squared = dot(v, v)
    return math.sqrt(squared) if squared == squared else math.nan


def vector_matrix(v: Sequence[float], m) -> np.ndarray:
    """``v @ m`` for a 1-D ``v`` of length n <= :data:`MAX_LENGTH` and an (n, k) matrix, column by column with :func:`dot`.

    This is what the ``SkylakeX`` kernel gives for a C-ordered ``m`` (``Haswell`` sums without
    fusing); a product with a transposed (Fortran-ordered) matrix such as ``v @ m.T`` goes through
    another BLAS routine that both kernels compute alike, so it needs no replacement.

    Returns
    -------
    numpy.ndarray
        float64, shape (k,).
    """
    mat = np.asarray(m, dtype=np.float64)
    if mat.ndim != 2 or mat.shape[0] != len(v):
        raise ValueError(f"fixed_order.vector_matrix: a vector of length {len(v)} and a matrix of shape {mat.shape}")
    return np.array([dot(v, mat[:, j]) for j in range(mat.shape[1])], dtype=np.float64)


def matmul(a, b) -> np.ndarray | float:
    """``a @ b`` with the ``SkylakeX`` kernel's bits wherever the kernels disagree, else numpy's own product.

    The kernels were measured to disagree (``Haswell`` sums without fusing) on a 1-D vector times
    a 1-D vector, and a 1-D vector (or one row) times a C-ordered matrix; they agree on two or more
    float64 rows times a matrix and on a vector times a transposed matrix. So:

    - ``a`` 1-D and ``b`` 1-D: :func:`dot` (a float);
    - ``a`` 1-D or a single row, ``b`` 2-D and not Fortran-ordered: :func:`vector_matrix` (shape kept);
    - anything else: ``a @ b``.

    Parameters
    ----------
    a, b
        Array-likes as for ``@``; the vector side at most :data:`MAX_LENGTH` long where the fixed
        order is used. float64 results.

    Returns
    -------
    float or numpy.ndarray
        As ``a @ b``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.ndim == 1 and b.ndim == 1:
        return dot(a, b)
    single_row = a.ndim == 1 or (a.ndim == 2 and a.shape[0] == 1)
    fortran = b.ndim == 2 and b.strides[0] == b.itemsize and b.shape[0] > 1
    if single_row and b.ndim == 2 and not fortran:
        row = vector_matrix(a.reshape(-1), b)
        return row if a.ndim == 1 else row[None, :]
    return a @ b
