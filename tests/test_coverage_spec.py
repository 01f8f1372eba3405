"""Dataset specs (ccnord_usd/spec.py): every bound is enforced with a message naming it, and specs round-trip."""

from __future__ import annotations

import pytest

from ccnord_usd.spec import (
    MAX_LIGHTS,
    MAX_POOL_SIZE,
    MAX_RESOLUTION,
    MAX_SCENES,
    MAX_SEED,
    MAX_TEXTURE_SIZE,
    MIN_TEXTURE_SIZE,
    DatasetSpec,
    NoisePolicy,
    load_recipe,
    spec_from_recipe,
)
from ccnord_usd.version import LEGACY_GENERATOR_VERSION


@pytest.mark.parametrize("overrides, words", [
    ({"seed": -1}, "seed must be non-negative, got -1"),
    ({"seed": MAX_SEED}, "seed must be below 2^63"),
    ({"scenes": 0}, "scenes must be at least 1, got 0"),
    ({"scenes": MAX_SCENES + 1}, f"scenes must be at most {MAX_SCENES}"),
    ({"resolution": (0, 10)}, "resolution must be positive, got 0x10"),
    ({"resolution": (10, MAX_RESOLUTION + 1)}, f"resolution must be at most {MAX_RESOLUTION} per side"),
    ({"texture_size": MIN_TEXTURE_SIZE - 1}, f"texture_size must be in [{MIN_TEXTURE_SIZE}, {MAX_TEXTURE_SIZE}]"),
    ({"texture_size": MAX_TEXTURE_SIZE + 1}, "texture_size must be in"),
    ({"mesh_pool_size": MAX_POOL_SIZE + 1}, f"asset pools must have at most {MAX_POOL_SIZE} entries"),
    ({"texture_pool_size": 1}, "asset pools need at least 2 entries each"),
    ({"setups": ("closeup", "garden")}, "setups must be among"),
    ({"setups": ()}, "setups must be among"),
    ({"setup_weights": (1.0,)}, "setup_weights must be non-negative, one per setup"),
    ({"setup_weights": (0.0, 0.0)}, "setup_weights must be non-negative"),
    ({"setup_weights": (1.0, -0.5)}, "setup_weights must be non-negative"),
    ({"generator_version": "9.9.9"}, "generator_version must be one of"),
    ({"exposure_rule": "auto"}, "exposure_rule must be one of"),
    ({"exposure_percentile": 0.0}, "exposure_percentile must be in (0, 100]"),
    ({"exposure_percentile": 100.5}, "exposure_percentile must be in (0, 100]"),
    ({"exposure_target": 1.0}, "exposure_target must be in (0, 1)"),
    ({"exposure_clip_fraction": 0.0}, "exposure_clip_fraction must be in (0, 1)"),
    ({"exposure_median_max": 1.5}, "exposure_median_max must be in (0, 1)"),
    ({"lights": 0}, f"lights must be an integer in [1, {MAX_LIGHTS}], got 0"),
    ({"lights": MAX_LIGHTS + 1}, "lights must be an integer"),
    ({"lights": True}, "got True"),
    ({"lights": 2.0}, "got 2.0"),
    ({"lights": 2, "generator_version": LEGACY_GENERATOR_VERSION}, f"lights > 1 needs generator 0.2.0 or later, not {LEGACY_GENERATOR_VERSION}"),
])
def test_every_bound_is_enforced(overrides, words):
    values = {"seed": 1, "scenes": 2, **overrides}
    seed, scenes = values.pop("seed"), values.pop("scenes")
    with pytest.raises(ValueError) as info:
        spec_from_recipe(seed, scenes, **values)
    assert words in str(info.value)


def test_the_bounds_themselves_are_allowed():
    spec = spec_from_recipe(MAX_SEED - 1, MAX_SCENES, resolution=(1, MAX_RESOLUTION), texture_size=MIN_TEXTURE_SIZE,
                            exposure_percentile=100.0, lights=MAX_LIGHTS)
    assert (spec.seed, spec.scenes, spec.resolution, spec.lights) == (MAX_SEED - 1, MAX_SCENES, (1, MAX_RESOLUTION), MAX_LIGHTS)


@pytest.mark.parametrize("noisy_fraction, variances, words", [
    (-0.1, (1e-4,), "noisy_fraction must be in [0, 1]"),
    (1.5, (1e-4,), "noisy_fraction must be in [0, 1]"),
    (0.3, (), "noise variances must be positive"),
    (0.3, (1e-4, 0.0), "noise variances must be positive"),
    (0.3, (float("nan"),), "noise variances must be positive"),
])
def test_noise_policy_bounds(noisy_fraction, variances, words):
    with pytest.raises(ValueError) as info:
        NoisePolicy(noisy_fraction, variances)
    assert words in str(info.value)


@pytest.mark.parametrize("recipe, words", [
    ([1, 2], "a recipe is a JSON object, not list"),
    ({"setups": ["closeup"]}, "recipe has no key 'resolution'"),
    ({**load_recipe(), "noise": None}, "malformed recipe value"),
])
def test_malformed_recipes_are_one_value_error(recipe, words):
    with pytest.raises(ValueError) as info:
        spec_from_recipe(1, 1, recipe)
    assert words in str(info.value)


def test_json_round_trip_and_the_legacy_form():
    spec = spec_from_recipe(7, 3, resolution=(64, 44), lights=2, illuminant_sources=(("cube", "/x.csv"),))
    d = spec.to_json()
    assert d["lights"] == 2 and d["illuminant_sources"] == {"cube": "/x.csv"} and d["resolution"] == [64, 44]
    assert DatasetSpec.from_json(d) == spec
    one = spec_from_recipe(7, 3)
    assert "lights" not in one.to_json() and DatasetSpec.from_json(one.to_json()) == one
    legacy = spec_from_recipe(7, 3, generator_version=LEGACY_GENERATOR_VERSION, exposure_target=0.5)
    ld = legacy.to_json()
    assert "generator_version" not in ld and "exposure_target" not in ld  # the form of 0.1.0 manifests
    back = DatasetSpec.from_json(ld)
    assert back.generator_version == LEGACY_GENERATOR_VERSION and back == legacy
    # a 0.1.0 spec does not use the exposure settings: they are reset to the defaults, so all 0.1.0 specs agree
    assert legacy.exposure_target == spec_from_recipe(7, 3, generator_version=LEGACY_GENERATOR_VERSION).exposure_target
