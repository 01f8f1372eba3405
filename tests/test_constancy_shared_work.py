"""Shared per-image work of the estimators (issue 9): the same estimates, computed once.

Inside ``shared_image_work(img)`` the float64 planes, saturation masks and Gaussian derivatives
that several methods need are computed once; every estimate must be bit-identical to the
method called on its own, whatever the order of the methods and their parameters.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.constancy import methods as M
from ccnord_usd.constancy._image import abs_planes64, shared, shared_image_work, signed_planes64
from ccnord_usd.constancy.methods._derivatives import derivative_planes, gaussian_derivative
from ccnord_usd.constancy.registry import BUILTIN_METHODS
from ccnord_usd.rng import rng_for

TRADITIONAL = [m for m in BUILTIN_METHODS.values() if m.kind == "traditional"]


def _scene(h: int = 96, w: int = 128, noisy: bool = True) -> np.ndarray:
    """A shaded, textured image with a few clipped pixels and (optionally) signed noise, float32."""
    g = rng_for(9, 0, "test-shared-work")
    yy, xx = np.mgrid[0:h, 0:w]
    shade = 0.25 + 0.6 * (xx / w) * (1.0 - 0.5 * yy / h)
    albedo = g.uniform(0.2, 1.0, (h // 8 + 1, w // 8 + 1, 3)).repeat(8, 0).repeat(8, 1)[:h, :w]
    img = shade[..., None] * albedo * np.array([1.0, 0.8, 0.55])
    img[10:14, 20:25] = 1.0  # clipped
    if noisy:
        img = img + g.normal(0.0, 0.01, img.shape)
    out = img.astype(np.float32)
    out.setflags(write=False)
    return out


@pytest.mark.parametrize("noisy", [False, True])
def test_every_method_is_bit_identical_with_shared_work(noisy):
    img = _scene(noisy=noisy)
    alone = {m.name: m.estimate(img) for m in TRADITIONAL}
    work = shared_image_work(img)
    for m in reversed(TRADITIONAL):  # another order than the benchmark's: whoever computes first
        with work:
            e = m.estimate(img)
        assert np.array_equal(e, alone[m.name]), m.name
    assert work.values, "nothing was shared"
    assert any(k[0] == "gder" for k in work.values if isinstance(k, tuple))


def test_parameters_are_part_of_the_key():
    img = _scene()
    work = shared_image_work(img)
    with work:
        M.gray_edge_1(img)  # sigma 2 cached
        e1 = M.gray_edge_1(img, sigma=1.0)
        w3 = M.weighted_gray_edge(img, sigma=3.0)
        sog = M.general_cc(img, 0, 5.0, 0.0, saturation_level=0.6)
    assert np.array_equal(e1, M.gray_edge_1(img, sigma=1.0))
    assert np.array_equal(w3, M.weighted_gray_edge(img, sigma=3.0))
    assert np.array_equal(sog, M.general_cc(img, 0, 5.0, 0.0, saturation_level=0.6))


def test_cached_arrays_are_read_only_and_only_for_that_image():
    img = _scene()
    other = img.copy()
    other.setflags(write=False)
    with shared_image_work(img):
        a = abs_planes64(img)
        assert a is abs_planes64(img) and not a.flags.writeable
        assert abs_planes64(other) is not abs_planes64(other)  # another object: not shared
        with pytest.raises(ValueError):
            a[0, 0, 0] = 1.0
    assert abs_planes64(img) is not a  # outside the block nothing is cached
    assert abs_planes64(img).flags.writeable


def test_a_writeable_image_shares_nothing():
    img = np.array(_scene())  # writeable copy: it could change between two methods
    calls = []
    with shared_image_work(img):
        for _ in range(2):
            shared(img, "k", lambda: calls.append(1))
    assert len(calls) == 2


def test_derivative_planes_equal_gaussian_derivative_per_channel():
    img = _scene(40, 56)
    planes = signed_planes64(img)[0]
    with shared_image_work(img):
        for dx, dy in ((1, 0), (0, 1), (2, 0), (0, 2), (1, 1), (0, 0)):
            d = derivative_planes(img, 2.0, dx, dy)
            for c in range(3):
                assert np.array_equal(d[c], gaussian_derivative(planes[c], 2.0, dx, dy)), (dx, dy, c)
    d0 = derivative_planes(img, 0.0, 1, 0)  # sigma 0: central differences
    assert np.array_equal(d0[1], gaussian_derivative(planes[1], 0.0, 1, 0))


def test_weighted_gray_edge_chunks_do_not_change_the_estimate(monkeypatch):
    import importlib

    wge = importlib.import_module("ccnord_usd.constancy.methods.weighted_gray_edge")
    img = _scene(70, 90)
    whole = wge.weighted_gray_edge(img)
    monkeypatch.setattr(wge, "WEIGHT_CHUNK", 97)  # many chunks, a ragged last one
    assert np.array_equal(wge.weighted_gray_edge(img), whole)
    mask = np.ones(img.shape[:2], dtype=bool)
    mask[:, :30] = False  # a user mask: the boolean-indexed path
    monkeypatch.setattr(wge, "WEIGHT_CHUNK", 1 << 14)
    masked = wge.weighted_gray_edge(img, mask)
    monkeypatch.setattr(wge, "WEIGHT_CHUNK", 53)
    assert np.array_equal(wge.weighted_gray_edge(img, mask), masked)
    assert not np.array_equal(masked, whole)


def test_counted_pixels_once_per_scene_give_the_same_reference():
    from ccnord_usd.constancy.metrics import counted_pixels, delta_e_from_reference, reference_for

    can = np.array(_scene(noisy=False), dtype=np.float32)
    can[:20, :30] = 0.0  # unlit: not counted
    light = np.array([0.9, 0.7, 0.4])
    img = (can * light.astype(np.float32)) + rng_for(9, 1, "test-shared-work-noise").normal(0, 0.01, can.shape).astype(np.float32)
    counted = counted_pixels(can)
    a, b = reference_for(img, light, can), reference_for(img, light, can, counted=counted)
    assert np.array_equal(a.idx, b.idx) and a.target_y == b.target_y and len(a.idx) < can.shape[0] * can.shape[1]
    for f in ("lab", "pixels", "channel_mean", "chroma"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f
    for est in (light, np.array([1.0, 1.0, 1.0]), np.array([0.2, 0.5, 1.0])):
        assert delta_e_from_reference(a, est) == delta_e_from_reference(b, est)
    bad = img.copy()
    bad.reshape(-1, 3)[counted[0][5]] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        reference_for(bad, light, can, counted=counted)
