"""Synthetic test scenes for the colour-constancy tests (each satisfies one method's assumption)."""

from __future__ import annotations

import numpy as np

from ccnord_usd.rng import rng_for

LIGHT = np.array([0.9, 0.62, 0.35])  # a warm light, max channel 0.9
LIGHT_UNIT = LIGHT / np.linalg.norm(LIGHT)


def rng(purpose: str) -> np.random.Generator:
    return rng_for(0, 0, "tests:" + purpose)


def mondrian(h: int = 96, w: int = 128, patch: int = 12, *, gray: bool = False, purpose: str = "mondrian") -> np.ndarray:
    """Random rectangular patches of uniform reflectance in [0.05, 0.9] (gray: equal channels)."""
    g = rng(purpose)
    ny, nx = -(-h // patch), -(-w // patch)
    if gray:
        refl = np.repeat(g.uniform(0.05, 0.9, (ny, nx, 1)), 3, axis=2)
    else:
        refl = g.uniform(0.05, 0.9, (ny, nx, 3))
    return np.repeat(np.repeat(refl, patch, axis=0), patch, axis=1)[:h, :w].copy()


def textured_gray_and_flat_colour(h: int = 96, w: int = 128, purpose: str = "gi") -> np.ndarray:
    """Left half: gray with smooth texture (log-contrast equal in all channels); right half: flat coloured patches."""
    g = rng(purpose)
    img = mondrian(h, w, 16, purpose=purpose + ":colour") * 0.8 + 0.1
    yy, xx = np.mgrid[0:h, 0:w]
    tex = 0.4 + 0.25 * np.sin(xx / 3.0) * np.cos(yy / 4.0) + 0.05 * g.uniform(size=(h, w))
    half = w // 2
    img[:, :half] = tex[:, :half, None]
    return img


def specular_scene(h: int = 96, w: int = 128, purpose: str = "wge") -> np.ndarray:
    """Dim coloured Mondrian plus bright white (specular) blobs: highlight edges are along the light."""
    base = mondrian(h, w, 16, purpose=purpose) * 0.15
    g = rng(purpose + ":blobs")
    yy, xx = np.mgrid[0:h, 0:w]
    spec = np.zeros((h, w))
    for _ in range(14):
        cy, cx, r = g.uniform(0, h), g.uniform(0, w), g.uniform(3, 8)
        spec += 0.8 * np.exp(-((yy - cy) ** 2 + (xx - cx) ** 2) / (2 * r * r))
    return base + spec[..., None]


def under(light: np.ndarray, reflectance: np.ndarray) -> np.ndarray:
    """The image of a reflectance map under a light (float32, as rendered EXRs are)."""
    return (reflectance * light).astype(np.float32)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two vectors in degrees (atan2 form: accurate for nearly parallel vectors)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b)), a @ b)))
