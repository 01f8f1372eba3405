"""Palette decomposition: linear Rec.709 albedos as non-negative mixes of palette reflectances.

Any albedo (a generated texture, a user texture, a photo, after the renderer's filtering) gets a
measured reflectance spectrum this way: the albedo pass of a render is decomposed texel by texel into
palette entries and weights, and the spectral relight (:func:`ccnord_usd.spectral.relight.relight_palette`)
mixes their spectra with the same weights.

Definition
----------
The points are black ``(0, 0, 0)`` and the ``P`` palette colours ``palette.rgb`` (linear Rec.709,
``ccnord_usd/data/reflectance_palette.json``).  Their Delaunay tetrahedralisation (scipy.spatial, Qhull
``Qbb Qc Qz Q12``; duplicate points are left out by Qhull and are represented by their twin) fills their
convex hull.  An albedo ``a`` inside the hull lies in one tetrahedron; its barycentric coordinates
``b_0 .. b_3`` (``b >= 0``, ``sum b = 1``) give

    a = sum_k b_k v_k,  v_k the tetrahedron's vertices,

and the weight of black is dropped (black reflects nothing), so the palette weights are ``w_k >= 0`` with
``sum_k w_k <= 1``: ``sum_k w_k R_k(lambda) <= max_k R_k(lambda) <= 1`` at every wavelength.  At most 4 palette
entries per texel (K = 4: a slot whose vertex is black has index 0 and weight 0).  Neighbouring palette
colours are mixed (Delaunay tetrahedra are the "roundest"), so a texel's spectrum is a mix of spectra of
nearby colours.

Rules for other inputs (all vectorised, deterministic: no random draw; the same input gives the same bits):

- **black** (all channels 0): every weight 0 (the mixed reflectance is 0);
- **outside the hull** (too saturated or too bright: user texels, photos, values above the palette's
  lightest white, negative values): the **nearest point of the hull** (Euclidean, in linear Rec.709) is
  decomposed instead: the closest point on the nearest hull triangle, whose three barycentric coordinates are
  the weights.  ``outside`` marks those texels and ``distance`` says how far they were moved (RGB units);
  :meth:`PaletteDecomposition.summary` reports count, mean and largest distance;
- **NaN or infinite** values: refused (``ValueError`` naming how many texels), as the renderers never
  write them (every backend's image is checked finite by the render pipeline).

Exactness: inside the hull ``sum_k w_k palette.rgb[idx_k]`` equals the input to about 1e-12 (float64; the
barycentric solve of the tetrahedron; tiny negative coordinates of texels on a face, ``>= -1e-9``, are set
to 0).  tests/test_spectral_decompose.py checks it, and bench/bench_spectral_decompose.py the cost at
1400x965.

Speed: ``scipy.spatial.Delaunay.find_simplex`` took 1.4 s (points sorted) to 10 s (random order) for
1.35 M points here, and its ``transform`` 6.6 s, so the lookup is done here: the barycentric transforms are
computed directly (:func:`_transforms`), and every point walks (vectorised over all points, one step per
iteration) from the tetrahedron holding the centre of its cell of a grid uniform in cube-root RGB
(:data:`GRID_CELLS` per axis) to the tetrahedron holding it (about 2 steps per texel on a generated albedo;
0.85-1.1 CPU s at 1400x965 on this loaded machine, docs/spectral.md).  Points the walk does not settle within :data:`MAX_WALK` steps, or that
meet a flat tetrahedron, are tested against every tetrahedron.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np

__all__ = ["MAX_ENTRIES", "GRID_CELLS", "PaletteDecomposition", "PaletteHull", "palette_hull", "decompose_albedo"]

#: Palette entries per texel (the vertices of a tetrahedron).
MAX_ENTRIES = 4

#: Cells per axis of the lookup grid.
GRID_CELLS = 64

#: A barycentric coordinate >= -this counts as inside (faces shared by two tetrahedra, rounding).
INSIDE_TOLERANCE = 1e-9

#: Steps of the walk before the remaining points are tested against every tetrahedron.
MAX_WALK = 64

#: Points per block of the hull projection (memory: block x triangles x 3 float64).
_PROJECT_BLOCK = 1024


@dataclass(frozen=True)
class PaletteDecomposition:
    """Per-texel palette entries and weights of an albedo image.

    Attributes
    ----------
    indices
        ``(..., 4)`` int32 palette indices (0 in the slots of weight 0).
    weights
        ``(..., 4)`` float64 weights, each >= 0, summing to <= 1.
    outside
        ``(...)`` bool: the input was outside the hull and its nearest hull point was decomposed.
    distance
        ``(...)`` float64 distance (linear Rec.709 units) from the input to the point decomposed (0 inside).
    """

    indices: np.ndarray
    weights: np.ndarray
    outside: np.ndarray
    distance: np.ndarray

    def reconstruct(self, palette_rgb: np.ndarray) -> np.ndarray:
        """``(..., 3)`` float64 ``sum_k w_k palette_rgb[idx_k]`` (the albedo the decomposition stands for)."""
        rgb = np.asarray(palette_rgb, dtype=np.float64)
        return np.einsum("...k,...kc->...c", self.weights, rgb[self.indices])

    def summary(self) -> dict[str, float | int]:
        """``texels``, ``outside`` (count), ``outside_fraction``, ``mean_distance`` (over outside texels, 0 if none)
        and ``max_distance`` (linear Rec.709 units)."""
        n = int(self.outside.size)
        k = int(np.count_nonzero(self.outside))
        d = self.distance[self.outside]
        return {"texels": n, "outside": k, "outside_fraction": (k / n) if n else 0.0,
                "mean_distance": float(d.mean()) if k else 0.0, "max_distance": float(d.max()) if k else 0.0}


@dataclass(frozen=True)
class PaletteHull:
    """The tetrahedralisation of black + palette colours and its lookup grid (:func:`palette_hull`).

    Attributes
    ----------
    points
        ``(P + 1, 3)`` float64: black, then the palette colours (point ``i + 1`` is palette entry ``i``).
    simplices
        ``(T, 4)`` int64 point indices of the tetrahedra.
    columns
        ``(12, T)`` float64 barycentric transforms by column: ``columns[3 i + j]`` is entry ``(i, j)`` of the
        inverse of the edge matrix, ``columns[9 + j]`` vertex 3's coordinate ``j`` (:func:`_transforms`);
        NaN for a flat tetrahedron.
    neighbors
        ``(T, 4)`` int64 tetrahedron across the face opposite each vertex (-1: a hull face).
    hull_triangles
        ``(F, 3)`` int64 point indices of the hull's triangles.
    cell_start
        ``(GRID_CELLS**3,)`` int64 start tetrahedron of each grid cell's walk: the one holding the cell's centre
        (or, for a centre outside the hull, one at the nearest palette colour).  The grid is uniform in
        ``cbrt(rgb)`` (:func:`_cells`), where the palette's colours are spread more evenly than in linear RGB.
    palette_indices
        ``(T, 4)`` int32 palette index of each tetrahedron vertex (0 for black).
    palette_vertex
        ``(T, 4)`` float64: 1 for a palette vertex, 0 for black (its weight is dropped).
    """

    points: np.ndarray
    simplices: np.ndarray
    columns: np.ndarray
    neighbors: np.ndarray
    hull_triangles: np.ndarray
    cell_start: np.ndarray
    palette_indices: np.ndarray
    palette_vertex: np.ndarray


def _transforms(corners: np.ndarray) -> np.ndarray:
    """``(12, T)`` barycentric transforms of tetrahedra ``corners`` ``(T, 4, 3)`` (see :class:`PaletteHull`).

    With ``M`` the 3x3 matrix of columns ``v_k - v_3``: ``b[:3] = M^-1 (x - v_3)``, ``b[3] = 1 - sum b[:3]``.
    ``M^-1`` is the adjugate over the determinant, in float64; a flat tetrahedron (``|det|`` <= 1e-300) gets
    NaN (the walk then leaves the point to :func:`_search_all`).  (scipy's ``Delaunay.transform``, the same
    numbers, took 6.6 s here for the palette's 10,727 tetrahedra.)
    """
    v3 = corners[:, 3, :]
    m = np.stack([corners[:, k, :] - v3 for k in range(3)], axis=2)  # m[:, i, k] = (v_k - v_3)_i
    r0, r1, r2 = m[:, 0, :], m[:, 1, :], m[:, 2, :]  # rows
    inv = np.stack([np.cross(r1, r2), np.cross(r2, r0), np.cross(r0, r1)], axis=2)  # adjugate (columns)
    det = np.einsum("ti,ti->t", r0, np.cross(r1, r2))
    flat = ~(np.abs(det) > 1e-300)
    inv = inv / np.where(flat, 1.0, det)[:, None, None]
    inv[flat] = np.nan
    return np.ascontiguousarray(np.concatenate([inv.reshape(-1, 9), v3], axis=1).T)


def _cells(xs: np.ndarray, g: int) -> np.ndarray:
    """Grid cell of each point of ``xs`` ``(3, n)``: ``floor(cbrt(x) * g)`` per axis (negative values in cell 0,
    values > 1 in the last)."""
    cell = np.zeros(xs.shape[1], dtype=np.int64)
    for c in range(3):
        q = np.floor(np.cbrt(np.clip(xs[c], 0.0, 1.0)) * g).astype(np.int64)
        np.clip(q, 0, g - 1, out=q)
        cell *= g
        cell += q
    return cell


def _centres(g: int) -> np.ndarray:
    """``(g**3, 3)`` linear RGB of the grid's cell centres, in :func:`_cells` order."""
    axis = ((np.arange(g) + 0.5) / g) ** 3
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)


def _build_hull(points: np.ndarray) -> PaletteHull:
    from scipy.spatial import Delaunay, cKDTree

    tri = Delaunay(points, qhull_options="Qbb Qc Qz Q12")
    simplices = np.asarray(tri.simplices, dtype=np.int64)
    partial = PaletteHull(points=points, simplices=simplices, columns=_transforms(points[simplices]),
                          neighbors=np.asarray(tri.neighbors, dtype=np.int64),
                          hull_triangles=np.asarray(tri.convex_hull, dtype=np.int64),
                          cell_start=np.zeros(0, dtype=np.int64),
                          palette_indices=np.maximum(simplices - 1, 0).astype(np.int32),
                          palette_vertex=(simplices != 0).astype(np.float64))
    used = np.unique(simplices)  # Qhull leaves duplicate points out of every tetrahedron
    vertex_simplex = np.asarray(tri.vertex_to_simplex, dtype=np.int64)
    g = 4
    centres = _centres(g)
    _, nearest = cKDTree(points[used]).query(centres)
    start = vertex_simplex[used[nearest]]  # a tetrahedron at the nearest colour
    while True:  # coarse to fine: each level's walks start where the parent cell's centre was found
        found, _, _ = _walk(partial, np.ascontiguousarray(centres.T), start)
        start = np.where(found >= 0, found, start)
        if g >= GRID_CELLS:
            break
        coarse, g = g, min(2 * g, GRID_CELLS)
        centres = _centres(g)
        start = start[_cells(centres.T, coarse)]
    hull = dataclasses.replace(partial, cell_start=start)
    for arr in (hull.points, hull.simplices, hull.columns, hull.neighbors, hull.hull_triangles, hull.cell_start,
                hull.palette_indices, hull.palette_vertex):
        arr.setflags(write=False)
    return hull


@functools.lru_cache(maxsize=4)
def _hull_cached(key: bytes, n: int) -> PaletteHull:
    rgb = np.frombuffer(key, dtype=np.float64).reshape(n, 3)
    return _build_hull(np.vstack([np.zeros((1, 3)), rgb]))


def palette_hull(palette_rgb: np.ndarray | None = None) -> PaletteHull:
    """The :class:`PaletteHull` of ``palette_rgb`` (default: the reflectance palette), built once per process.

    Costs about 0.5-1 s (Qhull and the grid); cached for the 4 most recent palettes.

    Raises
    ------
    ValueError
        For a palette that is not ``(P, 3)`` finite, non-negative, with ``P >= 4``.
    """
    if palette_rgb is None:
        from ccnord_usd.spectral.reflectances import load_palette_spectra

        palette_rgb = load_palette_spectra().rgb
    rgb = np.ascontiguousarray(palette_rgb, dtype=np.float64)
    if rgb.ndim != 2 or rgb.shape[1] != 3 or rgb.shape[0] < 4:
        raise ValueError(f"palette colours must be (P, 3) with P >= 4, got shape {rgb.shape}")
    if not np.all(np.isfinite(rgb)) or rgb.min() < 0:
        raise ValueError("palette colours must be finite and >= 0")
    return _hull_cached(rgb.tobytes(), rgb.shape[0])


def _barycentric(hull: PaletteHull, simplex: np.ndarray, x0: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """``(4, n)`` barycentric coordinates of points ``(x0, x1, x2)`` (each ``(n,)``) in tetrahedra ``simplex``."""
    col = hull.columns
    d0 = x0 - col[9].take(simplex)
    d1 = x1 - col[10].take(simplex)
    d2 = x2 - col[11].take(simplex)
    b = np.empty((4, simplex.size), dtype=np.float64)
    for i in range(3):
        acc = b[i]
        np.multiply(col[3 * i].take(simplex), d0, out=acc)
        acc += col[3 * i + 1].take(simplex) * d1
        acc += col[3 * i + 2].take(simplex) * d2
    np.subtract(1.0, b[0], out=b[3])
    b[3] -= b[1]
    b[3] -= b[2]
    return b


def _lookup(hull: PaletteHull, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tetrahedron of each point by a vectorised visibility walk (:data:`MAX_WALK` steps at most).

    Each point starts in its grid cell's tetrahedron (:attr:`PaletteHull.cell_start`) and steps to the
    neighbour across the face of its most negative barycentric coordinate until every coordinate is
    ``>= -INSIDE_TOLERANCE`` (the walk of a Delaunay tetrahedralisation ends).  Stepping across a hull face
    means the point is outside the (convex) hull.

    Parameters
    ----------
    xs
        ``(3, n)`` float64 points, one row per channel.

    Returns
    -------
    (found, outside, bary)
        ``found``: tetrahedron index, ``-1`` when not found (outside, or left for :func:`_search_all`);
        ``outside``: True where the walk left the hull; ``bary``: ``(4, n)`` coordinates where found.
    """
    return _walk(hull, xs, hull.cell_start[_cells(xs, GRID_CELLS)])


def _walk(hull: PaletteHull, xs: np.ndarray, current: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The walk of :func:`_lookup` from tetrahedra ``current`` (``(n,)``)."""
    n = xs.shape[1]
    found = np.full(n, -1, dtype=np.int64)
    outside = np.zeros(n, dtype=bool)
    bary = np.zeros((4, n), dtype=np.float64)
    if n == 0:
        return found, outside, bary
    steps = hull.neighbors.reshape(-1)
    todo = None  # all points (no gather on the first step)
    current = np.asarray(current, dtype=np.int64)
    for _ in range(MAX_WALK):
        if todo is None:
            b = _barycentric(hull, current, xs[0], xs[1], xs[2])
        else:
            if not todo.size:
                break
            b = _barycentric(hull, current, xs[0].take(todo), xs[1].take(todo), xs[2].take(todo))
        hit = b[0] >= -INSIDE_TOLERANCE  # NaN (a flat tetrahedron) is never a hit
        for k in (1, 2, 3):
            hit &= b[k] >= -INSIDE_TOLERANCE
        miss = np.flatnonzero(~hit)
        bm = b[:, miss]
        worst = np.argmin(bm, axis=0)  # NaN gives its index; its step is not taken below
        low = np.take_along_axis(bm, worst[None, :], axis=0)[0]
        cur_miss = current[miss]
        step = steps.take(cur_miss * 4 + worst)
        walkable = ~np.isnan(low)
        left = walkable & (step < 0)
        go = walkable & (step >= 0)  # a flat tetrahedron stops the walk: _search_all
        if todo is None:  # the first step covers every point: whole-array writes
            found = np.where(hit, current, -1)
            bary = b  # columns of points not found here are overwritten below or never read
            outside[miss[left]] = True
            todo = miss[go]
        else:
            at = todo[hit]
            found[at] = current[hit]
            bary[:, at] = b[:, hit]
            outside[todo[miss[left]]] = True
            todo = todo[miss[go]]
        current = step[go]
    return found, outside, bary


def _search_all(hull: PaletteHull, x: np.ndarray) -> np.ndarray:
    """Tetrahedron of each point ``(n, 3)`` by testing every tetrahedron (the walk's few leftovers); -1: none."""
    found = np.full(x.shape[0], -1, dtype=np.int64)
    every = np.arange(hull.simplices.shape[0])
    for i in range(x.shape[0]):
        b = _barycentric(hull, every, *(np.full(every.size, x[i, c]) for c in range(3)))
        ok = np.flatnonzero(np.all(b >= -INSIDE_TOLERANCE, axis=0))  # NaN (flat) fails
        if ok.size:
            found[i] = ok[0]
    return found


def _closest_on_segments(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segments ``a``-``b`` ``(F, 3)`` to points ``x`` ``(n, 1, 3)``: (squared distance, t)."""
    ab = b - a
    denom = np.maximum(np.einsum("fc,fc->f", ab, ab), 1e-300)
    t = np.clip(np.einsum("nfc,fc->nf", x - a, ab) / denom, 0.0, 1.0)
    p = a + t[..., None] * ab
    return np.einsum("nfc,nfc->nf", x - p, x - p), t


def _project_to_hull(hull: PaletteHull, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest hull point of each ``x`` ``(n, 3)``: its (n, 3) vertex indices, (n, 3) weights and distance."""
    tri = hull.hull_triangles
    a, b, c = (hull.points[tri[:, k]] for k in range(3))  # (F, 3) each
    e0, e1 = b - a, c - a
    d00 = np.einsum("fc,fc->f", e0, e0)
    d01 = np.einsum("fc,fc->f", e0, e1)
    d11 = np.einsum("fc,fc->f", e1, e1)
    det = d00 * d11 - d01 * d01
    ok = det > 1e-24
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    verts = np.empty((x.shape[0], 3), dtype=np.int64)
    weights = np.empty((x.shape[0], 3), dtype=np.float64)
    dist = np.empty(x.shape[0], dtype=np.float64)
    for s in range(0, x.shape[0], _PROJECT_BLOCK):
        p = x[s : s + _PROJECT_BLOCK, None, :]  # (m, 1, 3)
        m = p.shape[0]
        r = p - a  # (m, F, 3)
        r0 = np.einsum("mfc,fc->mf", r, e0)
        r1 = np.einsum("mfc,fc->mf", r, e1)
        v = (d11 * r0 - d01 * r1) * inv
        w = (d00 * r1 - d01 * r0) * inv
        u = 1.0 - v - w
        inside = ok & (u >= 0) & (v >= 0) & (w >= 0)
        q = a + v[..., None] * e0 + w[..., None] * e1
        d_face = np.where(inside, np.einsum("mfc,mfc->mf", p - q, p - q), np.inf)
        d_ab, t_ab = _closest_on_segments(p, a, b)
        d_bc, t_bc = _closest_on_segments(p, b, c)
        d_ca, t_ca = _closest_on_segments(p, c, a)
        cand = np.stack([d_face, d_ab, d_bc, d_ca], axis=-1)  # (m, F, 4)
        flat = cand.reshape(m, -1)
        best = np.argmin(flat, axis=1)  # first minimum: deterministic tie-break
        f, kind = best // 4, best % 4
        rows = np.arange(m)
        wt = np.zeros((m, 3), dtype=np.float64)
        uu, vv, ww = u[rows, f], v[rows, f], w[rows, f]
        sel = kind == 0
        wt[sel] = np.stack([uu[sel], vv[sel], ww[sel]], axis=1)
        for k_kind, tt, (i0, i1) in ((1, t_ab, (0, 1)), (2, t_bc, (1, 2)), (3, t_ca, (2, 0))):
            sel = kind == k_kind
            tv = tt[rows[sel], f[sel]]
            wt[sel, i0] = 1.0 - tv
            wt[sel, i1] = tv
        verts[s : s + m] = tri[f]
        weights[s : s + m] = wt
        dist[s : s + m] = np.sqrt(flat[rows, best])
    return verts, weights, dist


def decompose_albedo(albedo: np.ndarray, palette_rgb: np.ndarray | None = None) -> PaletteDecomposition:
    """Palette indices and weights of every texel of a linear Rec.709 albedo image.

    Parameters
    ----------
    albedo
        ``(..., 3)`` linear Rec.709 albedo (unitless reflectance, any float dtype; e.g. the ``albedo`` pass).
    palette_rgb
        ``(P, 3)`` palette colours (default: the reflectance palette, whose spectra
        :func:`ccnord_usd.spectral.reflectances.load_palette_spectra` gives in the same order).

    Returns
    -------
    PaletteDecomposition
        ``(..., 4)`` indices and weights, ``(...)`` outside flags and distances (module docstring: black,
        outside-the-hull and exactness rules).

    Raises
    ------
    ValueError
        When ``albedo`` does not end in 3 channels or holds NaN or infinite values.
    """
    a = np.asarray(albedo)
    if a.ndim < 1 or a.shape[-1] != 3:
        raise ValueError(f"albedo must be (..., 3), got shape {a.shape}")
    shape = a.shape[:-1]
    n = int(np.prod(shape, dtype=np.int64))
    flat = a.reshape(n, 3)
    xs = np.empty((3, n), dtype=np.float64)  # one contiguous row per channel
    for c in range(3):
        xs[c] = flat[:, c]
    if not np.isfinite(xs).all():
        bad = int((~np.isfinite(xs)).any(axis=0).sum())
        raise ValueError(f"albedo holds {bad} texel(s) with NaN or infinite values")
    hull = palette_hull(palette_rgb)
    x = xs.T  # (n, 3) view
    simplex, left, bary_t = _lookup(hull, xs)
    missing = np.flatnonzero((simplex < 0) & ~left)
    if missing.size:  # a flat tetrahedron on the way, or more than MAX_WALK steps
        simplex[missing] = _search_all(hull, x[missing])
        again = missing[simplex[missing] >= 0]
        bary_t[:, again] = _barycentric(hull, simplex[again], xs[0, again], xs[1, again], xs[2, again])
    np.clip(bary_t, 0.0, None, out=bary_t)  # coordinates >= -1e-9 on shared faces; their sum stays 1 within 4e-9
    inside = simplex >= 0
    where = np.where(inside, simplex, 0)
    indices = hull.palette_indices.take(where, axis=0)  # (n, 4) int32
    bary = np.empty((n, MAX_ENTRIES), dtype=np.float64)
    np.multiply(bary_t.T, hull.palette_vertex.take(where, axis=0), out=bary)  # black carries no spectrum
    outside = ~inside
    distance = np.zeros(n, dtype=np.float64)
    out = np.flatnonzero(outside)
    if out.size:
        v3, w3, d = _project_to_hull(hull, x[out])
        indices[out, :3] = np.maximum(v3 - 1, 0)
        indices[out, 3] = 0
        bary[out, :3] = w3 * (v3 != 0)
        bary[out, 3] = 0.0
        distance[out] = d
    black = np.flatnonzero((xs[0] == 0.0) & (xs[1] == 0.0) & (xs[2] == 0.0))
    bary[black] = 0.0  # exact black: every weight 0 (also when a face's rounding gave a palette entry 1e-17)
    total = bary.sum(axis=1)
    over = np.flatnonzero(total > 1.0)  # clipping and rounding (<= 4e-9): keep sum <= 1 exactly
    bary[over] *= (1.0 - 1e-15) / total[over, None]  # the product's rounding cannot reach 1 + ulp again
    return PaletteDecomposition(indices=indices.reshape(*shape, MAX_ENTRIES), weights=bary.reshape(*shape, MAX_ENTRIES),
                                outside=outside.reshape(shape), distance=distance.reshape(shape))
