"""CIEDE2000 against Sharma et al.'s published test data and colour-science; Lab conversion."""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.constancy.ciede2000 import RGB_TO_XYZ, WHITE_XYZ, delta_e_ciede2000, linear_rec709_to_lab

# Sharma, Wu, Dalal (2005), Table 1: L1 a1 b1 L2 a2 b2 dE00 (published to 4 decimals).
SHARMA = np.array(
    [
        [50.0000, 2.6772, -79.7751, 50.0000, 0.0000, -82.7485, 2.0425],
        [50.0000, 3.1571, -77.2803, 50.0000, 0.0000, -82.7485, 2.8615],
        [50.0000, 2.8361, -74.0200, 50.0000, 0.0000, -82.7485, 3.4412],
        [50.0000, -1.3802, -84.2814, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, -1.1848, -84.8006, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, -0.9009, -85.5211, 50.0000, 0.0000, -82.7485, 1.0000],
        [50.0000, 0.0000, 0.0000, 50.0000, -1.0000, 2.0000, 2.3669],
        [50.0000, -1.0000, 2.0000, 50.0000, 0.0000, 0.0000, 2.3669],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0009, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0010, 7.1792],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0011, 7.2195],
        [50.0000, 2.4900, -0.0010, 50.0000, -2.4900, 0.0012, 7.2195],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0009, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0010, -2.4900, 4.8045],
        [50.0000, -0.0010, 2.4900, 50.0000, 0.0011, -2.4900, 4.7461],
        [50.0000, 2.5000, 0.0000, 50.0000, 0.0000, -2.5000, 4.3065],
        [50.0000, 2.5000, 0.0000, 73.0000, 25.0000, -18.0000, 27.1492],
        [50.0000, 2.5000, 0.0000, 61.0000, -5.0000, 29.0000, 22.8977],
        [50.0000, 2.5000, 0.0000, 56.0000, -27.0000, -3.0000, 31.9030],
        [50.0000, 2.5000, 0.0000, 58.0000, 24.0000, 15.0000, 19.4535],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.1736, 0.5854, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.2972, 0.0000, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 1.8634, 0.5757, 1.0000],
        [50.0000, 2.5000, 0.0000, 50.0000, 3.2592, 0.3350, 1.0000],
        [60.2574, -34.0099, 36.2677, 60.4626, -34.1751, 39.4387, 1.2644],
        [63.0109, -31.0961, -5.8663, 62.8187, -29.7946, -4.0864, 1.2630],
        [61.2901, 3.7196, -5.3901, 61.4292, 2.2480, -4.9620, 1.8731],
        [35.0831, -44.1164, 3.7933, 35.0232, -40.0716, 1.5901, 1.8645],
        [22.7233, 20.0904, -46.6940, 23.0331, 14.9730, -42.5619, 2.0373],
        [36.4612, 47.8580, 18.3852, 36.2715, 50.5065, 21.2231, 1.4146],
        [90.8027, -2.0831, 1.4410, 91.1528, -1.6435, 0.0447, 1.4441],
        [90.9257, -0.5406, -0.9208, 88.6381, -0.8985, -0.7239, 1.5381],
        [6.7747, -0.2908, -2.4247, 5.8714, -0.0985, -2.2286, 0.6377],
        [2.0776, 0.0795, -1.1350, 0.9033, -0.0636, -0.5514, 0.9082],
    ]
)


def test_sharma_published_pairs():
    d = delta_e_ciede2000(SHARMA[:, :3], SHARMA[:, 3:6])
    np.testing.assert_allclose(d, SHARMA[:, 6], atol=5e-5, rtol=0)


def test_sharma_pairs_are_symmetric():
    np.testing.assert_allclose(
        delta_e_ciede2000(SHARMA[:, 3:6], SHARMA[:, :3]), SHARMA[:, 6], atol=5e-5, rtol=0
    )


def test_equals_colour_science_to_1e9():
    colour = pytest.importorskip("colour")
    g = np.random.default_rng(3)
    n = 20000
    a = np.column_stack([g.uniform(-5, 105, n), g.uniform(-130, 130, n), g.uniform(-130, 130, n)])
    b = a + g.normal(0, 4, a.shape) * g.choice([0.001, 1, 30], size=(n, 1))
    # achromatic, axis-aligned and opposite-hue edge cases
    e = np.array([[50, 0, 0], [50, 2.5, 0], [50, -2.5, 0], [50, 0, 2.5], [50, 0, -2.5], [60, 0, 0], [50, 1e-9, 0], [50, -3, -4], [50, 6, 8]], float)
    a = np.vstack([a, np.repeat(e, len(e), axis=0)])
    b = np.vstack([b, np.tile(e, (len(e), 1))])
    ours = delta_e_ciede2000(a, b)
    ref = colour.delta_E(a, b, method="CIE 2000")
    assert np.abs(ours - ref).max() <= 1e-9


def test_shapes_broadcast_and_zero_difference():
    lab = np.random.default_rng(1).uniform(0, 60, (4, 5, 3))
    assert delta_e_ciede2000(lab, lab).shape == (4, 5)
    assert np.all(delta_e_ciede2000(lab, lab) == 0)
    assert delta_e_ciede2000(lab, np.array([50.0, 0, 0])).shape == (4, 5)
    with pytest.raises(ValueError):
        delta_e_ciede2000(np.zeros((3, 2)), np.zeros((3, 2)))


def test_lab_of_white_black_and_gray():
    lab = linear_rec709_to_lab(np.array([[1.0, 1, 1], [0, 0, 0], [0.18, 0.18, 0.18]]))
    np.testing.assert_allclose(lab[0], [100, 0, 0], atol=1e-12)
    np.testing.assert_allclose(lab[1], [0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(lab[2, 1:], [0, 0], atol=1e-12)
    assert abs(RGB_TO_XYZ[1].sum() - 1) < 1e-15
    np.testing.assert_allclose(WHITE_XYZ[[0, 2]], [0.3127 / 0.3290, (1 - 0.3127 - 0.3290) / 0.3290], rtol=1e-12)


def test_lab_matches_colour_science_with_same_white():
    colour = pytest.importorskip("colour")
    rgb = np.random.default_rng(2).uniform(-0.05, 2.0, (1000, 3))
    xyz = rgb @ RGB_TO_XYZ.T
    ref = colour.XYZ_to_Lab(xyz, np.array([0.3127, 0.3290]))
    np.testing.assert_allclose(linear_rec709_to_lab(rgb), ref, atol=1e-9, rtol=0)


# --------------------------------------------------------------------------- worked by hand (issue 16)


def test_rgb_to_xyz_matrix_is_the_published_rec709_matrix_and_maps_primaries():
    from ccnord_usd.constancy.ciede2000 import rec709_luminance, rgb_to_xyz_matrix

    m = rgb_to_xyz_matrix()
    # IEC 61966-2-1 / ITU-R BT.709 matrix, published to 4 decimals
    srgb = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    np.testing.assert_allclose(m, srgb, atol=5e-5, rtol=0)
    np.testing.assert_array_equal(m, RGB_TO_XYZ)
    # any primaries: each primary maps to its own xy, white to the white's xy with Y = 1
    prim = ((0.68, 0.32), (0.265, 0.69), (0.15, 0.06))  # Display P3
    white = (0.3127, 0.329)
    p3 = rgb_to_xyz_matrix(prim, white)
    for k, (x, y) in enumerate(prim):
        X, Y, Z = p3[:, k]
        np.testing.assert_allclose([X / (X + Y + Z), Y / (X + Y + Z)], [x, y], rtol=0, atol=1e-14)
    X, Y, Z = p3.sum(axis=1)
    assert Y == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose([X / (X + Y + Z), Y / (X + Y + Z)], white, rtol=0, atol=1e-14)
    # luminance: the Y row (0.2126, 0.7152, 0.0722 to 4 decimals), linear, white = 1
    np.testing.assert_allclose(rec709_luminance(np.eye(3)), [0.2126, 0.7152, 0.0722], atol=5e-5, rtol=0)
    assert rec709_luminance(np.ones(3)) == pytest.approx(1.0, abs=1e-15)
    assert rec709_luminance([[0.5, 0.25, 2.0]]).shape == (1,)


def test_weights_kl_kc_kh_divide_their_own_term():
    # pure lightness and pure chroma (same hue angle) differences: the other terms and the rotation
    # term R_T dC dH vanish, so doubling that term's weight halves the difference (k_h: via textiles below
    # and the opposite-hue tests; a pure hue difference at equal C' needs a'b' values not exact in binary)
    light = ([50.0, 10.0, 10.0], [55.0, 10.0, 10.0])
    chroma = ([50.0, 10.0, 10.0], [50.0, 20.0, 20.0])
    for (a, b), kw in ((light, "k_l"), (chroma, "k_c")):
        one = float(delta_e_ciede2000(np.array(a), np.array(b)))
        two = float(delta_e_ciede2000(np.array(a), np.array(b), **{kw: 2.0}))
        assert one > 0.5 and two == pytest.approx(one / 2, rel=1e-12)
        for other in {"k_l", "k_c", "k_h"} - {kw}:
            assert float(delta_e_ciede2000(np.array(a), np.array(b), **{other: 2.0})) == pytest.approx(one, rel=1e-12)
    # textiles (k_L = 2) against colour-science's own CIE 2000 with textiles=True
    colour = pytest.importorskip("colour")
    g = np.random.default_rng(5)
    x = np.column_stack([g.uniform(0, 100, 500), g.uniform(-80, 80, 500), g.uniform(-80, 80, 500)])
    y = x + g.normal(0, 5, x.shape)
    ref = colour.difference.delta_E_CIE2000(x, y, textiles=True)
    assert np.abs(delta_e_ciede2000(x, y, k_l=2.0) - ref).max() <= 1e-9


def _textbook_opposite(lab1, lab2, shift=0.0):
    """Sharma et al.'s equations, written out, for exactly opposite hues (|h1' - h2'| = 180 in exact
    arithmetic: dh' = h2' - h1' = +-180 and h_bar' = (h1' + h2') / 2, the rule's "<= 180" case)."""
    L1, a1, b1 = lab1.T
    L2, a2, b2 = lab2.T
    cab = 0.5 * (np.hypot(a1, b1) + np.hypot(a2, b2))
    G = 0.5 * (1 - np.sqrt(cab**7 / (cab**7 + 25.0**7)))
    ap1, ap2 = (1 + G) * a1, (1 + G) * a2
    C1, C2 = np.hypot(ap1, b1), np.hypot(ap2, b2)
    h1 = np.degrees(np.arctan2(b1, ap1)) % 360
    h2 = np.degrees(np.arctan2(b2, ap2)) % 360
    dh = np.where(h2 > h1, 180.0, -180.0)
    hb = (0.5 * (h1 + h2) + shift) % 360
    dL, dC = L2 - L1, C2 - C1
    dH = 2 * np.sqrt(C1 * C2) * np.sin(np.radians(dh / 2))
    Lb, Cb = 0.5 * (L1 + L2), 0.5 * (C1 + C2)
    T = (1 - 0.17 * np.cos(np.radians(hb - 30)) + 0.24 * np.cos(np.radians(2 * hb))
         + 0.32 * np.cos(np.radians(3 * hb + 6)) - 0.20 * np.cos(np.radians(4 * hb - 63)))
    SL = 1 + 0.015 * (Lb - 50) ** 2 / np.sqrt(20 + (Lb - 50) ** 2)
    SC = 1 + 0.045 * Cb
    SH = 1 + 0.015 * Cb * T
    RT = -np.sin(np.radians(2 * 30 * np.exp(-(((hb - 275) / 25) ** 2)))) * 2 * np.sqrt(Cb**7 / (Cb**7 + 25.0**7))
    return np.sqrt((dL / SL) ** 2 + (dC / SC) ** 2 + (dH / SH) ** 2 + RT * (dC / SC) * (dH / SH))


def test_exactly_opposite_hues_follow_sharmas_rule():
    # (a, b) and (-2a, -2b): a' = a (1 + G) with a common G, so the a'b' vectors are exactly opposite.
    # CIEDE2000 jumps there: h_bar' moves by 180 deg when |h1' - h2'| rounds above 180, which happens
    # for some pairs in this module and in colour-science alike (they differ on ~1 % of such pairs), so
    # the reference is the equations on either side of the jump, and the exact side must be the rule.
    g = np.random.default_rng(11)
    n = 2000
    hue = g.uniform(0, 2 * np.pi, n)
    c = g.uniform(0.1, 60, n)
    a, b = c * np.cos(hue), c * np.sin(hue)
    L = g.uniform(10, 90, n)
    x = np.column_stack([L, a, b])
    y = np.column_stack([L + g.normal(0, 3, n), -2 * a, -2 * b])
    ours = delta_e_ciede2000(x, y)
    # 1e-9: both are the same equations in float64 (the module's are rearranged: ~1e-13 apart)
    exact_side = np.abs(ours - _textbook_opposite(x, y)) <= 1e-9
    other_side = np.abs(ours - _textbook_opposite(x, y, 180.0)) <= 1e-9
    assert (exact_side | other_side).all()
    assert exact_side.mean() > 0.9
    # hues 90 / 270 (both exact in binary): on the rule's side
    h = delta_e_ciede2000(np.array([[50, 0, 1.0], [60, 0, 3.0]]), np.array([[50, 0, -1.0], [55, 0, -6.0]]))
    np.testing.assert_allclose(h, _textbook_opposite(np.array([[50, 0, 1.0], [60, 0, 3.0]]),
                                                     np.array([[50, 0, -1.0], [55, 0, -6.0]])), rtol=0, atol=1e-9)
    assert np.abs(delta_e_ciede2000(y, x) - ours).max() <= 1e-12  # symmetric in its arguments


def test_small_hue_differences_keep_their_relative_accuracy():
    colour = pytest.importorskip("colour")
    # chroma ~0.7 (a'b' dot product < 1) and hue differences down to 1e-7 rad: the stable branch
    # (2 x^2 / (P + d)) keeps ~1e-9 relative accuracy where 2 (P - d) would cancel to ~1e-2
    ang = 0.3 + np.array([1e-7, 1e-6, 1e-5, 1e-4])
    x = np.column_stack([np.full(4, 50.0), np.full(4, 0.7 * np.cos(0.3)), np.full(4, 0.7 * np.sin(0.3))])
    y = np.column_stack([np.full(4, 50.0), 0.7 * np.cos(ang), 0.7 * np.sin(ang)])
    ref = colour.delta_E(x, y, method="CIE 2000")
    np.testing.assert_allclose(delta_e_ciede2000(x, y), ref, rtol=1e-6, atol=0)


def test_no_floating_point_warnings_on_achromatic_or_opposite_colours():
    x = np.array([[50, 0, 0], [50, 0, 0], [50, 0, 1.0], [50, 2, 0]])
    y = np.array([[60, 0, 0], [50, 3, 4], [50, 0, -1.0], [50, 4, 0]])
    with np.errstate(all="raise"):
        d = delta_e_ciede2000(x, y)
    assert np.isfinite(d).all()


def test_dtype_shape_and_chunking():
    g = np.random.default_rng(2)
    x = np.column_stack([g.uniform(0, 100, 9000), g.uniform(-80, 80, 9000), g.uniform(-80, 80, 9000)])
    y = x + g.normal(0, 3, x.shape)
    full = delta_e_ciede2000(x, y)
    # computed in float64 whatever the input dtype: float32 inputs give the float64 result of their values
    x32, y32 = x.astype(np.float32), y.astype(np.float32)
    assert np.array_equal(delta_e_ciede2000(x32, y32), delta_e_ciede2000(x32.astype(float), y32.astype(float)))
    # more pixels than one chunk (8192): every pixel as computed alone
    assert np.array_equal(full[[0, 8191, 8192, 8999]], [float(delta_e_ciede2000(x[i], y[i])) for i in (0, 8191, 8192, 8999)])
    # broadcasting both ways
    assert delta_e_ciede2000(x[0], y[:6].reshape(2, 3, 3)).shape == (2, 3)
    assert delta_e_ciede2000(y[:6].reshape(2, 3, 3), x[0]).shape == (2, 3)
    np.testing.assert_array_equal(delta_e_ciede2000(x[0], y[:6]), delta_e_ciede2000(np.tile(x[0], (6, 1)), y[:6]))
    with pytest.raises(ValueError, match=r"^CIELAB arrays need a last axis of length 3, got \(4,\) and \(4,\)$"):
        delta_e_ciede2000(np.ones(4), np.ones(4))


# --------------------------------------------------------------------------- fused float32 path (issue 9)


def _render_like_rgb(n: int = 40_000):
    """(3, n) linear RGB: random colours, greys, near-black (CIELAB linear segment), a few > 1."""
    g = np.random.Generator(np.random.PCG64(17))
    rgb = g.uniform(0.0, 1.0, (3, n))
    rgb[:, : n // 10] = rgb[:1, : n // 10]  # achromatic
    rgb[:, n // 10 : n // 5] *= 1e-3  # dark: linear segment
    rgb[:, -100:] *= 3.0
    return rgb


def test_lab_planes_is_linear_rec709_to_lab_of_the_scaled_pixels():
    from ccnord_usd.constancy.ciede2000 import RGB_TO_XYZ_WHITE, lab_planes

    rgb = _render_like_rgb()
    s = np.array([1.3, 0.9, 2.1])
    want = linear_rec709_to_lab((rgb * s[:, None]).T).T
    np.testing.assert_allclose(lab_planes(rgb, RGB_TO_XYZ_WHITE * s, dtype=np.float64), want, atol=1e-10, rtol=0)
    got32 = lab_planes(rgb, RGB_TO_XYZ_WHITE * s)
    assert got32.dtype == np.float32
    # per pixel a* = 500 (fx - fy) amplifies float32 rounding (~6e-8) by ~1000: up to ~1.2e-4 here
    np.testing.assert_allclose(got32, want, atol=3e-4, rtol=0)


def test_mean_delta_e_rgb_float64_equals_the_mean_of_delta_e_and_float32_is_within_its_bound():
    from ccnord_usd.constancy.ciede2000 import FLOAT32_MEAN_BOUND, FUSED_CHUNK, RGB_TO_XYZ_WHITE, lab_planes, mean_delta_e_rgb

    rgb = _render_like_rgb(3 * FUSED_CHUNK + 123)  # several chunks and a partial one
    s_ref = np.array([1.0, 1.25, 1.6])
    ref64 = lab_planes(rgb, RGB_TO_XYZ_WHITE * s_ref, dtype=np.float64)
    ref32 = lab_planes(rgb, RGB_TO_XYZ_WHITE * s_ref)
    for s in ([1.0, 1.2, 1.7], [1.6, 1.0, 0.7], [0.4, 2.0, 3.0]):
        m = RGB_TO_XYZ_WHITE * np.array(s)
        want = float(delta_e_ciede2000(linear_rec709_to_lab((rgb * np.array(s)[:, None]).T), ref64.T).mean())
        assert mean_delta_e_rgb(rgb, m, ref64, dtype=np.float64) == pytest.approx(want, rel=1e-12)
        got = mean_delta_e_rgb(rgb, m, ref32)
        assert abs(got - want) <= FLOAT32_MEAN_BOUND
        assert got == mean_delta_e_rgb(rgb.astype(np.float32), m, ref32)  # deterministic, float32 input alike
    # identical matrices give exactly zero, also in float32
    assert mean_delta_e_rgb(rgb, RGB_TO_XYZ_WHITE * s_ref, ref32) == 0.0


def test_float32_ciede2000_of_published_pairs_and_huge_chroma():
    from ccnord_usd.constancy.ciede2000 import _ciede2000_planes

    d32 = _ciede2000_planes(SHARMA[:, :3].T.astype(np.float32), SHARMA[:, 3:6].T.astype(np.float32), 1.0, 1.0, 1.0)
    assert d32.dtype == np.float32
    # pairs 9-15 straddle the formula's jump at opposite hues (b = +-0.001): 1.5e-4 from the table there
    np.testing.assert_allclose(d32, SHARMA[:, 6], atol=3e-4, rtol=0)
    np.testing.assert_allclose(d32[:8], SHARMA[:8, 6], atol=5e-5, rtol=0)
    np.testing.assert_allclose(d32[15:], SHARMA[15:, 6], atol=5e-5, rtol=0)
    # chroma far beyond 25: C^7 would overflow (float32 at ~3e5, float64 at ~1e44) without the clamp
    big = np.array([[50.0, 1e6, 0.0], [50.0, 1e50, 3.0]])
    other = np.array([[50.0, 1e6, 10.0], [50.0, 1e50, 0.0]])
    assert np.isfinite(delta_e_ciede2000(big, other)).all()
    with np.errstate(over="raise", invalid="raise"):
        assert np.isfinite(_ciede2000_planes(big[:1].T.astype(np.float32), other[:1].T.astype(np.float32), 1.0, 1.0, 1.0)).all()


def test_float32_nearly_opposite_hues_whose_unit_vectors_cancel_are_finite():
    """Found on generator 0.5.0 renders (NaN image means in the demo's benchmark): nearly opposite
    hues with a tiny b* whose float32 unit hue vectors sum to exactly zero (their cross term is not 0, so
    the exact-opposite fix did not catch them). The mean hue then comes from Sharma's degree rule."""
    from ccnord_usd.constancy.ciede2000 import _ciede2000_planes

    x1 = np.array([[50.0, 0.21327155828475952, 8.353639913138977e-08],
                   [50.0, 2.65014045908174e-06, -1.2098421223183387e-12],
                   [50.0, 0.00687788613140583, 1.9471242751478712e-07]])
    x2 = np.array([[50.0, -0.35785341262817383, -1.4016771388014604e-07],
                   [50.0, -4.970004738424905e-06, 2.2689066337538977e-12],
                   [50.0, -0.0046903337351977825, -1.3278298638397246e-07]])
    with np.errstate(divide="raise", invalid="raise"):
        d32 = _ciede2000_planes(x1.T.astype(np.float32), x2.T.astype(np.float32), 1.0, 1.0, 1.0)
    want = np.array([_sharma(a, b) for a, b in zip(x1.astype(np.float32).astype(np.float64),
                                                      x2.astype(np.float32).astype(np.float64))])
    np.testing.assert_allclose(d32, want, rtol=1e-3)
    # and the float64 path agrees with the written-out equations on the same pairs
    np.testing.assert_allclose(delta_e_ciede2000(x1, x2), [_sharma(a, b) for a, b in zip(x1, x2)], rtol=1e-8)


def test_mean_delta_e_rgb_shape_errors_are_named():
    from ccnord_usd.constancy.ciede2000 import RGB_TO_XYZ_WHITE, mean_delta_e_rgb

    with pytest.raises(ValueError, match=r"^expected \(3, N\) channel-first pixels, got shape \(4, 3\)$"):
        mean_delta_e_rgb(np.ones((4, 3)), RGB_TO_XYZ_WHITE, np.ones((4, 3)))
    with pytest.raises(ValueError, match=r"^reference Lab shape \(3, 4\) differs from the pixels' \(3, 5\)$"):
        mean_delta_e_rgb(np.ones((3, 5)), RGB_TO_XYZ_WHITE, np.ones((3, 4)))


def _sharma(lab1, lab2, k_l=1.0, k_c=1.0, k_h=1.0, h_bar=None):
    """CIEDE2000 written out from Sharma, Wu & Dalal (2005), eqs. 2-22, in float64, for chromatic pairs
    whose hues are not exactly opposite; ``h_bar`` (degrees) replaces the mean hue when it is known exactly."""
    L1, a1, b1 = np.asarray(lab1, float).T
    L2, a2, b2 = np.asarray(lab2, float).T
    cab = 0.5 * (np.hypot(a1, b1) + np.hypot(a2, b2))
    G = 0.5 * (1 - np.sqrt(cab**7 / (cab**7 + 25.0**7)))
    ap1, ap2 = (1 + G) * a1, (1 + G) * a2
    C1, C2 = np.hypot(ap1, b1), np.hypot(ap2, b2)
    h1 = np.degrees(np.arctan2(b1, ap1)) % 360
    h2 = np.degrees(np.arctan2(b2, ap2)) % 360
    dh = h2 - h1
    dh = np.where(dh > 180, dh - 360, np.where(dh < -180, dh + 360, dh))
    hs = h1 + h2
    hb = np.where(np.abs(h1 - h2) <= 180, hs / 2, np.where(hs < 360, (hs + 360) / 2, (hs - 360) / 2))
    if h_bar is not None:
        hb = np.full_like(hb, h_bar)
    dL, dC = L2 - L1, C2 - C1
    dH = 2 * np.sqrt(C1 * C2) * np.sin(np.radians(dh / 2))
    Lb, Cb = 0.5 * (L1 + L2), 0.5 * (C1 + C2)
    T = (1 - 0.17 * np.cos(np.radians(hb - 30)) + 0.24 * np.cos(np.radians(2 * hb))
         + 0.32 * np.cos(np.radians(3 * hb + 6)) - 0.20 * np.cos(np.radians(4 * hb - 63)))
    SL = 1 + 0.015 * (Lb - 50) ** 2 / np.sqrt(20 + (Lb - 50) ** 2)
    SC = 1 + 0.045 * Cb
    SH = 1 + 0.015 * Cb * T
    RT = -np.sin(np.radians(2 * 30 * np.exp(-(((hb - 275) / 25) ** 2)))) * 2 * np.sqrt(Cb**7 / (Cb**7 + 25.0**7))
    tl, tc, th = dL / (k_l * SL), dC / (k_c * SC), dH / (k_h * SH)
    return np.sqrt(tl**2 + tc**2 + th**2 + RT * tc * th)


def test_pure_hue_difference_is_divided_by_k_h():
    """Mirror pairs (L, a, b) / (L, a, -b): a' (common G) and C' are equal, so dL = dC = 0 exactly and
    CIEDE2000 = |dH'| / (k_H S_H) (the rotation term multiplies dC = 0): k_H = 2 halves it, k_L, k_C do nothing."""
    x = np.array([[50.0, 10.0, 30.0], [40.0, -20.0, 15.0], [70.0, 35.0, -5.0]])
    y = x * np.array([1.0, 1.0, -1.0])
    one = delta_e_ciede2000(x, y)
    assert (one > 1.0).all()
    np.testing.assert_allclose(delta_e_ciede2000(x, y, k_h=2.0), one / 2, rtol=1e-14)
    np.testing.assert_allclose(delta_e_ciede2000(x, y, k_h=0.5), one * 2, rtol=1e-14)
    for kw in ("k_l", "k_c"):
        np.testing.assert_allclose(delta_e_ciede2000(x, y, **{kw: 3.0}), one, rtol=1e-14)
    np.testing.assert_allclose(one, _sharma(x, y), rtol=1e-12)


def test_general_pairs_match_the_written_out_equations_to_round_off():
    """Random chromatic pairs against Sharma's equations written out (float64, same order of magnitude of
    round-off: 1e-12 relative; the module's rearranged T and dH' differ from them by ~1e-15 relative).
    Mean hues far from 275 deg make the rotation term R_T tiny (exp(-z^2) with z^2 > 25): clamping z^2
    there at float32's 25 instead of float64's 80 would move Delta E by ~1e-11 relative, which this sees."""
    g = np.random.default_rng(21)
    n = 3000
    x = np.column_stack([g.uniform(20, 80, n), g.uniform(-60, 60, n), g.uniform(-60, 60, n)])
    y = x + g.normal(0, 6, x.shape)
    for k in ((1.0, 1.0, 1.0), (1.0, 1.0, 2.0), (2.0, 1.5, 0.7)):
        ours = delta_e_ciede2000(x, y, k_l=k[0], k_c=k[1], k_h=k[2])
        np.testing.assert_allclose(ours, _sharma(x, y, *k), rtol=1e-12)


def test_mean_hue_exactly_zero_is_zero_not_360():
    """(L, a, b) and (L', 2a, -2b): the a'b' vectors mirror each other about the a' axis, so h1' + h2' = 360
    exactly and Sharma's rule gives h_bar' = (360 - 360) / 2 = 0.  At 0 the rotation term is exp(-(11)^2):
    nothing; at 360 it would be exp(-(3.4)^2) (CIEDE2000 is not periodic there), a visible change."""
    x = np.array([[50.0, 30.0, 40.0], [60.0, 12.0, 9.0]])
    y = np.array([[55.0, 60.0, -80.0], [52.0, 24.0, -18.0]])
    at0 = _sharma(x, y, h_bar=0.0)
    at360 = _sharma(x, y, h_bar=360.0)
    assert (np.abs(at360 - at0) > 1e-7).all()  # the two sides differ far beyond round-off
    np.testing.assert_allclose(delta_e_ciede2000(x, y), at0, rtol=1e-12)
    np.testing.assert_allclose(delta_e_ciede2000(y, x), at0, rtol=1e-12)


def test_lab_planes_and_mean_delta_e_rgb_edge_sizes_and_messages():
    from ccnord_usd.constancy.ciede2000 import RGB_TO_XYZ_WHITE, lab_planes, mean_delta_e_rgb

    with pytest.raises(ValueError, match=r"^expected a 3x3 matrix, got shape \(2, 2\)$"):
        lab_planes(np.ones((3, 4)), np.eye(2))
    with pytest.raises(ValueError, match=r"^expected a 3x3 matrix, got shape \(3, 4\)$"):
        mean_delta_e_rgb(np.ones((3, 4)), np.ones((3, 4)), np.ones((3, 4)))
    # no pixels: NaN (a mean of nothing), without warnings
    with np.errstate(all="raise"):
        assert np.isnan(mean_delta_e_rgb(np.ones((3, 0)), RGB_TO_XYZ_WHITE, np.ones((3, 0))))
    # one pixel: its own CIEDE2000
    px = np.array([[0.4], [0.2], [0.1]])
    ref = linear_rec709_to_lab(np.array([[0.3, 0.25, 0.2]])).T
    one = mean_delta_e_rgb(px, RGB_TO_XYZ_WHITE, ref, dtype=np.float64)
    assert one == pytest.approx(float(delta_e_ciede2000(linear_rec709_to_lab(px.T), ref.T)[0]), rel=1e-12)
    assert one > 1.0
