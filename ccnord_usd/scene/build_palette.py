"""Build (or check) the committed reflectance palette ``ccnord_usd/data/reflectance_palette.json``.

Usage::

    python -m ccnord_usd.scene.build_palette            # write the palette
    python -m ccnord_usd.scene.build_palette --check    # rebuild and compare with the committed file

The palette holds the linear Rec.709 albedos (under the canonical white, D65 = (1, 1, 1)) of measured
surface colours that colour-science 0.4.7 ships; see :mod:`ccnord_usd.scene.reflectances` and the
"Reflectances" section of docs/scenes.md for the sets and the conversion.  Generation reads only the
committed JSON, never colour-science.  Exit codes: 0 done / identical, 1 the check found differences.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ccnord_usd.atomic import atomic_write_text

#: The committed palette file.
PALETTE_PATH = Path(__file__).resolve().parent.parent / "data" / "reflectance_palette.json"

#: ColorChecker-like sets of measured reflectance spectra (``colour.characterisation.SDS_COLOURCHECKERS``).
SPECTRAL_COLOURCHECKERS: tuple[str, ...] = ("BabelColor Average", "ColorChecker N Ohta", "ISO 17321-1")
#: CIE 13.3-1995 test colour samples (``colour.quality.SDS_TCS``) and NIST CQS 9.0 samples (``SDS_VS``).
SPECTRAL_TCS = "CIE 1995"
SPECTRAL_VS = "NIST CQS 9.0"
#: Munsell renotation Y is relative to smoked MgO; times this factor it is relative to the perfect
#: reflecting diffuser (ASTM D1535: Value 10 <-> Y = 102.57 relative to MgO).
MUNSELL_MGO_TO_PERFECT_DIFFUSER = 0.975
#: Munsell neutral values N1, N1.5, ..., N9.5 (Y from the ASTM D1535 value polynomial).
MUNSELL_NEUTRAL_VALUES: tuple[float, ...] = tuple(1.0 + 0.5 * k for k in range(18))
#: Chromatic adaptation of the Munsell data (illuminant C) to D65.
CAT_TRANSFORM = "Bradford"
#: Decimals of the stored albedos (1e-7: far below an 8-bit step).
DECIMALS = 7


def _conversion():
    """(XYZ -> linear Rec.709 matrix, channel normaliser) with colour-science imported lazily."""
    import colour

    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_XYZ_to_RGB, dtype=np.float64)
    return colour, m


def _spectral_rows(colour, m: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    d65 = colour.SDS_ILLUMINANTS["D65"]
    white = colour.sd_to_XYZ(colour.sd_ones(cmfs.shape), cmfs, d65) / 100.0  # perfect reflector, Y = 1
    norm = m @ white  # ~ (1, 1, 1); dividing by it makes the perfect reflector exactly (1, 1, 1)
    sets: list[tuple[str, dict]] = [(name, colour.characterisation.SDS_COLOURCHECKERS[name]) for name in SPECTRAL_COLOURCHECKERS]
    sets.append((f"CIE TCS ({SPECTRAL_TCS})", colour.quality.SDS_TCS[SPECTRAL_TCS]))
    sets.append((f"CQS ({SPECTRAL_VS})", colour.quality.SDS_VS[SPECTRAL_VS]))
    rows = []
    for set_name, sds in sets:
        for name, sd in sds.items():
            xyz = colour.sd_to_XYZ(sd, cmfs, d65) / 100.0
            rows.append((set_name, str(name), (m @ xyz) / norm))
    return rows


def _munsell_rows(colour, m: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
    from colour.notation.datasets.munsell import MUNSELL_COLOURS_REAL

    xy_c = np.asarray(colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["C"], dtype=np.float64)
    xy_d65 = np.asarray(colour.RGB_COLOURSPACES["sRGB"].whitepoint, dtype=np.float64)
    w_c = colour.xy_to_XYZ(xy_c)
    w_d65 = colour.xy_to_XYZ(xy_d65)
    norm = m @ w_d65

    def to_rgb(xyy: np.ndarray) -> np.ndarray:  # (N, 3) xyY under C -> (N, 3) linear Rec.709 under D65
        xyz = colour.xyY_to_XYZ(xyy)
        xyz = colour.adaptation.chromatic_adaptation_VonKries(xyz, w_c, w_d65, transform=CAT_TRANSFORM)
        return (xyz @ m.T) / norm

    names = [f"{hue} {value:g}/{chroma:g}" for (hue, value, chroma), _ in MUNSELL_COLOURS_REAL]
    xyy = np.array([xyy for _, xyy in MUNSELL_COLOURS_REAL], dtype=np.float64)
    xyy[:, 2] *= MUNSELL_MGO_TO_PERFECT_DIFFUSER / 100.0
    rows = [("Munsell renotation (real)", n, rgb) for n, rgb in zip(names, to_rgb(xyy))]
    y = np.asarray(colour.notation.munsell.luminance_ASTMD1535(np.array(MUNSELL_NEUTRAL_VALUES)), dtype=np.float64) / 100.0
    neutral = np.column_stack([np.full_like(y, xy_c[0]), np.full_like(y, xy_c[1]), y])  # relative to the perfect diffuser
    rows += [("Munsell neutral (ASTM D1535)", f"N{v:g}", rgb) for v, rgb in zip(MUNSELL_NEUTRAL_VALUES, to_rgb(neutral))]
    return rows


def rebuild() -> dict:
    """The palette record computed from colour-science's data (see the module docstring)."""
    colour, m = _conversion()
    rows = _spectral_rows(colour, m) + _munsell_rows(colour, m)
    entries, excluded = [], {}
    for set_name, name, rgb in rows:
        if np.any(rgb < 0.0) or np.any(rgb > 1.0):
            excluded[set_name] = excluded.get(set_name, 0) + 1
            continue
        entries.append({"set": set_name, "name": name, "rgb": [round(float(v), DECIMALS) for v in rgb]})
    counts: dict[str, int] = {}
    for e in entries:
        counts[e["set"]] = counts.get(e["set"], 0) + 1
    return {
        "description": "Linear Rec.709 albedos (canonical white D65 = (1, 1, 1)) of measured surface colours; "
        "built by python -m ccnord_usd.scene.build_palette; see docs/scenes.md",
        "colour_science": colour.__version__,
        "observer": "CIE 1931 2 Degree Standard Observer",
        "illuminant": "D65 (spectra); Munsell xyY under C adapted to D65 with von Kries / " + CAT_TRANSFORM,
        "munsell_y_factor": MUNSELL_MGO_TO_PERFECT_DIFFUSER,
        "excluded_out_of_gamut": dict(sorted(excluded.items())),
        "counts": dict(sorted(counts.items())),
        "entries": entries,
    }


def palette_to_json(record: dict) -> str:
    """Canonical text of a palette record (one entry per line, stable across runs)."""
    head = {k: v for k, v in record.items() if k != "entries"}
    lines = json.dumps(head, indent=1, sort_keys=True)[:-2] + ',\n "entries": [\n'
    lines += ",\n".join("  " + json.dumps(e, sort_keys=True) for e in record["entries"])
    return lines + "\n ]\n}\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ccnord_usd.scene.build_palette", description=__doc__.split("\n")[1])
    parser.add_argument("--out", type=Path, default=PALETTE_PATH, help="output JSON (default: the committed palette)")
    parser.add_argument("--check", action="store_true", help="compare with --out instead of writing it")
    args = parser.parse_args(argv)
    text = palette_to_json(rebuild())
    if args.check:
        committed = args.out.read_text(encoding="utf-8") if args.out.exists() else ""
        if committed != text:
            print(f"{args.out}: differs from the rebuild", file=sys.stderr)
            return 1
        print(f"{args.out}: reproduced")
        return 0
    atomic_write_text(args.out, text)
    record = json.loads(text)
    print(f"wrote {args.out}: {len(record['entries'])} entries {record['counts']}, excluded {record['excluded_out_of_gamut']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
