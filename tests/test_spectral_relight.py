"""relight_palette (the sparse product) against the definition summed term by term in float64, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.rng import rng_for
from ccnord_usd.spectral import cameras, lights
from ccnord_usd.spectral.reflectances import load_palette_spectra
from ccnord_usd.spectral.relight import PaletteResponses, palette_responses, relight_palette


def _by_definition(shading, idx, w, table):
    """``sum_k table[idx_k] * (w_k * shading)`` in float64, k = 0 .. K-1 in order, one pixel at a time."""
    h, wd, k = idx.shape
    out = np.empty((h, wd, 3), dtype=np.float32)
    for y in range(h):
        for x in range(wd):
            acc = np.zeros(3)
            for j in range(k):
                acc = acc + table[idx[y, x, j]] * (np.float64(w[y, x, j]) * np.float64(shading[y, x]))
            out[y, x] = acc
    return out


def _responses(table: np.ndarray) -> PaletteResponses:
    return PaletteResponses(responses=table, white=np.ones(3))


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_bits_equal_the_ordered_sum_with_negative_responses(k):
    rng = rng_for(15, k, "test-relight-bits")
    table = rng.normal(0.0, 1.0, (50, 3))  # negative entries: cancellation, like the cie1931-rec709 observer
    idx = rng.integers(0, 50, (9, 11, k)).astype(np.int32)
    w = rng.random((9, 11, k))
    w[rng.random((9, 11, k)) < 0.2] = 0.0
    shading = rng.random((9, 11)).astype(np.float32)
    got = relight_palette(shading, idx, w, _responses(table))
    want = _by_definition(shading, idx, w, table)
    assert got.dtype == np.float32 and got.shape == (9, 11, 3)
    assert np.array_equal(got, want)


def test_index_dtypes_and_2d_input_give_the_same_image():
    ps = load_palette_spectra()
    nikon = cameras.load_camera("nikon-5100")
    resp = palette_responses(nikon.sensitivities, lights.measured_spd("FL11").values, ps.spectra)
    rng = rng_for(15, 0, "test-relight-dtypes")
    idx = rng.integers(0, len(ps.names), (7, 5))
    w = rng.random((7, 5)).astype(np.float32)
    shading = rng.random((7, 5, 1))
    ref = relight_palette(shading, idx.astype(np.int64)[..., None], w[..., None], resp)
    for dt in (np.int32, np.uint16, np.int64):
        assert np.array_equal(relight_palette(shading, idx.astype(dt), w, resp), ref)
    assert np.array_equal(ref, _by_definition(shading[..., 0], idx[..., None], w[..., None], resp.responses))
    assert ref.min() >= 0 and ref.max() > 0


def test_black_nan_and_duplicate_entries():
    table = np.array([[0.5, 0.25, 2.0], [1.0, -1.0, 0.125]])
    shading = np.array([[0.0, np.nan, 1.0]])
    idx = np.array([[[0, 1], [0, 1], [1, 1]]])
    w = np.array([[[0.5, 0.5], [0.5, 0.5], [0.25, 0.5]]])
    got = relight_palette(shading, idx, w, _responses(table))
    assert np.array_equal(got[0, 0], np.zeros(3))
    assert np.isnan(got[0, 1]).all()
    assert np.array_equal(got[0, 2], (0.75 * table[1]).astype(np.float32))  # the same entry twice adds up
    with pytest.raises(ValueError, match="palette index"):
        relight_palette(shading, idx + 1, w, _responses(table))
