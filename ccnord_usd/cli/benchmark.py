"""``ccnord benchmark DIR --backend vtk [--methods NAME,...] [--json]``."""

from __future__ import annotations

import argparse
import json

from ccnord_usd.cli._args import add_scheduler_argument, non_negative_int, positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "benchmark",
        help="evaluate colour-constancy methods on a rendered dataset",
        description=(
            "Run illuminant estimators over DIR/renders/BACKEND (ground_truth.csv; images read or derived through the "
            "dataset reader, no variant files needed) and write "
            "DIR/reports/benchmark.csv, benchmark.md, error_vs_runtime.png and per_image.csv (the vtk renders; any "
            "other backend: DIR/reports/BACKEND/, so backends never overwrite each other's reports). Methods: built-in "
            "names, entry points of the 'ccnord_usd.estimators' group, or module:function strings."
        ),
    )
    p.add_argument("dataset", metavar="DIR", nargs="?", help="dataset folder")
    p.add_argument("--backend", default="vtk", help="which renders to evaluate (default: vtk)")
    p.add_argument("--camera", default=None, metavar="NAME|FILE.csv",
                   help="evaluate the camera-raw renders of this camera (ccnord render --spectral; renders/BACKEND-spectral-NAME); "
                        "the reports go to DIR/reports/BACKEND-spectral-NAME/")
    p.add_argument("--methods", default=None, help="comma-separated method names (default: every built-in method)")
    p.add_argument("--list-methods", action="store_true", help="list the available methods and exit")
    p.add_argument("--json", action="store_true", help="print a JSON summary on standard output")
    p.add_argument("--workers", type=positive_int, default=1, metavar="N",
                   help="spread the scenes over N processes (default 1; each method still times one thread per image)")
    add_scheduler_argument(p)
    p.add_argument("--sample", type=positive_int, default=None, metavar="N",
                   help="evaluate a seeded sample of N test images, stratified by setup, family and clean/noisy (reported as such)")
    p.add_argument("--sample-seed", type=non_negative_int, default=0, metavar="S", help="seed of --sample (default 0)")
    p.add_argument("--force", action="store_true",
                   help="overwrite a benchmark.md in the reports folder that describes other renders (refused otherwise)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ccnord_usd.constancy.registry import BUILTIN_METHODS, entry_point_methods

    if args.list_methods:
        rows = [(m.name, m.label, m.kind, m.reference) for m in BUILTIN_METHODS.values()]
        rows += [(name, name, "plugin", ep.value) for name, ep in sorted(entry_point_methods().items())]
        if args.json:
            print(json.dumps([dict(zip(("name", "label", "kind", "reference"), r)) for r in rows], indent=2))
        else:
            for r in rows:
                print(f"{r[0]:20s} {r[1]:10s} {r[2]:12s} {r[3]}")
        return 0

    from ccnord_usd.constancy.benchmark import run_benchmark
    from ccnord_usd.errors import InputError

    if not args.dataset:
        raise InputError("give the dataset folder DIR (or --list-methods)")

    backend = args.backend
    if args.camera:  # issue 15: the camera's raw images and its white responses as ground truth
        from ccnord_usd.spectral.dataset import camera_render_folder

        backend = camera_render_folder(args.dataset, args.backend, args.camera)
    # reports: DIR/reports/ for the default backend, DIR/reports/<render folder>/ otherwise (report/folders.py)
    result = run_benchmark(
        args.dataset, backend=backend, methods=args.methods, quiet=args.quiet or args.json, write=True,
        workers=args.workers, sample=args.sample, sample_seed=args.sample_seed, scheduler=args.scheduler,
        force=args.force,
    )
    if args.json:
        summary = {
            "dataset": str(result.dataset),
            "backend": result.backend,
            "images": len(result.images),
            "sample": result.sample.describe() if result.sample is not None else None,
            "methods": [m.spec.name for m in result.methods],
            "reports": {k: str(v) for k, v in result.reports.items()},
            "rows": result.rows(),
        }
        print(json.dumps(summary, indent=2))
    else:
        if result.sample is not None:
            print(result.sample.describe())
        for k, v in result.reports.items():
            print(f"wrote {v}")
    return 0
