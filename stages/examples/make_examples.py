"""Regenerate ``stages/examples/dataset/``: three generated scenes (two close-ups, one indoor) to open in
usdview at once, e.g. ``usdview stages/examples/dataset/stages/scene_00002.usda``.

Run ``.venv/bin/python stages/examples/make_examples.py``; ``tests/test_examples.py`` checks that the
committed folder equals a fresh generation (``ccnord verify``).
"""

from __future__ import annotations

from pathlib import Path

from ccnord_usd.dataset import generate_dataset
from ccnord_usd.spec import spec_from_recipe

EXAMPLE_DIR = Path(__file__).resolve().parent / "dataset"
EXAMPLE_SEED = 2024
EXAMPLE_SCENES = 3


def main() -> None:
    generate_dataset(EXAMPLE_DIR, spec_from_recipe(EXAMPLE_SEED, EXAMPLE_SCENES), force=True, quiet=True)
    print(f"wrote {EXAMPLE_DIR}")


if __name__ == "__main__":
    main()
