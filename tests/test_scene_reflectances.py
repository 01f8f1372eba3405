"""The reflectance palette of generator 0.2.0: measured colours, their gamut, the near-neutral shares.

The measured sets are converted here again, independently of the build script, with colour-science's
own sRGB conversion (``colour.XYZ_to_RGB`` with the Bradford CAT for the Munsell data under C).
"""

from __future__ import annotations

from collections import Counter

import colour
import numpy as np
import pytest

from ccnord_usd.scene import build_palette, materials, reflectances as refl, textures, textures_natural
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from ccnord_usd.version import LEGACY_GENERATOR_VERSION

_CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
_D65 = colour.SDS_ILLUMINANTS["D65"]
_XY = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]


pytestmark = pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")


def _srgb_linear(xyz: np.ndarray, illuminant_xy: np.ndarray) -> np.ndarray:
    return colour.XYZ_to_RGB(xyz, "sRGB", illuminant=illuminant_xy, chromatic_adaptation_transform="Bradford")


@pytest.fixture(scope="module")
def measured() -> dict[str, np.ndarray]:
    """Every colour of the measured sets (in and out of the Rec.709 gamut), linear Rec.709 under D65."""
    from colour.notation.datasets.munsell import MUNSELL_COLOURS_REAL

    out = {}
    for name in build_palette.SPECTRAL_COLOURCHECKERS:
        sds = colour.characterisation.SDS_COLOURCHECKERS[name]
        out[name] = np.array([_srgb_linear(colour.sd_to_XYZ(sd, _CMFS, _D65) / 100.0, _XY["D65"]) for sd in sds.values()])
    xyy = np.array([v for _, v in MUNSELL_COLOURS_REAL], dtype=np.float64)
    xyy[:, 2] *= 0.975 / 100.0
    out["Munsell"] = _srgb_linear(colour.xyY_to_XYZ(xyy), _XY["C"])
    return out


def _all(measured: dict[str, np.ndarray]) -> np.ndarray:
    return np.vstack(list(measured.values()))


def test_palette_entries_are_the_measured_colours_inside_rec709(measured: dict[str, np.ndarray]) -> None:
    palette = refl.load_palette()
    assert palette.rgb.min() >= 0.0 and palette.rgb.max() <= 1.0
    by_set = Counter(palette.sets)
    assert by_set["Munsell renotation (real)"] > 1400 and by_set["Munsell neutral (ASTM D1535)"] == 18
    for name in build_palette.SPECTRAL_COLOURCHECKERS:
        ours = palette.rgb[[s == name for s in palette.sets]]
        theirs = measured[name][np.all((measured[name] >= 0) & (measured[name] <= 1), axis=1)]
        assert ours.shape == theirs.shape
        # colour's 4-digit matrix and D65 whitepoint vs ours: agree to 2e-3 (the white normalisation)
        assert np.abs(ours - theirs).max() < 2e-3
    ours = palette.rgb[[s == "Munsell renotation (real)" for s in palette.sets]]
    m = measured["Munsell"]
    theirs = m[np.all((m >= 0) & (m <= 1), axis=1)]
    assert np.abs(ours - theirs).max() < 2e-3
    # the excluded ones are exactly the out-of-gamut measured colours
    assert ours.shape[0] + int(np.sum(np.any((m < 0) | (m > 1), axis=1))) == m.shape[0]


def test_palette_and_its_draws_lie_in_the_measured_gamut(measured: dict[str, np.ndarray]) -> None:
    hull_points = _all(measured)
    palette = refl.load_palette()
    assert refl.in_measured_gamut(palette.rgb, hull_points, 1e-3).all()
    draws = refl.draw_albedos(np.random.default_rng(3), 3000, 0.5)
    assert refl.in_measured_gamut(draws, hull_points, 1e-3).all()
    # The measured gamut is wide (Munsell colours beyond Rec.709 included): it holds most of the
    # cube below the whitest chart patch, but not bright saturated yellows or anything whiter than
    # the whitest measured surface, which arbitrary RGB albedos (generator 0.1.0) do reach.
    outside = np.array([[0.9, 0.9, 0.03], [0.81, 0.89, 0.16], [0.95, 0.95, 0.95], [1.0, 1.0, 1.0]])
    assert not refl.in_measured_gamut(outside, hull_points, 1e-3).any()
    legacy = textures.legacy_colours(np.random.default_rng(3), 3000, None)
    assert not refl.in_measured_gamut(legacy, hull_points, 1e-3).all()


def test_neutral_greys_are_equal_channel_and_the_cielab_matches_colour_science() -> None:
    palette = refl.load_palette()
    grey = palette.rgb[[n.startswith("N") and s.startswith("Munsell neutral") for n, s in zip(palette.names, palette.sets)]]
    assert np.abs(grey - grey.mean(axis=1, keepdims=True)).max() < 1e-6
    n5 = palette.rgb[palette.names.index("N5")]
    assert abs(float(n5[0]) - float(colour.notation.munsell.luminance_ASTMD1535(5.0)) / 100.0) < 1e-6
    xyz = colour.RGB_to_XYZ(palette.rgb[:50], "sRGB")
    lab = colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(colour.RGB_to_XYZ(np.ones(3), "sRGB")))
    assert np.abs(lab - palette.lab[:50]).max() < 0.05
    assert refl.chroma_ab(np.zeros(3)) == 0.0


def test_draws_follow_the_neutral_share() -> None:
    rng = np.random.default_rng(11)
    for share in (0.0, 0.3, 1.0):
        c = refl.chroma_ab(refl.draw_albedos(rng, 20000, share))
        frac = float(np.mean(c < refl.NEAR_NEUTRAL_CHROMA))
        assert abs(frac - share) < 0.015, (share, frac)
    neutral = refl.draw_albedos(rng, 5000, 1.0)
    lightness = refl.cielab_from_linear_rgb(neutral)[:, 0]
    assert lightness.min() < 20 and lightness.max() > 90  # the whole grey scale
    assert float(np.median(refl.chroma_ab(neutral))) > 1.5  # tinted greys, not only exact greys
    with pytest.raises(ValueError):
        refl.draw_albedos(rng, 1, 1.5)


@pytest.mark.parametrize("version", ["0.2.0", "0.3.0", "0.4.0"])
def test_roles_take_near_neutral_textures_in_the_documented_proportions(version: str) -> None:
    pool = AssetPool(spec_from_recipe(5, 1, generator_version=version))
    kind_weights, min_luminance = materials.role_tables(version)
    tones = Counter(pool.texture_plan(t)[1] for t in pool.texture_ids())
    assert tones["neutral"] + tones["chromatic"] == pool.spec.texture_pool_size
    assert 0.35 < tones["neutral"] / pool.spec.texture_pool_size < 0.55
    rng = np.random.default_rng(5)
    for role, share in materials.ROLE_NEUTRAL_SHARE.items():
        picks = [pool.texture_plan(materials.pick_texture(rng, pool, role)) for _ in range(3000)]
        frac = sum(tone == "neutral" for _, tone in picks) / len(picks)
        assert abs(frac - share) < 0.035, (role, frac)
        assert all(kind_weights[role].get(kind, 0.0) > 0.0 for kind, _ in picks)
        if role == "object":  # 0.3.0 and later: few smooth, uniformly coloured objects (0.2.0: about 4 %)
            uniform = sum(kind == "uniform" for kind, _ in picks) / len(picks)
            assert (uniform > 0.025) if version == "0.2.0" else (uniform < 0.02), uniform
        mosaic = sum(kind == "mosaic" for kind, _ in picks) / len(picks)  # 0.4.0's kind, on every role
        assert (mosaic > 0.03) if version == "0.4.0" else (mosaic == 0.0), (role, mosaic)
        # large surfaces are redrawn (same tone) while too dark: (almost) every pick has the role's least mean luminance
        ids = [materials.pick_texture(rng, pool, role) for _ in range(300)]
        dark = sum(materials.texture_mean_luminance(pool, t) < min_luminance[role] for t in ids)
        assert dark <= 6, (role, dark)  # 2 %: the redraws are bounded (0.3.0's walls: 4 of 300 with seed 5)
        assert all(kind_weights[role].get(pool.texture_plan(t)[0], 0.0) > 0.0 for t in ids)
    # and the floor does bite: some pool textures are darker than the walls' floor
    assert min(materials.texture_mean_luminance(pool, t) for t in pool.texture_ids()[:48]) < min_luminance["wall"]
    with pytest.raises(ValueError, match="role"):
        materials.pick_texture(rng, pool, "ceiling_fan")


def test_pick_texture_is_deterministic_and_works_on_a_legacy_pool() -> None:
    pool = AssetPool(spec_from_recipe(5, 1))
    a = [materials.pick_texture(np.random.default_rng(9), pool, r) for r in materials.ROLES]
    b = [materials.pick_texture(np.random.default_rng(9), pool, r) for r in materials.ROLES]
    assert a == b
    legacy = AssetPool(spec_from_recipe(5, 1, generator_version=LEGACY_GENERATOR_VERSION))
    ids = set(legacy.texture_ids())
    assert all(materials.pick_texture(np.random.default_rng(k), legacy, "wall") in ids for k in range(20))
    assert textures_natural.texture_plan(0) == ("uniform", "neutral")


def test_the_committed_palette_is_reproduced_by_the_build_script() -> None:
    assert build_palette.palette_to_json(build_palette.rebuild()) == build_palette.PALETTE_PATH.read_text(encoding="utf-8")
