"""Shadow-ray visibility of the SphereLight, per sub-pixel of the rasterised image, with Embree.

VTK rasterises the lit image and its depth buffer; each lit sub-pixel's world
position is recovered from the depth (:class:`DepthUnprojector`), casts
occlusion rays towards the light, and the visible fraction multiplies it.

* Point light (radius 0): one ray to the centre per sub-pixel; exact up to the
  ray offset.
* Sphere light of radius R: the sphere seen from a point is a disk of radius R
  through its centre, perpendicular to the view direction (exact for R << d).
  Sampling is adaptive: every sub-pixel first casts one probe ray to one of
  ``PROBES`` = 4 points evenly spaced on the disk's rim, chosen by the parity of
  its (row, column), so each 3 x 3 sub-pixel neighbourhood probes all four.
  A sub-pixel whose neighbourhood probes all agree (all visible or all blocked)
  gets 1 or 0; the others (penumbra) cast ``k`` rays to a fixed Vogel-spiral
  pattern of ``s^2 k`` disk points (interleaved over the sub-pixels of an output
  pixel, so the box filter averages ``s^2 k`` samples) and get the visible
  fraction.  The probes can miss a partial occlusion that covers less than the
  rim gap between probes (a cap of at most 9 % of the disk) or a small occluder
  between the rim points, over a whole neighbourhood: such sub-pixels come out
  fully lit or fully dark.  Everything is deterministic (fixed patterns, no RNG).

With supersampling (s >= 2) a pre-pass works per output pixel: a pixel whose
``s x s`` sub-pixels all see geometry with eye distances within 2 % of each other
(one smooth surface) casts one ray (the centre ray, or one rim probe) from its
first sub-pixel; if its 3 x 3 neighbourhood of such pixels agrees, all its
sub-pixels take that value.  The other pixels (silhouettes, shadow edges,
penumbrae) go through the per-sub-pixel scheme above.  So a hard-shadow render
casts about one ray per output pixel plus s^2 at edges.  A shadow detail
narrower than about one output pixel on a smooth surface can be missed.

Rays are cast unnormalised (direction = target - origin, ``tfar`` a fraction
of it), which Embree allows, so no square roots per sample are needed.

References
----------
Embree 4 ``rtcOccluded`` (through the embreex binding); H. Vogel (1979),
"A better way to construct the sunflower head" (the spiral disk pattern);
T. Duff et al. (2017), "Building an orthonormal basis, revisited", JCGT 6(1).
"""

from __future__ import annotations

import math
import threading

import numpy as np

#: Rays cast per Embree call (bounds the temporary memory: about 40 bytes a ray).
RAY_CHUNK: int = 1 << 21

#: Rim probes that decide whether a sub-pixel is in a penumbra.
PROBES: int = 4

#: With supersampling, an output pixel whose sub-pixels' eye distances differ by at most this
#: fraction is one smooth surface: it casts one ray (probe) for all its sub-pixels when its 3 x 3
#: neighbourhood of output pixels agrees.
SMOOTH_DEPTH_FRACTION: float = 0.02

#: Output pixels per band of the supersampled pre-pass: its per-pixel temporaries (positions, ray
#: frames, directions) then stay in the CPU caches instead of streaming through memory (measured:
#: bench/bench_vtk.py --baseline; the values do not depend on it).
PREPASS_BAND_PIXELS: int = 1 << 15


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
    """Disk offsets of the refinement samples of each sub-pixel place of an ``s x s`` block.

    Returns
    -------
    numpy.ndarray
        (s*s, k, 2) float64 unit-disk offsets; the ``s*s*k`` offsets of one block are
        the Vogel pattern of that size, sample ``j`` of sub-pixel ``i`` being pattern
        point ``i + s*s*j`` (so each sub-pixel's samples spread over the disk).
    """
    s2, k = supersampling * supersampling, rays_per_subpixel
    pattern = vogel_disk(s2 * k)
    idx = np.arange(s2)[:, None] + s2 * np.arange(k)[None, :]
    return pattern[idx]


def probe_angle_offsets() -> np.ndarray:
    """The ``PROBES`` rim points (unit circle), (PROBES, 2) float64; sub-pixel ``(Y, X)`` probes
    point ``(Y % 2) * 2 + X % 2`` (for ``PROBES = 4``), so every 3 x 3 neighbourhood probes all four."""
    angle = (np.arange(PROBES) + 0.5) * (2.0 * math.pi / PROBES)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1)


def _min_max_3x3(a: np.ndarray, fn) -> np.ndarray:
    """3 x 3 running ``fn`` (np.minimum / np.maximum) of a 2-D array, the outside ignored; in place.

    Separable (rows, then columns): 4 passes instead of 8, exactly the same values
    (minimum and maximum are exact)."""
    for axis in (1, 0):
        src = a.copy()
        lo = [slice(None)] * 2
        hi = [slice(None)] * 2
        lo[axis], hi[axis] = slice(1, None), slice(None, -1)
        fn(a[tuple(lo)], src[tuple(hi)], out=a[tuple(lo)])  # the neighbour before
        fn(a[tuple(hi)], src[tuple(lo)], out=a[tuple(hi)])  # the neighbour after
    return a


def _neighbourhood_uniform(grid: np.ndarray) -> np.ndarray:
    """(H, W) bool: all finite values in each 3 x 3 neighbourhood are equal (NaN = no value)."""
    empty = np.isnan(grid)
    lo = np.array(grid, dtype=np.float32)
    hi = lo.copy()
    lo[empty] = np.inf
    hi[empty] = -np.inf
    return _min_max_3x3(lo, np.minimum) == _min_max_3x3(hi, np.maximum)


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

    def occluded(self, origins: np.ndarray, directions: np.ndarray, tfar: np.ndarray) -> np.ndarray:
        """Boolean (N,): is anything hit for ``t`` in (0, tfar] along ``origin + t * direction``.

        Directions need not be unit vectors (``tfar`` is in units of their length).
        """
        n = origins.shape[0]
        if self._empty or n == 0:
            return np.zeros(n, dtype=bool)
        res = self._scene.run(np.ascontiguousarray(origins, dtype=np.float32),
                              np.ascontiguousarray(directions, dtype=np.float32),
                              dists=np.ascontiguousarray(tfar, dtype=np.float32), query="OCCLUDED")
        return np.asarray(res) != -1


def _cast(scene: OcclusionScene, p: np.ndarray, u: np.ndarray | None, v: np.ndarray | None, c: np.ndarray,
          offsets: np.ndarray, scale: np.ndarray, tfar: np.ndarray) -> np.ndarray:
    """Number of visible rays (N,) from points ``p`` to ``c + u*ox + v*oy`` for each (ox, oy) in ``offsets``.

    ``p``, ``u``, ``v`` are (3, N) float32, component by component (long inner loops; the rays
    are assembled (N, 3) for Embree); ``ox``/``oy`` are scalars or (N,) float32 arrays.  ``u``/``v``
    None: the rays go to ``c``.  Origins are moved ``scale`` of the ray along it.  Per value the
    arithmetic is ``d = u*ox + v*oy + c - p`` and ``origin = d*scale + p`` in float32, in that order.
    """
    n = p.shape[1]
    visible = np.zeros(n, dtype=np.int32)
    for start in range(0, n, RAY_CHUNK):
        sl = slice(start, min(n, start + RAY_CHUNK))
        origins = np.empty((sl.stop - sl.start, 3), dtype=np.float32)
        dirs = np.empty_like(origins)
        for ox, oy in offsets:
            if u is not None:
                ox = ox[sl] if np.ndim(ox) else np.float32(ox)
                oy = oy[sl] if np.ndim(oy) else np.float32(oy)
            _rays(p[:, sl], None if u is None else u[:, sl], None if v is None else v[:, sl], c, ox, oy, scale[sl],
                  origins, dirs)
            visible[sl] += ~scene.occluded(origins, dirs, tfar[sl])
    return visible


def _rays(p: np.ndarray, u: np.ndarray | None, v: np.ndarray | None, c: np.ndarray, ox, oy, scale: np.ndarray,
          origins: np.ndarray, dirs: np.ndarray) -> None:
    """Fill ``dirs`` (..., 3) with ``u*ox + v*oy + c - p`` (``c - p`` when ``u`` is None) and ``origins``
    (..., 3) with ``dirs*scale + p``, float32 in that order, from component-major (3, ...) ``p``, ``u``, ``v``."""
    for k in range(3):
        pk = p[k]
        if u is None:
            d = c[k] - pk  # a point light: the offsets do not matter
        else:
            d = u[k] * ox
            d += v[k] * oy
            d += c[k]
            d -= pk
        dirs[..., k] = d
        d *= scale
        d += pk
        origins[..., k] = d


class DepthUnprojector:
    """World positions of pixel centres from a perspective camera's [0, 1] depth buffer.

    Built from the camera's world-to-NDC matrix ``world_to_ndc`` (OpenGL convention, z in
    [-1, 1]) and the image size.  The eye-space distance ``d = B / (z_ndc + A)`` is computed
    in float64 (it cancels near the far plane); the ray ``eye + d * D(x, y)``, with ``D``
    the direction of unit forward component through the pixel centre, in float32.
    """

    def __init__(self, world_to_ndc: np.ndarray, projection: np.ndarray, width: int, height: int):
        m_inv = np.linalg.inv(np.asarray(world_to_ndc, dtype=np.float64))
        self.a = float(projection[2, 2])
        self.b = float(projection[2, 3])

        def unproject(nx, ny, nz):
            v = m_inv @ np.array([nx, ny, nz, 1.0])
            return v[:3] / v[3]

        near = unproject(0.0, 0.0, -1.0)
        far = unproject(0.0, 0.0, 1.0)
        # eye: where the rays through (0,0) and (1,0) meet = the point the near/far points recede from
        dn, df = self.b / (-1.0 + self.a), self.b / (1.0 + self.a)
        axis = (far - near) / (df - dn)
        self.eye = near - dn * axis
        # D at NDC (nx, ny) = (unproject(nx, ny, -1) - eye) / dn, linear in nx, ny
        d0 = (near - self.eye) / dn
        dx = (unproject(1.0, 0.0, -1.0) - self.eye) / dn - d0
        dy = (unproject(0.0, 1.0, -1.0) - self.eye) / dn - d0
        nx = (np.arange(width) + 0.5) * (2.0 / width) - 1.0
        ny = 1.0 - (np.arange(height) + 0.5) * (2.0 / height)
        self.col_term = (nx[:, None] * dx[None, :]).astype(np.float32)
        self.row_term = (d0[None, :] + ny[:, None] * dy[None, :]).astype(np.float32)
        self.eye32 = self.eye.astype(np.float32)
        # the same float32 values, component-major, for (3, N) points
        self.col_term_t = np.ascontiguousarray(self.col_term.T)
        self.row_term_t = np.ascontiguousarray(self.row_term.T)

    def eye_distance(self, depth: np.ndarray) -> np.ndarray:
        """Distance along the viewing axis for every pixel of ``depth`` (float64, ``far`` for the background)."""
        return self.b / (depth.astype(np.float64) * 2.0 - 1.0 + self.a)

    def block_eye_range(self, z_lo: np.ndarray, z_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest and farthest eye distance of blocks whose smallest / largest depths are ``z_lo`` / ``z_hi``.

        :meth:`eye_distance` is monotonic in the depth (the denominator ``2 z - 1 + A`` keeps
        one sign for z in [0, 1] and every step rounds monotonically), increasing when
        ``B / (2 z - 1 + A)`` grows with z, so the extremes of the distances over a block are
        the distances of its extreme depths, bit for bit.
        """
        a = self.eye_distance(z_lo)
        b = self.eye_distance(z_hi)
        return (a, b) if self._increasing else (b, a)

    @property
    def _increasing(self) -> bool:
        """Whether the eye distance grows with the depth (for this projection: yes, A < -1, B < 0)."""
        return bool(self.eye_distance(np.array([0.0], dtype=np.float32))[0] <= self.eye_distance(np.array([1.0], dtype=np.float32))[0])

    def __call__(self, depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(N, 3) float32 world positions of pixels ``(rows, cols)`` (row 0 = top) of ``depth``."""
        return np.ascontiguousarray(self.points(depth[rows, cols], rows, cols).T)

    def points(self, z: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """(3, N) float32 world positions (component-major) of pixels ``(rows, cols)`` whose depths
        ``z`` (N,) are already gathered: ``(row_term + col_term) * d + eye`` in float32."""
        p = self.row_term_t[:, rows]
        p += self.col_term_t[:, cols]
        return self._along_rays(p, z)

    def grid_points(self, z: np.ndarray, rows: slice, cols: slice) -> np.ndarray:
        """(3, R, C) float32 world positions of the pixel grid ``rows x cols`` (slices of the image's
        rows and columns) whose depths are the (R, C) ``z``; the same arithmetic as :meth:`points`."""
        return self._along_rays(self.row_term_t[:, rows, None] + self.col_term_t[:, None, cols], z)

    def _along_rays(self, p: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``p * d + eye`` in place for the ray terms ``p`` (3, ...) and depths ``z`` (...): ``d`` the eye
        distance (float64, then float32)."""
        nz = z.astype(np.float64) * 2.0 - 1.0
        dist = (self.b / (nz + self.a)).astype(np.float32)
        p *= dist
        p += self.eye32.reshape((3,) + (1,) * (p.ndim - 1))
        return p


def light_visibility(scene: OcclusionScene, depth: np.ndarray, unproject: DepthUnprojector, shade: np.ndarray,
                     supersampling: int, light_center: np.ndarray, light_radius: float, rays_per_subpixel: int,
                     ray_offset: float) -> np.ndarray:
    """Visible fraction of the light for every sub-pixel of a supersampled render.

    Parameters
    ----------
    scene
        The occluders.
    depth
        (sh, sw) float32 depth buffer in [0, 1] (row 0 = top); only ``shade`` pixels are read.
    unproject
        Maps depth to world positions (:class:`DepthUnprojector`).
    shade
        (sh, sw) bool: pixels that see geometry facing the light (the others keep 1).
    supersampling
        ``s``; ``sh`` and ``sw`` are multiples of it.
    light_center
        (3,) light position.
    light_radius
        Sphere radius (scene units); 0 = point light.
    rays_per_subpixel
        ``k``: refinement rays per sub-pixel in a penumbra.
    ray_offset
        Length skipped at both ends of each ray against self-intersection (scene units).

    Returns
    -------
    numpy.ndarray
        (sh, sw) float32 in [0, 1].  Points closer to the light centre than
        ``2 * ray_offset`` count as visible.
    """
    s = supersampling
    c = np.asarray(light_center, dtype=np.float32)
    r = np.float32(light_radius)
    if s == 1:
        return _subpixel_visibility(scene, depth, unproject, shade, s, c, r, rays_per_subpixel, ray_offset)
    # block pre-pass: one ray per output pixel where the pixel is one smooth surface, in bands of
    # output rows (every step is per pixel, so the bands give the values of one whole-image pass)
    sh, sw = shade.shape
    h, w = sh // s, sw // s
    grid = np.full((h, w), np.nan, dtype=np.float32)
    candidate = np.empty((h, w), dtype=bool)
    rim = probe_angle_offsets().astype(np.float32) if r > 0 else None
    band = max(1, PREPASS_BAND_PIXELS // max(1, w))
    for y0 in range(0, h, band):
        y1 = min(h, y0 + band)
        band_depth = depth[y0 * s:y1 * s]
        cand = _smooth_blocks(band_depth, shade[y0 * s:y1 * s], s, unproject)
        candidate[y0:y1] = cand
        if cand.any():  # (the mask's row-major order is np.nonzero's)
            grid[y0:y1][cand] = _prepass_fraction(scene, band_depth[0::s, 0::s], cand, y0, s, unproject, c, r, rim,
                                                  ray_offset)
    coherent = candidate & _neighbourhood_uniform(grid)
    # Coherent blocks take their pre-pass value s x s times; the shaded sub-pixels of the other blocks
    # (silhouettes, shadow edges, penumbrae) are traced one by one, the rest of those blocks keeps 1.
    by, bx = np.nonzero(~coherent)
    corner = (np.arange(s)[:, None] * sw + np.arange(s)[None, :]).reshape(-1)
    flat = ((by * (s * sw) + bx * s)[:, None] + corner[None, :]).reshape(-1)
    flat.sort()  # ascending, as np.flatnonzero of the sub-pixel mask
    flat = flat[np.ravel(shade)[flat]]
    vis = np.empty((h, s, w, s), dtype=np.float32)
    vis[...] = np.where(coherent, grid, np.float32(1.0))[:, None, :, None]
    vis = vis.reshape(-1)
    if flat.size:
        vis[flat] = _refine_subpixels(scene, depth, unproject, flat, (sh, sw), s, c, r, rays_per_subpixel, ray_offset)
    return vis.reshape(sh, sw)


def _smooth_blocks(depth: np.ndarray, shade: np.ndarray, s: int, unproject: DepthUnprojector) -> np.ndarray:
    """(h, w) bool: output pixels whose ``s x s`` sub-pixels are all shaded and see one smooth surface.

    ``depth`` and ``shade`` are (h*s, w*s) (a band of whole output rows).  The eye distance is a
    monotonic function of the depth (computed value by value, rounding keeps it monotonic), so a
    block's nearest / farthest distance is that of its smallest / largest depth: the float32
    depths are reduced and only one value per output pixel is converted.
    """
    z_lo, z_hi = depth[0::s, 0::s].copy(), depth[0::s, 0::s].copy()
    full = shade[0::s, 0::s].copy()
    for a in range(s):
        for b in range(s):
            if a or b:
                np.minimum(z_lo, depth[a::s, b::s], out=z_lo)
                np.maximum(z_hi, depth[a::s, b::s], out=z_hi)
                full &= shade[a::s, b::s]
    d_lo, d_hi = unproject.block_eye_range(z_lo, z_hi)
    return full & (d_hi - d_lo <= SMOOTH_DEPTH_FRACTION * d_lo)


def _prepass_fraction(scene: OcclusionScene, z: np.ndarray, cand: np.ndarray, y0: int, s: int,
                      unproject: DepthUnprojector, c: np.ndarray, r: np.float32, rim: np.ndarray | None,
                      ray_offset: float) -> np.ndarray:
    """(N,) float32 pre-pass value (0 or 1) of the ``cand`` output pixels of the band of output rows
    starting at ``y0``: one ray from each one's first sub-pixel (depth ``z``, (R, W)), to the light's
    centre (``r`` = 0) or to the rim probe of the pixel's parity (``(row % 2) * 2 + col % 2``).

    Positions, frames and rays are computed for the whole band grid (long inner loops, no
    gathers; the arithmetic of each value is that of :meth:`DepthUnprojector.points`,
    :func:`_ray_frame` and :func:`_rays`), then only the ``cand`` rays (row-major) go to Embree.
    """
    rows, w = cand.shape
    with np.errstate(all="ignore"):  # pixels outside cand (e.g. the background) are computed and dropped
        p = unproject.grid_points(z, slice(y0 * s, (y0 + rows) * s, s), slice(0, w * s, s))
        frame = _ray_frame(p, c, r, ray_offset)
        ox = oy = None
        if r > 0:  # the rim probe of each pixel: a 2 x 2 pattern of the row and column parities
            reps = (rows + 2) // 2, (w + 1) // 2
            ox = np.tile(rim[:, 0].reshape(2, 2), reps)[y0 % 2:y0 % 2 + rows, :w]
            oy = np.tile(rim[:, 1].reshape(2, 2), reps)[y0 % 2:y0 % 2 + rows, :w]
        origins = np.empty((rows, w, 3), dtype=np.float32)
        dirs = np.empty_like(origins)
        _rays(p, frame.u, frame.v, c, ox, oy, frame.scale, origins, dirs)
    frac = (~scene.occluded(_vectors_where(origins, cand), _vectors_where(dirs, cand), frame.tfar[cand])).astype(np.float32)
    frac[frame.near[cand]] = 1.0
    return frac


def _vectors_where(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """``a[mask]`` for a C-contiguous (..., 3) float32 ``a``: the (N, 3) vectors where ``mask`` is true,
    row-major, the same bytes; the vectors are moved as 12-byte items (numpy's boolean indexing of
    3-value rows is about 15x slower)."""
    items = np.ascontiguousarray(a, dtype=np.float32).view(np.dtype((np.void, 12))).reshape(mask.shape)
    return items[mask].view(np.float32).reshape(-1, 3)


class _RayFrame:
    """Per-point ray set-up: origin shift ``scale`` (fraction of the ray), ``tfar``, ``near`` (too close
    to the light: counts as visible) and the disk axes ``u``, ``v`` (scaled by the radius; None for a point)."""

    __slots__ = ("scale", "tfar", "near", "u", "v")


def _ray_frame(p: np.ndarray, c: np.ndarray, r: np.float32, ray_offset: float) -> _RayFrame:
    """The :class:`_RayFrame` of (3, ...) float32 points ``p`` towards a light at ``c`` of radius ``r``.

    The distance is ``sqrt((x*x + y*y) + z*z)`` in float32 (the order of a 3-term float32 dot
    product, ``einsum("ij,ij->i")`` of (N, 3) points, as first written)."""
    f = _RayFrame()
    to_c = c.reshape((3,) + (1,) * (p.ndim - 1)) - p
    x, y, z = to_c
    sq = x * x
    sq += y * y
    sq += z * z
    dist = np.sqrt(sq)
    inv = np.float32(1.0) / np.maximum(dist, np.float32(1e-30))
    f.scale = np.float32(ray_offset) * inv
    tfar = np.float32(1.0) - np.float32(2.0) * f.scale
    f.near = tfar <= 0
    f.tfar = np.maximum(tfar, np.float32(0.0))
    f.u = f.v = None
    if r > 0:
        # orthonormal basis perpendicular to the direction to the light (Duff et al. 2017)
        w0, w1, w2 = to_c * inv
        sign = np.where(w2 >= 0, np.float32(1.0), np.float32(-1.0))
        aa = np.float32(-1.0) / (sign + w2)
        bb = w0 * w1 * aa
        u = np.empty_like(p)
        u[0] = (1.0 + sign * w0 ** 2 * aa) * r
        u[1] = sign * bb * r
        u[2] = -sign * w0 * r
        v = np.empty_like(p)
        v[0] = bb * r
        v[1] = (sign + w1 ** 2 * aa) * r
        v[2] = -w1 * r
        f.u, f.v = u, v
    return f


def _uniform_at(grid: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """:func:`_neighbourhood_uniform` of ``grid`` at the pixels ``(rows, cols)`` only, (N,) bool.

    The same test (every finite value of the 3 x 3 neighbourhood equal; outside the image and
    NaN ignored) from 9 gathers per pixel: cheaper than the whole grid when few pixels ask."""
    h, w = grid.shape
    lo = np.full(rows.shape, np.inf, dtype=np.float32)
    hi = np.full(rows.shape, -np.inf, dtype=np.float32)
    for dy in (-1, 0, 1):
        r = rows + dy
        r_ok = (r >= 0) & (r < h)
        np.clip(r, 0, h - 1, out=r)
        for dx in (-1, 0, 1):
            c = cols + dx
            ok = r_ok & (c >= 0) & (c < w)
            np.clip(c, 0, w - 1, out=c)
            v = grid[r, c]
            ok &= ~np.isnan(v)
            np.minimum(lo, np.where(ok, v, np.float32(np.inf)), out=lo)
            np.maximum(hi, np.where(ok, v, np.float32(-np.inf)), out=hi)
    return lo == hi


#: Below this fraction of sub-pixels asking, the 3 x 3 agreement test gathers at those sub-pixels
#: (:func:`_uniform_at`) instead of filtering the whole grid (the same booleans either way).
SPARSE_UNIFORM_FRACTION: float = 0.125


def _subpixel_visibility(scene: OcclusionScene, depth: np.ndarray, unproject: DepthUnprojector, shade: np.ndarray,
                         s: int, c: np.ndarray, r: np.float32, rays_per_subpixel: int, ray_offset: float) -> np.ndarray:
    """Per-sub-pixel visibility of the ``shade`` sub-pixels (the others get 1), (sh, sw) float32."""
    sh, sw = shade.shape
    vis = np.ones(sh * sw, dtype=np.float32)
    flat = np.flatnonzero(shade)
    if flat.size:
        vis[flat] = _refine_subpixels(scene, depth, unproject, flat, (sh, sw), s, c, r, rays_per_subpixel, ray_offset)
    return vis.reshape(sh, sw)


#: Largest image (sub-pixels) whose all-NaN probe grid is kept between renders (:func:`_nan_grid`).
KEPT_PROBE_GRID: int = 1 << 23

_PROBE_GRIDS: list[np.ndarray] = []

#: Held while the kept probe grid is in use (a second, concurrent user gets a fresh grid).
_PROBE_GRID_LOCK = threading.Lock()


def _nan_grid(n: int, keep: bool = True) -> np.ndarray:
    """An all-NaN float32 array of ``n`` values, kept between calls up to :data:`KEPT_PROBE_GRID` values
    (``keep`` False: a fresh one).  The user of the kept one holds :data:`_PROBE_GRID_LOCK` and sets
    every value it writes back to NaN."""
    if n > KEPT_PROBE_GRID or not keep:
        return np.full(n, np.nan, dtype=np.float32)
    if not _PROBE_GRIDS or _PROBE_GRIDS[0].size < n:
        _PROBE_GRIDS[:] = [np.full(n, np.nan, dtype=np.float32)]
    return _PROBE_GRIDS[0][:n]


def _refine_subpixels(scene: OcclusionScene, depth: np.ndarray, unproject: DepthUnprojector, flat: np.ndarray,
                      shape: tuple[int, int], s: int, c: np.ndarray, r: np.float32, rays_per_subpixel: int,
                      ray_offset: float) -> np.ndarray:
    """Visibility (N,) float32 of the sub-pixels at the ascending flat indices ``flat`` of a (sh, sw) image.

    Works class by class of sub-pixel place ``(a, b)`` in row-major order, as the rays have always
    been cast: a probe (or the single ray of a point light) each; then the sub-pixels whose 3 x 3
    neighbourhood of probes (among ``flat``) disagrees cast ``k`` refinement rays.
    """
    sh, sw = shape
    values = np.empty(flat.size, dtype=np.float32)
    if s > 1:
        yy, xx = np.divmod(flat, sw)
        place = (yy % s) * s + xx % s
        del yy, xx
    rim = probe_angle_offsets().astype(np.float32)
    refine = subpixel_sample_offsets(s, max(1, int(rays_per_subpixel)))
    kept = _PROBE_GRID_LOCK.acquire(blocking=False)
    probe_grid = _nan_grid(sh * sw, keep=kept)
    classes = []
    try:
        # pass 1: per sub-pixel place (a, b): one probe (or the single ray of a point light)
        for a in range(s):
            for b in range(s):
                pos = np.flatnonzero(place == a * s + b) if s > 1 else slice(None)
                sel = flat[pos]  # row-major: the order of np.nonzero per place
                if sel.size == 0:
                    continue
                ys, xs = np.divmod(sel, sw)
                p = unproject.points(depth[ys, xs], ys, xs)
                f = _ray_frame(p, c, r, ray_offset)
                if r <= 0:
                    frac = _cast(scene, p, None, None, c, [(0.0, 0.0)], f.scale, f.tfar).astype(np.float32)
                    frac[f.near] = 1.0
                    values[pos] = frac
                    continue
                q = (ys % 2) * 2 + xs % 2
                frac = _cast(scene, p, f.u, f.v, c, [(rim[q, 0], rim[q, 1])], f.scale, f.tfar).astype(np.float32)
                probe_grid[sel] = frac
                classes.append((a, b, pos, ys, xs, p, f, frac))
        if r <= 0:
            return values
        # a sub-pixel is uniform when every probe in its 3 x 3 sub-pixel neighbourhood agrees
        grid = probe_grid.reshape(sh, sw)
        dense = flat.size > SPARSE_UNIFORM_FRACTION * (sh * sw)
        uniform_grid = _neighbourhood_uniform(grid) if dense else None
        # pass 2: refine the sub-pixels near a probe disagreement (penumbra)
        for a, b, pos, ys, xs, p, f, frac in classes:
            uniform = uniform_grid[ys, xs] if dense else _uniform_at(grid, ys, xs)
            rest = np.nonzero(~uniform)[0]
            if rest.size:
                visible = _cast(scene, p[:, rest], f.u[:, rest], f.v[:, rest], c, refine[a * s + b], f.scale[rest],
                                f.tfar[rest])
                frac[rest] = visible.astype(np.float32) / np.float32(refine.shape[1])
            frac[f.near] = 1.0
            values[pos] = frac
        return values
    finally:
        if kept:
            probe_grid[flat] = np.nan  # all NaN again for the next call
            _PROBE_GRID_LOCK.release()
