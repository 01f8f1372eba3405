"""``ccnord demo``: the main job in one command (generate, render with the default backend, report)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser("demo", help="generate a small dataset, render it with VTK, write the benchmark report",
                       description="Runs 'ccnord generate', 'ccnord render --backend vtk', 'ccnord verify', "
                                   "'ccnord benchmark' and 'ccnord stats' on DIR.")
    d.add_argument("dir", type=Path, help="output folder")
    d.add_argument("--scenes", type=int, default=4, help="number of scenes (default 4)")
    d.add_argument("--seed", type=int, default=2024, help="dataset seed (default 2024)")
    d.add_argument("--resolution", default="700x482", help="WxH (default 700x482, half the paper's; use 1400x965 for full size)")
    d.add_argument("--force", action="store_true", help="generate the dataset again (default: a rerun reuses the dataset in DIR)")
    d.set_defaults(func=run_demo)


def _same_demo_dataset(args: argparse.Namespace) -> bool:
    """True when DIR holds the dataset these demo arguments make (same seed, scenes, resolution).

    Raises InputError when DIR holds another dataset (pass --force to replace it).
    """
    from ccnord_usd.errors import InputError
    from ccnord_usd.manifest import MANIFEST_NAME, load_manifest

    if not (Path(args.dir) / MANIFEST_NAME).is_file():
        return False
    spec = load_manifest(Path(args.dir)).get("spec", {})
    wanted = {"seed": args.seed, "scenes": args.scenes, "resolution": [int(v) for v in str(args.resolution).lower().split("x")]}
    have = {k: spec.get(k) for k in wanted}
    if have != wanted:
        raise InputError(f"{args.dir}: holds another dataset ({have}, the demo asks for {wanted}); pass --force to replace it")
    return True


def run_demo(args: argparse.Namespace) -> int:
    from ccnord_usd.cli import main

    generate = ["generate", str(args.dir), "--scenes", str(args.scenes), "--seed", str(args.seed), "--resolution", args.resolution]
    if args.force:
        generate.append("--force")
    elif _same_demo_dataset(args):  # a rerun reuses the dataset it made (render resumes, reports are rewritten)
        print(f"reusing the dataset in {args.dir} (pass --force to generate it again)", flush=True)
        generate = []
    steps = [
        generate,
        ["render", str(args.dir), "--backend", "vtk"],
        ["verify", str(args.dir)],
        ["benchmark", str(args.dir), "--backend", "vtk"],
        ["stats", str(args.dir), "--backend", "vtk"],
    ]
    for step in [s for s in steps if s]:
        print("$ ccnord " + " ".join(step), flush=True)
        rc = main(step)
        if rc != 0:
            return rc
    print(f"report: {args.dir / 'reports' / 'benchmark.md'}")
    print(f"scene statistics: {args.dir / 'reports' / 'stats.md'}, contact sheet: {args.dir / 'reports' / 'contact_sheet.png'}")
    return 0
