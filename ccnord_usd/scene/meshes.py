"""Procedural triangle meshes for the two CC-NORD setups (close-up shootings and indoor scenes).

Every mesh is returned as :class:`MeshData`: object-local metres, Z up, resting on ``z = 0``
and centred at ``x = y = 0`` (centre of the xy bounding box), triangles wound counter-clockwise
seen from outside, with faceVarying normals and UVs ready for a USD ``Mesh``.

Geometry is built in float64 (with :mod:`trimesh` primitives where they exist, otherwise
here) and stored as float32.  Normals are "auto-smoothed": each face corner averages the
area-weighted normals of the faces around its vertex whose normal is within
:data:`SMOOTH_ANGLE_DEG` of its own face's normal, so curved parts are smooth and edges
(box corners, cylinder caps, star points) stay flat.  Because the face itself is always part of
its own average and every other member is within the angle, each corner normal makes an angle
below :data:`SMOOTH_ANGLE_DEG` with its face's geometric normal (consistent with the winding).

UVs: box projection for box-like parts, cylindrical for parts of revolution, spherical for
spheres; one UV unit spans ``clip(object size, 0.05 m, 0.5 m)``, i.e. one texture tile per
close-up object and one per 0.5 m on furniture.  Around an axis the texture repeats an integer
number of times, so a tileable texture has no seam.

Kinds: :data:`CLOSEUP_KINDS` (5-30 cm: primitives, a superellipsoid, lathe-revolved vase and
bowl, extruded star and polygon prisms, a twisted box, a trefoil tube) and :data:`INDOOR_KINDS`
(0.3-2.2 m: table, chair, stool, cabinet, shelf, sofa, floor lamp and big primitives).
Furniture is built from separate closed parts (legs reach a little into the top they carry, so
no faces are coplanar); its front (cabinet doors, open shelf side, sofa seat) faces +Y.

Randomness: only the ``numpy.random.Generator`` passed in; the same generator state gives
bit-identical arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh

from ccnord_usd import fixed_order
__all__ = [
    "MeshData",
    "CLOSEUP_KINDS",
    "INDOOR_KINDS",
    "MESH_KINDS",
    "SMOOTH_ANGLE_DEG",
    "make_mesh",
    "make_surface",
    "make_room_shell",
    "make_cyclorama",
    "faceted_normals",
]

#: Largest angle (degrees) between the normals of two faces that are shaded smoothly together.
SMOOTH_ANGLE_DEG = 40.0

#: Corner pairs processed at once by :func:`faceted_normals` (bounds its memory, not its result).
_PAIR_CHUNK = 1 << 21

#: One UV unit spans the object's largest extent, clipped to this range (metres).
UV_TILE_MIN_M = 0.05
UV_TILE_MAX_M = 0.5


@dataclass(frozen=True, eq=False)
class MeshData:
    """A triangle mesh ready for a USD ``Mesh`` prim (faceVarying normals and UVs).

    The arrays are made read-only (a pooled mesh is shared by many scenes); instances compare
    and hash by identity (compare arrays explicitly).

    Attributes
    ----------
    kind
        The generator kind, e.g. ``"box"``, ``"table"``, ``"floor"`` or ``"user:<file name>"``.
    points
        ``(N, 3)`` float32 object-local positions in metres, Z up.
    face_vertex_indices
        ``(3*M,)`` int32 indices into ``points``; triangles counter-clockwise seen from outside.
    normals
        ``(3*M, 3)`` float32 unit normals, one per face corner (USD ``faceVarying``).
    st
        ``(3*M, 2)`` float32 texture coordinates, one per face corner (USD ``faceVarying``).
    """

    kind: str
    points: np.ndarray
    face_vertex_indices: np.ndarray
    normals: np.ndarray
    st: np.ndarray

    def __post_init__(self) -> None:
        for name in ("points", "face_vertex_indices", "normals", "st"):
            array = getattr(self, name)
            if array.flags.writeable:  # keep a private read-only copy
                array = np.array(array, copy=True)
                array.flags.writeable = False
                object.__setattr__(self, name, array)

    @property
    def triangle_count(self) -> int:
        """Number of triangles ``M``."""
        return int(self.face_vertex_indices.shape[0] // 3)

    @property
    def footprint_radius(self) -> float:
        """Largest xy distance of a point from the local origin (metres)."""
        if self.points.shape[0] == 0:
            return 0.0
        xy = self.points[:, :2].astype(np.float64)
        return float(np.sqrt(np.max(np.sum(xy * xy, axis=1))))

    @property
    def height(self) -> float:
        """Largest z of a point (metres); the mesh rests on ``z = 0``."""
        return float(np.max(self.points[:, 2])) if self.points.shape[0] else 0.0

    @property
    def bounds(self) -> np.ndarray:
        """``(2, 3)`` float64 axis-aligned bounding box (min row, max row)."""
        p = self.points.astype(np.float64)
        return np.stack([p.min(axis=0), p.max(axis=0)])

    @property
    def faces(self) -> np.ndarray:
        """``(M, 3)`` int32 view of ``face_vertex_indices``."""
        return self.face_vertex_indices.reshape(-1, 3)

    def to_trimesh(self) -> trimesh.Trimesh:
        """The geometry as a :class:`trimesh.Trimesh` (no vertex merging, no processing)."""
        return trimesh.Trimesh(
            vertices=self.points.astype(np.float64), faces=self.faces.astype(np.int64), process=False
        )


# --------------------------------------------------------------------------------------------
# Normals and UVs
# --------------------------------------------------------------------------------------------


def _weld(points: np.ndarray, faces: np.ndarray, tolerance: float) -> np.ndarray:
    """Faces re-indexed so corners at the same position (within ``tolerance``) share an index."""
    if points.shape[0] == 0:
        return faces
    scale = max(float(tolerance), 1e-12)
    keys = np.round(points / scale).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    return inverse.reshape(-1)[faces]


def faceted_normals(
    points: np.ndarray, faces: np.ndarray, angle_deg: float = SMOOTH_ANGLE_DEG
) -> np.ndarray:
    """Auto-smoothed faceVarying normals of a triangle mesh.

    Parameters
    ----------
    points
        ``(N, 3)`` float64 positions.
    faces
        ``(M, 3)`` integer indices; faces must have non-zero area (drop degenerate ones first).
    angle_deg
        Faces around a vertex whose normals differ by less than this angle from a corner's face
        normal are averaged (area-weighted) into the corner's normal.

    Returns
    -------
    numpy.ndarray
        ``(3*M, 3)`` float64 unit normals, corner ``3*f + k`` belonging to ``faces[f, k]``.
        Vertices are welded by position first, so UV seams do not split the smoothing.
    """
    faces = np.asarray(faces, dtype=np.int64)
    m = faces.shape[0]
    if m == 0:
        return np.zeros((0, 3), dtype=np.float64)
    extent = float(np.max(np.ptp(points, axis=0))) if points.shape[0] else 1.0
    welded = _weld(points, faces, extent * 1e-9)
    tri = points[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(cross, axis=1)
    unit = cross / np.maximum(length, 1e-300)[:, None]

    corner_vertex = welded.reshape(-1)
    corner_face = np.repeat(np.arange(m), 3)
    n_corners = corner_vertex.shape[0]
    order = np.argsort(corner_vertex, kind="stable")
    counts = np.bincount(corner_vertex)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    valence = counts[corner_vertex]
    cos_limit = np.cos(np.deg2rad(angle_deg))
    summed = np.zeros((n_corners, 3), dtype=np.float64)
    # every (corner, other corner at the same vertex) pair, in chunks of corners that bound the
    # pair count (a vertex of valence v costs v**2 pairs: fans in user meshes can be large)
    pair_ends = np.cumsum(valence)
    budget = _PAIR_CHUNK
    lo = 0
    while lo < n_corners:
        done = int(pair_ends[lo - 1]) if lo else 0
        hi = max(lo + 1, int(np.searchsorted(pair_ends, done + budget, side="right")))
        hi = min(hi, n_corners)
        chunk = np.arange(lo, hi)
        val = valence[chunk]
        pair_corner = np.repeat(chunk, val)
        first = np.repeat(np.cumsum(val) - val, val)
        offset = np.arange(pair_corner.shape[0]) - first
        pair_other = order[starts[corner_vertex[pair_corner]] + offset]
        face_a = corner_face[pair_corner]
        face_b = corner_face[pair_other]
        keep = np.einsum("ij,ij->i", unit[face_a], unit[face_b]) >= cos_limit
        keep |= face_a == face_b
        sel = pair_corner[keep] - lo
        contrib = cross[face_b[keep]]  # area-weighted (|cross| = 2 * area)
        for k in range(3):
            summed[lo:hi, k] = np.bincount(sel, weights=contrib[:, k], minlength=hi - lo)
        lo = hi
    norm = np.linalg.norm(summed, axis=1)
    fallback = norm < 1e-300
    summed[fallback] = unit[corner_face[fallback]]
    norm[fallback] = 1.0
    return summed / norm[:, None]


def _uv_tile_m(points: np.ndarray) -> float:
    extent = float(np.max(np.ptp(points, axis=0))) if points.shape[0] else 1.0
    return float(np.clip(extent, UV_TILE_MIN_M, UV_TILE_MAX_M))


def _box_uv(corners: np.ndarray, face_normals: np.ndarray, tile_m: float) -> np.ndarray:
    """Box projection: each face uses the two axes orthogonal to its dominant normal axis."""
    axis = np.argmax(np.abs(face_normals), axis=1)
    sign = np.where(face_normals[np.arange(face_normals.shape[0]), axis] >= 0.0, 1.0, -1.0)
    axis_c = np.repeat(axis, 3)
    sign_c = np.repeat(sign, 3)
    x, y, z = corners[:, 0], corners[:, 1], corners[:, 2]
    u = np.select([axis_c == 0, axis_c == 1], [sign_c * y, -sign_c * x], default=sign_c * x)
    v = np.select([axis_c == 0, axis_c == 1], [z, z], default=y)
    return np.stack([u, v], axis=1) / tile_m


def _fix_seam(u: np.ndarray, period: float) -> np.ndarray:
    """Unwrap per triangle: corners more than half a period from the triangle's max get +period."""
    tri = u.reshape(-1, 3).copy()
    high = tri.max(axis=1, keepdims=True)
    tri = np.where(high - tri > 0.5 * period, tri + period, tri)
    return tri.reshape(-1)


def _cylinder_uv(
    corners: np.ndarray, face_normals: np.ndarray, tile_m: float, centre_xy: np.ndarray
) -> np.ndarray:
    """Cylindrical projection around a vertical axis; near-horizontal faces get planar xy UVs."""
    dx = corners[:, 0] - centre_xy[0]
    dy = corners[:, 1] - centre_xy[1]
    radius = np.hypot(dx, dy)
    mean_r = float(np.mean(radius)) if radius.size else 0.0
    reps = max(1, int(round(2.0 * np.pi * mean_r / tile_m)))
    u = np.arctan2(dy, dx) / (2.0 * np.pi) * reps
    tri_r = radius.reshape(-1, 3)
    # corners on the axis: take the other corners' mean angle
    u = _fix_seam(u, reps)
    tri_u = u.reshape(-1, 3)
    on_axis = tri_r < 1e-9 * max(mean_r, 1e-12)
    if np.any(on_axis):
        n_off = np.maximum((~on_axis).sum(axis=1, keepdims=True), 1)
        mean_u = np.where(on_axis, 0.0, tri_u).sum(axis=1, keepdims=True) / n_off
        tri_u = np.where(on_axis, mean_u, tri_u)
    u = tri_u.reshape(-1)
    v = corners[:, 2] / tile_m
    cap = np.repeat(np.abs(face_normals[:, 2]) > 0.75, 3)
    uv = np.stack([u, v], axis=1)
    uv[cap, 0] = dx[cap] / tile_m
    uv[cap, 1] = dy[cap] / tile_m
    return uv


def _sphere_uv(corners: np.ndarray, tile_m: float, centre: np.ndarray) -> np.ndarray:
    """Spherical (longitude, latitude) projection around ``centre``; poles take the mean u."""
    d = corners - centre
    r = np.linalg.norm(d, axis=1)
    mean_r = float(np.mean(r)) if r.size else 0.0
    reps_u = max(1, int(round(2.0 * np.pi * mean_r / tile_m)))
    reps_v = max(1, int(round(np.pi * mean_r / tile_m)))
    horiz = np.hypot(d[:, 0], d[:, 1])
    u = _fix_seam(np.arctan2(d[:, 1], d[:, 0]) / (2.0 * np.pi) * reps_u, reps_u)
    tri_u = u.reshape(-1, 3)
    pole = (horiz < 1e-6 * max(mean_r, 1e-12)).reshape(-1, 3)
    if np.any(pole):
        n_off = np.maximum((~pole).sum(axis=1, keepdims=True), 1)
        mean_u = np.where(pole, 0.0, tri_u).sum(axis=1, keepdims=True) / n_off
        tri_u = np.where(pole, mean_u, tri_u)
    polar = np.arctan2(horiz, d[:, 2])  # 0 at the top pole
    v = (1.0 - polar / np.pi) * reps_v
    return np.stack([tri_u.reshape(-1), v], axis=1)


def _torus_uv(corners: np.ndarray, tile_m: float, centre_xy: np.ndarray) -> np.ndarray:
    """Torus projection: u around the vertical axis, v around the tube (both seam-fixed)."""
    dx = corners[:, 0] - centre_xy[0]
    dy = corners[:, 1] - centre_xy[1]
    rho = np.hypot(dx, dy)
    major = 0.5 * (float(rho.min()) + float(rho.max()))
    minor = 0.5 * (float(rho.max()) - float(rho.min()))
    zc = 0.5 * (float(corners[:, 2].min()) + float(corners[:, 2].max()))
    reps_u = max(1, int(round(2.0 * np.pi * major / tile_m)))
    reps_v = max(1, int(round(2.0 * np.pi * minor / tile_m)))
    u = _fix_seam(np.arctan2(dy, dx) / (2.0 * np.pi) * reps_u, reps_u)
    v = _fix_seam(np.arctan2(corners[:, 2] - zc, rho - major) / (2.0 * np.pi) * reps_v, reps_v)
    return np.stack([u, v], axis=1)


# --------------------------------------------------------------------------------------------
# Parts and assembly
# --------------------------------------------------------------------------------------------


@dataclass
class _Part:
    """One closed piece of a mesh with its UV projection (internal)."""

    vertices: np.ndarray  # (n, 3) float64
    faces: np.ndarray  # (m, 3) int64
    uv: str  # "box" | "cylinder" | "sphere" | "torus" | "plane" | "vertex" | "corner"
    axis_xy: tuple[float, float] | None = None  # for "cylinder": axis position; None = part's centre
    centre: tuple[float, float, float] | None = None  # for "sphere"
    vertex_uv: np.ndarray | None = None  # for "vertex": (n, 2) per-vertex UVs from a file
    corner_uv: np.ndarray | None = None  # for "corner": (m, 3, 2) per-face-corner UVs, UV units
    orient: bool = True  # flip the winding when the signed volume is negative (closed parts only)


def _part(mesh: trimesh.Trimesh, uv: str, **kw) -> _Part:
    return _Part(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), uv, **kw)


def _translated(part: _Part, offset) -> _Part:
    off = np.asarray(offset, dtype=np.float64)
    axis = None if part.axis_xy is None else (part.axis_xy[0] + off[0], part.axis_xy[1] + off[1])
    centre = None if part.centre is None else tuple(np.asarray(part.centre) + off)
    return _Part(
        part.vertices + off, part.faces, part.uv, axis, centre,
        vertex_uv=part.vertex_uv, corner_uv=part.corner_uv, orient=part.orient,
    )


def _assemble(kind: str, parts: list[_Part], rest: bool = True) -> MeshData:
    """Drop degenerate faces, orient outward, rest on z = 0, centre xy, normals, UVs, float32."""
    all_v = np.concatenate([p.vertices for p in parts], axis=0)
    if rest:
        lo = all_v.min(axis=0)
        hi = all_v.max(axis=0)
        shift = np.array([-(lo[0] + hi[0]) * 0.5, -(lo[1] + hi[1]) * 0.5, -lo[2]])
    else:
        shift = np.zeros(3)
    tile = _uv_tile_m(all_v)
    pts_out, idx_out, nrm_out, st_out = [], [], [], []
    base = 0
    for p in parts:
        v = p.vertices + shift
        f = p.faces
        tri = v[f]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        area2 = np.linalg.norm(cross, axis=1)
        ext = float(np.max(np.ptp(v, axis=0)))
        keep = area2 > (ext * ext) * 1e-12
        f = f[keep]
        corner_uv = None if p.corner_uv is None else p.corner_uv[keep]
        if f.shape[0] == 0:
            continue
        tri = v[f]
        signed_volume = float(np.einsum("ij,ij->", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6.0
        if signed_volume < 0.0 and p.orient:
            f = f[:, ::-1]
            tri = v[f]
            corner_uv = None if corner_uv is None else corner_uv[:, ::-1]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        fn = cross / np.linalg.norm(cross, axis=1)[:, None]
        normals = faceted_normals(v, f)
        corners = tri.reshape(-1, 3)
        if p.uv == "box":
            st = _box_uv(corners, fn, tile)
        elif p.uv == "plane":
            st = corners[:, :2] / UV_TILE_MAX_M
        elif p.uv == "cylinder":
            if p.axis_xy is None:
                c = 0.5 * (v.min(axis=0) + v.max(axis=0))
                axis = c[:2]
            else:
                axis = np.asarray(p.axis_xy) + shift[:2]
            st = _cylinder_uv(corners, fn, tile, axis)
        elif p.uv == "torus":
            st = _torus_uv(corners, tile, 0.5 * (v.min(axis=0) + v.max(axis=0))[:2])
        elif p.uv == "corner":
            st = corner_uv.reshape(-1, 2)
        elif p.uv == "vertex":
            st = p.vertex_uv[f.reshape(-1)]
        elif p.uv == "sphere":
            centre = 0.5 * (v.min(axis=0) + v.max(axis=0)) if p.centre is None else np.asarray(p.centre) + shift
            st = _sphere_uv(corners, tile, centre)
        else:  # pragma: no cover - internal
            raise ValueError(f"unknown UV projection {p.uv!r}")
        # keep only vertices the faces use, in first-use order (deterministic)
        used, inverse = np.unique(f.reshape(-1), return_inverse=True)
        pts_out.append(v[used])
        idx_out.append(inverse.reshape(-1) + base)
        base += used.shape[0]
        nrm_out.append(normals)
        st_out.append(st)
    if not pts_out:
        raise ValueError(f"{kind}: no triangle with non-zero area")
    points = np.concatenate(pts_out).astype(np.float32)
    if rest:
        points[:, 2] -= points[:, 2].min()
    return MeshData(
        kind=kind,
        points=points,
        face_vertex_indices=np.concatenate(idx_out).astype(np.int32),
        normals=np.concatenate(nrm_out).astype(np.float32),
        st=np.concatenate(st_out).astype(np.float32),
    )


# --------------------------------------------------------------------------------------------
# Building blocks
# --------------------------------------------------------------------------------------------


def _box(size, centre=(0.0, 0.0, 0.0)) -> _Part:
    m = trimesh.creation.box(extents=np.asarray(size, dtype=np.float64))
    return _translated(_part(m, "box"), centre)


def _cylinder(radius: float, height: float, z0: float = 0.0, xy=(0.0, 0.0), sections: int = 32) -> _Part:
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    p = _part(m, "cylinder", axis_xy=(0.0, 0.0))
    return _translated(p, (xy[0], xy[1], z0 + 0.5 * height))


def _lathe(profile: np.ndarray, sections: int = 32) -> _Part:
    """Surface of revolution of a (radius, z) polyline that starts and ends on the axis."""
    m = trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=sections)
    return _part(m, "cylinder", axis_xy=(0.0, 0.0))


def _sweep_section(section: np.ndarray, z: np.ndarray, scale: np.ndarray, twist: np.ndarray) -> _Part:
    """Closed prism: a star-shaped (about the origin) polygon swept up through levels ``z``.

    ``section`` is ``(K, 2)`` counter-clockwise; level ``i`` is scaled by ``scale[i]`` and rotated
    by ``twist[i]`` radians.  Caps are fans around the axis.
    """
    k = section.shape[0]
    levels = z.shape[0]
    c, s = np.cos(twist), np.sin(twist)
    x = (section[None, :, 0] * c[:, None] - section[None, :, 1] * s[:, None]) * scale[:, None]
    y = (section[None, :, 0] * s[:, None] + section[None, :, 1] * c[:, None]) * scale[:, None]
    ring = np.stack([x, y, np.repeat(z[:, None], k, axis=1)], axis=2).reshape(-1, 3)
    bottom = np.array([[0.0, 0.0, z[0]]])
    top = np.array([[0.0, 0.0, z[-1]]])
    verts = np.concatenate([ring, bottom, top])
    i = np.arange(levels - 1)[:, None]
    j = np.arange(k)[None, :]
    a = i * k + j
    b = i * k + (j + 1) % k
    c_ = (i + 1) * k + (j + 1) % k
    d = (i + 1) * k + j
    side = np.concatenate([np.stack([a, b, c_], -1).reshape(-1, 3), np.stack([a, c_, d], -1).reshape(-1, 3)])
    jb = np.arange(k)
    nb = levels * k
    cap_bottom = np.stack([np.full(k, nb), (jb + 1) % k, jb], axis=1)
    top0 = (levels - 1) * k
    cap_top = np.stack([np.full(k, nb + 1), top0 + jb, top0 + (jb + 1) % k], axis=1)
    faces = np.concatenate([side, cap_bottom, cap_top]).astype(np.int64)
    return _Part(verts, faces, "cylinder", axis_xy=(0.0, 0.0))


def _tube(curve: np.ndarray, radius: float, ring: int = 12) -> _Part:
    """Closed tube of circular cross-section around a closed curve ``(n, 3)`` (no repeated end)."""
    n = curve.shape[0]
    tangent = np.roll(curve, -1, axis=0) - np.roll(curve, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1)[:, None]
    ref = np.array([0.0, 0.0, 1.0]) if abs(tangent[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.empty_like(curve)
    nv = ref - tangent[0] * fixed_order.dot(ref, tangent[0])
    normal[0] = nv / fixed_order.norm(nv)
    for i in range(1, n):  # parallel transport by projection (n is small)
        nv = normal[i - 1] - tangent[i] * fixed_order.dot(normal[i - 1], tangent[i])
        normal[i] = nv / fixed_order.norm(nv)
    # close the frame: distribute the twist mismatch along the curve
    end = normal[-1] - tangent[0] * fixed_order.dot(normal[-1], tangent[0])
    end /= fixed_order.norm(end)
    binorm0 = np.cross(tangent[0], normal[0])
    mismatch = np.arctan2(fixed_order.dot(end, binorm0), fixed_order.dot(end, normal[0]))
    angle = -mismatch * np.arange(n) / n
    binormal = np.cross(tangent, normal)
    ca, sa = np.cos(angle)[:, None], np.sin(angle)[:, None]
    n2 = normal * ca + binormal * sa
    b2 = np.cross(tangent, n2)
    phi = 2.0 * np.pi * np.arange(ring) / ring
    verts = (
        curve[:, None, :]
        + radius * (np.cos(phi)[None, :, None] * n2[:, None, :] + np.sin(phi)[None, :, None] * b2[:, None, :])
    ).reshape(-1, 3)
    i = np.arange(n)[:, None]
    j = np.arange(ring)[None, :]
    a = i * ring + j
    b = ((i + 1) % n) * ring + j
    c = ((i + 1) % n) * ring + (j + 1) % ring
    d = i * ring + (j + 1) % ring
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    # UVs: u along the curve, v around the tube, integer repeats so the texture closes up
    length = float(np.sum(np.linalg.norm(np.roll(curve, -1, axis=0) - curve, axis=1)))
    tile = float(np.clip(np.max(np.ptp(verts, axis=0)), UV_TILE_MIN_M, UV_TILE_MAX_M))
    reps_u = max(1, int(round(length / tile)))
    reps_v = max(1, int(round(2.0 * np.pi * radius / tile)))
    ui = np.broadcast_to(i, a.shape).astype(np.float64)
    vj = np.broadcast_to(j, a.shape).astype(np.float64)
    uv_a = np.stack([ui, vj], -1)
    uv_b = np.stack([ui + 1, vj], -1)
    uv_c = np.stack([ui + 1, vj + 1], -1)
    uv_d = np.stack([ui, vj + 1], -1)
    corner = np.concatenate(
        [np.stack([uv_a, uv_b, uv_c], -2).reshape(-1, 3, 2), np.stack([uv_a, uv_c, uv_d], -2).reshape(-1, 3, 2)]
    )
    corner = corner * np.array([reps_u / n, reps_v / ring])
    return _Part(verts, faces.astype(np.int64), "corner", corner_uv=corner)


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


# --------------------------------------------------------------------------------------------
# Close-up kinds (about 5-30 cm)
# --------------------------------------------------------------------------------------------


def _closeup_box(rng):
    return [_box((_u(rng, 0.05, 0.22), _u(rng, 0.05, 0.22), _u(rng, 0.04, 0.2)))]


def _closeup_sphere(rng):
    m = trimesh.creation.icosphere(subdivisions=3, radius=_u(rng, 0.03, 0.11))
    return [_part(m, "sphere", centre=(0.0, 0.0, 0.0))]


def _closeup_cylinder(rng):
    return [_cylinder(_u(rng, 0.025, 0.09), _u(rng, 0.04, 0.25), sections=40)]


def _closeup_cone(rng):
    m = trimesh.creation.cone(radius=_u(rng, 0.03, 0.1), height=_u(rng, 0.05, 0.25), sections=40)
    return [_part(m, "cylinder", axis_xy=(0.0, 0.0))]


def _closeup_capsule(rng):
    r = _u(rng, 0.02, 0.06)
    m = trimesh.creation.capsule(height=_u(rng, 0.02, 0.16), radius=r, count=[24, 16])
    if rng.random() < 0.5:  # lying on its side
        m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
        return [_part(m, "box")]
    return [_part(m, "cylinder", axis_xy=(0.0, 0.0))]


def _closeup_torus(rng):
    major = _u(rng, 0.04, 0.11)
    minor = major * _u(rng, 0.15, 0.45)
    m = trimesh.creation.torus(major_radius=major, minor_radius=minor, major_sections=40, minor_sections=16)
    return [_part(m, "torus")]


def _closeup_superellipsoid(rng):
    m = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    d = np.asarray(m.vertices, dtype=np.float64)
    e1 = _u(rng, 0.25, 1.6)  # north-south roundness
    e2 = _u(rng, 0.25, 1.6)  # east-west roundness
    a, b, c = _u(rng, 0.03, 0.1), _u(rng, 0.03, 0.1), _u(rng, 0.03, 0.1)
    ax = np.abs(d[:, 0]) / a
    ay = np.abs(d[:, 1]) / b
    az = np.abs(d[:, 2]) / c
    with np.errstate(divide="ignore"):
        f = (ax ** (2.0 / e2) + ay ** (2.0 / e2)) ** (e2 / e1) + az ** (2.0 / e1)
    t = f ** (-e1 / 2.0)  # F is homogeneous of degree 2/e1 along each ray
    return [_Part(d * t[:, None], np.asarray(m.faces, dtype=np.int64), "sphere", centre=(0.0, 0.0, 0.0))]


def _closeup_vase(rng):
    h = _u(rng, 0.1, 0.3)
    n = 14
    z = np.linspace(0.0, h, n)
    r_base = _u(rng, 0.025, 0.06)
    belly = _u(rng, 1.1, 1.8)
    neck = _u(rng, 0.4, 0.8)
    lip = _u(rng, 0.6, 1.1)
    zb = _u(rng, 0.25, 0.5)
    t = z / h
    # smooth radius profile through base, belly, neck and lip (cosine bumps)
    r = r_base * (
        1.0
        + (belly - 1.0) * np.exp(-(((t - zb) / 0.22) ** 2))
        + (neck - 1.0) * np.exp(-(((t - 0.8) / 0.12) ** 2))
        + (lip - 1.0) * np.clip((t - 0.85) / 0.15, 0.0, 1.0)
    )
    profile = np.concatenate([[[0.0, 0.0]], np.stack([r, z], 1), [[0.0, h]]])
    return [_lathe(profile, sections=36)]


def _closeup_bowl(rng):
    radius = _u(rng, 0.05, 0.13)
    depth = radius * _u(rng, 0.35, 0.8)
    wall = radius * _u(rng, 0.05, 0.1)
    foot = radius * _u(rng, 0.35, 0.6)
    a = np.linspace(0.0, 0.5 * np.pi, 9)
    outer = np.stack([foot + (radius - foot) * np.sin(a), depth * (1.0 - np.cos(a))], 1)
    inner_r = foot - wall + (radius - wall - (foot - wall)) * np.sin(a)
    inner = np.stack([inner_r, wall + (depth - wall) * (1.0 - np.cos(a))], 1)[::-1]
    profile = np.concatenate([[[0.0, 0.0]], outer, inner, [[0.0, wall]]])  # rim: outer top -> inner top
    return [_lathe(profile, sections=40)]


def _closeup_star_prism(rng):
    points = int(rng.integers(4, 8))
    outer = _u(rng, 0.04, 0.11)
    inner = outer * _u(rng, 0.4, 0.7)
    ang = np.pi * np.arange(2 * points) / points
    rad = np.where(np.arange(2 * points) % 2 == 0, outer, inner)
    section = np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)
    h = _u(rng, 0.02, 0.15)
    return [_sweep_section(section, np.array([0.0, h]), np.ones(2), np.zeros(2))]


def _closeup_polygon_prism(rng):
    sides = int(rng.integers(3, 9))
    r = _u(rng, 0.03, 0.1)
    ang = 2.0 * np.pi * np.arange(sides) / sides
    section = np.stack([r * np.cos(ang), r * np.sin(ang)], 1)
    h = _u(rng, 0.03, 0.25)
    taper = _u(rng, 0.6, 1.0)
    return [_sweep_section(section, np.array([0.0, h]), np.array([1.0, taper]), np.zeros(2))]


def _closeup_twisted_box(rng):
    hw, hd = _u(rng, 0.02, 0.06), _u(rng, 0.02, 0.06)
    section = np.array([[hw, hd], [-hw, hd], [-hw, -hd], [hw, -hd]])
    h = _u(rng, 0.08, 0.28)
    levels = 24
    z = np.linspace(0.0, h, levels)
    twist = np.linspace(0.0, _u(rng, 0.5, 1.0) * np.pi * (1 if rng.random() < 0.5 else -1), levels)
    scale = np.linspace(1.0, _u(rng, 0.6, 1.0), levels)
    return [_sweep_section(section, z, scale, twist)]


def _closeup_torus_knot(rng):
    p, q = (2, 3) if rng.random() < 0.5 else (3, 2)
    big = _u(rng, 0.04, 0.08)
    small = 0.4 * big
    tube = big * _u(rng, 0.12, 0.17)
    t = 2.0 * np.pi * np.arange(120) / 120
    rr = big + small * np.cos(q * t)
    curve = np.stack([rr * np.cos(p * t), rr * np.sin(p * t), -small * np.sin(q * t)], 1)
    return [_tube(curve, tube, ring=10)]


# --------------------------------------------------------------------------------------------
# Indoor kinds (furniture-like, about 0.4-2 m)
# --------------------------------------------------------------------------------------------


def _table(rng):
    w, d, h = _u(rng, 0.7, 1.8), _u(rng, 0.5, 1.0), _u(rng, 0.65, 0.8)
    top_t = _u(rng, 0.025, 0.06)
    leg = _u(rng, 0.04, 0.08)
    inset = _u(rng, 0.03, 0.1)
    parts = [_box((w, d, top_t), (0.0, 0.0, h - 0.5 * top_t))]
    leg_h = h - top_t + 0.5 * top_t  # legs reach into the top (hidden overlap, no coplanar faces)
    round_legs = rng.random() < 0.5
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            x = sx * (0.5 * w - inset - 0.5 * leg)
            y = sy * (0.5 * d - inset - 0.5 * leg)
            if round_legs:
                parts.append(_cylinder(0.5 * leg, leg_h, 0.0, (x, y), sections=16))
            else:
                parts.append(_box((leg, leg, leg_h), (x, y, 0.5 * leg_h)))
    return parts


def _chair(rng):
    w, d = _u(rng, 0.4, 0.55), _u(rng, 0.4, 0.55)
    seat_h, seat_t = _u(rng, 0.42, 0.5), _u(rng, 0.03, 0.06)
    back_h = _u(rng, 0.35, 0.55)
    leg = _u(rng, 0.03, 0.05)
    parts = [_box((w, d, seat_t), (0.0, 0.0, seat_h - 0.5 * seat_t))]
    leg_h = seat_h - 0.25 * seat_t  # legs and posts reach into the seat (no coplanar faces)
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            parts.append(_box((leg, leg, leg_h), (sx * (0.5 * w - 0.5 * leg), sy * (0.5 * d - 0.5 * leg), 0.5 * leg_h)))
    # back posts and back panel, at -y
    y_back = -(0.5 * d - 0.5 * leg)
    for sx in (-1.0, 1.0):
        post_h = back_h + 0.75 * seat_t
        parts.append(_box((leg, leg, post_h), (sx * (0.5 * w - 0.5 * leg), y_back, seat_h - 0.75 * seat_t + 0.5 * post_h)))
    panel_h = back_h * _u(rng, 0.35, 0.6)
    parts.append(_box((w - 1.5 * leg, 0.6 * leg, panel_h), (0.0, y_back, seat_h + back_h - 0.5 * panel_h - 0.01)))
    return parts


def _stool(rng):
    r = _u(rng, 0.15, 0.22)
    h = _u(rng, 0.4, 0.75)
    seat_t = _u(rng, 0.03, 0.06)
    parts = [_cylinder(r, seat_t, h - seat_t, sections=32)]
    legs = int(rng.integers(3, 5))
    leg_r = _u(rng, 0.012, 0.02)
    for i in range(legs):
        a = 2.0 * np.pi * i / legs
        parts.append(_cylinder(leg_r, h - 0.5 * seat_t, 0.0, (0.7 * r * np.cos(a), 0.7 * r * np.sin(a)), sections=12))
    return parts


def _cabinet(rng):
    w, d, h = _u(rng, 0.5, 1.4), _u(rng, 0.35, 0.6), _u(rng, 0.6, 1.9)
    parts = [_box((w, d, h), (0.0, 0.0, 0.5 * h))]
    doors = 2 if w > 0.8 else 1
    gap = 0.02
    dw = (w - (doors + 1) * gap) / doors
    knob = 0.025
    for i in range(doors):
        x = -0.5 * w + gap + 0.5 * dw + i * (dw + gap)
        parts.append(_box((dw, 0.02, h - 2 * gap), (x, 0.5 * d + 0.005, 0.5 * h)))  # panel, overlaps body 5 mm
        kx = x + (0.35 * dw if i == 0 and doors == 2 else -0.35 * dw if doors == 2 else 0.35 * dw)
        parts.append(_box((knob, knob + 0.02, knob * 2.5), (kx, 0.5 * d + 0.02 + 0.5 * knob, 0.55 * h)))
    return parts


def _shelf(rng):
    w, d, h = _u(rng, 0.5, 1.2), _u(rng, 0.25, 0.45), _u(rng, 0.8, 2.0)
    t = _u(rng, 0.015, 0.03)
    boards = int(rng.integers(3, 7))
    parts = [
        _box((t, d, h), (-0.5 * w + 0.5 * t, 0.0, 0.5 * h)),
        _box((t, d, h), (0.5 * w - 0.5 * t, 0.0, 0.5 * h)),
        _box((w - 2 * t + 0.004, t, h - 0.004), (0.0, -0.5 * d + 0.5 * t, 0.5 * h)),  # back panel
    ]
    for i in range(boards):
        z = 0.5 * t + (h - t) * i / (boards - 1)
        parts.append(_box((w - 2 * t + 0.004, d - t + 0.002, t), (0.0, 0.5 * t, z)))
    return parts


def _sofa(rng):
    w, d = _u(rng, 1.2, 2.2), _u(rng, 0.75, 0.95)
    seat_h = _u(rng, 0.38, 0.48)
    back_h = _u(rng, 0.7, 0.95)
    arm_w, arm_h = _u(rng, 0.12, 0.25), _u(rng, 0.55, 0.7)
    back_d = _u(rng, 0.15, 0.25)
    inner_w = w - 2 * arm_w
    parts = [
        _box((inner_w + 0.01, d - back_d + 0.01, seat_h), (0.0, 0.5 * back_d, 0.5 * seat_h)),
        _box((inner_w + 0.01, back_d, back_h), (0.0, -0.5 * d + 0.5 * back_d, 0.5 * back_h)),
        _box((arm_w, d, arm_h), (-0.5 * w + 0.5 * arm_w, 0.0, 0.5 * arm_h)),
        _box((arm_w, d, arm_h), (0.5 * w - 0.5 * arm_w, 0.0, 0.5 * arm_h)),
    ]
    cushions = int(rng.integers(2, 4))
    cw = inner_w / cushions
    ct = _u(rng, 0.08, 0.14)
    for i in range(cushions):
        x = -0.5 * inner_w + cw * (i + 0.5)
        parts.append(_box((cw - 0.01, d - back_d - 0.02, ct), (x, 0.5 * back_d, seat_h + 0.5 * ct - 0.01)))
    return parts


def _lamp(rng):
    base_r, base_h = _u(rng, 0.1, 0.2), _u(rng, 0.02, 0.05)
    pole_h = _u(rng, 0.8, 1.5)
    pole_r = _u(rng, 0.012, 0.025)
    shade_h = _u(rng, 0.2, 0.35)
    shade_bot, shade_top = _u(rng, 0.15, 0.3), _u(rng, 0.07, 0.14)
    z0 = base_h + pole_h - 0.3 * shade_h
    shade = _lathe(np.array([[0.0, z0], [shade_bot, z0], [shade_top, z0 + shade_h], [0.0, z0 + shade_h]]), sections=40)
    return [
        _cylinder(base_r, base_h, 0.0, sections=40),
        _cylinder(pole_r, pole_h + 0.01, base_h - 0.01, sections=16),
        shade,
    ]


def _big_box(rng):
    return [_box((_u(rng, 0.3, 1.0), _u(rng, 0.3, 1.0), _u(rng, 0.3, 1.0)))]


def _big_cylinder(rng):
    return [_cylinder(_u(rng, 0.15, 0.4), _u(rng, 0.3, 1.0), sections=40)]


def _big_sphere(rng):
    m = trimesh.creation.icosphere(subdivisions=3, radius=_u(rng, 0.2, 0.45))
    return [_part(m, "sphere", centre=(0.0, 0.0, 0.0))]


_CLOSEUP: dict[str, Callable[[np.random.Generator], list[_Part]]] = {
    "box": _closeup_box,
    "sphere": _closeup_sphere,
    "cylinder": _closeup_cylinder,
    "cone": _closeup_cone,
    "capsule": _closeup_capsule,
    "torus": _closeup_torus,
    "superellipsoid": _closeup_superellipsoid,
    "vase": _closeup_vase,
    "bowl": _closeup_bowl,
    "star_prism": _closeup_star_prism,
    "polygon_prism": _closeup_polygon_prism,
    "twisted_box": _closeup_twisted_box,
    "torus_knot": _closeup_torus_knot,
}

_INDOOR: dict[str, Callable[[np.random.Generator], list[_Part]]] = {
    "table": _table,
    "chair": _chair,
    "stool": _stool,
    "cabinet": _cabinet,
    "shelf": _shelf,
    "sofa": _sofa,
    "lamp": _lamp,
    "big_box": _big_box,
    "big_cylinder": _big_cylinder,
    "big_sphere": _big_sphere,
}

#: Small objects for close-up shootings (about 5-30 cm).
CLOSEUP_KINDS: tuple[str, ...] = tuple(_CLOSEUP)
#: Furniture-like objects and big primitives for indoor scenes (about 0.3-2.2 m).
INDOOR_KINDS: tuple[str, ...] = tuple(_INDOOR)
#: Every kind :func:`make_mesh` accepts.
MESH_KINDS: tuple[str, ...] = CLOSEUP_KINDS + INDOOR_KINDS


def make_mesh(kind: str, rng: np.random.Generator) -> MeshData:
    """A procedural mesh of ``kind`` with random proportions drawn from ``rng``.

    Parameters
    ----------
    kind
        One of :data:`CLOSEUP_KINDS` or :data:`INDOOR_KINDS`.
    rng
        The only source of randomness; the same generator state gives bit-identical arrays.

    Returns
    -------
    MeshData
        Resting on ``z = 0``, centred in xy, at the typical size of its setup.

    Raises
    ------
    ValueError
        For an unknown kind.
    """
    builder = _CLOSEUP.get(kind) or _INDOOR.get(kind)
    if builder is None:
        raise ValueError(f"unknown mesh kind {kind!r}; expected one of {', '.join(MESH_KINDS)}")
    return _assemble(kind, builder(rng))


# --------------------------------------------------------------------------------------------
# Support surface and room shell
# --------------------------------------------------------------------------------------------


def _grid_plane(kind: str, origin, axis_u, axis_v, len_u: float, len_v: float, subdivisions: int) -> MeshData:
    """A planar grid ``origin + a*axis_u + b*axis_v`` with normal ``axis_u x axis_v``.

    UVs are ``(a, b) / 0.5 m`` (one texture tile per 0.5 m).
    """
    n = max(1, int(subdivisions))
    a = np.linspace(0.0, len_u, n + 1)
    b = np.linspace(0.0, len_v, n + 1)
    aa, bb = np.meshgrid(a, b, indexing="ij")
    o, eu, ev = (np.asarray(x, dtype=np.float64) for x in (origin, axis_u, axis_v))
    pts = o + aa.reshape(-1, 1) * eu + bb.reshape(-1, 1) * ev
    i = np.arange(n)[:, None]
    j = np.arange(n)[None, :]
    p00 = i * (n + 1) + j
    p10 = (i + 1) * (n + 1) + j
    p11 = (i + 1) * (n + 1) + j + 1
    p01 = i * (n + 1) + j + 1
    faces = np.concatenate([np.stack([p00, p10, p11], -1).reshape(-1, 3), np.stack([p00, p11, p01], -1).reshape(-1, 3)])
    corners = faces.reshape(-1)
    normal = np.cross(eu, ev)
    normal /= fixed_order.norm(normal)
    uv = np.stack([aa.reshape(-1), bb.reshape(-1)], 1)[corners] / UV_TILE_MAX_M
    return MeshData(
        kind=kind,
        points=pts.astype(np.float32),
        face_vertex_indices=corners.astype(np.int32),
        normals=np.repeat(normal[None, :], corners.shape[0], axis=0).astype(np.float32),
        st=uv.astype(np.float32),
    )


def _check_lengths(**lengths: float) -> None:
    for name, value in lengths.items():
        if not (np.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be a positive finite length in metres, got {value!r}")


def make_surface(width: float, depth: float, subdivisions: int = 1) -> MeshData:
    """The close-up support surface: a plane at ``z = 0``, normal +Z.

    Parameters
    ----------
    width, depth
        Extent along x and y (metres), centred at the origin.
    subdivisions
        Grid cells per side (``2 * subdivisions**2`` triangles).

    Returns
    -------
    MeshData
        ``kind = "surface"``; UVs are metres / 0.5 m measured from the ``(-w/2, -d/2)`` corner.
    """
    _check_lengths(width=width, depth=depth)
    return _grid_plane("surface", (-0.5 * width, -0.5 * depth, 0.0), (1, 0, 0), (0, 1, 0), width, depth, subdivisions)


def make_room_shell(width: float, depth: float, height: float, subdivisions: int = 1) -> dict[str, MeshData]:
    """Floor and four walls of an indoor room (no ceiling), in room coordinates.

    The floor at ``z = 0`` spans ``[-w/2, w/2] x [-d/2, d/2]``; ``wall_north`` is the plane
    ``y = +d/2``, ``wall_south`` ``y = -d/2``, ``wall_east`` ``x = +w/2``, ``wall_west``
    ``x = -w/2``, each from ``z = 0`` to ``height``.  All normals face into the room.  The
    walls are not re-centred (they are already placed); UVs are metres / 0.5 m.

    Returns
    -------
    dict
        Keys in this order: ``floor``, ``wall_north``, ``wall_south``, ``wall_east``, ``wall_west``.
    """
    _check_lengths(width=width, depth=depth, height=height)
    w2, d2 = 0.5 * width, 0.5 * depth
    s = subdivisions
    return {
        "floor": _grid_plane("floor", (-w2, -d2, 0.0), (1, 0, 0), (0, 1, 0), width, depth, s),
        # normal = axis_u x axis_v must point into the room
        "wall_north": _grid_plane("wall_north", (-w2, d2, 0.0), (1, 0, 0), (0, 0, 1), width, height, s),
        "wall_south": _grid_plane("wall_south", (w2, -d2, 0.0), (-1, 0, 0), (0, 0, 1), width, height, s),
        "wall_east": _grid_plane("wall_east", (w2, d2, 0.0), (0, -1, 0), (0, 0, 1), depth, height, s),
        "wall_west": _grid_plane("wall_west", (-w2, -d2, 0.0), (0, 1, 0), (0, 0, 1), depth, height, s),
    }


def make_cyclorama(width: float, floor_depth: float, cove_radius: float, height: float, cove_segments: int = 12) -> MeshData:
    """A photographer's cyclorama (infinity cove): a floor that curves up into a backdrop wall.

    In local coordinates the wall is the plane ``y = 0`` facing ``-y`` from ``z = cove_radius`` to
    ``height``; a quarter-cylinder cove of radius ``cove_radius`` (axis along x through
    ``y = -cove_radius, z = cove_radius``) joins it to the floor ``z = 0``, which runs from
    ``y = -cove_radius`` to ``y = -floor_depth``.  The sweep spans ``x`` in ``[-w/2, w/2]``.  Normals
    face the open side (+z on the floor, -y on the wall, towards the cove's axis in between) and are
    smooth along the cove; UVs are metres / 0.5 m (``s`` along x from ``-w/2``, ``t`` along the profile
    from the floor's front edge), so a tileable texture runs continuously from floor to wall.

    Parameters
    ----------
    width, floor_depth, cove_radius, height
        Metres; ``floor_depth > cove_radius`` and ``height > cove_radius``.
    cove_segments
        Flat segments approximating the quarter circle (>= 1).

    Returns
    -------
    MeshData
        ``kind = "cyclorama"``, ``2 * (cove_segments + 2)`` triangles.
    """
    _check_lengths(width=width, floor_depth=floor_depth, cove_radius=cove_radius, height=height)
    if not (floor_depth > cove_radius and height > cove_radius):
        raise ValueError(f"cyclorama: floor_depth {floor_depth} and height {height} must exceed cove_radius {cove_radius}")
    r = float(cove_radius)
    a = np.linspace(0.0, 0.5 * np.pi, max(1, int(cove_segments)) + 1)
    cove = np.stack([-r + r * np.sin(a), r - r * np.cos(a)], axis=1)  # (y, z) from floor end to wall foot
    cove_n = np.stack([-np.sin(a), np.cos(a)], axis=1)  # towards the cove's axis
    profile = np.concatenate([[[-float(floor_depth), 0.0]], cove, [[0.0, float(height)]]])
    prof_n = np.concatenate([[[0.0, 1.0]], cove_n, [[-1.0, 0.0]]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(profile, axis=0), axis=1))])
    n = profile.shape[0]
    x = np.array([-0.5 * width, 0.5 * width])
    pts = np.array([[xx, y, z] for (y, z) in profile for xx in x])  # vertex 2*i + (0|1)
    nrm = np.array([[0.0, ny, nz] for (ny, nz) in prof_n for _ in x])
    uv = np.array([[(xx + 0.5 * width), t] for t in arc for xx in x]) / UV_TILE_MAX_M
    i = np.arange(n - 1)
    a0, b0, b1, a1 = 2 * i, 2 * i + 1, 2 * i + 3, 2 * i + 2  # a: x = -w/2, b: x = +w/2; 0: profile i, 1: i + 1
    faces = np.concatenate([np.stack([a0, b0, b1], 1), np.stack([a0, b1, a1], 1)], axis=1).reshape(-1, 3)
    corners = faces.reshape(-1)
    return MeshData(
        kind="cyclorama",
        points=pts.astype(np.float32),
        face_vertex_indices=corners.astype(np.int32),
        normals=nrm[corners].astype(np.float32),
        st=uv[corners].astype(np.float32),
    )
