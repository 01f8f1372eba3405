"""A contact sheet: a grid of linear images as sRGB thumbnails with labels, for display only.

The linear values are box-filtered to thumbnail size (in linear light, so small bright details keep
their energy), clipped to [0, 1] and encoded with the sRGB transfer function (IEC 61966-2-1); no other
exposure change, so a dark render looks dark.  The PNG is written by Pillow without time stamps, so
the same images give the same bytes.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ccnord_usd.atomic import atomic_write_bytes

#: Pixels between thumbnails and around the sheet.
PAD = 4
#: Height of the label strip under each thumbnail.
LABEL_HEIGHT = 12
#: Sheet background (sRGB 8-bit).
BACKGROUND = (48, 48, 48)


@dataclass(frozen=True)
class Tile:
    """One cell: a label and a linear (H, W, 3) image."""

    label: str
    image: np.ndarray


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """Linear values to 8-bit sRGB (uint8): clip to [0, 1] (NaN -> 0), IEC 61966-2-1 curve, round."""
    x = np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0, posinf=1.0, neginf=0.0)
    x = np.clip(x, 0.0, 1.0)
    v = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.clip(np.rint(v * 255.0), 0, 255).astype(np.uint8)


def thumbnail_height(width: int, height: int, thumb_width: int) -> int:
    """Thumbnail height for an image of ``width`` x ``height`` at ``thumb_width`` (at least 1)."""
    return max(1, int(round(thumb_width * height / max(width, 1))))


def thumbnail(linear: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Box-filtered (H', W', 3) float32 thumbnail of a linear image, ``size`` = (W', H').

    Non-finite values are set to 0 first (display only).
    """
    from PIL import Image

    a = np.nan_to_num(np.asarray(linear, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    planes = [
        np.asarray(Image.fromarray(np.ascontiguousarray(a[..., c]), mode="F").resize(size, Image.Resampling.BOX))
        for c in range(3)
    ]
    return np.stack(planes, axis=-1)


def sheet_size(rows: int, cols: int, thumb_width: int, thumb_height: int) -> tuple[int, int]:
    """(width, height) of a sheet of ``rows`` x ``cols`` tiles."""
    return (cols * thumb_width + (cols + 1) * PAD, rows * (thumb_height + LABEL_HEIGHT) + (rows + 1) * PAD)


def render_sheet(rows: Sequence[Sequence[Tile]], thumb_width: int = 160) -> bytes:
    """PNG bytes of the grid: one row of tiles per entry of ``rows`` (rows may be shorter than others).

    The thumbnail height follows the first tile's aspect ratio; every tile is resized to it.

    Raises
    ------
    ValueError
        With no tile, or a tile that is not (H, W, 3).
    """
    from PIL import Image, ImageDraw, ImageFont

    tiles = [t for row in rows for t in row]
    if not tiles:
        raise ValueError("no images for the contact sheet")
    for t in tiles:
        if t.image.ndim != 3 or t.image.shape[2] != 3:
            raise ValueError(f"tile {t.label!r}: expected (H, W, 3), got {t.image.shape}")
    h0, w0 = tiles[0].image.shape[:2]
    th = thumbnail_height(w0, h0, thumb_width)
    cols = max(len(r) for r in rows)
    sheet = Image.new("RGB", sheet_size(len(rows), cols, thumb_width, th), BACKGROUND)
    draw = ImageDraw.Draw(sheet)
    font = ImageFont.load_default()
    for i, row in enumerate(rows):
        y = PAD + i * (th + LABEL_HEIGHT + PAD)
        for j, tile in enumerate(row):
            x = PAD + j * (thumb_width + PAD)
            sheet.paste(Image.fromarray(srgb_encode(thumbnail(tile.image, (thumb_width, th))), mode="RGB"), (x, y))
            draw.text((x + 1, y + th), tile.label[:40], fill=(230, 230, 230), font=font)
    buf = io.BytesIO()
    sheet.save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def write_sheet(path: str | Path, rows: Sequence[Sequence[Tile]], thumb_width: int = 160) -> Path:
    """Write :func:`render_sheet`'s PNG atomically to ``path``; return the path."""
    p = Path(path)
    atomic_write_bytes(p, render_sheet(rows, thumb_width))
    return p
