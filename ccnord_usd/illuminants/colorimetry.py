"""Colorimetry of the project's linear rendering RGB: chromaticities, CCT / Duv, gamut policy.

The rendering RGB is **linear Rec.709 / sRGB primaries with a D65 white**
(colour-science's ``"ITU-R BT.709"`` colourspace without its transfer function,
whose matrices are derived from the primaries and white point, so the two
directions are exact inverses; colour-science's ``"sRGB"`` uses the rounded
4-decimal IEC matrices, which are not): RGB ``(1, 1, 1)`` is D65
(x, y) = (0.3127, 0.3290).  Every function here is vectorised over leading axes and
works in float64.

The CCT / Duv function :func:`uv_to_CCT_Duv` evaluates the *Ohno (2013)* method
exactly as ``colour.temperature.uv_to_CCT_Ohno2013`` does (same Planckian table,
built by ``colour.temperature.ohno2013.planckian_table`` from the CIE 1931 2°
observer over 1000 K .. 100000 K with spacing 1.001, same triangular / parabolic
solution), but for many points at once: colour-science loops over points in
Python (about 0.2 ms a point), which is too slow for a per-scene draw.  The tests
check the agreement with colour-science.

References
----------
-   Ohno, Y. (2014). Practical Use and Calculation of CCT and Duv. LEUKOS, 10(1),
    47-55. doi:10.1080/15502724.2014.839020
-   ITU-R BT.709-6 (primaries), CIE 15:2004 (CIE 1960 UCS, D65).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: CCT range of the Planckian table (K): outside it CCT / Duv are reported as undefined.
CCT_MIN_K = 1000.0
CCT_MAX_K = 100000.0
#: Relative slack at the table ends before a CCT counts as out of range.
CCT_RANGE_SLACK = 1e-4
#: Smallest channel of a rendered light, relative to its largest (see :func:`into_rendering_gamut`).
MIN_CHANNEL = 0.01

RENDERING_RGB = "linear Rec.709 primaries, D65 white (colour-science 'ITU-R BT.709' colourspace, no transfer function)"


@functools.cache
def _matrices() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(RGB->XYZ, XYZ->RGB) of the rendering RGB, from colour-science."""
    import colour

    cs = colour.RGB_COLOURSPACES["ITU-R BT.709"]
    return np.asarray(cs.matrix_RGB_to_XYZ, dtype=np.float64), np.asarray(cs.matrix_XYZ_to_RGB, dtype=np.float64)


def rgb_to_XYZ(rgb: ArrayLike) -> NDArray[np.float64]:
    """Linear rendering RGB to CIE XYZ (D65-relative, Y of white (1,1,1) is 1)."""
    return np.asarray(rgb, dtype=np.float64) @ _matrices()[0].T


def XYZ_to_rgb(XYZ: ArrayLike) -> NDArray[np.float64]:
    """CIE XYZ to linear rendering RGB (out-of-gamut colours give negative channels)."""
    return np.asarray(XYZ, dtype=np.float64) @ _matrices()[1].T


def XYZ_to_xy(XYZ: ArrayLike) -> NDArray[np.float64]:
    """CIE 1931 xy from XYZ; NaN where X + Y + Z is 0 (black)."""
    XYZ = np.asarray(XYZ, dtype=np.float64)
    s = XYZ.sum(axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        xy = np.where(s > 0, XYZ[..., :2] / np.where(s > 0, s, 1.0), np.nan)
    return xy


def XYZ_to_uv(XYZ: ArrayLike) -> NDArray[np.float64]:
    """CIE 1960 UCS uv from XYZ: u = 4X / (X + 15Y + 3Z), v = 6Y / (X + 15Y + 3Z); NaN for black."""
    XYZ = np.asarray(XYZ, dtype=np.float64)
    d = XYZ[..., 0] + 15.0 * XYZ[..., 1] + 3.0 * XYZ[..., 2]
    ok = d > 0
    dd = np.where(ok, d, 1.0)
    uv = np.stack([4.0 * XYZ[..., 0] / dd, 6.0 * XYZ[..., 1] / dd], axis=-1)
    return np.where(ok[..., None], uv, np.nan)


def uv_to_xy(uv: ArrayLike) -> NDArray[np.float64]:
    """CIE 1960 uv to CIE 1931 xy: x = 3u / (2u - 8v + 4), y = 2v / (2u - 8v + 4)."""
    uv = np.asarray(uv, dtype=np.float64)
    d = 2.0 * uv[..., 0] - 8.0 * uv[..., 1] + 4.0
    return np.stack([3.0 * uv[..., 0] / d, 2.0 * uv[..., 1] / d], axis=-1)


def xy_to_XYZ(xy: ArrayLike, Y: float = 1.0) -> NDArray[np.float64]:
    """CIE xy (y > 0) to XYZ with luminance ``Y``."""
    xy = np.asarray(xy, dtype=np.float64)
    x, y = xy[..., 0], xy[..., 1]
    return np.stack([x * Y / y, np.full_like(x, Y), (1.0 - x - y) * Y / y], axis=-1)


def rgb_to_xy(rgb: ArrayLike) -> NDArray[np.float64]:
    """CIE 1931 xy of linear rendering RGB (scale-invariant; NaN for black)."""
    return XYZ_to_xy(rgb_to_XYZ(rgb))


def rgb_to_uv(rgb: ArrayLike) -> NDArray[np.float64]:
    """CIE 1960 uv of linear rendering RGB (scale-invariant; NaN for black)."""
    return XYZ_to_uv(rgb_to_XYZ(rgb))


def xy_to_rgb(xy: ArrayLike) -> NDArray[np.float64]:
    """Linear rendering RGB of chromaticity xy, scaled so the largest channel is 1 (may be negative)."""
    rgb = XYZ_to_rgb(xy_to_XYZ(xy))
    return rgb / np.max(rgb, axis=-1, keepdims=True)


def max_normalise(rgb: ArrayLike) -> NDArray[np.float64]:
    """Scale each triplet so its largest channel is 1.

    Black (all channels <= 0) and non-finite triplets give NaN; huge values do
    not overflow (one division).
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    m = np.max(rgb, axis=-1, keepdims=True)
    ok = np.isfinite(m) & (m > 0)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        out = np.where(ok, rgb / np.where(ok, m, 1.0), np.nan)
    return out


def into_rendering_gamut(rgb: ArrayLike, min_channel: float = MIN_CHANNEL) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """The project's out-of-gamut policy: desaturate towards the white point.

    A light whose chromaticity lies outside (or on the edge of) the Rec.709
    triangle has a negative (or zero) channel, which no renderer can emit.  The
    triplet is max-normalised and, where its smallest channel is below
    ``min_channel``, mixed with the rendering white (1, 1, 1) just enough that the
    smallest channel equals ``min_channel``:
    ``rgb' = (rgb + a) / (1 + a)`` with ``a = (min_channel - min(rgb)) / (1 - min_channel)``.
    Adding white moves the chromaticity along the straight xy line towards D65,
    so the dominant wavelength (hue) is kept and only purity is lost, by the least
    amount that makes the light renderable with every channel strictly positive.

    Parameters
    ----------
    rgb
        Linear rendering RGB triplets (..., 3); the largest channel must be positive.
    min_channel
        Smallest allowed channel relative to the largest, in [0, 1).

    Returns
    -------
    (rgb, mapped)
        Max-normalised, in-gamut triplets and a boolean array telling which were changed.
    """
    if not 0.0 <= min_channel < 1.0:
        raise ValueError(f"min_channel must be in [0, 1), got {min_channel}")
    n = max_normalise(rgb)
    lo = np.min(n, axis=-1, keepdims=True)
    mapped = lo < min_channel
    a = np.where(mapped, (min_channel - lo) / (1.0 - min_channel), 0.0)
    out = (n + a) / (1.0 + a)
    out = np.where(mapped, out, n)
    # exact values at the extremes (no 0.9999999 largest channel)
    out = out / np.max(out, axis=-1, keepdims=True)
    return out, mapped[..., 0]


_NEIGHBOURS = np.array([-1, 0, 1], dtype=np.int64)
_T_LO = CCT_MIN_K * (1.0 - CCT_RANGE_SLACK)
_T_HI = CCT_MAX_K * (1.0 + CCT_RANGE_SLACK)


#: The Ohno (2013) Planckian table (T, u, v), shipped as data: colour-science computes it with a BLAS
#: matrix product whose summation order (hence the last bits, and through Ohno's parabolic fit the
#: 8th digit of some Duv values) depends on the BLAS thread count.  Shipping the table computed once
#: (colour-science 0.4.7, CIE 1931 2 degree CMFs, 1000..100000 K, default spacing, 2 BLAS threads: the
#: values the first datasets were made with) makes every generated stage independent of the machine.
PLANCKIAN_TABLE_PATH = Path(__file__).resolve().parent.parent / "data" / "planckian_ohno2013.npy"


def compute_planckian_table() -> NDArray[np.float64]:
    """colour-science's Ohno (2013) Planckian table (T, u, v) over the project's CCT range (slow, BLAS-dependent)."""
    from colour.colorimetry import handle_spectral_arguments
    from colour.temperature.ohno2013 import CCT_DEFAULT_SPACING_OHNO2013, planckian_table

    cmfs, _ = handle_spectral_arguments(None)
    return np.asarray(planckian_table(cmfs, CCT_MIN_K, CCT_MAX_K, CCT_DEFAULT_SPACING_OHNO2013), dtype=np.float64)


@functools.cache
def _planckian() -> tuple[NDArray[np.float64], object]:
    """The shipped Ohno (2013) Planckian table (T, u, v) and a KD-tree over its uv."""
    from scipy.spatial import cKDTree

    table = np.load(PLANCKIAN_TABLE_PATH, allow_pickle=False)
    return table, cKDTree(table[:, 1:3])


def uv_to_CCT_Duv(uv: ArrayLike) -> NDArray[np.float64]:
    """CCT (K) and signed Duv of CIE 1960 uv by the Ohno (2013) method, vectorised.

    Same numbers as ``colour.temperature.uv_to_CCT_Ohno2013`` (default table),
    for many points at once.  The result is set to NaN (undefined) where the CCT
    falls outside 1000 K .. 100000 K (beyond the table, where Ohno's solution
    extrapolates), where the input is not finite, or where the solution is not
    finite.  Beyond |Duv| = 0.05 the CCT is still computed but is a formal value
    (CCT is defined by the CIE only close to the locus); see docs/illuminants.md
    for the measured round-trip error there.

    Parameters
    ----------
    uv
        CIE 1960 UCS uv, shape (..., 2).

    Returns
    -------
    numpy.ndarray
        (..., 2): CCT in kelvin and Duv.
    """
    uv = np.asarray(uv, dtype=np.float64)
    shape = uv.shape
    pts = uv.reshape(-1, 2)
    table, tree = _planckian()
    finite = np.isfinite(pts).all(axis=-1)
    safe = np.where(finite[:, None], pts, table[len(table) // 2, 1:3])
    _, idx = tree.query(safe)
    idx = np.clip(np.asarray(idx, dtype=np.int64), 1, len(table) - 2)
    rows = table[idx[:, None] + _NEIGHBOURS]  # (n, 3 neighbours: previous, nearest, next; T u v)
    T3 = rows[..., 0]
    d3 = np.hypot(rows[..., 1] - safe[:, :1], rows[..., 2] - safe[:, 1:])
    Tp, Ti, Tn = T3.T
    dp, di, dn = d3.T
    # triangular solution
    du = rows[:, 2, 1] - rows[:, 0, 1]
    dv = rows[:, 2, 2] - rows[:, 0, 2]
    length = np.hypot(du, dv)
    x_l = (dp * dp - dn * dn + length * length) / (2.0 * length * length)  # x / l
    sign = np.sign(safe[:, 1] - (rows[:, 0, 2] + dv * x_l))
    T_t = Tp + (Tn - Tp) * x_l
    x = x_l * length
    D_t = np.sqrt(np.maximum(dp * dp - x * x, 0.0)) * sign
    # parabolic solution
    X = (Tn - Ti) * (Tp - Tn) * (Ti - Tp)
    a = (Tp * (dn - di) + Ti * (dp - dn) + Tn * (di - dp)) / X
    b = -(Tp * Tp * (dn - di) + Ti * Ti * (dp - dn) + Tn * Tn * (di - dp)) / X
    c = -(dp * (Tn - Ti) * Ti * Tn + di * (Tp - Tn) * Tp * Tn + dn * (Ti - Tp) * Tp * Ti) / X
    with np.errstate(divide="ignore", invalid="ignore"):
        T_p = -b / (2.0 * a)
        D_p = (a * T_p * T_p + b * T_p + c) * sign
    use_p = np.abs(D_t) >= 0.002
    T = np.where(use_p, T_p, T_t)
    D = np.where(use_p, D_p, D_t)
    ok = finite & (T >= _T_LO) & (T <= _T_HI) & np.isfinite(D)  # NaN T fails the comparisons
    out = np.where(ok[:, None], np.stack([T, D], axis=-1), np.nan)
    return out.reshape(shape)


def CCT_Duv_to_uv(cct_duv: ArrayLike) -> NDArray[np.float64]:
    """CIE 1960 uv of (CCT in K, Duv): the Planckian point offset by Duv along the locus normal.

    Delegates to ``colour.temperature.CCT_to_uv_Ohno2013`` (Planck's law with the
    CIE 1931 2° observer); valid for any CCT > 0, used here in 1000 K .. 100000 K.
    """
    from colour.temperature import CCT_to_uv_Ohno2013

    return np.asarray(CCT_to_uv_Ohno2013(np.asarray(cct_duv, dtype=np.float64)), dtype=np.float64)


def describe_rgb(rgb: ArrayLike) -> dict[str, NDArray[np.float64]]:
    """xy, uv and (CCT, Duv) of linear rendering RGB triplets (..., 3), vectorised."""
    XYZ = rgb_to_XYZ(rgb)
    uv = XYZ_to_uv(XYZ)
    return {"xy": XYZ_to_xy(XYZ), "uv": uv, "cct_duv": uv_to_CCT_Duv(uv)}
