"""Procedural generation of one scene from (dataset seed, scene index) alone.

The two setups of the CC-NORD paper:

- ``closeup``: 3 to 7 small objects on a large support surface, the camera close,
  looking down at 25 to 65 degrees from a random azimuth;
- ``indoor``: a room (floor and four walls, no ceiling) with 3 to 7 furniture-like
  objects, the camera standing inside at eye height, looking at the content.

Objects rest on the support plane at random positions and yaw; their footprint
discs never overlap, so objects never interpenetrate.  A single point light is
placed at a random position above the content on the camera's side (close-up) or
anywhere in the room above the furniture (indoor), clear of all geometry: of 24
random candidate positions the one farthest from all geometry is kept, which gives
the best-exposed image under the exposure rule (see :class:`LightDescription`).

Consecutive scenes always differ in at least one asset: the first object of scene
``i`` is its setup's pool entry ``i mod P`` ("lead asset"), and no scene places the
lead asset of the next scene, so scene ``i``'s lead never appears in scene ``i-1``.
Every draw comes from ``rng_for(seed, index, purpose)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from ccnord_usd import fixed_order
from ccnord_usd.illuminants import Catalogue
from ccnord_usd.rng import rng_for, seed_int
from ccnord_usd.scene.description import (
    CameraDescription,
    LightDescription,
    Matrix4,
    NoiseDescription,
    PlacedObject,
    SceneDescription,
)
from ccnord_usd.scene.composition import MAX_OBJECT_COVERAGE, composition_report
from ccnord_usd.scene.exposure import (
    CLIP_HEADROOM,
    CLIP_CHECK_COLUMNS_0_5_0,
    CLIP_HEADROOM_0_4_0,
    ExposureRule,
    SceneRayCaster,
    camera_ray_grid,
    clip_limited_intensity,
    intensity_for_target,
    scene_meshes,
)
from ccnord_usd.scene.pool import AssetPool, cyclorama_asset_id, room_asset_id, surface_asset_id
from ccnord_usd.spec import DatasetSpec
from ccnord_usd.version import LEGACY_GENERATOR_VERSION, generator_at_least

#: Camera rig (``stages/layers/camera_rig.usda``): a 35 mm lens on a 36 mm wide sensor.
FOCAL_LENGTH_MM = 35.0
HORIZONTAL_APERTURE_MM = 36.0

_GAP_M = 0.01  # clearance between footprints of neighbouring objects

#: Random light positions tried per scene; the one farthest from all geometry is kept.  The
#: exposure rule (intensity = pi * d_min^2, see LightDescription) bounds every canonical
#: pixel by 1; a light close to some surface would leave the rest of the image dark.
LIGHT_CANDIDATES = 24

#: Generator 0.2.0 picks each surface's texture by its role (ccnord_usd.scene.materials.pick_texture).
_ROLE_TEXTURES = True

#: With user folders, the expected share of objects (and surfaces) that take a user mesh (texture).
USER_ASSET_SHARE = 0.5


def generate_scene(spec: DatasetSpec, pool: AssetPool, catalogue: Catalogue, index: int) -> SceneDescription:
    """The description of scene ``index`` of the dataset ``spec`` (pure, deterministic).

    The spec's generator version selects the scene model: ``0.1.0`` (flat support surface, light
    farthest from all geometry, ``I = pi * d_min^2``) or ``0.2.0`` (cyclorama backdrop, composition
    rules and camera-like exposure, see :mod:`ccnord_usd.scene.composition`).  Both share the asset
    picks and the object layout.
    """
    if not 0 <= index < spec.scenes:
        raise ValueError(f"scene index {index} outside 0..{spec.scenes - 1}")
    setup = scene_setup(spec, index)
    rng = rng_for(spec.seed, index, "layout")
    layout = _layout(spec, pool, index, setup, rng, _texture_picker(spec, pool, rng))
    aspect = spec.resolution[0] / spec.resolution[1]
    vertical_aperture = HORIZONTAL_APERTURE_MM / aspect
    illuminants = catalogue.scene_illuminants(spec.seed, index)
    composition = None
    support = layout.support
    if spec.generator_version == LEGACY_GENERATOR_VERSION:
        half_fov = math.atan(min(HORIZONTAL_APERTURE_MM, vertical_aperture) / 2.0 / FOCAL_LENGTH_MM)
        if layout.room is None:
            camera, light = _closeup_camera_and_light(rng, layout.centre, layout.content_radius, half_fov, layout.boxes, vertical_aperture)
        else:
            camera, light = _indoor_camera_and_light(rng, layout.centre, layout.room, layout.discs, layout.boxes, vertical_aperture)
    else:
        support, camera, light, composition = _compose(spec, pool, rng, layout, vertical_aperture)
        if generator_at_least(spec.generator_version, "0.3.0"):
            layout, (support, camera, light, composition) = _retextured_if_dark(
                spec, pool, index, layout, vertical_aperture, (support, camera, light, composition))
        if generator_at_least(spec.generator_version, "0.5.0"):
            if layout.room is not None:
                support, camera, light, composition = _facing_content(
                    spec, pool, index, layout, vertical_aperture, (support, camera, light, composition))
            light, composition = _clip_checked(spec, pool, support, layout.placed, camera, light, composition)

    scene = SceneDescription(
        dataset_seed=spec.seed,
        index=index,
        setup=setup,
        resolution=spec.resolution,
        objects=(support, *layout.placed),
        camera=camera,
        light=light,
        illuminants=illuminants,
        noise=noise_for_scene(spec, index),
        generator_version=spec.generator_version,
        composition=composition,
    )
    if getattr(spec, "lights", 1) > 1:  # issue 14: extra lights, their colours, exposure of the sum
        from ccnord_usd.scene.lights import add_extra_lights

        scene = add_extra_lights(spec, pool, scene)
    return scene


@dataclass(frozen=True)
class _Layout:
    """Assets and object placement of a scene (shared by every generator version)."""

    support: PlacedObject
    placed: tuple[PlacedObject, ...]
    discs: tuple[tuple[float, float, float], ...]
    boxes: tuple[tuple[np.ndarray, np.ndarray], ...]
    room: tuple[float, float, float] | None
    centre: np.ndarray
    content_radius: float


def _texture_picker(spec: DatasetSpec, pool: AssetPool, rng: np.random.Generator) -> Callable[[str], str]:
    """``pick(role) -> texture id`` drawing from the scene's rng.

    Generator 0.1.0: uniform over the procedural textures (half the surfaces from the user folder
    when one is given), whatever the role.  Later versions use
    :func:`ccnord_usd.scene.materials.pick_texture` where it exists.
    """
    procedural_textures = [t for t in pool.texture_ids() if not t.startswith("user_")]
    user_textures = [t for t in pool.texture_ids() if t.startswith("user_")]

    def pick_legacy(role: str) -> str:
        # With a user folder, half the surfaces (on average) show a user image.
        if user_textures and rng.random() < USER_ASSET_SHARE:
            return user_textures[int(rng.integers(len(user_textures)))]
        return procedural_textures[int(rng.integers(len(procedural_textures)))]

    if spec.generator_version == LEGACY_GENERATOR_VERSION or not _ROLE_TEXTURES:
        return pick_legacy
    try:
        from ccnord_usd.scene.materials import pick_texture as pick_by_role
    except ImportError:
        return pick_legacy
    return lambda role: pick_by_role(rng, pool, role)


def _object_role(spec: DatasetSpec, setup: str) -> str:
    """The texture role of a placed object (generator 0.6.0: close-up objects have their own, see
    :func:`ccnord_usd.scene.materials.object_role`; 0.1.0 draws no role-based textures)."""
    from ccnord_usd.scene.materials import object_role

    return object_role(spec.generator_version, setup)


def _layout(spec: DatasetSpec, pool: AssetPool, index: int, setup: str, rng: np.random.Generator,
            pick_texture: Callable[[str], str]) -> _Layout:
    lead = _lead_asset(spec, pool, index)
    excluded = {lead}
    if index + 1 < spec.scenes and scene_setup(spec, index + 1) == setup:
        excluded.add(_lead_asset(spec, pool, index + 1))
    all_ids = pool.mesh_ids(setup)
    candidates = [m for m in all_ids if m not in excluded and not m.startswith("user_")]
    user_meshes = [m for m in all_ids if m not in excluded and m.startswith("user_")]

    n_objects = int(rng.integers(3, 8))
    n_user = min(int(rng.binomial(n_objects - 1, USER_ASSET_SHARE)), len(user_meshes)) if user_meshes else 0
    picks = [lead] + [user_meshes[int(k)] for k in rng.choice(len(user_meshes), size=n_user, replace=False)] if n_user else [lead]
    picks += [candidates[int(k)] for k in rng.choice(len(candidates), size=n_objects - 1 - n_user, replace=False)]

    if setup == "closeup":
        region = float(rng.uniform(0.22, 0.4))
        if spec.generator_version != LEGACY_GENERATOR_VERSION:
            region *= CLOSEUP_REGION_SCALE  # objects grouped closer: the camera frames them tighter
        half_extent = (region, region)
        support = PlacedObject(
            name="Surface",
            mesh=surface_asset_id(),
            textures=(("", pick_texture("closeup_surface")),),
            transform=_translation((0.0, 0.0, 0.0)),
        )
        room = None
    else:
        width = 3.0 + 0.5 * int(rng.integers(0, 7))
        depth = 3.0 + 0.5 * int(rng.integers(0, 7))
        height = (2.5, 2.75, 3.0)[int(rng.integers(0, 3))]
        half_extent = (width / 2 - 0.35, depth / 2 - 0.35)
        wall_tex = pick_texture("wall")
        floor_tex = pick_texture("floor")
        parts = pool.parts(room_asset_id(width, depth, height))
        support = PlacedObject(
            name="Room",
            mesh=room_asset_id(width, depth, height),
            textures=tuple((p, floor_tex if p == "floor" else wall_tex) for p in sorted(parts)),
            transform=_translation((0.0, 0.0, 0.0)),
        )
        room = (width, depth, height)

    object_texture_role = _object_role(spec, setup)
    placed: list[PlacedObject] = []
    discs: list[tuple[float, float, float]] = []
    boxes: list[tuple[np.ndarray, np.ndarray]] = []
    for k, mesh_id in enumerate(picks):
        mesh = pool.mesh(mesh_id)
        r = float(mesh.footprint_radius)
        for _attempt in range(200):
            x = float(rng.uniform(-half_extent[0] + r, half_extent[0] - r)) if half_extent[0] > r else 0.0
            y = float(rng.uniform(-half_extent[1] + r, half_extent[1] - r)) if half_extent[1] > r else 0.0
            if all(math.hypot(x - cx, y - cy) >= r + cr + _GAP_M for cx, cy, cr in discs):
                break
        else:
            continue  # no room left for this object: leave it out
        yaw = float(rng.uniform(0.0, 2.0 * math.pi))
        transform = _yaw_translation(yaw, (x, y, 0.0))
        discs.append((x, y, r))
        pts = mesh.points.astype(np.float64) @ np.asarray(transform)[:3, :3] + np.asarray(transform)[3, :3]
        boxes.append((pts.min(axis=0), pts.max(axis=0)))
        placed.append(
            PlacedObject(
                name=f"obj_{k:02d}",
                mesh=mesh_id,
                textures=(("", pick_texture(object_texture_role)),),
                transform=transform,
            )
        )

    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    return _Layout(
        support=support,
        placed=tuple(placed),
        discs=tuple(discs),
        boxes=tuple(boxes),
        room=room,
        centre=(lo + hi) / 2.0,
        content_radius=float(fixed_order.norm(hi - lo) / 2.0),
    )


def scene_setup(spec: DatasetSpec, index: int) -> str:
    """The setup of scene ``index``, drawn with the spec's weights."""
    rng = rng_for(spec.seed, index, "setup")
    w = np.asarray(spec.setup_weights, dtype=np.float64)
    return spec.setups[int(rng.choice(len(spec.setups), p=w / w.sum()))]


def noise_for_scene(spec: DatasetSpec, index: int) -> tuple[tuple[str, NoiseDescription], ...]:
    """The noisy images of scene ``index`` under the spec's noise policy (see NoisePolicy)."""
    from ccnord_usd.illuminants.types import VARIANT_NAMES

    rng = rng_for(spec.seed, index, "noise-policy")
    noisy = []
    for name in VARIANT_NAMES[1:]:  # the canonical ground truth stays clean
        draw, pick = rng.random(), int(rng.integers(len(spec.noise.variances)))
        if draw < spec.noise.noisy_fraction:
            noisy.append((name, NoiseDescription(float(spec.noise.variances[pick]), seed_int(spec.seed, index, f"noise:{name}"))))
    return tuple(noisy)


def _lead_asset(spec: DatasetSpec, pool: AssetPool, index: int) -> str:
    ids = pool.mesh_ids(scene_setup(spec, index))
    return ids[index % len(ids)]


def _closeup_camera_and_light(rng, centre, radius, half_fov, boxes, vertical_aperture):
    azimuth = float(rng.uniform(0.0, 2.0 * math.pi))
    elevation = math.radians(float(rng.uniform(25.0, 65.0)))
    distance = max(radius / math.sin(half_fov) * float(rng.uniform(1.05, 1.4)), 0.25)
    target = centre.copy()
    position = target + distance * _direction(azimuth, elevation)
    camera = _rig_camera(position, target, vertical_aperture, near=0.01)
    light_radius = float(rng.uniform(0.01, 0.05))
    candidates = []
    for _attempt in range(LIGHT_CANDIDATES):
        light_az = azimuth + math.radians(float(rng.uniform(-80.0, 80.0)))
        light_el = math.radians(float(rng.uniform(35.0, 75.0)))
        light_pos = target + float(rng.uniform(0.6, 1.6)) * _direction(light_az, light_el)
        d_min = min(float(light_pos[2]), *(_box_distance(light_pos, lo, hi) for lo, hi in boxes))
        candidates.append((d_min, light_pos))
    return camera, _pick_light(candidates, light_radius)


def _indoor_camera_and_light(rng, centre, room, discs, boxes, vertical_aperture):
    width, depth, height = room
    position, target = _indoor_eye(rng, room, centre, discs, clearance=0.3)
    camera = _rig_camera(position, target, vertical_aperture, near=0.05)
    light_radius = float(rng.uniform(0.03, 0.12))
    top = max(float(hi[2]) for _, hi in boxes)
    candidates = []
    for _attempt in range(LIGHT_CANDIDATES):
        light_pos = np.array([
            rng.uniform(-width / 2 + 0.4, width / 2 - 0.4),
            rng.uniform(-depth / 2 + 0.4, depth / 2 - 0.4),
            rng.uniform(min(top + 0.3, height - 0.3), height - 0.2),
        ])
        walls = (light_pos[0] + width / 2, width / 2 - light_pos[0], light_pos[1] + depth / 2, depth / 2 - light_pos[1])
        d_min = min(float(light_pos[2]), *walls, *(_box_distance(light_pos, lo, hi) for lo, hi in boxes))
        candidates.append((d_min, light_pos))
    return camera, _pick_light(candidates, light_radius)


# -- generator 0.2.0: composition rules and camera-like exposure ---------------------------------

#: Cameras tried per scene, and lights per camera, before the best pair found is kept (0.2.0).
CAMERA_ATTEMPTS = 8
FRAMED_CAMERAS = 5
LIGHT_ATTEMPTS = 8
#: A pair this dark (fraction of black rays) or better ends the search at once, if its estimated
#: median luminance (after exposure) is at least GOOD_MEDIAN_LUMINANCE (issue 11's lower bound: a
#: light that sets the exposure on a small object next to it leaves the rest of the image dark).
GOOD_BLACK_FRACTION = 0.02
GOOD_MEDIAN_LUMINANCE = 0.1
#: Generator 0.3.0's floor: above 0.1 by the margin the VTK renders fall below the estimate (soft
#: shadows, filtering; issue 11's 200-scene bench of 0.2.0: 21 of 100 rooms rendered below 0.1).
GOOD_MEDIAN_LUMINANCE_0_3_0 = 0.13

#: Generator 0.2.0 close-ups: the objects' placement region is this fraction of 0.1.0's (the paper's
#: close-ups have the objects filling much of the frame), and the camera stands at this range of
#: multiples of the distance at which the content's bounding sphere just fits the frame's height
#: (below 1: the sphere is larger than the objects' silhouettes; the composition rules bound the
#: result: no miss, no object over MAX_OBJECT_COVERAGE).
CLOSEUP_REGION_SCALE = 0.6
CLOSEUP_DISTANCE_FACTOR = (0.6, 0.9)
#: Close-up light: within this many degrees of the camera's azimuth, at these elevations (degrees):
#: near the camera's side and high, so the objects' shadows fall mostly behind them as seen from the
#: camera (a tightly framed close-up shows little but objects and their shadows otherwise).
CLOSEUP_LIGHT_AZIMUTH_DEG = 30.0
CLOSEUP_LIGHT_ELEVATION_DEG = (45.0, 80.0)

#: The close-up backdrop of generator 0.2.0 (metres): floor, cove and wall, see meshes.make_cyclorama.
CYCLORAMA_SIZE_M = {"width": 8.0, "floor_depth": 6.0, "cove_radius": 0.4, "height": 3.0}

#: Generator 0.3.0 rooms: share of the lamps drawn high up behind the camera, and how far behind it
#: (metres, clipped to the room), see _indoor_shot.
INDOOR_BACK_LAMP_SHARE = 0.4
INDOOR_BACK_LAMP_DISTANCE_M = (0.5, 2.0)

#: Indoor: the camera's target is lowered in these steps (metres) until no ray sees above the walls.
_TARGET_DROP_M = 0.2
_TARGET_DROPS = 10


def exposure_rule(spec: DatasetSpec) -> ExposureRule:
    """The exposure rule of a 0.2.0 spec (its ``exposure_*`` fields; generator 0.4.0 with the clip
    headroom :data:`ccnord_usd.scene.exposure.CLIP_HEADROOM_0_4_0`)."""
    headroom = CLIP_HEADROOM_0_4_0 if generator_at_least(spec.generator_version, "0.4.0") else CLIP_HEADROOM
    return ExposureRule(spec.exposure_percentile, spec.exposure_target, spec.exposure_clip_fraction, spec.exposure_median_max,
                        clip_headroom=headroom)


def _compose(spec: DatasetSpec, pool: AssetPool, rng: np.random.Generator, layout: _Layout, vertical_aperture: float):
    """Camera, light (with the exposure rule's intensity) and support of a 0.2.0 scene.

    Tries up to :data:`CAMERA_ATTEMPTS` cameras; a camera that frames the scene badly (a ray misses,
    an object fills too much of the frame: judged on the camera rays alone) is dropped at once, and
    for up to :data:`FRAMED_CAMERAS` well-framed cameras up to :data:`LIGHT_ATTEMPTS` lights are
    tried, all drawn from ``rng``.  The first pair that passes every rule of
    :mod:`ccnord_usd.scene.composition` with few black rays (:data:`GOOD_BLACK_FRACTION`) is kept at
    once; otherwise the best-scoring pair (an acceptable one ends the search after its camera).
    """
    closeup = layout.room is None
    objects = scene_meshes(layout.placed, pool)
    light_radius = float(rng.uniform(0.01, 0.05)) if closeup else float(rng.uniform(0.03, 0.12))
    rule = exposure_rule(spec)
    retuned = generator_at_least(spec.generator_version, "0.3.0")
    floor = GOOD_MEDIAN_LUMINANCE_0_3_0 if retuned else GOOD_MEDIAN_LUMINANCE
    best = None
    framed = 0
    for _camera_try in range(CAMERA_ATTEMPTS):
        if closeup:
            support, camera, draw_light, distance_to_geometry = _closeup_shot(rng, pool, layout, vertical_aperture)
        else:
            support, camera, draw_light, distance_to_geometry = _indoor_shot(rng, layout, vertical_aperture, retuned)
        supports = scene_meshes([support], pool)
        caster = SceneRayCaster(supports + objects, enclosure=len(supports))
        if not closeup:  # lower the view until the top row of rays (the highest) stays below the walls' tops
            for _drop in range(_TARGET_DROPS):
                origin, dirs, (_rows, cols) = camera_ray_grid(camera, spec.resolution)
                if caster.cast(origin, dirs[:cols], with_surface=False).hit.all():
                    break
                t = camera.target
                camera = replace(camera, target=(t[0], t[1], t[2] - _TARGET_DROP_M))
        hits = caster.camera_hits(camera, spec.resolution)
        framing_ok = hits.hit.all() and _max_object_coverage(hits.obj, len(supports)) <= MAX_OBJECT_COVERAGE
        if not framing_ok and (best is not None or _camera_try + 1 < CAMERA_ATTEMPTS):
            continue  # no light fixes the framing: next camera (the last one is lit if none framed well)
        framed += 1
        for _light_try in range(LIGHT_ATTEMPTS):
            position = draw_light(rng)
            d_min = distance_to_geometry(position)
            estimate = caster.estimate(camera, spec.resolution, position, hits=hits)
            intensity, _binding = intensity_for_target(estimate.radiance, rule, fallback=math.pi * d_min * d_min)
            report = composition_report(estimate, intensity, len(supports))
            light = LightDescription(position=_vec(position), radius=min(light_radius, 0.5 * d_min), intensity=intensity,
                                     exposure=0.0, min_distance=float(d_min))
            if best is None or _search_key(report, floor) < _search_key(best[0], floor):
                best = (report, support, camera, light)
            if report.acceptable and report.black_fraction <= GOOD_BLACK_FRACTION and report.median_luminance >= floor:
                return support, camera, light, report
            if not framing_ok:
                break
        if framed >= FRAMED_CAMERAS:
            break
    report, support, camera, light = best
    return support, camera, light, report


#: Generator 0.3.0: when the composition search leaves a scene's estimated median luminance below
#: GOOD_MEDIAN_LUMINANCE_0_3_0, the scene's surfaces get new textures (same meshes and placement,
#: new picks from ``rng_for(seed, index, "retexture:<k>")``) and the search runs again, at most this
#: many times; the pair with the best search key is kept (a dark room is mostly dark furniture or
#: a white object next to the lamp that sets the exposure, not a bad camera).
RETEXTURE_ATTEMPTS = 3


def _retextured_if_dark(spec: DatasetSpec, pool: AssetPool, index: int, layout: _Layout, vertical_aperture: float, composed):
    """``(layout, composed)``: the scene as composed, or with new textures where that is brighter.

    ``composed`` is ``(support, camera, light, report)`` of :func:`_compose`.  Deterministic: each
    attempt draws its texture picks and its composition search from its own rng.
    """
    floor = GOOD_MEDIAN_LUMINANCE_0_3_0
    best_layout, best = layout, composed
    for attempt in range(RETEXTURE_ATTEMPTS):
        if best[3].median_luminance >= floor:
            break
        r = rng_for(spec.seed, index, f"retexture:{attempt}")
        pick = _texture_picker(spec, pool, r)
        if layout.room is None:
            support = replace(layout.support, textures=(("", pick("closeup_surface")),))
        else:
            wall_tex, floor_tex = pick("wall"), pick("floor")
            support = replace(layout.support, textures=tuple((part, floor_tex if part == "floor" else wall_tex) for part, _ in layout.support.textures))
        role = _object_role(spec, "closeup" if layout.room is None else "indoor")
        placed = tuple(replace(o, textures=(("", pick(role)),)) for o in layout.placed)
        candidate_layout = replace(layout, support=support, placed=placed)
        candidate = _compose(spec, pool, r, candidate_layout, vertical_aperture)
        if _search_key(candidate[3], floor) < _search_key(best[3], floor):
            best_layout, best = candidate_layout, candidate
    return best_layout, best


#: Generator 0.5.0: a room whose chosen camera frames fewer than a third of the placed objects'
#: centres (at least one) is composed again from ``rng_for(seed, index, "facing:<k>")``, at most this
#: many times; the first composition that faces the content is kept (else the original).
FACING_ATTEMPTS = 4
#: Height (m) above the floor of the object centre that must project inside the frame.
FACING_POINT_HEIGHT_M = 0.05


def objects_in_frame(camera: CameraDescription, placed) -> int:
    """How many placed objects' centres (their xy, :data:`FACING_POINT_HEIGHT_M` high) lie inside the
    camera's view frustum (in front, between its clipping planes, inside both apertures)."""
    m = np.asarray(camera_matrix(camera), dtype=np.float64)
    near, far = camera.clipping_range
    count = 0
    for obj in placed:
        t = np.asarray(obj.transform, dtype=np.float64)[3, :3]
        d = np.array([t[0], t[1], FACING_POINT_HEIGHT_M]) - m[3, :3]
        x, y, z = fixed_order.dot(d, m[0, :3]), fixed_order.dot(d, m[1, :3]), -fixed_order.dot(d, m[2, :3])  # z: depth along the view
        if not near <= z <= far:
            continue
        if abs(x) * camera.focal_length_mm <= 0.5 * camera.horizontal_aperture_mm * z and \
                abs(y) * camera.focal_length_mm <= 0.5 * camera.vertical_aperture_mm * z:
            count += 1
    return count


def faces_content(camera: CameraDescription, placed) -> bool:
    """The 0.5.0 facing rule: at least ``max(1, n // 3)`` of the ``n`` placed objects in the frame."""
    return objects_in_frame(camera, placed) >= max(1, len(placed) // 3)


def _facing_content(spec: DatasetSpec, pool: AssetPool, index: int, layout: _Layout, vertical_aperture: float, composed):
    """``composed`` (``(support, camera, light, report)``) if its camera faces the content, else the first
    new composition of the same layout that does (each attempt from its own rng), else ``composed``."""
    if faces_content(composed[1], layout.placed):
        return composed
    for attempt in range(FACING_ATTEMPTS):
        candidate = _compose(spec, pool, rng_for(spec.seed, index, f"facing:{attempt}"), layout, vertical_aperture)
        if faces_content(candidate[1], layout.placed):
            return candidate
    return composed


def _clip_checked(spec: DatasetSpec, pool: AssetPool, support: PlacedObject, placed, camera, light, report):
    """Generator 0.5.0: ``(light, report)`` with the light's intensity lowered where a finer estimate
    (:data:`ccnord_usd.scene.exposure.CLIP_CHECK_COLUMNS_0_5_0` columns) of the chosen camera and light
    breaks the clip constraint; the report is then recomputed on the generator's grid at the new
    intensity.  Unchanged (the same objects) otherwise."""
    supports = scene_meshes([support], pool)
    caster = SceneRayCaster(supports + scene_meshes(placed, pool), enclosure=len(supports))
    fine = caster.estimate(camera, spec.resolution, light.position, columns=CLIP_CHECK_COLUMNS_0_5_0)
    intensity = clip_limited_intensity(fine.radiance, exposure_rule(spec), light.intensity)
    if intensity == light.intensity:
        return light, report
    coarse = caster.estimate(camera, spec.resolution, light.position)
    return replace(light, intensity=intensity), composition_report(coarse, intensity, len(supports))


def _search_key(report, floor: float = GOOD_MEDIAN_LUMINANCE) -> tuple[float, float, float]:
    """Order of the composition search's candidates: the rules' score, then how far the median
    luminance falls below ``floor`` (GOOD_MEDIAN_LUMINANCE, 0.3.0: GOOD_MEDIAN_LUMINANCE_0_3_0),
    then the black rays (lower is better)."""
    return (report.score(), max(floor - report.median_luminance, 0.0), report.black_fraction)


def _max_object_coverage(obj: np.ndarray, supports: int) -> float:
    """Largest fraction of the rays whose first hit is one object (the first ``supports`` excluded)."""
    placed = obj[obj >= supports] - supports
    return float(np.bincount(placed).max()) / max(obj.size, 1) if placed.size else 0.0


def _closeup_shot(rng, pool: AssetPool, layout: _Layout, vertical_aperture: float):
    """A close-up camera, the cyclorama behind the objects as seen from it, and its light sampler."""
    aspect_half_fov = math.atan(min(HORIZONTAL_APERTURE_MM, vertical_aperture) / 2.0 / FOCAL_LENGTH_MM)
    azimuth = float(rng.uniform(0.0, 2.0 * math.pi))
    elevation = math.radians(float(rng.uniform(25.0, 65.0)))
    distance = max(layout.content_radius / math.sin(aspect_half_fov) * float(rng.uniform(*CLOSEUP_DISTANCE_FACTOR)), 0.25)
    target = layout.centre.copy()
    camera = _rig_camera(target + distance * _direction(azimuth, elevation), target, vertical_aperture, near=0.01)

    cyc = CYCLORAMA_SIZE_M
    reach = max(math.hypot(x - target[0], y - target[1]) + r for x, y, r in layout.discs)
    wall_distance = reach + cyc["cove_radius"] + float(rng.uniform(0.1, 0.5))
    back = -np.array([math.cos(azimuth), math.sin(azimuth), 0.0])
    origin = np.array([target[0], target[1], 0.0]) + wall_distance * back
    transform = _yaw_translation(azimuth + 0.5 * math.pi, origin)  # local +y (towards the wall) = back
    support = replace(layout.support, mesh=cyclorama_asset_id(**cyc), transform=transform)
    inverse = np.linalg.inv(np.asarray(transform)[:3, :3])
    boxes = layout.boxes

    def draw_light(r) -> np.ndarray:
        light_az = azimuth + math.radians(float(r.uniform(-CLOSEUP_LIGHT_AZIMUTH_DEG, CLOSEUP_LIGHT_AZIMUTH_DEG)))
        light_el = math.radians(float(r.uniform(*CLOSEUP_LIGHT_ELEVATION_DEG)))
        return target + float(r.uniform(0.6, 1.6)) * _direction(light_az, light_el)

    def distance_to_geometry(p: np.ndarray) -> float:
        q = fixed_order.matmul(p - origin, inverse)  # cyclorama coordinates
        rc = cyc["cove_radius"]
        if q[1] > -rc and q[2] < rc:
            backdrop = rc - math.hypot(q[1] + rc, q[2] - rc)
        else:
            backdrop = min(float(q[2]), float(-q[1]))
        return min(backdrop, *(_box_distance(p, lo, hi) for lo, hi in boxes))

    return support, camera, draw_light, distance_to_geometry


def _indoor_shot(rng, layout: _Layout, vertical_aperture: float, retuned: bool = False):
    """An indoor camera at eye height and a lamp sampler (ceiling lamp or standing lamp; with
    ``retuned`` (generator 0.3.0) also a lamp high up behind the camera)."""
    width, depth, height = layout.room
    centre, discs, boxes = layout.centre, layout.discs, layout.boxes
    position, target = _indoor_eye(rng, layout.room, centre, discs, clearance=0.7)
    camera = _rig_camera(position, target, vertical_aperture, near=0.05)
    top = max(float(hi[2]) for _, hi in boxes)
    view = target[:2] - position[:2]
    view = view / max(fixed_order.norm(view), 1e-9)
    side = np.array([-view[1], view[0]])
    margin = 0.4

    def draw_light(r) -> np.ndarray:
        if retuned and r.random() < INDOOR_BACK_LAMP_SHARE:
            # 0.3.0: a lamp high up behind the camera, well back: the content is lit from farther
            # away, so the fall-off from the nearest to the farthest surface seen is milder
            xy = position[:2] - float(r.uniform(*INDOOR_BACK_LAMP_DISTANCE_M)) * view + float(r.uniform(-0.8, 0.8)) * side
            z = float(r.uniform(max(height - 0.6, float(position[2])), height - 0.25))
        elif r.random() < 0.5:  # ceiling lamp over the camera's side of the content, a little sideways
            f = float(r.uniform(-0.1, 0.4))
            xy = position[:2] + f * (centre[:2] - position[:2]) + float(r.uniform(-0.5, 0.5)) * side
            z_lo = min(max(top + 0.3, height - 0.6), height - 0.25)
            z = float(r.uniform(z_lo, height - 0.25))
        else:  # standing lamp beside and behind the camera, above its height
            xy = position[:2] + float(r.choice([-1.0, 1.0])) * float(r.uniform(0.2, 0.6)) * side - float(r.uniform(0.0, 0.4)) * view
            z = min(float(position[2]) + float(r.uniform(0.2, 0.5)), height - 0.2)
        xy = np.clip(xy, [-width / 2 + margin, -depth / 2 + margin], [width / 2 - margin, depth / 2 - margin])
        return np.array([xy[0], xy[1], z])

    def distance_to_geometry(p: np.ndarray) -> float:
        walls = (p[0] + width / 2, width / 2 - p[0], p[1] + depth / 2, depth / 2 - p[1])
        return min(float(p[2]), *walls, *(_box_distance(p, lo, hi) for lo, hi in boxes))

    return layout.support, camera, draw_light, distance_to_geometry



def _indoor_eye(rng, room, centre, discs, clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """An indoor camera position at eye height (1.2-1.8 m) and its target, drawn from ``rng``.

    Of up to 100 random positions inside the room (0.3 m from the walls) whose distance to every
    footprint disc is at least ``clearance``, the first at least 1.8 m from the content's centre is
    taken, else the farthest; the target is the content's centre (at most 1 m high) plus N(0, 0.1) m.
    """
    width, depth, _height = room
    best = None
    for _attempt in range(100):
        pos = np.array([rng.uniform(-width / 2 + 0.3, width / 2 - 0.3), rng.uniform(-depth / 2 + 0.3, depth / 2 - 0.3), rng.uniform(1.2, 1.8)])
        clear = all(math.hypot(pos[0] - cx, pos[1] - cy) >= cr + clearance for cx, cy, cr in discs)
        dist = fixed_order.norm(pos[:2] - centre[:2])
        if clear and (best is None or dist > best[0]):
            best = (dist, pos)
        if clear and dist >= 1.8:
            break
    position = best[1] if best is not None else np.array([0.0, -depth / 2 + 0.3, 1.6])
    target = np.array([centre[0], centre[1], min(float(centre[2]), 1.0)]) + rng.normal(0.0, 0.1, 3)
    return position, target

def _rig_camera(position, target, vertical_aperture: float, near: float) -> CameraDescription:
    """The camera rig (35 mm lens, 36 mm sensor width) at ``position`` looking at ``target``."""
    return CameraDescription(
        position=_vec(position),
        target=_vec(target),
        focal_length_mm=FOCAL_LENGTH_MM,
        horizontal_aperture_mm=HORIZONTAL_APERTURE_MM,
        vertical_aperture_mm=vertical_aperture,
        clipping_range=(near, 100.0),
    )


def _pick_light(candidates: list[tuple[float, np.ndarray]], radius: float) -> LightDescription:
    """The candidate farthest from all geometry (the brightest well-exposed image, see below)."""
    d_min, position = max(candidates, key=lambda c: c[0])
    return _light(position, min(radius, 0.5 * d_min), d_min)


def _light(position: np.ndarray, radius: float, d_min: float) -> LightDescription:
    # I = pi * d_min^2 bounds every canonical pixel by the surface albedo (<= 1).
    return LightDescription(position=_vec(position), radius=radius, intensity=float(math.pi * d_min * d_min), exposure=0.0, min_distance=float(d_min))


def _box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Euclidean distance from point ``p`` to the axis-aligned box [lo, hi] (0 inside)."""
    return fixed_order.norm(np.maximum(np.maximum(lo - p, 0.0), p - hi))


def _direction(azimuth: float, elevation: float) -> np.ndarray:
    return np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])


def _vec(v) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _translation(t) -> Matrix4:
    return ((1.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (float(t[0]), float(t[1]), float(t[2]), 1.0))


def _yaw_translation(yaw: float, t) -> Matrix4:
    c, s = math.cos(yaw), math.sin(yaw)
    # Row-vector convention: rows are the images of the local axes.
    return ((c, s, 0.0, 0.0), (-s, c, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (float(t[0]), float(t[1]), float(t[2]), 1.0))


def camera_matrix(camera: CameraDescription) -> Matrix4:
    """Camera-to-world matrix (row-vector convention) of a camera looking at its target, +Z world up.

    USD cameras look down their local -Z with +Y up.  When the view is vertical
    the world +Y axis is used as the up hint instead.
    """
    pos = np.asarray(camera.position, dtype=np.float64)
    forward = np.asarray(camera.target, dtype=np.float64) - pos
    norm = fixed_order.norm(forward)  # not np.linalg.norm: its BLAS dot rounds by CPU (ccnord_usd/fixed_order.py)
    forward = forward / norm if norm > 0 else np.array([0.0, 1.0, 0.0])
    up_hint = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, up_hint)
    right /= fixed_order.norm(right)
    up = np.cross(right, forward)
    return (
        (float(right[0]), float(right[1]), float(right[2]), 0.0),
        (float(up[0]), float(up[1]), float(up[2]), 0.0),
        (float(-forward[0]), float(-forward[1]), float(-forward[2]), 0.0),
        (float(pos[0]), float(pos[1]), float(pos[2]), 1.0),
    )
