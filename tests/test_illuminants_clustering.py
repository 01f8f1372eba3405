"""k-means in rg chromaticity and per-cluster statistics, checked against hand-worked values (issue 16)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import clustering
from ccnord_usd.illuminants.clustering import (
    COV_EPS,
    MAX_DRAW_RADIUS,
    cluster_statistics,
    kmeans_rg,
    l1_to_rg,
    rg_to_l1,
)


def test_rg_and_l1_are_inverse():
    l1 = np.array([[0.5, 0.3, 0.2], [0.2, 0.2, 0.6]])
    rg = l1_to_rg(l1)
    assert rg.shape == (2, 2) and rg.flags.c_contiguous and rg.dtype == np.float64
    assert np.array_equal(rg, [[0.5, 0.3], [0.2, 0.2]])
    back = rg_to_l1(rg)
    np.testing.assert_allclose(back, l1, rtol=0, atol=1e-15)  # 1 - r - g: one rounding
    np.testing.assert_allclose(back.sum(axis=-1), 1.0, rtol=0, atol=1e-15)
    assert rg_to_l1(np.array([0.25, 0.5])).tolist() == [0.25, 0.5, 0.25]


def test_cluster_statistics_of_three_points_by_hand():
    # (0.3, 0.3), (0.4, 0.3), (0.3, 0.4): mean (1/3, 1/3); deviations (-1, -1), (2, -1), (-1, 2) / 30
    pts = np.array([[0.3, 0.3], [0.4, 0.3], [0.3, 0.4]])
    s = cluster_statistics(pts, 5)
    assert s.index == 5 and s.members == 3
    np.testing.assert_allclose(s.centroid_rg, (1 / 3, 1 / 3), rtol=1e-15)
    # sample covariance (ddof 1): var = 6/900/2 = 1/300, cov = -3/900/2 = -1/600
    want = np.array([[1 / 300, -1 / 600], [-1 / 600, 1 / 300]])
    np.testing.assert_allclose(s.covariance_rg, want, rtol=1e-12)  # sums of 3 products: ~1e-16 relative
    L = np.array(s.cholesky_rg)
    assert L[0, 1] == 0.0 and L[0, 0] > 0 and L[1, 1] > 0
    np.testing.assert_allclose(L @ L.T, want + COV_EPS * np.eye(2), rtol=1e-12)
    # n points in p dims with the ddof-1 covariance: sum of squared Mahalanobis distances = (n - 1) p = 4;
    # three points are affinely equivalent to an equilateral triangle, so each is 4/3.
    assert s.max_radius == pytest.approx(math.sqrt(4 / 3), rel=1e-6)  # COV_EPS shifts it by ~1e-12
    assert s.draw_radius == s.max_radius
    # centroid as RGB with max 1: (1/3, 1/3, 1/3) -> (1, 1, 1)
    np.testing.assert_allclose(s.centroid_rgb, [1.0, 1.0, 1.0], rtol=1e-15)


def test_cluster_statistics_one_member_empty_and_far_members():
    one = cluster_statistics(np.array([[0.5, 0.25]]), 0)
    assert one.members == 1 and one.max_radius == 0.0 and one.draw_radius == 0.0
    assert one.covariance_rg == ((0.0, 0.0), (0.0, 0.0))
    np.testing.assert_allclose(one.cholesky_rg, np.sqrt(COV_EPS) * np.eye(2), rtol=1e-15)
    np.testing.assert_allclose(one.centroid_rgb, [1.0, 0.5, 0.5], rtol=1e-15)  # (0.5, 0.25, 0.25) / 0.5
    with pytest.raises(ValueError, match="^empty cluster$"):
        cluster_statistics(np.zeros((0, 2)), 0)
    # many tight points and one far outlier: the outlier's radius exceeds the cap, draws are truncated at 3
    rng = np.random.Generator(np.random.PCG64(1))
    pts = np.vstack([0.33 + 1e-3 * rng.standard_normal((200, 2)), [[0.40, 0.40]]])
    far = cluster_statistics(pts, 1)
    assert far.max_radius > MAX_DRAW_RADIUS and far.draw_radius == MAX_DRAW_RADIUS
    d = pts - pts.mean(axis=0)
    S = d.T @ d / (len(pts) - 1)
    m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(S), d)  # Mahalanobis squared, independent route
    assert far.max_radius == pytest.approx(math.sqrt(m2.max()), rel=1e-6)
    np.testing.assert_allclose(far.covariance_rg, np.cov(pts.T), rtol=1e-10)


def _blobs():
    """Three tight groups: warm (low CCT), neutral, cool (high CCT), in rendering RGB -> L1."""
    rng = np.random.Generator(np.random.PCG64(7))
    centres = {"warm": (1.0, 0.7, 0.4), "neutral": (1.0, 1.0, 1.0), "cool": (0.7, 0.85, 1.0)}
    rows, names = [], []
    for name, rgb in centres.items():
        for _ in range(12):
            v = np.array(rgb) * (1 + 0.01 * rng.standard_normal(3))
            rows.append(v / v.sum())
            names.append(name)
    return np.array(rows), np.array(names)


def test_kmeans_finds_the_groups_in_cct_order_whatever_the_row_order():
    l1, names = _blobs()
    res = kmeans_rg(l1, k=3, seed=0, n_init=4)
    # every group is one cluster, clusters ordered by ascending CCT: warm 0, neutral 1, cool 2
    for want, name in enumerate(("warm", "neutral", "cool")):
        assert set(res.labels[names == name].tolist()) == {want}
    assert [c.members for c in res.clusters] == [12, 12, 12]
    assert [c.index for c in res.clusters] == [0, 1, 2]
    # inertia: sum of squared rg distances to the cluster means, by hand
    rg = l1[:, :2]
    inertia = sum(((rg[names == n] - rg[names == n].mean(axis=0)) ** 2).sum() for n in ("warm", "neutral", "cool"))
    assert res.inertia == pytest.approx(inertia, rel=1e-12)
    for c, n in zip(res.clusters, ("warm", "neutral", "cool")):
        np.testing.assert_allclose(c.centroid_rg, rg[names == n].mean(axis=0), rtol=1e-12)
    assert res.n_iter >= 1 and res.labels.dtype == np.int64
    # a permutation of the rows permutes the labels and changes nothing else
    perm = np.random.Generator(np.random.PCG64(3)).permutation(len(l1))
    res_p = kmeans_rg(l1[perm], k=3, seed=0, n_init=4)
    assert np.array_equal(res_p.labels, res.labels[perm])
    for a, b in zip(res_p.clusters, res.clusters):  # same members, summed in another order: ~1e-16 relative
        assert a.members == b.members
        np.testing.assert_allclose(a.centroid_rg, b.centroid_rg, rtol=1e-13)
        np.testing.assert_allclose(a.covariance_rg, b.covariance_rg, rtol=1e-9, atol=1e-20)
    assert res_p.inertia == pytest.approx(res.inertia, rel=1e-12)


def test_kmeans_refuses_too_few_or_too_few_distinct_points():
    l1, _ = _blobs()
    with pytest.raises(InputError, match=r"^lights\.csv: 2 unique illuminant\(s\), k-means with k = 3 needs at least 3$"):
        kmeans_rg(l1[:2], k=3, what="lights.csv")
    same = np.repeat(l1[:1], 4, axis=0)
    with pytest.raises(InputError, match=r"^x: k-means left 1 of 2 clusters empty"):
        with pytest.warns(Warning):  # scikit-learn warns about fewer distinct points than clusters
            kmeans_rg(same, k=2, what="x")


def test_canonical_order_puts_undefined_cct_last_by_descending_u():
    # centroids: two deep blues beyond 100000 K (CCT undefined), a warm light and a cool one
    rgb = np.array([[0.05, 0.1, 1.0], [1.0, 0.7, 0.4], [0.3, 0.3, 1.0], [0.7, 0.85, 1.0]])
    from ccnord_usd.illuminants import colorimetry

    uv = colorimetry.rgb_to_uv(rgb)
    cct = colorimetry.uv_to_CCT_Duv(uv)[:, 0]
    assert np.isfinite(cct[[1, 3]]).all() and not np.isfinite(cct[[0, 2]]).any()
    order = clustering._canonical_order(rgb[:, :2] / rgb.sum(axis=1, keepdims=True))
    undefined_by_u = [0, 2] if uv[0, 0] > uv[2, 0] else [2, 0]
    assert order.tolist() == [1, 3] + undefined_by_u


def test_conversions_are_float64_and_two_member_clusters_have_a_covariance():
    l1 = np.array([[0.5, 0.3, 0.2]], np.float32)
    assert l1_to_rg(l1).dtype == np.float64 and rg_to_l1(l1_to_rg(l1).astype(np.float32)).dtype == np.float64
    # two members (0.3, 0.3), (0.5, 0.4): mean (0.4, 0.35), ddof-1 covariance = d d^T * 2 with d = (0.1, 0.05)
    two = cluster_statistics(np.array([[0.3, 0.3], [0.5, 0.4]]), 0)
    np.testing.assert_allclose(two.covariance_rg, [[0.02, 0.01], [0.01, 0.005]], rtol=1e-12)
    # each of two points is at Mahalanobis distance (n-1)/sqrt(n) = 1/sqrt(2) (a rank-1 covariance: COV_EPS
    # regularises the other direction, which the points do not use)
    assert two.max_radius == pytest.approx(1 / math.sqrt(2), rel=1e-6)


def test_kmeans_with_exactly_k_points_and_default_names():
    l1 = np.array([[0.5, 0.3, 0.2], [0.33, 0.33, 0.34], [0.25, 0.3, 0.45]])
    res = kmeans_rg(l1, k=3, n_init=2)
    assert sorted(res.labels.tolist()) == [0, 1, 2] and res.inertia == 0.0
    with pytest.raises(InputError, match=r"^illuminants: 3 unique illuminant\(s\), k-means with k = 4 needs at least 4$"):
        kmeans_rg(l1, k=4)
    with pytest.raises(InputError, match=r"^x: k-means left 1 of 2 clusters empty \(too few distinct illuminants\)$"):
        with pytest.warns(Warning):
            kmeans_rg(np.repeat(l1[:1], 4, axis=0), k=2, what="x")


def test_canonical_order_is_by_cct_not_by_duv_and_undefined_by_u_not_v():
    from ccnord_usd.illuminants import colorimetry

    # three lights near the locus whose Duv order differs from their CCT order
    rgb = np.array([[1.0, 0.75, 0.55], [0.8, 0.9, 1.0], [1.0, 0.95, 0.8], [1.0, 0.7, 0.6]])
    uv = colorimetry.rgb_to_uv(rgb)
    cd = colorimetry.uv_to_CCT_Duv(uv)
    assert np.isfinite(cd).all()
    by_cct = np.argsort(cd[:, 0]).tolist()
    assert by_cct != np.argsort(cd[:, 1]).tolist()
    assert clustering._canonical_order(rgb[:, :2] / rgb.sum(axis=1, keepdims=True)).tolist() == by_cct
    # two undefined-CCT centroids whose u order and v order disagree: by descending u
    blue = np.array([[0.05, 0.3, 1.0], [0.15, 0.05, 1.0]])
    buv = colorimetry.rgb_to_uv(blue)
    assert not np.isfinite(colorimetry.uv_to_CCT_Duv(buv)[:, 0]).any()
    assert (buv[0, 0] - buv[1, 0]) * (buv[0, 1] - buv[1, 1]) < 0  # u and v orders disagree
    order = clustering._canonical_order(blue[:, :2] / blue.sum(axis=1, keepdims=True)).tolist()
    assert order == np.argsort(-buv[:, 0]).tolist()
