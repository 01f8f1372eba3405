"""Spectral mode (issue 15): wavelengths, light SPDs, reflectance spectra, camera sensitivities and
spectral integration, so the same scenes can be imaged through a chosen camera.

Modules, by domain:

- :mod:`ccnord_usd.spectral.grid`: the one spectral grid (400-700 nm, 10 nm, 31 bands) and resampling onto it;
- :mod:`ccnord_usd.spectral.lights`: light SPDs (Planckian, CIE daylight, measured sources, fitted to a colour);
- :mod:`ccnord_usd.spectral.reflectances`: the reflectance spectra of the palette (measured or recovered);
- :mod:`ccnord_usd.spectral.cameras`: camera spectral sensitivities (built-in, CIE 1931 observer, user CSV);
- :mod:`ccnord_usd.spectral.integrate`: ``raw_c = sum_lambda S_c E R`` (float64 accumulation, float32 output);
- :mod:`ccnord_usd.spectral.relight`: camera-raw images from a white-light shading image and per-pixel spectra.

docs/spectral.md describes the choices and the measured errors.
"""

from ccnord_usd.spectral.grid import BAND_COUNT, WAVELENGTHS_NM

__all__ = ["BAND_COUNT", "WAVELENGTHS_NM"]
