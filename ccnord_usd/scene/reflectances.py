"""Surface colours from measured data: the reflectance palette of generator 0.2.0.

The palette (``ccnord_usd/data/reflectance_palette.json``, built by
:mod:`ccnord_usd.scene.build_palette`) holds the linear Rec.709 albedos, under the canonical white
(D65 = (1, 1, 1)), of measured surface colours that colour-science 0.4.7 ships:

- the reflectance spectra of three ColorChecker sets (BabelColor Average, ColorChecker N Ohta,
  ISO 17321-1), the CIE 13.3-1995 test colour samples and the NIST CQS 9.0 samples: spectrum -> XYZ
  under D65 with the CIE 1931 2 degree observer, scaled so that the perfect reflector has Y = 1,
  -> linear Rec.709 (IEC 61966-2-1 matrix), divided per channel by the perfect reflector's RGB (a
  correction below 1e-3) so that the perfect reflector is exactly (1, 1, 1);
- the Munsell renotation colours inside the MacAdam limits ("real", 2,734 entries) and the neutrals
  N1 ... N9.5: xyY under illuminant C, Y times 0.975 (renotation Y is relative to MgO, ASTM D1535)
  -> XYZ -> von Kries adaptation C -> D65 with the Bradford matrix -> linear Rec.709, normalised so
  D65 white is (1, 1, 1).

Colours with a channel outside [0, 1] (outside the Rec.709 gamut: 44 % of the Munsell colours, a few
saturated chart patches) are left out, so every entry is a measured colour and every texture made of
convex mixes of entries, darkened by a factor in [0, 1], lies in the convex hull of the measured colours
and black (:func:`in_measured_gamut` checks a set of colours against any such hull).

Near-neutral: CIELAB chroma C*ab (D65 white = (1, 1, 1)) below :data:`NEAR_NEUTRAL_CHROMA`.
:func:`draw_albedos` draws near-neutral colours with a given probability and chromatic palette
entries otherwise; docs/scenes.md gives the proportions the generator uses and why.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccnord_usd.scene.textures import pick_distinct

__all__ = [
    "PALETTE_PATH",
    "NEAR_NEUTRAL_CHROMA",
    "NEUTRAL_LIGHTNESS_SKEW",
    "CHROMATIC_HUE_BINS_0_5_0",
    "RGB_TO_XYZ",
    "Palette",
    "load_palette",
    "cielab_from_linear_rgb",
    "chroma_ab",
    "draw_chromatic",
    "draw_albedos",
    "palette_colours",
    "in_measured_gamut",
]

PALETTE_PATH = Path(__file__).resolve().parent.parent / "data" / "reflectance_palette.json"

#: CIELAB chroma below which a surface colour counts as near-neutral.  About two just-noticeable
#: differences of the grey-axis scale of the Munsell system (chroma /1 is 4-6 C*ab units): a white wall,
#: grey concrete, an off-white paper.
NEAR_NEUTRAL_CHROMA = 5.0

#: Linear Rec.709 -> CIE XYZ (IEC 61966-2-1:1999); the white (1, 1, 1) maps to D65 (Y = 1).
RGB_TO_XYZ = np.array(
    [[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]], dtype=np.float64
)

#: Near-neutral lightness is ``L0 + (L1 - L0) * u**skew`` over the neutral entries' L* range
#: [L0, L1] = [10, 97], u uniform: light greys and whites (walls, paper, appliances) are commoner than
#: dark greys; median L* 63 (a choice, docs/scenes.md).
NEUTRAL_LIGHTNESS_SKEW = 0.7

#: Generator 0.5.0: chromatic colours are drawn evenly over CIELAB hue, in this many bins of equal
#: width starting at hue 0 (6: 60 degrees each), uniformly within a bin.  The palette's chromatic
#: entries are uneven over hue (the out-of-gamut exclusion removes greens and blue-greens far more than
#: reds): drawn uniformly over the entries their mean is 5.1 degrees off grey towards red, balanced over
#: 6 bins 0.5 degrees (docs/scenes.md, "Generator 0.5.0").  0 means uniform over the entries (0.2.0-0.4.0).
CHROMATIC_HUE_BINS_0_5_0 = 6

#: Largest lightness gap (L*) between a grey and the chromatic colour that tints it.
_TINT_LIGHTNESS_GAP = 8.0


def cielab_from_linear_rgb(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (L*, a*, b*) of linear Rec.709 colours, reference white (1, 1, 1) (= D65).

    Parameters
    ----------
    rgb
        ``(..., 3)`` linear values; negative values are clipped to 0 (black: L* = 0, a* = b* = 0),
        values above 1 are kept (L* > 100).  NaN propagates.

    Returns
    -------
    numpy.ndarray
        ``(..., 3)`` float64.

    References
    ----------
    CIE 15:2004, Colorimetry, section 8.2.1 (CIE 1976 L*a*b*).
    """
    x = np.maximum(np.asarray(rgb, dtype=np.float64), 0.0)
    white = RGB_TO_XYZ.sum(axis=1)
    t = (x @ RGB_TO_XYZ.T) / white
    delta = 6.0 / 29.0
    f = np.where(t > delta**3, np.cbrt(t), t / (3.0 * delta**2) + 4.0 / 29.0)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])], axis=-1)


def chroma_ab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB chroma C*ab of linear Rec.709 colours (``(..., 3)`` -> ``(...)``), see
    :func:`cielab_from_linear_rgb`; black and greys give 0."""
    lab = cielab_from_linear_rgb(rgb)
    return np.hypot(lab[..., 1], lab[..., 2])


@dataclass(frozen=True)
class Palette:
    """Measured surface colours, linear Rec.709 under the canonical white.

    Attributes
    ----------
    rgb
        ``(n, 3)`` float64 albedos in [0, 1].
    names, sets
        Name of each entry within its set (``"5R 4/8"``, ``"dark skin"``) and the set's name.
    lab
        ``(n, 3)`` CIELAB of each entry (:func:`cielab_from_linear_rgb`).
    """

    rgb: np.ndarray
    names: tuple[str, ...]
    sets: tuple[str, ...]
    lab: np.ndarray

    @property
    def chroma(self) -> np.ndarray:
        """C*ab of each entry."""
        return np.hypot(self.lab[:, 1], self.lab[:, 2])

    @functools.cached_property
    def neutral(self) -> np.ndarray:
        """Indices of the near-neutral entries (C*ab < NEAR_NEUTRAL_CHROMA), by increasing L*."""
        idx = np.flatnonzero(self.chroma < NEAR_NEUTRAL_CHROMA)
        return idx[np.argsort(self.lab[idx, 0], kind="stable")]

    @functools.cached_property
    def chromatic(self) -> np.ndarray:
        """Indices of the other entries, in file order."""
        return np.flatnonzero(self.chroma >= NEAR_NEUTRAL_CHROMA)

    @functools.cached_property
    def _hue_bin_cache(self) -> dict[int, tuple[np.ndarray, ...]]:
        return {}

    def chromatic_hue_bins(self, bins: int) -> tuple[np.ndarray, ...]:
        """The chromatic entries (:attr:`chromatic`, file order) split by CIELAB hue angle
        h = atan2(b*, a*) in [0, 360) degrees into ``bins`` (>= 1) bins of ``360 / bins`` degrees from
        h = 0; empty bins are left out (none are for the committed palette and 6 bins).  Cached."""
        if int(bins) != bins or bins < 1:
            raise ValueError(f"hue bins must be an integer >= 1, got {bins!r}")
        bins = int(bins)
        cached = self._hue_bin_cache.get(bins)
        if cached is None:
            idx = self.chromatic
            hue = np.degrees(np.arctan2(self.lab[idx, 2], self.lab[idx, 1])) % 360.0
            which = np.minimum((hue * (bins / 360.0)).astype(np.int64), bins - 1)
            cached = self._hue_bin_cache[bins] = tuple(idx[which == b] for b in range(bins) if np.any(which == b))
        return cached

    @functools.cached_property
    def tints(self) -> np.ndarray:
        """Indices of the low-chroma entries (C*ab in [NEAR_NEUTRAL_CHROMA, 3 NEAR_NEUTRAL_CHROMA))
        that tint greys, in file order."""
        c = self.chroma
        return np.flatnonzero((c >= NEAR_NEUTRAL_CHROMA) & (c < 3.0 * NEAR_NEUTRAL_CHROMA))


@functools.lru_cache(maxsize=4)
def load_palette(path: str | None = None) -> Palette:
    """The palette stored at ``path`` (default: the committed :data:`PALETTE_PATH`), cached.

    Raises
    ------
    ValueError
        If an entry's albedo is not three numbers in [0, 1].
    """
    record = json.loads(Path(path or PALETTE_PATH).read_text(encoding="utf-8"))
    rgb = np.array([e["rgb"] for e in record["entries"]], dtype=np.float64)
    if rgb.ndim != 2 or rgb.shape[1] != 3 or not np.all(np.isfinite(rgb)) or rgb.min() < 0.0 or rgb.max() > 1.0:
        raise ValueError(f"{path or PALETTE_PATH}: palette albedos must be (n, 3) numbers in [0, 1]")
    rgb.setflags(write=False)
    lab = cielab_from_linear_rgb(rgb)
    lab.setflags(write=False)
    return Palette(
        rgb=rgb,
        names=tuple(str(e["name"]) for e in record["entries"]),
        sets=tuple(str(e["set"]) for e in record["entries"]),
        lab=lab,
    )


def _near_neutral(rng: np.random.Generator, n: int, palette: Palette, lightness_skew: float = NEUTRAL_LIGHTNESS_SKEW) -> np.ndarray:
    """``(n, 3)`` near-neutral albedos: a grey between the two neutral entries around a lightness
    drawn in the neutral entries' L* range (``L0 + (L1 - L0) u**lightness_skew``), tinted towards a low-chroma entry of similar
    lightness (within 8 L*) by a random amount, halved until C*ab is below the threshold.  Each is a
    convex mix of palette entries."""
    greys = palette.neutral
    lightness = palette.lab[greys, 0]
    target = lightness[0] + (lightness[-1] - lightness[0]) * rng.random(n) ** lightness_skew
    pick = rng.random(n)
    amount = rng.random(n)
    grey = np.stack([np.interp(target, lightness, palette.rgb[greys, c]) for c in range(3)], axis=-1)
    tints = palette.tints[np.argsort(palette.lab[palette.tints, 0], kind="stable")]
    tint_l = palette.lab[tints, 0]
    lo = np.searchsorted(tint_l, target - _TINT_LIGHTNESS_GAP, side="left")
    hi = np.searchsorted(tint_l, target + _TINT_LIGHTNESS_GAP, side="right")
    has = hi > lo
    k = np.minimum(lo + np.floor(pick * (hi - lo)).astype(np.int64), max(0, tints.shape[0] - 1))
    tint = palette.rgb[tints[k]] if tints.shape[0] else grey
    t = np.where(has, amount, 0.0)
    out = grey.copy()
    todo = np.ones(n, dtype=bool)
    for _ in range(12):  # halve the tint until the mix is near-neutral (t = 0 is a grey)
        mix = (1.0 - t[todo, None]) * grey[todo] + t[todo, None] * tint[todo]
        ok = chroma_ab(mix) < NEAR_NEUTRAL_CHROMA
        idx = np.flatnonzero(todo)
        out[idx[ok]] = mix[ok]
        todo[idx[ok]] = False
        if not todo.any():
            break
        t = t * 0.5
    return out


def draw_chromatic(rng: np.random.Generator, n: int, palette: Palette, hue_bins: int = 0) -> np.ndarray:
    """Indices of ``n`` chromatic palette entries.

    ``hue_bins = 0`` (generators 0.2.0-0.4.0): uniform over the entries, one ``rng.integers`` draw.
    Else (0.5.0: :data:`CHROMATIC_HUE_BINS_0_5_0`) evenly over hue: a bin of
    :meth:`Palette.chromatic_hue_bins` uniformly, then an entry of that bin uniformly (one
    ``rng.integers`` and one ``rng.random`` draw of ``n`` each).
    """
    n = int(n)
    if not hue_bins:
        chromatic = palette.chromatic
        return chromatic[rng.integers(0, chromatic.shape[0], size=n)]
    groups = palette.chromatic_hue_bins(int(hue_bins))
    which = rng.integers(0, len(groups), size=n)
    u = rng.random(n)
    out = np.empty(n, dtype=np.int64)
    for b, members in enumerate(groups):
        sel = which == b
        out[sel] = members[np.minimum((u[sel] * members.shape[0]).astype(np.int64), members.shape[0] - 1)]
    return out


def draw_albedos(rng: np.random.Generator, n: int, neutral_share: float, palette: Palette | None = None,
                 lightness_skew: float = NEUTRAL_LIGHTNESS_SKEW, hue_bins: int = 0) -> np.ndarray:
    """``n`` measured surface colours: near-neutral with probability ``neutral_share``, else a
    chromatic palette entry (uniform over the entries, or evenly over hue: :func:`draw_chromatic`).

    Parameters
    ----------
    rng
        The only source of randomness.
    n
        Number of colours (>= 0).
    neutral_share
        Probability in [0, 1] of a near-neutral colour (C*ab < NEAR_NEUTRAL_CHROMA).
    palette
        Default: :func:`load_palette`.
    lightness_skew
        Exponent of the near-neutral colours' lightness draw (:data:`NEUTRAL_LIGHTNESS_SKEW`, 0.2.0;
        1.0: uniform in L*, generator 0.3.0).
    hue_bins
        0: chromatic entries uniformly (generators 0.2.0-0.4.0); else evenly over that many CIELAB
        hue bins (generator 0.5.0: :data:`CHROMATIC_HUE_BINS_0_5_0`), see :func:`draw_chromatic`.

    Returns
    -------
    numpy.ndarray
        ``(n, 3)`` float64 linear albedos, each a palette entry or a convex mix of entries.
    """
    if not 0.0 <= neutral_share <= 1.0:
        raise ValueError(f"neutral_share must be in [0, 1], got {neutral_share!r}")
    palette = load_palette() if palette is None else palette
    n = int(n)
    neutral = rng.random(n) < neutral_share
    out = palette.rgb[draw_chromatic(rng, n, palette, hue_bins)]
    out[neutral] = _near_neutral(rng, int(neutral.sum()), palette, lightness_skew)
    return out


def palette_colours(neutral_share: float, palette: Palette | None = None, lightness_skew: float = NEUTRAL_LIGHTNESS_SKEW,
                    hue_bins: int = 0):
    """A :data:`ccnord_usd.scene.textures.ColourSource` drawing measured colours (:func:`draw_albedos`).

    With a ``min_distance`` it draws ``6 n`` candidates and keeps ``n`` that differ pairwise by that
    much (linear RGB, Euclidean) where possible, as the 0.1.0 source does.
    """

    def source(rng: np.random.Generator, n: int, min_distance: float | None) -> np.ndarray:
        if min_distance is None:
            return draw_albedos(rng, n, neutral_share, palette, lightness_skew, hue_bins)
        return pick_distinct(draw_albedos(rng, 6 * n, neutral_share, palette, lightness_skew, hue_bins), n, min_distance)

    return source


def in_measured_gamut(colours: np.ndarray, measured: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
    """Whether each colour lies in the convex hull of ``measured`` colours and black.

    Parameters
    ----------
    colours
        ``(..., 3)`` linear colours.
    measured
        ``(m, 3)`` linear colours of the measured sets (any gamut; black is added to the hull:
        a measured surface darkened by a factor in [0, 1] is a physical reflectance).
    tolerance
        Largest distance (linear units) outside a hull facet still counted inside (for example
        the 8-bit quantisation of textures).

    Returns
    -------
    numpy.ndarray
        Boolean, shape ``colours.shape[:-1]``; NaN gives False.
    """
    from scipy.spatial import ConvexHull

    pts = np.vstack([np.asarray(measured, dtype=np.float64).reshape(-1, 3), np.zeros((1, 3))])
    hull = ConvexHull(pts)
    eq = hull.equations  # unit outward normals n and offsets d: n . x + d <= 0 inside
    c = np.asarray(colours, dtype=np.float64)
    flat = c.reshape(-1, 3)
    inside = np.ones(flat.shape[0], dtype=bool)
    for start in range(0, flat.shape[0], 65536):
        block = flat[start : start + 65536]
        inside[start : start + 65536] = np.all(block @ eq[:, :3].T + eq[:, 3] <= tolerance, axis=1)
    return inside.reshape(c.shape[:-1])
