"""``ccnord generate``, ``ccnord verify``, ``ccnord inspect``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ccnord_usd.cli._args import add_scheduler_argument, non_negative_int, positive_int, resolution
from ccnord_usd.errors import CheckFailed, InputError


def register(sub: argparse._SubParsersAction) -> None:
    g = sub.add_parser("generate", help="generate a dataset of USD stages", description=(
        "Generate DIR/stages/scene_NNNNN.usda, the shared DIR/assets/ and DIR/manifest.json from a seed. "
        "Same arguments and versions give byte-identical files."))
    g.add_argument("dir", type=Path, help="dataset folder to create")
    g.add_argument("--scenes", type=positive_int, required=True, help="number of scenes")
    g.add_argument("--seed", type=non_negative_int, required=True, help="dataset seed")
    g.add_argument("--resolution", type=resolution, default=None, help="WxH (default from the recipe: 1400x965)")
    g.add_argument("--recipe", type=Path, default=None, help="recipe JSON (default: ccnord_usd/data/recipes/default.json)")
    g.add_argument("--illuminant-source", action="append", default=[], metavar="NAME=PATH",
                   help="real datasets' ground truth (cube+, rec, intel-tau, rgb); default: the built-in cluster model")
    g.add_argument("--user-meshes", type=Path, default=None, help="folder of OBJ/GLB/PLY meshes to add to the pool")
    g.add_argument("--user-textures", type=Path, default=None, help="folder of PNG/JPEG textures to add to the pool")
    g.add_argument("--generator-version", default=None, metavar="VERSION",
                   help="scene model to generate with (default: the newest; 0.1.0 reproduces the first datasets)")
    g.add_argument("--lights", type=positive_int, default=None, metavar="K",
                   help="lights per scene, 1 to 3 (default 1: the paper's single light, today's datasets byte for byte; "
                        "see docs/multilight.md)")
    g.add_argument("--force", action="store_true", help="replace a dataset already in DIR")
    g.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="generate chunks of scenes in N processes (default 1, with --scheduler local the number "
                        "of cores; the files are the same for any N)")
    add_scheduler_argument(g)
    g.add_argument("--json", action="store_true", help="print a JSON summary")
    g.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=run_generate)

    v = sub.add_parser("verify", help="regenerate a dataset from its manifest and compare byte for byte",
                       description="Exit 0 when every file is identical, 1 naming every differing or missing file.")
    v.add_argument("dir", type=Path, help="dataset folder")
    v.add_argument("--json", action="store_true", help="print a JSON report")
    v.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    v.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="regenerate chunks of scenes in N processes (default 1, with --scheduler local the number of cores)")
    add_scheduler_argument(v)
    v.set_defaults(func=run_verify)

    i = sub.add_parser("inspect", help="summarise a scene stage", description=(
        "Print a stage's setup, prims, the camera it is rendered through (the RenderSettings camera, else the first; "
        "every camera listed), lights, its illuminant variants with their colours, and noise."))
    i.add_argument("stage", type=Path, help="a .usda/.usdc stage")
    i.add_argument("--json", action="store_true", help="print JSON")
    i.set_defaults(func=run_inspect)


def run_generate(args: argparse.Namespace) -> int:
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.illuminants import parse_illuminant_sources
    from ccnord_usd.spec import load_recipe, spec_from_recipe

    recipe = None
    if args.recipe is not None:
        try:
            recipe = load_recipe(args.recipe)
        except OSError as exc:
            raise InputError(f"{args.recipe}: cannot read recipe ({exc.strerror})") from exc
        except ValueError as exc:
            raise InputError(f"{args.recipe}: malformed recipe ({exc})") from exc
    sources = parse_illuminant_sources(args.illuminant_source)
    for folder in (args.user_meshes, args.user_textures):
        if folder is not None and not folder.is_dir():
            raise InputError(f"{folder}: no such folder")
    try:
        spec = spec_from_recipe(
            args.seed, args.scenes, recipe,
            resolution=args.resolution,
            illuminant_sources=tuple(sorted((k, str(v)) for k, v in sources.items())),
            user_meshes=str(args.user_meshes) if args.user_meshes else None,
            user_textures=str(args.user_textures) if args.user_textures else None,
            generator_version=args.generator_version,
            lights=getattr(args, "lights", None),
        )
    except (KeyError, ValueError, TypeError) as exc:
        raise InputError(f"{args.recipe or 'recipe'}: {exc}") from exc
    result = generate_dataset(args.dir, spec, force=args.force, quiet=args.quiet or args.json,
                              workers=args.workers, scheduler=args.scheduler)
    if args.json:
        print(json.dumps({"dir": str(args.dir), "scenes": result.scene_count, "files": result.file_count}, sort_keys=True))
    elif not args.quiet:
        print(f"wrote {result.scene_count} scenes ({result.file_count} files) to {args.dir}")
    return 0


def run_verify(args: argparse.Namespace) -> int:
    from ccnord_usd.verify import verify_dataset

    report = verify_dataset(args.dir, quiet=args.json or args.quiet, workers=args.workers, scheduler=args.scheduler)
    if args.json:
        print(json.dumps(report.to_json(), sort_keys=True))
    else:
        for note in report.version_notes:
            print(f"note: {note}", file=sys.stderr)
        for rel in report.differing:
            print(f"differs: {rel}")
        for rel in report.missing:
            print(f"missing: {rel}")
        if report.ok:
            print(f"ok: {report.checked} files identical")
    if not report.ok:
        if args.json:
            return 1
        raise CheckFailed(f"{args.dir}: {len(report.differing)} differing, {len(report.missing)} missing file(s)")
    return 0


def run_inspect(args: argparse.Namespace) -> int:
    from ccnord_usd.usd.inspect import inspect_stage

    info = inspect_stage(args.stage)
    if args.json:
        print(json.dumps(info, sort_keys=True, indent=1))
        return 0
    print(f"stage      {info['stage']}")
    print(f"setup      {info.get('setup')}  (seed {info.get('datasetSeed')}, scene {info.get('sceneIndex')}, generator {info.get('generatorVersion')})")
    print(f"up axis    {info['upAxis']}, metersPerUnit {info['metersPerUnit']}, resolution {info.get('resolution')} ({info.get('resolutionSource')})")
    if "camera" in info:
        c = info["camera"]
        print(f"camera     {c['path']} ({c['source']}) at {_fmt(c['position'])}, focal {c['focalLength']} mm, "
              f"aperture {c['horizontalAperture']}x{c['verticalAperture']:.3f} mm")
    if len(info.get("cameras", [])) > 1:
        print(f"cameras    {len(info['cameras'])}: {', '.join(c['path'] for c in info['cameras'])}")
    for lt in info.get("lights", []):
        print(f"light      {lt['path']} ({lt['type']}) at {_fmt(lt['position'])}, intensity {lt['intensity']:.4g}, radius {lt['radius']}, treatAsPoint {lt['treatAsPoint']}")
    print(f"prims      {len(info['prims'])}")
    print(f"variants   {len(info['variants'])} (default {info.get('defaultVariant')})")
    for v in info["variants"]:
        noise = f"  noise var {v['noise']['variance']:g} seed {v['noise']['seed']}" if v.get("noise") else ""
        cct = f"  CCT {v['cct']:.0f} K Duv {v['duv']:+.4f}" if v.get("cct") else ""
        others = "".join(f"  {lt['path'].rsplit('/', 1)[-1]} rgb {_fmt(lt.get('color') or [])}" for lt in v.get("lights", [])[1:])
        print(f"  {v['name']:<11} rgb {_fmt(v.get('color') or [])}{cct}{noise}{others}")
    return 0


def _fmt(v) -> str:
    return "(" + ", ".join(f"{x:.4f}" for x in v) + ")"
