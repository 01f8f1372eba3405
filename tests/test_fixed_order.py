"""fixed_order: dot products with one rounding order, whatever BLAS kernel the CPU gets.

The reference for the fused chain is exact rational arithmetic; the FMA-ness is checked on inputs
where fusing changes the result, so a plain ``x0*y0 + x1*y1 + x2*y2`` (the Haswell kernel's order)
fails these tests.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ccnord_usd import fixed_order

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)


def _exact_chain(x, y) -> float:
    acc = x[0] * y[0]
    for a, b in zip(x[1:], y[1:]):
        acc = float(Fraction(a) * Fraction(b) + Fraction(acc))
    return acc


@settings(max_examples=300, deadline=None)
@given(st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=3, max_size=3))
def test_dot_is_the_once_rounded_fma_chain(x, y) -> None:
    assert fixed_order.dot(x, y) == _exact_chain(x, y)


def test_fma_rounds_once_where_separate_roundings_differ() -> None:
    # (1 + 2^-30)^2 - (1 + 2^-29) = 2^-60 exactly; the product rounded first loses it.
    a = 1.0 + 2.0 ** -30
    assert fixed_order.fused_multiply_add(a, a, -(1.0 + 2.0 ** -29)) == 2.0 ** -60
    assert a * a - (1.0 + 2.0 ** -29) == 0.0


def test_dot_differs_from_the_unfused_sum_on_random_vectors() -> None:
    rng = np.random.default_rng(5)
    x, y = rng.normal(size=(2000, 3)), rng.normal(size=(2000, 3))
    fused = np.array([fixed_order.dot(a, b) for a, b in zip(x, y)])
    unfused = (x[:, 0] * y[:, 0] + x[:, 1] * y[:, 1]) + x[:, 2] * y[:, 2]
    assert 0.1 < float(np.mean(fused != unfused)) < 0.6
    assert np.allclose(fused, unfused, rtol=1e-14, atol=1e-15)


def test_extremes_and_signed_zero() -> None:
    fma = fixed_order.fused_multiply_add
    assert math.isnan(fma(math.nan, 1.0, 0.0))
    assert fma(math.inf, 2.0, 1.0) == math.inf
    assert math.isnan(fma(math.inf, 0.0, 1.0))
    assert math.copysign(1.0, fma(-0.0, 1.0, -0.0)) == -1.0
    assert math.copysign(1.0, fma(1.0, 1.0, -1.0)) == 1.0  # an exact zero of nonzero terms is +0
    assert fma(1e308, 10.0, -1e308) == math.inf  # overflowing exact result: the unfused value
    assert fixed_order.norm((0.0, 0.0, 0.0)) == 0.0
    assert math.isnan(fixed_order.norm((math.nan, 1.0, 0.0)))
    assert fixed_order.norm((math.inf, 1.0, 0.0)) == math.inf
    assert fixed_order.norm((3.0, 4.0)) == 5.0


def test_lengths_are_checked() -> None:
    with pytest.raises(ValueError, match="equal length"):
        fixed_order.dot((1.0, 2.0), (1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="equal length"):
        fixed_order.dot([1.0] * 5, [1.0] * 5)
    with pytest.raises(ValueError, match="shape"):
        fixed_order.vector_matrix((1.0, 2.0, 3.0), np.eye(2))


def test_matmul_routes_each_shape() -> None:
    rng = np.random.default_rng(6)
    v, m = rng.normal(size=3), rng.normal(size=(3, 3))
    assert fixed_order.matmul(v, v) == fixed_order.dot(v, v)
    row = fixed_order.matmul(v, m)
    assert row.shape == (3,) and all(row[j] == fixed_order.dot(v, m[:, j]) for j in range(3))
    assert fixed_order.matmul(v[None, :], m).shape == (1, 3)
    assert np.array_equal(fixed_order.matmul(v[None, :], m)[0], row)
    # strided C rows (a 4x4 transform's 3x3 block) take the fixed order too
    t = rng.normal(size=(4, 4))
    assert np.array_equal(fixed_order.matmul(v, t[:3, :3]), fixed_order.vector_matrix(v, np.ascontiguousarray(t[:3, :3])))
    # a transposed matrix and two or more rows go to numpy (both kernels agree there)
    assert np.array_equal(fixed_order.matmul(v, m.T), v @ m.T)
    x = rng.normal(size=(5, 3))
    assert np.array_equal(fixed_order.matmul(x, m), x @ m)


def test_the_blas_in_this_process_agrees_with_dot_where_it_uses_skylakex() -> None:
    """Where this process's OpenBLAS runs the SkylakeX kernel, ``np.dot`` of 3-vectors is :func:`dot`
    (the emulation is of the right kernel); elsewhere the test says which kernel it found."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    kernels = {i.get("architecture") for i in threadpoolctl.threadpool_info() if i.get("internal_api") == "openblas"}
    if kernels != {"SkylakeX"}:
        pytest.skip(f"OpenBLAS kernel here: {sorted(map(str, kernels))}; the emulated one is SkylakeX")
    rng = np.random.default_rng(7)
    x, y = rng.normal(size=(500, 3)), rng.normal(size=(500, 3))
    assert all(float(np.dot(a, b)) == fixed_order.dot(a, b) for a, b in zip(x, y))
