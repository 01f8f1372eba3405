"""Camera spectral sensitivities on the spectral grid: built-in cameras, the CIE 1931 observer, user CSVs.

Built-in (:data:`BUILTIN_CAMERAS`, listed by ``ccnord cameras``):

==================  =====================================================  ===============
name                source                                                 measured range
==================  =====================================================  ===============
``nikon-5100``      colour-science ``MSDS_CAMERA_SENSITIVITIES`` "Nikon    380-780 nm, 5 nm
                    5100 (NPL)" (Darrodi et al. 2015, NPL)
``sigma-sdmerill``  colour-science "Sigma SDMerill (NPL)"                  400-680 nm, 10 nm
``cie1931-xyz``     CIE 1931 2 degree colour-matching functions            360-830 nm, 1 nm
``cie1931-rec709``  the same, times the IEC 61966-2-1 XYZ -> linear Rec.709  360-830 nm, 1 nm
                    matrix (the camera-invariant reference of the RGB mode)
==================  =====================================================  ===============

Normalisation (so that images of every camera share the RGB mode's exposure): a perfect white under the
D65 SPD (:func:`ccnord_usd.spectral.lights.normalise_spd`) gives

- real cameras and user CSVs: largest channel exactly 1, by **one** gain for all channels (the channels'
  relative gains are the camera's; colour-science ships each NPL channel scaled to a peak of 1, so the
  relative gains of the real sensors are not in the data: raw white balance of the built-in cameras is
  known only up to that per-channel scale, docs/cameras.md);
- ``cie1931-xyz``: Y = 1 (X, Z then 0.9505, 1.089 up to the 31-band sums);
- ``cie1931-rec709``: exactly (1, 1, 1), one gain per channel, as the reflectance palette was built
  (``ccnord_usd.scene.build_palette``).

Outside its measured range a sensitivity is 0 on the grid (the Sigma data stops at 680 nm).

A user CSV (``--camera FILE.csv``): a header line ``wavelength,r,g,b``, then one row per wavelength in nm
(strictly increasing, between 300 and 1100), three finite non-negative sensitivities (any common unit).
Lines starting with ``#`` and blank lines are skipped.  Any other content raises
:class:`~ccnord_usd.errors.InputError` with a one-line message naming the file and the line.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccnord_usd.errors import InputError
from ccnord_usd.spectral.grid import WAVELENGTHS_NM, resample

__all__ = [
    "BUILTIN_CAMERAS",
    "Camera",
    "builtin_camera",
    "camera_from_csv",
    "load_camera",
    "d65_on_grid",
]

#: Built-in camera name -> colour-science dataset key (None for the observer-based ones).
BUILTIN_CAMERAS: dict[str, str | None] = {
    "nikon-5100": "Nikon 5100 (NPL)",
    "sigma-sdmerill": "Sigma SDMerill (NPL)",
    "cie1931-xyz": None,
    "cie1931-rec709": None,
}

#: The observer used by ``cie1931-*`` and the light normalisation.
OBSERVER = "CIE 1931 2 Degree Standard Observer"

#: Plausible wavelengths (nm) in a user CSV: catches micrometres, frequencies and wavenumbers.
CSV_WAVELENGTH_RANGE_NM = (300.0, 1100.0)


@dataclass(frozen=True)
class Camera:
    """Spectral sensitivities of a camera (or the observer) on the spectral grid.

    Attributes
    ----------
    name
        ``nikon-5100``, ``cie1931-xyz``, ... or a user CSV's file stem.
    source
        Where the data come from (colour-science dataset name, or ``csv:<path>``).
    sensitivities
        ``(31, 3)`` float64 non-negative, normalised as the module docstring says (read-only).
    channels
        Channel labels (``("r", "g", "b")`` or ``("X", "Y", "Z")``).
    measured_range_nm
        (first, last) measured wavelength of the source data, nm.
    normalisation
        One line saying how ``sensitivities`` were scaled.
    """

    name: str
    source: str
    sensitivities: np.ndarray
    channels: tuple[str, str, str]
    measured_range_nm: tuple[float, float]
    normalisation: str

    def to_dict(self) -> dict:
        """JSON-ready description (no sensitivities)."""
        return {
            "name": self.name,
            "source": self.source,
            "channels": list(self.channels),
            "measured_range_nm": [float(self.measured_range_nm[0]), float(self.measured_range_nm[1])],
            "grid_nm": [float(WAVELENGTHS_NM[0]), float(WAVELENGTHS_NM[-1]), float(WAVELENGTHS_NM[1] - WAVELENGTHS_NM[0])],
            "normalisation": self.normalisation,
        }


@functools.lru_cache(maxsize=1)
def d65_on_grid() -> np.ndarray:
    """``(31,)`` float64 CIE D65 relative SPD (colour-science's table, 100 at 560 nm) on the grid (read-only)."""
    import colour

    sd = colour.SDS_ILLUMINANTS["D65"]
    out = resample(np.asarray(sd.wavelengths), np.asarray(sd.values), outside="zero")
    out.setflags(write=False)
    return out


def _cmfs() -> tuple[np.ndarray, tuple[float, float]]:
    import colour

    cmfs = colour.MSDS_CMFS[OBSERVER]
    wl = np.asarray(cmfs.wavelengths, dtype=np.float64)
    return resample(wl, np.asarray(cmfs.values, dtype=np.float64)), (float(wl[0]), float(wl[-1]))


def _normalised_white(raw: np.ndarray) -> np.ndarray:
    """Response ``(3,)`` of a perfect white under the normalised D65 to unscaled sensitivities ``raw``."""
    from ccnord_usd.spectral.lights import normalise_spd

    return raw.T @ normalise_spd(d65_on_grid())


def _scale_single(raw: np.ndarray, what: str) -> np.ndarray:
    white = _normalised_white(raw)
    peak = float(white.max())
    if not (peak > 0.0 and math.isfinite(peak)):
        raise ValueError(f"{what}: no response to a white under D65 on {WAVELENGTHS_NM[0]:g}-{WAVELENGTHS_NM[-1]:g} nm")
    return raw / peak


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@functools.lru_cache(maxsize=8)
def builtin_camera(name: str) -> Camera:
    """The built-in camera ``name`` (a key of :data:`BUILTIN_CAMERAS`), cached.

    Raises
    ------
    KeyError
        For an unknown name.
    """
    if name not in BUILTIN_CAMERAS:
        raise KeyError(name)
    import colour

    key = BUILTIN_CAMERAS[name]
    if key is not None:
        msds = colour.MSDS_CAMERA_SENSITIVITIES[key]
        wl = np.asarray(msds.wavelengths, dtype=np.float64)
        raw = np.maximum(resample(wl, np.asarray(msds.values, dtype=np.float64), outside="zero"), 0.0)
        return Camera(name=name, source=f"colour-science {colour.__version__} MSDS_CAMERA_SENSITIVITIES[{key!r}]",
                      sensitivities=_frozen(_scale_single(raw, name)), channels=("r", "g", "b"),
                      measured_range_nm=(float(wl[0]), float(wl[-1])),
                      normalisation="one gain: a perfect white under D65 has largest channel 1")
    xyz, measured = _cmfs()
    source = f"colour-science {colour.__version__} MSDS_CMFS[{OBSERVER!r}]"
    if name == "cie1931-xyz":
        y = float(_normalised_white(xyz)[1])
        return Camera(name=name, source=source, sensitivities=_frozen(xyz / y), channels=("X", "Y", "Z"),
                      measured_range_nm=measured, normalisation="one gain: a perfect white under D65 has Y = 1")
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    rgb = xyz @ m.T  # (31, 3): linear Rec.709 colour-matching functions (with negative lobes)
    white = _normalised_white(rgb)
    return Camera(name=name, source=source + " x IEC 61966-2-1 XYZ->linear Rec.709", sensitivities=_frozen(rgb / white),
                  channels=("r", "g", "b"), measured_range_nm=measured,
                  normalisation="one gain per channel: a perfect white under D65 is (1, 1, 1)")


def camera_from_csv(path: str | os.PathLike[str]) -> Camera:
    """A camera from a ``wavelength,r,g,b`` CSV file (format: module docstring).

    Raises
    ------
    InputError
        One line naming the file (and the line) for a missing or unreadable file, a wrong header, a row
        that is not four numbers, non-finite or negative values, wavelengths out of order or out of
        [300, 1100] nm, fewer than 2 rows, or a channel with no sensitivity on 400-700 nm.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{p}: camera file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read camera file ({type(exc).__name__})") from None
    rows: list[tuple[float, float, float, float]] = []
    header_seen = False
    for number, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.split(",")]
        if not header_seen:
            if [c.lower() for c in cells] != ["wavelength", "r", "g", "b"]:
                raise InputError(f"{p}: line {number}: header must be 'wavelength,r,g,b', got {s[:60]!r}")
            header_seen = True
            continue
        if len(cells) != 4:
            raise InputError(f"{p}: line {number}: expected 4 values (wavelength,r,g,b), got {len(cells)}")
        try:
            values = tuple(float(c) for c in cells)
        except ValueError:
            raise InputError(f"{p}: line {number}: not a number in {s[:60]!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise InputError(f"{p}: line {number}: non-finite value")
        lo, hi = CSV_WAVELENGTH_RANGE_NM
        if not lo <= values[0] <= hi:
            raise InputError(f"{p}: line {number}: wavelength {values[0]:g} outside {lo:g}-{hi:g} nm (are they nm?)")
        if min(values[1:]) < 0.0:
            raise InputError(f"{p}: line {number}: negative sensitivity")
        if rows and values[0] <= rows[-1][0]:
            raise InputError(f"{p}: line {number}: wavelength {values[0]:g} not above the previous {rows[-1][0]:g}")
        rows.append(values)  # type: ignore[arg-type]
    if not header_seen:
        raise InputError(f"{p}: empty camera file (expected a 'wavelength,r,g,b' header and rows)")
    if len(rows) < 2:
        raise InputError(f"{p}: needs at least 2 rows of wavelength,r,g,b, got {len(rows)}")
    data = np.array(rows, dtype=np.float64)
    raw = resample(data[:, 0], data[:, 1:], outside="zero")
    with np.errstate(over="ignore"):  # huge values overflow to inf: refused below, without a warning
        sums = raw.sum(axis=0)
    dead = [c for c, s in zip("rgb", sums) if not s > 0.0]
    if dead:
        raise InputError(f"{p}: channel {','.join(dead)} has no sensitivity on {WAVELENGTHS_NM[0]:g}-{WAVELENGTHS_NM[-1]:g} nm")
    try:
        with np.errstate(over="ignore", invalid="ignore"):
            scaled = _scale_single(raw, str(p))
    except ValueError as exc:  # e.g. sensitivities so large that the white's response overflows
        raise InputError(f"{p}: unusable sensitivities ({str(exc).split(': ', 1)[-1]})") from None
    return Camera(name=p.stem, source=f"csv:{p}", sensitivities=_frozen(scaled), channels=("r", "g", "b"),
                  measured_range_nm=(float(data[0, 0]), float(data[-1, 0])),
                  normalisation="one gain: a perfect white under D65 has largest channel 1")


def load_camera(name_or_path: str | os.PathLike[str]) -> Camera:
    """A built-in camera by name, or a user CSV by path (``--camera NAME|FILE.csv``).

    Raises
    ------
    InputError
        For a name that is neither built in nor an existing file (listing the built-in names), or a bad CSV.
    """
    key = str(name_or_path)
    if key in BUILTIN_CAMERAS:
        return builtin_camera(key)
    if key.lower().endswith(".csv") or os.path.exists(key):
        return camera_from_csv(key)
    raise InputError(f"{key}: unknown camera (built-in: {', '.join(BUILTIN_CAMERAS)}; or a wavelength,r,g,b CSV file)")

