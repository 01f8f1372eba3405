"""``ccnord render`` (a dataset) and ``ccnord render-stage`` (one stage) with any backend."""

from __future__ import annotations

import argparse
import json
import os
import sys

from ccnord_usd.cli._args import add_scheduler_argument, non_negative_int, positive_int, resolution
from ccnord_usd.errors import InputError


def _add_render_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", default="vtk", help="render backend (registered: see 'ccnord render --list-backends'); default vtk")
    p.add_argument("--supersampling", type=positive_int, default=None, metavar="S", help="samples per pixel axis (VTK; default 2)")
    p.add_argument("--samples", type=positive_int, default=None, metavar="N", help="path-tracing samples per pixel (Blender; default 64)")
    p.add_argument("--bounces", type=non_negative_int, default=None, metavar="N", help="indirect bounces (0: direct light only; default 0)")
    p.add_argument("--resolution", type=resolution, default=None, metavar="WxH", help="override the stages' resolution")
    p.add_argument("--json", action="store_true", help="print a JSON summary on standard output")


def _options(args: argparse.Namespace):
    from render_backends.base import RenderOptions

    values = {}
    for name in ("supersampling", "samples", "bounces", "resolution"):
        v = getattr(args, name)
        if v is not None:
            values[name] = v
    return RenderOptions(**values)


def _run_render(args: argparse.Namespace) -> int:
    from ccnord_usd.render.pipeline import render_dataset
    from render_backends.base import BackendError

    if args.list_backends:
        from render_backends.base import available_backends

        for name, target in available_backends().items():
            print(f"{name}\t{target}")
        return 0
    if args.dataset is None:
        raise InputError("missing DIR (the dataset folder)")
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    quiet = args.json and not sys.stderr.isatty()
    if args.spectral or args.camera:
        return _run_render_spectral(args, workers, quiet)
    _refuse_replacing(args)
    try:
        summary = render_dataset(
            args.dataset,
            backend=args.backend,
            variants=args.variants,
            strategy=args.strategy,
            options=_options(args),
            workers=workers,
            scheduler=args.scheduler,
            quiet=quiet,
            materialize=args.materialize,
            passes=args.passes,
        )
    except BackendError as exc:  # a backend failed (message names stage, scene, variant): exit 2
        raise InputError(str(exc)) from exc
    if args.json:
        print(json.dumps(summary.to_dict(), sort_keys=True, indent=1))
    else:
        print(
            f"{summary.scenes} scenes: {summary.images_written} images written, {summary.images_skipped} already done, "
            f"{summary.images_derived} derived (not stored) -> {summary.folder} ({summary.seconds['wall']:.1f} s)"
        )
    return 0


def _run_render_spectral(args: argparse.Namespace, workers: int, quiet: bool) -> int:
    """``ccnord render DIR --spectral --camera NAME|FILE.csv`` (issue 15; ccnord_usd.spectral.dataset)."""
    from ccnord_usd.overwrite import check_render_replaces_nothing
    from ccnord_usd.render.pipeline import load_backend_class, options_to_dict
    from ccnord_usd.spectral.cameras import load_camera
    from ccnord_usd.spectral.dataset import render_spectral_dataset, spectral_folder_name
    from render_backends.base import BackendError

    if not args.spectral:
        raise InputError("--camera needs --spectral (camera-raw images of the dataset)")
    if not args.camera:
        raise InputError("--spectral needs --camera NAME|FILE.csv (see 'ccnord cameras')")
    for flag, given in (("--strategy render", args.strategy != "relight"), ("--materialize", args.materialize), ("--passes", args.passes)):
        if given:
            raise InputError(f"--spectral does not take {flag} (every variant is stored; albedo and shading are always written)")
    name = str(getattr(load_backend_class(args.backend), "name", args.backend))
    folder = spectral_folder_name(name, load_camera(args.camera).name)
    check_render_replaces_nothing(args.dataset, folder, options_to_dict(_options(args)), "spectral", args.force)
    try:
        summary = render_spectral_dataset(args.dataset, args.camera, backend=args.backend, variants=args.variants,
                                          options=_options(args), workers=workers, quiet=quiet, scheduler=args.scheduler)
    except BackendError as exc:  # a backend failed (message names stage, scene, variant): exit 2
        raise InputError(str(exc)) from exc
    if args.json:
        print(json.dumps(summary.to_dict(), sort_keys=True, indent=1))
    else:
        print(f"{summary.scenes} scenes: {summary.images_written} camera-raw images written, {summary.images_skipped} already done "
              f"({summary.camera}; {summary.outside_texels} albedo texels outside the palette's hull) -> {summary.folder} "
              f"({summary.seconds['wall']:.1f} s)")
    return 0


def _refuse_replacing(args: argparse.Namespace) -> None:
    """Other options or strategy than the stored images: refuse without --force (ccnord_usd.overwrite)."""
    from ccnord_usd.overwrite import check_render_replaces_nothing
    from ccnord_usd.render.pipeline import load_backend_class, options_to_dict

    name = str(getattr(load_backend_class(args.backend), "name", args.backend))
    check_render_replaces_nothing(args.dataset, name, options_to_dict(_options(args)), args.strategy, args.force)


def _run_render_stage(args: argparse.Namespace) -> int:
    from ccnord_usd.render.pipeline import render_stage_file
    from render_backends.base import BackendError

    options = _options(args)
    if args.camera:  # camera raw through Mitsuba's spectral film (issue 15); other backends cannot
        import dataclasses

        if args.backend != "mitsuba-spectral":
            raise InputError(f"--camera needs --backend mitsuba-spectral (got {args.backend})")
        options = dataclasses.replace(options, extra={**options.extra, "camera": args.camera})
    try:
        info = render_stage_file(args.stage, args.output, backend=args.backend, variant=args.variant, options=options, force=args.force)
    except BackendError as exc:  # a backend failed (message names stage, scene, variant): exit 2
        raise InputError(str(exc)) from exc
    if args.json:
        print(json.dumps(info, sort_keys=True, indent=1))
    else:
        print(f"{info['file']}: variant {info['variant'] or '(none)'}, light {' '.join(str(c) for c in info['rgb'])}, {info['seconds']:.2f} s")
    return 0


def register(subparsers) -> None:
    """Add ``render`` and ``render-stage`` to the ``ccnord`` parser."""
    p = subparsers.add_parser(
        "render",
        help="render every scene of a dataset to linear EXR with ground truth",
        description=(
            "Render DIR/stages/scene_NNNNN.usda to DIR/renders/<backend>/scene_NNNNN/canonical.exr, "
            "DIR/renders/<backend>/ground_truth.csv and images.json; every other variant is derived from the canonical "
            "image when read (ccnord_usd.open_dataset, ccnord export) unless --materialize or --strategy render writes "
            "its file; resumes an interrupted run."
        ),
    )
    p.add_argument("dataset", nargs="?", metavar="DIR", help="dataset folder (with stages/)")
    p.add_argument("--variants", default="all", help="all | canonical | cluster | offctc | NAME, comma-separated (default all)")
    p.add_argument("--strategy", choices=("relight", "render"), default="relight", help="relight: render canonical once and derive every variant (default); render: render each variant")
    p.add_argument("--materialize", action="store_true", help="also write every derived variant's EXR file (relight; bit-identical to what the reader derives)")
    p.add_argument("--passes", default=None, metavar="LIST",
                   help="intrinsic passes per scene: all, none or any of albedo,shading,depth,normals,instance,class "
                        "(EXR files beside the images, declared in passes.usda; docs/passes.md); default none")
    p.add_argument("--spectral", action="store_true",
                   help="camera-raw images through --camera (single-light scenes): renders/<backend>-spectral-<camera>/ "
                        "(docs/spectral.md)")
    p.add_argument("--camera", default=None, metavar="NAME|FILE.csv", help="camera of --spectral (see 'ccnord cameras')")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N", help="worker processes (default: the number of cores)")
    add_scheduler_argument(p)
    p.add_argument("--list-backends", action="store_true", help="list the registered backends and exit")
    p.add_argument("--force", action="store_true", help="re-render stored images made with other options or strategy (default: refuse)")
    _add_render_options(p)
    p.set_defaults(func=_run_render)

    q = subparsers.add_parser(
        "render-stage",
        help="render one USD stage (any stage, hand-written too) to one EXR file",
        description="Render STAGE with a variant of its 'illuminant' set selected (default: the stage's own selection) to OUT.exr.",
    )
    q.add_argument("stage", metavar="STAGE", help="USD stage file")
    q.add_argument("-o", "--output", required=True, metavar="OUT.exr", help="output OpenEXR file")
    q.add_argument("--variant", default=None, metavar="NAME", help="illuminant variant to select")
    q.add_argument("--force", action="store_true", help="overwrite OUT.exr if it exists")
    q.add_argument("--camera", default=None, metavar="NAME|FILE.csv", help="camera raw instead of linear Rec.709 (--backend mitsuba-spectral; see 'ccnord cameras')")
    _add_render_options(q)
    q.set_defaults(func=_run_render_stage)
