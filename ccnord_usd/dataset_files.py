"""What a dataset folder contains: one definition used by ``verify``, ``render`` and ``generate --force``.

A dataset's *own files* are

* ``manifest.json``;
* every file the manifest's ``files`` section records (``stages/``, ``assets/``);
* per backend in the manifest's ``renders`` section: every stored image, ``ground_truth.csv``,
  ``images.json`` and each rendered scene's ``record.json`` (:data:`RENDER_BOOKKEEPING`);
* the reports the commands write into ``reports/`` and, for renders other than the default
  backend's, ``reports/<render folder>/`` (:data:`REPORT_FILES`, :mod:`ccnord_usd.report.folders`).

:func:`foreign_files` lists the files in the dataset's own folders (:data:`OWN_FOLDERS`) that are
none of these (a copied stage, an old backend's renders, a leftover temporary): ``verify``
reports them.  :func:`check_stages_match_manifest` makes ``render`` refuse a stage the manifest
does not know, or a manifest scene whose stage is gone.  :func:`remove_dataset` is what
``generate --force`` deletes: the own files only, never a user's file in the same folders.
Without a readable manifest (an interrupted first ``generate``), the own files are those with
the names the generator and the renderer write (:func:`generated_name`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from ccnord_usd.errors import InputError

MANIFEST_NAME = "manifest.json"

#: Folders whose every file must be known to the manifest.
OWN_FOLDERS = ("stages", "assets", "renders")

#: Files a render writes next to the images of a backend (``renders/<b>/``).
RENDER_BOOKKEEPING = ("ground_truth.csv", "images.json")

#: Files ``ccnord benchmark`` and ``ccnord stats`` write into ``reports/`` (or ``reports/<render folder>/``).
REPORT_FILES = ("benchmark.csv", "benchmark.md", "error_vs_runtime.png", "per_image.csv", "per_pixel.csv",
                "stats.csv", "stats.md", "contact_sheet.png")
#: A report file's path: ``reports/<file>`` or ``reports/<render folder>/<file>``.
_REPORT = re.compile(r"^reports/([^/]+/)?(" + "|".join(re.escape(n) for n in REPORT_FILES) + ")$")

#: Names the generator and the render pipeline give their files (used without a manifest).
_GENERATED = (
    re.compile(r"^stages/scene_\d+\.usd[ac]?$"),
    re.compile(r"^assets/layers/[^/]+\.usda$"),
    re.compile(r"^assets/meshes/[^/]+\.usdc$"),
    re.compile(r"^assets/textures/tex_[^/]+\.png$"),
    re.compile(r"^renders/[^/]+/scene_\d+/([^/]+\.exr|record\.json|passes\.usda)$"),  # passes.usda: --passes
    re.compile(r"^renders/[^/]+/(ground_truth\.csv|images\.json)$"),
    _REPORT,
)

#: Temporary names of :mod:`ccnord_usd.atomic` (a killed run's leftovers).
_TEMPORARY = re.compile(r"(^|/)\.tmp-[^/]*$")


def generated_name(rel: str) -> bool:
    """True when ``rel`` (relative, ``/``-separated) has a name ccnord writes, or is a temporary."""
    return any(p.match(rel) for p in _GENERATED) or bool(_TEMPORARY.search(rel))


def dataset_files(dataset_dir: str | Path, manifest: dict[str, Any]) -> set[str]:
    """The dataset's own files (relative paths) as its ``manifest`` records them (module docstring)."""
    own = {MANIFEST_NAME}
    own.update(str(k) for k in (manifest.get("files") or {}))
    for backend, record in (manifest.get("renders") or {}).items():
        if not isinstance(record, dict):
            continue
        folder = str(record.get("folder") or f"renders/{backend}")
        images = [str(k) for k in (record.get("images") or {})]
        own.update(images)
        own.update(f"{folder}/{name}" for name in RENDER_BOOKKEEPING)
        scenes = {rel.rsplit("/", 1)[0] for rel in images}
        scenes.update(f"{folder}/{s}" for s in (record.get("derived") or {}))
        own.update(f"{s}/record.json" for s in scenes)
    return own


def _files_under(d: Path, folders: tuple[str, ...]) -> list[str]:
    out = []
    for sub in folders:
        root = d / sub
        if root.is_dir():
            out.extend(p.relative_to(d).as_posix() for p in root.rglob("*") if p.is_file() or p.is_symlink())
    return sorted(out)


def foreign_files(dataset_dir: str | Path, manifest: dict[str, Any]) -> list[str]:
    """Files in ``stages/``, ``assets/`` and ``renders/`` that the manifest does not know, sorted."""
    own = dataset_files(dataset_dir, manifest)
    return [rel for rel in _files_under(Path(dataset_dir), OWN_FOLDERS) if rel not in own]


def check_stages_match_manifest(dataset_dir: str | Path, stages: list[tuple[str, Path]]) -> None:
    """Refuse to render a dataset whose stage files are not exactly its manifest's scenes.

    A folder without ``manifest.json`` (hand-made stages) is not checked.

    Raises
    ------
    InputError
        For an unreadable manifest, a stage file the manifest does not list (named), or a
        manifest scene whose stage file is missing (named).
    """
    from ccnord_usd.manifest import load_manifest

    d = Path(dataset_dir)
    if not (d / MANIFEST_NAME).exists():
        return
    manifest = load_manifest(d)
    try:
        listed = {str(s["stage"]) for s in manifest["scenes"]}
    except (KeyError, TypeError) as exc:
        raise InputError(f"{d / MANIFEST_NAME}: malformed manifest: scenes without 'stage' ({exc})") from None
    found = {p.resolve().relative_to(d.resolve()).as_posix() for _, p in stages}
    extra = sorted(found - listed)
    if extra:
        raise InputError(f"{d / extra[0]}: stage not in the manifest ({len(extra)} such; remove it or regenerate)")
    missing = sorted(listed - found)
    if missing:
        raise InputError(f"{d / missing[0]}: stage listed in the manifest is missing ({len(missing)} missing; "
                         "run 'ccnord verify' or regenerate)")


def removable_files(dataset_dir: str | Path) -> list[str]:
    """What ``generate --force`` deletes: the own files of the dataset in ``dataset_dir``.

    With a readable manifest: :func:`dataset_files` plus the report files and temporaries; without
    one: the files with generated names (:func:`generated_name`).  User files are never listed.
    """
    from ccnord_usd.manifest import load_manifest

    d = Path(dataset_dir)
    present = _files_under(d, OWN_FOLDERS + ("reports",))
    try:
        manifest = load_manifest(d) if (d / MANIFEST_NAME).is_file() else None
    except InputError:
        manifest = None
    if manifest is None:
        return sorted(rel for rel in present if generated_name(rel))
    own = dataset_files(d, manifest)
    return sorted(rel for rel in present if rel in own or bool(_TEMPORARY.search(rel)) or bool(_REPORT.match(rel)))


def remove_dataset(dataset_dir: str | Path) -> list[str]:
    """Delete the dataset in ``dataset_dir`` (its own files, then its manifest and empty folders).

    Returns the removed paths (relative).  Files that are not the dataset's stay, and so do their
    folders.
    """
    d = Path(dataset_dir)
    removed = removable_files(d)
    for rel in removed:
        (d / rel).unlink(missing_ok=True)
    if (d / MANIFEST_NAME).exists():
        (d / MANIFEST_NAME).unlink()
        removed.append(MANIFEST_NAME)
    for sub in OWN_FOLDERS + ("reports",):
        root = d / sub
        if root.is_dir():
            for folder in sorted((p for p in root.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
                if not any(folder.iterdir()):
                    folder.rmdir()
            if not any(root.iterdir()):
                root.rmdir()
    return removed


def unfinished_generation(dataset_dir: str | Path) -> bool:
    """True when ``dataset_dir`` holds only what an interrupted ``generate`` leaves.

    That is: no ``manifest.json`` (it is written last), and every file in the dataset's folders
    has a generated name.  ``generate`` then starts again without ``--force``.
    """
    d = Path(dataset_dir)
    if (d / MANIFEST_NAME).exists():
        return False
    return all(generated_name(rel) for rel in _files_under(d, OWN_FOLDERS + ("reports",)))
