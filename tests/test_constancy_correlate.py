"""The banded 1-D correlation gives scipy.ndimage's bits (real scipy, no mocks): every kernel kind, axis,
dtype, edge and size the banded path takes, the fall-backs, and the filters of the methods that use it."""

from __future__ import annotations

import importlib

import numpy as np
import pytest
from scipy import ndimage

from ccnord_usd.constancy.methods._correlate import (
    convolve1d_nearest,
    correlate1d_nearest,
    kernel_symmetry,
)
from ccnord_usd.constancy.methods._derivatives import gder_kernel
from ccnord_usd.constancy.methods._grayness import derivative_kernels, derivative_magnitude

docc_module = importlib.import_module("ccnord_usd.constancy.methods.docc")

EPS = float(np.finfo(np.float64).eps)

KERNELS = {
    "gder0": gder_kernel(2.0, 0),  # symmetric, 13 taps
    "gder1": gder_kernel(2.0, 1),  # antisymmetric
    "gder2": gder_kernel(2.0, 2),
    "derivgauss": derivative_kernels(0.5)[0],  # antisymmetric, 5 taps
    "general": np.array([0.1, -0.3, 0.25, 0.7, 0.05]),
    "near_symmetric": np.array([0.25, 0.5, 0.25 + 0.5 * EPS]),  # scipy calls it symmetric (|diff| <= eps)
    "single": np.array([0.75]),
}


def _image(shape, dtype, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal(shape) * rng.choice([1e-3, 1.0, 1e3], size=shape)
    return a.astype(dtype)


def test_kernel_symmetry_follows_scipys_rule():
    assert kernel_symmetry(KERNELS["gder0"]) == 1
    assert kernel_symmetry(KERNELS["gder1"]) == -1
    assert kernel_symmetry(KERNELS["general"]) == 0
    assert kernel_symmetry(KERNELS["near_symmetric"]) == 1
    assert kernel_symmetry(np.array([0.25, 0.5, 0.25 + 4 * EPS])) == 0
    assert kernel_symmetry(np.array([1.0, 2.0])) == 0  # even: never (anti)symmetric
    assert kernel_symmetry(np.array([-0.5, 0.0, 0.5])) == -1


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("shape,axis", [((3, 40, 23), 1), ((3, 40, 23), 0), ((37, 29), 0), ((5, 7, 4, 3), 2),
                                        ((3, 40, 23), 2), ((37, 29), -1), ((5, 7, 4, 3), 3), ((301,), 0)])
def test_banded_equals_scipy_bit_for_bit(name, shape, axis):
    a = _image(shape, np.float64)
    k = KERNELS[name]
    got = correlate1d_nearest(a, k, axis, banded=True)
    want = ndimage.correlate1d(a, k, axis=axis, mode="nearest")
    assert got.dtype == want.dtype
    assert np.array_equal(got, want)


@pytest.mark.parametrize("length", [1, 2, 3, 6, 7, 13, 40])
def test_short_axes_replicate_the_edges(length):
    a = _image((length, 19), np.float64, seed=length)
    for k in (KERNELS["gder0"], KERNELS["gder1"], KERNELS["general"]):
        assert np.array_equal(correlate1d_nearest(a, k, 0, banded=True), ndimage.correlate1d(a, k, axis=0, mode="nearest"))
        lines = np.ascontiguousarray(a.T)  # the same lengths along the contiguous axis
        assert np.array_equal(correlate1d_nearest(lines, k, 1, banded=True), ndimage.correlate1d(lines, k, axis=1, mode="nearest"))


@pytest.mark.parametrize("in_dtype,out_dtype", [(np.float32, None), (np.float32, np.float64), (np.float64, np.float32),
                                                (np.float32, np.float32)])
@pytest.mark.parametrize("axis", [0, 1])
def test_dtypes_round_once_like_scipy(in_dtype, out_dtype, axis):
    a = _image((50, 31), in_dtype)
    k = KERNELS["gder2"]
    out = None if out_dtype is None else np.empty(a.shape, dtype=out_dtype)
    want = ndimage.correlate1d(a, k, axis=axis, mode="nearest", output=None if out is None else np.empty_like(out))
    got = correlate1d_nearest(a, k, axis, output=out, banded=True)
    assert out is None or got is out
    assert got.dtype == want.dtype
    assert np.array_equal(got, want)


def test_band_boundaries_do_not_matter(monkeypatch):
    """Bands of 1, 3 and many rows: the same values (each output row is computed alone)."""
    import ccnord_usd.constancy.methods._correlate as corr

    a = _image((3, 61, 17), np.float64)
    want = ndimage.correlate1d(a, KERNELS["gder1"], axis=1, mode="nearest")
    want_lines = ndimage.correlate1d(a, KERNELS["gder2"], axis=2, mode="nearest")
    for band_elements in (1, 3 * 17, 29 * 3, 10**6):
        monkeypatch.setattr(corr, "BAND_ELEMENTS", band_elements)
        assert np.array_equal(correlate1d_nearest(a, KERNELS["gder1"], 1, banded=True), want)
        assert np.array_equal(correlate1d_nearest(a, KERNELS["gder2"], 2, banded=True), want_lines)


def test_nan_and_inf_propagate_as_in_scipy():
    a = _image((30, 12), np.float64)
    a[4, 3], a[20, 7], a[29, 0] = np.nan, np.inf, -np.inf
    got = correlate1d_nearest(a, KERNELS["gder0"], 0, banded=True)
    want = ndimage.correlate1d(a, KERNELS["gder0"], axis=0, mode="nearest")
    assert np.array_equal(got, want, equal_nan=True)
    assert np.isnan(got).sum() == np.isnan(want).sum() > 0


def test_fallbacks_to_scipy_give_the_same_values():
    a = _image((40, 30), np.float64)
    k = KERNELS["gder1"]
    want = ndimage.correlate1d(a, k, axis=0, mode="nearest")
    assert np.array_equal(correlate1d_nearest(a, k, 0), want)  # small: scipy
    assert np.array_equal(correlate1d_nearest(np.asfortranarray(a), k, 0, banded=True), want)  # not C-contiguous
    inplace = a.copy()
    correlate1d_nearest(inplace, k, 0, output=inplace, banded=True)  # output overlaps the input: scipy's buffers
    assert np.array_equal(inplace, want)
    even = np.array([0.25, 0.75])
    assert np.array_equal(correlate1d_nearest(a, even, 0, banded=True), ndimage.correlate1d(a, even, axis=0, mode="nearest"))
    ints = (a * 100).astype(np.int32)
    assert np.array_equal(correlate1d_nearest(ints, k, 0, banded=True), ndimage.correlate1d(ints, k, axis=0, mode="nearest"))


def test_full_size_planes_take_the_banded_path_and_match():
    a = _image((3, 300, 400), np.float64)  # above MIN_BANDED_SIZE: the default path is banded
    for k in (KERNELS["gder0"], KERNELS["gder1"], KERNELS["gder2"]):
        for axis in (1, 2):
            assert np.array_equal(correlate1d_nearest(a, k, axis), ndimage.correlate1d(a, k, axis=axis, mode="nearest"))


def test_convolve_equals_scipy():
    a = _image((3, 45, 33), np.float64)
    for k in (KERNELS["derivgauss"], KERNELS["general"], derivative_kernels(0.5)[1], np.array([0.2, 0.3, 0.1, 0.4])):
        for axis in (0, 1):
            got = convolve1d_nearest(a, k, axis, banded=True)
            assert np.array_equal(got, ndimage.convolve1d(a, k, axis=axis, mode="nearest"))


def test_derivative_magnitude_is_scipys_four_convolutions():
    """DerivGauss.m's magnitude as the four scipy convolutions it was written with (before the bands)."""
    a = np.abs(_image((120, 90), np.float64)) + 0.01
    kd, kg = derivative_kernels(0.5)
    ax = ndimage.convolve1d(ndimage.convolve1d(a, kg, axis=0, mode="nearest"), kd, axis=1, mode="nearest")
    ay = ndimage.convolve1d(ndimage.convolve1d(a, kg, axis=1, mode="nearest"), kd, axis=0, mode="nearest")
    want = np.sqrt(ax * ax + ay * ay)
    got = derivative_magnitude(a)
    assert np.array_equal(got, want)
    big = np.abs(_image((300, 400), np.float64)) + 0.01  # the banded path by default
    ax = ndimage.convolve1d(ndimage.convolve1d(big, kg, axis=0, mode="nearest"), kd, axis=1, mode="nearest")
    ay = ndimage.convolve1d(ndimage.convolve1d(big, kg, axis=1, mode="nearest"), kd, axis=0, mode="nearest")
    assert np.array_equal(derivative_magnitude(big, squared=True), ax * ax + ay * ay)


@pytest.mark.parametrize("sigma", [1.0, 2.0 * np.sqrt(2.0), 0.4])
def test_docc_smoothing_is_scipys_gaussian_filter(sigma):
    a = np.abs(_image((260, 310), np.float32))
    w = docc_module._gaussian_weights(float(sigma))
    assert w is not None and w.size == 2 * int(3.0 * sigma + 0.5) + 1 and kernel_symmetry(w) == 1
    got = docc_module._smooth(a, sigma)
    want = ndimage.gaussian_filter(a, sigma, mode="nearest", truncate=3.0)
    assert got.dtype == np.float32
    assert np.array_equal(got, want)
