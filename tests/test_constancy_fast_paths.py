"""The benchmark-cost rewrites of the methods' internals give the former code's values bit for bit
(issue 9 item 5): each fast path against the straightforward numpy expression it replaced."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from ccnord_usd.constancy.methods.msgp import candidate_indices, column_major_candidates

wge_module = importlib.import_module("ccnord_usd.constancy.methods.weighted_gray_edge")


@pytest.mark.parametrize("shape", [(1, 1), (1, 9), (9, 1), (37, 53), (120, 80)])
@pytest.mark.parametrize("k", [1, 3, 50, 10**6])
@pytest.mark.parametrize("ties", [False, True])
def test_column_major_candidates_are_candidate_indices_of_the_transposed_map(shape, k, ties):
    rng = np.random.default_rng(shape[0] * 1000 + shape[1] + k)
    values = rng.random(shape)
    if ties:  # many pixels at the threshold, as masked pixels at the map's maximum give
        values = np.round(values * 4) / 4
    h, w = shape
    cm = candidate_indices(values.ravel(order="F"), k)  # column-major indices, as the reference orders them
    want = (cm % h) * w + cm // h  # the same pixels as row-major flat indices
    got = column_major_candidates(values, k)
    np.testing.assert_array_equal(got, want)
    assert np.array_equal(values.ravel()[got], values.ravel(order="F")[cm])


def test_column_major_candidates_with_nan_ignore_it_like_the_former_code():
    values = np.arange(24.0).reshape(4, 6)
    values[1, 2] = np.nan
    cm = candidate_indices(values.ravel(order="F"), 5)
    np.testing.assert_array_equal(column_major_candidates(values, 5), (cm % 4) * 6 + cm // 4)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_pixel_major_take_is_the_mask_index_with_its_layout(dtype):
    rng = np.random.default_rng(3)
    a = rng.standard_normal((3, 5000)).astype(dtype)
    mask = rng.random(5000) > 0.3
    want = a[:, mask]
    got = wge_module._pixel_major_take(a, np.flatnonzero(mask))
    assert got.dtype == want.dtype and got.shape == want.shape and got.strides == want.strides
    assert np.array_equal(got, want)


def _power_by_squaring(x: np.ndarray, n: int) -> np.ndarray:
    """The multiplications integer_power has always made, in order: result *= base at each set bit."""
    result, base = None, x.copy()
    while n:
        if n & 1:
            result = base.copy() if result is None else result * base
        n >>= 1
        if n:
            base = base * base
    return result


@pytest.mark.parametrize("p", range(1, 33))
@pytest.mark.parametrize("overwrite", [False, True])
def test_integer_power_makes_the_same_multiplications_without_a_copy(p, overwrite):
    from ccnord_usd.constancy._image import integer_power

    x = np.random.default_rng(p).uniform(0.0, 1.5, 4099) ** 3  # wide range: rounding differs by order
    want = _power_by_squaring(x, p)
    y = x.copy()
    got = integer_power(y, float(p), overwrite=overwrite)
    assert np.array_equal(got, want)
    if not overwrite:
        assert np.array_equal(y, x) and not np.shares_memory(got, y)


def _former_minkowski(v: np.ndarray, p: float) -> float:
    """minkowski_mean as it was written before the chunks: scale by 1/max, power, mean."""
    m = float(v.max())
    if not m > 0.0:
        return 0.0
    if np.isinf(p):
        return m
    factor = 1.0 / m if v.dtype == np.float64 else np.float32(1.0 / m)
    scaled = v * factor
    powered = _power_by_squaring(scaled, int(p)) if float(p).is_integer() and 1 <= p <= 32 else np.power(scaled, p)
    return m * float(np.mean(powered, dtype=np.float64)) ** (1.0 / p)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("p", [1.0, 2.0, 5.0, 6.0, 2.5, np.inf])
@pytest.mark.parametrize("chunk", [7, 16384])
def test_minkowski_mean_in_chunks_is_the_former_expression(monkeypatch, dtype, p, chunk):
    import ccnord_usd.constancy._image as I

    monkeypatch.setattr(I, "MINKOWSKI_CHUNK", chunk)
    v = (np.random.default_rng(11).uniform(0.0, 3.0, 10007) ** 4).astype(dtype)
    want = _former_minkowski(v, p)
    for overwrite in (False, True):
        w = v.copy()
        assert I.minkowski_mean(w, p, overwrite=overwrite) == want
        assert overwrite or np.array_equal(w, v)
    assert I.minkowski_mean(np.zeros(5, dtype), p) == 0.0
    assert I.minkowski_mean_given_max(v, float("nan"), p) == 0.0


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("band_rows", [1, 7, 16, 1000])
@pytest.mark.parametrize("p", [5.0, 2.5, np.inf])
def test_edge_minkowski_in_bands_is_minkowski_of_the_whole_strength(monkeypatch, order, band_rows, p):
    general = importlib.import_module("ccnord_usd.constancy.methods.general")
    from ccnord_usd.constancy._image import minkowski_mean

    monkeypatch.setattr(general, "EDGE_BAND_ROWS", band_rows)
    rng = np.random.default_rng(order * 100 + band_rows)
    terms = tuple(rng.standard_normal((45, 31)) * 10.0 ** rng.uniform(-3, 3) for _ in range(order + 1))
    border = np.zeros((45, 31), dtype=bool)
    border[3:-3, 3:-3] = True
    single = np.zeros((45, 31), dtype=bool)
    single[44, 30] = True
    for keep in (np.ones((45, 31), dtype=bool), border, rng.random((45, 31)) > 0.4, single):
        strength = general.edge_strength(terms)
        want = minkowski_mean(strength.ravel() if keep.all() else strength[keep], p)
        assert general._edge_minkowski(terms, keep, bool(keep.all()), p) == want
