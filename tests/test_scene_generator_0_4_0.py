"""Generator 0.4.0's changes (issue 11, docs/scenes.md): the ``mosaic`` texture kind and the clip
headroom 0.85.

Each test checks the new behaviour and, where it applies, that generator 0.3.0 does not have it, so
the check can fail.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.scene import exposure
from ccnord_usd.scene import reflectances as refl
from ccnord_usd.scene import textures
from ccnord_usd.scene import textures_natural as tn
from ccnord_usd.scene.exposure import intensity_for_target
from ccnord_usd.scene.generate import exposure_rule
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe


def _chip_edges(image: np.ndarray) -> float:
    """Fraction of horizontally neighbouring texels whose colours differ."""
    return float(np.mean(np.any(image[:, 1:] != image[:, :-1], axis=2)))


def test_mosaic_textures_have_fine_chips_of_many_measured_hues() -> None:
    palette = refl.load_palette()
    for k in range(6):
        rng = np.random.default_rng(100 + k)
        image = tn.make_natural_texture("mosaic", rng, 256, "chromatic", palette)  # no jitter: chips are flat
        lab = refl.cielab_from_linear_rgb(textures.srgb_decode(np.unique(image.reshape(-1, 3), axis=0) / 255.0))
        chromatic = np.hypot(lab[:, 1], lab[:, 2]) >= refl.NEAR_NEUTRAL_CHROMA
        hues = np.unique((np.degrees(np.arctan2(lab[chromatic, 2], lab[chromatic, 1])) % 360.0) // 30.0)
        assert len(hues) >= 3, hues  # several hues, not one colour's shades
        edges = _chip_edges(image)
        # chips of 8-21 texels: a colour change every 8-21 texels along a row (shade steps add none inside a chip)
        assert 1 / 24 < edges < 1 / 6, edges
        # the paper's sharp colour changes (without 0.2.0's grain, which varies every texel) are coarser
        sharp = textures.make_texture("sharp", np.random.default_rng(100 + k), 256, colours=refl.palette_colours(0.1, palette))
        assert _chip_edges(sharp) < 0.5 * edges, (_chip_edges(sharp), edges)


def test_mosaic_is_a_0_4_0_pool_kind_only() -> None:
    for version, expect in (("0.3.0", False), ("0.4.0", True)):
        pool = AssetPool(spec_from_recipe(5, 1, texture_size=64, generator_version=version))
        kinds = [pool.texture_plan(t) for t in pool.texture_ids()]
        assert (("mosaic", "chromatic") in kinds) is expect and (("mosaic", "neutral") in kinds) is expect


def test_the_0_4_0_exposure_rule_leaves_more_clip_headroom() -> None:
    new = exposure_rule(spec_from_recipe(1, 1, generator_version="0.4.0"))
    old = exposure_rule(spec_from_recipe(1, 1, generator_version="0.3.0"))
    assert new.clip_headroom == exposure.CLIP_HEADROOM_0_4_0 < old.clip_headroom == exposure.CLIP_HEADROOM
    # a scene whose highlight binds: one bright red patch on 0.2 % of the rays, grey elsewhere
    radiance = np.full((5000, 3), 0.01)
    radiance[:10] = (0.2, 0.02, 0.02)
    for rule in (new, old):
        intensity, binding = intensity_for_target(radiance, rule, fallback=1.0)
        assert binding == "clip"
        top = np.percentile((radiance * intensity).max(axis=1), 99.9)
        assert rule.clip_headroom * 2 ** (-1 / 64) < top <= rule.clip_headroom
