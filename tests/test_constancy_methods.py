"""Known answers for Gray World, Shades of Gray and Gray-Edge; each method on a scene satisfying its assumption."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from ccnord_usd.constancy import methods as M
from ccnord_usd.constancy.methods.lsrs import lsrs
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


def _edges(img, order, sigma=2.0):
    out = []
    for c in range(3):
        ch = img[..., c].astype(float)
        if order == 1:
            gx = ndimage.gaussian_filter(ch, sigma, order=(0, 1), mode="nearest", truncate=3.0)
            gy = ndimage.gaussian_filter(ch, sigma, order=(1, 0), mode="nearest", truncate=3.0)
            out.append(np.hypot(gx, gy))
        else:
            gxx = ndimage.gaussian_filter(ch, sigma, order=(0, 2), mode="nearest", truncate=3.0)
            gyy = ndimage.gaussian_filter(ch, sigma, order=(2, 0), mode="nearest", truncate=3.0)
            gxy = ndimage.gaussian_filter(ch, sigma, order=(1, 1), mode="nearest", truncate=3.0)
            out.append(np.sqrt(gxx**2 + 4 * gxy**2 + gyy**2))
    return np.stack(out, axis=-1)


@pytest.mark.parametrize("order, fn", [(1, M.gray_edge_1), (2, M.gray_edge_2)])
def test_gray_edge_is_the_minkowski_norm_of_derivatives(order, fn):
    img = under(LIGHT, mondrian())
    e = _interior(_edges(img, order), 3).reshape(-1, 3)
    expected = (e**5).mean(axis=0) ** (1 / 5)
    np.testing.assert_allclose(fn(img), _unit(expected), atol=1e-10)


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


def test_grayness_index_and_msgp_find_the_gray_pixels():
    img = under(LIGHT, textured_gray_and_flat_colour())
    assert angle_deg(M.grayness_index(img), LIGHT) < 0.5
    assert angle_deg(M.msgp(img), LIGHT) < 0.5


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
