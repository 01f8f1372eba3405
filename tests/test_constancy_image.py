"""The estimators' shared input conventions and numerical helpers (ccnord_usd/constancy/_image.py).

Each test states one documented convention (module docstring of ``_image``) and checks it against values
worked out by hand or against numpy's own definitions (``x ** p``, ``np.abs``, ``np.maximum``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccnord_usd.constancy import _image as I
from ccnord_usd.errors import InputError

_NEUTRAL = np.full(3, 1.0 / math.sqrt(3.0))


def test_validation_errors_name_the_problem():
    with pytest.raises(I.InvalidImageError, match=r"^expected an \(H, W, 3\) RGB image, got shape \(4, 5\)$"):
        I.validated_image(np.zeros((4, 5)))
    with pytest.raises(I.InvalidImageError, match=r"^expected an \(H, W, 3\) RGB image, got shape \(4, 5, 4\)$"):
        I.validated_image(np.zeros((4, 5, 4)))
    with pytest.raises(I.InvalidImageError, match=r"^image has no pixels \(shape \(0, 5, 3\)\)$"):
        I.validated_image(np.zeros((0, 5, 3)))
    with pytest.raises(I.InvalidImageError, match=r"^image has no pixels \(shape \(4, 0, 3\)\)$"):
        I.validated_image(np.zeros((4, 0, 3)))
    with pytest.raises(I.InvalidImageError, match=r"^image must hold real numbers, got dtype complex128$"):
        I.validated_image(np.zeros((2, 2, 3), complex))
    bad = np.zeros((3, 4, 3))
    bad[0, 0, 0], bad[1, 2, 1], bad[2, 3, 2] = np.nan, np.inf, -np.inf
    with pytest.raises(I.InvalidImageError, match=r"^image contains 3 NaN or Inf value\(s\); estimators need finite linear RGB$"):
        I.validated_image(bad)
    assert issubclass(I.InvalidImageError, InputError) and issubclass(I.InvalidImageError, ValueError)


def test_the_peak_is_the_largest_absolute_value_for_every_dtype():
    f = np.zeros((2, 3, 3))
    f[1, 1, 2] = -0.75
    f[0, 2, 0] = 0.5
    assert I.validated_image_and_peak(f)[1] == 0.75
    assert I.validated_image_and_peak(-f)[1] == 0.75
    u = np.zeros((2, 2, 3), np.uint16)
    u[1, 0, 1] = 60000
    assert I.validated_image_and_peak(u)[1] == 60000.0
    i8 = np.zeros((2, 2, 3), np.int8)
    i8[0, 0, 0] = -128
    assert I.validated_image_and_peak(i8)[1] == 128.0
    assert I.validated_image_and_peak(np.ones((2, 2, 3), bool))[1] == 1.0
    assert I.validated_image_and_peak(np.zeros((2, 2, 3), np.float32))[1] == 0.0


def test_negative_policies():
    a = np.array([-2.0, -0.5, 0.0, 0.25, 3.0])
    np.testing.assert_array_equal(I.apply_negative_policy(a.copy()), np.abs(a))  # the default: "abs"
    np.testing.assert_array_equal(I.apply_negative_policy(a.copy(), "abs"), np.abs(a))
    np.testing.assert_array_equal(I.apply_negative_policy(a.copy(), "keep"), a)
    np.testing.assert_array_equal(I.apply_negative_policy(a.copy(), "clip"), np.maximum(a, 0.0))
    b = a.astype(np.float32)
    out = I.apply_negative_policy(b, "clip")
    assert out is b and out.dtype == np.float32  # in place
    with pytest.raises(ValueError, match=r"^negative must be one of \('abs', 'keep', 'clip'\), got 'fold'$"):
        I.apply_negative_policy(a.copy(), "fold")


def test_as_linear_image_copies_to_float64_with_the_policy_and_the_deprecated_spelling():
    img = np.array([[[-0.5, 0.25, 1.0], [0.0, -2.0, 0.5]]], np.float32)
    out = I.as_linear_image(img)
    assert out.dtype == np.float64 and out.shape == img.shape and not np.shares_memory(out, img)
    np.testing.assert_array_equal(out, np.abs(img.astype(np.float64)))
    np.testing.assert_array_equal(I.as_linear_image(img, negative="keep"), img)
    np.testing.assert_array_equal(I.as_linear_image(img, clip_negative=True), np.maximum(img, 0))
    np.testing.assert_array_equal(I.as_linear_image(img, clip_negative=False), img)
    planes = I.as_linear_image(img, planes=True, negative="keep")
    assert planes.shape == (3, 1, 2) and planes.flags.c_contiguous
    np.testing.assert_array_equal(planes, img.transpose(2, 0, 1))
    f64 = img.astype(np.float64)
    assert not np.shares_memory(I.as_linear_image(f64, negative="keep"), f64)  # a copy, also when no cast


def test_as_scaled_planes_divides_by_the_peak_in_float32():
    img = np.array([[[-4.0, 1.0, 2.0], [0.5, 0.0, 3.0]]])
    planes, peak = I.as_scaled_planes(img)
    assert peak == 4.0 and planes.dtype == np.float32 and planes.shape == (3, 1, 2) and planes.flags.c_contiguous
    np.testing.assert_array_equal(planes, np.abs(img / 4.0).transpose(2, 0, 1).astype(np.float32))
    keep, _ = I.as_scaled_planes(img, negative="keep")
    np.testing.assert_array_equal(keep, (img / 4.0).transpose(2, 0, 1).astype(np.float32))
    f32 = img.astype(np.float32)
    p32, peak32 = I.as_scaled_planes(f32)
    assert peak32 == 4.0
    np.testing.assert_array_equal(p32, planes)
    assert not np.shares_memory(p32, f32)
    huge = img.astype(np.float32) * np.float32(1e37)  # 1 / peak would be subnormal-near in float32: float64 path
    ph, peak_h = I.as_scaled_planes(huge)
    assert peak_h == pytest.approx(4e37, rel=1e-6)
    np.testing.assert_allclose(ph, planes, rtol=1e-6)
    dim, peak_d = I.as_scaled_planes(img * 0.125)  # a peak below 1: divided all the same
    assert peak_d == 0.5
    np.testing.assert_array_equal(dim, planes)
    black, one = I.as_scaled_planes(np.zeros((2, 3, 3)))
    assert one == 1.0 and black.dtype == np.float32 and black.shape == (3, 2, 3) and not black.any()


def test_as_planes64_divides_exactly_by_the_power_of_two_below_the_peak():
    for peak in (0.3, 1.0, 1.5, 2.0, 7.9, 1e-200, 3e250):
        img = np.array([[[peak, -peak / 3, 0.1 * peak]]])
        planes, scale, arr = I.as_planes64(img, negative="keep")
        assert scale == 2.0 ** math.floor(math.log2(peak)) and 1.0 <= planes.max() < 2.0
        np.testing.assert_array_equal(planes * scale, img.transpose(2, 0, 1))  # exact
        assert arr is img
    planes, scale, _ = I.as_planes64(np.array([[[-3.0, 1.0, 0.0]]]))
    assert scale == 2.0
    np.testing.assert_array_equal(planes.ravel(), [1.5, 0.5, 0.0])  # the default policy: abs
    p32, scale32, _ = I.as_planes64(np.array([[[3.0, -1.0, 0.5]]], np.float32))
    assert p32.dtype == np.float64 and p32.flags.c_contiguous and scale32 == 2.0
    signed, _, _ = I.signed_planes64(np.array([[[-3.0, 1.0, 0.5]]]))
    np.testing.assert_array_equal(signed.ravel(), [-1.5, 0.5, 0.25])  # signed: negatives stay negative
    planes, scale, _ = I.as_planes64(np.zeros((1, 2, 3)))
    assert scale == 1.0 and planes.shape == (3, 1, 2) and not planes.any()


def test_saturation_masks():
    img = np.zeros((4, 5, 3))
    img[1, 1] = (0.2, 1.0, 0.1)
    img[2, 3] = (1.3, 0.1, 0.1)
    img[3, 0] = (0.1, 0.1, 0.99)
    ge = I.saturated_pixels(img, 1.0)
    want = np.zeros((4, 5), bool)
    want[1, 1] = want[2, 3] = True
    np.testing.assert_array_equal(ge, want)
    eq = I.saturated_pixels(img, 1.0, equal=True)
    want_eq = np.zeros((4, 5), bool)
    want_eq[1, 1] = True
    np.testing.assert_array_equal(eq, want_eq)
    np.testing.assert_array_equal(I.saturated_pixels(img, 0.99), want | (np.arange(20).reshape(4, 5) == 15))
    off = I.saturated_pixels(img, None)
    assert not off.any() and off.shape == (4, 5) and off.dtype == bool
    # dilate33: the 3x3 neighbourhood, nothing from outside the image
    d = I.dilate33(want_eq.copy())
    want_d = np.zeros((4, 5), bool)
    want_d[0:3, 0:3] = True
    np.testing.assert_array_equal(d, want_d)
    corner = np.zeros((4, 5), bool)
    corner[3, 4] = True
    want_c = np.zeros((4, 5), bool)
    want_c[2:, 3:] = True
    np.testing.assert_array_equal(I.dilate33(corner), want_c)
    assert not I.dilate33(np.zeros((4, 5), bool)).any()
    # saturation_keep on planes divided by `scale`: the level is divided too
    planes = img.transpose(2, 0, 1) / 2.0
    np.testing.assert_array_equal(I.saturation_keep(planes, 1.0, dilate=False, scale=2.0), ~want)
    np.testing.assert_array_equal(I.saturation_keep(planes, 1.0, scale=2.0), ~I.dilate33(want.copy()))
    np.testing.assert_array_equal(I.saturation_keep(planes, 0.5, dilate=False), ~want)
    none = I.saturation_keep(planes, None)
    assert none.all() and none.shape == (4, 5) and none.dtype == bool
    # the shared, input-valued test of general_cc
    np.testing.assert_array_equal(I.saturated_input_pixels(img, 1.0), want)
    np.testing.assert_array_equal(I.saturated_input_pixels(img, 1.0, dilate=True), I.dilate33(want.copy()))


def test_channel_helpers_masks_and_borders():
    planes = np.arange(24.0).reshape(3, 2, 4)
    planes[1, 0, 0] = 100.0
    np.testing.assert_array_equal(I.channel_max(planes), np.maximum(np.maximum(planes[0], planes[1]), planes[2]))
    np.testing.assert_array_equal(I.channel_sum(planes), planes.sum(axis=0))
    assert I.channel_max(planes)[0, 0] == 100.0
    m = np.zeros((2, 4), int)
    m[1, 2] = 5
    got = I.as_mask(m, (2, 4))
    assert got.dtype == bool and got.sum() == 1 and got[1, 2]
    got[0, 0] = True
    assert m[0, 0] == 0  # a copy
    assert I.as_mask(None, (2, 4)).all() and I.as_mask(None, (2, 4)).shape == (2, 4)
    user = np.ones((2, 4), bool)
    own = I.as_mask(user, (2, 4))
    own[0, 0] = False  # the methods AND their masks into it: the caller's mask must not change
    assert own is not user and user.all()
    with pytest.raises(I.InvalidImageError, match=r"^mask shape \(4, 2\) does not match image shape \(2, 4\)$"):
        I.as_mask(np.ones((4, 2), bool), (2, 4))
    keep = np.ones((6, 7), bool)
    assert I.remove_border(keep, 2) is keep
    want = np.zeros((6, 7), bool)
    want[2:4, 2:5] = True
    np.testing.assert_array_equal(keep, want)
    assert I.remove_border(np.ones((3, 3), bool), 0).all()
    one = I.remove_border(np.ones((4, 5), bool), 1)
    np.testing.assert_array_equal(one, np.pad(np.ones((2, 3), bool), 1))
    assert I.or_all(np.zeros((2, 3), bool)).all() and I.or_all(np.zeros((2, 3), bool)).shape == (2, 3)
    part = np.zeros((2, 3), bool)
    part[0, 1] = True
    assert I.or_all(part) is part


def test_finish_returns_a_unit_non_negative_float64_vector_or_neutral():
    np.testing.assert_allclose(I.finish(np.array([3.0, 4.0, 0.0])), [0.6, 0.8, 0.0], atol=1e-15)
    np.testing.assert_allclose(I.finish(np.array([3.0, -1e-17, 4.0])), [0.6, 0.0, 0.8], atol=1e-15)  # round-off
    np.testing.assert_allclose(I.finish(np.array([3e300, 4e300, 0.0])), [0.6, 0.8, 0.0], atol=1e-15)  # no overflow
    np.testing.assert_allclose(I.finish(np.array([3e-320, 4e-320, 0.0])), [0.6, 0.8, 0.0], atol=1e-3)  # subnormal
    for bad in ([0.0, 0.0, 0.0], [-1.0, -2.0, 0.0], [np.nan, 1.0, 1.0], [np.inf, 1.0, 0.0]):
        out = I.finish(np.array(bad))
        np.testing.assert_array_equal(out, _NEUTRAL)
        out[0] = 5.0  # a fresh array each time: NEUTRAL itself is untouched
    np.testing.assert_array_equal(I.NEUTRAL, _NEUTRAL)
    e = np.array([[1.0, 2.0, 2.0]], np.float32)
    out = I.finish(e)
    assert out.dtype == np.float64 and out.shape == (3,) and e[0, 0] == 1.0
    np.testing.assert_allclose(out, [1 / 3, 2 / 3, 2 / 3], atol=1e-15)


@pytest.mark.parametrize("p", [1, 2, 3, 5, 7, 8, 13, 31, 32])
def test_integer_power_is_x_to_the_p(p):
    x = np.random.Generator(np.random.PCG64(p)).uniform(0.0, 1.0, 50)
    want = x.copy() ** p
    for overwrite in (False, True):
        y = x.copy()
        got = I.integer_power(y, float(p), overwrite=overwrite)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)
        if not overwrite:
            np.testing.assert_array_equal(y, x)  # the input is left alone


@pytest.mark.parametrize("p", [0.5, 2.5, 33.0, 40.0])
def test_integer_power_of_other_exponents_is_numpy_power(p):
    x = np.random.Generator(np.random.PCG64(7)).uniform(0.0, 1.0, 20)
    np.testing.assert_array_equal(I.integer_power(x.copy(), p), np.power(x, p))


def test_minkowski_mean():
    v = np.array([0.5, 1.0, 2.0, 0.25])
    for p in (1.0, 2.0, 3.5, 5.0):
        assert I.minkowski_mean(v, p) == pytest.approx(np.mean(v**p) ** (1 / p), rel=1e-14)
    assert I.minkowski_mean(v, math.inf) == 2.0
    sel = np.array([True, False, True, False])
    assert I.minkowski_mean(v, 2.0, sel) == pytest.approx(math.sqrt((0.25 + 4.0) / 2), rel=1e-14)
    np.testing.assert_array_equal(v, [0.5, 1.0, 2.0, 0.25])  # the selection copies
    assert I.minkowski_mean(np.zeros(4), 2.0) == 0.0 and I.minkowski_mean(np.zeros(0), 2.0) == 0.0
    assert I.minkowski_mean(v, 2.0, np.zeros(4, bool)) == 0.0
    big = v * 1e300  # squares would overflow without the division by the maximum
    assert I.minkowski_mean(big, 2.0) == pytest.approx(1e300 * math.sqrt(np.mean(v**2)), rel=1e-14)
    assert I.minkowski_mean(v * 1e-300, 4.0) == pytest.approx(1e-300 * np.mean(v**4) ** 0.25, rel=1e-14)
    f32 = v.astype(np.float32)
    assert I.minkowski_mean(f32, 2.0) == pytest.approx(math.sqrt(np.mean(v**2)), rel=1e-6)
    scratch = v.copy()
    assert I.minkowski_mean(scratch, 3.0, overwrite=True) == pytest.approx(np.mean(v**3) ** (1 / 3), rel=1e-14)
    kept = v.copy()
    I.minkowski_mean(kept, 3.0)
    np.testing.assert_array_equal(kept, v)  # without overwrite the values are not touched
    for p in (0.0, -1.0):
        with pytest.raises(ValueError, match=rf"^Minkowski norm must be > 0, got {p}$"):
            I.minkowski_mean(v, p)


def test_shared_values_are_cached_per_key_only_inside_the_block_for_that_image():
    img = np.ones((3, 4, 3))
    img.setflags(write=False)
    calls = []

    def compute():
        calls.append(1)
        return np.zeros(2), np.ones(2)

    with I.shared_image_work(img) as work:
        a = I.shared(img, "k", compute)
        b = I.shared(img, "k", compute)
        I.shared(img, "other", compute)
        I.shared(np.ones((3, 4, 3)), "k", compute)  # another (writeable) object: not shared
    assert len(calls) == 3 and a is b and not a[0].flags.writeable and not a[1].flags.writeable
    assert set(work.values) == {"k", "other"}
    I.shared(img, "k", compute)  # outside the block: computed again
    assert len(calls) == 4
    with work:  # the values stay between blocks
        assert I.shared(img, "k", compute) is a
    assert len(calls) == 4
    work.clear()
    assert work.values == {}
    with I.shared_image_work(np.ones((3, 4, 3))) as w2:  # a writeable image shares nothing
        I.shared(w2.image, "k", compute)
    assert w2.image is None and len(calls) == 5
