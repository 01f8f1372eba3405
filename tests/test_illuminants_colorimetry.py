"""Colorimetry of the rendering RGB: agreement with colour-science, CCT/Duv extremes, gamut policy."""

from __future__ import annotations

import warnings

import colour
import numpy as np
import pytest

from ccnord_usd.illuminants import colorimetry as cm

T_GRID = np.geomspace(1000.0, 100000.0, 41)
DUV_GRID = (-0.10, -0.08, -0.05, -0.02, 0.0, 0.02, 0.05, 0.08, 0.10)


def test_rgb_chromaticities_agree_with_colour_science() -> None:
    rng = np.random.default_rng(3)
    rgb = rng.uniform(0.01, 1.0, (50, 3))
    cs = colour.RGB_COLOURSPACES["ITU-R BT.709"]
    XYZ = colour.RGB_to_XYZ(rgb, cs, apply_cctf_decoding=False)
    np.testing.assert_allclose(cm.rgb_to_XYZ(rgb), XYZ, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(cm.rgb_to_xy(rgb), colour.XYZ_to_xy(XYZ), rtol=1e-12)
    np.testing.assert_allclose(cm.rgb_to_uv(rgb), colour.UCS_to_uv(colour.XYZ_to_UCS(XYZ)), rtol=1e-12)
    uv = cm.rgb_to_uv(rgb)
    np.testing.assert_allclose(cm.uv_to_xy(uv), colour.UCS_uv_to_xy(uv), rtol=1e-12)
    # white (1, 1, 1) is D65
    np.testing.assert_allclose(cm.rgb_to_xy([1.0, 1.0, 1.0]), [0.3127, 0.3290], rtol=0, atol=1e-15)
    np.testing.assert_allclose(cm.XYZ_to_rgb(cm.rgb_to_XYZ(rgb)), rgb, rtol=0, atol=1e-15)


def test_chromaticity_rgb_round_trip() -> None:
    rng = np.random.default_rng(4)
    rgb = rng.uniform(0.0, 1.0, (200, 3))
    rgb[:, rng.integers(0, 3, 200)] = 1.0  # arbitrary but max channel 1 somewhere
    rgb = cm.max_normalise(rgb)
    back = cm.xy_to_rgb(cm.rgb_to_xy(rgb))
    np.testing.assert_allclose(back, rgb, rtol=0, atol=1e-12)
    back_uv = cm.xy_to_rgb(cm.uv_to_xy(cm.rgb_to_uv(rgb)))
    np.testing.assert_allclose(back_uv, rgb, rtol=0, atol=1e-12)


def test_black_and_non_finite_give_nan_not_errors() -> None:
    assert np.all(np.isnan(cm.rgb_to_xy([0.0, 0.0, 0.0])))
    assert np.all(np.isnan(cm.rgb_to_uv([0.0, 0.0, 0.0])))
    assert np.all(np.isnan(cm.max_normalise([0.0, 0.0, 0.0])))
    assert np.all(np.isnan(cm.max_normalise([np.inf, 1.0, 1.0])))
    assert np.all(np.isnan(cm.uv_to_CCT_Duv([np.nan, 0.3])))
    np.testing.assert_allclose(cm.max_normalise([1e308, 1e308, 5e307]), [1.0, 1.0, 0.5])


def test_cct_duv_equals_colour_science_ohno2013() -> None:
    grid = np.array([[t, d] for t in T_GRID for d in DUV_GRID])
    uv = cm.CCT_Duv_to_uv(grid)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # colour warns at the table bounds
        ref = colour.temperature.uv_to_CCT_Ohno2013(uv)
    mine = cm.uv_to_CCT_Duv(uv)
    assert np.all(np.isfinite(mine))
    # colour-science gives Duv NaN for a point exactly on the locus at a table node (sqrt of a tiny
    # negative number); ours clamps to 0 there
    assert np.all(np.isfinite(ref[:, 0]))
    ok = np.isfinite(ref[:, 1])
    assert ok.sum() >= len(ok) - 3 and np.all(np.abs(mine[~ok, 1]) < 1e-9)
    ref = ref[ok]
    mine = mine[ok]
    np.testing.assert_allclose(mine[:, 0], ref[:, 0], rtol=1e-7)  # ties between the last two table rows (1 K apart)
    np.testing.assert_allclose(mine[:, 1], ref[:, 1], rtol=0, atol=1e-7)  # 1e-11 except at 100000 K (ties)


@pytest.mark.parametrize("duv", DUV_GRID)
def test_cct_duv_round_trip_1000_to_100000_K(duv: float) -> None:
    """Round trip (CCT, Duv) -> uv -> (CCT, Duv); documented bounds in docs/illuminants.md."""
    grid = np.stack([T_GRID, np.full_like(T_GRID, duv)], axis=-1)
    back = cm.uv_to_CCT_Duv(cm.CCT_Duv_to_uv(grid))
    assert np.all(np.isfinite(back))
    rel = np.abs(back[:, 0] - T_GRID) / T_GRID
    bound = 1e-5 if abs(duv) <= 0.02 else (1e-4 if abs(duv) <= 0.08 else 1e-3)
    assert rel.max() < bound
    assert np.abs(back[:, 1] - duv).max() < 1e-7


def test_robertson_1968_differs_from_ohno_2013_within_documented_error() -> None:
    """Second colour-science method: Robertson (1968), valid from 1667 K; differences grow off the locus."""
    T = T_GRID[T_GRID >= 1700.0]
    for duv, bound in ((0.0, 0.01), (0.05, 0.01), (-0.05, 0.01), (0.08, 0.01), (-0.08, 0.01)):
        uv = cm.CCT_Duv_to_uv(np.stack([T, np.full_like(T, duv)], axis=-1))
        rob = colour.temperature.uv_to_CCT_Robertson1968(uv)
        ohno = cm.uv_to_CCT_Duv(uv)
        assert (np.abs(rob[:, 0] - ohno[:, 0]) / ohno[:, 0]).max() < bound
        assert np.abs(rob[:, 1] - ohno[:, 1]).max() < 2e-4


def test_cct_outside_table_is_undefined() -> None:
    for t in (990.0, 101000.0, 1e6):
        assert np.all(np.isnan(cm.uv_to_CCT_Duv(cm.CCT_Duv_to_uv([t, 0.0]))))
    for t in (1000.0, 100000.0):
        assert cm.uv_to_CCT_Duv(cm.CCT_Duv_to_uv([t, 0.0]))[0] == pytest.approx(t, rel=1e-6)
    # primaries: red is beyond 1000 K, blue beyond 100000 K
    assert np.all(np.isnan(cm.uv_to_CCT_Duv(cm.rgb_to_uv(np.eye(3)[[0, 2]]))))


def test_gamut_policy_moves_towards_white_and_keeps_hue() -> None:
    xy_1000K = cm.uv_to_xy(cm.CCT_Duv_to_uv([1000.0, 0.0]))
    rgb = cm.xy_to_rgb(xy_1000K)
    assert rgb.min() < 0  # Rec.709 cannot show a 1000 K Planckian light
    mapped, changed = cm.into_rendering_gamut(rgb)
    assert bool(changed) and mapped.min() == pytest.approx(cm.MIN_CHANNEL, rel=1e-12) and mapped.max() == 1.0
    # the mapped chromaticity lies on the segment from D65 to the nominal chromaticity
    w = cm.rgb_to_xy([1.0, 1.0, 1.0])
    m = cm.rgb_to_xy(mapped)
    d1, d2 = m - w, xy_1000K - w
    assert abs(d1[0] * d2[1] - d1[1] * d2[0]) < 1e-12
    assert 0 < np.dot(d1, d2) / np.dot(d2, d2) < 1
    # in-gamut lights are only max-normalised
    inside = np.array([[0.5, 1.0, 0.25], [2.0, 1.0, 1.0]])
    out, ch = cm.into_rendering_gamut(inside)
    assert not ch.any()
    np.testing.assert_array_equal(out, [[0.5, 1.0, 0.25], [1.0, 0.5, 0.5]])
    # zero channel (on the gamut edge) counts as out of gamut
    out, ch = cm.into_rendering_gamut([1.0, 0.0, 0.5])
    assert bool(ch) and out.min() == pytest.approx(cm.MIN_CHANNEL)
    with pytest.raises(ValueError):
        cm.into_rendering_gamut([1.0, 1.0, 1.0], min_channel=1.0)


def test_shipped_planckian_table_is_colour_sciences_and_thread_independent() -> None:
    """The shipped table equals colour-science's up to BLAS summation order, and is what CCT/Duv use.

    Tolerance: the table is a matrix product over 471 wavelengths; a different summation order moves a
    value by a few ulps (relative 1e-13 is ~500 ulps of margin, far below any colorimetric meaning).
    """
    shipped = np.load(cm.PLANCKIAN_TABLE_PATH, allow_pickle=False)
    fresh = cm.compute_planckian_table()
    assert shipped.shape == fresh.shape == (6849, 3)
    np.testing.assert_allclose(shipped, fresh, rtol=1e-13, atol=0.0)
    assert cm._planckian()[0] is not fresh and np.array_equal(cm._planckian()[0], shipped)


# --------------------------------------------------------------------------- worked by hand (issue 16)


def test_conversions_compute_in_float64_and_raise_no_fp_errors():
    from ccnord_usd.illuminants import colorimetry as C

    rgb = np.array([[1.0, 0.6, 0.3], [0.0, 0.0, 0.0], [0.2, 0.5, 1.0]], np.float32)
    XYZ = C.rgb_to_XYZ(rgb.astype(np.float64)).astype(np.float32)
    uv = np.array([[0.2, 0.31], [np.nan, np.nan], [0.25, 0.35]], np.float32)
    xy = np.array([[0.3127, 0.329], [0.4, 0.4]], np.float32)
    cases = [(C.rgb_to_XYZ, rgb), (C.XYZ_to_rgb, XYZ), (C.XYZ_to_xy, XYZ), (C.XYZ_to_uv, XYZ), (C.uv_to_xy, uv),
             (C.xy_to_XYZ, xy), (C.rgb_to_xy, rgb), (C.rgb_to_uv, rgb), (C.max_normalise, rgb), (C.uv_to_CCT_Duv, uv),
             (C.xy_to_rgb, xy)]
    with np.errstate(all="raise"):  # black, NaN: guarded, never computed and discarded
        for f, x in cases:
            got = f(x)
            assert got.dtype == np.float64, f.__name__
            np.testing.assert_array_equal(got, f(x.astype(np.float64)), err_msg=f.__name__)
        d = C.describe_rgb(rgb)
    assert set(d) == {"xy", "uv", "cct_duv"}
    np.testing.assert_array_equal(d["xy"], C.rgb_to_xy(rgb))
    np.testing.assert_array_equal(d["uv"], C.rgb_to_uv(rgb))
    np.testing.assert_array_equal(d["cct_duv"], C.uv_to_CCT_Duv(C.rgb_to_uv(rgb)))
    assert np.isnan(d["xy"][1]).all() and np.isnan(d["cct_duv"][1]).all()  # black: undefined


def test_max_normalise_and_xy_to_XYZ_by_hand():
    from ccnord_usd.illuminants import colorimetry as C

    out = C.max_normalise(np.array([[2.0, 1.0, 0.5], [0.5, 0.25, 0.1]]))  # per row, not the global max
    np.testing.assert_array_equal(out, [[1.0, 0.5, 0.25], [1.0, 0.5, 0.2]])
    assert np.isnan(C.max_normalise(np.array([0.0, 0.0, 0.0]))).all()
    assert np.isnan(C.max_normalise(np.array([1.0, np.inf, 0.0]))).all()
    # xy (0.25, 0.5), Y = 2: X = xY/y = 1, Z = (1 - x - y) Y / y = 1
    np.testing.assert_allclose(C.xy_to_XYZ(np.array([0.25, 0.5]), Y=2.0), [1.0, 2.0, 1.0], rtol=1e-15)
    np.testing.assert_allclose(C.xy_to_XYZ(np.array([0.25, 0.5])), [0.5, 1.0, 0.5], rtol=1e-15)  # Y = 1 default
    # uv of XYZ: u = 4X / (X + 15Y + 3Z), v = 6Y / (...): (1, 1, 1) -> (4/19, 6/19)
    np.testing.assert_allclose(C.XYZ_to_uv(np.array([1.0, 1.0, 1.0])), [4 / 19, 6 / 19], rtol=1e-15)
    np.testing.assert_allclose(C.XYZ_to_uv(np.array([0.1, 0.02, 0.05])), [0.4 / 0.55, 0.12 / 0.55], rtol=1e-14)


def test_into_rendering_gamut_mixes_in_white_just_enough():
    from ccnord_usd.illuminants import colorimetry as C

    rgb = np.array([[1.0, 0.5, -0.2], [0.5, 1.0, 0.1], [2.0, 1.0, 0.02]])
    out, mapped = C.into_rendering_gamut(rgb, min_channel=0.01)
    # row 0: a = (0.01 + 0.2) / 0.99, out = (n + a) / (1 + a): (1, (0.5 + a) / (1 + a), 0.01)
    a = 0.21 / 0.99
    np.testing.assert_allclose(out[0], [1.0, (0.5 + a) / (1 + a), 0.01], rtol=1e-13)
    np.testing.assert_array_equal(out[1], [0.5, 1.0, 0.1])  # in gamut: max-normalised only
    np.testing.assert_array_equal(out[2], [1.0, 0.5, 0.01])  # min exactly at the bound: kept, not mapped
    assert mapped.tolist() == [True, False, False]
    # the chromaticity moves along the straight xy line to the white point (hue kept)
    xy0, xy1, w = C.rgb_to_xy(rgb[0]), C.rgb_to_xy(out[0]), C.rgb_to_xy(np.ones(3))
    cross = (xy1 - w)[0] * (xy0 - w)[1] - (xy1 - w)[1] * (xy0 - w)[0]
    assert abs(cross) < 1e-12 and np.linalg.norm(xy1 - w) < np.linalg.norm(xy0 - w)
    out0, mapped0 = C.into_rendering_gamut(np.array([1.0, 0.5, -0.2]), min_channel=0.0)  # 0 is allowed
    np.testing.assert_allclose(out0, [1.0, (0.5 + 0.2) / 1.2, 0.0], rtol=1e-13, atol=1e-16)
    assert bool(mapped0)
    with pytest.raises(ValueError, match=r"^min_channel must be in \[0, 1\), got 1\.0$"):
        C.into_rendering_gamut(rgb, min_channel=1.0)


def test_largest_channel_is_exactly_one_per_row():
    from ccnord_usd.illuminants import colorimetry as C

    xy = np.array([[0.3127, 0.329], [0.45, 0.41], [0.25, 0.25]])
    rgb = C.xy_to_rgb(xy)
    assert np.array_equal(rgb.max(axis=-1), np.ones(3))  # per row, exactly (documented: no 0.9999999)
    np.testing.assert_allclose(C.rgb_to_xy(rgb), xy, rtol=0, atol=1e-14)
    g = np.random.default_rng(4)
    tri = np.column_stack([g.uniform(0.2, 2.0, 200), g.uniform(-0.3, 1.0, 200), g.uniform(-0.3, 1.0, 200)])
    out, mapped = C.into_rendering_gamut(tri, min_channel=0.02)
    assert mapped.any() and (~mapped).any()
    assert np.array_equal(out.max(axis=-1), np.ones(200))
    np.testing.assert_allclose(out.min(axis=-1)[mapped], 0.02, rtol=1e-12)
