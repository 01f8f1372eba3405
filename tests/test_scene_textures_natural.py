"""Textures of generator 0.2.0: 1/f statistics, measured colours only, tileable, deterministic."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from ccnord_usd.rng import rng_for
from ccnord_usd.scene import reflectances as refl, textures, textures_natural as tn
from ccnord_usd.scene.materials import pick_texture
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from ccnord_usd.version import LEGACY_GENERATOR_VERSION

KINDS = tn.NATURAL_TEXTURE_KINDS_0_4_0  # 0.2.0's twelve and 0.4.0's mosaic


def _linear(image: np.ndarray) -> np.ndarray:
    return textures.srgb_decode(image / 255.0)


def _power_slope(image: np.ndarray, band: tuple[float, float] = (4.0, 96.0)) -> float:
    """Least-squares slope of log power against log frequency (cycles/tile) of the radially averaged
    power spectrum of the linear luminance, over ``band``."""
    y = _linear(image) @ refl.RGB_TO_XYZ[1]
    y = y - y.mean()
    power = np.abs(np.fft.fft2(y)) ** 2
    n = y.shape[0]
    f = np.hypot(*np.meshgrid(np.fft.fftfreq(n, 1.0 / n), np.fft.fftfreq(n, 1.0 / n), indexing="ij"))
    edges = np.geomspace(band[0], band[1], 17)
    centres, means = [], []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (f >= lo) & (f < hi)
        centres.append(np.sqrt(lo * hi))
        means.append(power[sel].mean())
    return float(np.polyfit(np.log(centres), np.log(means), 1)[0])


@pytest.mark.parametrize("tone", tn.TONES)
def test_fine_noise_has_a_power_spectrum_slope_near_minus_two(tone: str) -> None:
    slopes = [_power_slope(tn.make_natural_texture("fine_noise", np.random.default_rng(s), 256, tone)) for s in range(4)]
    assert all(-2.25 < s < -1.75 for s in slopes), slopes
    # the measurement tells kinds apart: Gaussian-filtered noise falls off far faster
    smooth = _power_slope(textures.make_texture("smooth_noise", np.random.default_rng(0), 256), band=(4.0, 24.0))
    assert smooth < -3.0, smooth


def _luminance_and_chromaticity_spread(image: np.ndarray) -> tuple[float, float]:
    """(coefficient of variation of Y, RMS distance of the rg chromaticities from their mean)."""
    lin = _linear(image).reshape(-1, 3)
    y = lin @ refl.RGB_TO_XYZ[1]
    rg = lin[:, :2] / np.maximum(lin.sum(axis=1, keepdims=True), 1e-9)
    return float(y.std() / y.mean()), float(np.sqrt(np.sum((rg - rg.mean(axis=0)) ** 2, axis=1).mean()))


def test_luminance_kinds_vary_mostly_in_luminance_with_some_chroma_detail() -> None:
    detail = []
    for seed in range(12):
        for kind in ("luminance_detail", "fine_noise"):
            image = tn.make_natural_texture(kind, np.random.default_rng(seed), 128, "chromatic")
            cv, rg = _luminance_and_chromaticity_spread(image)
            assert cv > 0.05 and rg < 0.5 * cv, (kind, seed, cv, rg)  # median rg / cv about 0.07
            if float(np.median(refl.chroma_ab(_linear(image).reshape(-1, 3)))) > 15.0:
                detail.append(rg)
    # a chromatic colour is not merely scaled (a pure scaling looks grey to the grey-pixel methods):
    # its chromaticity moves with the luminance, more than the 8-bit steps of a pure scaling do
    palette = refl.load_palette()
    t = tn._unit(tn.gaussian_field(np.random.default_rng(0), 128, -2.0))
    scaled = []
    for i in np.flatnonzero((palette.chroma > 15.0) & (palette.lab[:, 0] > 30.0))[::150]:
        image = textures._paint(tn._levels(t, tn.LEVELS), tn._luminance_table(palette.rgb[i][None, :], 0.4))
        scaled.append(_luminance_and_chromaticity_spread(image)[1])
    assert len(detail) >= 6 and np.median(detail) > 2.0 * np.median(scaled), (detail, scaled)
    # the table itself: luminance exactly k * Y, chromaticity moving towards the grey
    colour = palette.rgb[palette.chromatic[100]]
    grey = tn._grey_of(colour, palette)
    table = tn._coupled_table(colour, grey, 0.4, 0.3)
    y = table @ refl.RGB_TO_XYZ[1]
    assert np.allclose(y, np.linspace(0.4, 1.0, tn.LEVELS) * (colour @ refl.RGB_TO_XYZ[1]), rtol=1e-3)
    assert refl.chroma_ab(table[-1] / 1.0) < refl.chroma_ab(colour)
    # and a texture of sharp colour changes is not luminance-dominated
    cv, rg = _luminance_and_chromaticity_spread(textures.make_texture("sharp", np.random.default_rng(1), 128))
    assert rg > 0.25 * cv


@pytest.fixture(scope="module")
def palette_hull_points() -> np.ndarray:
    return refl.load_palette().rgb


@pytest.mark.parametrize("kind", KINDS)
def test_every_texel_lies_in_the_palette_gamut(kind: str, palette_hull_points: np.ndarray) -> None:
    # texels are convex mixes of palette colours darkened by a factor in [0, 1]: inside the hull of
    # the palette and black, up to the 8-bit sRGB quantisation: half a step is at most 4.5e-3 linear
    # (at the top of the range), at most sqrt(3) times that along a facet normal
    for tone in tn.TONES:
        for seed in range(2):  # seed 1: generator 0.3.0's chroma jitter and neutral lightness
            extra = {} if seed == 0 else {"chroma_jitter": True, "neutral_lightness_skew": tn.NEUTRAL_LIGHTNESS_SKEW_0_3_0}
            image = tn.make_natural_texture(kind, np.random.default_rng(seed), 96, tone, **extra)
            colours = np.unique(image.reshape(-1, 3), axis=0)
            inside = refl.in_measured_gamut(_linear(colours), palette_hull_points, 7.8e-3)
            assert inside.all(), (kind, tone, seed, colours[~inside][:3])
            if tone == "neutral" or kind == "paper":
                # quantisation can add up to ~1 C*ab unit to a near-neutral colour
                assert float(refl.chroma_ab(_linear(colours)).max()) < refl.NEAR_NEUTRAL_CHROMA + 1.0, (kind, seed)


def test_uniform_textures_take_a_palette_entry_or_a_near_neutral_mix() -> None:
    palette = refl.load_palette()
    encoded = textures._to_u8(palette.rgb)
    grained = 0
    for seed in range(40):
        image = tn.make_natural_texture("uniform", np.random.default_rng(seed), 64, "chromatic").reshape(-1, 3)
        # one colour, mixed by the grain (if any) with a darker grey: its brightest texel is the colour
        # itself, no texel is lighter or more colourful, none darker than the grain allows
        y = _linear(image) @ refl.RGB_TO_XYZ[1]
        colour = image[int(np.argmax(y))]  # (by channel sum, an 8-bit tie can pick a grained texel)
        y0 = float(_linear(colour) @ refl.RGB_TO_XYZ[1])
        assert y.max() <= y0 * (1 + 1e-9) and y.min() >= y0 * (1.0 - tn.GRAIN_AMPLITUDE[1]) - 2e-3
        assert refl.chroma_ab(_linear(image)).max() <= refl.chroma_ab(_linear(colour)) + 1.0
        grained += int(np.unique(image, axis=0).shape[0] > 1)
        is_entry = bool(np.any(np.all(encoded == colour, axis=1)))
        assert is_entry or refl.chroma_ab(_linear(colour)) < refl.NEAR_NEUTRAL_CHROMA + 1.0, (seed, colour)
    assert 20 <= grained <= 38  # GRAIN_SHARE = 0.75 of them carry a fine grain
    # and arbitrary RGB albedos (generator 0.1.0) are not palette entries
    legacy = textures.make_texture("uniform", np.random.default_rng(0), 16)[0, 0]
    assert not np.any(np.all(encoded == legacy, axis=1))


@pytest.mark.parametrize("kind", KINDS)
def test_textures_are_deterministic_and_tileable(kind: str) -> None:
    a = tn.make_natural_texture(kind, np.random.default_rng(21), 128, "chromatic")
    b = tn.make_natural_texture(kind, np.random.default_rng(21), 128, "chromatic")
    assert a.shape == (128, 128, 3) and a.dtype == np.uint8
    assert textures.encode_png(a) == textures.encode_png(b)
    c = tn.make_natural_texture(kind, np.random.default_rng(22), 128, "chromatic")
    assert not np.array_equal(a, c)
    # tileable: the wrap-around step (last row to first) is no stronger than the strongest step
    # between neighbouring rows inside the tile (a pattern's period boundary repeats inside it)
    x = a.astype(np.float64)
    for axis in (0, 1):
        other = 1 - axis
        inner = np.abs(np.diff(x, axis=axis)).mean(axis=(other, 2))
        seam = float(np.abs(np.take(x, 0, axis=axis) - np.take(x, -1, axis=axis)).mean())
        assert seam <= 1.05 * inner.max() + 1.0, (kind, axis, seam, inner.max())


def test_the_tileability_check_sees_a_seam() -> None:
    # the same 1/f field without the periodic wrap: a crop of a larger tile is not tileable
    big = tn.make_natural_texture("fine_noise", np.random.default_rng(3), 256, "chromatic")
    x = big[:128, :128].astype(np.float64)
    inner = np.abs(np.diff(x, axis=0)).mean(axis=(1, 2))
    seam = float(np.abs(x[0] - x[-1]).mean())
    assert seam > 1.05 * inner.max() + 1.0


@pytest.mark.parametrize("size", [8, 9, 50, 97])
def test_every_kind_builds_at_odd_sizes(size: int) -> None:
    for kind in KINDS:
        for tone in tn.TONES:
            image = tn.make_natural_texture(kind, np.random.default_rng(size), size, tone)
            assert image.shape == (size, size, 3) and image.dtype == np.uint8


def test_bad_kind_tone_or_size_is_refused() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="kind"):
        tn.make_natural_texture("marble", rng, 64)
    with pytest.raises(ValueError, match="tone"):
        tn.make_natural_texture("wood", rng, 64, "pastel")
    with pytest.raises(ValueError, match="size"):
        tn.make_natural_texture("wood", rng, 4)


def test_pool_uses_natural_textures_for_0_2_0_and_the_first_ones_for_0_1_0() -> None:
    v020 = AssetPool(spec_from_recipe(8, 1, texture_size=64, generator_version="0.2.0"))
    v030 = AssetPool(spec_from_recipe(8, 1, texture_size=64, generator_version="0.3.0"))
    size = v020.spec.texture_size
    for j in (6, 8, 11, 18):  # fine_noise (neutral), wood, paper, fine_noise (chromatic)
        tex_id = f"tex_{j:04d}"
        kind, tone = v020.texture_plan(tex_id)
        expected = tn.make_natural_texture(kind, rng_for(8, -1, f"texture:{tex_id}"), size, tone)
        assert np.array_equal(v020.texture(tex_id), expected)
        retuned = tn.make_natural_texture(kind, rng_for(8, -1, f"texture:{tex_id}"), size, tone, chroma_jitter=True,
                                          neutral_lightness_skew=tn.NEUTRAL_LIGHTNESS_SKEW_0_3_0)
        assert np.array_equal(v030.texture(tex_id), retuned)
        if kind != "paper":  # paper has no near-neutral draw and no jitter: the same in both
            assert not np.array_equal(retuned, expected), tex_id
    old = AssetPool(spec_from_recipe(8, 1, generator_version=LEGACY_GENERATOR_VERSION))
    expected = textures.make_texture(textures.TEXTURE_KINDS[3], rng_for(8, -1, "texture:tex_0003"), old.spec.texture_size)
    assert np.array_equal(old.texture("tex_0003"), expected)


def _chroma_detail(image: np.ndarray) -> float:
    """Median absolute deviation of the log chromaticity ratios log(R/G), log(B/G) (linear) from
    their mean over the four texels 4 away: chromatic detail at a few texels' scale."""
    lin = _linear(image.reshape(-1, 3)).reshape(image.shape) + 1e-4
    out = []
    for ratio in (np.log(lin[..., 0] / lin[..., 1]), np.log(lin[..., 2] / lin[..., 1])):
        around = (np.roll(ratio, 4, 0) + np.roll(ratio, -4, 0) + np.roll(ratio, 4, 1) + np.roll(ratio, -4, 1)) / 4
        out.append(float(np.median(np.abs(ratio - around))))
    return float(np.mean(out))


@pytest.mark.parametrize("kind", ["uniform", "gradient", "luminance_detail", "wood"])
def test_chroma_jitter_adds_fine_chromatic_variation_to_chromatic_textures_only(kind: str) -> None:
    """Generator 0.3.0: a chromatic texture varies in chromaticity at a few texels' scale (so its
    shading is no pure scaling of one colour), keeps its mean luminance within 20 % (never above), and
    is deterministic; a neutral texture is left as it is."""
    gains = []
    for seed in range(3):
        base = tn.make_natural_texture(kind, np.random.default_rng(seed), 128, "chromatic")
        jit = tn.make_natural_texture(kind, np.random.default_rng(seed), 128, "chromatic", chroma_jitter=True)
        again = tn.make_natural_texture(kind, np.random.default_rng(seed), 128, "chromatic", chroma_jitter=True)
        assert np.array_equal(jit, again)
        gains.append(_chroma_detail(jit) - _chroma_detail(base))
        y0 = _linear(base.reshape(-1, 3)) @ refl.RGB_TO_XYZ[1]
        y1 = _linear(jit.reshape(-1, 3)) @ refl.RGB_TO_XYZ[1]
        ratio = float(y1.mean()) / float(y0.mean())
        assert 0.8 < ratio < 1.005, (kind, seed, ratio)  # darkened a little at most, never lightened
        neutral = tn.make_natural_texture(kind, np.random.default_rng(seed), 128, "neutral")
        assert np.array_equal(neutral, tn.make_natural_texture(kind, np.random.default_rng(seed), 128, "neutral", chroma_jitter=True))
    assert min(gains) > 0.005, (kind, gains)


def test_user_texture_folder_still_feeds_the_pool(tmp_path) -> None:
    folder = tmp_path / "tex"
    folder.mkdir()
    Image.fromarray(np.full((20, 30, 3), (200, 40, 90), dtype=np.uint8)).save(folder / "a.png")
    spec = spec_from_recipe(8, 1)
    from dataclasses import replace

    pool = AssetPool(replace(spec, user_textures=str(folder)))
    assert pool.texture_ids()[-1] == "user_tex_000"
    assert pool.texture("user_tex_000").shape == (spec.texture_size, spec.texture_size, 3)
    picks = [pick_texture(np.random.default_rng(k), pool, "object") for k in range(400)]
    share = sum(p == "user_tex_000" for p in picks) / len(picks)
    assert 0.4 < share < 0.6
