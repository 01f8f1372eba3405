"""``ccnord export-blend STAGE [--variant NAME] -o scene.blend``: the scene as the Blender backend renders it.

Blender's own USD importer shows a different scene from the one the backend renders (light radius
dropped, intensity times pi, resolution ignored, grey world); this command saves what the backend
renders -- soft-shadow radius and intensity convention, Lambertian materials, texture colour spaces,
black world, camera, resolution and Cycles settings -- as a ``.blend`` with the textures packed, for
users who want to look at a scene or edit it in Blender's UI.  F12 there renders the backend's image.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ccnord_usd.cli._args import non_negative_int, positive_int, resolution
from ccnord_usd.errors import InputError


def _run(args: argparse.Namespace) -> int:
    from render_backends.base import BackendError, RenderOptions
    from render_backends.blender_backend.backend import BlenderBackend

    out = Path(args.output)
    if out.suffix.lower() != ".blend":
        raise InputError(f"{out}: the output must end in .blend")
    if out.exists() and not args.force:
        raise InputError(f"{out}: exists; pass --force to replace it")
    stage = Path(args.stage)
    if not stage.is_file():
        raise InputError(f"{stage}: no such stage")
    values = {k: getattr(args, k) for k in ("samples", "bounces", "resolution") if getattr(args, k) is not None}
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        with BlenderBackend() as backend:
            info = backend.export_blend(stage, args.variant, RenderOptions(**values), out)
    except BackendError as exc:  # one line naming stage and variant: exit 2
        raise InputError(str(exc)) from exc
    if args.json:
        print(json.dumps(info, sort_keys=True, indent=1))
    else:
        print(f"wrote {info['blend']} ({info['resolution'][0]}x{info['resolution'][1]})")
    return 0


def register(subparsers) -> None:
    """Add the ``export-blend`` sub-command."""
    p = subparsers.add_parser("export-blend", help="save a stage as the Blender backend renders it, as a .blend file",
                              description="Save STAGE (with --variant selected) as the Blender backend renders it "
                                          "(light radius and intensity, materials, colour spaces, black world, camera, "
                                          "resolution, Cycles settings), textures packed, to open or edit in Blender.")
    p.add_argument("stage", metavar="STAGE", help="USD stage file")
    p.add_argument("-o", "--output", required=True, metavar="OUT.blend", help="the .blend file to write")
    p.add_argument("--variant", default=None, metavar="NAME", help="illuminant variant to select (default: the stage's selection)")
    p.add_argument("--samples", type=positive_int, default=None, metavar="N", help="Cycles samples per pixel (default 64)")
    p.add_argument("--bounces", type=non_negative_int, default=None, metavar="N", help="indirect bounces (default 0)")
    p.add_argument("--resolution", type=resolution, default=None, metavar="WxH", help="override the stage's resolution")
    p.add_argument("--force", action="store_true", help="replace OUT.blend if it exists")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.set_defaults(func=_run)
