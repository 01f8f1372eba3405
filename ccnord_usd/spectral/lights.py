"""Light spectral power distributions on the spectral grid.

Kinds of light SPD:

- :func:`planckian_spd`: a blackbody by temperature (Planck's law, c2 = 1.4388e-2 m K as in CIE 15:2004);
- :func:`daylight_spd`: CIE daylight by CCT (4000-25000 K; colour-science's D-series construction);
- :func:`measured_spd`: any SPD colour-science 0.4.7 ships (``SDS_ILLUMINANTS``: A, D65, FL1-FL12, FL3.x,
  HP1-5, LED-B1 ... LED-V2, ...; ``SDS_LIGHT_SOURCES``: fluorescent, LED, HPS, metal halide, ... lamps);
- :func:`fit_spd_to_rgb`: a smooth non-negative SPD whose colour (the CIE 1931 observer's linear Rec.709
  response of a perfect white) is a given light colour: for the catalogue's cluster and off-CTC lights,
  which are defined only by a chromaticity.

Every SPD is normalised by :func:`normalise_spd`: the observer's linear Rec.709 response to a perfect white
under it has largest channel 1, as the RGB mode's light colours (so D65 gives exactly (1, 1, 1)).

The fit
-------
The SPD is ``E = B w`` with ``B`` :data:`FIT_BASIS_COUNT` Gaussian bases (centres evenly spaced from 400 to
700 nm, standard deviation :data:`FIT_BASIS_SIGMA_NM`) and ``w >= 0``, found by non-negative least squares
(scipy ``nnls``) of the stacked system ``[W_c A B; sqrt(lambda) D2 B] w = [W_c rgb; 0]``: ``A`` the observer's
Rec.709 response rows, ``D2`` the second difference along wavelength (smoothness), :data:`FIT_COLOUR_WEIGHT`
weighting colour against smoothness :data:`FIT_SMOOTHNESS`.  Deterministic (no random start).  The colour
error it leaves is measured by :func:`fit_error` (docs/spectral.md gives it for the 25 catalogue lights).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ccnord_usd.spectral.grid import BAND_COUNT, WAVELENGTHS_NM, resample

__all__ = [
    "LightSpectrum",
    "normalise_spd",
    "spd_rgb",
    "planckian_spd",
    "daylight_spd",
    "measured_spd",
    "measured_spd_names",
    "fit_spd_to_rgb",
    "fit_error",
    "spd_for_rgb",
]

#: Second radiation constant (m K), CIE 15:2004.
PLANCK_C2_M_K = 1.4388e-2
#: Temperatures (K) accepted by :func:`planckian_spd`.
PLANCKIAN_RANGE_K = (500.0, 1.0e6)
#: CCTs (K) for which CIE daylight is defined.
DAYLIGHT_RANGE_K = (4000.0, 25000.0)

#: Gaussian bases of the fit, their width (nm), the smoothness weight and the colour weight.
FIT_BASIS_COUNT = 16
FIT_BASIS_SIGMA_NM = 20.0
FIT_SMOOTHNESS = 1.0e-3
FIT_COLOUR_WEIGHT = 100.0


@dataclass(frozen=True)
class LightSpectrum:
    """A light's SPD on the grid.

    Attributes
    ----------
    name
        What the light is (``D65``, ``planckian:2856K``, ``fit:offctc_03``).
    values
        ``(31,)`` float64 relative SPD, normalised (:func:`normalise_spd`), read-only.
    rgb
        The observer's linear Rec.709 colour of the light (largest channel 1).
    """

    name: str
    values: np.ndarray
    rgb: tuple[float, float, float]


def _observer_rgb_rows() -> np.ndarray:
    """``(31, 3)`` unnormalised linear Rec.709 colour-matching functions (CIE 1931 x IEC matrix)."""
    return _observer_rows_cached()


@functools.lru_cache(maxsize=1)
def _observer_rows_cached() -> np.ndarray:
    import colour

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    xyz = resample(np.asarray(cmfs.wavelengths), np.asarray(cmfs.values))
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    rows = xyz @ m.T
    # per-channel gains so that D65 (any scale) maps to equal channels: the palette's convention
    from ccnord_usd.spectral.cameras import d65_on_grid

    rows = rows / (rows.T @ d65_on_grid())
    rows.setflags(write=False)
    return rows


def spd_rgb(spd: np.ndarray) -> np.ndarray:
    """``(3,)`` float64 linear Rec.709 colour (observer response of a perfect white) of an SPD, D65 -> equal channels.

    Not normalised: proportional to the SPD's scale.  An all-zero SPD gives zeros; NaN propagates.
    """
    e = np.asarray(spd, dtype=np.float64)
    if e.shape != (BAND_COUNT,):
        raise ValueError(f"SPD must have {BAND_COUNT} samples, got shape {e.shape}")
    return _observer_rgb_rows().T @ e


def normalise_spd(spd: np.ndarray) -> np.ndarray:
    """The SPD scaled so its observer colour (:func:`spd_rgb`) has largest channel 1.

    Parameters
    ----------
    spd
        ``(31,)`` relative SPD, any unit, non-negative.

    Returns
    -------
    numpy.ndarray
        ``(31,)`` float64.

    Raises
    ------
    ValueError
        For a wrong shape, non-finite or negative samples, or an SPD with no positive colour (black).
    """
    e = np.asarray(spd, dtype=np.float64)
    if e.shape != (BAND_COUNT,) or not np.all(np.isfinite(e)) or np.any(e < 0):
        raise ValueError(f"SPD must be {BAND_COUNT} finite non-negative samples")
    peak = float(spd_rgb(e).max())
    if not (peak > 0.0):
        raise ValueError("SPD has no visible power on 400-700 nm")
    return e / peak


def _make(name: str, raw: np.ndarray) -> LightSpectrum:
    values = normalise_spd(raw)
    values.setflags(write=False)
    rgb = spd_rgb(values)
    return LightSpectrum(name=name, values=values, rgb=(float(rgb[0]), float(rgb[1]), float(rgb[2])))


def planckian_spd(cct_k: float) -> LightSpectrum:
    """A blackbody at ``cct_k`` kelvin (Planck's law on the grid), normalised.

    Raises
    ------
    ValueError
        For a temperature outside :data:`PLANCKIAN_RANGE_K` or not finite.
    """
    t = float(cct_k)
    if not (math.isfinite(t) and PLANCKIAN_RANGE_K[0] <= t <= PLANCKIAN_RANGE_K[1]):
        raise ValueError(f"blackbody temperature {cct_k!r} K outside {PLANCKIAN_RANGE_K[0]:g}-{PLANCKIAN_RANGE_K[1]:g} K")
    lam = WAVELENGTHS_NM * 1e-9
    # relative spectral radiant exitance: lambda^-5 / (exp(c2 / (lambda T)) - 1); the exponent is <= 72 here
    raw = lam**-5 / np.expm1(PLANCK_C2_M_K / (lam * t))
    return _make(f"planckian:{t:g}K", raw / raw.max())


def daylight_spd(cct_k: float) -> LightSpectrum:
    """CIE daylight of correlated colour temperature ``cct_k`` (CIE 15:2004 D-series), normalised.

    Raises
    ------
    ValueError
        For a CCT outside :data:`DAYLIGHT_RANGE_K`.
    """
    import colour

    t = float(cct_k)
    if not (math.isfinite(t) and DAYLIGHT_RANGE_K[0] <= t <= DAYLIGHT_RANGE_K[1]):
        raise ValueError(f"daylight CCT {cct_k!r} K outside {DAYLIGHT_RANGE_K[0]:g}-{DAYLIGHT_RANGE_K[1]:g} K")
    xy = colour.temperature.CCT_to_xy_CIE_D(t)
    sd = colour.sd_CIE_illuminant_D_series(xy)
    return _make(f"daylight:{t:g}K", resample(np.asarray(sd.wavelengths), np.asarray(sd.values)))


def measured_spd_names() -> tuple[str, ...]:
    """Names accepted by :func:`measured_spd` (colour-science's illuminants, then its light sources)."""
    import colour

    return tuple(colour.SDS_ILLUMINANTS.keys()) + tuple(k for k in colour.SDS_LIGHT_SOURCES.keys() if k not in colour.SDS_ILLUMINANTS)


def measured_spd(name: str) -> LightSpectrum:
    """A measured (tabulated) SPD that colour-science ships, e.g. ``"D65"``, ``"A"``, ``"FL11"``, ``"LED-B3"``.

    Raises
    ------
    KeyError
        For an unknown name.
    """
    import colour

    table = colour.SDS_ILLUMINANTS if name in colour.SDS_ILLUMINANTS else colour.SDS_LIGHT_SOURCES
    if name not in table:
        raise KeyError(f"unknown SPD {name!r}; see measured_spd_names()")
    sd = table[name]
    return _make(name, np.maximum(resample(np.asarray(sd.wavelengths), np.asarray(sd.values)), 0.0))


@functools.lru_cache(maxsize=1)
def _fit_system() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    centres = np.linspace(WAVELENGTHS_NM[0], WAVELENGTHS_NM[-1], FIT_BASIS_COUNT)
    basis = np.exp(-0.5 * ((WAVELENGTHS_NM[:, None] - centres[None, :]) / FIT_BASIS_SIGMA_NM) ** 2)  # (31, K)
    a = _observer_rgb_rows().T @ basis  # (3, K)
    d2 = np.diff(np.eye(BAND_COUNT), n=2, axis=0) @ basis  # (29, K)
    return basis, a, d2


def fit_spd_to_rgb(rgb: np.ndarray, name: str = "fit") -> LightSpectrum:
    """A smooth non-negative SPD whose observer colour is ``rgb`` (module docstring: "The fit"), normalised.

    Parameters
    ----------
    rgb
        ``(3,)`` linear Rec.709 light colour (any scale, non-negative, not black).

    Raises
    ------
    ValueError
        For a negative, non-finite or black colour.
    """
    from scipy.optimize import nnls

    t = np.asarray(rgb, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(t)) or t.min() < 0 or not t.max() > 0:
        raise ValueError(f"light colour {t.tolist()} must be finite, non-negative and not black")
    t = t / t.max()
    basis, a, d2 = _fit_system()
    lhs = np.vstack([FIT_COLOUR_WEIGHT * a, math.sqrt(FIT_SMOOTHNESS) * d2])
    rhs = np.concatenate([FIT_COLOUR_WEIGHT * t, np.zeros(d2.shape[0])])
    w, _ = nnls(lhs, rhs, maxiter=50 * lhs.shape[1])
    return _make(name, basis @ w)


def fit_error(spectrum: LightSpectrum, rgb: np.ndarray) -> dict[str, float]:
    """How far ``spectrum``'s colour is from ``rgb``: angular error (degrees) and CIE 1931 xy distance.

    Both colours are compared as linear Rec.709 (D65 white); black input gives NaN.
    """
    from ccnord_usd.scene.reflectances import RGB_TO_XYZ

    got = np.asarray(spectrum.rgb, dtype=np.float64)
    want = np.asarray(rgb, dtype=np.float64)
    den = float(np.linalg.norm(got) * np.linalg.norm(want))
    angle = math.degrees(math.acos(max(-1.0, min(1.0, float(got @ want) / den)))) if den > 0 else math.nan
    def xy(v: np.ndarray) -> np.ndarray:
        x = RGB_TO_XYZ @ v
        return x[:2] / x.sum()
    return {"angular_deg": angle, "xy_distance": float(np.linalg.norm(xy(got) - xy(want)))}


def spd_for_rgb(rgb: np.ndarray, name: str) -> LightSpectrum:
    """The SPD the spectral mode gives a light known only by its linear Rec.709 colour.

    The canonical white (1, 1, 1) is CIE D65 itself; any other colour is fitted (:func:`fit_spd_to_rgb`).
    """
    t = np.asarray(rgb, dtype=np.float64).reshape(3)
    if np.all(t == t.max()) and t.max() > 0:
        d65 = measured_spd("D65")
        return LightSpectrum(name=f"{name}:D65", values=d65.values, rgb=d65.rgb)
    return fit_spd_to_rgb(t, name=f"fit:{name}")
