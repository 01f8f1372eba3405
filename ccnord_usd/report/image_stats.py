"""Per-image statistics of a linear Rec.709 image, and their summary over a dataset (pure functions).

Definitions (all on linear RGB, the canonical render's scale, where 1 is the top of a camera's range):

- **luminance** ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` (Rec.709 / sRGB primaries, ITU-R BT.709-6);
  its percentiles p1, p5, p50, p95, p99 and maximum over the image (``numpy.percentile``, linear
  interpolation between order statistics).
- **pitch-black** pixels: ``Y < 1e-3`` (``black_fraction``, the issue's measure); also the stricter
  ``black_all_fraction``: every channel ``< 1e-3``.
- **clipped** pixels: any channel ``> 1`` (``clipped_fraction``).
- **lit** pixels: ``Y >= 1e-3`` and every channel ``>= 0``; only these have a chromaticity.
- **chroma spread**: with rg chromaticity ``r = R / (R + G + B)``, ``g = G / (R + G + B)`` over the lit
  pixels, ``sqrt(var(r) + var(g))`` (population variances): the RMS distance of the pixels'
  chromaticities from their mean.  0 for a grey-world image of one colour; about 0.1-0.2 for a
  colourful scene.
- **near-neutral** pixels: lit pixels with ``|r - 1/3| <= 0.02`` and ``|g - 1/3| <= 0.02`` (a square of
  half-width 0.02 around the white point of the canonical light (1, 1, 1)); ``neutral_fraction`` is
  their share of the *lit* pixels.  Under the canonical white light these are the grey surfaces.

Non-finite pixels (NaN or +-Inf in any channel) are left out of every statistic and counted in
``nonfinite_fraction``; the other fractions are shares of the finite pixels.  Huge finite values are
kept (computed in float64, so nothing overflows) and count as clipped.  With no finite pixel every
statistic is NaN; with no lit pixel the chroma spread and neutral fraction are NaN.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np

#: Rec.709 luminance weights of linear R, G, B.
REC709_LUMINANCE = (0.2126, 0.7152, 0.0722)
#: Luminance (and per-channel level) below which a pixel is pitch black.
BLACK_LEVEL = 1e-3
#: A channel above this value is clipped.
CLIP_LEVEL = 1.0
#: Half-width of the near-neutral square in rg chromaticity around (1/3, 1/3).
NEUTRAL_TOLERANCE = 0.02
#: Luminance percentiles reported per image.
LUMINANCE_PERCENTILES = (1, 5, 50, 95, 99)


@dataclass(frozen=True)
class ImageStats:
    """Statistics of one image (see the module docstring for the definitions)."""

    pixels: int
    y_p1: float
    y_p5: float
    y_p50: float
    y_p95: float
    y_p99: float
    y_max: float
    black_fraction: float
    black_all_fraction: float
    clipped_fraction: float
    nonfinite_fraction: float
    chroma_spread: float
    neutral_fraction: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


#: The statistic columns, in :class:`ImageStats` order.
STAT_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ImageStats))


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec.709 luminance (float64) of a (..., 3) linear RGB array; NaN in, NaN out."""
    a = np.asarray(rgb, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"expected (..., 3) RGB, got shape {a.shape}")
    w = REC709_LUMINANCE
    return w[0] * a[..., 0] + w[1] * a[..., 1] + w[2] * a[..., 2]


def rg_chromaticity(rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(R / S, G / S)`` with ``S = R + G + B`` (float64); pixels with ``S <= 0`` give NaN."""
    a = np.asarray(rgb, dtype=np.float64).reshape(-1, 3)
    s = a.sum(axis=1)
    ok = s > 0
    r = np.full(s.shape, np.nan)
    g = np.full(s.shape, np.nan)
    r[ok] = a[ok, 0] / s[ok]
    g[ok] = a[ok, 1] / s[ok]
    return r, g


def image_stats(rgb: np.ndarray) -> ImageStats:
    """The :class:`ImageStats` of a (H, W, 3) (or (N, 3)) linear RGB image.

    Parameters
    ----------
    rgb
        Linear Rec.709 values, any float dtype (computed in float64).  Black images give
        ``black_fraction`` 1 and NaN chroma statistics; NaN/Inf pixels are excluded (counted in
        ``nonfinite_fraction``); values above 1 count as clipped.

    Raises
    ------
    ValueError
        When the last axis is not 3 channels.
    """
    a = np.asarray(rgb)
    if a.ndim < 2 or a.shape[-1] != 3:
        raise ValueError(f"expected (H, W, 3) or (N, 3) RGB, got shape {a.shape}")
    px = np.asarray(a, dtype=np.float64).reshape(-1, 3)
    n = px.shape[0]
    finite = np.isfinite(px).all(axis=1)
    nf = int(finite.sum())
    nonfinite_fraction = (n - nf) / n if n else math.nan
    if nf == 0:
        nan = math.nan
        return ImageStats(n, nan, nan, nan, nan, nan, nan, nan, nan, nan, nonfinite_fraction, nan, nan)
    px = px[finite]
    y = luminance(px)
    pct = np.percentile(y, LUMINANCE_PERCENTILES)
    black = y < BLACK_LEVEL
    black_all = (px < BLACK_LEVEL).all(axis=1)
    clipped = (px > CLIP_LEVEL).any(axis=1)
    lit = ~black & (px >= 0.0).all(axis=1)
    n_lit = int(lit.sum())
    if n_lit:
        r, g = rg_chromaticity(px[lit])
        spread = float(math.sqrt(float(np.var(r)) + float(np.var(g))))
        near = (np.abs(r - 1.0 / 3.0) <= NEUTRAL_TOLERANCE) & (np.abs(g - 1.0 / 3.0) <= NEUTRAL_TOLERANCE)
        neutral = float(near.sum()) / n_lit
    else:
        spread = neutral = math.nan
    return ImageStats(
        pixels=n,
        y_p1=float(pct[0]),
        y_p5=float(pct[1]),
        y_p50=float(pct[2]),
        y_p95=float(pct[3]),
        y_p99=float(pct[4]),
        y_max=float(y.max()),
        black_fraction=float(black.sum()) / nf,
        black_all_fraction=float(black_all.sum()) / nf,
        clipped_fraction=float(clipped.sum()) / nf,
        nonfinite_fraction=nonfinite_fraction,
        chroma_spread=spread,
        neutral_fraction=neutral,
    )


# --------------------------------------------------------------------------------------------
# Dataset summary and the targets

#: Quantiles of each statistic over the images in the summary (percent).
SUMMARY_QUANTILES = {"median": 50.0, "p5": 5.0, "p95": 95.0}


@dataclass(frozen=True)
class TargetCheck:
    """One scene-statistics target: its name, the rule, the measured value(s) and the verdict."""

    name: str
    rule: str
    value: float | tuple[float, float]
    passed: bool

    def as_dict(self) -> dict[str, object]:
        v = list(self.value) if isinstance(self.value, tuple) else self.value
        return {"name": self.name, "rule": self.rule, "value": v, "passed": self.passed}


def summarize_stats(rows: Sequence[ImageStats]) -> dict[str, dict[str, float]]:
    """Per statistic: its median, 5th and 95th percentile over the images (NaN values left out).

    "Worst 5 %" is the p95 row for statistics where high is bad (black, clipped, non-finite
    fractions) and the p5 row where low is bad.  A statistic with no finite value gives NaN.
    """
    out: dict[str, dict[str, float]] = {}
    for name in STAT_FIELDS:
        v = np.array([getattr(r, name) for r in rows], dtype=np.float64)
        v = v[np.isfinite(v)]
        out[name] = {
            k: (float(np.percentile(v, q)) if v.size else math.nan) for k, q in SUMMARY_QUANTILES.items()
        }
    return out


def target_checks(rows: Sequence[ImageStats]) -> list[TargetCheck]:
    """The scene-statistics targets of issue 11 over the images' statistics.

    - ``black_median``: median image's ``black_fraction`` <= 0.02;
    - ``black_worst5``: 95th percentile of ``black_fraction`` over the images <= 0.10 (the best of the
      worst 5 % of images);
    - ``luminance_middle90``: the 5th and 95th percentiles over the images of the per-image median
      luminance ``y_p50`` lie in [0.10, 0.30];
    - ``clipped_per_image``: every image's ``clipped_fraction`` <= 0.001.

    Percentiles over images are ``numpy.percentile`` with linear interpolation.  With no image,
    or NaN statistics, a target fails.
    """
    def pct(name: str, q: float) -> float:
        v = np.array([getattr(r, name) for r in rows], dtype=np.float64)
        return float(np.percentile(v, q)) if v.size and np.isfinite(v).all() else math.nan

    def le(x: float, limit: float) -> bool:
        return bool(math.isfinite(x) and x <= limit)

    b50, b95 = pct("black_fraction", 50), pct("black_fraction", 95)
    l5, l95 = pct("y_p50", 5), pct("y_p50", 95)
    c100 = pct("clipped_fraction", 100)
    return [
        TargetCheck("black_median", "median image: pitch-black (Y < 1e-3) fraction <= 0.02", b50, le(b50, 0.02)),
        TargetCheck("black_worst5", "worst 5 % of images (p95): pitch-black fraction <= 0.10", b95, le(b95, 0.10)),
        TargetCheck(
            "luminance_middle90",
            "middle 90 % of images (p5..p95): median luminance in [0.10, 0.30]",
            (l5, l95),
            bool(math.isfinite(l5) and math.isfinite(l95) and l5 >= 0.10 and l95 <= 0.30),
        ),
        TargetCheck("clipped_per_image", "every image: clipped (any channel > 1) fraction <= 0.001", c100, le(c100, 0.001)),
    ]


def format_value(x: float) -> str:
    """A statistic for CSV: ``repr``-exact short form (9 significant digits), ``nan`` for NaN."""
    if isinstance(x, int):
        return str(x)
    return "nan" if not math.isfinite(x) else f"{x:.9g}"


def stats_from_mapping(m: Mapping[str, object]) -> ImageStats:
    """An :class:`ImageStats` from a mapping with its field names (e.g. a ``stats.csv`` row)."""
    return ImageStats(**{f: (int(m[f]) if f == "pixels" else float(m[f])) for f in STAT_FIELDS})  # type: ignore[arg-type]
