"""Textures of generator 0.2.0: measured colours and natural-image statistics.

:data:`NATURAL_TEXTURE_KINDS` are the paper's six kinds of :mod:`ccnord_usd.scene.textures`
(``uniform``, ``gradient``, ``smooth_noise``, ``sharp``, ``motif``, ``pattern``; the same builders,
fed with measured colours instead of arbitrary RGB; 75 % of them get a fine luminance grain, a 1/f
field flat below 8 cycles/tile darkening by 4-15 % at most) and

``fine_noise``        a palette colour modulated in luminance by a Gaussian random field with a
                      1/f amplitude spectrum (power spectrum slope -2, like natural images), darker
                      texels more saturated (lighter ones moved towards the colour's grey);
``luminance_detail``  luminance-dominated variation: a 1/f luminance field times a slowly varying,
                      low-amplitude mix between a palette colour and a less saturated version of it;
``wood``              flat-sawn boards: warped growth rings (earlywood / latewood of two palette
                      colours of wood hue) times fine grain elongated along the board;
``fabric``            woven threads (plain, twill or basket weave) of one or two colours, each
                      thread shaded across its width, with per-thread tone jitter and fuzz;
``stone``             multi-scale (fractal, power slope -2.6 ... -3.2) noise over two or three
                      muted colours of one hue family, with light or dark veins (turbulent sine
                      bands) or speckles;
``paper``             near-white paper: fine fibres (short random segments) and 1/f fuzz, darkening
                      by at most 8 %.

Colours: every texel is a convex mix of palette colours (:mod:`ccnord_usd.scene.reflectances`) times a
luminance factor in [0, 1] (darkening only), so it lies in the convex hull of the measured colours and
black.  Each texture has a *tone*: ``"neutral"`` textures take only near-neutral colours,
``"chromatic"`` ones draw near-neutral colours with probability :data:`CHROMATIC_NEUTRAL_SHARE`.

Every kind is tileable (periodic over the tile; fields are Fourier series, distances and segments wrap
around the tile); ``fabric`` needs a size with a thread width p in {3, 4, 5, 6, 8} dividing it into a
multiple of 4 threads (any multiple of 12 or 16, e.g. 256), ``pattern`` a size with a divisor in 2..16.  Textures are ``(size, size, 3)`` uint8 sRGB, built as an index image into a small
table of linear colours (quantised to at most :data:`LEVELS` luminance levels) so only the table is
encoded.  Randomness: only the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import functools

import numpy as np

from ccnord_usd.scene import reflectances as refl
from ccnord_usd import fixed_order
from ccnord_usd.scene import textures as tex0

__all__ = [
    "NATURAL_TEXTURE_KINDS",
    "TONES",
    "CHROMATIC_NEUTRAL_SHARE",
    "LEVELS",
    "NATURAL_TEXTURE_KINDS_0_4_0",
    "texture_plan",
    "make_natural_texture",
    "gaussian_field",
]

NATURAL_TEXTURE_KINDS: tuple[str, ...] = tex0.TEXTURE_KINDS + (
    "fine_noise",
    "luminance_detail",
    "wood",
    "fabric",
    "stone",
    "paper",
)
#: Generator 0.4.0's kinds: 0.2.0's twelve and ``mosaic`` (fine chips of many colours, :func:`_mosaic`).
NATURAL_TEXTURE_KINDS_0_4_0: tuple[str, ...] = NATURAL_TEXTURE_KINDS + ("mosaic",)
TONES: tuple[str, ...] = ("neutral", "chromatic")

#: Probability that a colour of a ``"chromatic"`` texture is near-neutral (grey grounds, white
#: motifs).
CHROMATIC_NEUTRAL_SHARE = 0.1
#: Luminance levels of the modulated kinds (finer than the 8-bit output).
LEVELS = 256
#: Share of the paper's six kinds that get a fine luminance grain (real paint, plastic and print are
#: never perfectly smooth), and the range of its depth (darkening by at most this fraction).
GRAIN_SHARE = 0.75
GRAIN_AMPLITUDE = (0.04, 0.15)
#: How far the lightest texels of ``fine_noise`` (and of the shaded chromatic kinds: wood, fabric)
#: move towards the grey of their luminance: darker texels are more saturated, as in dyed and painted
#: materials, so a chromatic texture's contrast is not the same in the three channels.
DETAIL_DESATURATION = (0.3, 0.6)
#: Range of the largest move towards the grey in ``luminance_detail``.
LUMINANCE_DETAIL_DESATURATION = (0.3, 0.6)
#: Share of ``"neutral"`` textures among the kinds that take either tone (paper is always neutral,
#: wood always chromatic); with them 43.75 % of a 192-texture pool is neutral (see docs/scenes.md).
NEUTRAL_TEXTURE_SHARE = 0.4

#: Generator 0.3.0: fine chromatic micro-variation of every chromatic texture (see
#: :func:`_with_chroma_jitter`): the largest total weight of the two jitter colours, the range it is
#: drawn from, and the field's flat band (cycles/tile; finer than blotches, coarse enough to survive
#: the renderer's texture filtering at a few texels per pixel).
CHROMA_JITTER_WEIGHT = (0.2, 0.4)
CHROMA_JITTER_LOW_CUT = 4.0
#: Power-spectrum slope of the jitter fields (1/f amplitude, as natural images; a flatter -1 was
#: tried: docs/scene_statistics.md).
CHROMA_JITTER_POWER_SLOPE = -2.0
#: Generator 0.3.0: near-neutral colours uniform in L* (0.2.0: skewed to light greys and whites,
#: reflectances.NEUTRAL_LIGHTNESS_SKEW): fewer near-white surfaces as an image's brightest pixels.
NEUTRAL_LIGHTNESS_SKEW_0_3_0 = 1.0
#: Generator 0.4.0's ``mosaic`` kind: chips per tile side (about 8-21 texels each at 256 px), colours
#: per texture and the darkest shade factor of a chip.
MOSAIC_CHIPS_PER_SIDE = (12, 32)
MOSAIC_COLOURS = (5, 10)
MOSAIC_SHADE_LOW = 0.75

_WOOD_HUE_DEG = (40.0, 90.0)  # CIELAB hue angle of wood colours (orange-brown to yellow-brown)


def texture_plan(index: int, kinds: tuple[str, ...] = NATURAL_TEXTURE_KINDS) -> tuple[str, str]:
    """(kind, tone) of procedural pool texture ``index`` (pure function of the index).

    Kinds cycle through ``kinds`` (:data:`NATURAL_TEXTURE_KINDS`; generator 0.4.0:
    :data:`NATURAL_TEXTURE_KINDS_0_4_0`); ``paper`` is neutral, ``wood`` chromatic, and of every
    five textures of another kind (by ``index // len(kinds)``) two are neutral.
    """
    kind = kinds[index % len(kinds)]
    if kind == "paper":
        return kind, "neutral"
    if kind == "wood":
        return kind, "chromatic"
    return kind, ("neutral" if (index // len(kinds)) % 5 in (0, 2) else "chromatic")


# --------------------------------------------------------------------------------------------
# Fields
# --------------------------------------------------------------------------------------------


def gaussian_field(
    rng: np.random.Generator,
    size: int,
    power_slope: float,
    stretch: tuple[float, float] = (1.0, 1.0),
    low_cut: float = 1.0,
) -> np.ndarray:
    """A periodic Gaussian random field with power spectrum ``|f|^power_slope`` (f in cycles/tile).

    Parameters
    ----------
    rng
        Source of the complex Gaussian Fourier coefficients.
    size
        Side in pixels.
    power_slope
        Exponent of the power spectrum (-2: amplitude 1/f, natural-image statistics; more negative:
        smoother).
    stretch
        Factors on the (x, y) frequency before the power law: ``(4, 1)`` makes features 4x longer
        along x (grain).
    low_cut
        Frequencies below this (cycles/tile) get the power of ``low_cut`` (no DC: mean 0).

    Returns
    -------
    numpy.ndarray
        ``(size, size)`` float64, zero mean, unit standard deviation (a constant field stays 0).
    """
    amplitude = _amplitude(int(size), float(power_slope), (float(stretch[0]), float(stretch[1])), float(low_cut))
    # complex Gaussian coefficients: pairs of standard normals read as (real, imaginary)
    spectrum = rng.standard_normal(2 * amplitude.size).view(np.complex128).reshape(amplitude.shape)
    spectrum *= amplitude
    field = np.fft.irfft2(spectrum, s=(size, size))
    std = float(field.std())
    return field / std if std > 0 else field


@functools.lru_cache(maxsize=64)
def _amplitude(size: int, power_slope: float, stretch: tuple[float, float], low_cut: float) -> np.ndarray:
    """The (read-only) amplitude of :func:`gaussian_field` on the ``rfft2`` grid."""
    ky = np.fft.fftfreq(size, 1.0 / size)[:, None]
    kx = np.arange(size // 2 + 1, dtype=np.float64)[None, :]
    f = np.sqrt((kx * stretch[0]) ** 2 + (ky * stretch[1]) ** 2)
    amplitude = np.maximum(f, low_cut) ** (0.5 * power_slope)
    amplitude[0, 0] = 0.0
    amplitude.setflags(write=False)
    return amplitude


def _unit(field: np.ndarray, spread: float = 2.5) -> np.ndarray:
    """Map a zero-mean unit-variance field linearly onto [0, 1] (``-spread`` sigma -> 0, clipped)."""
    return np.clip((field + spread) / (2.0 * spread), 0.0, 1.0)


def _levels(t: np.ndarray, levels: int) -> np.ndarray:
    return np.rint(np.clip(t, 0.0, 1.0) * (levels - 1)).astype(np.int64)


# --------------------------------------------------------------------------------------------
# Colours
# --------------------------------------------------------------------------------------------


def _grey_of(colour: np.ndarray, palette: refl.Palette) -> np.ndarray:
    """The grey with the luminance of ``colour``: a convex mix of the two neutral entries around it
    (or the darkest neutral darkened), so it stays in the measured hull."""
    greys = palette.neutral
    y = palette.rgb[greys] @ refl.RGB_TO_XYZ[1]
    target = fixed_order.matmul(colour, refl.RGB_TO_XYZ[1])
    if target <= y[0]:
        return palette.rgb[greys[0]] * (target / y[0] if y[0] > 0 else 0.0)
    order = np.argsort(y, kind="stable")
    ys, gs = y[order], greys[order]
    k = int(np.clip(np.searchsorted(ys, target), 1, ys.shape[0] - 1))
    w = float(np.clip((target - ys[k - 1]) / (ys[k] - ys[k - 1]), 0.0, 1.0)) if ys[k] > ys[k - 1] else 0.0
    return (1.0 - w) * palette.rgb[gs[k - 1]] + w * palette.rgb[gs[k]]


def _wood_colours(rng: np.random.Generator, palette: refl.Palette) -> tuple[np.ndarray, np.ndarray]:
    """(earlywood, latewood): a palette colour of wood hue and a darker one of similar hue."""
    lab = palette.lab
    hue = np.degrees(np.arctan2(lab[:, 2], lab[:, 1])) % 360.0
    c = palette.chroma
    wood = (hue >= _WOOD_HUE_DEG[0]) & (hue <= _WOOD_HUE_DEG[1]) & (c >= 8.0) & (c <= 45.0)
    light = np.flatnonzero(wood & (lab[:, 0] >= 45.0) & (lab[:, 0] <= 82.0))
    a = int(light[int(rng.integers(0, light.shape[0]))])
    dark = np.flatnonzero(wood & (lab[:, 0] <= lab[a, 0] - 8.0) & (lab[:, 0] >= lab[a, 0] - 30.0) & (np.abs(hue - hue[a]) < 15.0))
    pick = int(rng.integers(0, max(1, dark.shape[0])))
    if dark.shape[0] == 0:
        return palette.rgb[a], palette.rgb[a] * 0.6
    return palette.rgb[a], palette.rgb[int(dark[pick])]


def _coupled_table(colour: np.ndarray, grey: np.ndarray, k_low: float, desaturation: float, levels: int = LEVELS) -> np.ndarray:
    """``(levels, 3)``: for t in [0, 1], ``k(t) * ((1 - w) colour + w grey)`` with k from ``k_low`` to
    1 and w = ``desaturation * t`` (lighter texels slightly less saturated).  ``grey`` has the
    luminance of ``colour``, so the luminance is exactly ``k(t) Y(colour)``: the chromaticity varies
    with the luminance but far less (a grey colour gives a pure luminance ramp)."""
    t = np.linspace(0.0, 1.0, levels)[:, None]
    w = desaturation * t
    return (k_low + (1.0 - k_low) * t) * ((1.0 - w) * colour[None, :] + w * grey[None, :])


def _luminance_table(colours: np.ndarray, k_low: float, levels: int = LEVELS) -> np.ndarray:
    """``(len(colours) * levels, 3)``: each colour times ``k`` for ``levels`` steps of k in [k_low, 1]."""
    k = np.linspace(k_low, 1.0, levels)
    return (colours[:, None, :] * k[None, :, None]).reshape(-1, 3)


def _coupled_tables(colours: np.ndarray, palette: refl.Palette, k_low: float, desaturation: float, levels: int = LEVELS) -> np.ndarray:
    """``(len(colours) * levels, 3)``: :func:`_coupled_table` of each colour (its grey from
    :func:`_grey_of`): shading that darkens a chromatic colour also saturates it (a grey colour
    gives a pure luminance ramp)."""
    return np.concatenate([_coupled_table(c, _grey_of(c, palette), k_low, desaturation, levels) for c in colours])


# --------------------------------------------------------------------------------------------
# Kinds
# --------------------------------------------------------------------------------------------


def _fine_noise(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    colour = source(rng, 1, None)[0]
    k_low = float(rng.uniform(0.35, 0.75))
    desaturation = float(rng.uniform(*DETAIL_DESATURATION))
    t = _unit(gaussian_field(rng, size, -2.0))
    return tex0._paint(_levels(t, LEVELS), _coupled_table(colour, _grey_of(colour, palette), k_low, desaturation))


def _luminance_detail(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    base = source(rng, 1, None)[0]
    # the chroma detail: towards the grey of the same luminance by up to `amount` (lower chroma)
    other = _grey_of(base, palette)
    amount = float(rng.uniform(*LUMINANCE_DETAIL_DESATURATION))
    k_low = float(rng.uniform(0.25, 0.55))
    lum = _unit(gaussian_field(rng, size, -2.0))
    mix = _unit(gaussian_field(rng, size, -3.5, low_cut=2.0))
    mix_levels, lum_levels = 16, 128
    # w: half from the slow field, half from the fine luminance field (fine chroma detail that follows
    # the luminance, so the variation is not a pure scaling of one colour)
    m = np.linspace(0.0, 1.0, mix_levels)[:, None, None]
    lum_t = np.linspace(0.0, 1.0, lum_levels)[None, :, None]
    w = amount * (0.5 * m + 0.5 * lum_t)
    k = k_low + (1.0 - k_low) * lum_t
    table = (k * ((1.0 - w) * base + w * other)).reshape(-1, 3)
    return tex0._paint(_levels(mix, mix_levels) * lum_levels + _levels(lum, lum_levels), table)


def _wood(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    rings = int(rng.integers(3, 13))  # rings across the tile (integer: periodic in y)
    warp_amp = float(rng.uniform(0.3, 1.5))  # in rings
    if tone == "neutral":  # weathered, limed or painted wood: a near-neutral colour, darker latewood
        early = source(rng, 1, None)[0]
        late = early * float(rng.uniform(0.55, 0.8))
    else:
        early, late = _wood_colours(rng, palette)
    sharpness = float(rng.uniform(2.0, 6.0))
    grain_amp = float(rng.uniform(0.08, 0.22))
    warp = gaussian_field(rng, size, -4.0, stretch=(0.35, 1.0), low_cut=1.0)
    y = (np.arange(size, dtype=np.float64)[:, None] + 0.5) / size
    u = y * rings + warp_amp * warp
    r = u - np.floor(u)  # position within a ring
    late_w = r**sharpness  # latewood towards the end of each ring
    grain = _unit(gaussian_field(rng, size, -2.0, stretch=(6.0, 1.0)))
    ring_levels, grain_levels = 32, 32
    mix = np.linspace(0.0, 1.0, ring_levels)[:, None]
    colours = early[None, :] * (1.0 - mix) + late[None, :] * mix
    table = _coupled_tables(colours, palette, 1.0 - grain_amp, float(rng.uniform(*DETAIL_DESATURATION)), grain_levels)
    return tex0._paint(_levels(late_w, ring_levels) * grain_levels + _levels(grain, grain_levels), table)


def _fabric(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    # thread width p: whole threads per tile, a multiple of 4 of them (the weaves repeat over 2 or 4
    # threads), so the tile is periodic; a size without such a p (not a multiple of 12, 16, 20 or 24
    # in range) gets threads 2 px wide and one seam
    periods = [p for p in (3, 4, 5, 6, 8) if size % p == 0 and (size // p) % 4 == 0]
    p = periods[int(rng.integers(0, len(periods)))] if periods else 2
    n = -(-size // p)  # threads per tile (rounded up)
    weave = ("plain", "twill", "basket")[int(rng.integers(0, 3))]
    colours = source(rng, 2, 0.1)
    if rng.random() < 0.5:
        colours = colours[:1].repeat(2, axis=0)  # one colour (plain-dyed)
    jitter = rng.uniform(0.0, 0.12, size=(2, n))  # per-thread tone: [0] warps, [1] wefts
    fuzz = _unit(gaussian_field(rng, size, -2.0))
    idx = np.arange(size)
    thread = idx // p
    across = ((idx % p) + 0.5) / p  # position across a thread, (0, 1)
    r, c = thread[:, None], thread[None, :]
    if weave == "plain":
        warp_up = (r + c) % 2 == 0
    elif weave == "twill":
        warp_up = (c - r) % 4 < 2
    else:
        warp_up = (r // 2 + c // 2) % 2 == 0
    profile = 0.55 + 0.45 * np.sin(np.pi * across)  # shading across the thread, 1 at its middle
    shade_warp = profile[None, :] * (1.0 - jitter[0][c])  # warps run along y: shaded across x
    shade_weft = profile[:, None] * (1.0 - jitter[1][r])
    shade = np.where(warp_up, shade_warp, shade_weft) * (0.9 + 0.1 * fuzz)
    k_low = 0.55 * 0.88 * 0.9
    levels = 128
    t = (shade - k_low) / (1.0 - k_low)
    table = _coupled_tables(colours, palette, k_low, float(rng.uniform(*DETAIL_DESATURATION)), levels)
    return tex0._paint(np.where(warp_up, 0, levels) + _levels(t, levels), table)


def _stone(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    slope = float(rng.uniform(-3.2, -2.6))
    # one hue family: a palette colour, half-way (30-70 %) to its grey (stones are muted), a darker
    # grey of its luminance and, for three colours, the mix of the two
    base = source(rng, 1, None)[0]
    grey = _grey_of(base, palette)
    base = base + float(rng.uniform(0.3, 0.7)) * (grey - base)
    dark = grey * float(rng.uniform(0.45, 0.9))
    colours = np.stack([base, dark, 0.5 * (base + dark)])[: int(rng.integers(2, 4))]
    if rng.random() < 0.5:  # light veins (marble): a light neutral entry
        light = palette.neutral[palette.lab[palette.neutral, 0] >= 80.0]
        vein_colour = palette.rgb[light[int(rng.integers(0, light.shape[0]))]]
    else:
        vein_colour = dark * float(rng.uniform(0.35, 0.7))
    style = "veins" if rng.random() < 0.5 else "speckles"
    body = _unit(gaussian_field(rng, size, slope))
    ramp_levels, vein_levels = 64, 16
    ramp = tex0._mix_table(colours, ramp_levels)
    mix = np.linspace(0.0, 1.0, vein_levels)[:, None, None]
    table = (ramp[None, :, :] * (1.0 - mix) + vein_colour[None, None, :] * mix).reshape(-1, 3)
    if style == "veins":
        while True:
            kx, ky = (int(v) for v in rng.integers(-3, 4, size=2))
            if kx or ky:
                break
        turbulence = gaussian_field(rng, size, -3.0)
        width = float(rng.uniform(0.04, 0.15))
        ii = np.arange(size)[:, None]
        jj = np.arange(size)[None, :]
        phase = 2.0 * np.pi * (kx * jj + ky * ii) / size + float(rng.uniform(1.0, 3.0)) * turbulence
        vein = np.clip(1.0 - np.abs(np.sin(phase)) / width, 0.0, 1.0)
    else:
        density = float(rng.uniform(0.01, 0.06))
        vein = (rng.random((size, size)) < density).astype(np.float64)
    return tex0._paint(_levels(vein, vein_levels) * ramp_levels + _levels(body, ramp_levels), table)


def _paper(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    greys = palette.neutral
    white = greys[palette.lab[greys, 0] >= 85.0]
    base = palette.rgb[white[int(rng.integers(0, white.shape[0]))]]
    # tint it slightly towards a light low-chroma entry (cream, bluish white), staying near-neutral
    tints = palette.tints[palette.lab[palette.tints, 0] >= 85.0]
    if tints.shape[0]:
        tint = palette.rgb[tints[int(rng.integers(0, tints.shape[0]))]]
        t = float(rng.uniform(0.0, 0.5))
        mixed = (1.0 - t) * base + t * tint
        if refl.chroma_ab(mixed) < refl.NEAR_NEUTRAL_CHROMA:
            base = mixed
    count = int(size * size / 40)
    length = rng.integers(4, 16, size=count)
    steps = int(length.max())
    start = rng.random((count, 2)) * size
    angle = rng.random(count) * np.pi
    weight = rng.uniform(0.3, 1.0, size=count)
    s = np.arange(steps, dtype=np.float64)[None, :]
    keep = s < length[:, None]
    ys = np.floor(start[:, 0:1] + s * np.sin(angle)[:, None]).astype(np.int64) % size
    xs = np.floor(start[:, 1:2] + s * np.cos(angle)[:, None]).astype(np.int64) % size
    fibres = np.bincount((ys * size + xs)[keep], weights=np.broadcast_to(weight[:, None], keep.shape)[keep], minlength=size * size)
    fibres = np.minimum(fibres.reshape(size, size), 2.0) / 2.0
    fuzz = _unit(gaussian_field(rng, size, -2.0))
    darkening = 0.05 * fibres + 0.03 * (1.0 - fuzz)  # at most 8 %
    k_low = 0.92
    return tex0._paint(_levels((1.0 - darkening - k_low) / (1.0 - k_low), LEVELS), _luminance_table(base[None, :], k_low))


def _mosaic(
    rng: np.random.Generator, size: int, source: tex0.ColourSource, palette: refl.Palette, tone: str
) -> np.ndarray:
    """Fine chips of many colours (generator 0.4.0): terrazzo, mosaic tiles, granite, confetti prints.

    A Voronoi tessellation of the torus with one seed jittered inside each cell of a ``g x g`` grid
    (``g`` in :data:`MOSAIC_CHIPS_PER_SIDE`: chips of about ``size / g`` texels, 8-21 at 256 px); each
    chip takes one of ``n`` colours of ``source`` (``n`` in :data:`MOSAIC_COLOURS`, pairwise apart by at
    least 0.1 where possible) times a shade factor in [:data:`MOSAIC_SHADE_LOW`, 1] in 8 steps (chips
    lie at slightly different depths and angles).  Colour edges between varied hues at a fine scale,
    as in the paper's photographed textures; every texel is a palette colour times a factor <= 1.
    Tileable: the seeds repeat with the tile.
    """
    g = int(rng.integers(MOSAIC_CHIPS_PER_SIDE[0], MOSAIC_CHIPS_PER_SIDE[1] + 1))
    n = int(rng.integers(MOSAIC_COLOURS[0], MOSAIC_COLOURS[1] + 1))
    colours = source(rng, n, 0.1)
    jitter = rng.random((g, g, 2))
    chip_colour = rng.integers(0, colours.shape[0], size=(g, g))
    shade_levels = 8
    chip_shade = rng.integers(0, shade_levels, size=(g, g))
    coords = (np.arange(size, dtype=np.float64) + 0.5) * (g / size)  # texel centres in cell units
    cell = np.floor(coords).astype(np.int64)
    best = np.full((size, size), np.inf)
    chip_i = np.zeros((size, size), dtype=np.int64)
    chip_j = np.zeros((size, size), dtype=np.int64)
    for di in (-1, 0, 1):
        ni = (cell + di) % g  # (size,) neighbour cell row (wrapped)
        for dj in (-1, 0, 1):
            nj = (cell + dj) % g
            sy = (cell + di)[:, None] + jitter[ni[:, None], nj[None, :], 0]  # seed in unwrapped cell units
            sx = (cell + dj)[None, :] + jitter[ni[:, None], nj[None, :], 1]
            d = (coords[:, None] - sy) ** 2 + (coords[None, :] - sx) ** 2
            closer = d < best  # ties keep the earlier neighbour: deterministic
            best[closer] = d[closer]
            chip_i[closer] = np.broadcast_to(ni[:, None], (size, size))[closer]
            chip_j[closer] = np.broadcast_to(nj[None, :], (size, size))[closer]
    k = np.linspace(MOSAIC_SHADE_LOW, 1.0, shade_levels)
    table = (colours[:, None, :] * k[None, :, None]).reshape(-1, 3)
    index = chip_colour[chip_i, chip_j] * shade_levels + chip_shade[chip_i, chip_j]
    return tex0._paint(index, table)


def _with_grain(rng: np.random.Generator, image: np.ndarray) -> np.ndarray:
    """``image`` (uint8 sRGB) with a fine grain: each linear value x becomes ``k x + (1 - k) g``, k in
    [1 - a, 1] (a in :data:`GRAIN_AMPLITUDE`) following a 1/f field whose spectrum is flat below 8
    cycles/tile (grain, not blotches), g a dark grey (a quarter of the texture's mean luminance): a
    thin layer of grime of varying thickness, darkening and slightly desaturating.  A convex mix of
    the texel and a grey, in 32 levels, applied through a (32, 256) lookup table of the 8-bit values
    (per channel, so exact for every texel)."""
    size = image.shape[0]
    amplitude = float(rng.uniform(*GRAIN_AMPLITUDE))
    levels = 32
    grain = _levels(_unit(gaussian_field(rng, size, -2.0, low_cut=8.0)), levels)
    decode = tex0.srgb_decode(np.arange(256) / 255.0)
    mean_y = float(np.mean(decode[image[::4, ::4]] @ refl.RGB_TO_XYZ[1]))
    g = 0.25 * mean_y  # an exact grey (equal channels): inside the palette's hull with black
    k = (1.0 - amplitude + amplitude * np.linspace(0.0, 1.0, levels))[:, None]
    lut = tex0._to_u8(k * decode[None, :] + (1.0 - k) * g).reshape(-1)
    index = (grain.astype(np.uint16) << 8)[:, :, None] | image  # uint16: level * 256 + value
    return np.take(lut, index)


def _with_chroma_jitter(rng: np.random.Generator, image: np.ndarray, palette: refl.Palette, hue_bins: int = 0) -> np.ndarray:
    """``image`` (uint8 sRGB) with fine chromatic micro-variation (generator 0.3.0).

    Two chromatic palette entries ``j1, j2`` are drawn (uniformly over the entries; with ``hue_bins``,
    generator 0.5.0, evenly over hue: :func:`ccnord_usd.scene.reflectances.draw_chromatic`); each texel's linear value ``x`` becomes
    ``(1 - w1 - w2) x + w1 s1 j1 + w2 s2 j2`` with ``s_i = min(1, Y(x) / Y(j_i))`` (the jitter colour
    darkened to the texel's luminance where it is lighter: the luminance never rises, and drops
    where a jitter colour is darker than the texel, by 10 % or so on average) and
    weights ``w_i = a clip(f_i, 0, 2) / 2`` (in [0, a]) of two independent unit-variance fields
    ``f_i`` (power slope :data:`CHROMA_JITTER_POWER_SLOPE`) flat below :data:`CHROMA_JITTER_LOW_CUT` cycles/tile, ``a`` in
    :data:`CHROMA_JITTER_WEIGHT`.  A convex mix of the texel and palette colours times factors in
    [0, 1]: it stays in the measured hull with black.  Real paint, dye and print vary a little in
    hue from place to place; a chromatic surface whose shading or texture is a pure scaling of one
    colour looks grey to grey-pixel methods (docs/scenes.md), and its fine edges all point along
    its own colour.  A black texel stays black (``s_i = 0``).
    """
    size = image.shape[0]
    a = float(rng.uniform(*CHROMA_JITTER_WEIGHT))
    picks = palette.rgb[refl.draw_chromatic(rng, 2, palette, hue_bins)]  # (2, 3)
    w = np.stack([0.5 * a * np.clip(gaussian_field(rng, size, CHROMA_JITTER_POWER_SLOPE, low_cut=CHROMA_JITTER_LOW_CUT), 0.0, 2.0)
                  for _ in range(2)])  # (2, size, size), each in [0, a]: w1 + w2 <= 2 a < 1
    x = tex0.srgb_decode(image / 255.0)
    y = x @ refl.RGB_TO_XYZ[1]
    yj = picks @ refl.RGB_TO_XYZ[1]
    out = (1.0 - w[0] - w[1])[..., None] * x
    for i in range(2):
        scale = np.minimum(1.0, y / yj[i]) if yj[i] > 0.0 else np.zeros_like(y)
        out += (w[i] * scale)[..., None] * picks[i]
    return tex0._to_u8(out)


_NATURAL_BUILDERS = {
    "fine_noise": _fine_noise,
    "luminance_detail": _luminance_detail,
    "wood": _wood,
    "fabric": _fabric,
    "stone": _stone,
    "paper": _paper,
    "mosaic": _mosaic,
}


def make_natural_texture(
    kind: str, rng: np.random.Generator, size: int = 256, tone: str = "chromatic", palette: refl.Palette | None = None,
    *, chroma_jitter: bool = False, neutral_lightness_skew: float = refl.NEUTRAL_LIGHTNESS_SKEW, hue_bins: int = 0,
) -> np.ndarray:
    """A generator-0.2.0 texture of ``kind`` and ``tone``.

    Parameters
    ----------
    kind
        One of :data:`NATURAL_TEXTURE_KINDS_0_4_0` (``mosaic``: generator 0.4.0 pools only).
    rng
        The only source of randomness; the same generator state gives identical pixels.
    size
        Side in pixels (>= 8).
    tone
        ``"neutral"`` (only near-neutral colours) or ``"chromatic"`` (near-neutral colours with
        probability :data:`CHROMATIC_NEUTRAL_SHARE`); ``paper`` is always near-white, chromatic
        ``wood`` takes palette colours of wood hue.
    palette
        Default: :func:`ccnord_usd.scene.reflectances.load_palette`.
    chroma_jitter
        Generator 0.3.0: a chromatic texture (not ``paper``) gets fine chromatic micro-variation
        (:func:`_with_chroma_jitter`), drawn from ``rng`` after the texture itself (so the base
        texture is 0.2.0's); neutral textures are unchanged.
    neutral_lightness_skew
        Exponent of the near-neutral colours' lightness draw
        (:func:`ccnord_usd.scene.reflectances.draw_albedos`; 0.3.0: :data:`NEUTRAL_LIGHTNESS_SKEW_0_3_0`).
    hue_bins
        How chromatic colours (the texture's and the jitter's) are drawn: 0 uniformly over the
        palette's chromatic entries (generators 0.2.0-0.4.0), else evenly over that many CIELAB hue
        bins (generator 0.5.0: :data:`ccnord_usd.scene.reflectances.CHROMATIC_HUE_BINS_0_5_0`).

    Returns
    -------
    numpy.ndarray
        ``(size, size, 3)`` uint8 sRGB; every texel a convex mix of palette colours times a factor in
        [0, 1].

    Raises
    ------
    ValueError
        For an unknown kind or tone, or a size below 8.
    """
    if kind not in NATURAL_TEXTURE_KINDS_0_4_0:
        raise ValueError(f"unknown texture kind {kind!r}; expected one of {', '.join(NATURAL_TEXTURE_KINDS_0_4_0)}")
    if tone not in TONES:
        raise ValueError(f"unknown texture tone {tone!r}; expected one of {', '.join(TONES)}")
    if int(size) != size or size < 8:
        raise ValueError(f"texture size must be an integer >= 8, got {size!r}")
    palette = refl.load_palette() if palette is None else palette
    source = refl.palette_colours(1.0 if tone == "neutral" else CHROMATIC_NEUTRAL_SHARE, palette, neutral_lightness_skew, hue_bins)
    if kind in tex0.TEXTURE_KINDS:
        image = tex0.make_texture(kind, rng, int(size), colours=source)
        if rng.random() < GRAIN_SHARE:
            image = _with_grain(rng, image)
    else:
        image = _NATURAL_BUILDERS[kind](rng, int(size), source, palette, tone)
    if chroma_jitter and tone == "chromatic" and kind != "paper":
        image = _with_chroma_jitter(rng, image, palette, hue_bins)
    return np.ascontiguousarray(image, dtype=np.uint8)
