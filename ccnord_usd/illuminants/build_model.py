"""Build (or check) the committed built-in illuminant cluster model.

Usage::

    python -m ccnord_usd.illuminants.build_model            # write ccnord_usd/data/illuminant_model.json
    python -m ccnord_usd.illuminants.build_model --check    # rebuild and compare with the committed file
    python -m ccnord_usd.illuminants.build_model --source cube+=PATH --source rec=PATH \
        --source intel-tau=PATH --out model.json

The default sources are the three files in ``../shared/data/illuminants/`` (or
``$CCNORD_ILLUMINANT_DIR``).  Exit codes: 0 done / identical, 1 the check found
differences, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ccnord_usd.atomic import atomic_write_text
from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import clustering, model as model_mod
from ccnord_usd.illuminants.catalogue import parse_illuminant_sources
from ccnord_usd.illuminants.loaders import read_sources


def rebuild(sources: dict[str, Path] | None = None, seed: int = clustering.DEFAULT_SEED, n_init: int = clustering.DEFAULT_N_INIT) -> dict:
    """The model record computed from ``sources`` (default: the shared files)."""
    if sources is None:
        sources = model_mod.shared_sources()
        if sources is None:
            raise InputError(f"{model_mod.shared_illuminant_dir()}: the shared illuminant files are not there (give --source)")
    model, _, _ = model_mod.compute_model(read_sources(sources), seed=seed, n_init=n_init)
    return model


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ccnord_usd.illuminants.build_model", description=__doc__.split("\n")[1])
    parser.add_argument("--source", action="append", default=[], metavar="NAME=PATH", help="a source file (default: the shared files)")
    parser.add_argument("--out", type=Path, default=model_mod.BUILTIN_MODEL_PATH, help="output JSON (default: the committed model)")
    parser.add_argument("--check", action="store_true", help="compare with --out instead of writing it")
    parser.add_argument("--seed", type=int, default=clustering.DEFAULT_SEED)
    parser.add_argument("--n-init", type=int, default=clustering.DEFAULT_N_INIT)
    args = parser.parse_args(argv)
    try:
        sources = parse_illuminant_sources(args.source) or None
        model = rebuild(sources, seed=args.seed, n_init=args.n_init)
        if args.check:
            committed = model_mod.read_model(args.out)
            diffs = model_mod.compare_models(committed, model)
            if diffs:
                print(f"{args.out}: differs from the rebuild in {len(diffs)} place(s), first: {diffs[0]}", file=sys.stderr)
                return 1
            print(f"{args.out}: reproduced (model sha256 {model_mod.model_sha256(committed)})")
            return 0
        atomic_write_text(args.out, model_mod.model_to_json(model))
        print(f"wrote {args.out} ({model['unique_illuminants']} unique illuminants, sha256 {model_mod.model_sha256(model)})")
        return 0
    except InputError as exc:
        print(f"build_model: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
