"""Mean-shifted gray pixels (MSGP, Qian et al. 2019): the largest cluster of gray-pixel colours.

A port of the authors' ``GPconstancy_meanshift.m`` with its angular ranking
(``GetGreyidx_angular.m``) and mean shift (``angular_HGMeanShiftCluster_betterinit.m``,
kernel ``'flatangle'``), settings of ``MSGP_example.m``:

1. Gray-pixel map: per pixel the angle between (|d log R|, |d log G|, |d log B|)
   (``DerivGauss.m``, sigma 0.5) and (1, 1, 1); flat pixels get the largest
   angle; 7x7 mean filter (wrap-around).  *Then* the masked pixels (saturated:
   max channel >= 0.95, dark: sum <= 8/255, outside the user mask) get the
   map's largest value: masking comes after the filter, as in the reference.
2. Candidates: with ``N = floor(npre_percent * H * W / 100)``, every pixel whose
   value is <= the N-th smallest, in column-major order; if that is more than
   N (ties), every ``floor(count / N)``-th of them.  All-zero pixels are
   dropped; the rest are divided by their largest channel value.
3. Mean shift, seeded from the grayest unvisited candidate until every
   candidate has been visited.  A candidate ``p`` is in the window of the mean
   ``m`` when ``angle(m, p) * |m - p|^2 < 0.01 * bandwidth``; the new mean is the
   unit mean of the window's unit vectors; a seed stops when ``|m' - m| *
   angle(m', m) < 1e-3 * bandwidth`` and merges with the first earlier cluster
   with ``|m - c| * angle(m, c) < bandwidth / 2``.  Each window votes for its
   points; a point belongs to the cluster with the most votes (the first on
   ties).
4. The estimate is the mean RGB of the cluster with the most points.

Everything runs in float64 on the image as given (the ranking is decided by
tiny differences; float32 changes which pixels are candidates).

Deliberate deviations from the reference (measured in ``docs/benchmark.md``):

* a window that holds no point (a dark, isolated mean: the reference's mean
  becomes NaN and its ``while true`` loop never ends) ends that seed at its
  last mean, which then merges or becomes a cluster as a converged one would;
* a seed stops after ``max_iterations`` (the reference has no bound);
* negative pixels (noise) follow the project's policy (the reference takes the
  logarithm of a negative number and fails); at least one candidate on tiny
  images (the reference indexes element 0); neutral if every candidate is black.

References
----------
Y. Qian, S. Pertuz, J. Nikkanen, J.-K. Kamarainen, J. Matas, "Revisiting Gray
Pixel for Statistical Illumination Estimation", VISAPP 2019.
K.-F. Yang, S.-B. Gao, Y.-J. Li, "Efficient illuminant estimation for color
constancy using grey pixels", CVPR 2015.
Code: github.com/yanlinqian/Mean-shifted-Gray-Pixel (``greypixel``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ccnord_usd.constancy._image import as_mask, channel_max, channel_sum, finish
from ccnord_usd.constancy.methods._grayness import (
    ReferenceOrderGrayness,
    angular_grayness,
    gray_pixel_planes,
    grayest_threshold,
    log_planes,
    number_of_gray_pixels,
)

#: ``uint16`` vote counters of the reference saturate here.
_VOTE_MAX = 65535


@dataclass(frozen=True)
class MeanShiftResult:
    """Clusters of :func:`angular_mean_shift`.

    Attributes
    ----------
    labels
        (N,) cluster index of every point (0-based; the cluster with most votes).
    centres
        (K, 3) cluster centres.
    seeds
        Number of seeds run.
    iterations
        Largest number of iterations of one seed.
    empty_windows
        Seeds ended by an empty window (where the reference never terminates).
    """

    labels: np.ndarray
    centres: np.ndarray
    seeds: int
    iterations: int
    empty_windows: int


def _unit(v: np.ndarray) -> np.ndarray:
    """``normc`` of one 3-vector (a zero vector stays zero)."""
    n = math.sqrt(float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
    return v / n if n > 0.0 else v.copy()


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    """``real(acos(dot(a, b)))``: 0 for a dot product just above 1."""
    d = float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])
    return math.acos(min(1.0, max(-1.0, d)))


def _distance(a: np.ndarray, b: np.ndarray) -> float:
    """The reference's cluster distance ``|a - b| * angle(a, b)``."""
    diff = a - b
    return math.sqrt(float(diff @ diff)) * _angle(a, b)


class _Window:
    """Exact window test of the reference, evaluated only on points that can pass it.

    A point ``p`` at angle ``t`` from the mean ``m`` has ``|m - p|^2 >= |m|^2
    sin^2 t`` (for ``t < pi / 2``), so ``t * |m|^2 * sin^2 t < band`` is
    necessary.  Points outside a slightly widened cone are skipped; the rest
    get the reference's arithmetic, so the result is the same as testing all.
    """

    def __init__(self, points: np.ndarray, band_sq: float) -> None:
        self.p = np.ascontiguousarray(points.T)  # (3, N)
        sq = self.p * self.p
        self.unit = self.p / np.sqrt(sq[0] + sq[1] + sq[2])
        self.band_sq = band_sq
        self._cos_cache: dict[float, float] = {}

    def _cos_bound(self, mean_sq: float) -> float:
        """Cosine below which no point can be inside the window of a mean with ``|m|^2 = mean_sq``."""
        key = round(mean_sq, 12)
        if key in self._cos_cache:
            return self._cos_cache[key]
        limit = self.band_sq / mean_sq if mean_sq > 0.0 else math.inf
        if limit >= math.pi / 2.0:
            bound = -2.0  # no pruning: every point is tested
        else:
            lo, hi = 0.0, math.pi / 2.0  # t sin^2 t is increasing on [0, pi/2]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if mid * math.sin(mid) ** 2 < limit:
                    lo = mid
                else:
                    hi = mid
            bound = math.cos(min(math.pi / 2.0, hi * 1.01 + 1e-9)) - 1e-9
        self._cos_cache[key] = bound
        return bound

    def inside(self, mean: np.ndarray) -> np.ndarray:
        """Indices (ascending) of the points with ``angle(m, p) * |m - p|^2 < band``."""
        mn = _unit(mean)
        bound = self._cos_bound(float(mean @ mean))
        u = self.unit  # testing every point is faster than a k-d tree here (windows hold ~1000 points)
        dot = u[0] * mn[0]
        dot += u[1] * mn[1]
        dot += u[2] * mn[2]
        cand = keep = np.flatnonzero(dot >= bound)
        if cand.size == 0:
            return cand
        p = self.p[:, cand]
        d0, d1, d2 = mean[0] - p[0], mean[1] - p[1], mean[2] - p[2]
        eu = d0 * d0 + d1 * d1 + d2 * d2
        ang = np.arccos(np.minimum(dot[keep], 1.0))
        return cand[ang * eu < self.band_sq]


def angular_mean_shift(
    points: np.ndarray, greyness: np.ndarray, bandwidth: float, *, max_iterations: int = 1000
) -> MeanShiftResult:
    """Qian et al.'s angular mean shift (``'flatangle'`` kernel) with the seeding by grayness.

    Parameters
    ----------
    points
        (N, 3) float64 points, none all-zero (RGB divided by the largest value).
    greyness
        Seed priority: the grayest (smallest) unvisited point seeds next (first
        in order on ties).  Only the first N values are used, as in the reference.
    bandwidth
        The reference's bandwidth (window ``angle * |m - p|^2 < 0.01 * bandwidth``).
    max_iterations
        Bound on the iterations of one seed (the reference has none).

    Returns
    -------
    MeanShiftResult
        Always terminates: every seed visits at least itself.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    if n == 0:
        raise ValueError("angular_mean_shift needs at least one point")
    band_sq = 0.01 * float(bandwidth)
    stop = 1e-3 * float(bandwidth)
    window = _Window(pts, band_sq)
    order = np.argsort(np.asarray(greyness, dtype=np.float64)[:n], kind="stable")
    visited = np.zeros(n, dtype=bool)
    centres: list[np.ndarray] = []
    # per cluster: the points that voted (sorted), their votes (saturating like the reference's uint16)
    # and its member count (the reference's numel(clustMembsCell{c}): with repeats until a first merge)
    votes: list[tuple[np.ndarray, np.ndarray]] = []
    member_count: list[int] = []
    scratch = np.zeros(n, dtype=np.int64)  # dense accumulator, all zero between uses
    seeds = most_iterations = empty = 0
    ptr = 0
    while True:
        while ptr < n and visited[order[ptr]]:
            ptr += 1
        if ptr == n:
            break
        seeds += 1
        mean = pts[order[ptr]].copy()
        n_members = 0
        old = mean
        for it in range(1, int(max_iterations) + 1):
            inside = window.inside(mean)
            old = _unit(mean)
            if inside.size == 0:
                mean = old  # the reference's mean would be NaN here, forever
                empty += 1
                most_iterations = max(most_iterations, it)
                break
            scratch[inside] += 1
            n_members += inside.size
            visited[inside] = True
            u = window.unit[:, inside]
            mean = _unit(u.sum(axis=1) / inside.size)
            most_iterations = max(most_iterations, it)
            diff = mean - old
            if math.sqrt(float(diff @ diff)) * _angle(mean, old) < stop:
                break
        merge = next((c for c in range(len(centres)) if _distance(mean, centres[c]) < bandwidth / 2.0), -1)
        if merge >= 0:
            nc, no = n_members, member_count[merge]
            centres[merge] = mean * (nc / (nc + no)) + old * (no / (nc + no))
            old_idx, old_cnt = votes[merge]
            scratch[old_idx] += old_cnt
            idx = np.flatnonzero(scratch)
            votes[merge] = (idx, np.minimum(scratch[idx], _VOTE_MAX))
            member_count[merge] = idx.size  # unique([old members, new members])
        else:
            idx = np.flatnonzero(scratch)
            centres.append(mean)
            votes.append((idx, np.minimum(scratch[idx], _VOTE_MAX)))
            member_count.append(n_members)
        scratch[idx] = 0
    labels = np.zeros(n, dtype=np.int64)
    best = np.zeros(n, dtype=np.int64)
    for c, (idx, cnt) in enumerate(votes):
        win = cnt > best[idx]
        best[idx[win]] = cnt[win]
        labels[idx[win]] = c
    return MeanShiftResult(labels, np.array(centres), seeds, most_iterations, empty)


def msgp(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    npre_percent: float = 1.0,
    bandwidth: float = 0.1,
    max_iterations: int = 1000,
    saturation_level: float | None = 0.95,
    dark_level: float = 8.0 / 255.0,
) -> np.ndarray:
    """MSGP estimate (unit-norm RGB).

    Parameters
    ----------
    image
        (H, W, 3) linear RGB, white level 1 (the thresholds are absolute).
        NaN / Inf raise :class:`~ccnord_usd.constancy._image.InvalidImageError`.
    mask
        Optional (H, W) boolean, True where a pixel may be used.
    npre_percent
        Percentage of pixels that are mean-shift candidates (1 %).
    bandwidth
        Mean-shift bandwidth in the reference's units (0.1).
    max_iterations
        Bound on the iterations of one mean-shift seed.
    saturation_level, dark_level
        Masks: max channel >= saturation_level (None: off), channel sum <= dark_level.

    Returns
    -------
    numpy.ndarray
        (3,) float64 unit vector; neutral for a black image.
    """
    if not 0 < npre_percent <= 100:
        raise ValueError(f"npre_percent must be in (0, 100], got {npre_percent}")
    if not bandwidth > 0:
        raise ValueError(f"bandwidth must be > 0, got {bandwidth}")
    if int(max_iterations) < 1:
        raise ValueError(f"max_iterations must be >= 1, got {max_iterations}")
    img = gray_pixel_planes(image)  # (3, H, W) float64, non-negative
    rgb, greyness = msgp_candidates(
        img, mask, npre_percent=npre_percent, saturation_level=saturation_level, dark_level=dark_level
    )
    if rgb.shape[0] == 0:
        return finish(np.zeros(3))
    result = angular_mean_shift(rgb / rgb.max(), greyness, bandwidth, max_iterations=max_iterations)
    counts = np.bincount(result.labels)
    return finish(rgb[result.labels == int(np.argmax(counts))].mean(axis=0))


def masked_gray_pixel_map(
    planes: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    saturation_level: float | None = 0.95,
    dark_level: float = 8.0 / 255.0,
) -> np.ndarray:
    """MSGP's gray-pixel map of (3, H, W) float64 planes: filtered first, then masked.

    :func:`~ccnord_usd.constancy.methods._grayness.angular_grayness` (7x7 mean
    filter included), then the masked pixels (outside ``mask``, max channel >=
    ``saturation_level``, sum <= ``dark_level``) set to the map's largest value.
    Unmasked pixels keep their values, however close to a masked one they are
    (``GPconstancy_meanshift.m`` masks after ``GetGreyidx_angular.m`` filtered).
    """
    excluded = ~as_mask(mask, planes.shape[1:])
    if saturation_level is not None:
        excluded |= channel_max(planes) >= saturation_level
    excluded |= channel_sum(planes) <= dark_level
    angle = angular_grayness(planes)
    if excluded.any():
        angle[excluded] = angle.max()
    return angle


def candidate_indices(values: np.ndarray, k: int) -> np.ndarray:
    """The reference's candidate pixels: every ``values <= k-th smallest``, thinned to about ``k``.

    ``values`` is the map in MATLAB's column-major pixel order.  Returns the
    ascending indices of the values <= the ``k``-th smallest; if there are more
    than ``k`` of them (ties), every ``floor(count / k)``-th, from the first.
    """
    threshold = grayest_threshold(values, k)
    chosen = np.flatnonzero(values <= threshold)
    if chosen.size > k:
        chosen = chosen[:: chosen.size // k]
    return chosen


def reference_gray_pixel_map(
    planes: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    k: int,
    saturation_level: float | None = 0.95,
    dark_level: float = 8.0 / 255.0,
) -> np.ndarray:
    """:func:`masked_gray_pixel_map` with the reference's own round-off where it decides the candidates.

    The map is computed fast everywhere, then recomputed in the reference's
    summation order (:class:`~ccnord_usd.constancy.methods._grayness.ReferenceOrderGrayness`)
    at every unmasked pixel within a margin of the ``k``-th smallest value, and
    at the pixels that hold the maxima (the value of flat and of masked
    pixels).  The margin grows until it exceeds the largest change seen, so the
    ``k`` smallest values, their order and ties are the reference's.
    """
    excluded = ~as_mask(mask, planes.shape[1:])
    if saturation_level is not None:
        excluded |= channel_max(planes) >= saturation_level
    excluded |= channel_sum(planes) <= dark_level
    logs = log_planes(planes)
    fast, fast_raw = angular_grayness(planes, unfiltered=True, logs=logs)
    ref = ReferenceOrderGrayness(planes, logs=logs)
    del logs
    top = float(fast_raw.max())
    r, c = np.nonzero(fast_raw >= top - 1e-9 * max(1.0, top))
    ref.flat_value = float(ref.raw_angle_at(r, c)[0].max())
    top = float(fast.max())
    out = fast.copy()
    out[excluded] = top
    kth = grayest_threshold(out, k)
    margin = 1e-9 + 1e-2 * abs(kth)
    if excluded.any() and kth + 4.0 * margin >= top - 1e-9 * max(1.0, top):
        # masked pixels can be candidates: their value (the map's maximum) in the reference's order too
        r, c = np.nonzero(fast >= top - 1e-9 * max(1.0, top))
        out[excluded] = float(ref.filtered_at(r, c).max())
        kth = grayest_threshold(out, k)
    while True:
        rows, cols = np.nonzero(~excluded & (out <= kth + 2.0 * margin))
        exact = ref.filtered_at(rows, cols)
        change = float(np.abs(exact - out[rows, cols]).max()) if rows.size else 0.0
        if change <= margin or rows.size == 0:
            break
        margin = 2.0 * change
    out[rows, cols] = exact
    return out


def msgp_candidates(
    planes: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    npre_percent: float = 1.0,
    saturation_level: float | None = 0.95,
    dark_level: float = 8.0 / 255.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The mean-shift input of MSGP for (3, H, W) float64 planes.

    Returns
    -------
    rgb, greyness
        (n, 3) RGB of the candidates that are not all-zero, in column-major
        pixel order, and the map values of *all* candidates (zeros included:
        the reference pairs them with the points by position, see
        :func:`angular_mean_shift`).
    """
    h, w = planes.shape[1:]
    k = number_of_gray_pixels(npre_percent, h, w)
    angle = reference_gray_pixel_map(planes, mask, k=k, saturation_level=saturation_level, dark_level=dark_level)
    chosen = column_major_candidates(angle, k)  # row-major indices, in MATLAB's column-major pixel order
    rgb = np.stack([planes[c].ravel()[chosen] for c in range(3)], axis=1)
    return rgb[(rgb != 0.0).any(axis=1)], angle.ravel()[chosen]


def column_major_candidates(values: np.ndarray, k: int) -> np.ndarray:
    """:func:`candidate_indices` of ``values.ravel(order="F")`` (an (H, W) map), as row-major flat indices.

    The same pixels in the same (column-major) order, without transposing the map: the ``k``-th
    smallest value does not depend on the order, and only the pixels at or below it (about ``k``,
    more on ties) are sorted into column-major order before the thinning.
    """
    h, w = values.shape
    flat = np.ascontiguousarray(values).ravel()
    below = np.flatnonzero(flat <= grayest_threshold(flat, k))
    rows, cols = np.divmod(below, w)
    chosen = below[np.argsort(cols * h + rows, kind="stable")]
    if chosen.size > k:
        chosen = chosen[:: chosen.size // k]
    return chosen
