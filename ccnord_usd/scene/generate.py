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

import numpy as np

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
from ccnord_usd.scene.pool import AssetPool, room_asset_id, surface_asset_id
from ccnord_usd.spec import DatasetSpec

#: Camera rig (``stages/layers/camera_rig.usda``): a 35 mm lens on a 36 mm wide sensor.
FOCAL_LENGTH_MM = 35.0
HORIZONTAL_APERTURE_MM = 36.0

_GAP_M = 0.01  # clearance between footprints of neighbouring objects

#: Random light positions tried per scene; the one farthest from all geometry is kept.  The
#: exposure rule (intensity = pi * d_min^2, see LightDescription) bounds every canonical
#: pixel by 1; a light close to some surface would leave the rest of the image dark.
LIGHT_CANDIDATES = 24

#: With user folders, the expected share of objects (and surfaces) that take a user mesh (texture).
USER_ASSET_SHARE = 0.5


def generate_scene(spec: DatasetSpec, pool: AssetPool, catalogue: Catalogue, index: int) -> SceneDescription:
    """The description of scene ``index`` of the dataset ``spec`` (pure, deterministic)."""
    if not 0 <= index < spec.scenes:
        raise ValueError(f"scene index {index} outside 0..{spec.scenes - 1}")
    setup = scene_setup(spec, index)
    rng = rng_for(spec.seed, index, "layout")
    lead = _lead_asset(spec, pool, index)
    excluded = {lead}
    if index + 1 < spec.scenes and scene_setup(spec, index + 1) == setup:
        excluded.add(_lead_asset(spec, pool, index + 1))
    all_ids = pool.mesh_ids(setup)
    candidates = [m for m in all_ids if m not in excluded and not m.startswith("user_")]
    user_meshes = [m for m in all_ids if m not in excluded and m.startswith("user_")]
    procedural_textures = [t for t in pool.texture_ids() if not t.startswith("user_")]
    user_textures = [t for t in pool.texture_ids() if t.startswith("user_")]

    def pick_texture() -> str:
        # With a user folder, half the surfaces (on average) show a user image.
        if user_textures and rng.random() < USER_ASSET_SHARE:
            return user_textures[int(rng.integers(len(user_textures)))]
        return procedural_textures[int(rng.integers(len(procedural_textures)))]

    n_objects = int(rng.integers(3, 8))
    n_user = min(int(rng.binomial(n_objects - 1, USER_ASSET_SHARE)), len(user_meshes)) if user_meshes else 0
    picks = [lead] + [user_meshes[int(k)] for k in rng.choice(len(user_meshes), size=n_user, replace=False)] if n_user else [lead]
    picks += [candidates[int(k)] for k in rng.choice(len(candidates), size=n_objects - 1 - n_user, replace=False)]

    if setup == "closeup":
        region = float(rng.uniform(0.22, 0.4))
        half_extent = (region, region)
        support = PlacedObject(
            name="Surface",
            mesh=surface_asset_id(),
            textures=(("", pick_texture()),),
            transform=_translation((0.0, 0.0, 0.0)),
        )
        room = None
    else:
        width = 3.0 + 0.5 * int(rng.integers(0, 7))
        depth = 3.0 + 0.5 * int(rng.integers(0, 7))
        height = (2.5, 2.75, 3.0)[int(rng.integers(0, 3))]
        half_extent = (width / 2 - 0.35, depth / 2 - 0.35)
        wall_tex = pick_texture()
        floor_tex = pick_texture()
        parts = pool.parts(room_asset_id(width, depth, height))
        support = PlacedObject(
            name="Room",
            mesh=room_asset_id(width, depth, height),
            textures=tuple((p, floor_tex if p == "floor" else wall_tex) for p in sorted(parts)),
            transform=_translation((0.0, 0.0, 0.0)),
        )
        room = (width, depth, height)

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
                textures=(("", pick_texture()),),
                transform=transform,
            )
        )

    lo = np.min([b[0] for b in boxes], axis=0)
    hi = np.max([b[1] for b in boxes], axis=0)
    centre = (lo + hi) / 2.0
    content_radius = float(np.linalg.norm(hi - lo) / 2.0)
    aspect = spec.resolution[0] / spec.resolution[1]
    vertical_aperture = HORIZONTAL_APERTURE_MM / aspect
    half_fov = math.atan(min(HORIZONTAL_APERTURE_MM, vertical_aperture) / 2.0 / FOCAL_LENGTH_MM)

    if room is None:
        camera, light = _closeup_camera_and_light(rng, centre, content_radius, half_fov, boxes, vertical_aperture)
    else:
        camera, light = _indoor_camera_and_light(rng, centre, room, discs, boxes, vertical_aperture)

    return SceneDescription(
        dataset_seed=spec.seed,
        index=index,
        setup=setup,
        resolution=spec.resolution,
        objects=(support, *placed),
        camera=camera,
        light=light,
        illuminants=catalogue.scene_illuminants(spec.seed, index),
        noise=noise_for_scene(spec, index),
        generator_version=spec.generator_version,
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
    best = None
    for _attempt in range(100):
        pos = np.array([rng.uniform(-width / 2 + 0.3, width / 2 - 0.3), rng.uniform(-depth / 2 + 0.3, depth / 2 - 0.3), rng.uniform(1.2, 1.8)])
        clear = all(math.hypot(pos[0] - cx, pos[1] - cy) >= cr + 0.3 for cx, cy, cr in discs)
        dist = float(np.linalg.norm(pos[:2] - centre[:2]))
        if clear and (best is None or dist > best[0]):
            best = (dist, pos)
        if clear and dist >= 1.8:
            break
    position = best[1] if best is not None else np.array([0.0, -depth / 2 + 0.3, 1.6])
    target = np.array([centre[0], centre[1], min(float(centre[2]), 1.0)]) + rng.normal(0.0, 0.1, 3)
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
    return float(np.linalg.norm(np.maximum(np.maximum(lo - p, 0.0), p - hi)))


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
    norm = np.linalg.norm(forward)
    forward = forward / norm if norm > 0 else np.array([0.0, 1.0, 0.0])
    up_hint = np.array([0.0, 0.0, 1.0]) if abs(forward[2]) < 0.999 else np.array([0.0, 1.0, 0.0])
    right = np.cross(forward, up_hint)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return (
        (float(right[0]), float(right[1]), float(right[2]), 0.0),
        (float(up[0]), float(up[1]), float(up[2]), 0.0),
        (float(-forward[0]), float(-forward[1]), float(-forward[2]), 0.0),
        (float(pos[0]), float(pos[1]), float(pos[2]), 1.0),
    )
