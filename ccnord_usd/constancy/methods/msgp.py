"""Mean-shifted gray pixels (MSGP, Qian et al. 2019): the mode of the gray-pixel colours.

1. Gray-pixel measure per pixel (Yang et al. 2015, angular form of Qian et al.):
   the angle between (|d log R|, |d log G|, |d log B|) (derivative of Gaussian,
   sigma 0.5) and (1, 1, 1); normalised, flat / saturated (max >= 0.95) / dark
   (sum <= 8/255) / masked pixels set to the largest value; 7x7 box filter.
2. The ``npre_percent`` % (1 %) grayest pixels are the candidates; each is
   represented by its unit RGB direction, weighted by its brightness (sum).
3. Mean shift with a flat kernel of ``bandwidth`` (0.1, chord distance on the
   unit sphere, about 5.7 degrees) from ``n_seeds`` seeds spread evenly over the
   candidates ranked by grayness; the estimate is the weighted mean direction
   of the candidates around the mode with the largest weight.

Termination: every seed's loop is bounded by ``max_iterations``; a seed whose
window holds no weight (a dark, isolated seed: the reference's mean becomes
NaN and its loop never ends) is dropped at once.  If no seed survives, the
estimate is the weighted mean of all candidates (neutral if they are all black).

Seeding is our choice (the reference starts from many candidates); evenly
spread seeds keep the cost bounded at n_seeds x candidates per iteration.

References
----------
Y. Qian, S. Pertuz, J. Nikkanen, J.-K. Kamarainen, J. Matas, "Revisiting Gray
Pixel for Statistical Illumination Estimation", VISAPP 2019.
K.-F. Yang, S.-B. Gao, Y.-J. Li, "Efficient illuminant estimation for color
constancy using grey pixels", CVPR 2015.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.constancy._image import as_mask, as_scaled_planes, channel_max, channel_sum, finish, or_all
from ccnord_usd.constancy.methods._grayness import angular_grayness, box7, smallest


def mean_shift_mode(
    points: np.ndarray,
    weights: np.ndarray,
    seeds: np.ndarray,
    bandwidth: float,
    *,
    max_iterations: int = 100,
    tolerance: float = 1e-3,
) -> tuple[np.ndarray | None, int]:
    """Flat-kernel weighted mean shift on unit vectors; the heaviest mode.

    Parameters
    ----------
    points
        (N, 3) unit vectors.
    weights
        (N,) non-negative weights.
    seeds
        (S, 3) starting unit vectors.
    bandwidth
        Kernel radius (chord distance).
    tolerance
        A seed stops when it moves less than ``tolerance * bandwidth``.

    Returns
    -------
    mode, iterations
        The unit mode with the largest window weight (None if every seed was
        dropped because its window held no weight), and the iterations run
        (always <= ``max_iterations``).
    """
    modes = np.array(seeds, dtype=np.float64, copy=True)
    alive = np.ones(len(modes), dtype=bool)
    moving = alive.copy()
    cos_min = 1.0 - 0.5 * float(bandwidth) ** 2  # chord <= h  <=>  cosine >= 1 - h^2 / 2
    tol = float(tolerance) * float(bandwidth)
    # float32 products over all candidates at once, with numpy's own einsum loops: multithreaded
    # BLAS on these small matrices was 40x slower on a loaded machine (thread wake-ups).
    p32 = np.ascontiguousarray(points.T, dtype=np.float32)  # (3, N)
    wp32 = np.ascontiguousarray(np.column_stack([points * weights[:, None], weights]).T, dtype=np.float32)  # (4, N)
    it = 0
    for it in range(1, int(max_iterations) + 1):
        idx = np.flatnonzero(moving)
        cos = np.einsum("sk,kn->sn", modes[idx].astype(np.float32), p32)  # (S, N)
        win = (cos >= cos_min).astype(np.float32)
        acc = np.einsum("sn,kn->sk", win, wp32).astype(np.float64)  # weighted sums of points, and of weights
        new, wsum = acc[:, :3], acc[:, 3]
        norms = np.sqrt((new * new).sum(axis=1))
        ok = (wsum > 0.0) & (norms > 0.0)
        # a window without weight (dark, isolated seed): drop the seed instead of dividing 0 by 0
        alive[idx[~ok]] = False
        moving[idx[~ok]] = False
        idx, new, norms = idx[ok], new[ok], norms[ok]
        new /= norms[:, None]
        shift = np.sqrt(((new - modes[idx]) ** 2).sum(axis=1))
        modes[idx] = new
        moving[idx[shift <= tol]] = False
        if not moving.any():
            break
    if not alive.any():
        return None, it
    cos = np.einsum("sk,kn->sn", modes[alive].astype(np.float32), p32)
    mass = np.einsum("sn,n->s", (cos >= cos_min).astype(np.float32), wp32[3])
    best = modes[alive][int(np.argmax(mass))]
    return best, it


def msgp(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    npre_percent: float = 1.0,
    bandwidth: float = 0.1,
    n_seeds: int = 32,
    max_iterations: int = 100,
    saturation_level: float | None = 0.95,
    dark_level: float = 8.0 / 255.0,
) -> np.ndarray:
    """MSGP estimate (unit-norm RGB)."""
    if not 0 < npre_percent <= 100:
        raise ValueError(f"npre_percent must be in (0, 100], got {npre_percent}")
    if not bandwidth > 0:
        raise ValueError(f"bandwidth must be > 0, got {bandwidth}")
    img, scale = as_scaled_planes(image)  # float32, divided by the peak: thresholds scale too
    keep = as_mask(mask, img.shape[1:])
    if saturation_level is not None:
        keep &= channel_max(img) < saturation_level / scale
    keep &= channel_sum(img) > dark_level / scale
    angle, flat = angular_grayness(img)
    keep &= ~flat
    keep = or_all(keep)
    top = float(angle.max())
    angle = angle * np.float32(1.0 / top) if top > 0.0 else np.zeros_like(angle)
    angle[~keep] = 1.0
    angle = box7(angle)
    n = angle.size
    k = max(1, int(math.floor(npre_percent * n / 100.0)))
    flat_angle = angle.ravel()
    chosen = smallest(flat_angle, k)
    chosen = chosen[np.argsort(flat_angle[chosen], kind="stable")]  # grayest first
    rgb = img.reshape(3, -1)[:, chosen].T.astype(np.float64)
    peak = float(rgb.max())
    if not peak > 0.0:
        return finish(np.zeros(3))
    rgb = rgb / peak
    weights = rgb.sum(axis=1)
    norms = np.sqrt((rgb * rgb).sum(axis=1))
    ok = norms > 0.0
    points = np.zeros_like(rgb)
    points[ok] = rgb[ok] / norms[ok, None]
    seed_idx = np.unique(np.linspace(0, len(points) - 1, num=min(int(n_seeds), len(points))).round().astype(int))
    seeds = points[seed_idx]
    seeds[~ok[seed_idx]] = 1.0 / math.sqrt(3.0)
    mode, _ = mean_shift_mode(points, weights, seeds, bandwidth, max_iterations=max_iterations)
    if mode is None:
        return finish(rgb.sum(axis=0))
    win = (2.0 - 2.0 * np.einsum("nk,k->n", points, mode)) <= bandwidth**2
    return finish((rgb[win]).sum(axis=0) if win.any() else mode)
