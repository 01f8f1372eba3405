"""Palette decomposition of albedos (issue 15): exactness, non-negativity, sums, extremes, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab
from ccnord_usd.spectral.cameras import builtin_camera
from ccnord_usd.spectral.decompose import MAX_ENTRIES, decompose_albedo, palette_hull
from ccnord_usd.spectral.lights import measured_spd
from ccnord_usd.spectral.reflectances import load_palette_spectra
from ccnord_usd.spectral.relight import palette_responses, relight_palette


@pytest.fixture(scope="module")
def palette():
    return load_palette_spectra()


def _mixes(palette, n: int, seed: int) -> np.ndarray:
    """Darkened random mixes of 3 palette colours: inside the hull of black + palette by construction."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(palette.names), (n, 3))
    w = rng.dirichlet(np.ones(3), n) * rng.uniform(0.0, 1.0, (n, 1))
    return np.einsum("nk,nkc->nc", w, palette.rgb[idx])


def _check_valid(dec) -> None:
    assert dec.indices.shape[-1] == MAX_ENTRIES and dec.weights.shape == dec.indices.shape
    assert dec.indices.dtype == np.int32 and dec.weights.dtype == np.float64
    assert np.all(dec.weights >= 0.0)
    assert np.all(dec.weights.sum(axis=-1) <= 1.0)


def test_inside_the_hull_is_reconstructed_exactly(palette):
    x = _mixes(palette, 20000, 1).reshape(100, 200, 3)
    dec = decompose_albedo(x)
    _check_valid(dec)
    assert not dec.outside.any() and np.all(dec.distance == 0.0)
    err = np.abs(dec.reconstruct(palette.rgb) - x).max()
    assert err < 1e-10, err
    assert dec.indices.shape == (100, 200, 4)
    assert int(dec.indices.min()) >= 0 and int(dec.indices.max()) < len(palette.names)


def test_palette_colours_and_float32_input(palette):
    """Each palette colour itself (a vertex), and the float32 albedo a pass file holds."""
    dec = decompose_albedo(palette.rgb)
    _check_valid(dec)
    assert np.abs(dec.reconstruct(palette.rgb) - palette.rgb).max() < 1e-10
    x32 = _mixes(palette, 3000, 2).astype(np.float32)
    dec32 = decompose_albedo(x32)
    assert np.abs(dec32.reconstruct(palette.rgb) - x32.astype(np.float64)).max() < 1e-10


def test_black_gets_no_weight_and_mixes_stay_below_one(palette):
    x = np.zeros((4, 5, 3))
    x[0, 0] = palette.rgb[7] * 1e-6  # nearly black: a tiny mix, not zero
    dec = decompose_albedo(x)
    assert np.all(dec.weights[1:] == 0.0) and np.all(dec.weights[0, 1:] == 0.0)
    assert 0.0 < dec.weights[0, 0].sum() < 1e-3  # mostly black (no weight): the darkest palette colours are ~1e-4
    assert np.abs(dec.reconstruct(palette.rgb)[0, 0] - x[0, 0]).max() < 1e-15
    spectra = palette.spectra
    mixed = np.einsum("...k,...kl->...l", dec.weights, spectra[dec.indices])
    assert mixed.max() <= 1.0


def test_outside_points_go_to_the_nearest_hull_point(palette):
    hull = palette_hull()
    chull = ConvexHull(hull.points)
    rng = np.random.default_rng(3)
    x = np.vstack([[1.3, 1.3, 1.3], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-0.1, 0.2, 0.3], [0.5, -0.05, 0.5],
                   rng.uniform(-0.2, 1.2, (300, 3))])
    inside_truth = np.all(chull.equations[:, :3] @ x.T + chull.equations[:, 3:4] <= 1e-12, axis=0)
    dec = decompose_albedo(x)
    _check_valid(dec)
    assert np.array_equal(dec.outside, ~inside_truth)
    assert dec.outside[:5].all()
    rec = dec.reconstruct(palette.rgb)
    out = np.flatnonzero(dec.outside)
    # the point decomposed is as far as reported, lies on the hull, and no hull point is nearer
    assert np.allclose(np.linalg.norm(rec[out] - x[out], axis=1), dec.distance[out], atol=1e-12)
    assert np.all(chull.equations[:, :3] @ rec[out].T + chull.equations[:, 3:4] <= 1e-9)
    tri = hull.points[hull.hull_triangles]  # (F, 3, 3)
    bary = rng.dirichlet(np.ones(3), 400)
    samples = np.einsum("sk,fkc->fsc", bary, tri).reshape(-1, 3)  # points all over the hull's surface
    samples = np.vstack([samples, tri.reshape(-1, 3)])
    nearest = np.sqrt(((x[out, None, :] - samples[None]) ** 2).sum(-1)).min(axis=1)
    assert np.all(dec.distance[out] <= nearest + 1e-12)
    s = dec.summary()
    assert s["outside"] == out.size and s["max_distance"] == pytest.approx(dec.distance.max())
    assert np.all(dec.distance[~dec.outside] == 0.0)


def test_nan_is_refused_and_shapes_are_checked():
    with pytest.raises(ValueError, match="NaN or infinite"):
        decompose_albedo(np.array([[0.2, np.nan, 0.1], [0.1, 0.1, 0.1]]))
    with pytest.raises(ValueError, match="infinite"):
        decompose_albedo(np.array([[np.inf, 0.1, 0.1]]))
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        decompose_albedo(np.zeros((4, 2)))


def test_deterministic_and_independent_of_order(palette):
    x = np.vstack([_mixes(palette, 5000, 4), np.random.default_rng(5).uniform(-0.1, 1.1, (200, 3))])
    a = decompose_albedo(x)
    b = decompose_albedo(x.copy())
    assert a.indices.tobytes() == b.indices.tobytes() and a.weights.tobytes() == b.weights.tobytes()
    perm = np.random.default_rng(6).permutation(x.shape[0])
    c = decompose_albedo(x[perm])
    assert np.array_equal(c.indices, a.indices[perm]) and np.array_equal(c.weights, a.weights[perm])


def test_spectral_relight_of_the_decomposition_reproduces_the_albedo(palette):
    """Under D65 through the observer in linear Rec.709, the mixed spectra give back the albedo (CIEDE2000)."""
    x = _mixes(palette, 8000, 7).reshape(80, 100, 3)
    dec = decompose_albedo(x)
    cam = builtin_camera("cie1931-rec709")
    resp = palette_responses(cam.sensitivities, measured_spd("D65").values, palette.spectra)
    rgb = relight_palette(np.ones((80, 100), dtype=np.float32), dec.indices, dec.weights, resp)
    lit = x.sum(axis=-1) > 0.03  # CIEDE2000 of near-black pixels is dominated by the float32 output
    de = delta_e_ciede2000(linear_rec709_to_lab(rgb.astype(np.float64)[lit]), linear_rec709_to_lab(x[lit]))
    assert de.mean() < 0.1 and de.max() < 1.0, (de.mean(), de.max())
    # and a camera sees the same mix of the same spectra: its raw image is the weighted palette responses
    nikon = palette_responses(builtin_camera("nikon-5100").sensitivities, measured_spd("A").values, palette.spectra)
    raw = relight_palette(np.ones((80, 100)), dec.indices, dec.weights, nikon)
    want = np.einsum("hwk,hwkc->hwc", dec.weights, nikon.responses[dec.indices])
    assert np.allclose(raw, want, rtol=1e-6, atol=1e-7)
