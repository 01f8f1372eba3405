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

from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ccnord_usd.dataset_files import remove_dataset, unfinished_generation
from ccnord_usd.errors import InputError
from ccnord_usd.preflight import check_user_assets
from ccnord_usd.hashing import sha256_file
from ccnord_usd.illuminants import Catalogue, load_catalogue
from ccnord_usd.manifest import MANIFEST_NAME, new_manifest, write_manifest
from ccnord_usd.progress import progress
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
                     catalogue: Catalogue | None = None, progress_label: str = "generate",
                     workers: int | None = None, scheduler: str | None = None, executor: Any | None = None) -> GenerationResult:
    """Generate the dataset ``spec`` into ``dataset_dir``.

    ``workers`` > 1, a Dask ``scheduler`` (``local`` or ``tcp://HOST:PORT``, see
    :func:`ccnord_usd.render.executor.make_executor`) or an ``executor`` generates chunks of scenes
    in worker processes; the files and the manifest are byte-identical to a one-process run
    (every scene and asset is a pure function of the spec and its index or id).

    Raises
    ------
    InputError
        If ``dataset_dir`` already holds a dataset and ``force`` is false, or is a file.
    """
    d = Path(dataset_dir)
    if d.exists() and not d.is_dir():
        raise InputError(f"{d}: exists and is not a folder")
    check_user_assets(spec)  # every user mesh and texture reads, before anything is written or removed (issue 10)
    if holds_dataset(d):
        if not force and not unfinished_generation(d):  # an interrupted generate starts again (issue 10)
            raise InputError(f"{d}: already holds a dataset; pass --force to replace it")
        remove_dataset(d)  # its own files only: renders/ and reports/ too, never a user's file (issue 10)
    d.mkdir(parents=True, exist_ok=True)

    catalogue = catalogue or catalogue_for(spec)
    files: dict[str, str] = {}
    for path in copy_shared_layers(d):
        files[path.relative_to(d).as_posix()] = sha256_file(path)

    if executor is None and scheduler is None and (workers or 1) == 1:
        from ccnord_usd.scene.pool import AssetPool  # here: a chunked run's parent never builds scenes

        pool = AssetPool(spec)
        scenes = []
        for index in progress(range(spec.scenes), total=spec.scenes, desc=progress_label, quiet=quiet):
            entry, used_files = _generate_one(d, spec, pool, catalogue, index, files)
            files.update(used_files)
            scenes.append(entry)
    else:
        scenes = _generate_chunked(d, spec, catalogue, files, workers=workers, scheduler=scheduler,
                                   executor=executor, quiet=quiet, progress_label=progress_label)

    manifest = new_manifest(spec.to_json(), catalogue.manifest_record(), catalogue.table(), scenes, files)
    write_manifest(d, manifest)
    return GenerationResult(d, manifest, len(scenes), len(files) + 1)


def _generate_one(d: Path, spec: DatasetSpec, pool: Any, catalogue: Catalogue, index: int,
                  known: dict[str, str], *, reuse_on_disk: bool = False) -> tuple[dict[str, Any], dict[str, str]]:
    """Write scene ``index``'s stage and the assets it uses that ``known`` lacks.

    With ``reuse_on_disk`` an asset file that already exists is hashed instead of rewritten:
    in a chunked generation it was written by this generation (the folders start empty), by this
    or another worker, atomically and with the same bytes.

    Returns the scene's manifest entry and ``{relpath: sha256}`` of its stage and new assets.
    """
    from ccnord_usd.scene.generate import generate_scene

    scene = generate_scene(spec, pool, catalogue, index)
    used: list[str] = []
    hashes: dict[str, str] = {}
    wanted = [(mesh_relpath(m), lambda m=m: write_mesh_asset(d, m, pool.parts(m))) for m in scene.mesh_ids()]
    wanted += [(texture_relpath(t), lambda t=t: write_texture_asset(d, t, pool.texture(t))) for t in scene.texture_ids()]
    for rel, write in wanted:
        if rel not in known and rel not in hashes:
            path = d / rel
            hashes[rel] = sha256_file(path if reuse_on_disk and path.is_file() else write())
        used.append(rel)
    stage_rel = stage_relpath(index)
    hashes[stage_rel] = sha256_file(write_stage(d, scene, pool))
    entry = {
        "index": index,
        "name": scene.name,
        "setup": scene.setup,
        "stage": stage_rel,
        "sha256": hashes[stage_rel],
        "assets": sorted(used) + ["assets/layers/camera_rig.usda"],
        "noise": {name: {"variance": n.variance, "seed": n.seed} for name, n in scene.noise},
    }
    return entry, hashes


@dataclass(frozen=True)
class _ChunkJob:
    """Scenes ``start .. stop-1`` of a spec, generated into ``dataset_dir`` by a worker."""

    dataset_dir: str
    spec: DatasetSpec
    catalogue: Catalogue
    start: int
    stop: int


#: A worker process's asset pools, by spec and dataset folder (meshes are built once per process).
_WORKER_POOLS: dict[str, Any] = {}

#: Prefix of the texture files the workers of one chunked generation share (temporaries of
#: :mod:`ccnord_usd.dataset_files`: removed when the generation ends, or by a rerun).
SHARED_TEXTURE_PREFIX = ".tmp-pool-"


def shared_texture_dir(dataset_dir: Path) -> Path:
    """Where the workers of a chunked generation of ``dataset_dir`` share their pool textures."""
    return Path(dataset_dir) / "assets" / "textures"


class SharedTexturePool:
    """An asset pool whose textures the worker processes of one generation build once between them.

    Wraps an :class:`~ccnord_usd.scene.pool.AssetPool` (every other attribute is the wrapped
    pool's).  :meth:`texture` reads ``<folder>/.tmp-pool-<id>.npy`` when another worker (on any
    machine that sees the dataset folder) has built that texture, else builds it with the wrapped
    pool and saves it there atomically.  Pool textures are pure functions of the spec and their
    id, so a texture read back is the array this worker would have built (uint8, exact): the
    generated files do not change.  Texture building is most of a small generation's fixed cost;
    without sharing, every worker paid all of it again.
    """

    def __init__(self, pool: Any, folder: Path) -> None:
        self._pool = pool
        self._shared_dir = Path(folder)
        self._shared: dict[str, Any] = {}

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # only called for names not found: never reach into the wrapped pool's privates
            raise AttributeError(name)
        return getattr(self._pool, name)

    def texture(self, asset_id: str) -> Any:
        """``(size, size, 3)`` uint8 sRGB texture of ``asset_id`` (as ``AssetPool.texture``)."""
        tex = self._shared.get(asset_id)
        if tex is None:
            import io

            import numpy as np

            from ccnord_usd.atomic import atomic_write_bytes

            path = self._shared_dir / f"{SHARED_TEXTURE_PREFIX}{asset_id}.npy"
            try:
                tex = np.load(path, allow_pickle=False)
            except (OSError, ValueError):  # not built yet (or unreadable): build it and share it
                tex = self._pool.texture(asset_id)
                buffer = io.BytesIO()
                np.save(buffer, tex, allow_pickle=False)
                atomic_write_bytes(path, buffer.getvalue())
            self._shared[asset_id] = tex
        return tex


def remove_shared_textures(dataset_dir: Path) -> None:
    """Delete the shared texture files of a chunked generation (:class:`SharedTexturePool`)."""
    folder = shared_texture_dir(dataset_dir)
    if folder.is_dir():
        for path in folder.glob(f"{SHARED_TEXTURE_PREFIX}*.npy"):
            path.unlink(missing_ok=True)


def _generate_chunk(job: _ChunkJob) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """Generate one chunk (runs in a worker; idempotent: a rerun writes the same bytes again)."""
    import json

    key = json.dumps([job.spec.to_json(), job.dataset_dir], sort_keys=True)
    pool = _WORKER_POOLS.get(key)
    if pool is None:
        _WORKER_POOLS.clear()
        from ccnord_usd.scene.pool import AssetPool

        pool = _WORKER_POOLS[key] = SharedTexturePool(AssetPool(job.spec), shared_texture_dir(Path(job.dataset_dir)))
    d = Path(job.dataset_dir)
    entries: list[dict[str, Any]] = []
    hashes: dict[str, str] = {}
    for index in range(job.start, job.stop):
        entry, written = _generate_one(d, job.spec, pool, job.catalogue, index, hashes, reuse_on_disk=True)
        hashes.update(written)
        entries.append(entry)
    return entries, hashes


def chunk_bounds(scenes: int, workers: int, *, per_worker: int = 8, largest: int = 50) -> list[tuple[int, int]]:
    """Split ``range(scenes)`` into chunks: about ``per_worker`` per worker, at most ``largest`` scenes each."""
    size = max(1, min(largest, -(-scenes // max(1, workers * per_worker))))
    return [(a, min(scenes, a + size)) for a in range(0, scenes, size)]


def _generate_chunked(d: Path, spec: DatasetSpec, catalogue: Catalogue, files: dict[str, str], *,
                      workers: int | None, scheduler: str | None, executor: Any | None, quiet: bool,
                      progress_label: str) -> list[dict[str, Any]]:
    """Generate every scene in chunks through an executor; adds the hashes to ``files``."""
    from ccnord_usd.render.executor import make_executor

    ex = executor if executor is not None else make_executor(workers, scheduler)
    try:
        bounds = chunk_bounds(spec.scenes, ex.workers)
        jobs = [_ChunkJob(str(d.resolve()), spec, catalogue, a, b) for a, b in bounds]
        by_chunk: dict[int, list[dict[str, Any]]] = {}
        try:
            for j, (entries, hashes) in progress(ex.map_unordered(_generate_chunk, jobs), total=len(jobs),
                                                 desc=progress_label, quiet=quiet):
                by_chunk[j] = entries
                files.update(hashes)
        except BrokenProcessPool as exc:  # a pool worker died, or a Dask task's workers kept dying
            raise InputError(f"{d}: a worker process died (crashed or was killed) during generation; "
                             "rerun with --force") from exc
    finally:
        if executor is None:
            ex.close()
        remove_shared_textures(d)
    return [entry for j in range(len(jobs)) for entry in by_chunk[j]]
