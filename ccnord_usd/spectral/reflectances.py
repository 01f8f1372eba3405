"""Reflectance spectra of the reflectance palette (``ccnord_usd/data/reflectance_palette.json``).

One spectrum on the grid (400-700 nm, 10 nm) per palette entry, in the palette's order, stored as package
data ``ccnord_usd/data/reflectance_spectra.npy`` (``(n, 31)`` float64) with ``reflectance_spectra.json``
(how each set was made, the palette's sha256, and the measured errors), built by
``python -m ccnord_usd.spectral.build_spectra`` (about 30 s; ``--check`` rebuilds and compares):

- measured sets (ColorChecker BabelColor Average, ColorChecker N Ohta, ISO 17321-1, CIE 1995 TCS,
  NIST CQS 9.0): colour-science's measured spectra, sampled on the grid (their own 5 or 10 nm samples;
  no interpolation);
- Munsell renotation colours: recovered from the palette's XYZ (the D65-adapted renotation colour) with
  Otsu et al. 2018 (colour-science ``XYZ_to_sd_Otsu2018``, CIE 1931 observer, D65, spectra clipped to
  [0, 1]), then nudged (``build_spectra.match_colour``: alternating projections onto "its 31-band colour is
  the palette's" and into [0, 1]) so the spectral and RGB modes agree;
- Munsell neutrals N1 ... N9.5: the flat spectrum at the palette's value (a neutral is wavelength-flat).

The palette's Rec.709 values and these spectra agree to the CIEDE2000 differences stored in the JSON
(docs/spectral.md: measured sets mean 0.05, Munsell ...).
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccnord_usd.spectral.grid import BAND_COUNT

__all__ = ["SPECTRA_PATH", "SPECTRA_META_PATH", "PaletteSpectra", "load_palette_spectra"]

_DATA = Path(__file__).resolve().parent.parent / "data"
#: The committed spectra (``(n, 31)`` float64, palette order) and their description.
SPECTRA_PATH = _DATA / "reflectance_spectra.npy"
SPECTRA_META_PATH = _DATA / "reflectance_spectra.json"


@dataclass(frozen=True)
class PaletteSpectra:
    """Reflectance spectra of the palette entries.

    Attributes
    ----------
    spectra
        ``(n, 31)`` float64 reflectances in [0, 1] on the grid, read-only; row ``i`` is palette entry ``i``.
    rgb
        ``(n, 3)`` the palette's own linear Rec.709 albedos (D65 white = (1, 1, 1)).
    names, sets
        As in :class:`ccnord_usd.scene.reflectances.Palette`.
    methods
        Per entry: ``measured``, ``otsu2018`` or ``flat``.
    """

    spectra: np.ndarray
    rgb: np.ndarray
    names: tuple[str, ...]
    sets: tuple[str, ...]
    methods: tuple[str, ...]


def method_for_set(set_name: str) -> str:
    """How the spectra of a palette set are made (``measured``, ``otsu2018``, ``flat``)."""
    if set_name.startswith("Munsell neutral"):
        return "flat"
    if set_name.startswith("Munsell"):
        return "otsu2018"
    return "measured"


def palette_sha256(path: Path | None = None) -> str:
    """sha256 of the palette JSON the spectra belong to."""
    from ccnord_usd.scene.reflectances import PALETTE_PATH

    return hashlib.sha256(Path(path or PALETTE_PATH).read_bytes()).hexdigest()


@functools.lru_cache(maxsize=2)
def load_palette_spectra(path: str | None = None) -> PaletteSpectra:
    """The committed spectra (or those at ``path``, ``.npy``), checked against the palette, cached.

    Raises
    ------
    ValueError
        If the file's shape does not match the palette, a value is outside [0, 1] or not finite, or the
        description records another palette (rebuild with ``python -m ccnord_usd.spectral.build_spectra``).
    """
    from ccnord_usd.scene.reflectances import load_palette

    palette = load_palette()
    p = Path(path) if path else SPECTRA_PATH
    spectra = np.load(p, allow_pickle=False)
    if spectra.shape != (len(palette.names), BAND_COUNT) or spectra.dtype != np.float64:
        raise ValueError(f"{p}: spectra of shape {spectra.shape} {spectra.dtype}, the palette needs ({len(palette.names)}, {BAND_COUNT}) float64")
    if not np.all(np.isfinite(spectra)) or spectra.min() < 0.0 or spectra.max() > 1.0:
        raise ValueError(f"{p}: reflectances must be finite and in [0, 1]")
    if path is None:
        meta = json.loads(SPECTRA_META_PATH.read_text(encoding="utf-8"))
        if meta.get("palette_sha256") != palette_sha256():
            raise ValueError(f"{p}: built for another reflectance palette; run python -m ccnord_usd.spectral.build_spectra")
    spectra.setflags(write=False)
    return PaletteSpectra(spectra=spectra, rgb=palette.rgb, names=palette.names, sets=palette.sets,
                          methods=tuple(method_for_set(s) for s in palette.sets))
