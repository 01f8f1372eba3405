"""The fixed image set on which the ports are compared with their authors' code.

Every image is rebuilt bit-identically from a small JSON-able spec, by the
project's own code only:

* ``synthetic`` specs: :func:`synthetic_image` draws a Mondrian-like scene from
  ``ccnord_usd.rng.rng_for(REFERENCE_SEED, index, "reference-image:<kind>")``
  (no global RNG) and returns float32 (H, W, 3) linear RGB with white level 1.
* ``rendered`` specs: the canonical VTK render stored in ``tests/data`` (see
  ``tests/reference/README.md`` for why it is stored and how it is re-rendered),
  relit with :func:`ccnord_usd.render.relight.relight` and, for noisy variants,
  given the dataset's noise with :func:`ccnord_usd.render.noise.add_noise`, exactly
  as ``ccnord render`` derives its variants.

:func:`image_sha256` fingerprints an image (shape, dtype and bytes), so that the
test knows it rebuilt the very image the reference numbers belong to.

This module is imported by ``tests/test_constancy_reference.py`` and by
``tests/reference/make_reference_estimates.py``; it has no test of its own.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from ccnord_usd.rng import rng_for

#: Dataset seed of every synthetic reference image.
REFERENCE_SEED = 20261216

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
#: The stored canonical render (dataset seed 12, scene 0, 176x121, VTK backend).
RENDER_FILE = "reference_render_seed12_scene00000_176x121.exr"


def image_sha256(img: np.ndarray) -> str:
    """SHA-256 of an image's shape, dtype (little-endian) and C-order bytes."""
    a = np.ascontiguousarray(img)
    a = a.astype(a.dtype.newbyteorder("<"), copy=False)
    h = hashlib.sha256(f"{'x'.join(map(str, a.shape))}:{a.dtype.str}:".encode())
    h.update(a.tobytes())
    return h.hexdigest()


# --------------------------------------------------------------------------- synthetic


def _texture(rng: np.random.Generator, h: int, w: int, cell: int, amplitude: float) -> np.ndarray:
    """Blocky multiplicative texture 1 + amplitude * u, u in [-1, 1] on cells of ``cell`` pixels, float64 (H, W)."""
    ch, cw = -(-h // cell), -(-w // cell)
    coarse = rng.uniform(-1.0, 1.0, size=(ch, cw))
    fine = rng.uniform(-1.0, 1.0, size=(h, w))
    field = np.repeat(np.repeat(coarse, cell, axis=0), cell, axis=1)[:h, :w]
    return 1.0 + amplitude * (0.7 * field + 0.3 * fine)


def _mondrian(
    rng: np.random.Generator, h: int, w: int, n_patches: int, grey_fraction: float, texture: float
) -> np.ndarray:
    """Reflectance (H, W, 3) float64: overlapping axis-aligned patches, some neutral, with texture."""
    refl = np.empty((h, w, 3))
    refl[:] = rng.uniform(0.2, 0.6, size=3)
    for _ in range(n_patches):
        y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
        ph = int(rng.integers(max(2, h // 12), max(3, h // 3)))
        pw = int(rng.integers(max(2, w // 12), max(3, w // 3)))
        if rng.random() < grey_fraction:
            colour = np.full(3, rng.uniform(0.1, 0.9))
        else:
            colour = rng.uniform(0.03, 0.95, size=3)
        refl[y0 : y0 + ph, x0 : x0 + pw] = colour
    if texture > 0:
        refl *= _texture(rng, h, w, max(2, min(h, w) // 24), texture)[:, :, None]
    return refl


def _light(rng: np.random.Generator) -> np.ndarray:
    """A coloured light, largest channel 1."""
    e = rng.uniform(0.35, 1.0, size=3)
    return e / e.max()


def synthetic_image(kind: str, index: int, height: int, width: int) -> np.ndarray:
    """One synthetic linear image (float32, (H, W, 3), white level 1) of the given ``kind``.

    Kinds
    -----
    ``mondrian``   textured coloured patches under a coloured light.
    ``grey``       as ``mondrian`` with half the patches neutral (true grey pixels exist).
    ``shaded``     untextured patches under smooth, even shading (linear ramps and a radial fall-off):
                   the evenly shaded surfaces on which grey-pixel methods rank by tiny differences.
    ``black``      textured patches with about 45 % of the pixels exactly 0 (background, shadows).
    ``saturated``  bright textured patches: 5-10 % of the pixels clipped at 1 (some in one channel only).
    ``flat``       a few large uniform patches, no texture: zero gradients almost everywhere.
    ``noisy``      a dark textured Mondrian plus Gaussian noise (sigma 0.02): many negative pixels.
    """
    rng = rng_for(REFERENCE_SEED, index, f"reference-image:{kind}")
    h, w = int(height), int(width)
    light = _light(rng)
    yy, xx = np.mgrid[0:h, 0:w]
    ny, nx = yy / max(h - 1, 1), xx / max(w - 1, 1)
    if kind in ("mondrian", "grey", "black", "saturated", "noisy"):
        refl = _mondrian(rng, h, w, 40, 0.5 if kind == "grey" else 0.1, 0.15)
        shading = 0.75 + 0.25 * nx
        exposure = {"mondrian": 0.9, "grey": 0.9, "black": 0.9, "saturated": 1.35, "noisy": 0.25}[kind]
        img = refl * light * (exposure * shading)[:, :, None]
        if kind == "black":
            dark = np.zeros((h, w), dtype=bool)
            for _ in range(6):
                y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
                dark[y0 : y0 + h // 2, x0 : x0 + w // 3] = True
            dark[: h // 5, :] = True
            img[dark] = 0.0
        if kind == "saturated":
            for _ in range(8):  # white specular highlights, clipped in every channel
                y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
                img[y0 : y0 + max(1, h // 25), x0 : x0 + max(1, w // 25)] = 1.5
        if kind == "noisy":
            img = img + rng.normal(0.0, 0.02, size=img.shape)
    elif kind == "shaded":
        refl = _mondrian(rng, h, w, 12, 0.3, 0.0)
        cy, cx = rng.uniform(0.2, 0.8, size=2)
        shading = (0.35 + 0.5 * ny + 0.15 * nx) * np.exp(-1.5 * ((ny - cy) ** 2 + (nx - cx) ** 2))
        img = refl * light * shading[:, :, None]
    elif kind == "flat":
        refl = np.empty((h, w, 3))
        refl[:] = rng.uniform(0.1, 0.9, size=3)
        for _ in range(4):
            y0, x0 = int(rng.integers(0, h // 2)), int(rng.integers(0, w // 2))
            refl[y0 : y0 + h // 2, x0 : x0 + w // 2] = rng.uniform(0.05, 0.95, size=3)
        img = 0.8 * refl * light
    else:
        raise ValueError(f"unknown synthetic image kind {kind!r}")
    if kind != "noisy":
        img = np.minimum(img, 1.0)  # sensor clipping at the white level
    return np.ascontiguousarray(img, dtype=np.float32)


# --------------------------------------------------------------------------- rendered


def rendered_image(spec: dict[str, Any], data_dir: Path = DATA_DIR) -> np.ndarray:
    """A variant of the stored canonical render, derived as ``ccnord render`` derives it (relight, noise)."""
    from ccnord_usd.exr import read_exr
    from ccnord_usd.render.noise import add_noise
    from ccnord_usd.render.relight import relight

    canonical, _ = read_exr(data_dir / spec["file"])
    img = relight(canonical, tuple(spec["base_rgb"]), tuple(spec["rgb"]))
    if spec.get("noise_variance", 0.0):
        img = add_noise(img, float(spec["noise_variance"]), int(spec["noise_seed"]))
    return np.ascontiguousarray(img, dtype=np.float32)


def build_image(spec: dict[str, Any], data_dir: Path = DATA_DIR) -> np.ndarray:
    """The image of one entry's ``regenerate`` spec."""
    if spec["generator"] == "synthetic":
        return synthetic_image(spec["kind"], spec["index"], spec["height"], spec["width"])
    if spec["generator"] == "rendered":
        return rendered_image(spec, data_dir)
    raise ValueError(f"unknown generator {spec['generator']!r}")


#: The synthetic part of the fixed set: (id, kind, index, height, width).
SYNTHETIC_SET: tuple[tuple[str, str, int, int, int], ...] = (
    ("mondrian_240x160", "mondrian", 0, 160, 240),
    ("mondrian_b_240x160", "mondrian", 1, 160, 240),
    ("grey_240x160", "grey", 2, 160, 240),
    ("shaded_240x160", "shaded", 3, 160, 240),
    ("shaded_b_300x200", "shaded", 4, 200, 300),
    ("black_240x160", "black", 5, 160, 240),
    ("saturated_240x160", "saturated", 6, 160, 240),
    ("flat_240x160", "flat", 7, 160, 240),
    ("noisy_240x160", "noisy", 8, 160, 240),
    ("tiny_24x16", "mondrian", 9, 16, 24),
    ("fullsize_1400x965", "mondrian", 10, 965, 1400),
)


def synthetic_specs() -> list[dict[str, Any]]:
    """The ``regenerate`` specs of the synthetic images."""
    return [
        {"id": i, "generator": "synthetic", "kind": k, "index": n, "height": h, "width": w,
         "seed": REFERENCE_SEED, "noisy": k == "noisy"}
        for i, k, n, h, w in SYNTHETIC_SET
    ]
