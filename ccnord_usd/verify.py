"""``ccnord verify``: regenerate a dataset from its manifest and compare byte for byte.

The manifest's spec is regenerated into a temporary folder; every generated file
(stages, assets, layers) and the manifest itself (less its ``renders`` section)
must be byte-identical to the folder's.  Per backend in the manifest's ``renders`` section
(:func:`verify_renders`):

* every stored image against its recorded SHA-256;
* ``ground_truth.csv`` against its recorded SHA-256 (a tampered row is caught), and each of its
  rows against the (verified) stage: light colour, noise variance and seed as the render
  pipeline reads them;
* every derived variant by re-derivation from verified inputs: its base is a verified stored
  file, its parameters are the verified ground truth, and the SHA-256 of
  :func:`ccnord_usd.render.relight.derivation_probe` recorded at render time must come out
  again (so the derivation code, numpy's noise streams included, still gives what it gave).

Why not hash every derived full-size image at render time: deriving and hashing one costs
about 0.03-0.07 s (see ``bench/bench_reader.py``), 25 per scene, which would add 0.8-1.7 s per
scene to render and to verify (2-5 hours on 10,000 scenes) for no more certainty: the image
is a pure function of the verified canonical file and the verified parameters.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ccnord_usd.dataset import generate_dataset
from ccnord_usd.dataset_files import foreign_files
from ccnord_usd.lock import remove_orphaned_folders
from ccnord_usd.errors import InputError
from ccnord_usd.hashing import sha256_file
from ccnord_usd.manifest import MANIFEST_NAME, dependency_versions, dumps, load_manifest
from ccnord_usd.spec import DatasetSpec


@dataclass
class VerifyReport:
    """Outcome of a verification: files that differ, are missing, or are extra."""

    checked: int = 0
    differing: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    version_notes: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.differing and not self.missing

    def to_json(self) -> dict:
        return {"ok": self.ok, "checked": self.checked, "differing": self.differing, "missing": self.missing,
                "version_notes": self.version_notes}


def verify_dataset(dataset_dir: Path, *, quiet: bool = True, workers: int | None = None,
                   scheduler: str | None = None) -> VerifyReport:
    """Regenerate ``dataset_dir`` from its manifest and compare every file.

    ``workers`` / ``scheduler`` regenerate in worker processes or on Dask (as
    :func:`ccnord_usd.dataset.generate_dataset`); with a ``scheduler`` the regeneration goes to a
    temporary ``.tmp-verify-*`` folder inside ``dataset_dir``, which the workers of a cluster see
    on the shared filesystem (a local temporary folder would exist on this machine only).
    """
    d = Path(dataset_dir)
    manifest = load_manifest(d)
    try:
        spec = DatasetSpec.from_json(manifest["spec"])
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{d / MANIFEST_NAME}: malformed spec in manifest ({exc})") from exc
    report = VerifyReport()
    recorded = manifest.get("dependencies", {})
    for name, ver in dependency_versions().items():
        if recorded.get(name) != ver:
            report.version_notes.append(f"{name}: manifest has {recorded.get(name)}, running {ver}")

    tmp_args = {"prefix": ".tmp-verify-", "dir": d} if scheduler is not None else {"prefix": f"ccnord-verify-{os.getpid()}-"}
    remove_orphaned_folders(tempfile.gettempdir(), "ccnord-verify-")  # left by a verify killed with -9 (issue 10)
    with tempfile.TemporaryDirectory(**tmp_args) as tmp:
        fresh = generate_dataset(Path(tmp) / "dataset", spec, quiet=quiet, progress_label="verify",
                                 workers=workers, scheduler=scheduler).manifest
        fresh_root = Path(tmp) / "dataset"
        expected = fresh["files"]
        for rel in sorted(set(expected) | set(manifest["files"])):
            report.checked += 1
            ours = d / rel
            if not ours.is_file():
                report.missing.append(rel)
            elif rel not in expected or sha256_file(ours) != sha256_file(fresh_root / rel):
                report.differing.append(rel)
        report.checked += 1
        stripped = {k: v for k, v in manifest.items() if k != "renders"}
        if dumps(stripped) != dumps(fresh):
            report.differing.append(MANIFEST_NAME)

    for backend, record in sorted(manifest.get("renders", {}).items()):
        verify_renders(d, backend, record, report)
    report.differing.extend(f"{rel} (not in the manifest)" for rel in foreign_files(d, manifest))  # issue 10
    return report


def verify_renders(d: Path, backend: str, record: dict, report: VerifyReport) -> None:
    """Check one backend's stored files, ground truth and derived variants (module docstring)."""
    from ccnord_usd.reader import read_entries

    bad_files: set[str] = set()
    for rel, digest in sorted(record.get("images", {}).items()):
        report.checked += 1
        path = d / rel
        if not path.is_file():
            report.missing.append(rel)
            bad_files.add(rel)
        elif sha256_file(path) != digest:
            report.differing.append(rel)
            bad_files.add(rel)
    gt = record.get("ground_truth")
    folder = str(record.get("folder", f"renders/{backend}"))
    if not isinstance(gt, dict):
        return  # a record from before the ground truth was recorded
    gt_rel = f"{folder}/{gt.get('file', 'ground_truth.csv')}"
    report.checked += 1
    if not (d / gt_rel).is_file():
        report.missing.append(gt_rel)
        return
    if sha256_file(d / gt_rel) != gt.get("sha256"):
        report.differing.append(gt_rel)
        return
    try:
        entries = read_entries(d, backend)
    except InputError as exc:
        report.differing.append(f"{gt_rel} ({exc})")
        return
    if record.get("spectral"):  # issue 15: rows hold the camera's white response, not the stage colour
        from ccnord_usd.spectral.dataset import check_spectral_rows

        check_spectral_rows(d, record, entries, gt_rel, report)
    else:
        _check_rows_against_stages(d, entries, gt_rel, report)
    by_key = {(e.scene, e.variant): e for e in entries}
    derived = record.get("derived", {})
    listed: set[tuple[str, str]] = set()
    for scene, info in sorted(derived.items()):
        base_rel = str(info.get("from", ""))
        base = by_key.get((scene, Path(base_rel).stem))
        for variant, probe in sorted(info.get("variants", {}).items()):
            listed.add((scene, variant))
            report.checked += 1
            name = f"{folder}/{scene}/{variant} (derived)"
            e = by_key.get((scene, variant))
            if e is None or base is None or base_rel not in record.get("images", {}):
                report.missing.append(name)
            elif base_rel in bad_files or e.file is not None:
                report.differing.append(name)
            elif _probe(base, e) != probe:
                report.differing.append(name)
    for e in entries:
        if e.file is None and (e.scene, e.variant) not in listed:
            report.differing.append(f"{gt_rel} ({e.scene} {e.variant}: derived row not in the manifest)")


def _probe(base, e) -> str:
    """The derivation probe of a derived row: relighting's, or mixing's for a multi-light row (issue 14)."""
    if e.lights:
        from ccnord_usd.render.mixing import mixing_probe

        return mixing_probe(e.lights, e.noise_variance or None, e.noise_seed)
    from ccnord_usd.render.relight import derivation_probe

    return derivation_probe(base.rgb, e.rgb, e.noise_variance or None, e.noise_seed)


def _check_rows_against_stages(d: Path, entries: list, gt_rel: str, report: VerifyReport) -> None:
    """Each ground-truth row's colour and noise equal what the render pipeline reads from its stage."""
    from ccnord_usd.render.pipeline import discover_stages

    try:
        stages = dict(discover_stages(d))
    except InputError:
        return  # no stages: the stage files are reported missing above
    for e, spec in rows_with_stage_specs(stages, entries, gt_rel, report):
        want = (tuple(float(c) for c in spec.rgb), float(spec.noise_variance) if spec.noisy else 0.0, int(spec.noise_seed) if spec.noisy else None)
        if (tuple(e.rgb), e.noise_variance, e.noise_seed) != want or tuple(e.lights) != tuple(spec.lights_rgb):
            report.differing.append(f"{gt_rel} ({e.scene} {e.variant}: colour or noise differs from the stage)")


def rows_with_stage_specs(stages: dict[str, Path], entries: list, gt_rel: str, report: VerifyReport) -> Iterator[tuple[Any, Any]]:
    """``(row, variant spec read from its stage)`` for every ground-truth row, scene by scene (sorted).

    Counts each scene in ``report.checked``; a scene without a stage, or whose stage cannot be read,
    is reported in ``report.differing`` and its rows are skipped.
    """
    from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs

    by_scene: dict[str, list] = {}
    for e in entries:
        by_scene.setdefault(e.scene, []).append(e)
    for scene, rows in sorted(by_scene.items()):
        report.checked += 1
        if scene not in stages:
            report.differing.append(f"{gt_rel} ({scene}: no such stage)")
            continue
        try:
            stage = open_stage_for_reading(stages[scene])
            specs = read_variant_specs(stage, tuple(e.variant for e in rows), str(stages[scene]))
        except InputError as exc:
            report.differing.append(f"{gt_rel} ({scene}: {exc})")
            continue
        yield from zip(rows, specs)
