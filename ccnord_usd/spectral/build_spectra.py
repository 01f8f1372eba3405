"""Build (or check) the committed reflectance spectra of the palette.

Usage::

    python -m ccnord_usd.spectral.build_spectra            # write ccnord_usd/data/reflectance_spectra.{npy,json}
    python -m ccnord_usd.spectral.build_spectra --check    # rebuild and compare with the committed files

See :mod:`ccnord_usd.spectral.reflectances` for what each set's spectra are.  The JSON records, per set,
the CIEDE2000 difference between the palette's Rec.709 albedo and the spectrum's colour (CIE 1931
observer, D65, on the 31-band grid).  Exit codes: 0 done / identical, 1 the check found differences.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
from collections.abc import Sequence

import numpy as np

from ccnord_usd.atomic import atomic_write_bytes, atomic_write_text
from ccnord_usd.spectral.grid import BAND_COUNT, WAVELENGTHS_NM, resample
from ccnord_usd.spectral.reflectances import SPECTRA_META_PATH, SPECTRA_PATH, method_for_set, palette_sha256

#: Decimals kept of each reflectance (far below any measurement's precision).
DECIMALS = 7


def _measured_tables(colour) -> dict[str, dict]:
    from ccnord_usd.scene.build_palette import SPECTRAL_COLOURCHECKERS, SPECTRAL_TCS, SPECTRAL_VS

    tables = {name: colour.characterisation.SDS_COLOURCHECKERS[name] for name in SPECTRAL_COLOURCHECKERS}
    tables[f"CIE TCS ({SPECTRAL_TCS})"] = colour.quality.SDS_TCS[SPECTRAL_TCS]
    tables[f"CQS ({SPECTRAL_VS})"] = colour.quality.SDS_VS[SPECTRAL_VS]
    return {k: {str(n): sd for n, sd in v.items()} for k, v in tables.items()}


#: Alternating projections of :func:`match_colour` (onto the colour's plane, then into [0, 1]).
MATCH_ITERATIONS = 50


def match_colour(reflectance: np.ndarray, target_rgb: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Nudge a recovered spectrum so that its colour on the 31-band grid is ``target_rgb``.

    Alternates the smallest (least-squares) change that gives the colour exactly,
    ``R += A^T (A A^T)^-1 (t - A R)`` with ``A = rows.T`` (the ``(31, 3)`` observer x D65 weights, so each
    change is a smooth combination of the weighted colour-matching functions), with clipping into [0, 1],
    :data:`MATCH_ITERATIONS` times.  Colours the clipping keeps out of reach stay nearest after the last clip.
    """
    a = rows.T
    gram = a @ a.T
    r = np.asarray(reflectance, dtype=np.float64).copy()
    for _ in range(MATCH_ITERATIONS):
        r = np.clip(r + a.T @ np.linalg.solve(gram, target_rgb - a @ r), 0.0, 1.0)
    return r


def rebuild() -> tuple[np.ndarray, dict]:
    """(spectra ``(n, 31)``, description) computed from colour-science's data and the palette."""
    import colour

    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab
    from ccnord_usd.scene.reflectances import load_palette
    from ccnord_usd.spectral.cameras import builtin_camera, d65_on_grid
    from ccnord_usd.spectral.integrate import camera_response
    from ccnord_usd.spectral.lights import normalise_spd

    palette = load_palette()
    tables = _measured_tables(colour)
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    d65 = colour.SDS_ILLUMINANTS["D65"]
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    norm = m @ colour.xy_to_XYZ(np.asarray(colour.RGB_COLOURSPACES["sRGB"].whitepoint, dtype=np.float64))
    m_inv = np.linalg.inv(m)
    observer = builtin_camera("cie1931-rec709")
    rows = observer.sensitivities * normalise_spd(d65_on_grid())[:, None]
    out = np.zeros((len(palette.names), BAND_COUNT), dtype=np.float64)
    for i, (set_name, name, rgb) in enumerate(zip(palette.sets, palette.names, palette.rgb)):
        method = method_for_set(set_name)
        if method == "measured":
            sd = tables[set_name][name]
            out[i] = resample(np.asarray(sd.wavelengths), np.asarray(sd.values), outside="edge")
        elif method == "flat":
            out[i] = float(rgb[1])
        else:
            xyz = m_inv @ (rgb * norm)
            sd = colour.recovery.XYZ_to_sd_Otsu2018(xyz, cmfs, d65, clip=True)
            out[i] = match_colour(resample(np.asarray(sd.wavelengths), np.asarray(sd.values), outside="edge"), rgb, rows)
    out = np.clip(np.round(out, DECIMALS), 0.0, 1.0)
    got = camera_response(observer.sensitivities, normalise_spd(d65_on_grid()), out).astype(np.float64)
    de = delta_e_ciede2000(linear_rec709_to_lab(got), linear_rec709_to_lab(palette.rgb))
    stats = {}
    for set_name in dict.fromkeys(palette.sets):
        sel = np.array([s == set_name for s in palette.sets])
        d = de[sel]
        stats[set_name] = {"method": method_for_set(set_name), "entries": int(sel.sum()), "ciede2000_mean": round(float(d.mean()), 4),
                           "ciede2000_p95": round(float(np.percentile(d, 95)), 4), "ciede2000_max": round(float(d.max()), 4)}
    meta = {
        "description": "Reflectance spectra of the palette entries (palette order), 400-700 nm at 10 nm; built by "
        "python -m ccnord_usd.spectral.build_spectra; see ccnord_usd/spectral/reflectances.py",
        "colour_science": colour.__version__,
        "wavelengths_nm": [float(w) for w in WAVELENGTHS_NM],
        "palette_sha256": palette_sha256(),
        "recovery": "Otsu 2018 (XYZ_to_sd_Otsu2018, CIE 1931 2 degree, D65, clip) for Munsell renotation colours, then "
        f"match_colour ({MATCH_ITERATIONS} alternating projections onto the palette colour on the 31-band grid and into [0, 1])",
        "ciede2000_vs_palette_rgb": stats,
        "ciede2000_all": {"mean": round(float(de.mean()), 4), "p95": round(float(np.percentile(de, 95)), 4), "max": round(float(de.max()), 4)},
    }
    return out, meta


def _npy_bytes(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a, dtype=np.float64), allow_pickle=False)
    return buf.getvalue()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ccnord_usd.spectral.build_spectra", description=__doc__.split("\n")[1])
    parser.add_argument("--check", action="store_true", help="compare with the committed files instead of writing them")
    args = parser.parse_args(argv)
    spectra, meta = rebuild()
    data = _npy_bytes(spectra)
    text = json.dumps(meta, indent=1, sort_keys=True) + "\n"
    if args.check:
        same = SPECTRA_PATH.exists() and SPECTRA_PATH.read_bytes() == data and SPECTRA_META_PATH.read_text(encoding="utf-8") == text
        print(f"{SPECTRA_PATH}: {'reproduced' if same else 'differs from the rebuild'}", file=sys.stdout if same else sys.stderr)
        return 0 if same else 1
    atomic_write_bytes(SPECTRA_PATH, data)
    atomic_write_text(SPECTRA_META_PATH, text)
    print(f"wrote {SPECTRA_PATH} {spectra.shape}; CIEDE2000 vs palette: {json.dumps(meta['ciede2000_all'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
