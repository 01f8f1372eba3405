"""Angular errors of known vectors, summary statistics, and the corrected-image CIEDE2000."""

from __future__ import annotations

import math

import numpy as np
import pytest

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
