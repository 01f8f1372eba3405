"""Vectorised CIEDE2000 colour difference and linear Rec.709 -> CIELAB conversion.

:func:`delta_e_ciede2000` follows Sharma, Wu and Dalal (2005) exactly,
including their conventions for achromatic colours (hue 0 when a' = b = 0;
hue difference 0 and mean hue h1' + h2' when C1' C2' = 0).  It works on any
(..., 3) float arrays in float64 and agrees with ``colour.delta_E(...,
method="CIE 2000")`` to round-off (tested to 1e-9); it avoids ``np.select``
and repeated temporaries, which makes it several times faster over a full
image (see ``bench/bench_ciede2000.py``).

:func:`mean_delta_e_rgb` is the benchmark's fused path: linear RGB pixels (channel-first) ->
a 3x3 matrix per call (von Kries correction, exposure and RGB -> XYZ / white folded into one
matrix) -> CIELAB -> CIEDE2000 against a precomputed reference Lab -> mean, in cache-sized
chunks and in float32 by default (float64 on request).  Its float32 results differ from the
float64 ones by at most :data:`FLOAT32_MEAN_BOUND` (mean ΔE00; measured on full-size renders
by ``bench/bench_metric_cost.py``, tested in ``tests/test_constancy_ciede2000.py``).

References
----------
G. Sharma, W. Wu, E. N. Dalal, "The CIEDE2000 color-difference formula:
implementation notes, supplementary test data, and mathematical observations",
Color Research & Application 30(1), 2005.
"""

from __future__ import annotations

import math

import numpy as np

#: Rec.709 primaries and the D65 white point (CIE 1931 xy).
REC709_PRIMARIES_XY = ((0.64, 0.33), (0.30, 0.60), (0.15, 0.06))
D65_XY = (0.3127, 0.3290)

_25_POW_7 = 25.0**7
_DEG = 180.0 / math.pi
_RAD = math.pi / 180.0


def rgb_to_xyz_matrix(primaries_xy=REC709_PRIMARIES_XY, white_xy=D65_XY) -> np.ndarray:
    """The normalised primary matrix: linear RGB -> XYZ with RGB (1,1,1) -> white with Y = 1."""
    p = np.array([[x / y, 1.0, (1.0 - x - y) / y] for x, y in primaries_xy]).T  # columns: XYZ of primaries
    wx, wy = white_xy
    w = np.array([wx / wy, 1.0, (1.0 - wx - wy) / wy])
    s = np.linalg.solve(p, w)
    return p * s


RGB_TO_XYZ: np.ndarray = rgb_to_xyz_matrix()
RGB_TO_XYZ.setflags(write=False)
#: XYZ of the white RGB (1, 1, 1): the CIELAB reference white.
WHITE_XYZ: np.ndarray = RGB_TO_XYZ.sum(axis=1)
WHITE_XYZ.setflags(write=False)

_EPSILON = 216.0 / 24389.0
_KAPPA = 24389.0 / 27.0


def rec709_luminance(rgb: np.ndarray) -> np.ndarray:
    """Relative luminance Y of linear Rec.709 RGB (..., 3)."""
    return np.asarray(rgb, dtype=np.float64) @ RGB_TO_XYZ[1]


def linear_rec709_to_lab(rgb: np.ndarray) -> np.ndarray:
    """Linear Rec.709 / D65 RGB (..., 3) -> CIELAB (L*, a*, b*) with white RGB (1, 1, 1).

    CIE 15 with the exact constants epsilon = 216/24389 and kappa = 24389/27.
    Values are not clipped: negative or > 1 RGB give L* < 0 or > 100.
    """
    xyz = np.asarray(rgb, dtype=np.float64) @ (RGB_TO_XYZ / WHITE_XYZ[:, None]).T
    big = xyz > _EPSILON
    f = np.where(big, np.cbrt(xyz), (_KAPPA * xyz + 16.0) / 116.0)
    lab = np.empty_like(f)
    lab[..., 0] = 116.0 * f[..., 1] - 16.0
    lab[..., 1] = 500.0 * (f[..., 0] - f[..., 1])
    lab[..., 2] = 200.0 * (f[..., 1] - f[..., 2])
    return lab


def _hue_deg(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Hue angle in degrees in [0, 360); 0 where a = b = 0 (Sharma's convention)."""
    h = np.arctan2(b, a) * _DEG
    h[h < 0] += 360.0
    h[(a == 0) & (b == 0)] = 0.0
    return h


#: Chroma above which sqrt(C^7 / (C^7 + 25^7)) is 1 in float64 (and float32): C is clamped there
#: before the 7th power, which changes no value and keeps C^7 finite (float32 overflows at C ~ 3e5).
_C7_CLAMP = 1e4


#: Float32 clamp of ((h_bar - 275) / 25)^2 in the rotation term (see :func:`_ciede2000_planes`).
_Z2_CLAMP_F32 = 25.0


def _pow7(x: np.ndarray) -> np.ndarray:
    x = np.minimum(x, _C7_CLAMP)
    x2 = x * x
    x3 = x2 * x
    return x3 * x3 * x


# cos / sin of the constant angles in T = 1 - 0.17 cos(h - 30) + 0.24 cos(2h) + 0.32 cos(3h + 6) - 0.20 cos(4h - 63)
_C30, _S30 = math.cos(30 * _RAD), math.sin(30 * _RAD)
_C6, _S6 = math.cos(6 * _RAD), math.sin(6 * _RAD)
_C63, _S63 = math.cos(63 * _RAD), math.sin(63 * _RAD)
# T = 1 - 0.17 cos(h-30) + 0.24 cos 2h + 0.32 cos(3h+6) - 0.20 cos(4h-63), with cos 2h = 2q-1,
# cos 3h = c(4q-3), sin 3h = s(4q-1), cos 4h = 8q^2-8q+1, sin 4h = 4sc(2q-1), q = c^2:
# T = TA0 + TA1 q + TA2 q^2 + c (TB0 + TB1 q) + s (TC0 + TC1 q) + s c (TD0 + TD1 q).
_TA0 = 1.0 - 0.24 - 0.20 * _C63
_TA1 = 0.48 + 1.6 * _C63
_TA2 = -1.6 * _C63
_TB0 = -0.17 * _C30 - 0.96 * _C6
_TB1 = 1.28 * _C6
_TC0 = -0.17 * _S30 + 0.32 * _S6
_TC1 = -1.28 * _S6
_TD0 = 0.8 * _S63
_TD1 = -1.6 * _S63


def delta_e_ciede2000(
    lab1: np.ndarray, lab2: np.ndarray, *, k_l: float = 1.0, k_c: float = 1.0, k_h: float = 1.0
) -> np.ndarray:
    """CIEDE2000 colour difference between CIELAB arrays of shape (..., 3).

    Returns an array of the broadcast leading shape (float64).  NaN in gives NaN out.

    Notes
    -----
    Algebraically identical to Sharma et al.'s equations, arranged to need one
    arctan2 per pixel instead of two and no cosines of multiple angles:

    * the hue difference term ``2 sqrt(C1' C2') sin(dh'/2)`` equals
      ``sqrt(2) x / sqrt(P + d)`` with ``P = C1' C2'``, ``x = a1' b2 - a2' b1``
      and ``d = a1' a2' + b1 b2`` (stable for ``d >= 0``), and
      ``sign(x) sqrt(2 (P - d))`` (stable for ``d < 0``);
    * the mean hue (Sharma's rule: the middle of the shorter arc; the
      chromatic colour's hue when one colour is achromatic) is the direction
      of the sum of the two unit hue vectors;
    * T is a polynomial in cos and sin of the mean hue (multiple-angle
      identities).

    Exactly opposite hues (``x = 0``, ``d < 0``) fall back to the textbook
    formulas for those pixels.
    """
    x1 = np.asarray(lab1, dtype=np.float64)
    x2 = np.asarray(lab2, dtype=np.float64)
    shape = np.broadcast_shapes(x1.shape, x2.shape)
    if shape[-1:] != (3,):
        raise ValueError(f"CIELAB arrays need a last axis of length 3, got {x1.shape} and {x2.shape}")
    x1 = np.broadcast_to(x1, shape).reshape(-1, 3)
    x2 = np.broadcast_to(x2, shape).reshape(-1, 3)
    n = x1.shape[0]
    out = np.empty(n)
    for start in range(0, n, CHUNK):  # cache-sized chunks: the chain of temporaries stays in L2
        stop = min(start + CHUNK, n)
        out[start:stop] = _ciede2000_planes(x1[start:stop].T, x2[start:stop].T, k_l, k_c, k_h)
    return out.reshape(shape[:-1])


#: Pixels per chunk in :func:`delta_e_ciede2000`.
CHUNK = 8192


def _ciede2000_planes(
    x1: np.ndarray, x2: np.ndarray, k_l: float, k_c: float, k_h: float, c_ab2: np.ndarray | None = None
) -> np.ndarray:
    """CIEDE2000 of (3, N) channel-first CIELAB arrays (views are fine).

    ``c_ab2``: ``sqrt(a2^2 + b2^2)`` of ``x2`` if already known (:func:`lab_chroma`; the same values).
    """
    l1, a1, b1 = x1
    l2, a2, b2 = x2

    if c_ab2 is None:
        c_ab2 = np.sqrt(a2 * a2 + b2 * b2)
    c7 = _pow7(0.5 * (np.sqrt(a1 * a1 + b1 * b1) + c_ab2))
    g1 = 1.0 + 0.5 * (1.0 - np.sqrt(c7 / (c7 + _25_POW_7)))
    ap1 = a1 * g1
    ap2 = a2 * g1
    cp1 = np.sqrt(ap1 * ap1 + b1 * b1)
    cp2 = np.sqrt(ap2 * ap2 + b2 * b2)

    # Hue difference term dH' = 2 sqrt(P) sin(dh'/2); dH'^2 = 2 (P - d) = 2 x^2 / (P + d).
    prod = cp1 * cp2
    dot = ap1 * ap2 + b1 * b2
    cross = ap1 * b2 - ap2 * b1
    # Select without np.where (slow on random masks): m A + (1 - m) B with both branches finite
    # (A's denominator P + |d| equals P + d where A is used, and is >= P elsewhere, so A <= 2 P).
    m = (dot >= 0.0).astype(cp1.dtype)
    arg = (2.0 * cross) * (cross / np.maximum(prod + np.abs(dot), np.finfo(cp1.dtype).tiny))
    arg *= m
    m -= 1.0
    arg -= m * (2.0 * (prod - dot))
    d_hp = np.copysign(np.sqrt(arg), cross)

    # Mean hue direction: unit hue vectors summed (an achromatic colour contributes nothing).
    with np.errstate(divide="ignore", invalid="ignore"):
        inv1 = 1.0 / cp1
        inv2 = 1.0 / cp2
        mc = ap1 * inv1 + ap2 * inv2
        ms = b1 * inv1 + b2 * inv2
    special = cross == 0.0  # achromatic or exactly (anti)parallel hues: fix the rare cases
    if special.any():
        idx = np.flatnonzero(special)
        c1, c2 = cp1[idx], cp2[idx]
        u1 = np.where(c1 > 0.0, 1.0 / np.where(c1 > 0.0, c1, 1.0), 0.0)
        u2 = np.where(c2 > 0.0, 1.0 / np.where(c2 > 0.0, c2, 1.0), 0.0)
        mc[idx] = ap1[idx] * u1 + ap2[idx] * u2
        ms[idx] = b1[idx] * u1 + b2[idx] * u2
        grey = idx[(c1 == 0.0) & (c2 == 0.0)]
        mc[grey] = 1.0  # both achromatic: h_bar = 0
        opposite = special & (prod > 0.0) & (dot < 0.0)
        if opposite.any():
            _opposite_fix(opposite, ap1, b1, ap2, b2, prod, mc, ms, d_hp)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_m = 1.0 / np.sqrt(mc * mc + ms * ms)
    # Nearly opposite hues whose unit vectors cancel (or whose sum underflows when squared) in the
    # working precision, mostly float32 with a tiny b*: the direction is lost, so those pixels take
    # Sharma's degree rule for the mean hue (NaN input stays NaN there).
    lost = np.flatnonzero(~np.isfinite(inv_m))
    if lost.size:
        _mean_hue_fix(lost, ap1, b1, ap2, b2, mc, ms)
        inv_m[lost] = 1.0 / np.sqrt(mc[lost] * mc[lost] + ms[lost] * ms[lost])
    ch = mc * inv_m
    sh = ms * inv_m
    h_bar = np.arctan2(sh, ch)
    h_bar *= _DEG
    h_bar += 360.0 * (h_bar < 0.0)  # to [0, 360) (a ufunc where= is slow on random masks)

    # T as a polynomial in c = cos(h_bar), s = sin(h_bar), q = c^2 (multiple-angle identities).
    q = ch * ch
    t = (_TA0 + q * (_TA1 + q * _TA2)) + ch * (_TB0 + _TB1 * q) + sh * ((_TC0 + _TC1 * q) + ch * (_TD0 + _TD1 * q))

    l_bar = 0.5 * (l1 + l2)
    c_bar_p = 0.5 * (cp1 + cp2)
    lm50 = (l_bar - 50.0) ** 2
    s_l = 1.0 + 0.015 * lm50 / np.sqrt(20.0 + lm50)
    s_c = 1.0 + 0.045 * c_bar_p
    s_h = 1.0 + 0.015 * c_bar_p * t
    cbp7 = _pow7(c_bar_p)
    r_c = 2.0 * np.sqrt(cbp7 / (cbp7 + _25_POW_7))
    z = (h_bar - 275.0) * (1.0 / 25.0)
    z *= z
    # z^2 clamped: exp(-z^2) and sin(2 d_theta) stay far from subnormal numbers, on which numpy's
    # float32 exp and sin are ~20-30x slower.  At the clamp |R_T| < 3e-11 (float32) / 1e-34
    # (float64) and it only enters as R_T dC dH <= |R_T| (dC^2 + dH^2) / 2: ΔE changes by less
    # than 2e-11 of itself (float32: far below its rounding), 1e-34 (float64).
    np.minimum(z, _Z2_CLAMP_F32 if z.dtype == np.float32 else 80.0, out=z)
    np.negative(z, out=z)
    np.exp(z, out=z)  # d_theta = 30 exp(-z^2) degrees
    z *= 60.0 * _RAD  # 2 d_theta in radians
    np.sin(z, out=z)
    z *= r_c  # -R_T (the sign is applied below)

    dl = l2 - l1
    dl /= s_l if k_l == 1.0 else k_l * s_l
    dc = cp2 - cp1
    dc /= s_c if k_c == 1.0 else k_c * s_c
    dhh = d_hp / (s_h if k_h == 1.0 else k_h * s_h)
    out = dl * dl
    out += dc * dc
    out += dhh * dhh
    dc *= dhh
    dc *= z
    out -= dc  # + R_T dC dH
    return np.sqrt(out, out=out)


def _sharma_mean_hue(h1: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """Sharma et al.'s mean hue (degrees) of two chromatic hues in [0, 360)."""
    hs = h1 + h2
    return np.where(np.abs(h1 - h2) > 180.0, np.where(hs < 360.0, (hs + 360.0) * 0.5, (hs - 360.0) * 0.5), hs * 0.5)


def _opposite_fix(sel, ap1, b1, ap2, b2, prod, mc, ms, d_hp) -> None:
    """Exactly opposite hues: Sharma's degree formulas for the hue difference and mean hue."""
    h1 = _hue_deg(b1[sel], ap1[sel])
    h2 = _hue_deg(b2[sel], ap2[sel])
    dh = h2 - h1  # |dh| = 180 exactly: no wrap
    d_hp[sel] = 2.0 * np.sqrt(prod[sel]) * np.sin(dh * (0.5 * _RAD))
    hb = _sharma_mean_hue(h1, h2)
    mc[sel] = np.cos(hb * _RAD)
    ms[sel] = np.sin(hb * _RAD)


def _mean_hue_fix(sel, ap1, b1, ap2, b2, mc, ms) -> None:
    """Mean hue direction of the pixels ``sel`` by Sharma's degree rule (their unit vectors cancelled)."""
    hb = _sharma_mean_hue(_hue_deg(b1[sel], ap1[sel]), _hue_deg(b2[sel], ap2[sel]))
    mc[sel] = np.cos(hb * _RAD)
    ms[sel] = np.sin(hb * _RAD)


#: Largest |float32 - float64| of :func:`mean_delta_e_rgb` (mean ΔE00) accepted: the float32 path's
#: documented bound (measured on full-size renders: see docs/benchmark.md).
FLOAT32_MEAN_BOUND = 1e-4
#: Pixels per chunk of :func:`mean_delta_e_rgb` and :func:`lab_planes` (256 kB per float32 temporary: the
#: chain stays in L2/L3; 65536 measured ~8 % faster than 16384 at 1400x965, issue 9).
FUSED_CHUNK = 65536
#: Linear RGB -> XYZ / white (rows: X/Xw, Y, Z/Zw): what :func:`linear_rec709_to_lab` applies.
RGB_TO_XYZ_WHITE: np.ndarray = RGB_TO_XYZ / WHITE_XYZ[:, None]
RGB_TO_XYZ_WHITE.setflags(write=False)


def _lab_chunk(pixels: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(3, n) channel-first RGB -> (3, n) CIELAB of ``matrix @ pixels`` (matrix: RGB -> XYZ/white)."""
    f = matrix @ pixels
    flat = f.reshape(-1)
    lin = np.flatnonzero(flat <= _EPSILON)  # the linear segment: few pixels (indices beat a boolean mask)
    if lin.size:
        low = flat[lin]
    np.cbrt(f, out=f)
    if lin.size:
        flat[lin] = (_KAPPA * low + 16.0) / 116.0
    fx, fy, fz = f
    lab = np.empty_like(f)
    np.multiply(fy, 116.0, out=lab[0])
    lab[0] -= 16.0
    np.subtract(fx, fy, out=lab[1])
    lab[1] *= 500.0
    np.subtract(fy, fz, out=lab[2])
    lab[2] *= 200.0
    return lab


def _check_pixels(pixels: np.ndarray, matrix: np.ndarray, dtype) -> tuple[np.ndarray, np.ndarray]:
    px = np.asarray(pixels)
    if px.ndim != 2 or px.shape[0] != 3:
        raise ValueError(f"expected (3, N) channel-first pixels, got shape {px.shape}")
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (3, 3):
        raise ValueError(f"expected a 3x3 matrix, got shape {m.shape}")
    return px.astype(dtype, copy=False), m.astype(dtype)


def lab_planes(pixels: np.ndarray, matrix: np.ndarray, *, dtype=np.float32) -> np.ndarray:
    """CIELAB (3, N) of ``matrix @ pixels``: channel-first linear RGB (3, N), ``matrix`` RGB -> XYZ/white.

    With ``matrix = RGB_TO_XYZ_WHITE * s`` (s: per-channel factors, e.g. a von Kries
    correction times an exposure) this is :func:`linear_rec709_to_lab` of ``rgb * s``, computed
    in ``dtype`` (float32 by default) in chunks of :data:`FUSED_CHUNK` pixels.  Not clipped;
    NaN in gives NaN out; float32 overflows (Inf) for XYZ above ~3e38.
    """
    px, m = _check_pixels(pixels, matrix, dtype)
    n = px.shape[1]
    out = np.empty((3, n), dtype=dtype)
    for start in range(0, n, FUSED_CHUNK):
        stop = min(start + FUSED_CHUNK, n)
        out[:, start:stop] = _lab_chunk(px[:, start:stop], m)
    return out


def lab_chroma(lab: np.ndarray, *, dtype=np.float32) -> np.ndarray:
    """(N,) chroma ``sqrt(a^2 + b^2)`` of (3, N) CIELAB in ``dtype``: the reference's part of
    :func:`mean_delta_e_rgb` that does not depend on the estimate (computed once per image)."""
    ab = np.asarray(lab).astype(dtype, copy=False)
    return np.sqrt(ab[1] * ab[1] + ab[2] * ab[2])


def mean_delta_e_rgb(
    pixels: np.ndarray,
    matrix: np.ndarray,
    reference_lab: np.ndarray,
    *,
    dtype=np.float32,
    reference_chroma: np.ndarray | None = None,
) -> float:
    """Mean CIEDE2000 between ``lab_planes(pixels, matrix)`` and ``reference_lab`` (both (3, N)).

    Fused and chunked (:data:`FUSED_CHUNK` pixels: the chain of temporaries stays in cache):
    per chunk the Lab conversion, :func:`delta_e_ciede2000`'s formulas in ``dtype`` (float32
    by default; ``reference_lab`` is used in that dtype) and a float64 sum; the mean is the
    sum of the chunk sums over N, so the result depends only on the pixels and their order
    (deterministic).  The float32 result is within :data:`FLOAT32_MEAN_BOUND` of the float64
    one (measured; see the module docstring).  0 pixels give NaN; NaN pixels give NaN.
    ``reference_chroma``: :func:`lab_chroma` of ``reference_lab`` in ``dtype`` if already computed
    (the same result, one step less per pixel and estimate).
    """
    px, m = _check_pixels(pixels, matrix, dtype)
    ref = np.asarray(reference_lab).astype(dtype, copy=False)
    if ref.shape != px.shape:
        raise ValueError(f"reference Lab shape {ref.shape} differs from the pixels' {px.shape}")
    n = px.shape[1]
    if n == 0:
        return float("nan")
    total = 0.0
    for start in range(0, n, FUSED_CHUNK):
        stop = min(start + FUSED_CHUNK, n)
        lab = _lab_chunk(px[:, start:stop], m)
        c2 = None if reference_chroma is None else reference_chroma[start:stop]
        de = _ciede2000_planes(lab, ref[:, start:stop], 1.0, 1.0, 1.0, c2)
        total += float(de.sum(dtype=np.float64))
    return total / n
