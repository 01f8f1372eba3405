"""``ccnord illuminants``: print the illuminant catalogue, as text or JSON, and plot it.

    ccnord illuminants [--json] [--plot FILE.png] [--illuminant-source NAME=PATH ...]

Without ``--illuminant-source`` the built-in cluster model is used.  Exit 2 with
a one-line error on bad input (unknown source name, missing or malformed file).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

SOURCE_HELP = (
    "a ground-truth illuminant file: NAME is cube+, rec, intel-tau (the datasets' CSV formats) or rgb "
    "(plain r,g,b CSV); repeatable; default: the built-in cluster model"
)


def add_illuminant_source_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--illuminant-source NAME=PATH`` (repeatable, into ``args.illuminant_source``) to ``parser``.

    For other commands too (``ccnord generate``): pass ``args.illuminant_source``
    to :func:`ccnord_usd.illuminants.parse_illuminant_sources`.
    """
    parser.add_argument(
        "--illuminant-source", action="append", default=[], metavar="NAME=PATH", dest="illuminant_source", help=SOURCE_HELP
    )


def register(subparsers: Any) -> None:
    """Add the ``illuminants`` sub-command."""
    p = subparsers.add_parser(
        "illuminants",
        help="print the illuminant catalogue (18 clusters, 7 off-locus lights)",
        description="Print the illuminant catalogue: the 18 k-means clusters of real datasets' illuminants and "
        "the 7 lights at the ends of and away from the Planckian locus.",
    )
    p.add_argument("--json", action="store_true", help="print a JSON object (clusters, offctc, space, source record)")
    p.add_argument("--plot", metavar="FILE.png", help="write a CIE 1960 UCS chromaticity diagram of the catalogue")
    p.add_argument("--force", action="store_true", help="overwrite an existing --plot file")
    add_illuminant_source_argument(p)
    p.set_defaults(func=run)


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def format_table(table: dict[str, Any], record: dict[str, Any]) -> str:
    """The catalogue as plain text."""
    lines = []
    if record["kind"] == "files":
        src = "files " + ", ".join(f"{f['name']}={f['path']}" for f in record["files"])
    else:
        src = "built-in model (ccnord_usd/data/illuminant_model.json)"
    lines.append(f"illuminant catalogue: {src}")
    lines.append(
        f"{table['unique_illuminants']} unique illuminants, k-means k = {len(table['clusters'])} in {table['space']} "
        f"({table['space_definition']}), random_state {record['clustering']['random_state']}, "
        f"n_init {record['clustering']['n_init']}; model sha256 {record['model']['sha256'][:16]}"
    )
    lines.append(f"rendering RGB: {table['rendering_rgb']}")
    lines.append("")
    lines.append(f"{'name':<11}{'members':>8}  {'centroid rgb':<22}{'std r':>7}{'std g':>7}{'CCT K':>9}{'Duv':>9}")
    for c in table["clusters"]:
        rgb = " ".join(f"{v:.3f}" for v in c["centroid"])
        sd = c["spread"]["std_rg"]
        lines.append(
            f"{c['name']:<11}{c['members']:>8}  {rgb:<22}{sd[0]:>7.4f}{sd[1]:>7.4f}{_fmt(c['cct'], '.0f'):>9}{_fmt(c['duv'], '+.4f'):>9}"
        )
    lines.append("")
    lines.append(f"{'name':<11}{'label':<13}{'rgb':<22}{'CCT K':>9}{'Duv':>9}{'u':>8}{'v':>8}  nominal")
    for o in table["offctc"]:
        rgb = " ".join(f"{v:.3f}" for v in o["rgb"])
        nom = f"{o['nominal']['cct']:g} K, Duv {o['nominal']['duv']:+.3f}" + (" (gamut-mapped)" if o["gamut_mapped"] else "")
        lines.append(
            f"{o['name']:<11}{o['label']:<13}{rgb:<22}{_fmt(o['cct'], '.0f'):>9}{_fmt(o['duv'], '+.4f'):>9}"
            f"{o['uv'][0]:>8.4f}{o['uv'][1]:>8.4f}  {nom}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Build the catalogue, print it, optionally plot it."""
    from ccnord_usd.illuminants import load_catalogue, parse_illuminant_sources

    sources = parse_illuminant_sources(args.illuminant_source)
    cat = load_catalogue(sources or None)
    table = cat.table()
    record = cat.manifest_record()
    if args.plot:
        from ccnord_usd.illuminants.plot import plot_catalogue
        from ccnord_usd.overwrite import check_new_file

        check_new_file(args.plot, args.force)

        try:
            plot_catalogue(cat, args.plot)
        except OSError as exc:
            from ccnord_usd.errors import InputError

            raise InputError(f"{args.plot}: cannot write the plot ({exc.strerror or exc})") from None
    if args.json:
        out = dict(table)
        out["catalogue"] = record
        json.dump(out, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(format_table(table, record))
        if args.plot:
            print(f"\nwrote {args.plot}")
    return 0
