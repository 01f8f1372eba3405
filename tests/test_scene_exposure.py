"""Camera-like exposure (generator 0.2.0): the ray-cast estimate and the exposure rule, checked against
closed forms and against real VTK renders of generated scenes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.dataset import catalogue_for, generate_dataset
from ccnord_usd.scene.exposure import (
    CLIP_HEADROOM,
    INTENSITY_STEPS_PER_STOP,
    MEDIAN_HEADROOM,
    REC709_LUMINANCE,
    ExposureRule,
    SceneRayCaster,
    camera_ray_grid,
    estimate_scene,
    intensity_for_target,
)
from ccnord_usd.scene.generate import _rig_camera, exposure_rule, generate_scene
from ccnord_usd.scene.meshes import make_mesh, make_surface
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from ccnord_usd.usd.stage_writer import stage_relpath

#: |p99 of the VTK render - target| / target where the percentile rule binds (measured: within 3 %).
PERCENTILE_RTOL = 0.08
#: Largest clipped fraction (a channel above 1) of a VTK render (the rule aims at 0.1 % with headroom).
MAX_RENDER_CLIP = 0.001


def _uniform_texture(value: int) -> np.ndarray:
    return np.full((8, 8, 3), value, dtype=np.uint8)


def _identity() -> np.ndarray:
    return np.eye(4)


def test_estimate_of_a_lit_plane_is_the_closed_form() -> None:
    """rho/pi * cos / d^2 for a uniform plane under a point light; sRGB 128 decodes to 0.21586."""
    plane = make_surface(8.0, 8.0)
    caster = SceneRayCaster([(plane, _identity(), _uniform_texture(128))], enclosure=1)
    camera = _rig_camera(np.array([0.0, -1.5, 1.2]), np.array([0.0, 0.5, 0.0]), 36.0 / 1.5, near=0.01)
    light = np.array([0.3, 0.2, 1.0])
    est = caster.estimate(camera, (150, 100), light, columns=30)
    origin, dirs, shape = camera_ray_grid(camera, (150, 100), 30)
    assert shape == (20, 30) and not est.miss.any() and not est.unlit.any()
    t = -origin[2] / dirs[:, 2]
    p = origin + t[:, None] * dirs
    d2 = np.sum((light - p) ** 2, axis=1)
    cos = (light[2] - p[:, 2]) / np.sqrt(d2)
    rho = ((128 / 255 + 0.055) / 1.055) ** 2.4
    np.testing.assert_allclose(est.radiance, np.repeat((rho / math.pi * cos / d2)[:, None], 3, axis=1), rtol=1e-5)
    np.testing.assert_allclose(est.distance, t, rtol=1e-5)


def test_shadow_and_back_facing_points_are_unlit() -> None:
    plane = make_surface(8.0, 8.0)
    box = make_mesh("box", np.random.default_rng(1))
    lift = np.eye(4)
    lift[3, :3] = (0.0, 0.0, 0.0)
    caster = SceneRayCaster([(plane, _identity(), _uniform_texture(200)), (box, lift, _uniform_texture(200))], enclosure=1)
    camera = _rig_camera(np.array([0.0, -0.6, 0.6]), np.array([0.0, 0.0, 0.0]), 24.0, near=0.01)
    over = caster.estimate(camera, (150, 100), np.array([0.0, 0.0, 1.0]), columns=60)
    # a light straight above the box: its shadow is under the box (hidden); no unlit point seen
    assert over.unlit.sum() == 0 or over.unlit.mean() < 0.02
    low = caster.estimate(camera, (150, 100), np.array([0.0, 0.6, 0.05]), columns=60)
    # a low light behind the box: the box's camera-facing side is back-facing and its shadow falls forward
    assert low.unlit.mean() > 0.05
    assert np.all(low.radiance[low.unlit] == 0.0)
    below = caster.estimate(camera, (150, 100), np.array([0.0, 0.0, -1.0]), columns=60)
    assert below.unlit[~below.miss].all()  # the plane faces away from a light under it


def test_a_miss_is_reported_where_nothing_is_hit() -> None:
    plane = make_surface(1.0, 1.0)
    caster = SceneRayCaster([(plane, _identity(), _uniform_texture(200))])
    camera = _rig_camera(np.array([0.0, -1.5, 0.5]), np.array([0.0, 0.0, 0.0]), 24.0, near=0.01)
    est = caster.estimate(camera, (150, 100), np.array([0.0, 0.0, 1.0]), columns=30)
    assert 0.3 < est.miss.mean() < 1.0 and np.all(est.radiance[est.miss] == 0.0)


def test_rule_puts_the_percentile_at_the_target_unless_clip_or_median_binds() -> None:
    rng = np.random.default_rng(5)
    grey = np.repeat(rng.uniform(0.01, 0.1, 4000)[:, None], 3, axis=1)
    rule = ExposureRule(percentile=99.0, target=0.8, clip_fraction=0.001, median_max=0.9)
    i, binding = intensity_for_target(grey, rule, fallback=1.0)
    assert binding == "percentile"
    y = grey @ REC709_LUMINANCE * i
    assert 0.8 * 2 ** (-1 / INTENSITY_STEPS_PER_STOP) <= np.percentile(y, 99) <= 0.8
    # one saturated red region: the red channel would clip, so the clip constraint lowers the intensity
    red = grey.copy()
    red[:400] = (0.3, 0.0, 0.0)
    i2, binding2 = intensity_for_target(red, rule, fallback=1.0)
    assert binding2 == "clip" and i2 < i
    assert np.percentile((red * i2).max(axis=1), 99.9) <= CLIP_HEADROOM
    # a flat scene: the median cap binds
    flat = np.full((4000, 3), 0.05)
    i3, binding3 = intensity_for_target(flat, ExposureRule(median_max=0.3), fallback=1.0)
    cap = 0.3 * MEDIAN_HEADROOM  # below the rule's cap: margin for the estimate's error
    assert binding3 == "median" and cap * 2 ** (-1 / INTENSITY_STEPS_PER_STOP) <= 0.05 * i3 <= cap
    # nothing lit: the fallback
    assert intensity_for_target(np.zeros((10, 3)), rule, fallback=7.0) == (7.0, "fallback")
    assert intensity_for_target(np.full((10, 3), np.nan), rule, fallback=7.0) == (7.0, "fallback")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """8 scenes of generator 0.2.0 at 160x110, their canonical VTK renders and estimates."""
    from render_backends.base import RenderOptions
    from render_backends.vtk_backend import VTKBackend

    root = tmp_path_factory.mktemp("exposure") / "d"
    spec = spec_from_recipe(777, 8, resolution=(160, 110))
    generate_dataset(root, spec, quiet=True)
    pool = AssetPool(spec)
    catalogue = catalogue_for(spec)
    backend = VTKBackend()
    out = []
    try:
        for i in range(spec.scenes):
            scene = generate_scene(spec, pool, catalogue, i)
            img = backend.render(root / stage_relpath(i), "canonical", RenderOptions(supersampling=2))
            est = estimate_scene(scene, pool)
            coarse, binding = intensity_for_target(est.radiance, exposure_rule(spec), fallback=0.0)
            if scene.light.intensity < coarse:  # generator 0.5.0: the finer clip check lowered it
                binding = "clip"
            out.append((scene, img.astype(np.float64), binding))
    finally:
        backend.close()
    return spec, out


def test_vtk_renders_meet_the_exposure_rule(rendered) -> None:
    spec, scenes = rendered
    assert {s.setup for s, _, _ in scenes} == {"closeup", "indoor"}
    bindings = []
    for scene, img, binding in scenes:
        y = img @ REC709_LUMINANCE
        p = float(np.percentile(y, spec.exposure_percentile))
        clipped = float(np.mean(np.any(img > 1.0, axis=-1)))
        assert p <= spec.exposure_target * (1 + PERCENTILE_RTOL), (scene.index, p)
        if binding == "percentile":
            assert abs(p - spec.exposure_target) <= PERCENTILE_RTOL * spec.exposure_target, (scene.index, p)
        if binding == "median":
            assert float(np.median(y)) <= spec.exposure_median_max * (1 + PERCENTILE_RTOL)
        assert clipped <= MAX_RENDER_CLIP, (scene.index, clipped)
        assert np.median(y) >= 0.05, (scene.index, float(np.median(y)))  # exposed, not dark
        bindings.append(binding)
    assert "percentile" in bindings or "clip" in bindings


def test_generator_0_1_0_exposure_is_the_worst_case_bound() -> None:
    """The old rule stays: I = pi * d_min^2 (a much darker image than the 0.2.0 rule gives)."""
    spec = spec_from_recipe(777, 4, resolution=(160, 110), generator_version="0.1.0")
    pool, catalogue = AssetPool(spec), catalogue_for(spec)
    for i in range(spec.scenes):
        scene = generate_scene(spec, pool, catalogue, i)
        assert scene.light.intensity == pytest.approx(math.pi * scene.light.min_distance**2, rel=1e-12)
        assert scene.composition is None


def test_the_manifest_spec_records_the_rule_and_0_1_0_specs_leave_it_out() -> None:
    from ccnord_usd.spec import DatasetSpec

    spec = spec_from_recipe(3, 2)
    d = spec.to_json()
    assert (d["exposure_rule"], d["exposure_percentile"], d["exposure_target"]) == ("percentile", 99.0, 0.8)
    assert d["exposure_clip_fraction"] == 0.001 and d["exposure_median_max"] == 0.3
    assert DatasetSpec.from_json(d) == spec
    custom = spec_from_recipe(3, 2, exposure_target=0.7)
    assert DatasetSpec.from_json(custom.to_json()).exposure_target == 0.7
    old = spec_from_recipe(3, 2, generator_version="0.1.0").to_json()
    assert not any(k.startswith("exposure") for k in old)
    with pytest.raises(ValueError, match="exposure_target"):
        spec_from_recipe(3, 2, exposure_target=1.2)
