"""``ccnord cameras``: list the built-in cameras of the spectral mode (or describe one, a user CSV too).

    ccnord cameras [--json] [--camera NAME|FILE.csv]

Exit 2 with a one-line error naming the file for a bad camera CSV (ccnord_usd.spectral.cameras).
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


def register(subparsers: Any) -> None:
    """Add the ``cameras`` sub-command."""
    p = subparsers.add_parser(
        "cameras",
        help="list the spectral mode's cameras (name, source, wavelength range)",
        description="List the built-in cameras of the spectral mode (colour-science's measured sensitivities and the "
        "CIE 1931 observer), or describe one camera given by name or as a wavelength,r,g,b CSV file.",
    )
    p.add_argument("--json", action="store_true", help="print JSON (a list of cameras)")
    p.add_argument("--camera", default=None, metavar="NAME|FILE.csv", help="describe only this camera (checks a CSV)")
    p.set_defaults(func=_run)
