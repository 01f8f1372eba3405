"""Grayness Index and MSGP follow their authors' code: kernel, filters, precision, masks, selection, mean shift.

Each test pins one behaviour of the reference (``DerivGauss.m``, ``GPconstancy_GI.m``,
``GetGreyidx_angular.m``, ``GPconstancy_meanshift.m``, ``angular_HGMeanShiftCluster_betterinit.m``)
or one documented fix of it; the reference estimates themselves are in tests/data (test_constancy_reference.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage, signal

from ccnord_usd.constancy import methods as M
from ccnord_usd.constancy.methods import _grayness as G
from ccnord_usd.constancy.methods.msgp import (
    angular_mean_shift,
    candidate_indices,
    masked_gray_pixel_map,
    msgp_candidates,
)
from tests.test_constancy_scenes import LIGHT, angle_deg, mondrian, rng


def _reference_kernel(sigma: float) -> np.ndarray:
    """DerivGauss.m's 2-D kernel written out: -x exp(-(x^2+y^2)/(2 s^2)) / (pi s^2), |x|,|y| <= width."""
    ssq = sigma * sigma
    width = max(p for p in range(1, 51) if math.exp(-p * p / (2 * ssq)) > 1e-6)
    y, x = np.mgrid[-width : width + 1, -width : width + 1].astype(float)
    return -x * np.exp(-(x * x + y * y) / (2 * ssq)) / (math.pi * ssq)


def test_derivative_kernel_is_derivgauss_not_a_normalised_gaussian_derivative():
    # unit ramp along x: the response is -sum(x k(x, y)), 0.4425 for sigma 0.5 (scipy's normalised
    # gaussian_filter(order=1) gives 0.860: the low-contrast threshold delta would mean something else)
    ramp = np.tile(np.arange(40, dtype=float), (30, 1))
    k = _reference_kernel(0.5)
    expected = -float((k * np.arange(-2, 3)[None, :]).sum())
    assert abs(expected - 0.4425) < 5e-4
    mag = G.derivative_magnitude(ramp, 0.5)
    np.testing.assert_allclose(mag[5:-5, 5:-5], expected, rtol=1e-12)
    scipy_scale = float(ndimage.gaussian_filter(ramp, 0.5, order=(0, 1))[15, 20])
    assert scipy_scale / expected > 1.9
    # the kernel width: 5 taps for sigma 0.5, 11 for sigma 1 (Gaussian factor > 1e-6)
    assert G.derivative_kernels(0.5)[0].size == 5 and G.derivative_kernels(1.0)[0].size == 11


def test_derivative_is_a_convolution_with_replicated_edges():
    a = rng("gp:deriv").uniform(0.0, 1.0, (23, 31))
    a[:, 0] = 5.0  # a strong edge column: replicate padding differs from reflect / wrap / zero padding
    for sigma in (0.5, 1.0):
        k = _reference_kernel(sigma)
        w = k.shape[0] // 2
        p = np.pad(a, w, mode="edge")
        ax = signal.convolve2d(p, k, mode="valid")  # 'conv', not correlation (sign only, but exact)
        ay = signal.convolve2d(p, k.T, mode="valid")
        np.testing.assert_allclose(G.derivative_magnitude(a, sigma), np.hypot(ax, ay), rtol=1e-10, atol=1e-13)


def test_box_filter_wraps_and_gives_exact_zeros():
    a = np.zeros((20, 40))
    a[:, :12] = rng("gp:box").uniform(100.0, 1000.0, (20, 12))  # bright left part, then zeros
    out = G.box7(a)
    p = np.pad(a, 3, mode="wrap")
    direct = sum(p[i : i + 20, j : j + 40] for i in range(7) for j in range(7)) / 49.0
    np.testing.assert_allclose(out, direct, rtol=1e-13)
    # windows of zeros are exactly 0 (a running sum leaves round-off there; the reference masks exact 0)
    assert (out[:, 16:37] == 0.0).all()
    assert (out[:, 37:] > 0).all() and (out[:, :15] > 0).all()  # wrap-around: the right edge sees the left


def _shaded_pair(h: int = 100, w: int = 200, tint: float = 0.0) -> np.ndarray:
    """Left: gray, right: strongly coloured; both evenly shaded (log-chroma constant up to round-off).

    ``tint`` adds a relative red gradient per pixel to the coloured half (its log-chroma derivative).
    """
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    shade = 0.25 + 0.5 * (xx + yy) / (h + w)
    refl = np.empty((h, w, 3))
    refl[:, : w // 2] = 0.6
    refl[:, w // 2 :] = (0.8, 0.15, 0.1)
    refl[:, w // 2 :, 0] *= 1.0 + tint * xx[:, w // 2 :]
    return refl * shade[..., None] * LIGHT


def test_grayness_index_ranks_in_float64():
    # The coloured half has a log-chroma gradient of about 1e-9 per pixel: far above float64 round-off
    # (1e-16) and far below float32's (1e-7). In float64 the 0.1 % grayest pixels are all on the gray half.
    img = _shaded_pair(tint=3e-9)
    assert angle_deg(M.grayness_index(img), LIGHT) < 1e-6
    gi, _, _ = G.log_chroma_grayness(G.gray_pixel_planes(img))
    assert gi.dtype == np.float64
    assert np.median(gi[10:-10, 10:90]) < 1e-12 < np.median(gi[10:-10, 110:-10])
    # float32 planes: round-off decides, the estimate mixes in the coloured half
    gi32, _, _ = G.log_chroma_grayness(G.gray_pixel_planes(img).astype(np.float32).astype(np.float64))
    assert not np.median(gi32[10:-10, 10:90]) < 1e-12


def test_grayness_index_delta_is_on_derivgauss_scale():
    # A gray surface with a slope of 1.5e-4 per pixel: DerivGauss gives 0.4425 * 1.5e-4 = 6.6e-5 <= delta
    # (1e-4), so it is low contrast and masked; on scipy's scale (1.3e-4) it would pass and win.
    h, w = 80, 160
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    img = np.empty((h, w, 3))
    img[:, : w // 2] = (0.5 + 1.5e-4 * xx[:, : w // 2])[..., None] * LIGHT
    colour = mondrian(h, w // 2, 8, purpose="gp:delta") * 0.6 + 0.2
    img[:, w // 2 :] = colour * (1.0 + 0.2 * np.sin(xx[:, w // 2 :] / 2.0))[..., None]
    assert angle_deg(M.grayness_index(img), LIGHT) > 5.0  # the gray ramp is masked
    assert angle_deg(M.grayness_index(img, delta=5e-5), LIGHT) < 0.01  # below 6.6e-5: the ramp counts


def test_grayness_index_masks_exact_zeros_after_the_filter():
    img = _shaded_pair()
    img[:, :30] = 0.0  # black: the dark mask and the zero test both remove it
    est = M.grayness_index(img, dark_level=-1.0)  # dark mask off: exact zeros after the 7x7 filter still masked
    assert np.isfinite(est).all() and angle_deg(est, LIGHT) < 1e-6


def test_msgp_filters_then_masks():
    img = G.gray_pixel_planes(_shaded_pair(60, 80) + rng("gp:tex").uniform(0, 0.05, (60, 80, 3)))
    img[:, 20:30, 30:40] = 0.99  # saturated square
    mapped = masked_gray_pixel_map(img)
    unmasked = G.angular_grayness(img)
    sat = img.max(axis=0) >= 0.95
    # unmasked pixels keep their filtered values, even next to the saturated square
    np.testing.assert_array_equal(mapped[~sat], unmasked[~sat])
    assert (mapped[sat] == unmasked.max()).all()
    # (masking before the 7x7 filter, as the old port did, changes the 3-pixel ring around the square)


def test_candidates_take_ties_and_thin_them_in_order():
    v = np.array([0.3, 0.1, 0.1, 0.5, 0.1, 0.1, 0.2, 0.1])
    # k = 2: five values <= 0.1, more than 2: every floor(5 / 2) = 2nd of them, from the first
    np.testing.assert_array_equal(candidate_indices(v, 2), [1, 4, 7])
    np.testing.assert_array_equal(candidate_indices(v, 6), [1, 2, 4, 5, 6, 7])
    np.testing.assert_array_equal(candidate_indices(v, 5), [1, 2, 4, 5, 7])
    # column-major order: the first candidate of a tie is the top of the first column
    planes = np.ones((3, 4, 5)) * 0.5
    rgb, grey = msgp_candidates(planes, npre_percent=10.0, saturation_level=None, dark_level=0.0)
    assert rgb.shape == (2, 3) and grey.shape == (2,)


def test_msgp_grayest_unvisited_point_seeds_and_clusters_vote():
    # two tight clusters; the larger is found whichever seeds first, and every point gets a label
    g = rng("gp:ms")
    a, b = np.array([0.7, 0.5, 0.3]), np.array([0.3, 0.5, 0.8])
    pts = np.vstack([a / np.linalg.norm(a) + g.normal(0, 1e-3, (120, 3)), b / np.linalg.norm(b) + g.normal(0, 1e-3, (60, 3))])
    for greyness in (np.arange(180.0), np.arange(180.0)[::-1]):
        res = angular_mean_shift(pts, greyness, 0.1)
        counts = np.bincount(res.labels, minlength=2)
        assert res.empty_windows == 0 and counts.max() == 120
        assert angle_deg(res.centres[int(np.argmax(counts))], a) < 0.1


def fidelity_mondrian(h: int = 120, w: int = 160) -> np.ndarray:
    """Textured, evenly shaded Mondrian with a gray patch, a black region, a saturated and a flat patch."""
    yy, xx = np.mgrid[0:h, 0:w]
    refl = mondrian(h, w, 20, purpose="fid1")
    refl[:40, :40] = 0.5
    tex = 1 + 0.2 * np.sin(xx / 2.5) * np.cos(yy / 3.5)
    img = refl * tex[..., None] * (0.4 + 0.6 * (xx / w))[..., None] * LIGHT
    img[80:100, 10:50] = 0.0
    img[5:15, 100:120] = 1.0
    img[60:80, 120:150] = img[70, 135]
    return img.astype(np.float32)


def test_msgp_terminates_where_the_reference_hangs():
    # On this image the reference MSGP never finishes (Octave, killed after 120 s): dark, isolated
    # candidates whose second window is empty, so the mean becomes NaN and `while true` never ends.
    # Here each such seed ends at its last mean.
    img = fidelity_mondrian()
    rgb, grey = msgp_candidates(G.gray_pixel_planes(img))
    res = angular_mean_shift(rgb / rgb.max(), grey, 0.1)
    assert res.empty_windows > 0 and np.isfinite(res.centres).all()
    est = M.msgp(img)
    assert np.isfinite(est).all() and abs(np.linalg.norm(est) - 1) < 1e-12


def test_gray_pixel_methods_take_abs_of_negative_pixels():
    img = _shaded_pair(60, 80) + rng("gp:neg").normal(0, 0.02, (60, 80, 3))
    assert (img < 0).any()
    for fn in (M.grayness_index, M.msgp):
        np.testing.assert_array_equal(fn(img), fn(np.abs(img)))


def test_tiny_images_choose_at_least_one_pixel():
    img = rng("gp:tiny").uniform(0.1, 0.8, (5, 7, 3))  # floor(0.1 % of 35) = 0: the reference indexes element 0
    for fn in (M.grayness_index, M.msgp):
        est = fn(img)
        assert np.isfinite(est).all() and abs(np.linalg.norm(est) - 1) < 1e-12


def _conv2_valid_octave_order(a: np.ndarray, k: np.ndarray) -> np.ndarray:
    """Octave's conv2(a, k, 'valid') as its dconv2i adds: kernel column j outer, row i inner, y += k * x."""
    mb, nb = k.shape
    h, w = a.shape[0] - mb + 1, a.shape[1] - nb + 1
    out = np.zeros((h, w))
    for j in range(nb):
        for i in range(mb):
            if k[i, j] != 0.0:
                out += k[i, j] * a[mb - 1 - i : mb - 1 - i + h, nb - 1 - j : nb - 1 - j + w]
    return out


def test_msgp_candidates_carry_the_reference_round_off():
    # The whole angular map written out in the reference's order (DerivGauss.m + GetGreyidx_angular.m
    # through Octave's conv2) equals the port's recomputed pixels bit for bit, and the port's candidates
    # and their order are those of that map.
    img = fidelity_mondrian()
    planes = G.gray_pixel_planes(img)
    logs = G.log_planes(planes)
    k = _reference_kernel(0.5)
    m = np.stack([np.sqrt(_conv2_valid_octave_order(np.pad(logs[c], 2, mode="edge"), k) ** 2 + _conv2_valid_octave_order(np.pad(logs[c], 2, mode="edge"), k.T) ** 2) for c in range(3)])
    flat = (m < G.EPS).all(axis=0)
    m[m == 0.0] = G.EPS
    norm = np.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    u = 1.0 / math.sqrt(3.0)
    angle = np.arccos(np.minimum((m[0] / norm) * u + (m[1] / norm) * u + (m[2] / norm) * u, 1.0))
    angle[flat] = angle.max()
    box = _conv2_valid_octave_order(np.pad(angle, 3, mode="wrap"), np.ones((7, 7)) / 49.0)
    excluded = (planes.max(axis=0) >= 0.95) | (planes.sum(axis=0) <= 8 / 255)
    box[excluded] = box.max()
    ref = G.ReferenceOrderGrayness(planes)
    ref.flat_value = float(angle.max())
    rows, cols = np.nonzero(~excluded)
    np.testing.assert_array_equal(ref.filtered_at(rows, cols), box[rows, cols])
    kk = int(0.01 * 120 * 160)
    cm = box.ravel(order="F")
    expected = candidate_indices(cm, kk)
    rgb, grey = msgp_candidates(planes)
    np.testing.assert_array_equal(grey, cm[expected])


def test_low_contrast_test_at_few_pixels_is_derivgauss_in_the_reference_order():
    # squared_derivative_at (used where only a few pixels still need the test) is conv2's sum order,
    # and GI's low-contrast mask is the same whether the later channels are filtered fully or at pixels
    a = rng("gp:few").uniform(0.0, 1.0, (31, 45))
    a[:, :3] = 0.7
    k = _reference_kernel(0.5)
    p = np.pad(a, 2, mode="edge")
    full = _conv2_valid_octave_order(p, k) ** 2 + _conv2_valid_octave_order(p, k.T) ** 2
    idx = np.arange(0, a.size, 7)
    np.testing.assert_array_equal(G.squared_derivative_at(a, idx), full.ravel()[idx])
    img = _shaded_pair(60, 80)
    img[:, 40:] = 0.3 * LIGHT  # a flat half: low contrast on every channel
    planes = G.gray_pixel_planes(img)
    few = np.zeros(img.shape[:2], bool)
    few[::9, ::7] = True  # fewer than 1/8 of the pixels: the pointwise path
    _, low_few, _ = G.log_chroma_grayness(planes, delta=1e-4, need=few)
    _, low_all, _ = G.log_chroma_grayness(planes, delta=1e-4)
    assert low_few.any() and not low_few[~few].any()
    np.testing.assert_array_equal(low_few[few], low_all[few])


# --- parameters and small-image edge cases (issue 16) ---


@pytest.mark.parametrize("call, message", [
    (lambda i: M.msgp(i, npre_percent=0.0), "npre_percent must be in (0, 100], got 0.0"),
    (lambda i: M.msgp(i, npre_percent=101.0), "npre_percent must be in (0, 100], got 101.0"),
    (lambda i: M.msgp(i, bandwidth=0.0), "bandwidth must be > 0, got 0.0"),
    (lambda i: M.msgp(i, max_iterations=0), "max_iterations must be >= 1, got 0"),
])
def test_msgp_parameter_errors(call, message):
    with pytest.raises(ValueError) as info:
        call(mondrian() * LIGHT)
    assert str(info.value) == message


def test_angular_mean_shift_needs_a_point():
    from ccnord_usd.constancy.methods.msgp import angular_mean_shift

    with pytest.raises(ValueError, match=r"^angular_mean_shift needs at least one point$"):
        angular_mean_shift(np.zeros((0, 3)), np.zeros(0), 0.1)


def test_grayness_kernel_error_and_box7_of_images_smaller_than_its_wrap():
    """box7 is the 7x7 mean with circular borders (MATLAB imfilter 'circular'); an image under 3 pixels
    wide wraps more than once (numpy's wrap padding, by hand here)."""
    from numpy.lib.stride_tricks import sliding_window_view

    from ccnord_usd.constancy.methods._grayness import box7, derivative_kernels

    with pytest.raises(ValueError, match=r"^sigma must be > 0, got 0.0$"):
        derivative_kernels(0.0)
    g = np.random.Generator(np.random.PCG64(8))
    for shape in ((2, 5), (5, 2), (1, 1), (4, 9)):
        a = g.uniform(0.0, 1.0, shape)
        want = sliding_window_view(np.pad(a, 3, mode="wrap"), (7, 7)).mean(axis=(-2, -1))
        np.testing.assert_allclose(box7(a), want, rtol=1e-13, atol=0)
    assert (box7(np.zeros((2, 2))) == 0.0).all()


# --- properties that the mutation run asked for (issue 16) ---


def test_squared_derivative_at_every_pixel_edges_included():
    """At every pixel, the corners and edges (replicated) included, squared_derivative_at is conv2's
    ax^2 + ay^2 in the reference's order, bit for bit."""
    a = rng("gp:every").uniform(0.0, 1.0, (9, 11))
    k = _reference_kernel(0.5)
    p = np.pad(a, 2, mode="edge")
    full = _conv2_valid_octave_order(p, k) ** 2 + _conv2_valid_octave_order(p, k.T) ** 2
    np.testing.assert_array_equal(G.squared_derivative_at(a, np.arange(a.size)), full.ravel())


def test_log_chroma_grayness_flags_a_zero_in_any_channel_and_is_low_contrast_only_where_flat():
    """`zero`: pixels where any one channel is exactly 0 after the 7x7 mean (its whole window black in that
    channel).  `low` with the default delta 0: only pixels whose filtered channels have no derivative at all
    (a flat region), not the gently shaded ones."""
    h, w = 30, 40
    yy, xx = np.mgrid[0:h, 0:w]
    base = 0.3 + 0.2 * np.sin(xx / 5.0) * np.cos(yy / 6.0)
    for c in range(3):
        planes = np.stack([base * f for f in (1.0, 0.8, 0.6)])
        planes[c, 5:20, 5:20] = 0.0  # a black 15x15 block in one channel: windows inside it are all 0
        _, _, zero = G.log_chroma_grayness(planes)
        want = np.zeros((h, w), bool)
        want[8:17, 8:17] = True  # 7x7 windows that lie inside the block
        np.testing.assert_array_equal(zero, want)
    flat = np.stack([base * f for f in (1.0, 0.8, 0.6)])
    flat[:, :, 12:32] = 0.4  # a flat band: every derivative inside it is 0 exactly
    _, low, _ = G.log_chroma_grayness(flat)
    # columns 17..26: the 7x7 filter (3 each side) and then the 5x5 derivative kernel (2) stay in the band
    np.testing.assert_array_equal(low.any(axis=0), (np.arange(w) >= 17) & (np.arange(w) <= 26))
    assert low[:, 17:27].all()


@pytest.mark.parametrize("fn", [M.grayness_index, M.msgp], ids=["grayness_index", "msgp"])
def test_gray_pixel_methods_use_only_the_pixels_of_the_user_mask(fn):
    """Two gray, shaded halves under two lights: a mask keeping one half (away from the seam, which is not
    gray) gives that half's light; without the mask both lights' gray pixels compete."""
    yy, xx = np.mgrid[0:60, 0:100].astype(float)
    shade = 0.25 + 0.5 * (xx + yy) / 160.0
    blue = np.array([0.3, 0.5, 0.9])
    img = np.empty((60, 100, 3))
    img[:, :50] = shade[:, :50, None] * 0.6 * LIGHT
    img[:, 50:] = shade[:, 50:, None] * 0.6 * blue
    left = np.zeros(img.shape[:2], bool)
    left[:, :40] = True
    right = np.zeros_like(left)
    right[:, 60:] = True
    assert angle_deg(fn(img, left), LIGHT) < 1e-6
    assert angle_deg(fn(img, right), blue) < 1e-6


@pytest.mark.parametrize("fn", [M.grayness_index, M.msgp], ids=["grayness_index", "msgp"])
def test_gray_pixel_methods_drop_saturated_and_dark_pixels_at_their_levels(fn):
    """A gray shaded region under LIGHT and another under a blue light made either too bright (largest
    channel at or above the saturation level) or too dark (channel sum at or below the dark level): it is
    masked at the default levels, and wins when the levels let it in (the LIGHT half carries a red log-chroma
    gradient of 3e-9 per pixel: far above float64 round-off, so the exactly gray blue region is grayer)."""
    yy, xx = np.mgrid[0:60, 0:100].astype(float)
    shade = 1.0 + 0.5 * (xx + yy) / 160.0
    blue = np.array([0.3, 0.5, 0.9])
    for region in ("bright", "dark"):
        img = np.empty((60, 100, 3))
        img[:, :50] = shade[:, :50, None] * 0.3 * LIGHT
        img[:, :50, 0] *= 1.0 + 3e-9 * xx[:, :50]
        if region == "bright":  # largest channel in [0.96, 1.4]: at or above 0.95 everywhere
            img[:, 50:] = shade[:, 50:, None] * (0.96 / 0.9) * blue / 1.0
        else:  # channel sums in [0.02, 0.03]: at or below the dark level everywhere
            img[:, 50:] = shade[:, 50:, None] * (0.02 / 1.7) * blue
        assert angle_deg(fn(img), LIGHT) < 1e-5, region
        # (GI's low-contrast mask, |d| <= 1e-4, would also remove the dark region's gentle shading: delta 0)
        extra = {"delta": 0.0} if fn is M.grayness_index else {}
        lifted = fn(img, saturation_level=None) if region == "bright" else fn(img, dark_level=0.0, **extra)
        assert angle_deg(lifted, LIGHT) > 1.0, region


def _angular_map_by_hand(planes):
    """GetGreyidx_angular.m written out: log (zeros -> eps), DerivGauss magnitudes per channel (conv2 with
    replicated edges), zeros -> eps, angle to (1, 1, 1); flat pixels (all three < eps) get the largest angle;
    returns (raw angles, flat mask, 7x7 circular mean of the map)."""
    from numpy.lib.stride_tricks import sliding_window_view

    eps = np.finfo(float).eps
    k = _reference_kernel(0.5)
    w = k.shape[0] // 2
    m = []
    for c in range(3):
        lg = np.log(np.where(planes[c] == 0.0, eps, planes[c]))
        p = np.pad(lg, w, mode="edge")
        m.append(np.hypot(_conv2_valid_octave_order(p, k), _conv2_valid_octave_order(p, k.T)))
    m = np.stack(m)
    flat = (m < eps).all(axis=0)
    m = np.where(m == 0.0, eps, m)
    cosang = m.sum(axis=0) / (np.sqrt(3.0) * np.sqrt((m * m).sum(axis=0)))
    raw = np.arccos(np.clip(cosang, -1.0, 1.0))
    angle = raw.copy()
    angle[flat] = raw.max()
    return raw, flat, sliding_window_view(np.pad(angle, 3, mode="wrap"), (7, 7)).mean(axis=(-2, -1))


def test_angular_grayness_fast_and_reference_order_paths_are_the_written_out_map():
    """The three ways the port computes MSGP's angular map (the whole map, the fast unfiltered form used for
    ranking, and the reference-order recomputation at chosen pixels) all equal the map written out from its
    definition, on an image with texture, a flat region (all derivatives 0) and black pixels (log eps)."""
    img = _shaded_pair(40, 60) + rng("gp:angular").uniform(0.0, 0.05, (40, 60, 3))
    img[5:20, 35:55] = 0.4  # flat: every derivative 0 there, the map's largest angle
    img[30:34, 5:9, 1] = 0.0  # black in one channel: log(eps)
    # constant in some channels only (their derivative is ~0 there): not flat, unless all three are
    for chans, (y, x) in (((0,), (22, 2)), ((2,), (22, 14)), ((1, 2), (22, 26)), ((0, 2), (28, 40))):
        for c in chans:
            img[y : y + 9, x : x + 9, c] = 0.3
    planes = G.gray_pixel_planes(img)
    raw, flat, want = _angular_map_by_hand(planes)
    assert flat.any() and not flat.all()
    assert not flat[22:37, 2:49].any()  # the partly constant blocks are not flat
    np.testing.assert_allclose(G.angular_grayness(planes), want, rtol=0, atol=1e-12)
    fast, fast_raw = G.angular_grayness(planes, unfiltered=True)
    np.testing.assert_allclose(fast, want, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast_raw[~flat], raw[~flat], rtol=0, atol=1e-9)
    assert (fast_raw[flat] < 1e-6).all()  # before the replacement: the angle of (eps, eps, eps), 0
    ref = G.ReferenceOrderGrayness(planes)
    rows, cols = np.nonzero(np.ones(planes.shape[1:], bool))
    got_raw, got_flat = ref.raw_angle_at(rows, cols)
    np.testing.assert_array_equal(got_flat.reshape(flat.shape), flat)
    np.testing.assert_allclose(got_raw.reshape(raw.shape), raw, rtol=0, atol=1e-12)
    ref.flat_value = float(raw.max())
    np.testing.assert_allclose(ref.angle_at(rows, cols).reshape(raw.shape), np.where(flat, raw.max(), raw), atol=1e-12)
    np.testing.assert_allclose(ref.filtered_at(rows, cols).reshape(want.shape), want, rtol=0, atol=1e-12)
    some = (np.array([0, 39, 17, 3]), np.array([59, 0, 30, 3]))  # corners wrap around in the 7x7 mean
    np.testing.assert_allclose(ref.filtered_at(*some), want[some], rtol=0, atol=1e-12)
    logs = G.log_planes(planes)
    np.testing.assert_array_equal(logs, np.log(np.where(planes == 0.0, np.finfo(float).eps, planes)))
    assert logs is not planes and planes.min() == 0.0  # the input is not changed
    np.testing.assert_array_equal(G.angular_grayness(planes, logs=logs), G.angular_grayness(planes))


def test_number_of_gray_pixels_and_the_grayest_threshold_by_hand():
    assert G.number_of_gray_pixels(0.1, 120, 160) == 19  # floor(19.2)
    assert G.number_of_gray_pixels(1.0, 100, 100) == 100
    assert G.number_of_gray_pixels(100.0, 3, 4) == 12
    assert G.number_of_gray_pixels(0.5, 10, 10) == 1  # floor(0.5) = 0: at least one pixel
    assert G.number_of_gray_pixels(2.5, 4, 10) == 1  # exactly 1.0
    v = np.array([[0.3, 0.1], [0.2, 0.4]])
    assert [G.grayest_threshold(v, k) for k in (1, 2, 3, 4)] == [0.1, 0.2, 0.3, 0.4]
    assert G.grayest_threshold(v, 0) == 0.1 and G.grayest_threshold(v, 9) == 0.4  # clamped to 1..size


def _box7_by_hand(a):
    from numpy.lib.stride_tricks import sliding_window_view

    return sliding_window_view(np.pad(a, 3, mode="wrap"), (7, 7)).mean(axis=(-2, -1))


def _derivgauss_sq_by_hand(a, sigma):
    k = _reference_kernel(sigma)
    p = np.pad(a, k.shape[0] // 2, mode="edge")
    return _conv2_valid_octave_order(p, k) ** 2 + _conv2_valid_octave_order(p, k.T) ** 2


@pytest.mark.parametrize("sigma", [0.5, 1.0])
def test_log_chroma_grayness_written_out(sigma):
    """GPconstancy_GI.m's map from its definition: the 7x7 circular mean of each channel (exact zeros ->
    eps), GI = sqrt(|d log(r / s)|^2 + |d log(b / s)|^2) with s = r + g + b, and `low` = every channel's
    squared derivative of the filtered image <= delta^2, for the pixels of `need` (the full-image and the
    pixel-by-pixel paths)."""
    h, w = 40, 48
    g = rng("gp:gi-hand")
    planes = np.stack([np.full((h, w), 0.4), g.uniform(0.2, 0.8, (h, w)), g.uniform(0.2, 0.8, (h, w))])
    planes[1, :, :24] = 0.5  # green flat on the left half, blue flat on the top half: low on the top left only
    planes[2, :20, :] = 0.3
    sm = np.stack([_box7_by_hand(planes[c]) for c in range(3)])
    s = sm.sum(axis=0)
    gi_want = np.sqrt(_derivgauss_sq_by_hand(np.log(sm[0] / s), sigma) + _derivgauss_sq_by_hand(np.log(sm[2] / s), sigma))
    delta = 1e-9
    low_want = np.all([_derivgauss_sq_by_hand(sm[c], sigma) <= delta**2 for c in range(3)], axis=0)
    assert low_want.any() and not low_want[:, 30:].any() and not low_want[26:, :].any()
    gi, low, zero = G.log_chroma_grayness(planes, sigma, delta=delta)
    np.testing.assert_allclose(gi, gi_want, rtol=1e-9, atol=1e-13)
    np.testing.assert_array_equal(low, low_want)
    assert not zero.any()
    few = np.zeros((h, w), bool)
    few[::5, ::4] = True  # under 1/8 of the pixels: the later channels are tested pixel by pixel
    np.testing.assert_array_equal(G.log_chroma_grayness(planes, sigma, delta=delta, need=few)[1], low_want & few)
    # green and blue flat only in a small square (under 1/8 of the pixels): blue is tested pixel by pixel
    corner = planes.copy()
    corner[1:] = g.uniform(0.2, 0.8, (2, h, w))
    corner[1:, 4:24, 4:24] = 0.5
    sm = np.stack([_box7_by_hand(corner[c]) for c in range(3)])
    low_want = np.all([_derivgauss_sq_by_hand(sm[c], sigma) <= delta**2 for c in range(3)], axis=0)
    assert low_want.any()
    np.testing.assert_array_equal(G.log_chroma_grayness(corner, sigma, delta=delta)[1], low_want)


def test_derivgauss_kernel_widths_at_the_ends_of_its_search():
    """DerivGauss.m searches the half-width in 1..50: the largest whose Gaussian factor exceeds 1e-6, 1
    when none does (tiny sigma), 50 at most (large sigma)."""
    assert G.derivative_kernels(0.5)[0].size == 5
    assert G.derivative_kernels(0.1)[0].size == 3 and G.derivative_kernels(0.1)[1].size == 3
    assert G.derivative_kernels(10.0)[0].size == 101 and G.derivative_kernels(40.0)[1].size == 101
    assert G.derivative_kernels(2.0)[0].size == 2 * 10 + 1  # exp(-100 / 8) = 3.7e-6 > 1e-6 > exp(-121 / 8)


def _tinted_blue_and_gray_patch(h=100, w=100, patch=(38, 62, 38, 62)):
    """A shaded scene under a blue light with a red log-chroma gradient of 3e-9 per pixel (nearly gray) and
    one exactly gray 24x24 patch under LIGHT: its 8x8 core (less 3 + 2 + 3 pixels each side for the 7x7
    filter, the 5x5 derivative and the 7x7 filter of the map) is the grayest."""
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    shade = 0.3 + 0.4 * (xx + yy) / (h + w)
    img = shade[..., None] * np.array([0.3, 0.5, 0.9])
    img[..., 0] *= 1.0 + 3e-9 * xx
    y0, y1, x0, x1 = patch
    img[y0:y1, x0:x1] = shade[y0:y1, x0:x1, None] * 0.8 * LIGHT
    return img


def test_grayness_index_averages_its_default_0_1_percent():
    """100 x 100 pixels: N = 10 at the default 0.1 %, all inside the gray patch's 64 core pixels; at
    1.1 % (110) the nearly gray blue surround joins."""
    img = _tinted_blue_and_gray_patch()
    assert angle_deg(M.grayness_index(img), LIGHT) < 1e-5
    assert angle_deg(M.grayness_index(img, npre_percent=1.1), LIGHT) > 1.0


def test_grayness_index_levels_remove_pixels_at_the_level_like_a_mask():
    """Pixels whose largest channel equals the saturation level, or whose channel sum equals the dark
    level (dyadic values: exact sums), are removed exactly as a user mask removing them would."""
    g = rng("gp:levels")
    img = g.uniform(0.2, 0.8, (40, 50, 3))
    img[:, :25, 0] = 0.95  # the largest channel is exactly the saturation level
    sat = img.max(axis=2) >= 0.95
    np.testing.assert_array_equal(M.grayness_index(img), M.grayness_index(img, ~sat, saturation_level=None))
    assert angle_deg(M.grayness_index(img), M.grayness_index(img, saturation_level=None)) > 0.05
    t = np.arange(25)[None, :] / 16384.0  # a smooth dyadic ramp: far grayer than the random left half
    dark = img.copy()
    dark[:, 25:, 0] = 1 / 64 + t
    dark[:, 25:, 1] = 1 / 64 - t
    dark[:, 25:, 2] = 1 / 128  # every sum exactly 5/128
    level = 5 / 128
    s = dark[..., 0] + dark[..., 1] + dark[..., 2]
    assert (s[:, 25:] == level).all()
    kw = {"saturation_level": None, "delta": 1e-6}  # (the ramp's derivatives, ~3e-5, are above this delta)
    got = M.grayness_index(dark, dark_level=level, **kw)
    np.testing.assert_array_equal(got, M.grayness_index(dark, s > level, dark_level=-1.0, **kw))
    assert angle_deg(got, M.grayness_index(dark, dark_level=-1.0, **kw)) > 0.05


def test_grayness_index_with_every_pixel_masked_ranks_every_pixel():
    """Every pixel at or above the saturation level: the documented fallback ranks them all (the gray patch
    still wins), instead of averaging everything."""
    img = _tinted_blue_and_gray_patch()
    img = img * (0.96 / img.max(axis=2).min())  # an exposure that puts every pixel's largest channel >= 0.96
    assert (img.max(axis=2) >= 0.95).all()
    assert angle_deg(M.grayness_index(img), LIGHT) < 1e-5


def test_grayness_index_keeps_candidates_next_to_masked_pixels():
    """Every other column masked: each candidate's 7x7 window holds masked pixels (at the map's largest
    value), yet candidates still rank below masked pixels and are chosen; on a gray scene they give LIGHT."""
    yy, xx = np.mgrid[0:60, 0:80].astype(float)
    img = (0.3 + 0.4 * (xx + yy) / 140.0)[..., None] * LIGHT
    mask = np.zeros((60, 80), bool)
    mask[:, ::2] = True
    assert angle_deg(M.grayness_index(img, mask), LIGHT) < 1e-6


def _window_by_hand(points, mean, band):
    """The reference's window: angle(m, p) * |m - p|^2 < band, the angle from the unit vectors' dot product."""
    u = points / np.linalg.norm(points, axis=1, keepdims=True)
    mn = mean / np.linalg.norm(mean)
    ang = np.arccos(np.minimum(u @ mn, 1.0))
    return np.flatnonzero(ang * ((points - mean) ** 2).sum(axis=1) < band)


def _edge_of_window(mean, band, rng_):
    """Points just inside and just outside the window of `mean`: at angles t around the largest t* with
    t* |m|^2 sin^2 t* = band (from below, where |m - p| = |m| sin t is smallest: p the projection of m)."""
    from scipy.optimize import brentq

    msq = float(mean @ mean)
    limit = band / msq
    mn = mean / np.sqrt(msq)
    ortho = np.cross(mn, [0.0, 0.0, 1.0] if abs(mn[2]) < 0.9 else [1.0, 0.0, 0.0])
    ortho /= np.linalg.norm(ortho)
    t_star = brentq(lambda t: t * np.sin(t) ** 2 - limit, 0.0, np.pi / 2) if limit < np.pi / 2 else np.pi / 2
    pts = []
    for t in t_star * np.linspace(0.95, 1.05, 41):
        for stretch in (1.0, 1.0 + 1e-3, 0.999, 3.0):
            r = np.sqrt(msq) * np.cos(t) * stretch
            p = r * (np.cos(t) * mn + np.sin(t) * ortho)
            if (p > 0).all():
                pts.append(p)
    pts += list(rng_.uniform(0.0, 1.0, (200, 3)) * max(np.sqrt(msq) * 1.5, 0.5))
    pts += list(mean * rng_.uniform(0.2, 3.0, (100, 3)))  # around the mean, whatever its length
    return np.array(pts)


def test_mean_shift_window_is_the_reference_test_for_every_mean():
    """_Window.inside prunes by a cone first (a speed-up); it must select exactly the points that pass the
    reference's test, for means of any length (long: a narrow cone; tiny: no pruning), near the cone's edge
    too, and also when asked for means of different lengths one after another (its cache)."""
    from ccnord_usd.constancy.methods.msgp import _Window

    g = rng("gp:window")
    band = 0.01 * 0.1
    for mean in ([0.5, 0.6, 0.62], [0.9, 0.3, 0.2], [0.05, 0.04, 0.06], [0.012, 0.01, 0.011], [1.0, 1.0, 1.0],
                 [0.3, 0.31, 0.29], [0.0004, 0.0005, 0.0003]):
        mean = np.array(mean)
        pts = _edge_of_window(mean, band, g)
        want = _window_by_hand(pts, mean, band)
        assert 0 < want.size < len(pts)
        window = _Window(pts, band)
        np.testing.assert_array_equal(window.inside(mean), want)
        for other in (mean * 0.5, mean * 2.0, mean):  # lengths cached one after another
            np.testing.assert_array_equal(window.inside(other), _window_by_hand(pts, other, band))
    # one point inside the cone but far outside the window (too long): nothing is inside
    mean = np.array([0.5, 0.6, 0.62])
    far = _Window(np.array([[1.5, 1.8, 1.9]]), band)
    assert _window_by_hand(far.p.T, mean, band).size == 0 and far.inside(mean).size == 0


def test_mean_shift_helpers_angle_distance_and_unit():
    from ccnord_usd.constancy.methods.msgp import _angle, _distance, _unit

    a = np.array([0.6, 0.0, 0.8])
    b = np.array([0.0, 0.6, 0.8])
    assert _angle(a, b) == pytest.approx(math.acos(0.64), abs=1e-15)
    assert _angle(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])) == pytest.approx(math.pi / 2, abs=1e-15)
    assert _angle(np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])) == pytest.approx(math.pi, abs=1e-15)
    assert _angle(a, a * (1 + 1e-16)) == 0.0  # a dot product just above 1: 0, not NaN
    assert _distance(a, b) == pytest.approx(math.sqrt(0.72) * math.acos(0.64), rel=1e-14)
    assert _distance(a, a) == 0.0
    np.testing.assert_allclose(_unit(np.array([3.0, 0.0, 4.0])), [0.6, 0.0, 0.8], atol=1e-15)
    z = np.zeros(3)
    out = _unit(z)
    assert out is not z and not out.any()  # a zero vector stays zero (normc), as a copy


def test_msgp_map_masks_after_the_filter_at_the_levels_and_the_user_mask():
    """masked_gray_pixel_map: the pixels outside the user mask, with largest channel == or > the saturation
    level, with channel sum == or < the dark level, take the filtered map's largest value; the others keep
    their filtered values."""
    from ccnord_usd.constancy.methods.msgp import masked_gray_pixel_map

    g = rng("gp:msgp-mask")
    planes = g.uniform(0.2, 0.8, (3, 30, 40))
    planes[:, 2:6, 2:6] = 0.0625  # sum exactly 0.1875
    planes[0, 10:14, 10:14] = 0.9  # largest channel exactly the level below
    user = np.ones((30, 40), bool)
    user[20:, 30:] = False
    free = G.angular_grayness(planes)
    got = masked_gray_pixel_map(planes, user, saturation_level=0.9, dark_level=0.1875)
    removed = ~user | (planes.max(axis=0) >= 0.9) | (planes.sum(axis=0) <= 0.1875)
    assert removed[2:6, 2:6].all() and removed[10:14, 10:14].all() and removed[20:, 30:].all()
    np.testing.assert_array_equal(got[removed], free.max())
    np.testing.assert_array_equal(got[~removed], free[~removed])
    np.testing.assert_array_equal(masked_gray_pixel_map(planes, saturation_level=None, dark_level=-1.0), free)


def test_mean_shift_counts_seeds_iterations_and_empty_windows():
    """Small point sets worked by hand (bandwidth 0.1: window angle * |m - p|^2 < 1e-3, stop when
    |m' - m| * angle(m', m) < 1e-4, merge below 0.05)."""
    d = np.array([0.6, 0.0, 0.8])
    # identical unit points: the first window holds them all and its mean is the seed itself: 1 seed that
    # stops after 1 iteration, every point in cluster 0 at that direction
    same = np.tile(d, (5, 1))
    res = angular_mean_shift(same, np.zeros(5), 0.1)
    assert (res.seeds, res.iterations, res.empty_windows) == (1, 1, 0)
    assert (res.labels == 0).all() and len(res.centres) == 1
    np.testing.assert_allclose(res.centres[0], d, atol=1e-15)
    # two short points 0.2 rad apart: both in the first window (0.2 * (0.1 * 0.2)^2 = 8e-5), but their unit
    # mean is 0.9 away from both (0.1 * 0.81 > 1e-3): the second window is empty, the seed ends there
    e = np.array([0.6 * math.cos(0.2) - 0.8 * math.sin(0.2), 0.0, 0.6 * math.sin(0.2) + 0.8 * math.cos(0.2)])
    short = 0.1 * np.stack([d, e])
    res = angular_mean_shift(short, np.array([0.0, 1.0]), 0.1)
    assert (res.seeds, res.iterations, res.empty_windows) == (1, 2, 1) and (res.labels == 0).all()
    # at most max_iterations per seed
    res = angular_mean_shift(short, np.array([0.0, 1.0]), 0.1, max_iterations=1)
    assert (res.seeds, res.iterations, res.empty_windows) == (1, 1, 0) and (res.labels == 0).all()
    # the grayest point seeds first even when it is alone: 3 seeds for 2 clusters and one isolated point;
    # the isolated point is its own cluster
    a, b = np.array([0.7, 0.5, 0.3]), np.array([0.3, 0.5, 0.8])
    lone = np.array([0.2, 0.9, 0.1])
    pts = np.vstack([lone / np.linalg.norm(lone), np.tile(a / np.linalg.norm(a), (4, 1)), np.tile(b / np.linalg.norm(b), (3, 1))])
    res = angular_mean_shift(pts, np.array([0.0, 1, 1, 1, 1, 2, 2, 2]), 0.1)
    assert res.seeds == 3 and len(res.centres) == 3
    assert len(set(res.labels[1:5])) == 1 and len(set(res.labels[5:])) == 1
    assert len({res.labels[0], res.labels[1], res.labels[5]}) == 3
    np.testing.assert_allclose(res.centres[res.labels[0]], lone / np.linalg.norm(lone), atol=1e-15)


def _exact_msgp_map(planes, excluded):
    """MSGP's masked map with every pixel in the reference's summation order (ReferenceOrderGrayness, checked
    against the written-out map above): flat pixels at the largest raw angle, masked ones at the map's largest
    value."""
    ref = G.ReferenceOrderGrayness(planes)
    h, w = planes.shape[1:]
    rows, cols = np.nonzero(np.ones((h, w), bool))
    raw, _ = ref.raw_angle_at(rows, cols)
    ref.flat_value = float(raw.max())
    box = ref.filtered_at(rows, cols).reshape(h, w)
    box[excluded] = box.max()
    return box


@pytest.mark.parametrize("saturated, npre", [(False, 1.0), (False, 90.0), (True, 90.0), (True, 65.0), (True, 5.0)])
def test_msgp_candidates_are_those_of_the_exact_map(saturated, npre):
    """Whatever share of pixels is asked for (up to the masked ones, which then tie at the map's largest
    value) and however much of the image is masked, the candidates and their map values are those of the map
    computed entirely in the reference's order."""
    img = fidelity_mondrian()
    if saturated:
        img[:, 80:] = 1.0  # half the image masked (saturated), next to gray and flat pixels
    planes = G.gray_pixel_planes(img)
    excluded = (planes.max(axis=0) >= 0.95) | (planes.sum(axis=0) <= 8 / 255)
    cm = _exact_msgp_map(planes, excluded).ravel(order="F")
    k = G.number_of_gray_pixels(npre, 120, 160)
    chosen = candidate_indices(cm, k)
    rgb, grey = msgp_candidates(planes, npre_percent=npre)
    np.testing.assert_array_equal(grey, cm[chosen])
    want_rgb = np.stack([planes[c].ravel(order="F")[chosen] for c in range(3)], axis=1)
    np.testing.assert_array_equal(rgb, want_rgb[(want_rgb != 0).any(axis=1)])


def test_msgp_edge_parameters_are_accepted_and_npre_is_passed_on():
    img = mondrian(48, 64, 8, purpose="msgp-edge") * LIGHT
    for kw in ({"npre_percent": 100.0}, {"max_iterations": 1}, {"npre_percent": 100.0, "max_iterations": 1}):
        e = M.msgp(img, **kw)
        assert e.shape == (3,) and np.isfinite(e).all() and abs(np.linalg.norm(e) - 1) < 1e-12
    planes = G.gray_pixel_planes(img)
    for npre in (3.0, 20.0):  # msgp averages the largest cluster of exactly msgp_candidates(npre_percent=npre)
        rgb, grey = msgp_candidates(planes, npre_percent=npre)
        res = angular_mean_shift(rgb / rgb.max(), grey, 0.1)
        big = np.argmax(np.bincount(res.labels))
        np.testing.assert_allclose(M.msgp(img, npre_percent=npre), _unit_rows(rgb[res.labels == big].mean(axis=0)), atol=1e-12)
    assert angle_deg(M.msgp(img, npre_percent=20.0), M.msgp(img)) > 0.01


def _unit_rows(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def test_msgp_candidates_levels_at_equality_are_masks():
    """In the reference-order map too, a pixel whose largest channel equals the saturation level, or whose
    channel sum equals the dark level, is masked exactly like a user mask removing it."""
    img = fidelity_mondrian()
    planes = G.gray_pixel_planes(img).copy() * 0.5 + 0.1  # nothing clipped or dark
    g = rng("gp:msgp-levels")
    planes[0, 30:50, 60:90] = 0.625  # red exactly the level, green and blue textured below it
    planes[1:, 30:50, 60:90] = g.uniform(0.2, 0.6, (2, 20, 30))
    t = np.arange(30)[None, :] / 16384.0  # dyadic: every sum exactly 5/128
    planes[0, 60:80, 20:50], planes[1, 60:80, 20:50], planes[2, 60:80, 20:50] = 1 / 64 + t, 1 / 64 - t, 1 / 128
    for kw, removed in (({"saturation_level": 0.625, "dark_level": -1.0}, planes.max(axis=0) >= 0.625),
                        ({"saturation_level": None, "dark_level": 5 / 128}, planes.sum(axis=0) <= 5 / 128)):
        assert removed.sum() == 600
        got = msgp_candidates(planes, npre_percent=30.0, **kw)
        want = msgp_candidates(planes, ~removed, npre_percent=30.0, saturation_level=None, dark_level=-1.0)
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)
        free = msgp_candidates(planes, npre_percent=30.0, saturation_level=None, dark_level=-1.0)
        assert free[0].shape != got[0].shape or not np.array_equal(free[0], got[0])  # the level matters here
