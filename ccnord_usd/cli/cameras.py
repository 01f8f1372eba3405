"""The spectral mode's commands: ``ccnord cameras`` and ``ccnord spectral-overlay``.

    ccnord cameras [--json] [--camera NAME|FILE.csv]
    ccnord spectral-overlay STAGE -o OUT.usda [--force] [--json]

``cameras`` lists the built-in cameras (or describes one, a user CSV too); ``spectral-overlay`` writes a layer
over STAGE that gives each illuminant variant's light an SPD and the surfaces palette spectra (per-texture
``.palette.npz`` assets; ccnord_usd.spectral.overlay), for
``render-stage OUT.usda --backend mitsuba-spectral [--camera NAME]``.  Exit 2 with a one-line error naming
the file for a bad camera CSV, an unusable stage, or an existing OUT without --force.
"""

from __future__ import annotations

import argparse
import json
from typing import Any


def _run(args: argparse.Namespace) -> int:
    from ccnord_usd.spectral.cameras import BUILTIN_CAMERAS, builtin_camera, load_camera

    cameras = [load_camera(args.camera)] if args.camera else [builtin_camera(n) for n in BUILTIN_CAMERAS]
    records = [c.to_dict() for c in cameras]
    if args.json:
        print(json.dumps(records, indent=1, sort_keys=True))
        return 0
    for r in records:
        lo, hi = r["measured_range_nm"]
        print(f"{r['name']:<16} {lo:g}-{hi:g} nm  {'/'.join(r['channels'])}  {r['source']}")
    return 0


def _run_overlay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ccnord_usd.errors import InputError
    from ccnord_usd.spectral.overlay import write_spectral_overlay

    out = Path(args.output)
    if out.exists() and not args.force:
        raise InputError(f"{out}: exists (use --force to overwrite)")
    if not Path(args.stage).is_file():
        raise InputError(f"{args.stage}: no such stage file")
    sources = write_spectral_overlay(args.stage, out)
    if args.json:
        print(json.dumps({"file": str(out), "variants": sources}, indent=1, sort_keys=True))
    else:
        print(f"{out}: SPDs for {len(sources)} variants ({', '.join(sorted(set(v.split(':')[0] for v in sources.values())))})")
    return 0


def register(subparsers: Any) -> None:
    """Add the ``cameras`` and ``spectral-overlay`` sub-commands."""
    p = subparsers.add_parser(
        "cameras",
        help="list the spectral mode's cameras (name, source, wavelength range)",
        description="List the built-in cameras of the spectral mode (colour-science's measured sensitivities and the "
        "CIE 1931 observer), or describe one camera given by name or as a wavelength,r,g,b CSV file.",
    )
    p.add_argument("--json", action="store_true", help="print JSON (a list of cameras)")
    p.add_argument("--camera", default=None, metavar="NAME|FILE.csv", help="describe only this camera (checks a CSV)")
    p.set_defaults(func=_run)

    q = subparsers.add_parser(
        "spectral-overlay",
        help="a layer over a stage giving each illuminant variant's light an SPD (for mitsuba-spectral)",
        description="Write OUT.usda: a layer whose sublayer is STAGE and which adds to the light, inside each illuminant "
        "variant, an SPD (D65 for the canonical white, a smooth non-negative fit of the colour otherwise). The stage is "
        "not modified; RGB backends render OUT.usda exactly as STAGE. Surfaces get spectra too: each texture's palette "
        "decomposition (OUT_textures/NAME.palette.npz, referenced by CCNordSpectralSurfaceAPI on its shader) and each "
        "constant material's reflectance.",
    )
    q.add_argument("stage", metavar="STAGE", help="USD stage with an 'illuminant' variant set")
    q.add_argument("-o", "--output", required=True, metavar="OUT.usda", help="the overlay layer to write")
    q.add_argument("--force", action="store_true", help="overwrite OUT.usda if it exists")
    q.add_argument("--json", action="store_true", help="print the variants' SPD sources as JSON")
    q.set_defaults(func=_run_overlay)
