"""Procedural textures of the kinds the CC-NORD paper names (section II).

"Textures with uniform and non-uniform color distribution, sharp color changes, and different
motifs and patterns": :data:`TEXTURE_KINDS` are

``uniform``       one colour;
``gradient``      a smooth ramp between two or three colours: a cosine wave along an integer wave
                  vector, or (30 %) radial around a random centre (distance on the torus);
``smooth_noise``  Gaussian-filtered white noise (FFT, periodic) mapped onto two or three colours;
``sharp``         piecewise-constant regions with hard edges: Voronoi cells or random rectangles;
``motif``         repeated shapes (dots, rings, stars, diamonds, squares, crosses) on a ground;
``pattern``       checker, stripes or plaid with an exact pixel period.

Every texture is square, ``(size, size, 3)`` uint8, sRGB-encoded, and tileable (each kind is
periodic over the tile; ``pattern`` also within it).  Colours are drawn as *linear* albedos in
``[ALBEDO_MIN, ALBEDO_MAX] = [0.03, 0.9]`` per channel, mixed in linear space (a convex mix
stays in that range), and encoded with the exact IEC 61966-2-1 formula, rounded to nearest.
To stay fast and exact, textures are built as an index image into a small table of linear
colours (smooth kinds quantise their mix parameter to :data:`MIX_LEVELS` steps) and only the
table is encoded.

Randomness: only the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import io
from collections.abc import Callable

import numpy as np
from PIL import Image

__all__ = [
    "TEXTURE_KINDS",
    "ALBEDO_MIN",
    "ALBEDO_MAX",
    "MIX_LEVELS",
    "make_texture",
    "ColourSource",
    "legacy_colours",
    "pick_distinct",
    "srgb_encode",
    "srgb_decode",
    "encode_png",
    "PNG_COMPRESS_LEVEL",
]

TEXTURE_KINDS: tuple[str, ...] = ("uniform", "gradient", "smooth_noise", "sharp", "motif", "pattern")

#: Range of every linear albedo channel a procedural texture uses.
ALBEDO_MIN = 0.03
ALBEDO_MAX = 0.9
#: Steps of the mix parameter of the smooth kinds (finer than the 8-bit output).
MIX_LEVELS = 1024
#: zlib level of :func:`encode_png` (fixed so equal pixels give equal bytes).
PNG_COMPRESS_LEVEL = 6


# --------------------------------------------------------------------------------------------
# sRGB transfer function (IEC 61966-2-1:1999)
# --------------------------------------------------------------------------------------------


def _checked(values: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(values, dtype=np.float64)
    if np.isnan(x).any():
        raise ValueError(f"{name}: input contains NaN")
    return np.clip(x, 0.0, 1.0)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear values to sRGB-encoded values (IEC 61966-2-1 piecewise formula).

    ``12.92 * x`` for ``x <= 0.0031308``, else ``1.055 * x**(1/2.4) - 0.055``.

    Parameters
    ----------
    linear
        Any shape; converted to float64.  Values below 0 (including -inf) are clipped to 0,
        values above 1 (including +inf) to 1: the result is always in ``[0, 1]``.

    Returns
    -------
    numpy.ndarray
        float64, same shape.

    Raises
    ------
    ValueError
        If the input contains NaN.

    References
    ----------
    IEC 61966-2-1:1999, Multimedia systems and equipment - Colour measurement and management -
    Part 2-1: Default RGB colour space - sRGB.
    """
    x = _checked(linear, "srgb_encode")
    out = np.empty_like(x)
    low = x <= 0.0031308
    out[low] = 12.92 * x[low]
    out[~low] = 1.055 * np.power(x[~low], 1.0 / 2.4) - 0.055
    return out


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    """sRGB-encoded values to linear values (inverse of :func:`srgb_encode`).

    ``x / 12.92`` for ``x <= 0.04045``, else ``((x + 0.055) / 1.055)**2.4``.  Input outside
    ``[0, 1]`` is clipped first (so the result is in ``[0, 1]``); NaN raises ``ValueError``.
    To decode 8-bit values pass ``u8 / 255``.
    """
    x = _checked(encoded, "srgb_decode")
    out = np.empty_like(x)
    low = x <= 0.04045
    out[low] = x[low] / 12.92
    out[~low] = np.power((x[~low] + 0.055) / 1.055, 2.4)
    return out


def _to_u8(linear: np.ndarray) -> np.ndarray:
    return np.rint(srgb_encode(linear) * 255.0).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# Colours
# --------------------------------------------------------------------------------------------


def _random_albedos(rng: np.random.Generator, n: int) -> np.ndarray:
    """``(n, 3)`` linear albedos in [ALBEDO_MIN, ALBEDO_MAX] from hue, saturation and value."""
    hue = rng.random(n)
    sat = rng.random(n) ** 0.8
    val = 0.15 + 0.85 * rng.random(n)
    k = (np.array([5.0, 3.0, 1.0])[None, :] + 6.0 * hue[:, None]) % 6.0
    pure = 1.0 - np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)  # HSV hue wheel, max channel 1
    rgb = val[:, None] * ((1.0 - sat[:, None]) + sat[:, None] * pure)
    return ALBEDO_MIN + (ALBEDO_MAX - ALBEDO_MIN) * rgb


def _distinct_albedos(rng: np.random.Generator, n: int, min_distance: float = 0.12) -> np.ndarray:
    """``n`` albedos, greedily picked from candidates so each pair differs by ``min_distance``
    (Euclidean, linear) where the candidates allow it."""
    return pick_distinct(_random_albedos(rng, 6 * n), n, min_distance)


def pick_distinct(candidates: np.ndarray, n: int, min_distance: float) -> np.ndarray:
    """``n`` rows of ``candidates`` (``(m, 3)``, m >= n), greedily picked in order so each pair differs
    by ``min_distance`` (Euclidean) where the candidates allow it; then filled with the remaining
    candidates in order."""
    chosen = [0]
    for i in range(1, candidates.shape[0]):
        if len(chosen) == n:
            break
        d = np.linalg.norm(candidates[chosen] - candidates[i], axis=1)
        if np.all(d >= min_distance):
            chosen.append(i)
    for i in range(candidates.shape[0]):  # fall back: fill with the remaining candidates in order
        if len(chosen) == n:
            break
        if i not in chosen:
            chosen.append(i)
    return candidates[np.array(chosen)]


#: A colour source: ``(rng, n, min_distance) -> (n, 3)`` linear albedos.  ``min_distance=None`` asks
#: for ``n`` independent draws; a number asks for colours that differ pairwise by that much (linear
#: RGB, Euclidean) where possible.  The procedural kinds take their colours only from a source.
ColourSource = Callable[[np.random.Generator, int, "float | None"], np.ndarray]


def legacy_colours(rng: np.random.Generator, n: int, min_distance: float | None) -> np.ndarray:
    """The colour source of generator 0.1.0: arbitrary RGB albedos in [ALBEDO_MIN, ALBEDO_MAX]."""
    return _random_albedos(rng, n) if min_distance is None else _distinct_albedos(rng, n, min_distance)


def _mix_table(colours: np.ndarray, levels: int) -> np.ndarray:
    """``(levels, 3)`` piecewise-linear ramp through ``colours`` (linear space)."""
    t = np.linspace(0.0, 1.0, levels) * (colours.shape[0] - 1)
    i = np.minimum(t.astype(np.int64), colours.shape[0] - 2)
    f = (t - i)[:, None]
    return colours[i] * (1.0 - f) + colours[i + 1] * f


def _paint(index: np.ndarray, table_linear: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8: the sRGB encoding of ``table_linear[index]``.

    The table rows are packed into 32-bit words so the gather is one 1-D ``take``.
    """
    table = _to_u8(table_linear)
    packed = np.zeros((table.shape[0], 4), dtype=np.uint8)
    packed[:, :3] = table
    words = packed.view(np.uint32).reshape(-1)
    gathered = np.take(words, index.astype(np.intp, copy=False))
    return np.ascontiguousarray(gathered.view(np.uint8).reshape(index.shape + (4,))[..., :3])


# --------------------------------------------------------------------------------------------
# Kinds
# --------------------------------------------------------------------------------------------


def _uniform(rng: np.random.Generator, size: int, source: ColourSource = legacy_colours) -> np.ndarray:
    return _paint(np.zeros((size, size), dtype=np.int64), source(rng, 1, None))


def _gradient(rng: np.random.Generator, size: int, source: ColourSource = legacy_colours) -> np.ndarray:
    colours = source(rng, int(rng.integers(2, 4)), 0.2)
    table = _mix_table(colours, MIX_LEVELS)
    ii = np.arange(size)[:, None]
    jj = np.arange(size)[None, :]
    if rng.random() < 0.3:  # radial: distance on the torus from a random centre
        cy, cx = rng.random(2) * size
        dy = np.abs(ii + 0.5 - cy)
        dx = np.abs(jj + 0.5 - cx)
        dy = np.minimum(dy, size - dy)
        dx = np.minimum(dx, size - dx)
        t = np.sqrt(dx * dx + dy * dy) / (size / np.sqrt(2.0))
        return _paint(np.rint(np.clip(t, 0.0, 1.0) * (MIX_LEVELS - 1)).astype(np.int64), table)
    # a cosine wave along an integer wave vector: the value depends only on
    # m = (kx*j + ky*i) mod size, so a table of `size` entries is painted
    while True:
        kx, ky = (int(v) for v in rng.integers(-2, 3, size=2))
        if kx or ky:
            break
    phase = rng.random() * 2.0 * np.pi
    m = np.arange(size)
    t = 0.5 - 0.5 * np.cos(2.0 * np.pi * m / size + phase)
    levels = np.rint(t * (MIX_LEVELS - 1)).astype(np.int64)
    return _paint((kx * jj + ky * ii) % size, table[levels])


def _smooth_noise(rng: np.random.Generator, size: int, source: ColourSource = legacy_colours) -> np.ndarray:
    sigma_px = size * (0.02 + 0.08 * rng.random())  # feature size 2-10 % of the tile
    # Gaussian-filtered white noise, drawn directly as its (periodic) Fourier series: complex
    # Gaussian coefficients times the Gaussian's transfer function, only where that exceeds 1e-6
    band = min(size // 2, int(np.ceil(size * np.sqrt(np.log(1e6) / 2.0) / (np.pi * sigma_px))))
    ky = np.concatenate([np.arange(0, band + 1), np.arange(-band, 0)]) if band < size // 2 else np.fft.fftfreq(size, 1.0 / size).astype(np.int64)
    kx = np.arange(0, band + 1)
    coeff = rng.standard_normal((2, ky.shape[0], kx.shape[0]))
    f2 = (ky[:, None] ** 2 + kx[None, :] ** 2) / float(size * size)
    gain = np.exp(-2.0 * (np.pi * sigma_px) ** 2 * f2)
    spectrum = np.zeros((size, size // 2 + 1), dtype=np.complex128)
    spectrum[ky[:, None] % size, kx[None, :]] = (coeff[0] + 1j * coeff[1]) * gain
    field = np.fft.irfft2(spectrum, s=(size, size))
    lo, hi = float(field.min()), float(field.max())
    t = (field - lo) / (hi - lo) if hi > lo else np.zeros_like(field)
    index = np.rint(t * (MIX_LEVELS - 1)).astype(np.int64)
    colours = source(rng, int(rng.integers(2, 4)), 0.2)
    return _paint(index, _mix_table(colours, MIX_LEVELS))


def _sharp(rng: np.random.Generator, size: int, source: ColourSource = legacy_colours) -> np.ndarray:
    if rng.random() < 0.5:  # Voronoi cells on the torus
        cells = int(rng.integers(6, 25))
        seeds = rng.random((cells, 2)) * size
        colours = source(rng, int(rng.integers(3, 7)), 0.15)
        cell_colour = rng.integers(0, colours.shape[0], size=cells)
        coord = np.arange(size, dtype=np.float32) + np.float32(0.5)
        dx = np.abs(coord[None, :] - seeds[:, 0:1].astype(np.float32))
        dy = np.abs(coord[None, :] - seeds[:, 1:2].astype(np.float32))
        dx = np.minimum(dx, size - dx) ** 2
        dy = np.minimum(dy, size - dy) ** 2
        # nearest seed, one cell at a time (cache-friendly; ties go to the lower cell index)
        best = dy[0][:, None] + dx[0][None, :]
        nearest = np.zeros((size, size), dtype=np.int64)
        dist = np.empty_like(best)
        closer = np.empty(best.shape, dtype=bool)
        for c in range(1, cells):
            np.add(dy[c][:, None], dx[c][None, :], out=dist)
            np.less(dist, best, out=closer)
            np.copyto(best, dist, where=closer)
            nearest[closer] = c
        return _paint(cell_colour[nearest], colours)
    # random rectangles (wrapping around the tile) over a ground colour
    count = int(rng.integers(5, 20))
    colours = source(rng, int(rng.integers(3, 7)), 0.15)
    index = np.zeros((size, size), dtype=np.int64)
    for _ in range(count):
        y0, x0 = (int(v) for v in rng.integers(0, size, size=2))
        h, w = (int(v) for v in rng.integers(max(1, size // 16), max(2, size // 2), size=2))
        rows = (y0 + np.arange(h)) % size
        cols = (x0 + np.arange(w)) % size
        index[np.ix_(rows, cols)] = int(rng.integers(1, colours.shape[0]))
    return _paint(index, colours)


_MOTIFS = ("dot", "ring", "star", "diamond", "square", "cross")


def _motif(rng: np.random.Generator, size: int, source: ColourSource = legacy_colours) -> np.ndarray:
    n = int(rng.integers(2, 9))  # cells per side
    shape = _MOTIFS[int(rng.integers(0, len(_MOTIFS)))]
    stagger = n % 2 == 0 and rng.random() < 0.5
    radius = 0.2 + 0.22 * rng.random()  # in cell units
    colours = source(rng, 1 + int(rng.integers(1, 3)), 0.2)  # ground + 1-2 motif colours
    # cell-local coordinates in [-0.5, 0.5): per row (y) and per column for even / odd rows (x)
    k = np.arange(size)
    row = (k * n) // size
    y = (((k * n) % size + 0.5) / size - 0.5).astype(np.float32)[:, None]
    half = size // (2 * n) if stagger and size % (2 * n) == 0 else 0
    odd = (row % 2 == 1)[:, None]
    col_even, col_odd = (k * n) // size, (((k + half) % size) * n) // size
    x_even = (((k * n) % size + 0.5) / size - 0.5).astype(np.float32)
    x_odd = (((((k + half) % size) * n) % size + 0.5) / size - 0.5).astype(np.float32)
    x = np.where(odd, x_odd[None, :], x_even[None, :])
    col = np.where(odd, col_odd[None, :], col_even[None, :])
    row = row[:, None]
    r2 = x * x + y * y
    rad = np.float32(radius)
    if shape == "dot":
        inside = r2 <= rad * rad
    elif shape == "ring":
        inside = (r2 <= rad * rad) & (r2 >= np.float32(0.36) * rad * rad)
    elif shape == "star":
        points = 5
        theta = np.arctan2(y, x) + np.float32(0.5 * np.pi)
        tri = np.abs(((theta * np.float32(points / (2.0 * np.pi))) % np.float32(1.0)) * 2 - 1)  # 1 at the points
        inside = np.sqrt(r2) <= rad * (np.float32(0.45) + np.float32(0.55) * tri)
    elif shape == "diamond":
        inside = np.abs(x) + np.abs(y) <= rad * np.float32(1.2)
    elif shape == "square":
        inside = np.maximum(np.abs(x), np.abs(y)) <= rad * np.float32(0.85)
    else:  # cross
        arm = np.float32(0.3) * rad
        ax, ay = np.abs(x), np.abs(y)
        inside = ((ax <= arm) & (ay <= rad)) | ((ay <= arm) & (ax <= rad))
    if colours.shape[0] == 3:
        motif_index = 1 + (row + col) % 2  # alternate the two motif colours
    else:
        motif_index = np.ones((size, size), dtype=np.int64)
    index = np.where(inside, motif_index, 0)
    return _paint(index, colours)


def _period(rng: np.random.Generator, size: int) -> int:
    """A pixel period dividing ``size`` (2 to 16 repeats per tile where possible)."""
    repeats = [n for n in range(2, 17) if size % n == 0 and size // n >= 4]
    if not repeats:
        return size
    return size // repeats[int(rng.integers(0, len(repeats)))]


def _pattern(rng: np.random.Generator, size: int, source: ColourSource = legacy_colours) -> np.ndarray:
    style = ("checker", "stripes", "plaid")[int(rng.integers(0, 3))]
    ii = np.arange(size)[:, None]
    jj = np.arange(size)[None, :]
    if style == "checker":
        p = _period(rng, size)
        colours = source(rng, 2, 0.25)
        index = ((2 * (ii % p)) // p + (2 * (jj % p)) // p) % 2
        return _paint(index, colours)
    if style == "stripes":
        p = _period(rng, size)
        bands = int(rng.integers(2, 5))
        colours = source(rng, bands, 0.2)
        cuts = np.sort(rng.choice(np.arange(1, p), size=min(bands - 1, p - 1), replace=False))
        direction = int(rng.integers(0, 3))  # 0 vertical stripes, 1 horizontal, 2 diagonal
        coord = jj + 0 * ii if direction == 0 else ii + 0 * jj if direction == 1 else ii + jj
        index = np.searchsorted(cuts, coord % p, side="right")
        return _paint(index, colours)
    # plaid: vertical and horizontal bands averaged in linear space
    p = _period(rng, size)
    bands = int(rng.integers(2, 4))
    colours = source(rng, bands, 0.2)
    cuts = np.sort(rng.choice(np.arange(1, p), size=min(bands - 1, p - 1), replace=False))
    bu = np.searchsorted(cuts, jj % p, side="right")
    bv = np.searchsorted(cuts, ii % p, side="right")
    weight = 0.35 + 0.3 * rng.random()
    table = (weight * colours[:, None, :] + (1.0 - weight) * colours[None, :, :]).reshape(-1, 3)
    return _paint(bu * bands + bv, table)


_BUILDERS = {
    "uniform": _uniform,
    "gradient": _gradient,
    "smooth_noise": _smooth_noise,
    "sharp": _sharp,
    "motif": _motif,
    "pattern": _pattern,
}


def make_texture(kind: str, rng: np.random.Generator, size: int = 256, colours: ColourSource | None = None) -> np.ndarray:
    """A procedural texture of ``kind``.

    Parameters
    ----------
    kind
        One of :data:`TEXTURE_KINDS`.
    rng
        The only source of randomness; the same generator state gives identical pixels.
    size
        Side in pixels (>= 8).  ``pattern`` periods divide ``size``; a size with no divisor
        in 2..16 gives one period per tile.
    colours
        Where the colours come from (:data:`ColourSource`); default :func:`legacy_colours`, the
        arbitrary RGB albedos of generator 0.1.0 (generator 0.2.0 passes measured reflectances,
        :mod:`ccnord_usd.scene.reflectances`).

    Returns
    -------
    numpy.ndarray
        ``(size, size, 3)`` uint8, sRGB-encoded; with the default colours every linear channel is
        in [0.03, 0.9]; every texel is a convex mix of the source's colours.

    Raises
    ------
    ValueError
        For an unknown kind or a size below 8.
    """
    builder = _BUILDERS.get(kind)
    if builder is None:
        raise ValueError(f"unknown texture kind {kind!r}; expected one of {', '.join(TEXTURE_KINDS)}")
    if int(size) != size or size < 8:
        raise ValueError(f"texture size must be an integer >= 8, got {size!r}")
    image = builder(rng, int(size), legacy_colours if colours is None else colours)
    return np.ascontiguousarray(image, dtype=np.uint8)


def encode_png(rgb_u8: np.ndarray) -> bytes:
    """PNG bytes of an ``(H, W, 3)`` uint8 image: deterministic (same pixels, same bytes).

    Pillow with a fixed zlib level (:data:`PNG_COMPRESS_LEVEL`), no ``optimize`` pass and no
    text, time or physical-size chunks: the file holds only IHDR, IDAT and IEND.  Byte identity
    holds for a fixed Pillow/zlib build (the manifest pins both).

    Raises
    ------
    ValueError
        If the array is not ``(H, W, 3)`` uint8 with ``H, W > 0``.
    """
    a = np.asarray(rgb_u8)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"encode_png expects an (H, W, 3) uint8 array, got {a.shape} {a.dtype}")
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(a), mode="RGB").save(
        buffer, format="PNG", compress_level=PNG_COMPRESS_LEVEL, optimize=False
    )
    return buffer.getvalue()
