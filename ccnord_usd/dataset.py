"""Generate a whole dataset folder from a spec: stages, shared assets and the manifest.

Layout::

    DIR/manifest.json
    DIR/stages/scene_NNNNN.usda
    DIR/assets/layers/*.usda      (repository layers every scene composes)
    DIR/assets/meshes/*.usdc      (shared meshes, written once)
    DIR/assets/textures/*.png     (shared 8-bit sRGB textures, written once)

Every file is written atomically; the manifest comes last, so a folder without
a manifest is an unfinished generation.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccnord_usd.errors import InputError
from ccnord_usd.hashing import sha256_file
from ccnord_usd.illuminants import Catalogue, load_catalogue
from ccnord_usd.manifest import MANIFEST_NAME, new_manifest, write_manifest
from ccnord_usd.progress import progress
from ccnord_usd.scene.generate import generate_scene
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import DatasetSpec
from ccnord_usd.usd.assets import (
    copy_shared_layers,
    mesh_relpath,
    texture_relpath,
    write_mesh_asset,
    write_texture_asset,
)
from ccnord_usd.usd.stage_writer import stage_relpath, write_stage

GENERATED_SUBDIRS = ("stages", "assets")


@dataclass
class GenerationResult:
    """What :func:`generate_dataset` wrote."""

    dataset_dir: Path
    manifest: dict[str, Any]
    scene_count: int
    file_count: int


def holds_dataset(dataset_dir: Path) -> bool:
    """True when ``dataset_dir`` has a manifest or generated folders with files."""
    d = Path(dataset_dir)
    return (d / MANIFEST_NAME).exists() or any((d / sub).is_dir() and any((d / sub).iterdir()) for sub in GENERATED_SUBDIRS)


def catalogue_for(spec: DatasetSpec) -> Catalogue:
    """The illuminant catalogue a spec names (built-in model when it names no files)."""
    sources = {name: Path(path) for name, path in spec.illuminant_sources}
    return load_catalogue(sources or None)


def generate_dataset(dataset_dir: Path, spec: DatasetSpec, *, force: bool = False, quiet: bool = False,
                     catalogue: Catalogue | None = None, progress_label: str = "generate") -> GenerationResult:
    """Generate the dataset ``spec`` into ``dataset_dir``.

    Raises
    ------
    InputError
        If ``dataset_dir`` already holds a dataset and ``force`` is false, or is a file.
    """
    d = Path(dataset_dir)
    if d.exists() and not d.is_dir():
        raise InputError(f"{d}: exists and is not a folder")
    if holds_dataset(d):
        if not force:
            raise InputError(f"{d}: already holds a dataset; pass --force to replace it")
        for sub in GENERATED_SUBDIRS:
            shutil.rmtree(d / sub, ignore_errors=True)
        (d / MANIFEST_NAME).unlink(missing_ok=True)
    d.mkdir(parents=True, exist_ok=True)

    catalogue = catalogue or catalogue_for(spec)
    pool = AssetPool(spec)
    files: dict[str, str] = {}
    for path in copy_shared_layers(d):
        files[path.relative_to(d).as_posix()] = sha256_file(path)

    scenes = []
    for index in progress(range(spec.scenes), total=spec.scenes, desc=progress_label, quiet=quiet):
        scene = generate_scene(spec, pool, catalogue, index)
        used = []
        for mesh_id in scene.mesh_ids():
            rel = mesh_relpath(mesh_id)
            if rel not in files:
                files[rel] = sha256_file(write_mesh_asset(d, mesh_id, pool.parts(mesh_id)))
            used.append(rel)
        for tex_id in scene.texture_ids():
            rel = texture_relpath(tex_id)
            if rel not in files:
                files[rel] = sha256_file(write_texture_asset(d, tex_id, pool.texture(tex_id)))
            used.append(rel)
        stage_rel = stage_relpath(index)
        files[stage_rel] = sha256_file(write_stage(d, scene))
        scenes.append({
            "index": index,
            "name": scene.name,
            "setup": scene.setup,
            "stage": stage_rel,
            "sha256": files[stage_rel],
            "assets": sorted(used) + ["assets/layers/camera_rig.usda"],
            "noise": {name: {"variance": n.variance, "seed": n.seed} for name, n in scene.noise},
        })

    manifest = new_manifest(spec.to_json(), catalogue.manifest_record(), catalogue.table(), scenes, files)
    write_manifest(d, manifest)
    return GenerationResult(d, manifest, len(scenes), len(files) + 1)
