"""PCA-based illuminant estimation (Cheng, Prasad and Brown 2014).

Follows the authors' ``illuminantEstimator.m``: every pixel (black and
saturated ones included) is projected on the Gray World direction (the unit
mean colour of those pixels); pixels are ranked by projection (a stable
ascending sort of the pixels in MATLAB's column-major order); the first
``ceil(n p / 100)`` (dark) and the pixels from rank ``floor(n (100 - p) / 100)``
(1-based) to the end (bright; one more than the dark set when ``n p / 100`` is
not an integer) are kept; the estimate is the absolute value, component by
component, of the principal eigenvector of ``X^T X`` of those pixels (no mean
centring).  Default ``p = 3.5``.

Numerics: float64 throughout, since the selection is decided by small
differences between projections; an image with huge or tiny values is
divided by a power of two (exact) so that ``X^T X`` cannot overflow.  Ties at the selection boundaries are
resolved as MATLAB's stable sort resolves them.  Negative pixels (noise) stay
signed (the shared policy, :mod:`ccnord_usd.constancy._image`: projections and
``X^T X`` are linear in them; the reference does the same and takes ``abs()`` of
the eigenvector).

Deviations (kept): the optional user ``mask`` removes pixels before ranking
(the reference's ``if mask`` never applies a partial mask); ``saturation_level``
(default ``None``, as the reference) can remove saturated pixels; a mask that
removes every pixel falls back to all pixels; tiny images where the bright
start rank would be 0 start at rank 1 (the reference fails).

References
----------
D. Cheng, D. K. Prasad, M. S. Brown, "Illuminant estimation for color
constancy: why spatial-domain methods work and the role of the color
distribution", JOSA A 31(5), 2014.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import as_mask, finish, or_all, saturated_pixels, validated_image_and_peak


def selection_counts(n: int, percent: float) -> tuple[int, int]:
    """(dark count, bright start index 0-based) of ``illuminantEstimator.m`` for ``n`` pixels.

    Dark: the ``ceil(n p / 100)`` smallest projections; bright: ranks
    ``floor(n (100 - p) / 100)`` .. ``n`` (1-based), i.e. from 0-based index
    ``floor(n (100 - p) / 100) - 1`` (at least 0) to the end.
    """
    k_dark = min(n, int(math.ceil(n * percent / 100.0)))
    start = int(math.floor(n * (100.0 - percent) / 100.0)) - 1
    return k_dark, min(max(start, 0), n - 1)


def _stable_end(proj: np.ndarray, k: int, largest: bool, order_key) -> np.ndarray:
    """Indices of the first (``largest=False``) or last ``k`` entries of a stable ascending sort of ``proj``.

    A stable sort orders equal values by position (``order_key(indices)``, MATLAB's
    column-major pixel order), so ties at the boundary go to the earliest pixels
    at the dark end and to the latest at the bright end.  O(n): a partition, not a sort.
    """
    n = proj.size
    if k >= n:
        return np.arange(n)
    if largest:
        kth = proj[np.argpartition(proj, n - k)[n - k :]].min()
        inside = np.flatnonzero(proj > kth)
    else:
        kth = proj[np.argpartition(proj, k - 1)[:k]].max()
        inside = np.flatnonzero(proj < kth)
    tied = np.flatnonzero(proj == kth)
    need = k - inside.size
    if tied.size > need:
        key = order_key(tied)
        order = np.argsort(key, kind="stable")
        tied = tied[order[tied.size - need :] if largest else order[:need]]
    return np.concatenate([inside, tied])


def _candidates(proj: np.ndarray, k: int, largest: bool) -> np.ndarray | None:
    """Indices of a superset of the ``k`` smallest (largest) projections, or None.

    A threshold is guessed from every 16th value (with margin) and accepted
    only if at least ``k`` values pass it: then every one of the ``k`` extreme
    values passes it too, so the result is exact (the guess only saves time).
    """
    n = proj.size
    sample = proj[::16]
    q = min(sample.size - 1, int(sample.size * (1.5 * k / n)) + 8)
    if q >= sample.size - 1 or 3 * k > n:
        return None
    if largest:
        t = np.partition(sample, sample.size - 1 - q)[sample.size - 1 - q]
        cand = np.flatnonzero(proj >= t)
    else:
        t = np.partition(sample, q)[q]
        cand = np.flatnonzero(proj <= t)
    return cand if cand.size >= k else None


def _fast_selection(proj: np.ndarray, k_dark: int, k_bright: int) -> np.ndarray | None:
    """The dark and bright selections when no tie crosses a selection boundary (else None).

    Without such a tie every stable sort selects the same pixels, so a
    partition (O(n), on candidate subsets) gives the reference's selection.
    """
    parts = []
    for k, largest in ((k_dark, False), (k_bright, True)):
        cand = _candidates(proj, k, largest)
        if cand is None:
            cand = np.arange(proj.size)
        pc = proj[cand]
        m = pc.size
        pick = np.argpartition(pc, m - k if largest else k - 1)
        pick = pick[m - k :] if largest else pick[:k]
        bound = pc[pick].min() if largest else pc[pick].max()
        if np.count_nonzero(pc == bound) != np.count_nonzero(pc[pick] == bound):
            return None  # a tie crosses the boundary: resolve it as MATLAB's stable sort does
        parts.append(cand[pick])
    return np.concatenate(parts)


def pca(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    percent: float = 3.5,
    saturation_level: float | None = None,
) -> np.ndarray:
    """PCA-based estimate (unit-norm RGB).

    Parameters
    ----------
    percent
        Percentage (0, 50] of pixels kept at each end of the projection ranking.
    saturation_level
        ``None`` (default, as the reference): every pixel is ranked.  A number:
        pixels whose largest channel reaches it are removed first.
    """
    if not 0 < percent <= 50:
        raise ValueError(f"percent must be in (0, 50], got {percent}")
    arr, peak = validated_image_and_peak(image)
    if not peak > 0.0:
        return finish(np.zeros(3))  # black image
    h, w = arr.shape[:2]
    x = np.array(arr.transpose(2, 0, 1), dtype=np.float64, order="C").reshape(3, -1)  # (3, N), signed
    if not 1e-100 < peak < 1e100:  # X^T X could overflow or underflow: divide by a power of two (exact)
        x *= math.ldexp(1.0, -math.frexp(peak)[1])
    idx = None
    if mask is not None or saturation_level is not None:
        keep = as_mask(mask, (h, w))
        if saturation_level is not None:
            keep &= ~saturated_pixels(arr, saturation_level)
        keep = or_all(keep)
        if not keep.all():
            idx = np.flatnonzero(keep.ravel())
            x = x[:, idx]
    n = x.shape[1]
    gw = x.sum(axis=1) / n
    gw = gw / math.sqrt(float(gw @ gw))  # Gray World direction
    proj = x[0] * gw[0]
    proj += x[1] * gw[1]
    proj += x[2] * gw[2]

    def matlab_order(i: np.ndarray) -> np.ndarray:
        """Column-major (MATLAB) position of kept pixels ``i``: column * H + row."""
        f = i if idx is None else idx[i]
        return (f % w) * h + f // w

    k_dark, start = selection_counts(n, percent)
    k_bright = n - start
    sel = None
    if k_dark + k_bright < n:
        sel = _fast_selection(proj, k_dark, k_bright)
    if sel is None:
        dark = _stable_end(proj, k_dark, False, matlab_order)
        bright = _stable_end(proj, k_bright, True, matlab_order)
        sel = np.concatenate([dark, bright])  # may overlap on tiny images, as in the reference
    xs = x[:, sel]
    gram = xs @ xs.T
    _, vecs = np.linalg.eigh(gram)
    return finish(np.abs(vecs[:, -1]))
