"""Local surface reflectance statistics (LSRS, Gao et al. 2014).

Follows the authors' ``spatial_adaption_edge.m`` and their demo.  The block
size ``S`` is made odd (``S + 1`` when even: the default 100 gives 101 x 101
blocks).  The image is tiled from its top-left corner with ``S x S`` blocks;
the ``H mod S`` rows at the bottom and the ``W mod S`` columns at the right
form smaller edge blocks (and a corner block).  In each block the
per-channel maximum is the local white, so the local surface reflectance of
a pixel is ``R_c = I_c / max_block I_c`` (0 in a block whose maximum is 0),
and the illuminant is ``e_c = sum I_c / sum R_c``.  Computed exactly from
per-block sums and maxima, in float64.  Special cases of the reference:
``S > min(H, W)``: one block, the whole image (``e`` = the channel maxima,
White Patch); ``S <= 1``: ``R = 1`` (``e`` = the channel means, Gray World).

Negative pixels (noise) stay signed (the shared policy,
:mod:`ccnord_usd.constancy._image`: sums are linear in them and the reference
uses them signed too).
Deviations (kept): the optional user ``mask`` removes pixels from both the
sums and the block maxima; ``saturation_level`` (default ``None``, as the
reference) can do the same for saturated pixels; a channel whose maximum is 0
over the whole image gives 0, not 0/0.

References
----------
S. Gao, W. Han, K. Yang, C. Li, Y. Li, "Efficient Color Constancy with Local
Surface Reflectance Statistics", ECCV 2014.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy._image import as_mask, finish, saturated_pixels, signed_planes64


def block_size(patch_size: int) -> int:
    """The block size the reference uses: ``patch_size`` made odd (``+ 1`` when even)."""
    s = int(patch_size)
    return s + 1 if s % 2 == 0 else s


def _region_stats(arr: np.ndarray, bh: int, bw: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-block sums and maxima of a (C, nh*bh, nw*bw) region tiled by bh x bw blocks: (C, nh*nw) each."""
    c, h, w = arr.shape
    if h == 0 or w == 0:
        return np.zeros((c, 0)), np.zeros((c, 0))
    v = arr.reshape(c, h // bh, bh, w // bw, bw)
    return v.sum(axis=(2, 4)).reshape(c, -1), v.max(axis=(2, 4)).reshape(c, -1)


def block_sums_and_maxima(img: np.ndarray, s: int) -> tuple[np.ndarray, np.ndarray]:
    """Sums and maxima of the reference's blocks of a (3, H, W) image: full ``s x s`` blocks, then edge blocks."""
    _, h, w = img.shape
    nh, nw = h // s, w // s
    hf, wf = nh * s, nw * s
    parts = [
        _region_stats(img[:, :hf, :wf], s, s),  # full blocks
        _region_stats(img[:, :hf, wf:], s, w - wf) if w > wf else None,  # right edge blocks
        _region_stats(img[:, hf:, :wf], h - hf, s) if h > hf else None,  # bottom edge blocks
        _region_stats(img[:, hf:, wf:], h - hf, w - wf) if h > hf and w > wf else None,  # corner
    ]
    parts = [p for p in parts if p is not None]
    return np.concatenate([p[0] for p in parts], axis=1), np.concatenate([p[1] for p in parts], axis=1)


def lsrs(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    patch_size: int = 100,
    saturation_level: float | None = None,
) -> np.ndarray:
    """LSRS estimate (unit-norm RGB).

    Parameters
    ----------
    patch_size
        Local patch size in pixels (>= 1); made odd as in the reference.
    saturation_level
        ``None`` (default, as the reference): every pixel counts.  A number:
        pixels whose largest channel reaches it are removed.
    """
    if patch_size < 1:
        raise ValueError(f"patch_size must be >= 1, got {patch_size}")
    img, _, arr = signed_planes64(image)  # float64 / 2**k (exact), signed; read-only (shared)
    if not float(img.max()) > 0.0:
        return finish(np.zeros(3))  # black (or everywhere negative) image
    if mask is not None or saturation_level is not None:
        keep = as_mask(mask, arr.shape[:2])
        if saturation_level is not None:
            keep &= ~saturated_pixels(arr, saturation_level)
        if keep.any() and not keep.all():
            img = img * keep  # removed pixels count in neither the sums nor the block maxima
    s = block_size(patch_size)
    _, h, w = img.shape
    if s > min(h, w):
        sums, maxs = _region_stats(img, h, w)  # one block: the whole image
    elif s <= 1:
        return finish(img.reshape(3, -1).mean(axis=1))  # R = 1: Gray World
    else:
        sums, maxs = block_sums_and_maxima(img, s)
    refl = np.divide(sums, maxs, out=np.zeros_like(sums), where=maxs != 0.0)
    num = img.reshape(3, -1).sum(axis=1)
    den = refl.sum(axis=1)
    est = np.divide(num, den, out=np.zeros(3), where=den != 0.0)  # finish() sets a negative channel to 0
    return finish(est)
