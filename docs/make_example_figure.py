"""Draw ``docs/img/examples.png``: like the paper's Fig. 1, the three example scenes under the canonical
light (top row) and one scene under six of its 26 illuminants (bottom rows).

Run ``.venv/bin/python docs/make_example_figure.py``; it renders ``stages/examples/dataset`` with the VTK
backend at 350x241 into a temporary folder.  For display only, the linear images are sRGB-encoded and
clipped to [0, 1].
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from ccnord_usd.exr import read_exr
from ccnord_usd.render.pipeline import render_dataset
from ccnord_usd.scene.textures import srgb_encode
from render_backends.base import RenderOptions

REPO = Path(__file__).resolve().parent.parent
VARIANTS = ("cluster_00", "cluster_09", "cluster_16", "offctc_00", "offctc_02", "offctc_04")


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "dataset"
        shutil.copytree(REPO / "stages" / "examples" / "dataset", d)
        render_dataset(d, backend="vtk", variants="all", options=RenderOptions(supersampling=2, resolution=(350, 241)),
                       workers=1, quiet=True, materialize=True)

        def tile(scene: str, variant: str) -> np.ndarray:
            img, _ = read_exr(d / "renders" / "vtk" / scene / f"{variant}.exr")
            return (srgb_encode(np.clip(img, 0.0, 1.0)) * 255.0 + 0.5).astype(np.uint8)

        gap = 4
        top = [tile(f"scene_{i:05d}", "canonical") for i in range(3)]
        lower = [tile("scene_00000", v) for v in VARIANTS]
        h, w = top[0].shape[:2]
        canvas = np.full((3 * h + 2 * gap, 3 * w + 2 * gap, 3), 255, np.uint8)
        for k, t in enumerate(top + lower):
            r, c = divmod(k, 3)
            canvas[r * (h + gap): r * (h + gap) + h, c * (w + gap): c * (w + gap) + w] = t
        out = REPO / "docs" / "img" / "examples.png"
        Image.fromarray(canvas).save(out, optimize=True)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
