"""Generator 0.6.0's change (issue 11, docs/scenes.md and docs/scene_statistics.md "Generator 0.6.0"):
fewer near-neutral close-up objects (0.3 -> 0.2; room furniture keeps 0.3) and more near-neutral close-up
backdrops (0.2 -> 0.3).

Each test checks the new behaviour and that generator 0.5.0 does not have it, so the check can fail.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.scene import composition as rules
from ccnord_usd.dataset import catalogue_for
from ccnord_usd.scene.generate import generate_scene
from ccnord_usd.scene.materials import CLOSEUP_OBJECT_ROLE, ROLE_NEUTRAL_SHARE, ROLES, object_role, pick_texture, role_neutral_share
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from tests.test_scene_composition import _reports

DRAWS = 1500


def test_0_6_0_changes_the_close_up_object_and_backdrop_shares_only() -> None:
    new, old = role_neutral_share("0.6.0"), role_neutral_share("0.5.0")
    assert old == ROLE_NEUTRAL_SHARE and set(old) == set(ROLES) and set(new) == set(ROLES) | {CLOSEUP_OBJECT_ROLE}
    assert new[CLOSEUP_OBJECT_ROLE] == 0.2 < old["object"] == new["object"] == 0.3
    assert new["closeup_surface"] == 0.3 > old["closeup_surface"] == 0.2
    assert new["floor"] == old["floor"] and new["wall"] == old["wall"]
    for version in ("0.2.0", "0.3.0", "0.4.0"):
        assert role_neutral_share(version) == old  # the older versions keep 0.2.0's shares
    assert object_role("0.6.0", "closeup") == CLOSEUP_OBJECT_ROLE
    assert object_role("0.6.0", "indoor") == object_role("0.5.0", "closeup") == object_role("0.5.0", "indoor") == "object"


def _neutral_share_drawn(version: str, role: str) -> float:
    pool = AssetPool(spec_from_recipe(5, 1, texture_size=32, generator_version=version))
    rng = np.random.default_rng(12)
    tones = [pool.texture_plan(pick_texture(rng, pool, role))[1] for _ in range(DRAWS)]
    return tones.count("neutral") / DRAWS


def _kinds_drawn(version: str, role: str) -> dict[str, int]:
    pool = AssetPool(spec_from_recipe(5, 1, texture_size=32, generator_version=version))
    rng = np.random.default_rng(13)
    kinds = [pool.texture_plan(pick_texture(rng, pool, role))[0] for _ in range(600)]
    return {k: kinds.count(k) for k in sorted(set(kinds))}


def test_the_drawn_textures_follow_the_version_s_shares() -> None:
    """1,500 picks per role and version: the neutral share within 3.5 binomial standard deviations of the
    version's share (about +-0.04), and 0.6.0's differs from 0.5.0's where the shares differ."""
    for role in ("object", "closeup_surface", "wall"):
        drawn = {v: _neutral_share_drawn(v, role) for v in ("0.5.0", "0.6.0")}
        for version, share in drawn.items():
            p = role_neutral_share(version)[role]
            assert abs(share - p) <= 3.5 * np.sqrt(p * (1 - p) / DRAWS), (role, version, share, p)
        if role == "closeup_surface":
            assert drawn["0.6.0"] > drawn["0.5.0"] + 0.05, drawn
        else:
            assert drawn["0.6.0"] == drawn["0.5.0"], drawn  # same share, same stream: the same picks
    close_objects = _neutral_share_drawn("0.6.0", CLOSEUP_OBJECT_ROLE)
    assert abs(close_objects - 0.2) <= 3.5 * np.sqrt(0.2 * 0.8 / DRAWS) and close_objects < _neutral_share_drawn("0.5.0", "object") - 0.05
    # a close-up object draws its kind with the object weights (no wood-less or paper-heavy backdrop table)
    assert set(_kinds_drawn("0.6.0", CLOSEUP_OBJECT_ROLE)) == set(_kinds_drawn("0.5.0", "object"))


def test_0_6_0_close_up_objects_are_near_neutral_less_often_on_generated_scenes() -> None:
    """Seed 777, 24 scenes at 96x66: the placed objects of 0.6.0 close-ups take near-neutral textures
    less often than 0.5.0's; the rooms are 0.5.0's, object for object."""
    shares, rooms = {}, {}
    for version in ("0.5.0", "0.6.0"):
        spec = spec_from_recipe(777, 24, resolution=(96, 66), texture_size=32, generator_version=version)
        pool, catalogue = AssetPool(spec), catalogue_for(spec)
        scenes = [generate_scene(spec, pool, catalogue, i) for i in range(spec.scenes)]
        tones = [pool.texture_plan(o.textures[0][1])[1] for s in scenes if s.setup == "closeup" for o in s.objects[1:]]
        shares[version] = (tones.count("neutral") / len(tones), len(tones))
        rooms[version] = [(s.objects, s.camera, s.light) for s in scenes if s.setup == "indoor"]
    assert shares["0.6.0"][1] >= 40 and shares["0.6.0"][0] < shares["0.5.0"][0], shares
    assert rooms["0.6.0"] == rooms["0.5.0"] and rooms["0.5.0"]


def test_no_generated_0_6_0_scene_breaks_the_composition_rules() -> None:
    """tests/test_scene_composition.py's rules, on a finer grid than the generator's, on 0.6.0 scenes."""
    reports = _reports("0.6.0", scenes=12)
    assert {s.setup for s, _ in reports} == {"closeup", "indoor"}
    assert all(s.generator_version == "0.6.0" for s, _ in reports)
    for scene, r in reports:
        where = f"scene {scene.index} ({scene.setup}): {r}"
        assert r.miss_fraction == 0.0, where  # the backdrop / room fills the frame
        assert r.max_object_coverage <= rules.MAX_OBJECT_COVERAGE + 0.02, where
        assert r.max_object_unlit_coverage <= 2 * rules.MAX_OBJECT_UNLIT_COVERAGE, where
        assert r.unlit_fraction <= 0.10, where
    black = [r.black_fraction for _, r in reports]
    assert np.median(black) <= 0.02 and max(black) <= 0.10, black
    medians = np.array([r.median_luminance for _, r in reports])
    assert np.mean(medians >= 0.09) >= 0.9, sorted(medians)[:3]
