"""Camera-like exposure: a coarse ray-cast estimate of the canonical image, computed from the scene alone.

The renderers' radiometry (``stages/README.md``) for the single point light is

    pixel = rho / pi * I * 2^exposure * color * max(cos theta, 0) / d^2     (0 where occluded)

with no indirect light.  :class:`SceneRayCaster` evaluates it on a coarse grid of camera rays
(:data:`GRID_COLUMNS` columns, rows in the image's aspect ratio, one ray through each grid cell's
centre): the first hit of each ray (Embree through ``embreex``), the albedo of the hit's texture at
its UV (nearest texel of the uint8 sRGB texture, decoded exactly to linear), the shading normal
interpolated from the mesh's face-varying normals, and one shadow ray to the light's centre (a
point-sampled estimate: the renderer's soft shadows and supersampling average over a light of
non-zero radius and over sub-pixels; the exposure's percentile is of lit pixels and barely
notices, see ``docs/scenes.md`` for the measured agreement).

The exposure rule (:class:`ExposureRule`, :func:`intensity_for_target`): the canonical light's
intensity is set so that the ``percentile``-th percentile of the estimated canonical luminance
(Rec.709 ``Y``) equals ``target`` (below 1), unless that would clip more than ``clip_fraction`` of
the pixels (a channel above 1) or push the median luminance above ``median_max``: every canonical
image is exposed like a camera's, its bright end near a fixed level, a tiny fraction clipping.  The
intensity is rounded down to :data:`INTENSITY_STEPS_PER_STOP` steps per stop so that last-bit
differences of the ray caster on another CPU rarely change the stage's bytes.

Pure functions of the scene description and the pool's assets; no randomness.  Embree's per-mesh
acceleration structures are cached per :class:`~ccnord_usd.scene.meshes.MeshData` (built once per
pooled mesh, in the mesh's own coordinates; rays are moved into each object's frame).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from ccnord_usd.scene.description import CameraDescription
from ccnord_usd import fixed_order
from ccnord_usd.scene.meshes import MeshData

__all__ = [
    "GRID_COLUMNS",
    "REC709_LUMINANCE",
    "INTENSITY_STEPS_PER_STOP",
    "ExposureEstimate",
    "RayHits",
    "SceneRayCaster",
    "camera_ray_grid",
    "intensity_for_target",
    "clip_limited_intensity",
    "CLIP_CHECK_COLUMNS_0_5_0",
    "scene_meshes",
    "estimate_scene",
    "ExposureRule",
    "BINDING",
]

#: Columns of the coarse ray grid (rows follow the image's aspect ratio).
GRID_COLUMNS = 64

#: Rec.709 / sRGB luminance weights of linear R, G, B.
REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])

#: The light intensity is rounded to this many steps per stop (factor 2).
INTENSITY_STEPS_PER_STOP = 64

#: The clip constraint puts the estimated clip percentile of the largest channel at this level, not at 1.
CLIP_HEADROOM = 0.87
#: Generator 0.4.0's clip headroom: 0.87 let one image of 0.3.0's 200-scene bench clip 0.1017 % of its
#: pixels (docs/scene_statistics.md).
CLIP_HEADROOM_0_4_0 = 0.85
#: Generator 0.5.0: the chosen camera and light's clip constraint is checked again on a grid of this many
#: columns (4x the rays of :data:`GRID_COLUMNS`): with 64 columns the 99.9th percentile of the largest
#: channel is the third-brightest of ~2,800 rays, and a small surface right beside a lamp can fall between
#: them (0.5.0's first 200-scene bench: scene 50 clipped 0.122 % of its pixels, estimated 0.071 %).
CLIP_CHECK_COLUMNS_0_5_0 = 128
#: The median cap is applied at this fraction of the rule's ``median_max`` (the estimate's median is
#: within a few per cent of the render's; at 1.0 the renders' medians landed up to 0.3 % above it).
MEDIAN_HEADROOM = 0.97

#: Shadow rays start this far (metres) off the surface along the geometric normal.
_SHADOW_OFFSET_M = 1e-4

# Exact sRGB decode of every 8-bit code (IEC 61966-2-1).
_codes = np.arange(256, dtype=np.float64) / 255.0
SRGB_U8_TO_LINEAR = np.where(_codes <= 0.04045, _codes / 12.92, ((_codes + 0.055) / 1.055) ** 2.4)
del _codes

_EMBREE_CACHE: "weakref.WeakKeyDictionary[MeshData, object]" = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class _Traceable:
    """A mesh ready for ray casting: its Embree scene and float64 per-triangle data (local frame)."""

    scene: object
    corner_normals: np.ndarray  # (M, 3, 3)
    corner_st: np.ndarray  # (M, 3, 2)
    face_normals: np.ndarray  # (M, 3), unnormalised (cross product of two edges)
    centre: np.ndarray  # (3,) centre of the local bounding box
    radius: float  # radius of a sphere about ``centre`` holding every point


def _traceable(mesh: MeshData) -> _Traceable:
    """The cached :class:`_Traceable` of ``mesh`` (built once per mesh object)."""
    cached = _EMBREE_CACHE.get(mesh)
    if cached is None:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        scene = rtcore_scene.EmbreeScene()
        p = mesh.points.astype(np.float64)
        centre = (p.min(axis=0) + p.max(axis=0)) / 2.0 if len(p) else np.zeros(3)
        tri = p[mesh.faces]
        TriangleMesh(scene, np.ascontiguousarray(tri, dtype=np.float32))
        cached = _Traceable(
            scene=scene,
            corner_normals=mesh.normals.astype(np.float64).reshape(-1, 3, 3),
            corner_st=mesh.st.astype(np.float64).reshape(-1, 3, 2),
            face_normals=np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
            centre=centre,
            radius=float(np.sqrt(np.max(np.sum((p - centre) ** 2, axis=1)))) if len(p) else 0.0,
        )
        _EMBREE_CACHE[mesh] = cached
    return cached


def _unit_rows(v: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.maximum(n, 1e-300)[:, None]


def _percentile(x: np.ndarray, q: float) -> float:
    """``np.percentile(x, q)`` (linear interpolation) of a 1-D array, by one partition."""
    n = x.shape[0]
    pos = q / 100.0 * (n - 1)
    lo = min(int(math.floor(pos)), n - 1)
    hi = min(lo + 1, n - 1)
    part = np.partition(x, (lo, hi))
    frac = pos - lo
    return float(part[lo] + (part[hi] - part[lo]) * frac) if frac > 0.0 else float(part[lo])


def grid_shape(resolution: tuple[int, int], columns: int = GRID_COLUMNS) -> tuple[int, int]:
    """(rows, columns) of the coarse grid for an image of ``resolution`` (width, height)."""
    w, h = resolution
    cols = max(1, int(columns))
    return max(1, int(round(cols * h / w))), cols


def camera_ray_grid(camera: CameraDescription, resolution: tuple[int, int], columns: int = GRID_COLUMNS):
    """World-space rays through the centres of a coarse ``columns x rows`` grid over the image.

    Parameters
    ----------
    camera
        The pinhole camera (apertures and focal length in mm).
    resolution
        Image (width, height); only its aspect ratio matters (``rows = round(columns * h / w)``, >= 1).
    columns
        Grid columns (>= 1).

    Returns
    -------
    origin, directions, shape
        ``(3,)`` float64 camera position, ``(rows*columns, 3)`` float64 unit directions in row-major
        order from the image's top-left, and ``(rows, columns)``.
    """
    from ccnord_usd.scene.generate import camera_matrix

    rows, cols = grid_shape(resolution, columns)
    m = np.asarray(camera_matrix(camera), dtype=np.float64)
    right, up, back, origin = m[0, :3], m[1, :3], m[2, :3], m[3, :3]
    half_w = camera.horizontal_aperture_mm / 2.0 / camera.focal_length_mm
    half_h = camera.vertical_aperture_mm / 2.0 / camera.focal_length_mm
    x = ((np.arange(cols) + 0.5) / cols * 2.0 - 1.0) * half_w
    y = (1.0 - (np.arange(rows) + 0.5) / rows * 2.0) * half_h
    xx, yy = np.meshgrid(x, y)
    d = xx.reshape(-1, 1) * right + yy.reshape(-1, 1) * up - back
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return origin, d, (rows, cols)


@dataclass(frozen=True)
class RayHits:
    """First hits of a batch of rays.

    Attributes
    ----------
    hit
        ``(N,)`` bool: the ray hit geometry.
    distance
        ``(N,)`` float64 ray parameter of the hit (``inf`` for misses).
    obj
        ``(N,)`` int index of the hit object in the caster's object list (-1 for misses).
    points, normals, geometric_normals
        ``(N, 3)`` float64 world hit points, unit shading normals (interpolated) and unit geometric
        normals (zeros for misses).
    albedo
        ``(N, 3)`` float64 linear albedo at the hit (zeros for misses).
    """

    hit: np.ndarray
    distance: np.ndarray
    obj: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    geometric_normals: np.ndarray
    albedo: np.ndarray


@dataclass(frozen=True)
class ExposureEstimate:
    """The estimated canonical image on the coarse grid, per unit light intensity.

    Attributes
    ----------
    shape
        Grid (rows, columns).
    miss
        ``(N,)`` bool: the camera ray leaves the scene (the renderer shows black there).
    unlit
        ``(N,)`` bool: the hit faces away from the light or the light's centre is occluded.
    obj
        ``(N,)`` first-hit object index (-1 for misses).
    distance
        ``(N,)`` camera-to-hit distance in metres (``inf`` for misses).
    radiance
        ``(N, 3)`` float64 canonical pixel values for light intensity 1 (exposure 0, colour (1, 1, 1)).
    shading
        ``(N,)`` float64 ``cos / (pi d^2)`` of lit hits for intensity 1 (0 where unlit or missed): the
        radiance of a white surface, i.e. the lighting alone, without the albedo.
    """

    shape: tuple[int, int]
    miss: np.ndarray
    unlit: np.ndarray
    obj: np.ndarray
    distance: np.ndarray
    radiance: np.ndarray
    shading: np.ndarray

    @property
    def luminance(self) -> np.ndarray:
        """``(N,)`` Rec.709 luminance of :attr:`radiance`."""
        return self.radiance @ REC709_LUMINANCE


class SceneRayCaster:
    """Ray casting against a scene's placed meshes.

    Parameters
    ----------
    meshes
        One entry per scene object: ``(mesh, transform, texture)`` with the object-to-world matrix in
        USD's row-vector convention and the ``(H, W, 3)`` uint8 sRGB texture of that mesh, or
        ``(textures, face_part)`` for a merged multi-part mesh (see :func:`scene_meshes`).
    enclosure
        The first ``enclosure`` entries bound a convex free space (a room's floor and walls, a
        cyclorama's floor, cove and wall): a segment between two points of that space never crosses
        them, so shadow rays skip them (a light outside that space would be wrongly unshadowed).
    """

    def __init__(self, meshes: list[tuple[MeshData, np.ndarray, np.ndarray]], enclosure: int = 0) -> None:
        self._enclosure = int(enclosure)
        self._objects = []
        for mesh, transform, texture in meshes:
            m = np.asarray(transform, dtype=np.float64)
            a, t = m[:3, :3], m[3, :3]
            inv = np.linalg.inv(a)
            tr = _traceable(mesh)
            centre = fixed_order.matmul(tr.centre, a) + t
            radius = tr.radius * float(np.sqrt(np.max(np.sum(a * a, axis=1))))  # a bound for any linear map
            self._objects.append((mesh, a, t, inv, centre, radius, texture))
        self._centres = np.array([o[4] for o in self._objects], dtype=np.float64).reshape(-1, 3)
        self._radii = np.array([o[5] * 1.001 + 1e-6 for o in self._objects], dtype=np.float64)

    @property
    def object_count(self) -> int:
        return len(self._objects)

    def _candidate_masks(self, origin: np.ndarray, dirs: np.ndarray, tmax: np.ndarray) -> np.ndarray:
        """``(N, K)`` bool: the ray from ``origin`` (one point) may hit object ``k``'s bounding sphere before ``tmax``."""
        oc = self._centres - origin  # (K, 3)
        proj = dirs @ oc.T  # (N, K)
        perp2 = np.sum(oc * oc, axis=1)[None, :] - proj * proj
        r = self._radii[None, :]
        return (perp2 <= r * r) & (proj + r >= 0.0) & (proj - r <= tmax[:, None])

    def cast(self, origin: np.ndarray, dirs: np.ndarray, with_surface: bool = True) -> RayHits:
        """First hits of rays ``origin + t * dirs`` from one point (``dirs`` unit, ``t > 0``)."""
        origin = np.asarray(origin, dtype=np.float64).reshape(3)
        n = dirs.shape[0]
        best_t = np.full(n, np.inf)
        best_obj = np.full(n, -1, dtype=np.int64)
        best_prim = np.zeros(n, dtype=np.int64)
        best_u = np.zeros(n)
        best_v = np.zeros(n)
        masks = self._candidate_masks(origin, dirs, best_t)
        for k, (mesh, a, t, inv, _c, _r, _tex) in enumerate(self._objects):
            idx = np.nonzero(masks[:, k])[0]
            if idx.size == 0 or mesh.triangle_count == 0:
                continue
            lo = np.ascontiguousarray(np.broadcast_to(fixed_order.matmul(origin - t, inv), (idx.size, 3)), dtype=np.float32)
            ld = np.ascontiguousarray(fixed_order.matmul(dirs[idx], inv), dtype=np.float32)
            res = _traceable(mesh).scene.run(lo, ld, output=1)
            prim = res["primID"].astype(np.int64)
            tf = res["tfar"].astype(np.float64)
            closer = (prim >= 0) & (tf < best_t[idx])
            j = idx[closer]
            best_t[j] = tf[closer]
            best_obj[j] = k
            best_prim[j] = prim[closer]
            best_u[j] = res["u"][closer]
            best_v[j] = res["v"][closer]
        hit = best_obj >= 0
        points = np.zeros((n, 3))
        normals = np.zeros((n, 3))
        gnormals = np.zeros((n, 3))
        albedo = np.zeros((n, 3))
        points[hit] = origin + best_t[hit, None] * dirs[hit]
        if with_surface:
            for k, (mesh, a, _t, inv, _c, _r, tex) in enumerate(self._objects):
                j = np.nonzero(best_obj == k)[0]
                if j.size == 0:
                    continue
                prim, u, v = best_prim[j], best_u[j, None], best_v[j, None]
                w0 = 1.0 - u - v
                tr = _traceable(mesh)
                nrm = tr.corner_normals[prim]
                ns = w0 * nrm[:, 0] + u * nrm[:, 1] + v * nrm[:, 2]
                inv_t = inv.T  # normals transform with the inverse transpose (row vectors: n @ inv(A)^T)
                normals[j] = _unit_rows(ns @ inv_t)
                gnormals[j] = _unit_rows(tr.face_normals[prim] @ inv_t)
                st = tr.corner_st[prim]
                uv = w0 * st[:, 0] + u * st[:, 1] + v * st[:, 2]
                if isinstance(tex, tuple):  # a merged multi-part mesh: one texture per part
                    textures, face_part = tex
                    part = face_part[prim]
                    for q, texture in enumerate(textures):
                        sel = part == q
                        if sel.any():
                            albedo[j[sel]] = _texture_albedo(texture, uv[sel])
                else:
                    albedo[j] = _texture_albedo(tex, uv)
        return RayHits(hit, best_t, best_obj, points, normals, gnormals, albedo)

    def occluded(self, origin: np.ndarray, dirs: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: some geometry lies on the segment ``origin + t dirs``, ``0 < t < lengths`` (one origin)."""
        origin = np.asarray(origin, dtype=np.float64).reshape(3)
        n = dirs.shape[0]
        blocked = np.zeros(n, dtype=bool)
        masks = self._candidate_masks(origin, dirs, lengths)
        for k, (mesh, a, t, inv, _c, _r, _tex) in enumerate(self._objects):
            if k < self._enclosure:
                continue
            idx = np.nonzero(masks[:, k] & ~blocked)[0]
            if idx.size == 0 or mesh.triangle_count == 0:
                continue
            lo = np.ascontiguousarray(np.broadcast_to(fixed_order.matmul(origin - t, inv), (idx.size, 3)), dtype=np.float32)
            ld = np.ascontiguousarray(fixed_order.matmul(dirs[idx], inv), dtype=np.float32)
            res = _traceable(mesh).scene.run(lo, ld, dists=np.ascontiguousarray(lengths[idx], dtype=np.float32), query="OCCLUDED")
            blocked[idx[np.asarray(res) != -1]] = True
        return blocked

    def estimate(self, camera: CameraDescription, resolution: tuple[int, int], light_position,
                 columns: int = GRID_COLUMNS, hits: RayHits | None = None) -> ExposureEstimate:
        """The canonical image on the coarse grid for a unit-intensity light at ``light_position``.

        ``hits`` (the result of :meth:`camera_hits` for the same camera) avoids re-casting the camera
        rays when several lights are tried.  Misses and unlit hits have radiance 0.
        """
        if hits is None:
            hits = self.camera_hits(camera, resolution, columns)
        shape = grid_shape(resolution, columns)
        light = np.asarray(light_position, dtype=np.float64)
        to_light = light - hits.points
        d2 = np.einsum("ij,ij->i", to_light, to_light)
        dist = np.sqrt(d2)
        safe = np.where(dist > 0.0, dist, 1.0)
        wi = to_light / safe[:, None]
        cos = np.einsum("ij,ij->i", hits.normals, wi)
        facing = hits.hit & (cos > 0.0) & (dist > 0.0)
        j = np.nonzero(facing)[0]
        side = np.sign(np.einsum("ij,ij->i", hits.geometric_normals[j], wi[j]))
        side[side == 0.0] = 1.0
        start = hits.points[j] + (_SHADOW_OFFSET_M * side)[:, None] * hits.geometric_normals[j]
        seg = start - light  # shadow rays run from the light (one origin) to the offset surface points
        seg_len = np.sqrt(np.einsum("ij,ij->i", seg, seg))
        blocked = self.occluded(light, seg / np.maximum(seg_len, 1e-300)[:, None], seg_len * (1.0 - 1e-6))
        lit = np.zeros_like(facing)
        lit[j[~blocked]] = True
        shading = np.zeros(len(d2))
        shading[lit] = cos[lit] / d2[lit] / math.pi
        radiance = hits.albedo * shading[:, None]
        return ExposureEstimate(shape, ~hits.hit, hits.hit & ~lit, hits.obj, hits.distance, radiance, shading)

    def camera_hits(self, camera: CameraDescription, resolution: tuple[int, int], columns: int = GRID_COLUMNS) -> RayHits:
        """First hits of the coarse camera ray grid (see :func:`camera_ray_grid`)."""
        origin, dirs, _ = camera_ray_grid(camera, resolution, columns)
        return self.cast(origin, dirs)


_MERGED_CACHE: "weakref.WeakKeyDictionary[MeshData, tuple[MeshData, np.ndarray]]" = weakref.WeakKeyDictionary()


def _merged(parts: list[MeshData]) -> tuple[MeshData, np.ndarray]:
    """The parts as one mesh and the part index of each of its triangles (cached per first part)."""
    cached = _MERGED_CACHE.get(parts[0])
    if cached is None:
        offsets = np.cumsum([0] + [m.points.shape[0] for m in parts[:-1]])
        merged = MeshData(
            kind="+".join(m.kind for m in parts),
            points=np.concatenate([m.points for m in parts]),
            face_vertex_indices=np.concatenate([m.face_vertex_indices + o for m, o in zip(parts, offsets)]).astype(np.int32),
            normals=np.concatenate([m.normals for m in parts]),
            st=np.concatenate([m.st for m in parts]),
        )
        face_part = np.concatenate([np.full(m.triangle_count, q, dtype=np.int64) for q, m in enumerate(parts)])
        cached = (merged, face_part)
        _MERGED_CACHE[parts[0]] = cached
    return cached


def scene_meshes(objects, pool) -> list[tuple[MeshData, np.ndarray, object]]:
    """``(mesh, transform, texture)`` of every object of ``objects`` (PlacedObjects), as SceneRayCaster takes.

    A multi-part object (a room's floor and walls) becomes one merged mesh whose ``texture`` is
    ``(textures, face_part)``: one texture per part and the part of each triangle.
    """
    out = []
    for o in objects:
        textures = dict(o.textures)
        transform = np.asarray(o.transform, dtype=np.float64)
        parts = sorted(pool.parts(o.mesh).items())
        if len(parts) == 1:
            name, part = parts[0]
            out.append((part, transform, pool.texture(textures[name])))
        else:
            merged, face_part = _merged([m for _, m in parts])
            out.append((merged, transform, (tuple(pool.texture(textures[n]) for n, _ in parts), face_part)))
    return out


def estimate_scene(scene, pool, columns: int = GRID_COLUMNS) -> ExposureEstimate:
    """The unit-intensity estimate of a generated scene (its first object is the support/room).

    Used to check a description after the fact (tests, benches): the generator evaluates the same
    function on the same grid while it composes the scene.
    """
    supports = scene_meshes(scene.objects[:1], pool)
    caster = SceneRayCaster(supports + scene_meshes(scene.objects[1:], pool), enclosure=len(supports))
    return caster.estimate(scene.camera, scene.resolution, scene.light.position, columns=columns)


def _texture_albedo(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Linear albedo at texture coordinates ``uv`` (repeat wrap, nearest texel, USD's t up)."""
    h, w = texture.shape[:2]
    s = uv[:, 0] - np.floor(uv[:, 0])
    t = uv[:, 1] - np.floor(uv[:, 1])
    col = np.minimum((s * w).astype(np.int64), w - 1)
    row = np.minimum(((1.0 - t) * h).astype(np.int64), h - 1)
    return SRGB_U8_TO_LINEAR[texture[row, col, :3]]


@dataclass(frozen=True)
class ExposureRule:
    """Generator 0.2.0's exposure rule (the spec's ``exposure_*`` fields).

    The canonical light's intensity is the largest that satisfies all three:

    - the ``percentile``-th percentile of canonical luminance is at most ``target`` (the main rule:
      it is reached unless one of the others binds);
    - at most ``clip_fraction`` of the pixels have a channel above 1: the ``100 (1 - clip_fraction)``-th
      percentile of the largest channel is at most ``clip_headroom`` (below 1: the coarse
      estimate's error, measured on VTK renders, stays inside it);
    - the median luminance is at most :data:`MEDIAN_HEADROOM` times ``median_max`` (a camera meters for mid-grey: a scene of
      light, evenly lit surfaces is not pushed to a bright median).
    """

    percentile: float = 99.0
    target: float = 0.8
    clip_fraction: float = 0.001
    median_max: float = 0.3
    #: The largest channel's limit at the clip percentile (:data:`CLIP_HEADROOM`; generator 0.4.0
    #: :data:`CLIP_HEADROOM_0_4_0`); not a spec field (fixed by the generator version).
    clip_headroom: float = CLIP_HEADROOM


#: What limited a scene's intensity (:func:`intensity_for_target`'s second result).
BINDING = ("percentile", "clip", "median", "fallback")


def intensity_for_target(radiance: np.ndarray, rule: ExposureRule, fallback: float) -> tuple[float, str]:
    """The light intensity that :class:`ExposureRule` ``rule`` gives the estimated canonical image.

    Parameters
    ----------
    radiance
        ``(N, 3)`` estimated canonical pixel values for unit intensity (misses and unlit rays 0;
        NaN and infinities are treated as 0).
    rule
        The exposure rule.
    fallback
        Intensity used when nothing is lit (every statistic 0: no exposure can be computed).

    Returns
    -------
    intensity, binding
        The intensity, rounded down to :data:`INTENSITY_STEPS_PER_STOP` steps per stop, and which
        constraint limited it (one of :data:`BINDING`).
    """
    rgb = np.nan_to_num(np.asarray(radiance, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0).reshape(-1, 3)
    if rgb.size == 0:
        return float(fallback), "fallback"
    y = rgb @ REC709_LUMINANCE
    limits = []
    level = _percentile(y, rule.percentile)
    if level > 0.0:
        limits.append((rule.target / level, "percentile"))
    top = _percentile(rgb.max(axis=1), 100.0 * (1.0 - rule.clip_fraction))
    if top > 0.0:
        limits.append((rule.clip_headroom / top, "clip"))
    median = _percentile(y, 50.0)
    if median > 0.0:
        limits.append((MEDIAN_HEADROOM * rule.median_max / median, "median"))
    if not limits:
        return float(fallback), "fallback"
    intensity, binding = min(limits)
    return _rounded_down(intensity), binding


def _rounded_down(intensity: float) -> float:
    """``intensity`` (> 0) rounded down to :data:`INTENSITY_STEPS_PER_STOP` steps per stop."""
    stops = math.floor(math.log2(intensity) * INTENSITY_STEPS_PER_STOP + 1e-6) / INTENSITY_STEPS_PER_STOP
    return float(2.0**stops)


def clip_limited_intensity(radiance: np.ndarray, rule: ExposureRule, intensity: float) -> float:
    """``intensity``, lowered where ``radiance`` (a finer estimate) shows that it breaks the clip constraint.

    Parameters
    ----------
    radiance
        ``(N, 3)`` estimated canonical pixel values for unit intensity (NaN and infinities count as 0).
    rule
        The exposure rule; only its clip constraint (``clip_fraction``, ``clip_headroom``) is used.
    intensity
        The intensity chosen on the coarse estimate (> 0).

    Returns
    -------
    float
        ``intensity`` itself when the ``100 (1 - clip_fraction)``-th percentile of the largest channel,
        times ``intensity``, is at most ``clip_headroom`` (or nothing is lit); else the intensity that puts
        it there, rounded down to :data:`INTENSITY_STEPS_PER_STOP` steps per stop (never above
        ``intensity``).
    """
    rgb = np.nan_to_num(np.asarray(radiance, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0).reshape(-1, 3)
    top = _percentile(rgb.max(axis=1), 100.0 * (1.0 - rule.clip_fraction)) if rgb.size else 0.0
    if not top > 0.0 or intensity * top <= rule.clip_headroom:
        return float(intensity)
    return min(float(intensity), _rounded_down(rule.clip_headroom / top))
