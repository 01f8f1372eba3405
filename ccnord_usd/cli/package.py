"""``ccnord package STAGE -o scene.usdz``: one scene, all its variants and assets, in one file to share."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _run(args: argparse.Namespace) -> int:
    from ccnord_usd.usd.package import package_stage

    info = package_stage(args.stage, args.output, force=args.force)
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"wrote {info['output']}: {len(info['files'])} files, {info['bytes']} bytes")
    return 0


def register(subparsers) -> None:
    """Add the ``package`` sub-command."""
    p = subparsers.add_parser("package", help="pack one stage with all its variants, layers, meshes and textures into a .usdz",
                              description="Pack STAGE, its sublayers, referenced meshes and textures into one USDZ "
                                          "file (relative layout kept, stage bytes unchanged, all variants).")
    p.add_argument("stage", type=Path, metavar="STAGE", help="USD stage file")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.usdz", help="the package to write")
    p.add_argument("--force", action="store_true", help="replace OUT.usdz if it exists")
    p.add_argument("--json", action="store_true", help="print what was packed as JSON")
    p.set_defaults(func=_run)
