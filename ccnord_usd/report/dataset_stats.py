"""``ccnord stats``: statistics of a rendered dataset's canonical images and its contact sheet (I/O layer).

Reads ``DIR/manifest.json`` (scene names and setups), ``DIR/renders/<backend>/scene_NNNNN/canonical.exr``
and, for the contact sheet's variants, the light colours L of ``DIR/renders/<backend>/ground_truth.csv``.
Writes (atomically) ``DIR/reports/stats.csv`` (one row per scene, then the summary rows
``summary:median``, ``summary:p5``, ``summary:p95``), ``DIR/reports/stats.md`` (summary and the
issue-11 targets with pass/fail) and ``DIR/reports/contact_sheet.png``; for renders other than the
default backend's, into ``DIR/reports/<backend>/`` (:mod:`ccnord_usd.report.folders`).

The contact sheet's variants are derived from the canonical image as ``canonical * (L / L_canonical)``
(clean, :func:`ccnord_usd.render.relight.relight_ratio`), whether or not variant files are stored, so
the sheet shows the light colours and not the noise.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ccnord_usd.atomic import atomic_write_text
from ccnord_usd.errors import InputError
from ccnord_usd.report.contact_sheet import Tile, write_sheet
from ccnord_usd.report.image_stats import (
    STAT_FIELDS,
    ImageStats,
    TargetCheck,
    format_value,
    image_stats,
    summarize_stats,
    target_checks,
)

CSV_COLUMNS: tuple[str, ...] = ("scene", "setup", *STAT_FIELDS)
#: Rows of the contact sheet (scenes) by default, and variants shown beside each canonical image.
SHEET_SCENES = 12
SHEET_VARIANTS = 3


@dataclass
class DatasetStats:
    """The result of :func:`dataset_stats`."""

    dataset: Path
    backend: str
    scenes: list[str]
    setups: list[str]
    stats: list[ImageStats]
    summary: dict[str, dict[str, float]]
    targets: list[TargetCheck]
    reports: dict[str, Path] = field(default_factory=dict)

    def to_dict(self) -> dict[str, object]:
        return {
            "dataset": str(self.dataset),
            "backend": self.backend,
            "images": len(self.stats),
            "summary": self.summary,
            "targets": [t.as_dict() for t in self.targets],
            "all_targets_passed": all(t.passed for t in self.targets),
            "reports": {k: str(v) for k, v in self.reports.items()},
        }


def _scenes(root: Path) -> list[tuple[str, str]]:
    path = root / "manifest.json"
    if not path.is_file():
        raise InputError(f"{path}: no such file (not a dataset folder? generate one: ccnord generate)")
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
        scenes = [(str(s["name"]), str(s.get("setup", ""))) for s in manifest["scenes"]]
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a dataset manifest ({exc.__class__.__name__}: {exc})") from None
    if not scenes:
        raise InputError(f"{path}: the dataset has no scenes")
    return scenes


def _light_colours(render_dir: Path) -> dict[str, dict[str, tuple[float, float, float]]]:
    """Per scene, per variant: the light colour from ``ground_truth.csv`` (empty when absent)."""
    path = render_dir / "ground_truth.csv"
    out: dict[str, dict[str, tuple[float, float, float]]] = {}
    if not path.is_file():
        return out
    with open(path, newline="", encoding="utf-8") as fh:
        for i, row in enumerate(csv.DictReader(fh), start=2):
            try:
                rgb = (float(row["r"]), float(row["g"]), float(row["b"]))
                out.setdefault(row["scene"].strip(), {})[row["variant"].strip()] = rgb
            except (KeyError, TypeError, ValueError, AttributeError):
                raise InputError(f"{path}:{i}: malformed row (need scene, variant, r, g, b)") from None
    return out


def _read_canonical(path: Path) -> np.ndarray:
    from ccnord_usd.exr import read_exr

    if not path.is_file():
        raise InputError(f"{path}: no such file (render the dataset first: ccnord render DIR)")
    try:
        img, _ = read_exr(path)
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{path}: cannot read the EXR image ({exc})") from None
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"{path}: expected an RGB image, got shape {img.shape}")
    return img


def sheet_variants(index: int, available: Sequence[str], k: int = SHEET_VARIANTS) -> list[str]:
    """The ``k`` variants shown for scene ``index``: spread over ``available`` (sorted), shifted per scene."""
    names = sorted(v for v in available if v != "canonical")
    if not names or k <= 0:
        return []
    k = min(k, len(names))
    step = len(names) / k
    return [names[(int(j * step) + index) % len(names)] for j in range(k)]


def stats_csv(result: DatasetStats) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for scene, setup, s in zip(result.scenes, result.setups, result.stats):
        d = s.as_dict()
        w.writerow([scene, setup, *(format_value(d[f]) for f in STAT_FIELDS)])
    for q in ("median", "p5", "p95"):
        w.writerow([f"summary:{q}", "", *(format_value(result.summary[f][q]) for f in STAT_FIELDS)])
    return buf.getvalue()


def _fmt_target(t: TargetCheck) -> str:
    v = t.value
    vs = f"{v[0]:.4g} .. {v[1]:.4g}" if isinstance(v, tuple) else f"{v:.4g}"
    return f"{'PASS' if t.passed else 'FAIL'}  {t.name}: {vs}  ({t.rule})"


def summary_text(result: DatasetStats) -> str:
    """Plain-text summary: the targets, then median / p5 / p95 of each statistic."""
    lines = [f"{len(result.stats)} canonical images ({result.backend}) of {result.dataset}", "targets (issue 11):"]
    lines += ["  " + _fmt_target(t) for t in result.targets]
    lines.append(f"  {'statistic':20s} {'median':>10s} {'p5':>10s} {'p95':>10s}")
    for f in STAT_FIELDS:
        s = result.summary[f]
        lines.append(f"  {f:20s} {s['median']:10.4g} {s['p5']:10.4g} {s['p95']:10.4g}")
    return "\n".join(lines) + "\n"


def stats_markdown(result: DatasetStats) -> str:
    lines = [
        f"# Scene statistics: {result.dataset.name} ({result.backend} canonical renders, {len(result.stats)} images)",
        "",
        "Definitions: `ccnord_usd/report/image_stats.py` (Y = Rec.709 luminance of the linear canonical image; "
        "black: Y < 1e-3; clipped: any channel > 1; chroma spread: RMS rg-chromaticity spread of lit pixels; "
        "neutral: rg within 0.02 of (1/3, 1/3), share of lit pixels). Per-image values: `stats.csv`.",
        "",
        "| target | rule | value | result |",
        "| --- | --- | ---: | --- |",
    ]
    for t in result.targets:
        v = t.value
        vs = f"{v[0]:.4g} .. {v[1]:.4g}" if isinstance(v, tuple) else f"{v:.4g}"
        lines.append(f"| {t.name} | {t.rule} | {vs} | {'pass' if t.passed else 'FAIL'} |")
    lines += ["", "| statistic | median | p5 | p95 |", "| --- | ---: | ---: | ---: |"]
    for f in STAT_FIELDS:
        s = result.summary[f]
        lines.append(f"| {f} | {s['median']:.4g} | {s['p5']:.4g} | {s['p95']:.4g} |")
    return "\n".join(lines) + "\n"


def dataset_stats(
    dataset: str | Path,
    *,
    backend: str = "vtk",
    quiet: bool = True,
    write: bool = True,
    sheet_scenes: int = SHEET_SCENES,
    sheet_variants_per_scene: int = SHEET_VARIANTS,
    thumb_width: int = 160,
    force: bool = False,
) -> DatasetStats:
    """Compute the statistics of every scene's canonical render and write the reports.

    The reports go to :func:`ccnord_usd.report.folders.reports_folder` (``DIR/reports`` for the
    default backend, ``DIR/reports/<backend>/`` otherwise).

    Raises
    ------
    InputError
        No dataset folder or manifest, no renders for ``backend``, a missing or unreadable canonical
        image; a ``stats.md`` in the reports folder that describes other renders (unless ``force``;
        checked before any image is read).
    """
    from ccnord_usd.progress import progress
    from ccnord_usd.render.relight import relight_ratio

    root = Path(dataset)
    if not root.is_dir():
        raise InputError(f"{root}: no such dataset folder")
    scenes = _scenes(root)
    render_dir = root / "renders" / backend
    if not render_dir.is_dir():
        raise InputError(f"{render_dir}: no renders for backend {backend!r} (ccnord render {root} --backend {backend})")
    from ccnord_usd.report.folders import check_report_replaces_own, reports_folder

    out = reports_folder(root, backend)
    if write:
        check_report_replaces_own(root, backend, out / "stats.md", force)
    lights = _light_colours(render_dir) if write and sheet_scenes > 0 else {}
    stats: list[ImageStats] = []
    rows: list[list[Tile]] = []
    for i, (name, setup) in enumerate(progress(scenes, total=len(scenes), desc="stats", quiet=quiet)):
        img = _read_canonical(render_dir / name / "canonical.exr")
        stats.append(image_stats(img))
        if i < sheet_scenes and write:
            row = [Tile(f"{name} {setup}", img)]
            scene_lights = lights.get(name, {})
            base = scene_lights.get("canonical", (1.0, 1.0, 1.0))
            for v in sheet_variants(i, list(scene_lights), sheet_variants_per_scene):
                ratio = relight_ratio(base, scene_lights[v], f"{render_dir / 'ground_truth.csv'} ({name})")
                row.append(Tile(v, img * ratio))
            rows.append(row)
    result = DatasetStats(
        root, backend, [n for n, _ in scenes], [s for _, s in scenes], stats, summarize_stats(stats), target_checks(stats)
    )
    if write:
        result.reports["csv"] = out / "stats.csv"
        result.reports["markdown"] = out / "stats.md"
        atomic_write_text(result.reports["csv"], stats_csv(result))
        atomic_write_text(result.reports["markdown"], stats_markdown(result))
        if rows:
            result.reports["contact_sheet"] = write_sheet(out / "contact_sheet.png", rows, thumb_width)
    return result
