"""Angular errors of known vectors, summary statistics, and the corrected-image CIEDE2000."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccnord_usd.constancy.ciede2000 import FLOAT32_MEAN_BOUND
from ccnord_usd.constancy.metrics import (
    delta_e_corrected,
    recovery_angular_error,
    reproduction_angular_error,
    von_kries_correct,
)
from ccnord_usd.constancy.statistics import summarize
from tests.test_constancy_scenes import LIGHT, mondrian, under


@pytest.mark.parametrize(
    "a, b, expected",
    [
        ((1, 0, 0), (0, 1, 0), 90.0),
        ((1, 0, 0), (1, 1, 0), 45.0),
        ((1, 1, 1), (1, 1, 1), 0.0),
        ((1, 1, 1), (3, 3, 3), 0.0),
        ((1, 2, 3), (1e300, 2e300, 3e300), 0.0),
        ((1e-300, 2e-300, 3e-300), (1, 2, 3), 0.0),
        ((1, 0, 0), (0, 0, 1), 90.0),
        ((1, 1, 0), (0, 0, 1), 90.0),
        ((1, 1, 1), (1, 0, 0), math.degrees(math.acos(1 / math.sqrt(3)))),
    ],
)
def test_recovery_error_of_known_vectors(a, b, expected):
    got = recovery_angular_error(np.array(a, float), np.array(b, float))
    assert math.isfinite(got)
    assert got == pytest.approx(expected, abs=1e-6)


def test_parallel_vectors_give_exact_zero_not_nan():
    v = np.array([0.3, 0.7, 0.1])
    for s in (1.0, 7.0, 1e-12, 1e12):
        assert recovery_angular_error(v * s, v) < 1e-9
        assert reproduction_angular_error(v * s, v) < 1e-9
    assert recovery_angular_error(v, v) == 0.0


def test_reproduction_error_known_value():
    # e = (1,1,1), e_hat = (1,1,2): reproduced white w = (1,1,0.5)
    expected = math.degrees(math.acos(2.5 / (math.sqrt(2.25) * math.sqrt(3))))
    assert reproduction_angular_error(np.array([1, 1, 2.0]), np.array([1, 1, 1.0])) == pytest.approx(expected, abs=1e-9)


def test_zero_channel_estimate_is_finite():
    err = reproduction_angular_error(np.array([1.0, 0.5, 0.0]), np.array([1.0, 0.5, 0.2]))
    assert math.isfinite(err) and err > 0
    assert math.isfinite(recovery_angular_error(np.array([1.0, 0.5, 0.0]), np.array([1.0, 0.5, 0.2])))


def test_zero_estimate_is_neutral_and_bad_truth_rejected():
    assert recovery_angular_error(np.zeros(3), np.ones(3)) == pytest.approx(0.0, abs=1e-6)
    with pytest.raises(ValueError):
        recovery_angular_error(np.ones(3), np.zeros(3))
    with pytest.raises(ValueError):
        recovery_angular_error(np.array([np.nan, 1, 1]), np.ones(3))
    with pytest.raises(ValueError):
        reproduction_angular_error(np.ones(3), np.array([1, -1, 1.0]))


def test_errors_broadcast():
    est = np.array([[1, 0, 0], [0, 1, 0]], float)
    np.testing.assert_allclose(recovery_angular_error(est, np.array([1.0, 0, 0])), [0, 90], atol=1e-9)


def test_summary_statistics_known_values():
    s = summarize(np.arange(1, 9, dtype=float))  # quartiles 2.75, 4.5, 6.25
    assert s.mean == 4.5 and s.median == 4.5
    assert s.trimean == pytest.approx((2.75 + 2 * 4.5 + 6.25) / 4)
    assert s.best25 == pytest.approx(1.5)  # mean of 1, 2 (<= 2.75)
    assert s.worst25 == pytest.approx(7.5)  # mean of 7, 8 (>= 6.25), not of <= P75
    assert s.n == 8
    one = summarize([3.0])
    assert one.best25 == one.worst25 == one.trimean == 3.0
    with pytest.raises(ValueError):
        summarize([])
    with pytest.raises(ValueError):
        summarize([1.0, np.nan])


def test_von_kries_with_zero_channel_is_finite():
    img = np.ones((2, 2, 3))
    out = von_kries_correct(img, np.array([1.0, 0.5, 0.0]))
    assert np.isfinite(out).all()


def test_delta_e_zero_for_exact_or_scaled_estimate_and_positive_otherwise():
    can = mondrian(40, 50)
    img = under(LIGHT, can)
    assert delta_e_corrected(img, LIGHT, LIGHT, can) == pytest.approx(0.0, abs=1e-9)
    assert delta_e_corrected(img, 5.0 * LIGHT, LIGHT, can) == pytest.approx(0.0, abs=1e-9)
    wrong = delta_e_corrected(img, np.array([1.0, 1.0, 1.0]), LIGHT, can)
    assert wrong > 3.0
    # Without the canonical image the reference is the ground-truth-corrected image itself.
    assert delta_e_corrected(img, LIGHT, LIGHT) == pytest.approx(0.0, abs=1e-9)


def test_delta_e_ignores_brightness():
    can = mondrian(30, 30)
    img = under(LIGHT, can)
    # A 4x brighter test image corrected with the exact light still matches (exposure normalised).
    assert delta_e_corrected(img * 4, LIGHT, LIGHT, can) == pytest.approx(0.0, abs=1e-9)


def test_delta_e_counts_only_lit_pixels():
    can = mondrian(30, 30)
    can[:, :15] = 0.0  # a black shadow half
    img = under(LIGHT, can)
    est = np.array([1.0, 0.7, 0.5])
    lit_only = delta_e_corrected(img[:, 15:], est, LIGHT, can[:, 15:])
    assert delta_e_corrected(img, est, LIGHT, can) == pytest.approx(lit_only, rel=1e-9)


# --------------------------------------------------------------------------- worked by hand (issue 16)


def test_summary_is_computed_in_float64_and_names_bad_input():
    # float16: 2048 + 1 rounds back to 2048 (spacing 2 there), so a float16 mean would give 512, not 512.75
    s = summarize(np.array([2048, 1, 1, 1], np.float16))
    assert s.mean == 512.75
    assert summarize(np.array([[1.0, 2.0], [3.0, 4.0]])).n == 4  # any shape, raveled
    d = summarize(np.arange(1, 9, dtype=float)).as_dict()
    assert d == {"n": 8, "mean": 4.5, "median": 4.5, "trimean": 4.5, "best25": 1.5, "worst25": 7.5}
    with pytest.raises(ValueError, match=r"^no errors to summarise$"):
        summarize([])
    with pytest.raises(ValueError, match=r"^2 error value\(s\) are NaN or Inf$"):
        summarize([1.0, np.nan, 2.0, np.inf, 3.0])


def _acos_deg(a, b) -> float:
    """Angle by the arccos formula in float64 (an independent route from the module's atan2)."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def test_angular_errors_are_float64_whatever_the_input_dtype():
    # float16 holds ~3 digits: an angle computed in float16 would be off by ~0.05 deg
    est = np.array([1.0, 0.3, 0.1], np.float16)
    truth = np.array([0.5, 0.45, 0.2], np.float16)
    want = _acos_deg(est, truth)  # of the float16 values themselves, in float64
    got = recovery_angular_error(est, truth)
    assert type(got) is float
    assert got == pytest.approx(want, abs=1e-9)  # acos near 10 deg: ~1e-14 deg rounding
    w = truth.astype(np.float64) / est.astype(np.float64)  # the reproduced white, by hand
    assert reproduction_angular_error(est, truth) == pytest.approx(_acos_deg(w, np.ones(3)), abs=1e-9)
    assert type(reproduction_angular_error(est, truth)) is float


def test_errors_broadcast_per_row_for_both_errors():
    est = np.array([[1.0, 0.5, 0.25], [0.2, 0.4, 1.0]])
    truth = np.array([[0.5, 0.5, 0.5], [1.0, 1.0, 0.1]])  # two rows (not three: catches axis mix-ups)
    rec = recovery_angular_error(est, truth)
    rep = reproduction_angular_error(est, truth)
    assert isinstance(rec, np.ndarray) and rec.shape == (2,)
    assert isinstance(rep, np.ndarray) and rep.shape == (2,)
    for i in range(2):
        assert rec[i] == pytest.approx(_acos_deg(est[i], truth[i]), abs=1e-9)
        assert rep[i] == pytest.approx(_acos_deg(truth[i] / est[i], np.ones(3)), abs=1e-9)
    # one estimate against two truths of very different scale: still per row
    rec2 = recovery_angular_error(est[0], truth * np.array([[1e-8], [1e8]]))
    np.testing.assert_allclose(rec2, [_acos_deg(est[0], truth[0]), _acos_deg(est[0], truth[1])], atol=1e-9)


def test_zero_estimate_is_neutral_per_row_without_warnings():
    import warnings

    truth = np.array([1.0, 0.0, 0.0])
    neutral = math.degrees(math.acos(1 / math.sqrt(3)))  # (1,1,1) vs (1,0,0): 54.7356 deg
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the zero-divisor is guarded, not computed and discarded
        assert recovery_angular_error(np.zeros(3), truth) == pytest.approx(neutral, abs=1e-9)
        both = recovery_angular_error(np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]]), truth)
    np.testing.assert_allclose(both, [neutral, 0.0], atol=1e-9)
    # as a divisor, the neutral estimate is (1, 1, 1): von Kries leaves the image unchanged
    img = np.random.Generator(np.random.PCG64(2)).random((3, 4, 3))
    assert np.array_equal(von_kries_correct(img, np.zeros(3)), img)


def test_bad_vectors_are_named():
    good = np.ones(3)
    with pytest.raises(ValueError, match=r"^estimate must have a last axis of length 3, got shape \(2,\)$"):
        recovery_angular_error(np.ones(2), good)
    with pytest.raises(ValueError, match=r"^ground truth must have a last axis of length 3, got shape \(4,\)$"):
        recovery_angular_error(good, np.ones(4))
    with pytest.raises(ValueError, match=r"^estimate contains NaN or Inf$"):
        reproduction_angular_error(np.array([1.0, np.inf, 1.0]), good)
    with pytest.raises(ValueError, match=r"^ground truth contains NaN or Inf$"):
        recovery_angular_error(good, np.array([1.0, np.nan, 1.0]))
    with pytest.raises(ValueError, match=r"^ground-truth illuminant has a negative component$"):
        recovery_angular_error(good, np.array([1.0, -1e-9, 1.0]))
    with pytest.raises(ValueError, match=r"^ground-truth illuminant is a zero vector$"):
        recovery_angular_error(good, np.zeros(3))
    # a zero truth among good ones is caught row by row, not hidden by another row's maximum
    with pytest.raises(ValueError, match="zero vector"):
        recovery_angular_error(good, np.array([[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]))


def test_von_kries_divides_per_channel():
    img = np.random.Generator(np.random.PCG64(5)).random((2, 3, 3)).astype(np.float32)
    out = von_kries_correct(img, np.array([2.0, 1.0, 0.5]))  # scaled to (1, 0.5, 0.25): divide by it
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, img.astype(np.float64) * np.array([1.0, 2.0, 4.0]))


def _strip(n: int = 40):
    """A one-row strip (order of pixels kept when sliced) of random colours and its image under LIGHT."""
    can = np.random.Generator(np.random.PCG64(9)).uniform(0.05, 0.9, (1, n, 3))
    return can, under(LIGHT, can).astype(np.float64)


def test_delta_e_uses_the_given_reference_and_the_canonicals_mask():
    from ccnord_usd.constancy.metrics import reference_for

    can, img = _strip()
    est = np.array([1.0, 0.8, 0.6])
    full = delta_e_corrected(img, est, LIGHT, can)
    # the cached reference is used as given: one built for the true light gives the true-light score
    ref = reference_for(img, LIGHT, can)
    assert delta_e_corrected(img, est, np.array([0.1, 1.0, 0.1]), reference_lab=ref) == full
    # a canonical that is black on the left half: only the right half counts, exposure from it
    dark = can.copy()
    dark[:, :20] = 0.0
    right = delta_e_corrected(img[:, 20:], est, LIGHT, can[:, 20:])
    assert delta_e_corrected(img, est, LIGHT, dark) == right
    assert abs(right - full) > 1e-3  # the halves differ, so the mask matters
    # no canonical: the reference is the truth-corrected image, every lit pixel counts
    assert delta_e_corrected(img, est, LIGHT) != right


def test_delta_e_luminance_floor_is_relative_to_the_brightest_reference_pixel():
    from ccnord_usd.constancy.metrics import LUMINANCE_FLOOR

    can, img = _strip()
    est = np.array([1.0, 0.8, 0.6])
    bright = can * 50.0  # top luminance ~ 40: the floor is ~0.04
    dim = bright.copy()
    dim[:, :10] *= 0.5 * LUMINANCE_FLOOR * 50.0 / bright[:, :10].max()  # those pixels well below the floor
    kept = delta_e_corrected(img[:, 10:], est, LIGHT, dim[:, 10:])
    assert delta_e_corrected(img, est, LIGHT, dim) == kept


def test_delta_e_ignores_brightness_for_a_wrong_estimate_too():
    can, img = _strip()
    est = np.array([1.0, 0.8, 0.6])
    base = delta_e_corrected(img, est, LIGHT, can)
    base64 = delta_e_corrected(img, est, LIGHT, can, dtype=np.float64)
    assert base > 1.0
    # a rescaled test image: both corrections are brought to the canonical's mean luminance, so only
    # rounding changes (~1e-15 relative; 1e-9 leaves room for the cube roots of CIELAB)
    for k in (0.01, 0.5, 4.0, 300.0):
        assert delta_e_corrected(img * k, est, LIGHT, can, dtype=np.float64) == pytest.approx(base64, rel=1e-9)
        # the default float32 CIELAB/CIEDE2000: within its documented bound of float64
        assert delta_e_corrected(img * k, est, LIGHT, can) == pytest.approx(base64, abs=FLOAT32_MEAN_BOUND)
    # ...while the canonical sets the exposure: a brighter canonical changes L* and the score
    assert abs(delta_e_corrected(img, est, LIGHT, can * 4.0) - base) > 0.1


def _plain_delta_e(img, est, truth):
    """Mean CIEDE2000 over all pixels of the two von Kries corrections, the estimate's brought to the
    truth-corrected image's mean luminance (the reference when there is no usable canonical)."""
    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab, rec709_luminance

    flat = img.reshape(-1, 3)
    a = flat / (np.asarray(est) / np.max(est))
    b = flat / (np.asarray(truth) / np.max(truth))
    a = a * (rec709_luminance(b).mean() / rec709_luminance(a).mean())
    return float(delta_e_ciede2000(linear_rec709_to_lab(a), linear_rec709_to_lab(b)).mean())


def test_delta_e_with_a_black_or_negative_reference_is_unscaled_and_finite():
    can, img = _strip()
    est = np.array([1.0, 0.8, 0.6])
    # a black canonical: nothing to scale to, every finite pixel counts, the truth-corrected image is the reference
    plain = _plain_delta_e(img, est, LIGHT)
    black = delta_e_corrected(img, est, LIGHT, np.zeros_like(can), dtype=np.float64)
    assert black == pytest.approx(plain, rel=1e-12)
    assert delta_e_corrected(img, est, LIGHT, np.zeros_like(can)) == pytest.approx(plain, abs=FLOAT32_MEAN_BOUND)
    # a canonical of negative luminance (noise on black): likewise
    neg = -can * np.linspace(1e-6, 1.0, can.shape[1])[None, :, None]
    assert delta_e_corrected(img, est, LIGHT, neg, dtype=np.float64) == pytest.approx(plain, rel=1e-12)
    assert delta_e_corrected(img, est, LIGHT, neg) == pytest.approx(plain, abs=FLOAT32_MEAN_BOUND)
    # a black test image under a lit canonical: both corrections black, finite score 0
    with np.errstate(all="raise"):
        assert delta_e_corrected(np.zeros_like(img), est, LIGHT, can) == 0.0


def test_delta_e_skips_non_finite_pixels_of_image_or_reference():
    can, img = _strip()
    est = np.array([1.0, 0.8, 0.6])
    want = delta_e_corrected(img[:, 1:], est, LIGHT, can[:, 1:])
    bad_img = img.copy()
    bad_img[0, 0, 1] = np.nan
    bad_can = can.copy()
    bad_can[0, 0, 2] = np.inf
    assert delta_e_corrected(bad_img, est, LIGHT, can) == want
    assert delta_e_corrected(img, est, LIGHT, bad_can) == want
    with pytest.raises(ValueError, match=r"^no finite pixels to compare$"):
        delta_e_corrected(np.full_like(img, np.nan), est, LIGHT, can)


def test_delta_e_shape_errors_are_named():
    can, img = _strip()
    with pytest.raises(ValueError, match=r"^expected an \(H, W, 3\) image, got shape \(1, 40\)$"):
        delta_e_corrected(img[..., 0], LIGHT, LIGHT)
    with pytest.raises(ValueError, match=r"^expected an \(H, W, 3\) image, got shape \(1, 40, 2\)$"):
        delta_e_corrected(img[..., :2], LIGHT, LIGHT)
    with pytest.raises(ValueError, match=r"^expected an \(H, W, 3\) image, got shape \(1, 10, 12\)$"):
        delta_e_corrected(np.ones((1, 10, 12)), LIGHT, LIGHT)
    with pytest.raises(ValueError, match=r"^canonical image shape \(1, 39, 3\) differs from the test image's \(1, 40, 3\)$"):
        delta_e_corrected(img, LIGHT, LIGHT, can[:, 1:])


# --------------------------------------------------------------------------- float32 fused path (issue 9)


def _noisy_render_like(h: int = 60, w: int = 70):
    """A Mondrian under LIGHT with shading, a black band, dark (CIELAB-linear-segment) pixels and noise."""
    g = np.random.Generator(np.random.PCG64(91))
    can = mondrian(h, w) * np.linspace(0.02, 1.0, w)[None, :, None]
    can[:5] = 0.0
    can[5:8] *= 1e-3
    img = under(LIGHT, can) + g.normal(0.0, 0.01, (h, w, 3))
    return can, img.astype(np.float32)


def test_delta_e_float32_is_within_its_bound_of_float64_and_of_the_plain_formula():
    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab, rec709_luminance
    from ccnord_usd.constancy.metrics import floored_estimate, reference_for

    can, img = _noisy_render_like()
    ref32, ref64 = reference_for(img, LIGHT, can), reference_for(img, LIGHT, can, dtype=np.float64)
    assert ref32.pixels.dtype == np.float32 and ref64.lab.dtype == np.float64
    np.testing.assert_array_equal(ref32.idx, ref64.idx)
    # the former float64 path written out: counted pixels, divide, mean luminance, Lab, CIEDE2000
    px = img.reshape(-1, 3).astype(np.float64)[ref64.idx]
    gt = px / floored_estimate(LIGHT)
    gt *= ref64.target_y / rec709_luminance(gt).mean()
    worst = 0.0
    for est in ([1.0, 0.8, 0.6], [0.3, 1.0, 0.2], [1.0, 1.0, 1.0], [0.05, 0.1, 1.0], [1.0, 1e-9, 0.5]):
        c = px / floored_estimate(np.array(est))
        c *= ref64.target_y / rec709_luminance(c).mean()
        plain = float(delta_e_ciede2000(linear_rec709_to_lab(c), linear_rec709_to_lab(gt)).mean())
        d64 = delta_e_corrected(img, np.array(est), LIGHT, can, dtype=np.float64)
        d32 = delta_e_corrected(img, np.array(est), LIGHT, can)
        assert d64 == pytest.approx(plain, rel=1e-12, abs=1e-12)
        worst = max(worst, abs(d32 - d64))
        assert plain > 0.5
    assert worst <= FLOAT32_MEAN_BOUND
    assert worst > 0.0  # float32 really is used


def test_delta_e_of_the_exact_estimate_is_exactly_zero_in_float32():
    can, img = _noisy_render_like()
    for scale in (1.0, 7.0, 1e-3):
        assert delta_e_corrected(img, scale * LIGHT, LIGHT, can) == 0.0
        assert delta_e_corrected(img, scale * LIGHT, LIGHT) == 0.0


def test_delta_e_float32_is_deterministic_and_independent_of_other_calls():
    from ccnord_usd.constancy.metrics import delta_e_from_reference, reference_for

    can, img = _noisy_render_like()
    ref = reference_for(img, LIGHT, can)
    est = np.array([1.0, 0.8, 0.6])
    first = delta_e_from_reference(ref, est)
    delta_e_from_reference(ref, np.array([0.2, 0.3, 1.0]))
    assert delta_e_from_reference(ref, est) == first == delta_e_corrected(img, est, LIGHT, can)


def test_delta_e_without_a_canonical_is_the_plain_formula_over_the_lit_pixels():
    """No canonical (issue 16): the truth-corrected image is the reference, so the score is the plain
    formula (both corrections at the truth-corrected mean luminance); pixels darker than LUMINANCE_FLOOR of
    the brightest truth-corrected pixel are left out (here 1e-6 of it: far below the floor)."""
    _, img = _strip()
    est = np.array([1.0, 0.8, 0.6])
    for truth in (LIGHT, np.array([0.3, 1.0, 0.45])):
        img_t = under(truth, _strip()[0]).astype(np.float64)
        # float64 CIELAB/CIEDE2000 against the same formula in float64: round-off only (1e-12 relative)
        assert delta_e_corrected(img_t, est, truth, dtype=np.float64) == pytest.approx(
            _plain_delta_e(img_t, est, truth), rel=1e-12)
        dark = img_t.copy()
        dark[:, :10] *= 1e-6
        assert delta_e_corrected(dark, est, truth, dtype=np.float64) == pytest.approx(
            _plain_delta_e(dark[:, 10:], est, truth), rel=1e-12)
    from ccnord_usd.constancy.metrics import reference_for
    from ccnord_usd.constancy.ciede2000 import rec709_luminance

    ref = reference_for(dark, truth, dtype=np.float64)
    assert ref.idx.tolist() == list(range(10, dark.shape[1]))
    t = truth / truth.max()
    assert ref.target_y == pytest.approx(float(rec709_luminance(dark[0, 10:] / t).mean()), rel=1e-12)


# --- the counted-pixel path of reference_for (issue 16: mutation run of metrics.py) ---


def test_reference_for_with_counted_pixels_checks_its_input_and_needs_its_canonical():
    """counted= (counted_pixels of the canonical, once per scene) gives the same reference; it is only used
    together with that canonical; a test image of another shape, or NaN at a counted pixel, is refused with a
    message naming the problem."""
    from ccnord_usd.constancy.metrics import counted_pixels, delta_e_from_reference, reference_for

    can = under(np.array([1.0, 1.0, 1.0]), mondrian(24, 30, 6, purpose="counted")).astype(np.float32)
    can[:6, :8] = 0.0  # unlit: not counted
    img = (can * LIGHT).astype(np.float32)
    img[12:16, 10:20] = 0.0  # dark in the test image only: counted all the same (the canonical decides)
    counted = counted_pixels(can)
    assert counted[0].size == 24 * 30 - 48
    a, b = reference_for(img, LIGHT, can), reference_for(img, LIGHT, can, counted=counted)
    for f in ("idx", "lab", "pixels", "channel_mean", "chroma"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert a.target_y == b.target_y and b.dtype == np.float32 and b.chroma.dtype == np.float32
    for est in (LIGHT, np.array([0.3, 0.5, 0.9])):
        assert delta_e_from_reference(a, est) == delta_e_from_reference(b, est)
    # without its canonical the counted pixels are not used: the image's own reference
    alone = reference_for(img, LIGHT, counted=counted)
    np.testing.assert_array_equal(alone.idx, reference_for(img, LIGHT).idx)
    assert alone.idx.size == counted[0].size - 40
    with pytest.raises(ValueError, match=r"^image shape \(24, 29, 3\) does not match the canonical image's \(24, 30, 3\)$"):
        reference_for(img[:, :29], LIGHT, can, counted=counted)
    with pytest.raises(ValueError, match=r"^image shape \(24, 90\) does not match the canonical image's \(24, 30, 3\)$"):
        reference_for(img.reshape(24, 90), LIGHT, can, counted=counted)
    bad = img.copy()
    bad.reshape(-1, 3)[counted[0][3], 1] = np.inf
    with pytest.raises(ValueError, match=r"^counted pixels given for an image with NaN or Inf$"):
        reference_for(bad, LIGHT, can, counted=counted)
    bad = img.copy()
    bad[0, 0] = np.nan  # not a counted pixel: accepted, the same reference
    np.testing.assert_array_equal(reference_for(bad, LIGHT, can, counted=counted).lab, b.lab)


def test_counted_pixels_refuses_bad_canonicals_naming_the_problem():
    from ccnord_usd.constancy.metrics import counted_pixels

    with pytest.raises(ValueError, match=r"^expected an \(H, W, 3\) canonical image, got shape \(4, 5\)$"):
        counted_pixels(np.ones((4, 5)))
    with pytest.raises(ValueError, match=r"^expected an \(H, W, 3\) canonical image, got shape \(4, 5, 4\)$"):
        counted_pixels(np.ones((4, 5, 4)))
    with pytest.raises(ValueError, match=r"^no finite pixels to compare$"):
        counted_pixels(np.full((2, 3, 3), np.nan))
    can = np.ones((2, 3, 3))
    can[0, 0, 1] = np.inf  # not finite: never counted
    idx, target = counted_pixels(can)
    np.testing.assert_array_equal(idx, [1, 2, 3, 4, 5])
    assert target == pytest.approx(1.0, rel=1e-12)  # Rec.709 luminance of white
