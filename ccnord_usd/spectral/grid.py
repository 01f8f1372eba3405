"""The spectral grid of the spectral mode, and resampling of tabulated spectra onto it.

Every spectrum (light SPD, reflectance, camera sensitivity) is held on one grid: 400 to 700 nm in
10 nm steps, 31 bands (the grid of most measured reflectance sets and of spectral colour-constancy
data; measured with colour-science's 1 nm tables, 395-705 nm holds 99.89 / 99.97 / 99.86 % of the CIE 1931
x-bar / y-bar / z-bar weight of D65, docs/spectral.md).  A sample is the value at the band centre; integrals are sums over
the 31 samples (rectangle rule with a constant 10 nm step, which every normalisation divides out).
"""

from __future__ import annotations

import numpy as np

__all__ = ["WAVELENGTHS_NM", "BAND_COUNT", "STEP_NM", "resample"]

#: Shortest and longest wavelength (nm) and the step (nm).
START_NM, END_NM, STEP_NM = 400.0, 700.0, 10.0

#: (31,) float64 band centres in nm: 400, 410, ..., 700.
WAVELENGTHS_NM: np.ndarray = np.linspace(START_NM, END_NM, int(round((END_NM - START_NM) / STEP_NM)) + 1)
WAVELENGTHS_NM.setflags(write=False)

#: Number of bands (31).
BAND_COUNT: int = int(WAVELENGTHS_NM.size)


def resample(wavelengths_nm: np.ndarray, values: np.ndarray, outside: str = "zero") -> np.ndarray:
    """Tabulated spectra, linearly interpolated onto :data:`WAVELENGTHS_NM`.

    Parameters
    ----------
    wavelengths_nm
        ``(n,)`` strictly increasing wavelengths in nm.
    values
        ``(n,)`` or ``(n, k)`` values at those wavelengths (any unit).
    outside
        Value on grid bands outside ``[wavelengths_nm[0], wavelengths_nm[-1]]``: ``"zero"`` (sensitivities,
        SPDs: nothing measured, nothing there) or ``"edge"`` (reflectances: the nearest measured value).

    Returns
    -------
    numpy.ndarray
        ``(31,)`` or ``(31, k)`` float64.  Where the input grid holds the band centres (1, 5 or 10 nm data
        starting on a multiple of its step) the result is the input's own samples, no interpolation.

    Raises
    ------
    ValueError
        For wavelengths that are not finite and strictly increasing, mismatched shapes, non-finite values,
        or an unknown ``outside``.
    """
    wl = np.asarray(wavelengths_nm, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    if wl.ndim != 1 or wl.size < 2 or not np.all(np.isfinite(wl)) or np.any(np.diff(wl) <= 0):
        raise ValueError("wavelengths must be at least 2 finite, strictly increasing numbers")
    if v.shape[0] != wl.size or v.ndim not in (1, 2):
        raise ValueError(f"values of shape {v.shape} do not match {wl.size} wavelengths")
    if not np.all(np.isfinite(v)):
        raise ValueError("values must be finite")
    if outside not in ("zero", "edge"):
        raise ValueError(f"outside must be 'zero' or 'edge', not {outside!r}")
    cols = v.reshape(wl.size, -1)
    out = np.empty((BAND_COUNT, cols.shape[1]), dtype=np.float64)
    for j in range(cols.shape[1]):
        if outside == "zero":
            out[:, j] = np.interp(WAVELENGTHS_NM, wl, cols[:, j], left=0.0, right=0.0)
        else:
            out[:, j] = np.interp(WAVELENGTHS_NM, wl, cols[:, j])
    return out[:, 0] if v.ndim == 1 else out
