"""Which texture a surface gets, by its role in the scene (generator 0.2.0).

Real rooms have near-neutral walls and floors more often than objects have near-neutral colours;
:func:`pick_texture` draws a texture id of the pool for a surface of a given role:

1. with a user texture folder, a user texture with probability :data:`USER_TEXTURE_SHARE`;
2. else a tone: ``"neutral"`` with probability :data:`ROLE_NEUTRAL_SHARE` [role], else
   ``"chromatic"``;
3. then a kind with the weights :data:`ROLE_KIND_WEIGHTS` [role] among the pool textures of that
   tone (kinds with no texture of that tone drop out), and a texture of that kind and tone, uniformly.

The shares and weights are choices documented in docs/scenes.md ("Textures").
"""

from __future__ import annotations

import weakref

import numpy as np

from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.version import generator_at_least

__all__ = ["ROLES", "USER_TEXTURE_SHARE", "ROLE_NEUTRAL_SHARE", "ROLE_KIND_WEIGHTS", "ROLE_MIN_LUMINANCE", "ROLE_KIND_WEIGHTS_0_3_0",
           "ROLE_MIN_LUMINANCE_0_3_0", "ROLE_KIND_WEIGHTS_0_4_0", "ROLE_KIND_WEIGHTS_0_5_0", "CLOSEUP_OBJECT_ROLE", "ROLE_NEUTRAL_SHARE_0_6_0", "role_tables", "role_neutral_share",
           "object_role", "pick_texture"]

ROLES: tuple[str, ...] = ("object", "closeup_surface", "floor", "wall")

#: With a user texture folder, the expected share of surfaces that show a user texture.
USER_TEXTURE_SHARE = 0.5

#: Probability that a surface of each role takes a near-neutral texture.
ROLE_NEUTRAL_SHARE: dict[str, float] = {"object": 0.3, "closeup_surface": 0.2, "floor": 0.25, "wall": 0.3}

#: Relative weights of the texture kinds per role (missing kinds: weight 0).
ROLE_KIND_WEIGHTS: dict[str, dict[str, float]] = {
    "object": {
        "uniform": 0.4, "gradient": 1.0, "smooth_noise": 1.0, "sharp": 1.0, "motif": 1.0, "pattern": 1.0,
        "fine_noise": 1.0, "luminance_detail": 1.0, "wood": 1.0, "fabric": 1.0, "stone": 1.0, "paper": 0.5,
    },
    "closeup_surface": {
        "uniform": 0.5, "smooth_noise": 0.5, "pattern": 0.5, "fine_noise": 1.0, "luminance_detail": 1.0,
        "wood": 2.0, "fabric": 1.5, "stone": 1.5, "paper": 1.0,
    },
    "floor": {
        "uniform": 0.5, "fine_noise": 1.0, "luminance_detail": 1.0, "pattern": 0.5, "sharp": 0.25,
        "wood": 3.0, "fabric": 1.5, "stone": 2.0,
    },
    "wall": {
        "uniform": 2.0, "fine_noise": 2.0, "luminance_detail": 2.0, "paper": 2.0, "gradient": 0.25,
        "pattern": 0.5, "motif": 0.25, "stone": 0.5, "smooth_noise": 0.5,
    },
}


#: Least mean linear luminance (Rec.709 Y of the decoded texels) of a procedural texture for the
#: large surfaces: backdrops, walls and floors are rarely near-black (they set the image's median;
#: under one light the camera's dynamic range leaves a very dark background at a median near 0.02).
#: A drawn texture below it is drawn again, up to :data:`MIN_LUMINANCE_REDRAWS` times.
ROLE_MIN_LUMINANCE: dict[str, float] = {"object": 0.0, "closeup_surface": 0.15, "floor": 0.1, "wall": 0.2}
MIN_LUMINANCE_REDRAWS = 8

#: Generator 0.3.0's changes to the tables above (docs/scene_statistics.md, "0.3.0"): fewer smooth,
#: uniformly coloured objects (their smooth shading looks grey to grey-pixel methods), and lighter
#: large surfaces (the indoor images' median luminance: issue 11's lower bound 0.10).
ROLE_KIND_WEIGHTS_0_3_0: dict[str, dict[str, float]] = {
    **ROLE_KIND_WEIGHTS,
    "object": {**ROLE_KIND_WEIGHTS["object"], "uniform": 0.1, "gradient": 0.5, "smooth_noise": 0.5},
}
ROLE_MIN_LUMINANCE_0_3_0: dict[str, float] = {**ROLE_MIN_LUMINANCE, "object": 0.06, "floor": 0.15, "wall": 0.3}

#: Generator 0.4.0: the ``mosaic`` kind (fine chips of many hues) on every role, as often as the
#: commonest kinds on objects and floors (terrazzo, tiles), less on walls and backdrops.
ROLE_KIND_WEIGHTS_0_4_0: dict[str, dict[str, float]] = {
    "object": {**ROLE_KIND_WEIGHTS_0_3_0["object"], "mosaic": 1.5},
    "closeup_surface": {**ROLE_KIND_WEIGHTS_0_3_0["closeup_surface"], "mosaic": 1.0},
    "floor": {**ROLE_KIND_WEIGHTS_0_3_0["floor"], "mosaic": 1.5},
    "wall": {**ROLE_KIND_WEIGHTS_0_3_0["wall"], "mosaic": 0.5},
}


#: Generator 0.5.0: less ``wood`` on the large close-up backdrop and room floor (0.4.0: 2.0 and 3.0, the
#: commonest kind there).  Wood is the one kind of a single hue family (CIELAB hue 40-90 degrees: every
#: chromatic wood texture orange to yellow-brown), so a wood backdrop or floor tilts a whole image
#: towards orange; on 0.4.0's 200-scene run the 23 % of images with one had medians of Gray World,
#: BB-CC, LSRS and DOCC 1.1-3.3 degrees above the rest, Shades of Gray and PCA-CC 0.3-0.4
#: (docs/scene_statistics.md, "Generator 0.5.0").  Objects keep their weight.
ROLE_KIND_WEIGHTS_0_5_0: dict[str, dict[str, float]] = {
    **ROLE_KIND_WEIGHTS_0_4_0,
    "closeup_surface": {**ROLE_KIND_WEIGHTS_0_4_0["closeup_surface"], "wood": 0.5},
    "floor": {**ROLE_KIND_WEIGHTS_0_4_0["floor"], "wood": 1.0},
}


#: Generator 0.6.0: the objects of a close-up have a role of their own, with the kind weights and least
#: luminance of ``"object"`` but their own near-neutral share (room furniture keeps ``"object"``'s).
CLOSEUP_OBJECT_ROLE = "closeup_object"

#: Generator 0.6.0: close-up objects near-neutral less often (0.3 -> 0.2: small tabletop things, fruit,
#: toys, books, packaging, are mostly coloured; room furniture keeps 0.3) and close-up backdrops more often
#: (0.2 -> 0.3: paper, grey card, a white or grey desk); floors, walls and furniture as before.  A light
#: near-neutral object beside the lamp made a close-up's brightest pixels grey, which the bright-pixel
#: methods (Shades of Gray, PCA-CC, the Gray-Edges) use more than the paper's images let them (Table I:
#: PCA-CC 4.86, ours 3.22 on 0.5.0); a neutral backdrop is what BB-CC's blocks and LSRS gain most from
#: (docs/scene_statistics.md, "Generator 0.6.0", the paired effects on 200 scenes).
ROLE_NEUTRAL_SHARE_0_6_0: dict[str, float] = {**ROLE_NEUTRAL_SHARE, CLOSEUP_OBJECT_ROLE: 0.2, "closeup_surface": 0.3}


def role_neutral_share(generator_version: str) -> dict[str, float]:
    """Probability per role that a surface takes a near-neutral texture: generator 0.6.0
    :data:`ROLE_NEUTRAL_SHARE_0_6_0` (with :data:`CLOSEUP_OBJECT_ROLE`), older versions
    :data:`ROLE_NEUTRAL_SHARE`."""
    if generator_at_least(generator_version, "0.6.0"):
        return ROLE_NEUTRAL_SHARE_0_6_0
    return ROLE_NEUTRAL_SHARE


def object_role(generator_version: str, setup: str) -> str:
    """The texture role of a placed object: :data:`CLOSEUP_OBJECT_ROLE` for a close-up's objects from
    generator 0.6.0, else ``"object"``."""
    return CLOSEUP_OBJECT_ROLE if setup == "closeup" and generator_at_least(generator_version, "0.6.0") else "object"


def role_tables(generator_version: str) -> tuple[dict[str, dict[str, float]], dict[str, float]]:
    """(kind weights per role, least mean luminance per role) of a generator version: 0.5.0
    :data:`ROLE_KIND_WEIGHTS_0_5_0`; 0.4.0 :data:`ROLE_KIND_WEIGHTS_0_4_0`; 0.3.0 :data:`ROLE_KIND_WEIGHTS_0_3_0`; both with
    :data:`ROLE_MIN_LUMINANCE_0_3_0`; else 0.2.0's tables."""
    if generator_at_least(generator_version, "0.5.0"):
        return ROLE_KIND_WEIGHTS_0_5_0, ROLE_MIN_LUMINANCE_0_3_0
    if generator_at_least(generator_version, "0.4.0"):
        return ROLE_KIND_WEIGHTS_0_4_0, ROLE_MIN_LUMINANCE_0_3_0
    if generator_at_least(generator_version, "0.3.0"):
        return ROLE_KIND_WEIGHTS_0_3_0, ROLE_MIN_LUMINANCE_0_3_0
    return ROLE_KIND_WEIGHTS, ROLE_MIN_LUMINANCE


_GROUP_CACHE: dict[int, tuple[weakref.ref, list[str], dict[str, dict[str, list[str]]]]] = {}


def _groups(pool: AssetPool) -> tuple[list[str], dict[str, dict[str, list[str]]]]:
    """(user texture ids, ``{tone: {kind: [ids]}}`` of the procedural textures) of ``pool``, for the
    tones ``"neutral"`` and ``"chromatic"`` (a texture of unknown tone, generator 0.1.0, is in both);
    computed once per pool object (a pool's ids never change)."""
    cached = _GROUP_CACHE.get(id(pool))
    if cached is not None and cached[0]() is pool:
        return cached[1], cached[2]
    ids = pool.texture_ids()
    user = [t for t in ids if t.startswith("user_")]
    groups: dict[str, dict[str, list[str]]] = {"neutral": {}, "chromatic": {}}
    for t in ids:
        if t.startswith("user_"):
            continue
        kind, tone = pool.texture_plan(t)
        for g in ("neutral", "chromatic") if tone == "unknown" else (tone,):
            groups[g].setdefault(kind, []).append(t)
    for key in [k for k, v in _GROUP_CACHE.items() if v[0]() is None]:
        del _GROUP_CACHE[key]
    _GROUP_CACHE[id(pool)] = (weakref.ref(pool), user, groups)
    return user, groups


_MEAN_Y_CACHE: dict[int, tuple[weakref.ref, dict[str, float]]] = {}


def texture_mean_luminance(pool: AssetPool, texture_id: str) -> float:
    """Mean linear luminance of a pool texture (every 4th texel each way; cached per pool)."""
    entry = _MEAN_Y_CACHE.get(id(pool))
    if entry is None or entry[0]() is not pool:
        for key in [k for k, v in _MEAN_Y_CACHE.items() if v[0]() is None]:
            del _MEAN_Y_CACHE[key]
        entry = _MEAN_Y_CACHE[id(pool)] = (weakref.ref(pool), {})
    cache = entry[1]
    y = cache.get(texture_id)
    if y is None:
        from ccnord_usd.scene.exposure import REC709_LUMINANCE, SRGB_U8_TO_LINEAR

        y = float(np.mean(SRGB_U8_TO_LINEAR[pool.texture(texture_id)[::4, ::4]] @ REC709_LUMINANCE))
        cache[texture_id] = y
    return y


def _choose(rng: np.random.Generator, weights: np.ndarray) -> int:
    cumulative = np.cumsum(weights)
    return int(np.searchsorted(cumulative, rng.random() * cumulative[-1], side="right"))


def pick_texture(rng: np.random.Generator, pool: AssetPool, role: str) -> str:
    """A texture id of ``pool`` for a surface of ``role`` (one of :data:`ROLES`).

    Deterministic in ``rng``: draws one or two uniforms (user share, tone), one for the kind and one
    for the texture; for a role with a :data:`ROLE_MIN_LUMINANCE` the kind and texture (of the
    same tone: the role's neutral share stays exact) are drawn again while the texture's mean luminance is below it (at most
    :data:`MIN_LUMINANCE_REDRAWS` times; the last draw is kept).  For pools whose textures have no known tone (generator 0.1.0), the tone draw is
    made but every procedural texture of the chosen kind qualifies.

    Raises
    ------
    ValueError
        For an unknown role.
    """
    shares = role_neutral_share(pool.spec.generator_version)
    if role not in shares:
        raise ValueError(f"unknown surface role {role!r}; expected one of {', '.join(shares)}")
    user, groups = _groups(pool)
    if user and rng.random() < USER_TEXTURE_SHARE:
        return user[int(rng.integers(len(user)))]
    tone = "neutral" if rng.random() < shares[role] else "chromatic"
    kind_weights, min_luminance = role_tables(pool.spec.generator_version)
    table_role = "object" if role == CLOSEUP_OBJECT_ROLE else role
    min_y, weights = min_luminance[table_role], kind_weights[table_role]
    for _draw in range(MIN_LUMINANCE_REDRAWS + 1):
        picked = _pick_of_tone(rng, groups, weights, tone)
        if min_y <= 0.0 or texture_mean_luminance(pool, picked) >= min_y:
            break
    return picked


def _pick_of_tone(rng: np.random.Generator, groups: dict[str, dict[str, list[str]]], weights: dict[str, float], tone: str) -> str:
    of_tone = groups[tone] or groups["chromatic"] or groups["neutral"]
    kinds = sorted(k for k in of_tone if weights.get(k, 0.0) > 0.0)
    if kinds:
        w = np.array([weights[k] for k in kinds], dtype=np.float64)
    else:
        kinds = sorted(of_tone)
        w = np.ones(len(kinds))
    candidates = of_tone[kinds[min(_choose(rng, w), len(kinds) - 1)]]
    return candidates[int(rng.integers(len(candidates)))]
