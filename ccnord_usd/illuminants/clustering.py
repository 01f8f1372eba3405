"""k-means clustering of unique illuminants in rg chromaticity, and per-cluster statistics.

Clustering space
----------------
``rg`` chromaticity of the triplets as given: ``r = R / (R + G + B)``,
``g = G / (R + G + B)`` (the L1-normalised triplet without its redundant third
coordinate).  It needs no assumption about the cameras' colour spaces (the paper
clusters the datasets' RGB triplets as given), it is scale-free, and a cluster's
mean is itself a valid, positive illuminant (a convex combination of members).

The k-means is scikit-learn's Lloyd ``KMeans`` with k-means++ seeding, a fixed
``random_state`` and ``n_init``, run single-threaded (so thread scheduling cannot
change float sums), on the points sorted lexicographically (so the result does
not depend on row or file order).  Clusters are then put in a canonical order:
ascending CCT of the centroid (interpreted in the rendering RGB), clusters whose
CCT is undefined last, by descending u.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import colorimetry

#: Number of clusters (the paper's k).
K_CLUSTERS = 18
#: Default k-means settings.
DEFAULT_SEED = 0
DEFAULT_N_INIT = 10
MAX_ITER = 300
TOL = 1e-4
#: Mahalanobis radius beyond which model draws are rejected (cap on the members' own radius).
MAX_DRAW_RADIUS = 3.0
#: Regularisation of a cluster covariance before its Cholesky factor (rg units squared).
COV_EPS = 1e-14
SPACE = "rg"
SPACE_DEFINITION = "r = R/(R+G+B), g = G/(R+G+B) of the datasets' triplets as given (camera raw, no conversion)"


@dataclass(frozen=True)
class ClusterStats:
    """One cluster in rg chromaticity.

    Attributes
    ----------
    index
        Canonical index 0..k-1.
    members
        Number of unique illuminants in the cluster.
    centroid_rg
        Mean (r, g) of the members.
    covariance_rg
        2x2 sample covariance of the members' (r, g) (ddof 1; zero for one member).
    cholesky_rg
        Lower Cholesky factor of ``covariance_rg + COV_EPS * I``: model draws are
        ``centroid_rg + cholesky_rg @ z`` with z standard normal.
    max_radius
        Largest Mahalanobis distance of a member from the centroid (0 for one member).
    """

    index: int
    members: int
    centroid_rg: tuple[float, float]
    covariance_rg: tuple[tuple[float, float], tuple[float, float]]
    cholesky_rg: tuple[tuple[float, float], tuple[float, float]]
    max_radius: float

    @property
    def centroid_rgb(self) -> NDArray[np.float64]:
        """Centroid as a triplet with its largest channel 1."""
        r, g = self.centroid_rg
        return colorimetry.max_normalise(np.array([r, g, 1.0 - r - g]))

    @property
    def draw_radius(self) -> float:
        """Mahalanobis radius used to truncate model draws: ``min(max_radius, MAX_DRAW_RADIUS)``."""
        return min(self.max_radius, MAX_DRAW_RADIUS)


@dataclass(frozen=True)
class ClusterResult:
    """k-means of unique points: canonical labels and statistics."""

    labels: NDArray[np.int64]
    clusters: tuple[ClusterStats, ...]
    inertia: float
    n_iter: int


def l1_to_rg(l1: NDArray[np.float64]) -> NDArray[np.float64]:
    """(r, g) of L1-normalised triplets."""
    return np.ascontiguousarray(np.asarray(l1, dtype=np.float64)[..., :2])


def rg_to_l1(rg: NDArray[np.float64]) -> NDArray[np.float64]:
    """L1-normalised triplets (r, g, 1 - r - g) of rg chromaticities."""
    rg = np.asarray(rg, dtype=np.float64)
    return np.concatenate([rg, 1.0 - rg[..., :1] - rg[..., 1:2]], axis=-1)


def cluster_statistics(rg: NDArray[np.float64], index: int) -> ClusterStats:
    """Statistics of one cluster's member chromaticities (n >= 1 rows)."""
    n = rg.shape[0]
    if n == 0:
        raise ValueError("empty cluster")
    mean = rg.mean(axis=0)
    if n > 1:
        d = rg - mean
        cov = d.T @ d / (n - 1)
    else:
        cov = np.zeros((2, 2))
    cov = 0.5 * (cov + cov.T)
    chol = np.linalg.cholesky(cov + COV_EPS * np.eye(2))
    if n > 1:
        z = np.linalg.solve(chol, (rg - mean).T)
        radius = float(np.sqrt((z**2).sum(axis=0)).max())
    else:
        radius = 0.0
    return ClusterStats(
        index=index,
        members=int(n),
        centroid_rg=(float(mean[0]), float(mean[1])),
        covariance_rg=((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
        cholesky_rg=((float(chol[0, 0]), 0.0), (float(chol[1, 0]), float(chol[1, 1]))),
        max_radius=radius,
    )


def _canonical_order(centroids_rg: NDArray[np.float64]) -> NDArray[np.int64]:
    """Cluster order: ascending centroid CCT; undefined CCT last, by descending u."""
    rgb = colorimetry.max_normalise(rg_to_l1(centroids_rg))
    uv = colorimetry.rgb_to_uv(rgb)
    cct = colorimetry.uv_to_CCT_Duv(uv)[:, 0]
    undefined = ~np.isfinite(cct)
    primary = np.where(undefined, 0.0, cct)
    secondary = np.where(undefined, -uv[:, 0], 0.0)
    return np.lexsort((secondary, primary, undefined)).astype(np.int64)


def kmeans_rg(
    l1: NDArray[np.float64],
    k: int = K_CLUSTERS,
    seed: int = DEFAULT_SEED,
    n_init: int = DEFAULT_N_INIT,
    what: str = "illuminants",
) -> ClusterResult:
    """k-means of unique L1-normalised illuminants in rg chromaticity.

    Parameters
    ----------
    l1
        (m, 3) unique, L1-normalised, non-negative triplets (see ``loaders.pool_unique``).
    k, seed, n_init
        Number of clusters, scikit-learn ``random_state`` and ``n_init``.
    what
        What the points are, for error messages (e.g. the file names).

    Returns
    -------
    ClusterResult
        Labels in canonical cluster order, per-cluster statistics.

    Raises
    ------
    InputError
        Fewer than ``k`` unique points, or a cluster that ends empty.
    """
    from sklearn.cluster import KMeans
    from threadpoolctl import threadpool_limits

    rg = l1_to_rg(l1)
    m = rg.shape[0]
    if m < k:
        raise InputError(f"{what}: {m} unique illuminant(s), k-means with k = {k} needs at least {k}")
    order_in = np.lexsort((rg[:, 1], rg[:, 0]))
    pts = rg[order_in]
    km = KMeans(n_clusters=k, init="k-means++", n_init=n_init, random_state=seed, algorithm="lloyd", max_iter=MAX_ITER, tol=TOL)
    with threadpool_limits(limits=1):
        km.fit(pts)
    labels_sorted = np.asarray(km.labels_, dtype=np.int64)
    labels = np.empty(m, dtype=np.int64)
    labels[order_in] = labels_sorted
    counts = np.bincount(labels, minlength=k)
    if np.any(counts == 0):
        raise InputError(f"{what}: k-means left {int(np.sum(counts == 0))} of {k} clusters empty (too few distinct illuminants)")
    means = np.stack([rg[labels == j].mean(axis=0) for j in range(k)])
    order = _canonical_order(means)
    new_label = np.empty(k, dtype=np.int64)
    new_label[order] = np.arange(k)
    labels = new_label[labels]
    clusters = tuple(cluster_statistics(rg[labels == j], j) for j in range(k))
    inertia = float(sum(((rg[labels == j] - np.array(c.centroid_rg)) ** 2).sum() for j, c in enumerate(clusters)))
    return ClusterResult(labels=labels, clusters=clusters, inertia=inertia, n_iter=int(km.n_iter_))
