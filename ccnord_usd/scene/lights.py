"""Extra lights of a multi-light scene (issue 14): placement, exposure and colours.

A scene of a ``--lights K`` dataset (K = 2 or 3) keeps everything the single-light generator made
(objects, camera, the key light's position and radius: :mod:`ccnord_usd.scene.generate`) and gets
``K - 1`` extra UsdLux SphereLights, written as ``/<defaultPrim>/Light_1``, ``Light_2``.

Placement (draws from ``rng_for(seed, index, "extra-lights")``, never from the layout's rng, so the
key light and the rest of the scene are the ones a single-light dataset of the same seed has):

- close-up: a light on the camera's side of the content (within 90 degrees of the camera's
  azimuth, elevation 30-75 degrees, 0.6-1.6 m from the camera's target), so it lights what the
  camera sees and stays in front of the cyclorama;
- indoor: a lamp anywhere in the room, 0.4 m inside the walls, between 0.3 m above the highest
  object and 0.2 m below the walls' top;

of :data:`EXTRA_LIGHT_CANDIDATES` candidates the one with the largest clearance to all geometry
(exact point-to-triangle distance) among those at least :data:`MIN_LIGHT_SEPARATION_M` from the
other lights and lighting at least :data:`MIN_LIT_FRACTION` of the camera's rays is kept.  Its
radius is drawn like the key light's (close-up 1-5 cm, indoor 3-12 cm), at most half its clearance.

Exposure (the rule must hold for the sum of the lights): with ``E_k`` the ray-cast canonical
estimate of light ``k`` alone at unit intensity (:meth:`SceneRayCaster.estimate`) and ``p_k`` its
``exposure_percentile``-th luminance percentile, light ``k`` gets intensity ``I_k = s a_k / p_k``:
``a_0 = 1`` for the key light, ``a_k ~ U(0.4, 1)`` for the others (each light alone would put its
percentile at ``s a_k``), and ``s`` is what :func:`intensity_for_target` gives the *summed*
estimate ``sum_k a_k E_k / p_k``: the percentile, clip and median rules of the spec hold for the
image with all lights on.  Each ``I_k`` is rounded down to 64 steps per stop.

Colours (draws from ``rng_for(seed, index, "extra-light-colours")``): in every variant the key
light keeps the paper's colour of that variant; each extra light gets

- ``canonical``: white (the canonical illuminant), so the canonical image is the white-light image;
- ``cluster_NN``: another cluster illuminant of the same scene (uniform over the other 17):
  mixtures of two (three) cluster lights;
- ``offctc_NN``: a cluster illuminant of the scene (uniform over the 18): off-CTC key light mixed
  with cluster lights.

Pure functions of the spec, the pool and the single-light description.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ccnord_usd.illuminants.types import Illuminant
from ccnord_usd import fixed_order
from ccnord_usd.rng import rng_for
from ccnord_usd.scene.description import LightDescription, SceneDescription
from ccnord_usd.scene.exposure import INTENSITY_STEPS_PER_STOP, REC709_LUMINANCE, SceneRayCaster, intensity_for_target, scene_meshes

__all__ = [
    "LIGHTS_RNG_PURPOSE",
    "COLOURS_RNG_PURPOSE",
    "EXTRA_LIGHT_CANDIDATES",
    "add_extra_lights",
    "extra_light_colours",
    "light_prim_name",
    "point_mesh_distance",
]

#: rng purposes of the extra lights' positions/radii/shares and of their colours.
LIGHTS_RNG_PURPOSE = "extra-lights"
COLOURS_RNG_PURPOSE = "extra-light-colours"

#: Candidate positions tried per extra light.
EXTRA_LIGHT_CANDIDATES = 8
#: Extra lights keep this distance (metres) from the other lights where a candidate allows it.
MIN_LIGHT_SEPARATION_M = 0.3
#: A candidate should light at least this fraction of the camera's rays.
MIN_LIT_FRACTION = 0.2
#: Range of an extra light's share ``a_k`` (relative to the key light's 1).
EXTRA_SHARE = (0.4, 1.0)


def light_prim_name(k: int) -> str:
    """Prim name of light ``k`` under the default prim: ``Light`` (the key light), ``Light_1``, ``Light_2``."""
    return "Light" if k == 0 else f"Light_{k}"


def point_mesh_distance(p: np.ndarray, triangles: np.ndarray) -> float:
    """Euclidean distance (metres) from point ``p`` (3,) to the closest of ``triangles`` (N, 3, 3).

    Exact point-to-triangle distance (the closest point on the plane when its projection is inside
    the triangle, else on the closest edge), float64.  Degenerate triangles count by their edges;
    no triangles gives ``inf``.
    """
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    if tri.shape[0] == 0:
        return math.inf
    p = np.asarray(p, dtype=np.float64).reshape(3)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    n = np.cross(b - a, c - a)
    nn = np.einsum("ij,ij->i", n, n)
    ok = nn > 1e-30
    plane = np.full(tri.shape[0], np.inf)
    # inside test: p's projection on the same side of every edge as the triangle's normal
    ap = p - a
    dist_plane = np.einsum("ij,ij->i", ap, n) / np.sqrt(np.where(ok, nn, 1.0))
    q = p - dist_plane[:, None] * n / np.sqrt(np.where(ok, nn, 1.0))[:, None]
    inside = ok.copy()
    for u, v in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("ij,ij->i", np.cross(v - u, q - u), n) >= 0.0
    plane[inside] = np.abs(dist_plane[inside])

    def segment(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        d = v - u
        dd = np.einsum("ij,ij->i", d, d)
        t = np.clip(np.einsum("ij,ij->i", p - u, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
        r = p - (u + t[:, None] * d)
        return np.sqrt(np.einsum("ij,ij->i", r, r))

    edges = np.minimum(np.minimum(segment(a, b), segment(b, c)), segment(c, a))
    return float(np.min(np.minimum(plane, edges)))


def _world_triangles(scene: SceneDescription, pool) -> np.ndarray:
    """(N, 3, 3) float64 world triangles of every object of the scene (supports included)."""
    out = []
    for mesh, transform, _tex in scene_meshes(scene.objects, pool):
        m = np.asarray(transform, dtype=np.float64)
        pts = mesh.points.astype(np.float64) @ m[:3, :3] + m[3, :3]
        out.append(pts[np.asarray(mesh.face_vertex_indices, dtype=np.int64).reshape(-1, 3)])
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def _round_intensity(x: float) -> float:
    stops = math.floor(math.log2(x) * INTENSITY_STEPS_PER_STOP + 1e-6) / INTENSITY_STEPS_PER_STOP
    return float(2.0**stops)


def _candidate_sampler(scene: SceneDescription, triangles: np.ndarray, support_triangles: int):
    """``draw(rng) -> position`` of the scene's setup (see the module docstring)."""
    cam = np.asarray(scene.camera.position, dtype=np.float64)
    target = np.asarray(scene.camera.target, dtype=np.float64)
    if scene.setup == "closeup":
        azimuth = math.atan2(cam[1] - target[1], cam[0] - target[0])

        def draw(rng: np.random.Generator) -> np.ndarray:
            az = azimuth + math.radians(float(rng.uniform(-90.0, 90.0)))
            el = math.radians(float(rng.uniform(30.0, 75.0)))
            d = float(rng.uniform(0.6, 1.6))
            return target + d * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])

        return draw
    support = triangles[:support_triangles]
    lo, hi = support.reshape(-1, 3).min(axis=0), support.reshape(-1, 3).max(axis=0)
    objects = triangles[support_triangles:]
    top = float(objects[..., 2].max()) if objects.size else float(lo[2])
    margin = 0.4

    def draw_room(rng: np.random.Generator) -> np.ndarray:
        z_hi = float(hi[2]) - 0.2
        z_lo = min(top + 0.3, z_hi - 0.1)
        return np.array([rng.uniform(lo[0] + margin, hi[0] - margin), rng.uniform(lo[1] + margin, hi[1] - margin),
                         rng.uniform(z_lo, z_hi)])

    return draw_room


def add_extra_lights(spec, pool, scene: SceneDescription) -> SceneDescription:
    """``scene`` with ``spec.lights - 1`` extra lights, their colours, and all intensities exposed together.

    Parameters
    ----------
    spec
        The dataset spec (:class:`ccnord_usd.spec.DatasetSpec`); ``spec.lights == 1`` returns ``scene``
        unchanged (the same object).
    pool
        The dataset's asset pool (meshes and textures for the ray-cast estimate and the clearance).
    scene
        The single-light description made by :func:`ccnord_usd.scene.generate.generate_scene`.

    Returns
    -------
    SceneDescription
        With :attr:`~SceneDescription.lights` (key light first, its intensity re-exposed for the sum)
        and :attr:`~SceneDescription.light_illuminants`.
    """
    count = int(getattr(spec, "lights", 1))
    if count <= 1:
        return scene
    from ccnord_usd.scene.generate import exposure_rule

    rng = rng_for(spec.seed, scene.index, LIGHTS_RNG_PURPOSE)
    supports = scene_meshes(scene.objects[:1], pool)
    caster = SceneRayCaster(supports + scene_meshes(scene.objects[1:], pool), enclosure=len(supports))
    triangles = _world_triangles(scene, pool)
    draw = _candidate_sampler(scene, triangles, int(_world_triangles(replace(scene, objects=scene.objects[:1]), pool).shape[0]))
    hits = caster.camera_hits(scene.camera, scene.resolution)
    closeup = scene.setup == "closeup"
    key = scene.light
    positions = [np.asarray(key.position, dtype=np.float64)]
    clearances = [float(key.min_distance)]
    radii = [float(key.radius)]
    estimates = [caster.estimate(scene.camera, scene.resolution, positions[0], hits=hits)]
    for _k in range(1, count):
        radius = float(rng.uniform(0.01, 0.05)) if closeup else float(rng.uniform(0.03, 0.12))
        best = None
        for _try in range(EXTRA_LIGHT_CANDIDATES):
            p = draw(rng)
            d_min = point_mesh_distance(p, triangles)
            separation = min(fixed_order.norm(p - q) for q in positions)
            est = caster.estimate(scene.camera, scene.resolution, p, hits=hits)
            lit = float(np.mean(est.shading > 0.0)) if est.shading.size else 0.0
            key_ = (separation >= MIN_LIGHT_SEPARATION_M and lit >= MIN_LIT_FRACTION, d_min)
            if best is None or key_ > best[0]:
                best = (key_, p, d_min, est)
        _, p, d_min, est = best
        positions.append(p)
        clearances.append(d_min)
        radii.append(min(radius, 0.5 * d_min))
        estimates.append(est)
    shares = [1.0] + [float(rng.uniform(*EXTRA_SHARE)) for _ in range(1, count)]
    rule = exposure_rule(spec)
    levels = []
    for est in estimates:
        y = np.nan_to_num(est.radiance, nan=0.0, posinf=0.0, neginf=0.0) @ REC709_LUMINANCE
        levels.append(float(np.percentile(y, rule.percentile)) if y.size else 0.0)
    combined = np.zeros_like(estimates[0].radiance)
    for est, a, level in zip(estimates, shares, levels):
        if level > 0.0:
            combined += est.radiance * (a / level)
    scale, _binding = intensity_for_target(combined, rule, fallback=0.0)
    lights = []
    for k in range(count):
        if levels[k] > 0.0 and scale > 0.0:
            intensity = _round_intensity(scale * shares[k] / levels[k])
        else:  # the light lights nothing the camera sees: the 0.1.0 bound I = pi d^2, times its share
            intensity = _round_intensity(math.pi * clearances[k] ** 2 * shares[k]) if clearances[k] > 0 else 1.0
        lights.append(LightDescription(position=tuple(float(v) for v in positions[k]), radius=float(radii[k]),
                                       intensity=float(intensity), exposure=0.0, min_distance=float(clearances[k])))
    return replace(scene, light=lights[0], lights=tuple(lights),
                   light_illuminants=extra_light_colours(spec.seed, scene.index, scene.illuminants, count - 1))


def extra_light_colours(dataset_seed: int, scene_index: int, illuminants: tuple[Illuminant, ...],
                        extra: int) -> tuple[tuple[Illuminant, ...], ...]:
    """The colour of each extra light in every variant (see the module docstring).

    Parameters
    ----------
    dataset_seed, scene_index
        Seed of ``rng_for(..., "extra-light-colours")``.
    illuminants
        The scene's variants' illuminants (the key light's colours), in variant order.
    extra
        Number of extra lights.

    Returns
    -------
    tuple
        ``extra`` tuples, each with one :class:`Illuminant` per entry of ``illuminants``: the
        canonical illuminant for a ``canonical``-family variant, else a ``cluster``-family one
        other than the variant's own.  Without any cluster illuminant every extra light takes the
        variant's own colour.
    """
    rng = rng_for(dataset_seed, scene_index, COLOURS_RNG_PURPOSE)
    cluster = [ill for ill in illuminants if ill.family == "cluster"]
    out = []
    for _k in range(extra):
        per_variant = []
        for ill in illuminants:
            if ill.family == "canonical":
                per_variant.append(ill)
                continue
            others = [c for c in cluster if c.name != ill.name]
            per_variant.append(others[int(rng.integers(len(others)))] if others else ill)
        out.append(tuple(per_variant))
    return tuple(out)
