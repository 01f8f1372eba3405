"""Readers of ground-truth illuminant files, normalisation and duplicate removal.

Formats (comma-separated, UTF-8, an optional header line, ``#`` comment lines and
blank lines ignored):

=============  ==============================  ====================================
source name    columns                         as published (HybridCC test.csv)
=============  ==============================  ====================================
``cube+``      ``image,R,G,B``                 Cube+ ground truth, L2 (unit length)
``rec``        ``path,Lr,Lg,Lb``               Recommended ColorChecker, L1 (sum 1)
``intel-tau``  ``path,Lr,Lg,Lb``               INTEL-TAU field images, L2
``rgb``        ``r,g,b``                       any positive triplets, any scale
=============  ==============================  ====================================

Whatever a file's own normalisation, every triplet is brought to the same one:
L1 (``r + g + b = 1``), after a first division by its largest channel so that
huge values cannot overflow.  The normalisation a file used is detected and
recorded (``"L1"``, ``"L2"`` or ``"other"``), not enforced.

A bad row stops the read with an :class:`~ccnord_usd.errors.InputError` whose
one-line message names the file and line: wrong column count, a non-numeric
value, NaN or infinity, a negative value, all three channels zero.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ccnord_usd.errors import InputError

#: Source names accepted by ``--illuminant-source NAME=PATH``, in the order they are pooled.
SOURCE_NAMES: tuple[str, ...] = ("cube+", "rec", "intel-tau", "rgb")
#: Columns of each format: (label column present, header description).
_FORMATS: dict[str, tuple[bool, str]] = {
    "cube+": (True, "image,R,G,B"),
    "rec": (True, "path,Lr,Lg,Lb"),
    "intel-tau": (True, "path,Lr,Lg,Lb"),
    "rgb": (False, "r,g,b"),
}
#: File names of the shared copies (../shared/data/illuminants/).
SHARED_FILE_NAMES: dict[str, str] = {
    "cube+": "cube_plus_gt.csv",
    "rec": "recommended_colorchecker_gt.csv",
    "intel-tau": "intel_tau_field_gt.csv",
}
#: Decimals kept when comparing L1-normalised triplets for duplicate removal.
DUPLICATE_DECIMALS = 10
_NORM_TOLERANCE = 1e-4


@dataclass(frozen=True)
class SourceTriplets:
    """The rows of one illuminant file.

    Attributes
    ----------
    name
        Source name (``cube+``, ``rec``, ``intel-tau``, ``rgb``).
    path
        The path as given.
    sha256
        SHA-256 of the file's bytes (hex).
    raw
        (n, 3) float64 triplets as written in the file.
    lines
        (n,) 1-based line number of each row.
    labels
        Image name of each row ('' for the ``rgb`` format).
    normalisation
        ``"L1"``, ``"L2"`` or ``"other"``: what every row of the file satisfies.
    """

    name: str
    path: Path
    sha256: str
    raw: NDArray[np.float64]
    lines: NDArray[np.int64]
    labels: tuple[str, ...]
    normalisation: str

    @property
    def rows(self) -> int:
        return int(self.raw.shape[0])


def l1_normalise(rgb: NDArray[np.float64]) -> NDArray[np.float64]:
    """Triplets scaled to sum 1 (divided by their largest channel first, so 1e308 does not overflow).

    Rows must be non-negative with a positive channel (the readers guarantee it);
    a black row would give NaN.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    m = rgb.max(axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = rgb / m
        return n / n.sum(axis=-1, keepdims=True)


def detect_normalisation(raw: NDArray[np.float64]) -> str:
    """``"L1"`` if every row sums to 1, ``"L2"`` if every row has unit length (tolerance 1e-4), else ``"other"``."""
    if raw.size == 0 or not np.all(raw <= 2.0):  # larger values are neither (and could overflow the sums)
        return "other"
    if np.all(np.abs(raw.sum(axis=1) - 1.0) <= _NORM_TOLERANCE):
        return "L1"
    if np.all(np.abs(np.sqrt((raw**2).sum(axis=1)) - 1.0) <= _NORM_TOLERANCE):
        return "L2"
    return "other"


def _short(text: str, limit: int = 40) -> str:
    """A field for an error message: repr, one line, at most ``limit`` characters."""
    r = repr(text)
    return r if len(r) <= limit else r[: limit - 4] + "...'"


def _parse_number(field: str) -> float | None:
    try:
        return float(field)
    except ValueError:
        return None


def parse_triplet_text(text: str, name: str, path: Path | str) -> tuple[NDArray[np.float64], NDArray[np.int64], tuple[str, ...]]:
    """Parse the text of an illuminant file of format ``name``.

    Returns
    -------
    (raw, lines, labels)
        (n, 3) float64 triplets, their 1-based line numbers, their labels.

    Raises
    ------
    InputError
        ``"{path}:{line}: ..."`` for the first bad row; ``"{path}: no illuminant rows"`` for an empty file.
    """
    if name not in _FORMATS:
        raise InputError(f"{path}: unknown illuminant source format {name!r} (known: {', '.join(SOURCE_NAMES)})")
    has_label, header = _FORMATS[name]
    ncols = 4 if has_label else 3
    first_value = 1 if has_label else 0
    values: list[tuple[float, float, float]] = []
    lines: list[int] = []
    labels: list[str] = []
    reader = csv.reader(io.StringIO(text, newline=""), skipinitialspace=True)
    seen_content = False
    prev_end = 0
    try:
        for row in reader:
            line = prev_end + 1  # a quoted field may span lines: the row starts after the previous one
            prev_end = reader.line_num
            fields = [f.strip() for f in row]
            if not fields or (len(fields) == 1 and fields[0] == ""):
                continue
            if fields[0].startswith("#"):
                continue
            first_content = not seen_content
            seen_content = True
            if len(fields) != ncols:
                raise InputError(f"{path}:{line}: expected {ncols} columns ({header}), found {len(fields)}")
            numbers = [_parse_number(f) for f in fields[first_value:]]
            if first_content and all(v is None for v in numbers):
                continue  # header line
            triplet: list[float] = []
            for col, (field, v) in enumerate(zip(fields[first_value:], numbers), start=first_value + 1):
                if v is None:
                    raise InputError(f"{path}:{line}: column {col} {_short(field)} is not a number")
                if math.isnan(v):
                    raise InputError(f"{path}:{line}: column {col} is NaN")
                if math.isinf(v):
                    raise InputError(f"{path}:{line}: column {col} is infinite")
                if v < 0.0:
                    raise InputError(f"{path}:{line}: column {col} is negative ({field}); illuminant channels must be >= 0")
                triplet.append(v)
            if max(triplet) <= 0.0:
                raise InputError(f"{path}:{line}: all three channels are zero (black is not an illuminant)")
            values.append((triplet[0], triplet[1], triplet[2]))
            lines.append(line)
            labels.append(fields[0] if has_label else "")
    except csv.Error as exc:
        raise InputError(f"{path}:{reader.line_num}: malformed CSV ({exc})") from None
    if not values:
        raise InputError(f"{path}: no illuminant rows (expected lines like {header})")
    return np.asarray(values, dtype=np.float64), np.asarray(lines, dtype=np.int64), tuple(labels)


def read_source(name: str, path: Path | str) -> SourceTriplets:
    """Read one illuminant file (see the module docstring for the formats).

    Raises
    ------
    InputError
        Missing or unreadable file, not UTF-8, or a bad row (message names file and line).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{p}: illuminant file not found") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a directory, expected an illuminant CSV file") from None
    except OSError as exc:
        raise InputError(f"{p}: cannot read illuminant file ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise InputError(f"{p}:{line}: not UTF-8 text") from None
    raw, lines, labels = parse_triplet_text(text, name, p)
    return SourceTriplets(
        name=name,
        path=p,
        sha256=hashlib.sha256(data).hexdigest(),
        raw=raw,
        lines=lines,
        labels=labels,
        normalisation=detect_normalisation(raw),
    )


@dataclass(frozen=True)
class PooledIlluminants:
    """The unique illuminants of several sources, L1-normalised, in a canonical order.

    Attributes
    ----------
    l1
        (m, 3) unique L1-normalised triplets, sorted lexicographically (so the
        result does not depend on the order of rows or files).
    source_index
        (m,) index into ``sources`` of each point's first occurrence.
    row_index
        (m,) row (0-based, within that source) of the first occurrence.
    sources
        The sources, in :data:`SOURCE_NAMES` order.
    """

    l1: NDArray[np.float64]
    source_index: NDArray[np.int64]
    row_index: NDArray[np.int64]
    sources: tuple[SourceTriplets, ...]

    def provenance(self, i: int) -> str:
        """``"cube+:line 13 (cube_plus_0432.tiff)"`` for unique point ``i``."""
        src = self.sources[int(self.source_index[i])]
        r = int(self.row_index[i])
        label = src.labels[r]
        return f"{src.name}:line {int(src.lines[r])}" + (f" ({label})" if label else "")

    def unique_per_source(self) -> dict[str, int]:
        """Number of unique points first seen in each source."""
        counts = np.bincount(self.source_index, minlength=len(self.sources))
        return {s.name: int(c) for s, c in zip(self.sources, counts)}


def pool_unique(sources: Sequence[SourceTriplets]) -> PooledIlluminants:
    """Pool the sources' triplets, L1-normalise them and drop repeated triplets.

    Two rows are the same illuminant when their L1-normalised triplets agree to
    :data:`DUPLICATE_DECIMALS` decimals (this merges exact repeats and repeats
    written with another normalisation); the first occurrence (in source order,
    then row order) is kept.
    """
    if not sources:
        raise ValueError("no illuminant sources")
    l1 = np.concatenate([l1_normalise(s.raw) for s in sources], axis=0)
    src = np.concatenate([np.full(s.rows, i, dtype=np.int64) for i, s in enumerate(sources)])
    row = np.concatenate([np.arange(s.rows, dtype=np.int64) for s in sources])
    key = np.round(l1, DUPLICATE_DECIMALS) + 0.0  # + 0.0 turns -0.0 into 0.0
    _, first = np.unique(key, axis=0, return_index=True)  # sorted by key, first occurrence of each
    return PooledIlluminants(l1=l1[first], source_index=src[first], row_index=row[first], sources=tuple(sources))


def read_sources(sources: Mapping[str, Path | str]) -> tuple[SourceTriplets, ...]:
    """Read every named source, in :data:`SOURCE_NAMES` order."""
    unknown = [k for k in sources if k not in SOURCE_NAMES]
    if unknown:
        raise InputError(f"unknown illuminant source {unknown[0]!r} (known: {', '.join(SOURCE_NAMES)})")
    return tuple(read_source(name, sources[name]) for name in SOURCE_NAMES if name in sources)
