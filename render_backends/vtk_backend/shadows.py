"""Shadow-ray visibility of the SphereLight, per G-buffer pixel, with Embree.

VTK rasterises each pixel's world position (a float G-buffer); here every lit
pixel casts occlusion rays to points of the light and the visible fraction
multiplies the pixel.  A point light (radius 0) gets one ray per pixel, which is
exact up to the ray offset.  A sphere light of radius R is sampled on the disk
of radius R through its centre, perpendicular to the direction to the pixel
(the sphere's silhouette as the pixel sees it), with a fixed, deterministic
low-discrepancy pattern (Vogel spiral) that is spread over the ``s x s``
sub-pixels of supersampling, so the box filter averages ``s^2 * k`` light
samples per output pixel while each sub-pixel casts only ``k`` rays.

References
----------
Embree 4 ``rtcOccluded`` (through the embreex binding); H. Vogel (1979),
"A better way to construct the sunflower head" (the spiral disk pattern).
"""

from __future__ import annotations

import math

import numpy as np

#: Rays cast per Embree call (bounds the temporary memory: ~36 bytes a ray).
RAY_CHUNK: int = 1 << 22


def vogel_disk(n: int) -> np.ndarray:
    """``n`` points spread evenly over the unit disk (Vogel's spiral), (n, 2) float64.

    ``n = 1`` gives the centre.
    """
    if n <= 1:
        return np.zeros((1, 2))
    i = np.arange(n, dtype=np.float64)
    r = np.sqrt((i + 0.5) / n)
    phi = i * (math.pi * (3.0 - math.sqrt(5.0)))
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def subpixel_sample_offsets(supersampling: int, rays_per_subpixel: int) -> np.ndarray:
    """Disk offsets for each sub-pixel position of an ``s x s`` block.

    Returns
    -------
    numpy.ndarray
        (s, s, k, 2) float64 offsets in the unit disk; the ``s*s*k`` offsets of one
        block are the Vogel pattern of that size, interleaved so each sub-pixel's
        ``k`` samples are spread over the disk.
    """
    s, k = supersampling, rays_per_subpixel
    pattern = vogel_disk(s * s * k)
    # sample j of sub-pixel (a, b) takes pattern index (a*s + b) + s*s*j
    idx = np.arange(s * s)[:, None] + (s * s) * np.arange(k)[None, :]
    return pattern[idx].reshape(s, s, k, 2)


class OcclusionScene:
    """An Embree scene of all triangles of a render, for occlusion queries.

    Parameters
    ----------
    device
        An ``embreex.rtcore.EmbreeDevice`` kept for the backend's lifetime.
    triangles
        (T, 3, 3) float32 world-space triangles.
    """

    def __init__(self, device, triangles: np.ndarray):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self._scene = rtcore_scene.EmbreeScene(device)
        self._empty = triangles.shape[0] == 0
        if not self._empty:
            TriangleMesh(self._scene, np.ascontiguousarray(triangles, dtype=np.float32))

    def occluded(self, origins: np.ndarray, directions: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """Boolean (N,) array: is anything hit within ``distances`` along each unit direction."""
        n = origins.shape[0]
        if self._empty or n == 0:
            return np.zeros(n, dtype=bool)
        out = np.empty(n, dtype=bool)
        for start in range(0, n, RAY_CHUNK):
            sl = slice(start, min(n, start + RAY_CHUNK))
            res = self._scene.run(np.ascontiguousarray(origins[sl], dtype=np.float32),
                                  np.ascontiguousarray(directions[sl], dtype=np.float32),
                                  dists=np.ascontiguousarray(distances[sl], dtype=np.float32), query="OCCLUDED")
            out[sl] = np.asarray(res) != -1
        return out


def light_visibility(scene: OcclusionScene, positions: np.ndarray, subpixel_index: np.ndarray, light_center: np.ndarray,
                     light_radius: float, offsets: np.ndarray, ray_offset: float) -> np.ndarray:
    """Visible fraction of the light from each position.

    Parameters
    ----------
    scene
        The occluders.
    positions
        (N, 3) float32 world positions of the pixels to shade.
    subpixel_index
        (N,) int index ``a*s + b`` of each pixel's place in its supersampling block
        (selects its light samples).
    light_center
        (3,) float64 light position.
    light_radius
        Sphere radius; 0 gives one ray to the centre.
    offsets
        (s*s, k, 2) disk offsets from :func:`subpixel_sample_offsets` (reshaped).
    ray_offset
        Distance along the ray skipped at both ends (against self-intersection), scene units.

    Returns
    -------
    numpy.ndarray
        (N,) float32 in [0, 1].  Pixels at the light's centre (distance below
        ``2 * ray_offset``) count as visible.
    """
    n = positions.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.float32)
    p = positions.astype(np.float64)
    to_c = light_center[None, :] - p
    dist_c = np.linalg.norm(to_c, axis=1)
    safe = np.maximum(dist_c, 1e-300)
    w = to_c / safe[:, None]
    k = offsets.shape[1] if light_radius > 0 else 1
    acc = np.zeros(n, dtype=np.float32)
    if light_radius > 0:
        # orthonormal basis (u, v) perpendicular to w (branch-free, Duff et al. 2017)
        sign = np.where(w[:, 2] >= 0, 1.0, -1.0)
        a = -1.0 / (sign + w[:, 2])
        b = w[:, 0] * w[:, 1] * a
        u = np.stack([1.0 + sign * w[:, 0] ** 2 * a, sign * b, -sign * w[:, 0]], axis=1)
        v = np.stack([b, sign + w[:, 1] ** 2 * a, -w[:, 1]], axis=1)
    for j in range(k):
        if light_radius > 0:
            off = offsets[subpixel_index, j] * light_radius
            target = light_center[None, :] + u * off[:, 0:1] + v * off[:, 1:2]
            d = target - p
            dist = np.linalg.norm(d, axis=1)
            dirs = d / np.maximum(dist, 1e-300)[:, None]
        else:
            dist, dirs = dist_c, w
        origins = p + dirs * ray_offset
        tfar = dist - 2.0 * ray_offset
        hit = scene.occluded(origins, dirs, np.maximum(tfar, 0.0))
        hit &= tfar > 0
        acc += (~hit).astype(np.float32)
    return acc / np.float32(k)
