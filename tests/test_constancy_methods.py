"""Known answers for Gray World, Shades of Gray and Gray-Edge; each method on a scene satisfying its assumption."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
from scipy import ndimage

from ccnord_usd.constancy import methods as M
from ccnord_usd.constancy.methods.lsrs import lsrs
from ccnord_usd.rng import rng_for
from tests.test_constancy_scenes import (
    LIGHT,
    LIGHT_UNIT,
    angle_deg,
    mondrian,
    specular_scene,
    textured_gray_and_flat_colour,
    under,
)


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _interior(a, b):
    return a[b:-b, b:-b]


def test_gray_world_is_the_interior_channel_mean():
    img = under(LIGHT, mondrian())
    expected = _interior(img.astype(float), 1).reshape(-1, 3).mean(axis=0)
    np.testing.assert_allclose(M.gray_world(img), _unit(expected), atol=1e-12)


def test_gray_world_recovers_light_when_the_average_is_gray():
    refl = mondrian(purpose="gw")
    refl /= _interior(refl, 1).reshape(-1, 3).mean(axis=0)  # interior average exactly gray
    img = (refl * 0.3) * LIGHT
    np.testing.assert_allclose(M.gray_world(img), LIGHT_UNIT, atol=1e-12)


@pytest.mark.parametrize("p", [2.0, 5.0, 8.5])
def test_shades_of_gray_is_the_minkowski_norm(p):
    img = under(LIGHT, mondrian()).astype(float)
    x = _interior(img, 1).reshape(-1, 3)
    expected = (x**p).mean(axis=0) ** (1 / p)
    np.testing.assert_allclose(M.shades_of_gray(img, p=p), _unit(expected), atol=1e-12)


def test_shades_of_gray_limits():
    img = under(LIGHT, mondrian())
    np.testing.assert_allclose(M.shades_of_gray(img, p=1.0), M.gray_world(img), atol=1e-15)
    white_patch = _unit(_interior(img.astype(float), 1).reshape(-1, 3).max(axis=0))
    np.testing.assert_allclose(M.shades_of_gray(img, p=np.inf), white_patch, atol=1e-12)
    assert angle_deg(M.shades_of_gray(img, p=2000.0), white_patch) < 0.5


def _gder(sigma, order):
    """gDer's 1-D kernels written out from their definition (support 3 sigma, normalised moments)."""
    r = int(np.floor(3 * sigma + 0.5))
    x = np.arange(-r, r + 1.0)
    g = np.exp(-(x**2) / (2 * sigma**2))
    if order == 0:
        return g / g.sum()
    if order == 1:
        k = -x * g
        return k / np.sum(x * k)
    k = (x**2 / sigma**4 - 1 / sigma**2) * g
    k = k - k.mean()
    return k / np.sum(0.5 * x**2 * k)


def _correlate(ch, kx, ky):
    """2-D correlation with the separable kernel ky (rows) x kx (columns), edges replicated: shifted sums."""
    r = len(kx) // 2
    p = np.pad(np.asarray(ch, float), r, mode="edge")
    h, w = ch.shape
    out = np.zeros((h, w))
    for i, a in enumerate(ky):
        for j, b in enumerate(kx):
            out += a * b * p[i : i + h, j : j + w]
    return out


def _edges(img, order, sigma=2.0):
    k0, k1, k2 = (_gder(sigma, o) for o in (0, 1, 2))
    out = []
    for c in range(3):
        ch = img[..., c].astype(float)
        if order == 1:
            out.append(np.hypot(_correlate(ch, k1, k0), _correlate(ch, k0, k1)))
        else:
            lxx, lyy, lxy = _correlate(ch, k2, k0), _correlate(ch, k0, k2), _correlate(ch, k1, k1)
            out.append(np.sqrt(lxx**2 + 4 * lxy**2 + lyy**2))
    return np.stack(out, axis=-1)


@pytest.mark.parametrize("sigma", [0.5, 1.0, 2.0, 2.6])
def test_derivative_kernels_are_normalised_as_gder(sigma):
    from ccnord_usd.constancy.methods._derivatives import gder_kernel, kernel_radius

    r = kernel_radius(sigma)
    assert r == int(np.floor(3 * sigma + 0.5))
    x = np.arange(-r, r + 1.0)
    k0, k1, k2 = (gder_kernel(sigma, o) for o in (0, 1, 2))
    assert k0.shape == k1.shape == k2.shape == (2 * r + 1,)
    assert abs(k0.sum() - 1) < 1e-14
    assert abs(np.sum(x * k1) - 1) < 1e-14 and abs(k1.sum()) < 1e-14  # a unit ramp gives exactly 1
    assert abs(k2.sum()) < 1e-14  # zero mean: a constant gives 0 (scipy's order-2 kernel does not)
    assert abs(np.sum(0.5 * x**2 * k2) - 1) < 1e-14  # x^2 / 2 gives exactly 1
    for o, k in enumerate((k0, k1, k2)):
        np.testing.assert_allclose(k, _gder(sigma, o), rtol=1e-12, atol=1e-16)


def test_derivatives_exact_on_polynomials():
    from ccnord_usd.constancy.methods._derivatives import gaussian_derivative

    yy, xx = np.mgrid[0:40, 0:50].astype(float)
    inner = (slice(8, -8), slice(8, -8))
    ramp = 3.0 * xx - 2.0 * yy
    np.testing.assert_allclose(gaussian_derivative(ramp, 2.0, 1, 0)[inner], 3.0, atol=1e-12)
    np.testing.assert_allclose(gaussian_derivative(ramp, 2.0, 0, 1)[inner], -2.0, atol=1e-12)
    para = 0.5 * (xx - 20) ** 2 + 7.0
    np.testing.assert_allclose(gaussian_derivative(para, 2.0, 2, 0)[inner], 1.0, atol=1e-10)
    np.testing.assert_allclose(gaussian_derivative(np.full((20, 30), 5.0), 2.0, 2, 0), 0.0, atol=1e-13)
    np.testing.assert_allclose(gaussian_derivative(xx * yy, 2.0, 1, 1)[inner], 1.0, atol=1e-10)


def test_gray_edge_2_ignores_a_constant_offset():
    # Zero-mean kernels: adding a constant colour to every pixel changes no 2nd-order edge.
    img = under(LIGHT, mondrian(purpose="offset")).astype(np.float64) * 0.5
    shifted = img + np.array([0.2, 0.05, 0.1])
    assert angle_deg(M.gray_edge_2(shifted), M.gray_edge_2(img)) < 1e-4


@pytest.mark.parametrize("order, fn", [(1, M.gray_edge_1), (2, M.gray_edge_2)])
def test_gray_edge_is_the_minkowski_norm_of_derivatives(order, fn):
    img = under(LIGHT, mondrian())
    e = _interior(_edges(img, order), 3).reshape(-1, 3)
    expected = (e**5).mean(axis=0) ** (1 / 5)
    np.testing.assert_allclose(fn(img), _unit(expected), atol=1e-6)  # derivatives in float32


@pytest.mark.parametrize("order, fn", [(1, M.gray_edge_1), (2, M.gray_edge_2)])
def test_gray_edge_recovers_light_when_edges_average_gray(order, fn):
    refl = mondrian(purpose="ge")
    e = _interior(_edges(refl, order), 3).reshape(-1, 3)
    refl = refl / ((e**5).mean(axis=0) ** (1 / 5))  # channel scaling scales derivatives linearly
    refl *= 0.8 / refl.max()
    assert angle_deg(fn(refl * LIGHT), LIGHT) < 1e-4  # derivatives are computed in float32


def test_gray_edge_ignores_a_uniform_colour_cast_offset_free_scene():
    # Edges of a gray Mondrian under any light point at the light.
    img = under(LIGHT, mondrian(gray=True))
    for fn in (M.gray_edge_1, M.gray_edge_2, M.weighted_gray_edge):
        assert angle_deg(fn(img), LIGHT) < 1e-4


def test_weighted_gray_edge_finds_light_from_specular_edges():
    refl = specular_scene()
    img = under(LIGHT, refl)
    wge = M.weighted_gray_edge(img)
    assert angle_deg(wge, LIGHT) < 1.0
    # ... and does at least as well as unweighted Gray-Edge on this scene.
    assert angle_deg(wge, LIGHT) <= angle_deg(M.gray_edge_1(img), LIGHT) + 1e-9


def test_pca_recovers_light_when_extreme_pixels_are_gray():
    refl = mondrian(gray=True, purpose="pca")
    g = np.random.default_rng(5)
    # coloured patches of middle brightness (never among the top or bottom 3.5 %)
    colour = g.uniform(0.3, 0.6, (20, 3))
    for i, c in enumerate(colour):
        y, x = 12 * (i // 5), 24 * (i % 5)
        refl[y : y + 6, x : x + 6] = c * (0.45 / c.mean())
    refl[:4, :] = 0.9  # a bright gray strip and a dark one
    refl[-4:, :] = 0.05
    assert angle_deg(M.pca(under(LIGHT, refl)), LIGHT) < 1e-4


def test_lsrs_exact_when_every_block_has_a_white_pixel():
    refl = mondrian(100, 130, 10, purpose="lsrs")
    refl[::25, ::25] = 1.0  # a white reference pixel in every 25 x 25 block
    img = refl * LIGHT * 0.7
    assert angle_deg(lsrs(img, patch_size=25), LIGHT) < 1e-10


@pytest.mark.parametrize("order, fn", [(1, M.gray_edge_1), (2, M.gray_edge_2)])
def test_saturation_mask_is_tested_on_the_input_values(order, fn):
    # HDR image (peak 1.7): pixels whose max channel is >= 1.0 in the input are removed, 3x3 dilated,
    # including those at exactly 1.0 (the test must not depend on any internal rescaling).
    img = under(LIGHT, mondrian(purpose="sat-hdr")) * np.float32(1.7)
    img[30:40, 50:70] = np.float32(1.0)
    img[31:39, 51:69, 1:] = np.float32(0.5)  # max channel exactly 1.0
    sat = ndimage.binary_dilation(img.max(axis=2) >= 1.0, np.ones((3, 3), bool))
    keep = ~sat
    keep[:3], keep[-3:], keep[:, :3], keep[:, -3:] = False, False, False, False
    e = _edges(img, order)[keep]
    np.testing.assert_allclose(fn(img), _unit((e**5).mean(axis=0) ** 0.2), atol=1e-6)
    inner = np.zeros(img.shape[:2], bool)
    inner[1:-1, 1:-1] = True
    np.testing.assert_allclose(M.gray_world(img), _unit(img[inner & ~sat].astype(float).mean(axis=0)), atol=1e-12)


def _noisy_scene(purpose="noisy"):
    img = under(LIGHT, mondrian(72, 90, 9, purpose=purpose)).astype(np.float64)
    img[20:45, 10:50] = 0.0  # a black region: noise makes about half of it negative
    return img + rng_for(0, 0, "tests:" + purpose).normal(0, 0.01, img.shape)


def test_negative_pixels_policy_gray_world_and_shades_of_gray_use_abs():
    img = _noisy_scene()
    assert (img < 0).mean() > 0.05
    x = np.abs(_interior(img, 1)).reshape(-1, 3)
    np.testing.assert_allclose(M.gray_world(img), _unit(x.mean(axis=0)), atol=1e-12)
    np.testing.assert_allclose(M.shades_of_gray(img), _unit((x**5).mean(axis=0) ** 0.2), atol=1e-12)
    assert angle_deg(M.gray_world(img), M.gray_world(np.maximum(img, 0))) > 0.05  # not clipped to 0


@pytest.mark.parametrize("order, fn", [(1, M.gray_edge_1), (2, M.gray_edge_2)])
def test_negative_pixels_policy_gray_edge_filters_the_signed_image(order, fn):
    img = _noisy_scene("noisy-ge")
    e = _interior(_edges(img, order), 3).reshape(-1, 3)
    np.testing.assert_allclose(fn(img), _unit((e**5).mean(axis=0) ** 0.2), atol=1e-6)
    assert angle_deg(fn(img), fn(np.abs(img))) > 0.01  # |I| before the filter would differ


def _pca_reference(img, percent=3.5):
    """illuminantEstimator.m's rule, spelled out: column-major pixels, stable full sort, abs eigenvector."""
    data = np.transpose(img, (1, 0, 2)).reshape(-1, 3).astype(float)  # MATLAB's reshape(img, [], 3)
    n = len(data)
    l = data.mean(axis=0)
    l /= np.linalg.norm(l)
    order = np.argsort(data @ l, kind="stable")
    dark = order[: int(np.ceil(n * percent / 100))]
    bright = order[int(np.floor(n * (100 - percent) / 100)) - 1 :]
    sel = data[np.concatenate([dark, bright])]
    vals, vecs = np.linalg.eigh(sel.T @ sel)
    return _unit(np.abs(vecs[:, np.argmax(vals)]))


def test_pca_selection_counts_follow_the_reference():
    from ccnord_usd.constancy.methods.pca import selection_counts

    assert selection_counts(1000, 3.5) == (35, 964)  # 35 dark; ranks 965..1000 (36) bright
    assert selection_counts(2000, 3.5) == (70, 1929)  # an integer n p / 100 still gives one more bright pixel


def test_pca_ranks_every_pixel_black_ones_included():
    refl = mondrian(60, 80, 10, purpose="pca-black")
    refl[10:40, 5:60] = 0.0  # a third of the pixels black: all of them rank at the dark end
    img = under(LIGHT, refl)
    ref = _pca_reference(img)
    assert angle_deg(M.pca(img), ref) < 1e-9
    lit = img[img.max(axis=2) > 0][None]  # dropping the black pixels first changes the estimate
    assert angle_deg(_pca_reference(lit), ref) > 0.1


def test_pca_ties_and_negative_pixels_as_the_reference():
    img = np.round(under(LIGHT, mondrian(50, 70, 7, purpose="pca-ties")) * 8) / 8  # few values: ties everywhere
    img[:, :12] = 1.0  # saturated pixels are ranked too
    assert angle_deg(M.pca(img), _pca_reference(img)) < 1e-9
    noisy = _noisy_scene("pca-noise")
    assert angle_deg(M.pca(noisy), _pca_reference(noisy)) < 1e-9  # signed pixels, as the reference


def _lsrs_reference(img, size):
    """spatial_adaption_edge.m + demo, spelled out: odd size, blocks from the top left, smaller edge blocks."""
    size = size + 1 if size % 2 == 0 else size
    h, w, _ = img.shape
    img = img.astype(float)
    if size > min(h, w):
        refl = img / img.reshape(-1, 3).max(axis=0)
    elif size <= 1:
        refl = np.ones_like(img)
    else:
        refl = np.zeros_like(img)
        rows = list(range(0, (h // size) * size, size)) + ([(h // size) * size] if h % size else [])
        cols = list(range(0, (w // size) * size, size)) + ([(w // size) * size] if w % size else [])
        for r0 in rows:
            for c0 in cols:
                blk = img[r0 : min(r0 + size, h), c0 : min(c0 + size, w)]
                m = blk.reshape(-1, 3).max(axis=0)
                refl[r0 : r0 + blk.shape[0], c0 : c0 + blk.shape[1]] = np.where(m != 0, blk / np.where(m != 0, m, 1), 0)
    return _unit(img.reshape(-1, 3).sum(axis=0) / refl.reshape(-1, 3).sum(axis=0))


def test_lsrs_block_size_is_made_odd():
    from ccnord_usd.constancy.methods.lsrs import block_size

    assert block_size(100) == 101 and block_size(101) == 101 and block_size(15) == 15
    img = under(LIGHT, mondrian(241, 350, 23, purpose="lsrs-odd"))
    np.testing.assert_array_equal(lsrs(img), lsrs(img, patch_size=101))
    assert angle_deg(lsrs(img, patch_size=100), lsrs(img, patch_size=99)) > 1e-3  # 101 is not 99


@pytest.mark.parametrize("shape, size", [((241, 350), 100), ((90, 300), 100), ((64, 64), 1), ((50, 75), 25), ((202, 303), 100)])
def test_lsrs_tiling_follows_the_reference(shape, size):
    img = under(LIGHT, mondrian(*shape, 13, purpose="lsrs-tiles"))
    img[: shape[0] // 3, : shape[1] // 4] = 0.0  # a black corner: blocks with maximum 0
    img[-5:, -7:] = 1.0  # clipped pixels count (the reference has no saturation mask)
    assert angle_deg(lsrs(img, patch_size=size), _lsrs_reference(img, size)) < 1e-9
    noisy = img + rng_for(0, 0, "tests:lsrs-noise").normal(0, 0.01, img.shape)
    assert angle_deg(lsrs(noisy, patch_size=size), _lsrs_reference(noisy, size)) < 1e-9  # signed


def _wge_reference(img, kappa=10.0, p=5.0, sigma=2.0, iterations=10, level=1.0):
    """weightedGE.m's loop spelled out on the whole image (float64, cumulative division)."""
    k0, k1 = _gder(sigma, 0), _gder(sigma, 1)
    tmp = img.astype(float).copy()
    ill = np.full(3, 1 / np.sqrt(3))
    final = ill.copy()
    b = int(np.floor(sigma)) + 1
    for _ in range(iterations):
        tmp = tmp / (np.sqrt(3) * ill)
        dx = np.stack([_correlate(tmp[..., c], k1, k0) for c in range(3)])
        dy = np.stack([_correlate(tmp[..., c], k0, k1) for c in range(3)])
        mag = np.sqrt(dx**2 + dy**2)
        spec = np.hypot(dx.sum(0), dy.sum(0)) / np.sqrt(3)
        grad = np.sqrt((mag**2).sum(0))
        keep = np.ones(tmp.shape[:2], bool)
        keep[b:-b, b:-b] &= True
        keep[:b], keep[-b:], keep[:, :b], keep[:, -b:] = False, False, False, False
        keep &= ~ndimage.binary_dilation(tmp.max(axis=2) == level, np.ones((3, 3), bool))
        keep &= mag.max(0) > 0
        wgt = np.minimum((spec[keep] / grad[keep]) ** kappa, 1.0)
        ill = np.array([np.sum((mag[c][keep] * wgt) ** p) ** (1 / p) for c in range(3)])
        ill /= np.linalg.norm(ill)
        final = final * ill
        final /= np.linalg.norm(final)
        if np.degrees(np.arccos(min(1.0, ill.sum() / np.sqrt(3)))) < 0.05:
            break
    return final


def test_weighted_gray_edge_follows_the_reference_loop():
    img = under(LIGHT, specular_scene(64, 80, purpose="wge-ref")).astype(np.float64)
    img[10:30, 10:30] = 1.0  # clipped: masked (3x3 dilated) in the first iteration, where max == 1 exactly
    assert angle_deg(M.weighted_gray_edge(img), _wge_reference(img)) < 1e-8
    assert angle_deg(M.weighted_gray_edge(img), M.weighted_gray_edge(img, saturation_level=None)) > 1e-6
    hdr = img * 1.5  # nothing equals the level: no pixel is masked as saturated (== test, not >=)
    np.testing.assert_allclose(M.weighted_gray_edge(hdr), M.weighted_gray_edge(hdr, saturation_level=None), atol=1e-14)
    noisy = _noisy_scene("wge-noise")
    assert angle_deg(M.weighted_gray_edge(noisy), _wge_reference(noisy)) < 1e-8  # signed derivatives


def test_weighted_gray_edge_stops_after_ten_iterations():
    img = under(LIGHT, specular_scene(48, 64, purpose="wge-iter"))
    ten = M.weighted_gray_edge(img, tolerance_deg=0.0)
    np.testing.assert_array_equal(ten, M.weighted_gray_edge(img, tolerance_deg=0.0, max_iterations=10))
    assert inspect.signature(M.weighted_gray_edge).parameters["max_iterations"].default == 10
    assert angle_deg(ten, M.weighted_gray_edge(img, tolerance_deg=0.0, max_iterations=2)) > 1e-6  # still moving


def test_grayness_index_and_msgp_find_the_gray_pixels():
    img = under(LIGHT, textured_gray_and_flat_colour())
    # the grey pixels are exactly grey up to the float32 image's rounding (6e-8 relative per channel, a few
    # 1e-6 deg per pixel at worst), and both estimates average them: 1e-5 deg (measured ~2e-7)
    assert angle_deg(M.grayness_index(img), LIGHT) < 1e-5
    assert angle_deg(M.msgp(img), LIGHT) < 1e-5


def test_docc_exact_on_a_gray_scene():
    img = under(LIGHT, mondrian(gray=True, purpose="docc") * 0.9)
    assert angle_deg(M.docc(img), LIGHT) < 1e-4


def test_bb_cc_uses_salient_gray_pixels():
    g = np.random.default_rng(9)
    h, w, b = 128, 128, 64
    refl = np.zeros((h, w, 3))
    for by in range(0, h, b):
        for bx in range(0, w, b):
            refl[by : by + b, bx : bx + b] = g.uniform(0.2, 0.4, 3)  # a flat coloured block
    spots = g.random((h, w)) < 0.05
    refl[spots] = 0.9  # bright gray salient pixels
    assert angle_deg(M.bb_cc(under(LIGHT, refl)), LIGHT) < 1e-4
    assert angle_deg(M.gray_world(under(LIGHT, refl)), LIGHT) > 3.0  # the scene is not gray on average


def test_all_methods_recover_light_on_a_gray_world_scene():
    # A scene every method's assumption holds for: gray surfaces with texture and edges.
    refl = 0.6 * textured_gray_and_flat_colour(purpose="allgray")
    refl = np.repeat(refl.mean(axis=2, keepdims=True), 3, axis=2)  # fully gray
    img = under(LIGHT, refl)
    for name in M.__all__:
        if name == "general_cc":
            continue
        est = getattr(M, name)(img)
        assert angle_deg(est, LIGHT) < 0.05, name


def test_every_method_recovers_the_light_of_a_rendered_gray_scene(tmp_path):
    # The hand-written example stage (a gray Lambertian plane under a point light), rendered by the
    # real VTK backend under its 'orange' variant: a gray scene satisfies every method's assumption.
    from ccnord_usd.exr import read_exr
    from tests.conftest import REPO, run_ccnord

    out = tmp_path / "orange.exr"
    r = run_ccnord("render-stage", str(REPO / "stages" / "examples" / "plane_point_light.usda"), "-o", str(out), "--variant", "orange")
    assert r.returncode == 0, r.stderr
    img, _ = read_exr(out)
    light = np.array([1.0, 0.6, 0.25])
    for name in M.__all__:
        if name == "general_cc":
            continue
        assert angle_deg(getattr(M, name)(img), light) < 1e-3, name


def test_bb_cc_uses_only_the_pixels_of_the_user_mask():
    # left half: bright gray salient spots under LIGHT; right half: the same under a blue light
    g = np.random.default_rng(21)
    h, w, b = 128, 128, 64
    refl = np.zeros((h, w, 3))
    for by in range(0, h, b):
        for bx in range(0, w, b):
            refl[by : by + b, bx : bx + b] = g.uniform(0.2, 0.4, 3)
    refl[g.random((h, w)) < 0.05] = 0.9
    blue = np.array([0.3, 0.5, 0.9])
    img = under(LIGHT, refl)
    img[:, 64:] = under(blue, refl[:, 64:])
    left = np.zeros((h, w), bool)
    left[:, :64] = True
    # only the left blocks have kept pixels (the right blocks have none and are skipped): exactly LIGHT
    assert angle_deg(M.bb_cc(img, mask=left), LIGHT) < 1e-4
    assert angle_deg(M.bb_cc(img, mask=~left), blue) < 1e-4
    assert angle_deg(M.bb_cc(img), LIGHT) > 3.0 and angle_deg(M.bb_cc(img), blue) > 3.0


# --- parameters, black images, masks, scale and the central-difference path (issue 16) -------------------

_NEUTRAL = np.full(3, 1.0 / np.sqrt(3.0))
_ALL = [M.gray_world, M.shades_of_gray, M.gray_edge_1, M.gray_edge_2, M.weighted_gray_edge, M.pca, lsrs,
        M.grayness_index, M.msgp, M.docc, M.bb_cc]


@pytest.mark.parametrize("fn", _ALL, ids=lambda f: f.__name__)
def test_every_method_is_neutral_on_a_black_image(fn):
    """Nothing to estimate from: the documented neutral (1, 1, 1) / sqrt(3), without division, invalid or
    overflow warnings (underflow is expected: Gaussian kernel tails)."""
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        np.testing.assert_array_equal(fn(np.zeros((24, 30, 3), np.float32)), _NEUTRAL)


@pytest.mark.parametrize("call, message", [
    (lambda i: M.general_cc(i, 3), "njet must be 0, 1 or 2, got 3"),
    (lambda i: M.general_cc(i, 0, 0.0), "Minkowski norm p must be > 0, got 0.0"),
    (lambda i: M.general_cc(i, 0, -1.0), "Minkowski norm p must be > 0, got -1.0"),
    (lambda i: M.general_cc(i, 1, 2.0, -0.5), "sigma must be >= 0, got -0.5"),
    (lambda i: lsrs(i, patch_size=0), "patch_size must be >= 1, got 0"),
    (lambda i: M.pca(i, percent=0.0), "percent must be in (0, 50], got 0.0"),
    (lambda i: M.pca(i, percent=50.5), "percent must be in (0, 50], got 50.5"),
    (lambda i: M.docc(i, sigma=0.0), "sigma must be > 0, got 0.0"),
    (lambda i: M.docc(i, surround_ratio=1.0), "surround_ratio must be > 1, got 1.0"),
    (lambda i: M.bb_cc(i, block_size=0), "block_size must be >= 1, got 0"),
    (lambda i: M.grayness_index(i, npre_percent=0.0), "npre_percent must be in (0, 100], got 0.0"),
    (lambda i: M.grayness_index(i, npre_percent=100.5), "npre_percent must be in (0, 100], got 100.5"),
])
def test_parameter_errors_name_the_parameter_and_value(call, message):
    with pytest.raises(ValueError) as info:
        call(under(LIGHT, mondrian()))
    assert str(info.value) == message


def test_the_edge_parameters_are_accepted():
    img = under(LIGHT, mondrian())
    for e in (M.pca(img, percent=50.0), M.grayness_index(img, npre_percent=100.0), lsrs(img, patch_size=1),
              M.general_cc(img, 1, np.inf, 0.0), M.bb_cc(img, block_size=1)):
        assert e.shape == (3,) and np.isfinite(e).all() and abs(np.linalg.norm(e) - 1) < 1e-12


def test_derivative_kernel_errors():
    from ccnord_usd.constancy.methods._derivatives import gder_kernel

    with pytest.raises(ValueError, match=r"^sigma must be > 0 for a Gaussian kernel, got 0.0$"):
        gder_kernel(0.0, 1)
    with pytest.raises(ValueError, match=r"^derivative order must be 0, 1 or 2, got 3$"):
        gder_kernel(1.5, 3)


def test_central_differences_at_sigma_0_are_exact_on_polynomials():
    """sigma = 0: central differences (np.gradient), exact inside for polynomials of degree <= 2; an axis of
    length 1 has no derivative (0)."""
    from ccnord_usd.constancy.methods._derivatives import gaussian_derivative

    yy, xx = np.mgrid[0:12, 0:15].astype(float)
    inner = (slice(2, -2), slice(2, -2))
    ramp = 3.0 * xx - 2.0 * yy
    np.testing.assert_array_equal(gaussian_derivative(ramp, 0.0, 1, 0), 3.0)  # one-sided at the edges too
    np.testing.assert_array_equal(gaussian_derivative(ramp, 0.0, 0, 1), -2.0)
    np.testing.assert_allclose(gaussian_derivative(0.5 * xx**2, 0.0, 2, 0)[inner], 1.0, atol=1e-12)
    np.testing.assert_allclose(gaussian_derivative(xx * yy, 0.0, 1, 1)[inner], 1.0, atol=1e-12)
    np.testing.assert_array_equal(gaussian_derivative(np.arange(5.0)[None, :], 0.0, 0, 1), 0.0)
    src = ramp.copy()
    out = gaussian_derivative(src, 0.0, 0, 0)
    assert np.array_equal(out, ramp) and out is not src  # order 0: a copy


@pytest.mark.parametrize("njet", [1, 2])
def test_general_cc_at_sigma_0_weighs_each_channel_by_its_closed_form_edge_strength(njet):
    """Channels that are multiples of one polynomial: the edge strength of channel c is k_c times the
    polynomial's, so the estimate is k; for njet 2 the channels are x y, x^2 / 2 and y^2 / 2 times k, whose
    strengths are 2 k_0 (sqrt(4 Lxy^2)), k_1 and k_2: the weight 4 of the mixed derivative shows."""
    yy, xx = np.mgrid[0:30, 0:36].astype(float)
    k = np.array([0.2, 0.5, 0.3])
    inner = np.zeros(xx.shape, bool)
    inner[3:-3, 3:-3] = True  # away from np.gradient's one-sided edges (and the 1-pixel border rule)
    if njet == 1:
        base = 1.0 + 3.0 * xx + 2.0 * yy
        img = base[..., None] * k / base.max()
        want = k
    else:
        polys = [xx * yy, 0.5 * xx**2, 0.5 * yy**2]
        img = np.stack([k[c] * polys[c] for c in range(3)], axis=-1) / 1000.0
        want = k * np.array([2.0, 1.0, 1.0])
    for p in (1.0, 4.0, np.inf):
        np.testing.assert_allclose(M.general_cc(img, njet, p, 0.0, inner, saturation_level=None), _unit(want), atol=1e-12)


def test_general_cc_smoothing_without_derivatives_keeps_a_constant_image():
    img = np.ones((20, 24, 3)) * np.array([0.2, 0.6, 0.4])
    np.testing.assert_allclose(M.general_cc(img, 0, 2.0, 1.5, saturation_level=None), _unit([0.2, 0.6, 0.4]), atol=1e-12)
    # the smoothed image's absolute value is used (general_cc.m's abs): a sign flip changes nothing
    np.testing.assert_allclose(M.general_cc(-img, 0, 2.0, 1.5, saturation_level=None), _unit([0.2, 0.6, 0.4]), atol=1e-12)


def test_pca_and_lsrs_are_invariant_under_huge_and_tiny_exposures():
    """A power-of-two exposure (exact in binary) far outside 1e+-100, where X^T X would overflow or
    underflow: the same estimate (the methods only use ratios and rankings)."""
    img = under(LIGHT, mondrian(purpose="scale")).astype(np.float64)
    for fn in (M.pca, lsrs):
        base = fn(img)
        for k in (2.0**-400, 2.0**400):
            np.testing.assert_allclose(fn(img * k), base, atol=1e-12)


def test_pca_lsrs_and_bb_cc_masks_act_as_documented():
    img = under(LIGHT, mondrian(purpose="mask", h=48, w=64)).astype(np.float64)
    rect = np.zeros(img.shape[:2], bool)
    rect[8:40, 16:56] = True
    # PCA: a rectangular mask ranks exactly the pixels of the cropped image (in the same column-major order)
    np.testing.assert_allclose(M.pca(img, rect), M.pca(img[8:40, 16:56]), atol=1e-12)
    # LSRS: removed pixels count in neither the block sums nor the block maxima, i.e. as black pixels
    np.testing.assert_allclose(lsrs(img, rect, patch_size=9), lsrs(img * rect[..., None], patch_size=9), atol=1e-12)
    # an empty mask falls back to every pixel
    none = np.zeros(img.shape[:2], bool)
    for fn in (M.pca, M.bb_cc):
        np.testing.assert_allclose(fn(img, none), fn(img), atol=1e-12)


def test_lsrs_blocks_of_an_image_smaller_than_one_block():
    """An image smaller than a block is one (corner) block: its sums and maxima are the image's."""
    from ccnord_usd.constancy.methods.lsrs import block_sums_and_maxima

    img = np.random.Generator(np.random.PCG64(4)).uniform(0.1, 1.0, (3, 5, 7))
    sums, maxima = block_sums_and_maxima(img, 11)
    np.testing.assert_allclose(sums, img.sum(axis=(1, 2))[:, None], rtol=1e-14)
    np.testing.assert_array_equal(maxima, img.max(axis=(1, 2))[:, None])


@pytest.mark.parametrize("call, message", [
    (lambda i: M.weighted_gray_edge(i, max_iterations=0), "max_iterations must be >= 1, got 0"),
    (lambda i: M.weighted_gray_edge(i, p=0.0), "Minkowski norm p must be > 0, got 0.0"),
])
def test_weighted_gray_edge_parameter_errors(call, message):
    with pytest.raises(ValueError) as info:
        call(under(LIGHT, mondrian()))
    assert str(info.value) == message


def test_weighted_gray_edge_without_edges_is_neutral_and_its_maximum_norm_on_a_gray_scene():
    """A constant image has no edge to weigh: neutral.  On a gray Mondrian every channel's gradient is
    L_c times the same |grad R| and the specular weight is shared by the channels, so the maximum norm
    (p = inf) of w |grad I_c| is L_c max(w |grad R|): the light, as for any finite p."""
    flat = np.ones((30, 40, 3)) * np.array([0.3, 0.5, 0.2])
    np.testing.assert_array_equal(M.weighted_gray_edge(flat), _NEUTRAL)
    img = under(LIGHT, mondrian(gray=True))
    assert angle_deg(M.weighted_gray_edge(img, p=np.inf), LIGHT) < 1e-4


# --- properties that the mutation run of the method ports asked for (issue 16) -----------------------------


def _dilate_by_hand(sat):
    """3x3 dilation written as the OR of the nine shifts (outside the image: False)."""
    h, w = sat.shape
    p = np.zeros((h + 2, w + 2), bool)
    p[1:-1, 1:-1] = sat
    out = np.zeros_like(sat)
    for dy in range(3):
        for dx in range(3):
            out |= p[dy : dy + h, dx : dx + w]
    return out


def _without_border(keep, b):
    keep = keep.copy()
    keep[:b, :] = keep[-b:, :] = keep[:, :b] = keep[:, -b:] = False
    return keep


def test_general_cc_defaults_are_gray_world_with_the_saturation_level_1():
    """general_cc(image) alone is (njet 0, p 1, sigma 0, saturation level 1.0): the plain mean of the pixels
    that are neither in the 1-pixel border nor next to (3x3) a pixel whose largest channel is >= 1.0.  The
    clipped patch (1.5 in every channel) is white: left in, it would pull the mean toward gray."""
    img = under(LIGHT, mondrian(40, 52, 6, purpose="defaults")).astype(np.float64)
    img[10:16, 20:30] = 1.5
    img[30, 5] = (0.2, 1.0, 0.1)  # exactly the level: removed too
    keep = _without_border(~_dilate_by_hand(img.max(axis=2) >= 1.0), 1)
    want = _unit(img[keep].mean(axis=0))
    np.testing.assert_allclose(M.general_cc(img), want, atol=1e-12)
    assert angle_deg(M.general_cc(img, saturation_level=None), want) > 1.0  # the mask matters here


def test_kept_pixels_is_mask_and_unsaturated_and_inside_the_border():
    """kept_pixels (DoCC's mask) on (3, H, W) planes that are the image divided by `scale`: the user mask,
    minus the 3x3-dilated pixels whose largest channel reaches level / scale, minus `border` pixels; all
    pixels when that removes everything."""
    from ccnord_usd.constancy.methods.general import kept_pixels

    g = np.random.Generator(np.random.PCG64(16))
    planes = g.uniform(0.0, 0.45, (3, 20, 24))
    planes[1, 5, 7] = 0.6  # >= 1.0 / 2 (scale 2) but < 1.0 (scale 1)
    planes[0, 14, 16] = 1.2  # >= 1.0 at any scale here
    mask = np.ones((20, 24), bool)
    mask[:, 18:] = False
    cmax = planes.max(axis=0)
    for scale in (1.0, 2.0):
        want = _without_border(mask & ~_dilate_by_hand(cmax >= 1.0 / scale), 2)
        np.testing.assert_array_equal(kept_pixels(planes, mask, 1.0, 2, scale), want)
    np.testing.assert_array_equal(kept_pixels(planes, mask, 1.0, 2), _without_border(mask & ~_dilate_by_hand(cmax >= 1.0), 2))
    np.testing.assert_array_equal(kept_pixels(planes, None, None, 0), np.ones((20, 24), bool))
    np.testing.assert_array_equal(kept_pixels(planes, np.zeros((20, 24), bool), 1.0, 1), np.ones((20, 24), bool))


def test_general_cc_smoothing_uses_the_absolute_value_at_any_sigma():
    """A constant image with a negative channel: Gaussian smoothing (any sigma, 1.0 included) keeps the
    constant and the estimate is its absolute value, normalised."""
    img = np.ones((16, 18, 3)) * np.array([-0.3, 0.6, 0.2])
    for sigma in (0.5, 1.0, 2.0):
        for p in (1.0, 3.0):
            np.testing.assert_allclose(M.general_cc(img, 0, p, sigma, saturation_level=None), _unit([0.3, 0.6, 0.2]),
                                       atol=1e-12)


def test_tiny_images_inside_shared_work_use_every_pixel_and_leave_the_shared_planes_intact():
    """A 2x2 image: the 1-pixel border removes every pixel, so every pixel is used (the documented
    fallback).  Inside shared_image_work the |I| planes are shared read-only: Gray World and Shades of Gray
    must not compute in place in them, and give the closed forms twice in a row."""
    from ccnord_usd.constancy._image import shared_image_work

    img = np.array([[[0.2, 0.4, 0.1], [0.6, 0.1, 0.3]], [[0.4, 0.7, 0.2], [-0.2, 0.2, 0.6]]])
    img.setflags(write=False)
    x = np.abs(img).reshape(-1, 3)
    with shared_image_work(img):
        for _ in range(2):
            np.testing.assert_allclose(M.gray_world(img), _unit(x.mean(axis=0)), atol=1e-14)
            np.testing.assert_allclose(M.shades_of_gray(img, p=3.0), _unit((x**3).mean(axis=0) ** (1 / 3)), atol=1e-14)
            np.testing.assert_allclose(M.general_cc(img, 0, 2.0, 0.0), _unit((x**2).mean(axis=0) ** 0.5), atol=1e-14)


@pytest.mark.parametrize("fn, njet, p, sigma", [(M.gray_world, 0, 1.0, 0.0), (M.shades_of_gray, 0, 5.0, 0.0),
                                                (M.gray_edge_1, 1, 5.0, 2.0), (M.gray_edge_2, 2, 5.0, 2.0)],
                         ids=["gray_world", "shades_of_gray", "gray_edge_1", "gray_edge_2"])
def test_the_general_cc_methods_pass_their_mask_and_saturation_level_on(fn, njet, p, sigma):
    """Each is general_cc(njet, p, sigma) with the caller's mask and saturation level (default 1.0).  The
    scene is built so that the mask (the left 32 columns) and the clipped patch (1.5, removed at level 1.0,
    kept at 2.0 or None) each move the estimate; for njet 0 the estimate is the closed-form Minkowski mean."""
    img = under(LIGHT, mondrian(40, 52, 6, purpose="wrappers")).astype(np.float64)
    img[12:20, 8:20] = np.array([1.5, 1.5, 0.3])
    mask = np.zeros(img.shape[:2], bool)
    mask[:, :32] = True
    b = int(sigma) + 1
    runs = {
        "mask": (fn(img, mask), M.general_cc(img, njet, p, sigma, mask, saturation_level=1.0)),
        "default": (fn(img), M.general_cc(img, njet, p, sigma, None, saturation_level=1.0)),
        "none": (fn(img, mask, saturation_level=None), M.general_cc(img, njet, p, sigma, mask, saturation_level=None)),
        "2.0": (fn(img, saturation_level=2.0), M.general_cc(img, njet, p, sigma, None, saturation_level=2.0)),
    }
    for got, want in runs.values():
        np.testing.assert_array_equal(got, want)
    got = [g for g, _ in runs.values()]
    for i in range(len(got)):
        for j in range(i):
            assert angle_deg(got[i], got[j]) > 0.05  # each setting matters on this scene
    if njet == 0:
        unsat = ~_dilate_by_hand(img.max(axis=2) >= 1.0)
        for m, key in ((mask & unsat, "mask"), (unsat, "default"), (mask, "none")):
            x = img[_without_border(m, b)]
            np.testing.assert_allclose(runs[key][0], _unit((x**p).mean(axis=0) ** (1 / p)), atol=1e-12)


def _wge_saturation(arr, level=1.0, where=None):
    from ccnord_usd.constancy.methods.weighted_gray_edge import _ReferenceSaturation

    where = np.arange(arr.shape[0] * arr.shape[1]) if where is None else where
    return _ReferenceSaturation(arr, level, where, arr.reshape(-1, 3).max(axis=0))


def test_weighted_gray_edge_saturation_is_max_equal_level_of_the_cumulatively_divided_image():
    """weightedGE.m's saturation test, iteration by iteration: the image is divided by sqrt(3) e of each
    iteration's estimate e (cumulatively) and a pixel whose largest channel then *equals* the level is removed
    with its 3x3 neighbours.  The estimates are chosen so that sqrt(3) e is a power of two per channel (exact
    divisions): (1, 1, 1), then (2, 1, 4), then (0.5, 4, 4)."""
    inv = 1.0 / np.sqrt(3.0)
    assert np.sqrt(3.0) * inv == 1.0  # the first divisor is exactly 1 (and so are its power-of-two multiples)
    arr = np.full((12, 14, 3), 0.25)
    arr[2, 3] = (1.0, 0.3, 0.2)  # max == 1 in the input: iteration 1
    arr[2, 10] = (0.3, 1.0, 0.2)  # the same through the green channel (and again in iteration 2: / 1)
    arr[6, 6] = (1.2, 0.2, 0.1)  # above the level but never equal to it: kept (the test is ==)
    arr[9, 3] = (2.0, 0.5, 1.2)  # / (2, 1, 4): red == 1 in iteration 2
    arr[9, 10] = (0.8, 0.9, 4.0)  # / (2, 1, 4): blue == 1 in iteration 2
    arr[5, 12] = (1.0, 2.0, 2.0)  # / (2, 1, 4) / (0.5, 4, 4) = (1, 0.5, 0.125): red == 1 in iteration 3 only
    sat = _wge_saturation(arr)
    # (2, 3) is back at the level in iteration 3: (1, .3, .2) / (2, 1, 4) / (0.5, 4, 4) = (1, .075, .0125)
    for ill, pixels in (((1, 1, 1), [(2, 3), (2, 10)]), ((2, 1, 4), [(9, 3), (9, 10), (2, 10)]),
                        ((0.5, 4, 4), [(5, 12), (2, 3)])):
        seed = np.zeros(arr.shape[:2], bool)
        for yx in pixels:
            seed[yx] = True
        with np.errstate(divide="raise", invalid="raise"):
            got = sat.drop(np.array(ill, float) * inv)
        np.testing.assert_array_equal(got, _dilate_by_hand(seed).ravel())


def test_weighted_gray_edge_saturation_builds_the_corrected_image_once_a_pixel_can_reach_the_level():
    """An image below the level: nothing is removed until the cumulative divisors bring a channel up to it
    (here red: 0.5 / 0.5 = 1 in iteration 2, after a first divisor of 1); a removal that would take every
    candidate pixel is ignored (None); a zero channel of the estimate is floored (no 0/0, no warning)."""
    inv = 1.0 / np.sqrt(3.0)
    arr = np.full((10, 12, 3), 0.2)
    arr[4, 5] = (0.5, 0.1, 0.1)
    sat = _wge_saturation(arr)
    assert sat.drop(np.array([1.0, 1.0, 1.0]) * inv) is None
    seed = np.zeros(arr.shape[:2], bool)
    seed[4, 5] = True
    got = sat.drop(np.array([0.5, 4.0, 4.0]) * inv)
    np.testing.assert_array_equal(got, _dilate_by_hand(seed).ravel())
    # only candidates given by `where` are reported, in that order
    where = np.array([4 * 12 + 5, 0, 3 * 12 + 4, 9 * 12 + 11])
    sat = _wge_saturation(arr, where=where)
    sat.drop(np.array([1.0, 1.0, 1.0]) * inv)
    np.testing.assert_array_equal(sat.drop(np.array([0.5, 4.0, 4.0]) * inv), [True, False, True, False])
    # every candidate next to a clipped pixel: nothing is removed
    flat = np.full((6, 6, 3), 0.4)
    flat[::2, ::2] = 1.0
    assert _wge_saturation(flat).drop(np.array([1.0, 1.0, 1.0]) * inv) is None
    # a zero channel of the estimate (the reference divides by 0: NaN): divided by ESTIMATE_FLOOR instead, no
    # floating-point warning; a blue of 0.3 becomes 3e11 (that pixel's largest channel is never the level),
    # a blue of 0 stays 0, so the red divided to exactly the level is found (0 / 0 = NaN used to hide it)
    seed = np.zeros((8, 8), bool)
    seed[3, 3] = True
    for blue, found in ((0.3, None), (0.0, _dilate_by_hand(seed).ravel())):
        zero = np.full((8, 8, 3), 0.3)
        zero[..., 2] = blue
        zero[3, 3, :2] = (0.25, 0.1)
        sat = _wge_saturation(zero)
        with np.errstate(all="raise"):
            assert sat.drop(np.array([1.0, 1.0, 1.0]) * inv) is None
            got = sat.drop(np.array([0.25, 0.5, 0.0]) * inv)
        if found is None:
            assert got is None
        else:
            np.testing.assert_array_equal(got, found)


def test_weighted_gray_edge_saturation_divides_in_float64_also_for_float32_images():
    """The reference works on a double image: a float32 pixel whose value is the float32 rounding of the
    divisor d is not at the level after the float64 division (d32 / d != 1), though it would be in float32."""
    inv = 1.0 / np.sqrt(3.0)
    ill = np.array([0.7, 0.6, 0.5]) * inv
    d = np.sqrt(3.0) * ill  # the divisor the second iteration applies
    arr = np.full((6, 6, 3), 0.2, np.float32)
    arr[3, 3, 0] = np.float32(d[0])
    assert float(arr[3, 3, 0]) / d[0] != 1.0 and np.float32(float(arr[3, 3, 0]) / d[0]) == 1.0
    sat = _wge_saturation(arr)
    assert sat.drop(np.array([1.0, 1.0, 1.0]) * inv) is None
    assert sat.drop(ill) is None


def test_weighted_gray_edge_without_weighting_is_gray_edge():
    """kappa = 0: every edge weight is 1, so the first iteration is the 1st-order Gray-Edge (same p, sigma,
    border) and the second one sees a white corrected image and stops: the estimate is Gray-Edge's (no pixel
    is clipped here)."""
    img = under(LIGHT, mondrian(48, 60, 8, purpose="kappa0")).astype(np.float64)
    for p in (2.0, 5.0):
        np.testing.assert_allclose(M.weighted_gray_edge(img, kappa=0.0, p=p), M.gray_edge_1(img, p=p), atol=1e-10)
    assert angle_deg(M.weighted_gray_edge(img), M.gray_edge_1(img)) > 0.05  # the weighting matters here


def test_weighted_gray_edge_uses_only_the_pixels_of_the_user_mask():
    """A gray Mondrian, its left part under LIGHT and its right part under a blue light: on a gray scene every
    channel's gradient is L_c times the same one and the specular weight is shared by the channels, so a
    mask that keeps only one side (away from the seam by more than the kernel radius 6) gives that side's
    light."""
    refl = mondrian(48, 80, 8, gray=True, purpose="wge-mask")
    blue = np.array([0.3, 0.5, 0.9])
    img = under(LIGHT, refl)
    img[:, 40:] = under(blue, refl[:, 40:])
    left = np.zeros(img.shape[:2], bool)
    left[:, :32] = True
    right = np.zeros_like(left)
    right[:, 48:] = True
    assert angle_deg(M.weighted_gray_edge(img, left), LIGHT) < 1e-4
    assert angle_deg(M.weighted_gray_edge(img, right), blue) < 1e-4
    assert angle_deg(M.weighted_gray_edge(img), LIGHT) > 1.0  # the blue side's edges dominate without a mask


@pytest.mark.parametrize("shape", [(6, 9), (9, 6), (6, 6), (7, 30)])
def test_weighted_gray_edge_on_images_no_larger_than_twice_the_border(shape):
    """sigma 2: a border of 3 pixels.  With 6 rows or columns (or fewer) the border removes every pixel and
    every pixel is used (the documented fallback); a gray image under LIGHT still gives LIGHT."""
    refl = np.repeat(rng_for(0, 0, "tests:wge-tiny").uniform(0.1, 0.9, (*shape, 1)), 3, axis=2)
    assert angle_deg(M.weighted_gray_edge(refl * LIGHT), LIGHT) < 1e-6


def test_weighted_gray_edge_one_iteration_and_p_1_without_weighting_are_gray_edge():
    img = under(LIGHT, mondrian(48, 60, 8, purpose="kappa0")).astype(np.float64)
    np.testing.assert_allclose(M.weighted_gray_edge(img, kappa=0.0, max_iterations=1), M.gray_edge_1(img), atol=1e-10)
    np.testing.assert_allclose(M.weighted_gray_edge(img, kappa=0.0, p=1.0), M.gray_edge_1(img, p=1.0), atol=1e-10)


@pytest.mark.parametrize("channel", [0, 1, 2])
def test_weighted_gray_edge_with_edges_in_one_channel_only(channel):
    """Only one channel varies: the other two have no gradient anywhere, so the estimate is that channel's
    axis (the pixels whose only edge is in that channel count)."""
    img = np.full((40, 48, 3), 0.3)
    img[..., channel] = mondrian(40, 48, 8, purpose="one-channel")[..., 0]
    np.testing.assert_allclose(M.weighted_gray_edge(img), np.eye(3)[channel], atol=1e-12)


def test_weighted_gray_edge_first_iteration_drops_clipped_pixels_like_a_mask_on_hdr_images():
    """In the first iteration the image is not yet divided: the pixels whose largest channel equals the
    level, with their 3x3 neighbours, are removed exactly as if a user mask removed them, also when the
    image peaks above twice the level (2.2 here: HDR)."""
    img = under(LIGHT, mondrian(40, 52, 6, purpose="wge-hdr")).astype(np.float64)
    img[8:14, 10:22] = (1.0, 1.0, 0.96)  # exactly at the level; nearly white edges weigh most
    img[25:30, 30:40] = (2.2, 0.3, 0.1)  # above it: kept (the test is ==)
    clipped = _dilate_by_hand(img.max(axis=2) == 1.0)
    once = M.weighted_gray_edge(img, max_iterations=1)
    np.testing.assert_allclose(once, M.weighted_gray_edge(img, ~clipped, max_iterations=1, saturation_level=None),
                               atol=1e-12)
    assert angle_deg(once, M.weighted_gray_edge(img, max_iterations=1, saturation_level=None)) > 0.05


def test_weighted_gray_edge_chunking_with_and_without_zero_gradients(monkeypatch):
    """The per-chunk passes give the same bits for any chunk size, also when pixels without any gradient
    (a black region wider than the kernel) are dropped first."""
    import importlib

    wge = importlib.import_module("ccnord_usd.constancy.methods.weighted_gray_edge")
    img = under(LIGHT, mondrian(40, 50, 7, purpose="chunks")).astype(np.float64)
    dark = img.copy()
    dark[5:35, 5:30] = 0.0
    for im in (img, dark):
        whole = wge.weighted_gray_edge(im)
        monkeypatch.setattr(wge, "WEIGHT_CHUNK", 97)
        assert np.array_equal(wge.weighted_gray_edge(im), whole)
        monkeypatch.setattr(wge, "WEIGHT_CHUNK", 1 << 14)


def _wge_first_iteration_by_hand(img, kappa, p, sigma=2.0):
    """Gijsenij et al.'s first iteration written out: gDer derivatives of each channel, the specular
    variant S = |sum_c grad I_c| / sqrt(3), the colour gradient |grad| = sqrt(sum_c |grad I_c|^2), weight
    w = (S / |grad|)^kappa; e_c = (sum (w |grad I_c|)^p)^(1/p) (p = inf: the maximum) over the pixels inside
    the floor(sigma) + 1 border with some gradient."""
    k0, k1 = _gder(sigma, 0), _gder(sigma, 1)
    b = int(np.floor(sigma)) + 1
    dx = np.stack([_correlate(img[..., c], k1, k0) for c in range(3)])[:, b:-b, b:-b].reshape(3, -1)
    dy = np.stack([_correlate(img[..., c], k0, k1) for c in range(3)])[:, b:-b, b:-b].reshape(3, -1)
    grad_c = np.sqrt(dx**2 + dy**2)
    grad = np.sqrt((grad_c**2).sum(axis=0))
    s = np.hypot(dx.sum(axis=0), dy.sum(axis=0)) / np.sqrt(3.0)
    keep = grad > 0
    w = (s[keep] / grad[keep]) ** kappa
    v = w * grad_c[:, keep]
    e = v.max(axis=1) if np.isinf(p) else ((v**p).sum(axis=1)) ** (1.0 / p)
    return _unit(e)


@pytest.mark.parametrize("kappa, p", [(10.0, 5.0), (3.0, 2.0), (1.0, 5.0), (0.5, 2.0), (10.0, np.inf), (1.5, np.inf)])
def test_weighted_gray_edge_first_iteration_by_hand(kappa, p):
    img = specular_scene(40, 52, purpose="wge-hand") * LIGHT
    got = M.weighted_gray_edge(img, kappa=kappa, p=p, max_iterations=1, saturation_level=None)
    np.testing.assert_allclose(got, _wge_first_iteration_by_hand(img, kappa, p), atol=1e-9)


def test_weighted_gray_edge_is_invariant_under_power_of_two_exposures():
    """Every step uses ratios of derivatives: an exposure 2^k (exact) changes no estimate, however far it
    moves the gradients from 1 (squares of 2^+-300 would overflow or underflow without the rescaling)."""
    img = specular_scene(40, 52, purpose="wge-scale") * LIGHT
    base = M.weighted_gray_edge(img, saturation_level=None)
    for k in (-300, -20, 6, 300):
        np.testing.assert_allclose(M.weighted_gray_edge(img * 2.0**k, saturation_level=None), base, atol=1e-12)


def test_weighted_gray_edge_falls_back_to_neutral_when_every_weight_underflows():
    """Edges in one channel only: S / |grad| = 1 / sqrt(3) everywhere, and with kappa 1000 every weight
    (1/3)^2500 is 0 in float64: no usable estimate, the documented neutral fallback (not NaN)."""
    img = np.full((30, 36, 3), 0.3)
    img[..., 0] = mondrian(30, 36, 6, purpose="underflow")[..., 0]
    with np.errstate(under="ignore"):
        np.testing.assert_array_equal(M.weighted_gray_edge(img, kappa=1000.0), _NEUTRAL)


@pytest.mark.parametrize("sigma", [0.5, 1.0, 1.7])
def test_gaussian_derivatives_below_and_above_sigma_1_are_gder_correlations(sigma):
    """For every sigma > 0 (below 1 too) gaussian_derivative and derivative_planes are gDer's separable
    correlations with replicated edges (written out by hand here), not central differences."""
    from ccnord_usd.constancy.methods._derivatives import derivative_planes, gaussian_derivative

    from ccnord_usd.constancy._image import signed_planes64

    img = mondrian(18, 22, 3, purpose="gder-small") ** 3  # a cubic-ish texture: central differences differ
    scale = signed_planes64(img)[1]  # derivative_planes works on the image / 2**k (exact)
    k = [_gder(sigma, o) for o in (0, 1, 2)]
    for dx, dy in ((1, 0), (0, 1), (2, 0), (0, 2), (1, 1)):
        planes = derivative_planes(img, sigma, dx, dy) * scale
        for c in range(3):
            want = _correlate(img[..., c], k[dx], k[dy])
            np.testing.assert_allclose(gaussian_derivative(img[..., c], sigma, dx, dy), want, atol=1e-13)
            np.testing.assert_allclose(planes[c], want, atol=1e-13)


def test_central_differences_of_axes_of_length_1_and_2():
    """sigma 0: an axis of length 2 has the one difference as its derivative at both pixels; an axis of
    length 1 has none (0, with the input's shape)."""
    from ccnord_usd.constancy.methods._derivatives import gaussian_derivative

    two = np.array([[1.0, 4.0], [2.0, 7.0]])
    np.testing.assert_array_equal(gaussian_derivative(two, 0.0, 1, 0), [[3.0, 3.0], [5.0, 5.0]])
    np.testing.assert_array_equal(gaussian_derivative(two, 0.0, 0, 1), [[1.0, 3.0], [1.0, 3.0]])
    one = gaussian_derivative(np.arange(5.0)[None, :], 0.0, 0, 1)
    assert one.shape == (1, 5) and not one.any()


_SYMMETRIC = [M.gray_world, M.shades_of_gray, M.gray_edge_1, M.gray_edge_2, M.weighted_gray_edge, M.pca, lsrs,
              M.msgp, M.docc, M.bb_cc]


@pytest.mark.parametrize("fn", _SYMMETRIC, ids=lambda f: f.__name__)
def test_methods_that_treat_the_channels_alike_are_equivariant_under_channel_permutations(fn):
    """Every method except Grayness Index (its log-chroma uses r and b against the sum) treats R, G and B
    alike: permuting the input's channels permutes the estimate."""
    img = under(LIGHT, mondrian(40, 52, 6, purpose="perm")).astype(np.float64)
    img[20:24, 30:36] = 1.0  # a few clipped pixels: the masks must treat the channels alike too
    base = fn(img)
    for perm in ((1, 2, 0), (2, 0, 1), (0, 2, 1)):
        np.testing.assert_allclose(fn(np.ascontiguousarray(img[..., perm])), base[list(perm)], atol=1e-9)


@pytest.mark.parametrize("fn", [M.gray_world, M.shades_of_gray, M.gray_edge_1, M.gray_edge_2, M.docc, M.bb_cc],
                         ids=lambda f: f.__name__)
def test_methods_without_absolute_thresholds_are_invariant_under_power_of_two_exposures(fn):
    """Without a saturation level (None) these methods use only ratios: an exposure 2^k (exact in binary)
    leaves the estimate unchanged, from subnormal-threatening to overflow-threatening scales."""
    img = under(LIGHT, mondrian(40, 52, 6, purpose="exposure")).astype(np.float64)
    base = fn(img, saturation_level=None)
    for k in (-300, -12, 9, 300):
        np.testing.assert_allclose(fn(img * 2.0**k, saturation_level=None), base, atol=1e-10)


def test_pca_and_lsrs_saturation_level_removes_pixels_like_a_mask():
    """saturation_level (off by default, as the references): pixels whose largest channel reaches it are
    removed before ranking (PCA) or from the sums and block maxima (LSRS), exactly as a mask removing them."""
    img = under(LIGHT, mondrian(48, 64, 8, purpose="pca-sat")).astype(np.float64)
    img[10:20, 10:30] = (0.95, 0.9, 0.2)
    unsat = img.max(axis=2) < 0.8
    user = np.ones(img.shape[:2], bool)
    user[:, 50:] = False
    for fn, kw in ((M.pca, {}), (lsrs, {"patch_size": 9})):
        got = fn(img, saturation_level=0.8, **kw)
        np.testing.assert_allclose(got, fn(img, unsat, **kw), atol=1e-12)
        np.testing.assert_allclose(fn(img, user, saturation_level=0.8, **kw), fn(img, user & unsat, **kw), atol=1e-12)
        assert angle_deg(got, fn(img, **kw)) > 0.05


def test_lsrs_one_block_is_white_patch_and_blocks_of_1_are_gray_world():
    """Blocks larger than the image: one block, R_c = I_c / max I_c, so e_c = sum I_c / sum R_c = max I_c
    (White Patch); blocks of 1 pixel: R = 1 and e = the channel means (Gray World, no border)."""
    img = under(LIGHT, mondrian(30, 41, 5, purpose="lsrs-limits")).astype(np.float64)
    np.testing.assert_allclose(lsrs(img, patch_size=31), _unit(img.reshape(-1, 3).max(axis=0)), atol=1e-12)
    np.testing.assert_allclose(lsrs(img, patch_size=101), _unit(img.reshape(-1, 3).max(axis=0)), atol=1e-12)
    np.testing.assert_allclose(lsrs(img, patch_size=1), _unit(img.reshape(-1, 3).mean(axis=0)), atol=1e-12)
    # a channel that is 0 in some blocks: those blocks add nothing to that channel's sum of R (no 0/0)
    img[:10, :10, 2] = 0.0
    e = lsrs(img, patch_size=5)
    assert np.isfinite(e).all() and e[2] > 0


def _bb_cc_by_hand(img, block, k_std, keep):
    """BB-CC's steps as documented: per block the kept pixels whose brightness R+G+B deviates from the block
    mean by more than k_std standard deviations (all kept pixels if none), their mean RGB; the estimate is
    the block chromaticities weighted by their mean brightness, i.e. the sum of those block means."""
    h, w = keep.shape
    total = np.zeros(3)
    for y in range(0, h, block):
        for x in range(0, w, block):
            k = keep[y : y + block, x : x + block]
            if not k.any():
                continue
            px = img[y : y + block, x : x + block][k]
            b = px.sum(axis=1)
            sal = np.abs(b - b.mean()) > k_std * b.std()
            if not sal.any():
                sal[:] = True
            m = px[sal].mean(axis=0)
            if m.sum() > 0:
                total += m
    return _unit(total)


@pytest.mark.parametrize("block, k_std", [(16, 1.0), (16, 0.5), (11, 2.0), (64, 1.0)])
def test_bb_cc_follows_its_documented_steps(block, k_std):
    img = under(LIGHT, mondrian(40, 52, 4, purpose="bbcc")).astype(np.float64)
    img[5:9, 5:9] = 1.0  # clipped: removed (max >= 1.0, not dilated)
    img[30:, 40:] = 0.3 * LIGHT  # a flat corner block: no salient pixel, all of them count
    keep = img.max(axis=2) < 1.0
    got = M.bb_cc(img, block_size=block, k_std=k_std)
    np.testing.assert_allclose(got, _bb_cc_by_hand(img, block, k_std, keep), atol=1e-12)
    user = np.ones(keep.shape, bool)
    user[:, :20] = False
    np.testing.assert_allclose(M.bb_cc(img, user, block_size=block, k_std=k_std),
                               _bb_cc_by_hand(img, block, k_std, keep & user), atol=1e-12)
    np.testing.assert_allclose(M.bb_cc(img, block_size=block, k_std=k_std, saturation_level=None),
                               _bb_cc_by_hand(img, block, k_std, np.ones_like(keep)), atol=1e-12)


def test_docc_pools_the_centre_surround_response_as_documented():
    """A constant image: without the surround (weight 0) the cells answer with the constant itself, so the
    estimate is the constant's colour for any p; with the balanced surround (weight 1) uniform regions give 0
    (neutral).  A removed (user-masked or clipped, 3x3 dilated) region does not count."""
    img = np.ones((24, 30, 3)) * np.array([0.2, 0.5, 0.3])
    for p in (1.0, 2.0, 6.0):
        np.testing.assert_allclose(M.docc(img, surround_weight=0.0, p=p), _unit([0.2, 0.5, 0.3]), atol=1e-6)
    np.testing.assert_allclose(M.docc(img), _NEUTRAL, atol=1e-6)
    two = img.copy()
    two[:, 15:] = np.array([0.6, 0.2, 0.1])
    left = np.zeros(two.shape[:2], bool)
    left[:, :6] = True  # farther from the seam than the centre's 3 sigma: the left colour only
    np.testing.assert_allclose(M.docc(two, left, surround_weight=0.0), _unit([0.2, 0.5, 0.3]), atol=1e-6)
    clipped = two.copy()
    clipped[10:14, 20:26] = 1.0  # max >= 1: removed with its 3x3 neighbours, as a mask would remove them
    by_hand = ~_dilate_by_hand(clipped.max(axis=2) >= 1.0)
    for sw in (0.0, 1.0):
        got = M.docc(clipped, surround_weight=sw)
        np.testing.assert_allclose(got, M.docc(clipped, by_hand, surround_weight=sw, saturation_level=None), atol=1e-12)
        assert angle_deg(got, M.docc(clipped, surround_weight=sw, saturation_level=None)) > 0.05


def test_lsrs_edge_blocks_of_one_row_or_column_and_blocks_as_large_as_the_image():
    """The reference's tiling (written out in _lsrs_reference) where the edge blocks are 1 pixel thin
    (31 = 6 x 5 + 1), where the block size equals the shorter side (tiled, not one block), with blocks whose
    maximum is 0 in a channel (R = 0 there), and where a whole channel is 0 (its estimate 0, not 0/0)."""
    img = under(LIGHT, mondrian(31, 41, 4, purpose="lsrs-thin")).astype(np.float64)
    assert angle_deg(lsrs(img, patch_size=5), _lsrs_reference(img, 5)) < 1e-12
    wide = under(LIGHT, mondrian(25, 60, 4, purpose="lsrs-square")).astype(np.float64)
    assert angle_deg(lsrs(wide, patch_size=25), _lsrs_reference(wide, 25)) < 1e-12
    assert angle_deg(lsrs(wide, patch_size=25), _unit(wide.reshape(-1, 3).max(axis=0))) > 0.01  # not one block
    holes = img.copy()
    holes[:10, :10, 2] = 0.0  # whole 5x5 blocks black in blue
    assert angle_deg(lsrs(holes, patch_size=5), _lsrs_reference(holes, 5)) < 1e-12
    no_blue = img.copy()
    no_blue[..., 2] = 0.0
    twin = img.copy()
    twin[..., 2] = img[..., 0]  # channels are estimated independently: blue as a copy of red
    r = _lsrs_reference(twin, 5)
    np.testing.assert_allclose(lsrs(no_blue, patch_size=5), _unit([r[0], r[1], 0.0]), atol=1e-12)
    # blocks of 1 pixel: Gray World over every pixel, black ones included
    np.testing.assert_allclose(lsrs(holes, patch_size=1), _unit(holes.reshape(-1, 3).mean(axis=0)), atol=1e-12)
    # a mask that removes every pixel falls back to every pixel
    np.testing.assert_allclose(lsrs(img, np.zeros(img.shape[:2], bool), patch_size=5), lsrs(img, patch_size=5), atol=1e-15)


def test_pca_when_the_sampled_threshold_guess_fails_and_on_one_pixel():
    """The fast selection guesses a threshold from every 16th projection; here the bright pixels are every
    32nd one (128 of 4096, fewer than the 145 needed), so the guess keeps too few and the selection must fall
    back to all pixels: the estimate is still the reference's.  One pixel: its own direction."""
    g = rng_for(0, 0, "tests:pca-sampled")
    img = g.uniform(0.05, 0.1, (64, 64, 3)) * LIGHT
    flat = img.reshape(-1, 3)
    flat[::32] = g.uniform(0.6, 0.9, (128, 3)) * np.array([0.5, 0.8, 1.0])  # distinct, bluish bright pixels
    assert angle_deg(M.pca(img), _pca_reference(img)) < 1e-9
    dark = img.copy()
    dark.reshape(-1, 3)[:] = g.uniform(0.6, 0.9, (4096, 3)) * LIGHT
    dark.reshape(-1, 3)[::32] = g.uniform(0.01, 0.05, (128, 3)) * np.array([0.5, 0.8, 1.0])  # rare dark ones
    assert angle_deg(M.pca(dark), _pca_reference(dark)) < 1e-9
    np.testing.assert_allclose(M.pca(np.array([[[0.2, 0.4, 0.4]]])), _unit([0.2, 0.4, 0.4]), atol=1e-12)
    two = np.array([[[0.2, 0.4, 0.4], [0.9, 0.3, 0.1]]])  # bright from rank 1: both pixels, the dark one again
    assert angle_deg(M.pca(two), _pca_reference(two)) < 1e-9
    for percent in (0.5, 1.0, 10.0):  # any percentage in (0, 50]
        assert angle_deg(M.pca(img, percent=percent), _pca_reference(img, percent)) < 1e-9


@pytest.mark.parametrize("end", ["dark", "bright"])
def test_pca_a_tie_across_the_selection_boundary_is_broken_in_column_major_order(end):
    """Ten pixels of one colour whose projection straddles the dark (or bright) selection boundary: which of
    them are selected is decided by MATLAB's stable sort (column-major order), as in the reference."""
    g = rng_for(0, 0, "tests:pca-boundary-" + end)
    base = g.uniform(0.1, 0.9, (20, 20, 3)) * LIGHT
    n, k = 400, 14  # ceil(400 * 3.5 / 100) dark; 400 - (floor(386) - 1) = 15 bright
    found = False
    for rank in range(8, 20):
        img = base.copy()
        data = np.transpose(img, (1, 0, 2)).reshape(-1, 3)
        l = _unit(data.mean(axis=0))
        order = np.argsort(data @ l, kind="stable")
        src = order[rank] if end == "dark" else order[-rank]
        copies = g.choice(np.setdiff1d(np.arange(n), [src]), 9, replace=False)
        flat = img.transpose(1, 0, 2).reshape(-1, 3).copy()
        flat[copies] = flat[src]
        img = flat.reshape(20, 20, 3).transpose(1, 0, 2).copy()
        data = np.transpose(img, (1, 0, 2)).reshape(-1, 3)
        proj = data @ _unit(data.mean(axis=0))
        srt = np.sort(proj)
        cut = srt[k - 1] if end == "dark" else srt[n - 15]
        tied = np.flatnonzero(proj == proj[src])
        if proj[src] == cut and ((proj < cut).sum() + tied.size > k if end == "dark" else (proj > cut).sum() + tied.size > 15):
            found = True
            break
    assert found, "no colour whose copies straddle the boundary"
    assert angle_deg(M.pca(img), _pca_reference(img)) < 1e-9


def test_docc_defaults_exposures_and_levels():
    """Defaults sigma 1, surround 3 sigma with weight 1, p 2, saturation level 1.0; an exposure of 4
    (exact) with the level scaled alike gives the same estimate (no border, the level on the input values)."""
    img = under(LIGHT, mondrian(40, 52, 6, purpose="docc-defaults")).astype(np.float64) * 1.2
    img[10:16, 20:30] = 1.3  # clipped at the default level
    want = M.docc(img, sigma=1.0, surround_ratio=3.0, surround_weight=1.0, p=2.0, saturation_level=1.0)
    np.testing.assert_array_equal(M.docc(img), want)
    for kw in ({"sigma": 2.0}, {"surround_ratio": 4.0}, {"p": 3.0}, {"saturation_level": None}):
        assert angle_deg(M.docc(img, **kw), want) > 1e-3, kw
    np.testing.assert_allclose(M.docc(img * 4.0, saturation_level=4.0), want, atol=1e-12)
    np.testing.assert_allclose(M.docc(img * 4.0, saturation_level=None), M.docc(img, saturation_level=None), atol=1e-12)
    e = M.docc(img, surround_ratio=1.5)  # any ratio above 1
    assert np.isfinite(e).all() and abs(np.linalg.norm(e) - 1) < 1e-12


@pytest.mark.parametrize("p", [1.0, 3.0])
def test_docc_is_the_pooled_absolute_difference_of_gaussians(p):
    """The estimate of channel c is the Minkowski p-mean over every pixel (no border) of |G_s * I_c - G_3s * I_c|,
    Gaussians truncated at 3 of their sigmas with replicated edges: written out here with the surround applied
    directly at 3 sigma (the port composes it from the centre; the two agree to a few 1e-3 degrees, the truncation)."""
    from scipy import ndimage as ndi

    img = under(LIGHT, mondrian(48, 60, 5, purpose="docc-dog")).astype(np.float64) * 0.8
    est = []
    for c in range(3):
        centre = ndi.gaussian_filter(img[..., c], 1.0, mode="nearest", truncate=3.0)
        surround = ndi.gaussian_filter(img[..., c], 3.0, mode="nearest", truncate=3.0)
        d = np.abs(centre - surround)
        est.append(np.mean(d**p) ** (1 / p))
    assert angle_deg(M.docc(img, p=p), _unit(est)) < 0.008  # measured 0.003-0.004 deg (truncation)
    assert angle_deg(M.docc(img, p=p), M.docc(img, p=p, surround_ratio=3.3)) > 0.02  # the surround's size shows


def test_bb_cc_defaults_are_64_pixel_blocks_and_one_standard_deviation():
    img = under(LIGHT, mondrian(150, 170, 9, purpose="bbcc-defaults")).astype(np.float64)
    img[40:44, 100:104] = 1.0
    want = _bb_cc_by_hand(img, 64, 1.0, img.max(axis=2) < 1.0)
    np.testing.assert_allclose(M.bb_cc(img), want, atol=1e-12)
    assert angle_deg(M.bb_cc(img, block_size=65), want) > 1e-4 and angle_deg(M.bb_cc(img, k_std=2.0), want) > 1e-4


def test_bb_cc_blocks_with_one_salient_or_one_kept_pixel_black_blocks_and_nothing_usable():
    """Worked cases of the documented steps: a block with one outlier (its only salient pixel: deviation
    sqrt(N - 1) standard deviations), a block with a single kept pixel, a black block (no light: skipped), and
    an image whose only lit pixels are clipped (nothing usable: neutral)."""
    img = np.full((16, 32, 3), 0.2) * LIGHT
    img[3, 5] = np.array([0.9, 0.2, 0.1])  # the only salient pixel of the left block
    img[:, 16:] = 0.0  # the right block is black
    keep = np.ones((16, 32), bool)
    np.testing.assert_allclose(M.bb_cc(img, block_size=16), _unit([0.9, 0.2, 0.1]), atol=1e-12)
    np.testing.assert_allclose(M.bb_cc(img, block_size=16), _bb_cc_by_hand(img, 16, 1.0, keep), atol=1e-12)
    two = np.full((16, 32, 3), 0.2) * LIGHT
    two[:, 16:] = np.array([0.1, 0.3, 0.6])
    one = np.ones((16, 32), bool)
    one[:, 16:] = False
    one[8, 20] = True  # the right block keeps one pixel: it counts as its block's salient mean
    np.testing.assert_allclose(M.bb_cc(two, one, block_size=16), _bb_cc_by_hand(two, 16, 1.0, one), atol=1e-12)
    assert angle_deg(M.bb_cc(two, one, block_size=16), LIGHT) > 1.0
    clipped = np.zeros((16, 16, 3))
    clipped[4:6, 4:6] = 1.0
    np.testing.assert_array_equal(M.bb_cc(clipped), _NEUTRAL)


def test_wge_saturation_test_sees_a_clipped_pixel_under_an_estimate_with_a_zero_channel():
    """The saturation test of a later iteration divides by the previous estimate: a zero channel is floored
    (ESTIMATE_FLOOR), so a pixel whose red reaches the level exactly is still found (0/0 = NaN hid it)."""
    import math

    from ccnord_usd.constancy.methods.weighted_gray_edge import _ReferenceSaturation

    ill = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)  # an estimate without blue
    arr = np.zeros((10, 10, 3))
    arr[..., 0], arr[..., 1] = 0.2, 0.3
    arr[5, 5, 0] = math.sqrt(3.0) * ill[0]  # divided by sqrt(3) ill_r: exactly the level 1.0
    sat = _ReferenceSaturation(arr, 1.0, np.arange(100))
    assert sat.drop(np.full(3, 1.0 / math.sqrt(3.0))) is None  # first iteration: divisor 1, 1.2247 != 1
    drop = sat.drop(ill)
    assert drop is not None and drop.reshape(10, 10)[4:7, 4:7].all() and drop.sum() == 9
    assert np.isfinite(sat.image).all()


def test_wge_black_image_and_images_with_a_zero_or_flat_channel():
    """Degenerate input (docstring): black gives the neutral estimate; a channel that is 0 everywhere, or
    constant (no edges), is 0 in the estimate, which is unit length, finite and accepted by the benchmark,
    and no division by zero happens on the way."""
    from ccnord_usd.constancy.registry import checked_estimate

    np.testing.assert_array_equal(M.weighted_gray_edge(np.zeros((30, 40, 3), np.float32)), _NEUTRAL)
    img = under(LIGHT, mondrian(60, 80, 8, purpose="wge-zero-blue")).astype(np.float64)
    img[20:24, 30:34, :2] = 1.0  # clipped red and green: the saturation test runs
    for blue in (0.0, 0.25):
        img[..., 2] = blue
        with np.errstate(all="raise"):
            est = M.weighted_gray_edge(img)
        assert est[2] == 0.0 and est[:2].min() > 0.1
        assert abs(float(est @ est) - 1.0) < 1e-12
        np.testing.assert_array_equal(checked_estimate("weighted_gray_edge", est), est)
