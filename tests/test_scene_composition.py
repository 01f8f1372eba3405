"""Composition rules of generators 0.2.0 and later (the default version is checked), by ray casting
generated scenes on a finer grid than the generator's own, plus the cyclorama backdrop and
determinism."""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.dataset import catalogue_for
from ccnord_usd.scene import composition as rules
from ccnord_usd.scene.composition import composition_report
from ccnord_usd.scene.exposure import estimate_scene
from ccnord_usd.scene.generate import generate_scene
from ccnord_usd.scene.meshes import make_cyclorama
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from ccnord_usd.usd.stage_writer import build_stage_layer
from ccnord_usd.version import GENERATOR_VERSION, generator_at_least

#: Finer than the generator's grid (64 columns): the check does not just repeat the generator's numbers.
CHECK_COLUMNS = 96
SCENES = 24


def _reports(version: str, scenes: int = SCENES, seed: int = 31):
    spec = spec_from_recipe(seed, scenes, resolution=(160, 110), generator_version=version)
    pool, catalogue = AssetPool(spec), catalogue_for(spec)
    out = []
    for i in range(scenes):
        scene = generate_scene(spec, pool, catalogue, i)
        est = estimate_scene(scene, pool, columns=CHECK_COLUMNS)
        n_support = 1  # the support or the room (its parts merged into one mesh)
        out.append((scene, composition_report(est, scene.light.intensity, n_support)))
    return out


@pytest.fixture(scope="module")
def new_reports():
    return _reports(GENERATOR_VERSION)


def test_no_generated_scene_breaks_the_composition_rules(new_reports) -> None:
    setups = {s.setup for s, _ in new_reports}
    assert setups == {"closeup", "indoor"}
    black, medians = [], []
    for scene, r in new_reports:
        where = f"scene {scene.index} ({scene.setup}): {r}"
        assert r.miss_fraction == 0.0, where  # the backdrop / room fills the frame
        assert r.max_object_coverage <= rules.MAX_OBJECT_COVERAGE + 0.02, where  # nothing fills the frame
        assert r.max_object_unlit_coverage <= 2 * rules.MAX_OBJECT_UNLIT_COVERAGE, where  # nothing big and dark
        assert r.unlit_fraction <= 0.10, where  # the light lights what the camera sees
        black.append(r.black_fraction)
        medians.append(r.median_luminance)
    assert np.median(black) <= 0.02 and np.percentile(black, 95) <= 0.10, black  # the targets
    # exposed like a camera: most medians in the 0.10-0.30 (a dark backdrop texture can go below)
    assert np.mean((np.array(medians) >= 0.09) & (np.array(medians) <= 0.31)) >= 0.6, medians
    if generator_at_least(GENERATOR_VERSION, "0.3.0"):  # 0.3.0's luminance floor and retexturing (issue 11: p5 >= 0.10 on renders)
        assert np.percentile(medians, 10) >= 0.10 and np.mean(np.array(medians) >= 0.09) >= 0.9, sorted(medians)[:5]


def test_the_generator_records_its_own_acceptable_report(new_reports) -> None:
    accepted = sum(bool(scene.composition.acceptable) for scene, _ in new_reports)
    assert accepted >= 0.75 * len(new_reports)


def test_the_first_generator_breaks_the_rules_the_new_one_keeps() -> None:
    """The same checks on generator 0.1.0 scenes fail (the flat 4 m surface ends in view; dark rooms)."""
    old = _reports("0.1.0", scenes=12)
    assert max(r.miss_fraction for _, r in old) > 0.0 or max(r.black_fraction for _, r in old) > 0.10


def test_generation_is_deterministic_with_fresh_pools() -> None:
    spec = spec_from_recipe(5, 6, resolution=(96, 66))
    a = [generate_scene(spec, AssetPool(spec), catalogue_for(spec), i) for i in range(spec.scenes)]
    pool = AssetPool(spec)
    b = [generate_scene(spec, pool, catalogue_for(spec), i) for i in range(spec.scenes)]
    assert a == b
    assert [build_stage_layer(s).ExportToString() for s in a] == [build_stage_layer(s).ExportToString() for s in b]


def test_cyclorama_normals_follow_the_winding_and_uvs_run_on() -> None:
    m = make_cyclorama(6.0, 5.0, 0.4, 2.5, cove_segments=8)
    tri = m.points.astype(np.float64)[m.faces]
    ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    corner = m.normals.reshape(-1, 3, 3).astype(np.float64)
    assert np.all(np.einsum("fj,fkj->fk", ng, corner) > 0.9)
    assert m.points[:, 2].min() == 0.0 and m.points[:, 2].max() == pytest.approx(2.5)
    assert m.points[:, 1].max() == pytest.approx(0.0, abs=1e-6) and m.points[:, 1].min() == pytest.approx(-5.0)
    # t grows by the profile's arc length / 0.5 m: floor 4.6 m + quarter circle + wall 2.1 m
    assert m.st[:, 1].max() == pytest.approx((4.6 + 8 * 2 * 0.4 * np.sin(np.pi / 32) + 2.1) / 0.5, rel=1e-5)
    with pytest.raises(ValueError):
        make_cyclorama(6.0, 0.3, 0.4, 2.5)
