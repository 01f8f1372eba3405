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
