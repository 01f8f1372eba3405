"""Every estimator on stiff and extreme inputs: finite, non-negative, unit-norm, never a zero vector."""

from __future__ import annotations

import time

import numpy as np
import pytest

from ccnord_usd.constancy import methods as M
from ccnord_usd.constancy._image import NEUTRAL, InvalidImageError
from ccnord_usd.constancy.learning import log_chroma_histogram
from ccnord_usd.constancy.methods.msgp import angular_mean_shift
from ccnord_usd.errors import InputError
from tests.test_constancy_scenes import LIGHT, angle_deg, mondrian, rng, under

NAMES = [n for n in M.__all__ if n != "general_cc"]
#: Methods that filter in float32 (estimates accurate to about 1e-6 degrees).
FLOAT32 = ["gray_edge_1", "gray_edge_2", "docc"]
#: Methods without absolute thresholds: their estimate does not change when the image is scaled.
SCALE_FREE = ["gray_world", "shades_of_gray", "gray_edge_1", "gray_edge_2", "weighted_gray_edge", "pca", "lsrs", "docc", "bb_cc"]


def _ok(est):
    est = np.asarray(est)
    assert est.shape == (3,)
    assert est.dtype == np.float64
    assert np.isfinite(est).all()
    assert (est >= 0).all()
    assert est.max() > 0
    assert abs(np.linalg.norm(est) - 1.0) < 1e-12
    return est


def _scene():
    return under(LIGHT, mondrian(48, 64, 8, purpose="stability"))


@pytest.mark.parametrize("name", NAMES)
def test_black_image_gives_neutral(name):
    est = _ok(getattr(M, name)(np.zeros((20, 24, 3), np.float32)))
    np.testing.assert_allclose(est, NEUTRAL, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_constant_image(name):
    c = np.array([0.5, 0.3, 0.2])
    est = _ok(getattr(M, name)(np.broadcast_to(c, (20, 24, 3)).copy()))
    if name in ("gray_world", "shades_of_gray", "pca", "lsrs", "bb_cc", "grayness_index", "msgp"):
        assert angle_deg(est, c) < (1e-5 if name in FLOAT32 else 1e-9)  # the only colour in the image
    # edge-based methods see no edge: neutral fallback (or the colour) -- either way finite


@pytest.mark.parametrize("name", NAMES)
def test_one_channel_zero(name):
    light = np.array([1.0, 0.5, 0.0])
    est = _ok(getattr(M, name)(under(light, mondrian(48, 64, 8))))
    assert est[2] < 0.2 or np.allclose(est, NEUTRAL)


@pytest.mark.parametrize("name", NAMES)
def test_hdr_values_far_above_one(name):
    img = _scene().astype(np.float64) * 1e6
    _ok(getattr(M, name)(img))
    if name in SCALE_FREE:
        a = getattr(M, name)(img, saturation_level=None)
        b = getattr(M, name)(_scene(), saturation_level=None)
        assert angle_deg(a, b) < (1e-4 if name in FLOAT32 else 1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_tiny_values(name):
    img = _scene().astype(np.float64) * 1e-8
    est = _ok(getattr(M, name)(img))
    if name in SCALE_FREE:
        assert angle_deg(est, getattr(M, name)(_scene())) < (1e-4 if name in FLOAT32 else 1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_negative_values_from_noise(name):
    img = _scene() + rng("noise").normal(0, 0.05, (48, 64, 3)).astype(np.float32)
    assert (img < 0).any()
    est = _ok(getattr(M, name)(img))
    assert angle_deg(est, LIGHT) < 25


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_rejected(name, bad):
    img = _scene().copy()
    img[3, 4, 1] = bad
    with pytest.raises(InvalidImageError, match="NaN or Inf"):
        getattr(M, name)(img)
    # the error is both a ValueError and the CLI's InputError (exit 2)
    assert issubclass(InvalidImageError, ValueError) and issubclass(InvalidImageError, InputError)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("shape", [(1, 1, 3), (1, 50, 3), (50, 1, 3), (2, 2, 3)])
def test_tiny_shapes(name, shape):
    img = rng("tiny").uniform(0.1, 0.8, shape)
    _ok(getattr(M, name)(img))


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("shape", [(10, 10), (10, 10, 4), (0, 5, 3)])
def test_wrong_shapes_rejected(name, shape):
    with pytest.raises(InvalidImageError):
        getattr(M, name)(np.ones(shape))


@pytest.mark.parametrize("name", NAMES)
def test_mask_removing_every_pixel_falls_back_to_all_pixels(name):
    img = _scene()
    fn = getattr(M, name)
    est = _ok(fn(img, mask=np.zeros(img.shape[:2], bool)))
    np.testing.assert_array_equal(est, fn(img, mask=np.zeros(img.shape[:2], bool)))  # deterministic
    if name == "gray_world":
        mean = img.reshape(-1, 3).astype(np.float64).mean(axis=0)
        np.testing.assert_allclose(est, mean / np.linalg.norm(mean), atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_mask_changes_the_pixels_used(name):
    img = _scene().copy()
    img[:, 32:] = under(np.array([0.2, 0.4, 1.0]), mondrian(48, 32, 8, purpose="right"))
    mask = np.zeros(img.shape[:2], bool)
    mask[:, :28] = True
    fn = getattr(M, name)
    left = fn(img[:, :28].copy())
    masked = _ok(fn(img, mask=mask))
    if name in ("gray_world", "shades_of_gray", "lsrs"):
        assert angle_deg(masked, left) < 1.5


@pytest.mark.parametrize("name", NAMES)
def test_saturated_everywhere_falls_back(name):
    img = np.full((16, 16, 3), 2.0)
    img[::2] = 3.0
    _ok(getattr(M, name)(img))


@pytest.mark.parametrize("p", [50.0, 1000.0, 1e6, np.inf])
def test_large_minkowski_norms_do_not_overflow(p):
    img = _scene().astype(np.float64) * 1e200
    with np.errstate(over="raise", invalid="raise"):
        sog = _ok(M.shades_of_gray(img, p=p, saturation_level=None))
        ge = _ok(M.gray_edge_1(img, p=p, saturation_level=None))
    white_patch = M.shades_of_gray(img, p=np.inf, saturation_level=None)
    assert angle_deg(sog, white_patch) < 2.0
    assert np.isfinite(ge).all()


def test_invalid_parameters():
    img = _scene()
    with pytest.raises(ValueError):
        M.shades_of_gray(img, p=0)
    with pytest.raises(ValueError):
        M.general_cc(img, njet=3)
    with pytest.raises(ValueError):
        M.weighted_gray_edge(img, max_iterations=0)
    with pytest.raises(ValueError):
        M.pca(img, percent=0)
    with pytest.raises(ValueError):
        M.msgp(img, bandwidth=0)


def test_weighted_gray_edge_iterations_are_bounded():
    img = _scene()
    t0 = time.perf_counter()
    _ok(M.weighted_gray_edge(img, max_iterations=3, tolerance_deg=0.0))  # can never converge: stops at 3
    assert time.perf_counter() - t0 < 10


def test_mean_shift_dark_isolated_seed_terminates():
    # A bright cluster and two dark points 3 degrees apart, the grayest (they seed first). The first
    # window (around the dark seed itself) holds both, so the mean moves and becomes unit length; its
    # next window (angle * |m - p|^2 < 0.001) holds no point: in the reference code the mean becomes NaN
    # and `while true` never ends. Here the seed ends at its last mean.
    g = np.random.default_rng(0)
    a = np.array([0.8, 0.5, 0.3])
    pts = a / np.linalg.norm(a) * 0.9 + g.normal(0, 0.002, (200, 3))
    d1, d2 = np.array([0.2, 0.3, 1.0]), np.array([0.2, 0.36, 1.0])
    dark = 0.02 * np.vstack([d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)])
    points = np.vstack([dark, pts])
    greyness = np.concatenate([[0.0, 0.01], np.linspace(0.1, 0.2, 200)])
    res = angular_mean_shift(points, greyness, 0.1, max_iterations=50)
    assert res.empty_windows >= 1 and res.iterations <= 50
    assert np.isfinite(res.centres).all()
    counts = np.bincount(res.labels)
    big = int(np.argmax(counts))
    assert counts[big] >= 190 and res.labels[0] != big and res.labels[0] == res.labels[1]
    assert angle_deg(res.centres[big], a) < 1.0


def test_mean_shift_iterations_are_bounded():
    g = np.random.default_rng(1)
    points = np.abs(g.normal(0.5, 0.2, (300, 3)))
    res = angular_mean_shift(points, g.uniform(size=300), 0.1, max_iterations=1)
    assert res.iterations == 1 and res.labels.shape == (300,)


def test_msgp_with_a_dark_isolated_candidate_terminates():
    img = np.full((40, 40, 3), 0.0)
    img[10:30, 10:30] = under(LIGHT, np.full((20, 20, 3), 0.5))
    img[2, 2] = 1e-6  # dark and isolated
    _ok(M.msgp(img, npre_percent=100.0))


@pytest.mark.parametrize(
    "img",
    [np.zeros((8, 8, 3)), np.full((1, 1, 3), 0.5), np.full((8, 8, 3), 5.0), np.full((4, 4, 3), 1e-9)],
)
def test_histogram_features_finite(img):
    h = log_chroma_histogram(img)
    assert np.isfinite(h).all() and h.shape == (32 * 32,)
    assert h.sum() == 0 or abs((h**2).sum() - 1) < 1e-12
