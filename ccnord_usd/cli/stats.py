"""``ccnord stats DIR [--backend vtk] [--json] [--check]``: scene statistics and a contact sheet."""

from __future__ import annotations

import argparse
import json
import sys

from ccnord_usd.cli._args import non_negative_int, positive_int


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "stats",
        help="per-image statistics of the canonical renders and a contact sheet",
        description=(
            "Read DIR/renders/BACKEND/scene_NNNNN/canonical.exr and write DIR/reports/stats.csv (per image: "
            "Rec.709 luminance percentiles, pitch-black, clipped, chroma spread, near-neutral fractions; then "
            "median/p5/p95 summary rows), DIR/reports/stats.md (summary and the issue-11 targets with pass/fail) "
            "and DIR/reports/contact_sheet.png (canonical images and a few variants canonical*L, sRGB for display); "
            "for a BACKEND other than vtk the three files go to DIR/reports/BACKEND/. "
            "Definitions: ccnord_usd/report/image_stats.py."
        ),
    )
    p.add_argument("dataset", metavar="DIR", help="dataset folder (generated and rendered)")
    p.add_argument("--backend", default="vtk", help="which renders to read (default: vtk)")
    p.add_argument("--sheet-scenes", type=non_negative_int, default=12, metavar="N",
                   help="scenes (rows) on the contact sheet (default 12; 0: no sheet)")
    p.add_argument("--sheet-variants", type=non_negative_int, default=3, metavar="K",
                   help="variants beside each canonical image on the sheet (default 3)")
    p.add_argument("--thumb-width", type=positive_int, default=160, metavar="PX", help="thumbnail width (default 160)")
    p.add_argument("--check", action="store_true", help="exit 1 when a target fails")
    p.add_argument("--json", action="store_true", help="print the summary as JSON on standard output")
    p.add_argument("--force", action="store_true",
                   help="overwrite a stats.md in the reports folder that describes other renders (refused otherwise)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ccnord_usd.errors import CheckFailed
    from ccnord_usd.report.dataset_stats import dataset_stats, summary_text

    result = dataset_stats(
        args.dataset,
        backend=args.backend,
        quiet=args.quiet or (args.json and not sys.stderr.isatty()),
        sheet_scenes=args.sheet_scenes,
        sheet_variants_per_scene=args.sheet_variants,
        thumb_width=args.thumb_width,
        force=args.force,
    )
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, sort_keys=True))
    else:
        sys.stdout.write(summary_text(result))
        for v in result.reports.values():
            print(f"wrote {v}")
    failed = [t.name for t in result.targets if not t.passed]
    if args.check and failed:
        raise CheckFailed(f"scene-statistics target(s) failed: {', '.join(failed)}")
    return 0
