"""Generator 0.5.0's changes (issue 11, docs/scenes.md): chromatic colours drawn evenly over CIELAB hue,
and less wood on floors and close-up backdrops.

Each test checks the new behaviour and that generator 0.4.0 (chromatic colours uniform over the
palette's entries, 0.4.0's kind weights) does not have it, so the check can fail.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.scene import reflectances as refl
from ccnord_usd.scene import textures
from ccnord_usd.scene import textures_natural as tn
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe

BINS = refl.CHROMATIC_HUE_BINS_0_5_0


def _degrees_off_grey(rgb: np.ndarray) -> float:
    """Angle (degrees) between a mean linear colour and the grey axis (1, 1, 1)."""
    v = np.asarray(rgb, dtype=np.float64)
    return float(np.degrees(np.arccos(np.clip(v.sum() / (np.sqrt(3.0) * np.linalg.norm(v)), -1.0, 1.0))))


def _hue_bin(rgb: np.ndarray, bins: int = BINS) -> np.ndarray:
    lab = refl.cielab_from_linear_rgb(rgb)
    hue = np.degrees(np.arctan2(lab[..., 2], lab[..., 1])) % 360.0
    return np.minimum((hue * bins / 360.0).astype(np.int64), bins - 1)


def test_the_hue_bins_split_the_chromatic_entries_by_cielab_hue() -> None:
    palette = refl.load_palette()
    groups = palette.chromatic_hue_bins(BINS)
    assert len(groups) == BINS == 6  # no empty 60-degree bin in the measured palette
    together = np.sort(np.concatenate(groups))
    assert np.array_equal(together, np.sort(palette.chromatic))  # every chromatic entry once
    for b, members in enumerate(groups):
        assert np.all(_hue_bin(palette.rgb[members]) == b)
    # uneven: the out-of-gamut exclusion left far fewer greens / blue-greens than reds or purples
    sizes = [g.shape[0] for g in groups]
    assert max(sizes) > 2.5 * min(sizes), sizes


def test_hue_balanced_draws_are_even_over_hue_and_average_to_grey() -> None:
    palette = refl.load_palette()
    n = 60_000
    balanced = refl.draw_chromatic(np.random.default_rng(3), n, palette, BINS)
    uniform = refl.draw_chromatic(np.random.default_rng(3), n, palette, 0)
    share_b = np.bincount(_hue_bin(palette.rgb[balanced]), minlength=BINS) / n
    share_u = np.bincount(_hue_bin(palette.rgb[uniform]), minlength=BINS) / n
    assert np.all(np.abs(share_b - 1.0 / BINS) < 0.01), share_b
    assert np.max(np.abs(share_u - 1.0 / BINS)) > 0.05, share_u  # the old draw follows the entries' counts
    # the mean colour: about 5 degrees off grey (towards red) for the old draw, within 1.2 for the new
    off_b = _degrees_off_grey(palette.rgb[balanced].mean(axis=0))
    off_u = _degrees_off_grey(palette.rgb[uniform].mean(axis=0))
    assert off_b < 1.2 < 4.0 < off_u, (off_b, off_u)
    mean_u = palette.rgb[uniform].mean(axis=0)
    assert mean_u[0] > mean_u[1] and mean_u[0] > mean_u[2]  # the old bias is towards red
    # the edge between two random colours, pooled with the Minkowski norms of the methods (p = 1, 2, 5)
    rng = np.random.default_rng(4)
    for draw, low in ((lambda k: refl.draw_chromatic(rng, k, palette, BINS), True), (lambda k: refl.draw_chromatic(rng, k, palette, 0), False)):
        edge = np.abs(palette.rgb[draw(20_000)] - palette.rgb[draw(20_000)])
        offs = [_degrees_off_grey(np.mean(edge**p, axis=0) ** (1.0 / p)) for p in (1.0, 2.0, 5.0)]
        if low:
            assert max(offs) < 1.6, offs  # about 1 degree for every p
        else:
            assert offs[0] > 2.5 and offs[0] > offs[1] > offs[2], offs  # depends on p: favours p = 5


def test_the_old_draw_keeps_its_random_stream() -> None:
    """``hue_bins = 0`` is 0.2.0-0.4.0's draw exactly (their datasets' bytes depend on it)."""
    palette = refl.load_palette()
    a = refl.draw_chromatic(np.random.default_rng(9), 500, palette, 0)
    b = palette.chromatic[np.random.default_rng(9).integers(0, palette.chromatic.shape[0], size=500)]
    assert np.array_equal(a, b)
    assert not np.array_equal(refl.draw_chromatic(np.random.default_rng(9), 500, palette, BINS), a)


def test_0_5_0_textures_stay_in_the_measured_gamut_and_only_0_5_0_pools_balance_hue() -> None:
    palette = refl.load_palette()
    hull = palette.rgb
    for kind in ("sharp", "mosaic", "fine_noise", "stone"):
        image = tn.make_natural_texture(kind, np.random.default_rng(21), 64, "chromatic", palette, chroma_jitter=True,
                                        neutral_lightness_skew=tn.NEUTRAL_LIGHTNESS_SKEW_0_3_0, hue_bins=BINS)
        texels = textures.srgb_decode(np.unique(image.reshape(-1, 3), axis=0) / 255.0)
        assert refl.in_measured_gamut(texels, hull, 7.8e-3).all(), kind
    # the pool passes the version's draw down: the same texture id differs between 0.4.0 and 0.5.0,
    # while 0.4.0's is the texture the old draw makes
    new = AssetPool(spec_from_recipe(5, 1, texture_size=64, generator_version="0.5.0"))
    old = AssetPool(spec_from_recipe(5, 1, texture_size=64, generator_version="0.4.0"))
    chromatic = [t for t in old.texture_ids() if old.texture_plan(t) == ("mosaic", "chromatic")]
    assert chromatic and new.texture_plan(chromatic[0]) == old.texture_plan(chromatic[0])
    assert not np.array_equal(new.texture(chromatic[0]), old.texture(chromatic[0]))


def test_0_5_0_puts_less_wood_on_floors_and_backdrops_only() -> None:
    from ccnord_usd.scene.materials import pick_texture, role_tables

    new, old = role_tables("0.5.0")[0], role_tables("0.4.0")[0]
    assert new["object"] == old["object"] and new["wall"] == old["wall"]
    for role in ("floor", "closeup_surface"):
        assert new[role]["wood"] < 0.5 * old[role]["wood"], role
        assert {k: v for k, v in new[role].items() if k != "wood"} == {k: v for k, v in old[role].items() if k != "wood"}
    # drawn: the share of wood floors falls (wood is chromatic: the tone draw is the same in both)
    shares = {}
    for version in ("0.4.0", "0.5.0"):
        pool = AssetPool(spec_from_recipe(5, 1, texture_size=32, generator_version=version))
        rng = np.random.default_rng(8)
        picks = [pool.texture_plan(pick_texture(rng, pool, "floor"))[0] for _ in range(300)]
        shares[version] = picks.count("wood") / len(picks)
    assert shares["0.5.0"] < 0.6 * shares["0.4.0"] and shares["0.4.0"] > 0.2, shares


def test_clip_limited_intensity_lowers_only_an_intensity_that_clips() -> None:
    from ccnord_usd.scene.exposure import ExposureRule, clip_limited_intensity

    rule = ExposureRule(clip_headroom=0.85)
    radiance = np.full((10_000, 3), 0.01)
    radiance[:30] = (0.5, 0.1, 0.1)  # 0.3 % of the rays: the 99.9th percentile of the largest channel is 0.5
    assert clip_limited_intensity(radiance, rule, 1.0) == 1.0  # 0.5 <= 0.85: kept exactly
    lowered = clip_limited_intensity(radiance, rule, 4.0)
    assert lowered < 4.0 and 0.85 * 2 ** (-1 / 64) < 0.5 * lowered <= 0.85
    assert clip_limited_intensity(np.zeros((100, 3)), rule, 3.0) == 3.0  # nothing lit: nothing to limit
    nan = radiance.copy()
    nan[0] = np.nan
    assert clip_limited_intensity(nan, rule, 4.0) == lowered  # NaN counts as 0 (one ray of 10,000)


def test_0_5_0_checks_the_clip_on_a_finer_grid() -> None:
    """Seed 777 scene 50 (a room whose lamp stands right beside a surface at the frame's bottom edge): the
    generator's 64-column estimate puts the clip percentile within the headroom, the 128-column one does not;
    0.5.0 lowers the intensity until the finer grid is within it (0.4.0 kept the coarse choice)."""
    from ccnord_usd.dataset import catalogue_for
    from ccnord_usd.scene.exposure import CLIP_CHECK_COLUMNS_0_5_0, estimate_scene, intensity_for_target
    from ccnord_usd.scene.generate import exposure_rule, generate_scene

    spec = spec_from_recipe(777, 200, resolution=(700, 482), generator_version="0.5.0")
    pool = AssetPool(spec)
    scene = generate_scene(spec, pool, catalogue_for(spec), 50)
    rule = exposure_rule(spec)
    coarse_choice, _binding = intensity_for_target(estimate_scene(scene, pool).radiance, rule, fallback=1.0)
    fine = estimate_scene(scene, pool, columns=CLIP_CHECK_COLUMNS_0_5_0).radiance

    def clip_level(intensity: float) -> float:
        return float(np.percentile((fine * intensity).max(axis=1), 100.0 * (1.0 - rule.clip_fraction)))

    assert clip_level(coarse_choice) > 1.2 * rule.clip_headroom  # what the coarse grid alone would give
    assert scene.light.intensity < coarse_choice
    assert rule.clip_headroom * 0.97 < clip_level(scene.light.intensity) <= rule.clip_headroom * 1.001
    assert scene.composition.median_luminance > 0.1  # still exposed like a camera


@pytest.mark.parametrize("version", ["0.5.0", "0.6.0"])
def test_objects_in_frame_agrees_with_usd_and_0_5_0_rooms_face_their_content(tmp_path, version) -> None:
    """The facing rule: the generator's frustum count equals USD's own (Gf.Frustum of the written
    camera) on generated stages, every 0.5.0 room frames at least max(1, n // 3) object centres, and a
    camera turned away from the content breaks the rule."""
    from dataclasses import replace

    from pxr import Gf, Usd, UsdGeom

    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.illuminants.catalogue import load_catalogue
    from ccnord_usd.scene.generate import FACING_POINT_HEIGHT_M, faces_content, generate_scene, objects_in_frame

    spec = spec_from_recipe(11, 6, resolution=(160, 110), generator_version=version)  # the rule holds from 0.5.0 on
    generate_dataset(tmp_path / "d", spec, quiet=True)
    pool, catalogue = AssetPool(spec), load_catalogue()
    rooms = 0
    for index in range(spec.scenes):
        stage = Usd.Stage.Open(str(tmp_path / "d" / "stages" / f"scene_{index:05d}.usda"))
        if not stage.GetPrimAtPath("/Scene/Geometry/Room"):
            continue
        rooms += 1
        cache = UsdGeom.XformCache()
        frustum = UsdGeom.Camera(stage.GetPrimAtPath("/Scene/Camera")).GetCamera().frustum
        centres = [cache.GetLocalToWorldTransform(p).ExtractTranslation() for p in stage.Traverse()
                   if p.IsA(UsdGeom.Mesh) and p.GetName().startswith("obj_")]
        usd_count = sum(frustum.Intersects(Gf.Vec3d(c[0], c[1], FACING_POINT_HEIGHT_M)) for c in centres)
        assert usd_count >= max(1, len(centres) // 3), index
        scene = generate_scene(spec, pool, catalogue, index)
        placed = scene.objects[1:]
        assert objects_in_frame(scene.camera, placed) == usd_count
        assert faces_content(scene.camera, placed)
        # turned around (target mirrored through the camera): nothing of the content in view
        p, t = np.array(scene.camera.position), np.array(scene.camera.target)
        away = replace(scene.camera, target=tuple(2 * p - t))
        assert objects_in_frame(away, placed) == 0 and not faces_content(away, placed)
    assert rooms >= 2
