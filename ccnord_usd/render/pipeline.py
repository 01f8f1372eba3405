"""Render a dataset (or one stage) with any backend: images, ground truth, hashes, resume.

Storage model.  With one light and RGB transport every variant's image is exactly
``canonical * L / L_canonical`` plus its stage's seeded noise
(:func:`ccnord_usd.render.relight.derive_variant`), so by default (strategy ``relight``) a scene
stores only what needs the renderer: its ``canonical`` image, and the complete ground truth of
every selected variant (colour, noise variance and seed).  The other variants are *derived*:
read through :func:`ccnord_usd.open_dataset`, exported with ``ccnord export``, or written as
files with ``--materialize``; a derived image is bit-identical to the file ``--materialize``
writes (same function, same noise).  ``--strategy render`` renders and stores every variant.

Layout written by :func:`render_dataset` for backend ``<b>``::

    DIR/renders/<b>/scene_NNNNN/canonical.exr   linear float32 RGB OpenEXR (ZSTD, lossless), header below
    DIR/renders/<b>/scene_NNNNN/<variant>.exr   only with --materialize or --strategy render
    DIR/renders/<b>/scene_NNNNN/record.json     what was written or derived for the scene (resume record)
    DIR/renders/<b>/ground_truth.csv            scene,variant,file,r,g,b,noise_variance,noise_seed
    DIR/renders/<b>/images.json                 SHA-256 of every stored file, derived variants (also given to the manifest)

``ground_truth.csv`` has one row per variant, stored or derived, and keeps its columns; ``file``
is the stored file (relative to ``DIR``) or empty (:data:`DERIVED_FILE`) for a derived variant,
so a reader that needs files fails loudly instead of reading the wrong image.  ``images.json``
(and the manifest's ``renders.<b>``) holds ``images`` (path -> SHA-256 of every stored file),
``derived`` (per scene: the base file and, per derived variant, the SHA-256 of its
:func:`ccnord_usd.render.relight.derivation_probe`) and the ground truth's SHA-256.

Paths inside ``ground_truth.csv``, ``images.json`` and ``record.json`` are relative to the
dataset folder ``DIR`` (``renders/<b>/scene_NNNNN/<variant>.exr``), as in the manifest's
``renders`` section (:func:`ccnord_usd.manifest.record_renders`).  Every file is written atomically (temporary ``.tmp-*`` name, then rename),
so a run killed at any point leaves complete files and temporaries only; the next run deletes
the temporaries, skips every image whose ``record.json`` entry matches the job (same backend and
versions, options, strategy, stage file, colour and noise) and whose file still has the recorded
SHA-256, renders the rest and ends with the same bytes as an uninterrupted run.

EXR header attributes (strings): ``ccnord:scene``, ``ccnord:variant``, ``ccnord:illuminant``
(``"r g b"``), ``ccnord:noise_variance`` (``"0"`` for a clean image), ``ccnord:noise_seed``
(``""`` for a clean image), ``ccnord:backend``, ``ccnord:strategy``, ``ccnord:options`` (JSON of
the render options), plus the ``chromaticities`` of linear Rec.709 / D65 from
:func:`ccnord_usd.exr.write_exr`.

Strategies: ``relight`` renders the ``canonical`` variant once per scene and derives every
variant as ``canonical * L / L_canonical`` (:mod:`ccnord_usd.render.relight`); ``render`` renders
every variant with its own light colour.  Noise (:mod:`ccnord_usd.render.noise`) is added
afterwards, in both strategies, to exactly the variants whose composed stage has
``CCNordNoiseAPI``.
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import importlib
import io
import json
import re
import time
from collections.abc import Callable, Iterable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ccnord_usd.hashing import sha256_file
from ccnord_usd.dataset_files import check_stages_match_manifest
from ccnord_usd.preflight import check_finite_non_negative, check_writable_folder
from ccnord_usd.stage_deps import checked_stage_sha256
from ccnord_usd.atomic import atomic_write_text, remove_stale_temporaries
from ccnord_usd.errors import InputError
from ccnord_usd.render.executor import ProcessExecutor, SerialExecutor, make_executor, worker_backend
from ccnord_usd.render.jobs import (
    CANONICAL,
    STRATEGIES,
    SceneJob,
    VariantSelection,
    VariantSpec,
    open_stage_for_reading,
    parse_variant_selection,
    read_current_variant,
    read_variant_specs,
    resolve_variants,
    stage_variant_names,
)
from render_backends.base import BackendError, RenderOptions, available_backends, get_backend

#: Stage files of a dataset: ``DIR/stages/scene_NNNNN.usd[a|c]``.
SCENE_STAGE = re.compile(r"^(scene_\d+)\.usd[ac]?$")

#: Name of the per-scene resume record.
RECORD_NAME = "record.json"

#: Version of record.json / images.json; part of every resume key.
RECORD_FORMAT = 1

#: Version of the storage model in images.json (2: derived variants are not stored).
STORAGE_FORMAT = 2

#: ``ground_truth.csv``'s ``file`` value of a derived variant (no file; see the module docstring).
DERIVED_FILE = ""

#: Lossless EXR compression of a dataset's stored images: ZSTD (OpenEXR >= 3.4) is 9.7 MB against
#: ZIP's 15.1 MB for a 1400x965 canonical render and reads about twice as fast; ``ccnord export``
#: and ``render-stage`` write ZIP, readable by every OpenEXR version.
STORED_COMPRESSION = "zstd"

CSV_COLUMNS = ("scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed")


class RenderFailed(BackendError):
    """A backend failed on one scene and variant (the message names both)."""


# --------------------------------------------------------------------------- backends


def load_backend_class(name: str) -> type:
    """The backend class for ``name``: a registered entry point, or ``package.module:Class``.

    Raises
    ------
    InputError
        For an unknown name (listing the registered ones) or a backend that fails to import.
    """
    try:
        if ":" in name:
            module_name, _, attr = name.partition(":")
            return getattr(importlib.import_module(module_name), attr)
        return get_backend(name)
    except KeyError:
        registered = ", ".join(available_backends()) or "none"
        raise InputError(f"unknown backend {name!r} (registered: {registered})") from None
    except (ImportError, AttributeError) as exc:
        raise InputError(f"backend {name!r} cannot be loaded: {exc}") from exc


def _new_backend(name: str) -> Any:
    try:
        return load_backend_class(name)()
    except InputError:
        raise
    except BackendError:
        raise
    except Exception as exc:  # a constructor failing (no GL driver, no Blender) names itself
        raise BackendError(f"backend {name!r} failed to start: {exc}") from exc


def backend_for(name: str) -> Any:
    """The calling process's instance of backend ``name`` (one per process, see executor)."""
    return worker_backend(name, lambda: _new_backend(name))


def options_from_dict(options: dict) -> RenderOptions:
    """:class:`RenderOptions` from its plain-dict form (as carried by a :class:`SceneJob`)."""
    values = dict(options)
    if values.get("resolution") is not None:
        values["resolution"] = tuple(int(v) for v in values["resolution"])
    return RenderOptions(**values)


def options_to_dict(options: RenderOptions) -> dict:
    """Plain, JSON-able dict of ``options`` (resolution as a list or None)."""
    d = dataclasses.asdict(options)
    if d.get("resolution") is not None:
        d["resolution"] = [int(v) for v in d["resolution"]]
    d["extra"] = dict(sorted(d.get("extra", {}).items()))
    return d


# --------------------------------------------------------------------------- small helpers


def format_float32(value: float) -> str:
    """Shortest decimal that reads back as the same float32 (colours are authored as float3).

    Independent of numpy's global print options: importing colour-science sets
    ``legacy="1.13"``, under which ``str(np.float32(x))`` keeps only 6 digits and no longer
    reads back as the same float32 (a derived image would then differ in the last bit).
    """
    with np.printoptions(legacy=False):
        return str(np.float32(value))


def format_rgb(rgb: Iterable[float]) -> str:
    """``"r g b"`` with :func:`format_float32` values."""
    return " ".join(format_float32(c) for c in rgb)


def _json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, indent=1, ensure_ascii=True) + "\n"


def image_attributes(scene: str, spec: VariantSpec, backend: str, strategy: str, options: dict) -> dict[str, str]:
    """The ``ccnord:`` header attributes of one image."""
    return {
        "ccnord:scene": scene,
        "ccnord:variant": spec.name,
        "ccnord:illuminant": format_rgb(spec.rgb),
        "ccnord:noise_variance": repr(float(spec.noise_variance)) if spec.noisy else "0",
        "ccnord:noise_seed": str(int(spec.noise_seed)) if spec.noisy else "",
        "ccnord:backend": backend,
        "ccnord:strategy": strategy,
        "ccnord:options": json.dumps(options, sort_keys=True, separators=(",", ":")),
    }


def finish_image(image: np.ndarray, spec: VariantSpec) -> np.ndarray:
    """The image as written: float32, with the variant's noise added when it is noisy."""
    from ccnord_usd.render.noise import add_noise

    img = np.ascontiguousarray(image, dtype=np.float32)
    if spec.noisy:
        img = add_noise(img, float(spec.noise_variance), int(spec.noise_seed))
    return img


# --------------------------------------------------------------------------- planning


def discover_stages(dataset_dir: str | Path) -> list[tuple[str, Path]]:
    """``(scene name, stage path)`` of every ``DIR/stages/scene_NNNNN.usd[a|c]``, sorted by name.

    Raises
    ------
    InputError
        When ``DIR/stages`` is missing or holds no scene stage.
    """
    stages_dir = Path(dataset_dir) / "stages"
    if not stages_dir.is_dir():
        raise InputError(f"{stages_dir}: no stages folder (is {dataset_dir} a dataset made by 'ccnord generate'?)")
    found: dict[str, Path] = {}
    for p in sorted(stages_dir.iterdir()):
        m = SCENE_STAGE.match(p.name)
        if m and p.is_file():
            if m.group(1) in found:
                raise InputError(f"{p}: scene {m.group(1)} has two stage files ({found[m.group(1)].name}, {p.name})")
            found[m.group(1)] = p.resolve()
    if not found:
        raise InputError(f"{stages_dir}: no scene stages (scene_NNNNN.usda)")
    return sorted(found.items())


def plan_scene(
    scene: str,
    stage_path: Path,
    out_dir: Path,
    selection: VariantSelection,
    strategy: str,
    backend: str,
    options: dict,
    materialize: bool = False,
    passes: tuple[str, ...] = (),
) -> SceneJob:
    """The job of one scene: its selected variants with colours and noise read from the stage
    (``passes``: intrinsic passes to write, :mod:`ccnord_usd.render.passes`)."""
    where = str(stage_path)
    composed_sha256 = checked_stage_sha256(stage_path)  # every layer and asset resolves and reads (issue 10)
    stage = open_stage_for_reading(stage_path)
    names = stage_variant_names(stage, where)
    if not names:
        raise InputError(f"{where}: default prim has no 'illuminant' variant set")
    chosen = resolve_variants(selection, names, where)
    base: VariantSpec | None = None
    if strategy == "relight":
        if CANONICAL not in names:
            raise InputError(f"{where}: no {CANONICAL!r} variant to relight from (use --strategy render)")
        specs = read_variant_specs(stage, (CANONICAL, *[n for n in chosen if n != CANONICAL]), where)
        base = specs[0]
        from ccnord_usd.render.relight import relight_ratio

        for spec in specs:
            relight_ratio(base.rgb, spec.rgb, where)  # fails early for a canonical colour with a 0 channel
        specs = tuple(s for s in specs if s.name in chosen)
        specs = tuple(sorted(specs, key=lambda s: chosen.index(s.name)))
    else:
        specs = read_variant_specs(stage, chosen, where)
    return SceneJob(
        scene=scene,
        stage_path=str(stage_path),
        out_dir=str(out_dir),
        variants=specs,
        base=base,
        strategy=strategy,
        backend=backend,
        options=options,
        stage_sha256=composed_sha256,
        materialize=bool(materialize) or strategy != "relight",
        passes=tuple(passes),
    )


@dataclass(frozen=True)
class PlanChunk:
    """Scenes whose jobs one worker plans (:func:`plan_scenes`): what :func:`plan_scene` needs."""

    scenes: tuple[tuple[str, str], ...]  # (scene name, stage path)
    folder: str
    selection: VariantSelection
    strategy: str
    backend: str
    options: dict
    materialize: bool = False
    passes: tuple[str, ...] = ()


def plan_chunk(chunk: PlanChunk) -> list[SceneJob]:
    """The jobs of a chunk's scenes, in its order (the function executors map in :func:`plan_scenes`)."""
    folder = Path(chunk.folder)
    return [plan_scene(scene, Path(path), folder / scene, chunk.selection, chunk.strategy, chunk.backend,
                       chunk.options, chunk.materialize, chunk.passes) for scene, path in chunk.scenes]


def _plan_chunk_or_error(chunk: PlanChunk) -> list[SceneJob] | InputError:
    """:func:`plan_chunk`, with a refused stage returned instead of raised (the caller picks the first)."""
    try:
        return plan_chunk(chunk)
    except InputError as exc:
        return exc


#: Planning chunks per worker in :func:`plan_scenes`: few tasks (a Dask task costs about 10 ms,
#: a scene's plan 20-30 ms), enough that the workers finish at about the same time.
PLAN_CHUNKS_PER_WORKER = 2


def plan_scenes(stages: list[tuple[str, Path]], folder: Path, selection: VariantSelection, strategy: str,
                backend: str, options: dict, materialize: bool = False, passes: tuple[str, ...] = (),
                executor: Any | None = None) -> list[SceneJob]:
    """The job of every scene (:func:`plan_scene`), in ``stages`` order; planned by ``executor``'s workers.

    Planning opens every stage, composes each selected variant and hashes the stage with its
    layers and assets (20-30 ms per generated scene).  With an executor of more than one worker
    the scenes are planned in chunks in the workers, a phase of its own before any render, so
    that this process's serial share of a run shrinks and a bad stage is still refused before
    anything is rendered.  The jobs are those planned here, value for value (pure functions of
    the stage files), so the outputs do not change.

    Raises
    ------
    InputError
        For the first stage in ``stages`` order that cannot be planned (the same message for any
        worker count).
    RenderFailed
        When a worker process dies while planning.
    """
    common = dict(folder=str(folder), selection=selection, strategy=strategy, backend=backend, options=options,
                  materialize=bool(materialize), passes=tuple(passes))
    workers = int(getattr(executor, "workers", 1) or 1)
    if executor is None or workers < 2 or len(stages) < 2:
        return plan_chunk(PlanChunk(scenes=tuple((s, str(p)) for s, p in stages), **common))
    size = max(1, -(-len(stages) // (workers * PLAN_CHUNKS_PER_WORKER)))
    chunks = [PlanChunk(scenes=tuple((s, str(p)) for s, p in stages[a:a + size]), **common)
              for a in range(0, len(stages), size)]
    planned: dict[int, list[SceneJob] | InputError] = {}
    try:
        for index, jobs in executor.map_unordered(_plan_chunk_or_error, chunks):
            planned[index] = jobs
    except BrokenProcessPool as exc:
        raise RenderFailed(f"{folder}: a worker process died (crashed or was killed) while planning the scenes; rerun") from exc
    out: list[SceneJob] = []
    for index in range(len(chunks)):
        result = planned[index]
        if isinstance(result, InputError):
            raise result  # the first refused stage in scene order, whatever the workers
        out.extend(result)
    return out


# --------------------------------------------------------------------------- one scene (worker side)


@dataclass
class SceneResult:
    """What a worker reports for one scene.

    Attributes
    ----------
    scene
        Scene name.
    record
        The scene's merged resume record (as written to ``record.json``).
    written, skipped
        Variants rendered and written in this run / found finished and skipped.
    versions
        The backend's :meth:`versions`.
    seconds
        Wall time split into ``render`` (backend), ``derive`` (relight + noise), ``write``
        (EXR write + hash) and ``check`` (hashing existing files).
    """

    scene: str
    record: dict
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    versions: dict[str, str] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)


def resume_key(job: SceneJob, spec: VariantSpec, versions: dict[str, str]) -> str:
    """SHA-256 of everything that determines one image's bytes (compared on resume)."""
    payload = {
        "format": RECORD_FORMAT,
        "backend": job.backend,
        "versions": dict(sorted(versions.items())),
        "options": job.options,
        "strategy": job.strategy,
        "stage_sha256": job.stage_sha256,
        "variant": _spec_dict(spec),
        "base": _spec_dict(job.base) if job.base is not None else None,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode("utf-8")).hexdigest()


def _spec_dict(spec: VariantSpec) -> dict:
    """``asdict(spec)`` without an empty ``lights_rgb`` (single-light keys keep their bytes, issue 14).

    Built from the fields directly: ``dataclasses.asdict`` deep-copies every tuple, which was
    most of a key's cost (26 keys per scene); the JSON of the key is the same (tuples and their
    copies both write as lists).
    """
    d = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
    if not d.get("lights_rgb"):
        d.pop("lights_rgb", None)
    return d


def stored_file_ok(entry: dict | None, key: str, path: Path) -> bool:
    """The resume check of one stored file a scene's record claims (a variant image, a per-light render).

    True only when the record entry has this resume ``key`` and the file exists with the entry's
    SHA-256 (a file of another size, header or pixels fails it; such a file is rendered again).
    """
    return bool(entry) and entry.get("key") == key and path.is_file() and sha256_file(path) == entry.get("sha256")


def light_render_key(job: SceneJob, versions: dict[str, str], k: int) -> str:
    """The resume key of light ``k``'s white render of a multi-light scene."""
    assert job.base is not None
    return hashlib.sha256(f"{resume_key(job, job.base, versions)}:light:{k}".encode()).hexdigest()


def _multi_light(job: SceneJob) -> bool:
    """True for a ``relight`` job of a multi-light stage (issue 14: per-light renders, then mixing)."""
    return job.strategy == "relight" and job.base is not None and len(job.base.lights_rgb) > 1


def _light_renders(backend: Any, job: SceneJob, options: RenderOptions, out_dir: Path, versions: dict[str, str],
                   prior: dict, backend_label: str, seconds: dict[str, float]) -> tuple[list[np.ndarray], dict[str, dict]]:
    """The white render of each light alone (issue 14), read back when its record entry and file
    match, else rendered through a solo layer (:func:`ccnord_usd.render.mixing.write_solo_layer`)
    and written as ``canonical_light<k>.exr``.  Returns the images and their record entries."""
    import tempfile

    from ccnord_usd.exr import read_exr, write_exr
    from ccnord_usd.render.mixing import light_render_name, scene_light_paths, write_solo_layer

    assert job.base is not None
    paths = scene_light_paths(open_stage_for_reading(job.stage_path))
    white = VariantSpec(name=job.base.name, rgb=(1.0, 1.0, 1.0))
    images: list[np.ndarray] = []
    entries: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="ccnord-solo-") as tmp:
        for k in range(len(paths)):
            name = light_render_name(k)
            path = out_dir / f"{name}.exr"
            key = light_render_key(job, versions, k)
            entry = dict(prior.get(name, {}))
            t0 = time.perf_counter()
            if stored_file_ok(entry, key, path):
                images.append(np.ascontiguousarray(read_exr(path)[0], dtype=np.float32))
                seconds["check"] += time.perf_counter() - t0
            else:
                solo = write_solo_layer(job.stage_path, paths, k, Path(tmp) / f"{job.scene}_light{k}.usda")
                image = _render(backend, dataclasses.replace(job, stage_path=str(solo)), job.base.name, options)
                seconds["render"] += time.perf_counter() - t0
                t0 = time.perf_counter()
                spec = dataclasses.replace(white, name=name)
                write_exr(path, image, image_attributes(job.scene, spec, backend_label, job.strategy, job.options),
                          compression=STORED_COMPRESSION)
                entry = {"file": f"renders/{backend_label}/{job.scene}/{name}.exr", "sha256": sha256_file(path),
                         "key": key, "light": paths[k]}
                seconds["write"] += time.perf_counter() - t0
                images.append(image)
            entries[name] = entry
    return images, entries


def read_record(out_dir: Path) -> dict:
    """The scene's ``record.json`` (an empty record when missing or unreadable)."""
    try:
        record = json.loads((out_dir / RECORD_NAME).read_text(encoding="utf-8"))
        if isinstance(record, dict) and isinstance(record.get("images"), dict):
            return record
    except (OSError, ValueError):
        pass
    return {"images": {}}


def _render(backend: Any, job: SceneJob, variant: str, options: RenderOptions) -> np.ndarray:
    shown = variant if variant is not None else "(the stage's own selection)"  # no 'variant None' in messages
    try:
        image = backend.render(Path(job.stage_path), variant, options)
    except (BackendError, ValueError, RuntimeError, OSError) as exc:
        message = " ".join(str(exc).split())
        raise RenderFailed(f"{job.stage_path}: scene {job.scene} variant {shown}: {message}") from exc
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise RenderFailed(f"{job.stage_path}: scene {job.scene} variant {shown}: backend returned shape {image.shape}, not (H, W, 3)")
    image = np.ascontiguousarray(image, dtype=np.float32)
    check_finite_non_negative(image, f"{job.stage_path}: scene {job.scene} variant {shown}")  # every backend (issue 10)
    return image


def run_scene_job(job: SceneJob) -> SceneResult:
    """Make the files and ground-truth entries of one scene (the function executors map over jobs).

    Stored variants (:attr:`SceneJob.stored_names`): skipped when their record entry matches
    and the file hash checks, else rendered (``relight``: the base once, the others derived
    from it; ``render``: one render per variant), given noise and written atomically, the
    merged ``record.json`` after each file.  Derived variants (``relight`` without
    ``materialize``) get a record entry only: no file, the base file's hash and the
    :func:`ccnord_usd.render.relight.derivation_probe` of their colour and noise.  Files of
    variants that a previous ``--materialize`` run wrote and that are now derived are removed
    (the folder then holds exactly what a fresh run writes).
    """
    from ccnord_usd.exr import write_exr
    from ccnord_usd.render.relight import derivation_probe, derive_variant

    out_dir = job.out_path
    backend = backend_for(job.backend)
    versions = {str(k): str(v) for k, v in dict(backend.versions()).items()}
    backend_label = str(getattr(backend, "name", job.backend))
    options = options_from_dict(job.options)
    seconds = {"render": 0.0, "derive": 0.0, "write": 0.0, "check": 0.0}
    prior = read_record(out_dir)
    entries: dict[str, dict] = dict(prior.get("images", {}))
    result = SceneResult(scene=job.scene, record={}, versions=versions, seconds=seconds)

    todo: list[tuple[VariantSpec, str]] = []
    t0 = time.perf_counter()
    for spec in job.stored_specs:
        key = resume_key(job, spec, versions)
        entry = entries.get(spec.name)
        path = out_dir / f"{spec.name}.exr"
        if entry and entry.get("file") and stored_file_ok(entry, key, path):
            result.skipped.append(spec.name)
        else:
            todo.append((spec, key))
    seconds["check"] += time.perf_counter() - t0

    base_image: np.ndarray | None = None
    multi = _multi_light(job)
    lights: dict[str, dict] = dict(prior.get("light_renders", {})) if multi else {}
    light_images: list[np.ndarray] | None = None
    if multi:
        from ccnord_usd.render.mixing import derive_mixed, light_render_name

        names = [light_render_name(k) for k in range(len(job.base.lights_rgb))]
        t0 = time.perf_counter()
        # every per-light render gets the canonical's check (key and hash), not only a look for the file
        lights_ok = all(stored_file_ok(lights.get(n), light_render_key(job, versions, k), out_dir / f"{n}.exr")
                        for k, n in enumerate(names))
        seconds["check"] += time.perf_counter() - t0
        if not lights_ok:
            todo = [(spec, resume_key(job, spec, versions)) for spec in job.stored_specs]  # re-derive from new renders
            result.skipped.clear()
    for spec, key in todo:
        t0 = time.perf_counter()
        if multi:
            if light_images is None:
                light_images, lights = _light_renders(backend, job, options, out_dir, versions, lights, backend_label, seconds)
                t0 = time.perf_counter()
            image = derive_mixed(light_images, spec.lights_rgb, spec.noise_variance if spec.noisy else None, spec.noise_seed)
        elif job.strategy == "relight":
            assert job.base is not None
            if base_image is None:
                base_image = _render(backend, job, job.base.name, options)
                seconds["render"] += time.perf_counter() - t0
                t0 = time.perf_counter()
            image = derive_variant(base_image, job.base.rgb, spec.rgb, spec.noise_variance if spec.noisy else None, spec.noise_seed, job.stage_path)
        else:
            image = finish_image(_render(backend, job, spec.name, options), spec)
            seconds["render"] += time.perf_counter() - t0
            t0 = time.perf_counter()
        seconds["derive"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        path = out_dir / f"{spec.name}.exr"
        write_exr(path, image, image_attributes(job.scene, spec, backend_label, job.strategy, job.options), compression=STORED_COMPRESSION)
        entries[spec.name] = {
            "file": f"renders/{backend_label}/{job.scene}/{spec.name}.exr",
            "sha256": sha256_file(path),
            "key": key,
            **_spec_fields(spec),
            "strategy": job.strategy,
        }
        # The record follows every image, so a run killed mid-scene keeps what it finished.
        record = _scene_record(job, out_dir, entries, lights)
        atomic_write_text(out_dir / RECORD_NAME, _json(record))
        seconds["write"] += time.perf_counter() - t0
        result.written.append(spec.name)

    t0 = time.perf_counter()
    derived = job.derived_specs
    if derived:
        assert job.base is not None
        base_entry = entries[job.base.name]
        for spec in derived:
            old = entries.get(spec.name)
            if old and old.get("file") and (out_dir / f"{spec.name}.exr").is_file():
                (out_dir / f"{spec.name}.exr").unlink()  # a materialized copy that is now derived
            entries[spec.name] = {
                "file": "",
                "derived_from": job.base.name,
                "base_sha256": base_entry["sha256"],
                "probe_sha256": _probe(job, spec),
                "key": resume_key(job, spec, versions),
                **_spec_fields(spec),
                "strategy": job.strategy,
            }
    seconds["derive"] += time.perf_counter() - t0

    record = _scene_record(job, out_dir, entries, lights)
    if job.passes or prior.get("passes"):  # intrinsic passes (issue 14; ccnord_usd.render.passes)
        from ccnord_usd.render.passes import finish_scene_passes

        record = finish_scene_passes(job, backend, versions, prior, record, seconds, base_image)
    if record != prior or result.written:  # the record written after each image lacks the passes section
        atomic_write_text(out_dir / RECORD_NAME, _json(record))
    result.record = record
    return result


def _probe(job: SceneJob, spec: VariantSpec) -> str:
    """The derivation probe of a derived variant: relighting's, or mixing's for a multi-light job."""
    noise = spec.noise_variance if spec.noisy else None
    if _multi_light(job):
        from ccnord_usd.render.mixing import mixing_probe

        return mixing_probe(spec.lights_rgb, noise, spec.noise_seed)
    from ccnord_usd.render.relight import derivation_probe

    assert job.base is not None
    return derivation_probe(job.base.rgb, spec.rgb, noise, spec.noise_seed)


def _spec_fields(spec: VariantSpec) -> dict[str, Any]:
    fields = {
        "rgb": [format_float32(c) for c in spec.rgb],
        "noise_variance": repr(float(spec.noise_variance)) if spec.noisy else "0",
        "noise_seed": str(int(spec.noise_seed)) if spec.noisy else "",
    }
    if spec.lights_rgb:  # issue 14; absent for one light (records keep their bytes)
        fields["lights_rgb"] = [[format_float32(c) for c in rgb] for rgb in spec.lights_rgb]
    return fields


def _scene_record(job: SceneJob, out_dir: Path, entries: dict[str, dict], lights: dict[str, dict] | None = None) -> dict:
    """A scene's record.

    Stored entries of variants not in this run are kept only while their files exist; derived
    entries only while the base they were derived from is stored with the same hash.
    """
    kept: dict[str, dict] = {}
    for n, e in entries.items():
        if e.get("file"):
            if (out_dir / f"{n}.exr").is_file():
                kept[n] = e
    for n, e in entries.items():
        if not e.get("file"):
            base = kept.get(str(e.get("derived_from")))
            if base is not None and base.get("sha256") == e.get("base_sha256"):
                kept[n] = e
    record = {"format": RECORD_FORMAT, "scene": job.scene, "images": dict(sorted(kept.items()))}
    if lights:  # issue 14: the per-light white renders the images derive from
        record["light_renders"] = {n: e for n, e in sorted(lights.items()) if (out_dir / f"{n}.exr").is_file()}
    return record


# --------------------------------------------------------------------------- dataset outputs


def ground_truth_csv(records: Iterable[dict]) -> str:
    """``ground_truth.csv`` text from scene records: one row per image, sorted by (scene, variant)."""
    rows = []
    multi = any(e.get("lights_rgb") for record in records for e in record["images"].values())
    for record in records:
        for variant, e in record["images"].items():
            row = (record["scene"], variant, e["file"], *e["rgb"], e["noise_variance"], e["noise_seed"])
            if multi:  # issue 14: every light's colour, "r g b;r g b" (the column only in multi-light datasets)
                row += (";".join(" ".join(rgb) for rgb in e.get("lights_rgb", [e["rgb"]])),)
            rows.append(row)
    rows.sort(key=lambda r: (r[0], r[1]))
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS + (("lights",) if multi else ()))
    writer.writerows(rows)
    return buf.getvalue()


def derived_section(records: Iterable[dict], backend_name: str) -> dict[str, dict]:
    """The ``derived`` section of images.json / the manifest: per scene, the stored base and each
    derived variant's :func:`ccnord_usd.render.relight.derivation_probe` digest."""
    out: dict[str, dict] = {}
    for record in records:
        derived = {n: e for n, e in record["images"].items() if not e.get("file")}
        if not derived:
            continue
        bases = sorted({str(e["derived_from"]) for e in derived.values()})
        base = bases[0]
        out[record["scene"]] = {
            "from": f"renders/{backend_name}/{record['scene']}/{base}.exr",
            "variants": {n: e["probe_sha256"] for n, e in sorted(derived.items())},
        }
    return dict(sorted(out.items()))


@dataclass
class RenderSummary:
    """Outcome of :func:`render_dataset` (``--json`` prints it)."""

    dataset: str
    backend: str
    folder: str
    strategy: str
    scenes: int
    images_written: int
    images_skipped: int
    images_derived: int
    temporaries_removed: int
    ground_truth: str
    images_json: str
    manifest_updated: bool
    versions: dict[str, str]
    seconds: dict[str, float]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def run_scene_jobs(fn: Callable[[Any], Any], jobs: list, folder: Path, *, workers: int | None, scheduler: str | None,
                   executor: Any | None, desc: str, quiet: bool,
                   on_result: Callable[[Any], None] | None = None, close_executor: bool = False) -> dict[str, Any]:
    """Run ``fn`` over the scene ``jobs`` (results with a ``scene`` attribute) with a progress bar; ``{scene: result}``.

    ``executor`` None makes one for ``workers``/``scheduler`` and closes it; ``close_executor``
    treats a given executor the same way (the caller made it for this run).  A dead worker process is
    :class:`RenderFailed` naming ``folder``; after an interrupt (Ctrl-C, SIGTERM) the temporaries left in
    ``folder`` by this run's own local workers are removed once they have stopped.
    """
    from ccnord_usd.progress import progress

    own_executor = executor is None or close_executor
    ex = make_executor(workers, scheduler) if executor is None else executor
    results: dict[str, Any] = {}
    interrupted = False
    try:
        for _, res in progress(ex.map_unordered(fn, jobs), total=len(jobs), desc=desc, quiet=quiet):
            results[res.scene] = res
            if on_result is not None:
                on_result(res)
    except BrokenProcessPool as exc:
        raise RenderFailed(f"{folder}: a worker process died (crashed or was killed) after {len(results)} of {len(jobs)} scenes; rerun to resume") from exc
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM (cli_errors.Terminated)
        interrupted = True
        raise
    finally:
        if own_executor:
            ex.close()
        if interrupted and own_executor and isinstance(ex, (SerialExecutor, ProcessExecutor)) and folder.is_dir():
            # The local workers have stopped (close waits for them) and the folder is locked: any
            # temporary left now is an orphan of this run.
            remove_stale_temporaries(folder)
    return results


def summed_seconds(results: Iterable[Any], keys: tuple[str, ...] = ()) -> dict[str, float]:
    """Each timing key of the results' ``seconds`` dicts summed over the results (``keys`` first, at 0 when absent)."""
    total = {k: 0.0 for k in keys}
    for res in results:
        for k, v in res.seconds.items():
            total[k] = total.get(k, 0.0) + v
    return total


def _record_in_manifest(dataset_dir: Path, backend_name: str, record: dict) -> bool:
    """Give ``record`` to ``ccnord_usd.manifest.record_renders`` when the lead's module has it."""
    try:
        manifest = importlib.import_module("ccnord_usd.manifest")
    except ModuleNotFoundError as exc:
        if exc.name == "ccnord_usd.manifest":
            return False
        raise
    fn = getattr(manifest, "record_renders", None)
    if fn is None or not (dataset_dir / getattr(manifest, "MANIFEST_NAME", "manifest.json")).is_file():
        return False  # a folder of hand-made stages has no manifest
    fn(dataset_dir, backend_name, record)
    return True


def render_dataset(
    dataset_dir: str | Path,
    backend: str = "vtk",
    variants: str = "all",
    strategy: str = "relight",
    options: RenderOptions | None = None,
    workers: int | None = None,
    quiet: bool = False,
    executor: Any | None = None,
    on_scene: Callable[[SceneResult], None] | None = None,
    materialize: bool = False,
    scheduler: str | None = None,
    passes: str | tuple[str, ...] | None = None,
) -> RenderSummary:
    """Render every scene stage of a dataset and write images, ground truth and hashes.

    Parameters
    ----------
    dataset_dir
        Dataset folder with ``stages/scene_NNNNN.usda``.
    backend
        Registered backend name (or ``package.module:Class``).
    variants
        Variant selection (``all``, ``canonical``, ``cluster``, ``offctc``, names, comma-separated).
    strategy
        ``relight`` or ``render``.
    options
        Render options (defaults of :class:`RenderOptions`).
    workers
        Worker processes (None: ``os.cpu_count()``; 1: in this process).  Ignored when
        ``executor`` is given.
    quiet
        No progress bar.
    executor
        An :class:`ccnord_usd.render.executor.Executor` to use instead of making one.
    on_scene
        Called in this process with each finished scene's result.
    materialize
        Also write the file of every derived variant (``relight``; ``render`` always writes
        every variant).  Without it a scene stores only its canonical image.
    scheduler
        Run the scene jobs on Dask: ``"local"`` (a ``LocalCluster`` of ``workers`` processes) or a
        scheduler address ``tcp://HOST:PORT`` (see :func:`ccnord_usd.render.executor.make_executor`).
        Ignored when ``executor`` is given.
    passes
        Intrinsic passes to write per scene (``--passes``: names, ``all`` or None for none;
        :mod:`ccnord_usd.render.passes`).  None writes exactly what a render wrote before.

    Raises
    ------
    InputError
        For a missing ``stages`` folder, an unknown backend or strategy, a bad variant list or a
        stage that cannot be read (all before anything is rendered).
    RenderFailed
        When a backend fails; images finished before stay, and a rerun resumes.
    """
    t_start = time.perf_counter()
    dataset = Path(dataset_dir).resolve()
    if strategy not in STRATEGIES:
        raise InputError(f"unknown strategy {strategy!r} (use {' or '.join(STRATEGIES)})")
    selection = parse_variant_selection(variants)
    stages = discover_stages(dataset)
    check_stages_match_manifest(dataset, stages)  # a readable manifest listing exactly these stages (issue 10)
    backend_cls = load_backend_class(backend)
    backend_name = str(getattr(backend_cls, "name", backend))
    if not re.match(r"^[A-Za-z0-9_.\-]+$", backend_name):
        raise InputError(f"backend {backend!r} has an unusable name {backend_name!r}")
    opts = options_to_dict(options or RenderOptions())
    folder = dataset / "renders" / backend_name
    from ccnord_usd.render.passes import parse_passes_option, pass_files

    pass_names = parse_passes_option(passes) if isinstance(passes, str) or passes is None else parse_passes_option(",".join(passes))
    own_executor = executor is None
    ex = make_executor(workers, scheduler) if own_executor else executor
    try:  # the workers plan (a phase before any render; see plan_scenes), then render
        jobs = plan_scenes(stages, folder, selection, strategy, backend, opts, materialize, pass_names, ex)
    except BaseException:
        if own_executor:
            ex.close()
        raise
    removed = remove_stale_temporaries(folder) if folder.is_dir() else 0
    results: dict[str, SceneResult] = run_scene_jobs(run_scene_job, jobs, folder, workers=workers, scheduler=scheduler,
                                                     executor=ex, desc=f"render {backend_name}", quiet=quiet,
                                                     on_result=on_scene, close_executor=own_executor)

    records = [results[job.scene].record for job in jobs]
    versions = next(iter(results.values())).versions if results else {}
    gt_text = ground_truth_csv(records)
    gt_path = folder / "ground_truth.csv"
    atomic_write_text(gt_path, gt_text)
    images = {e["file"]: e["sha256"] for rec in records for e in rec["images"].values() if e.get("file")}
    images.update({e["file"]: e["sha256"] for rec in records for e in rec.get("light_renders", {}).values()})
    record = {
        "format": RECORD_FORMAT,
        "storage_format": STORAGE_FORMAT,
        "backend": backend_name,
        "folder": f"renders/{backend_name}",
        "backend_versions": dict(sorted(versions.items())),
        "ground_truth": {"file": "ground_truth.csv", "sha256": hashlib.sha256(gt_text.encode("utf-8")).hexdigest()},
        "images": dict(sorted(images.items())),
        "derived": derived_section(records, backend_name),
    }
    if pass_names:  # issue 14: pass files and their declaration layers, hashed like the images
        images.update(pass_files(records))
        record["images"] = dict(sorted(images.items()))
        record["passes"] = list(pass_names)
    images_path = folder / "images.json"
    atomic_write_text(images_path, _json(record))
    manifest_updated = _record_in_manifest(dataset, backend_name, record)

    total = summed_seconds(results.values(), ("render", "derive", "write", "check"))
    total["wall"] = time.perf_counter() - t_start
    return RenderSummary(
        dataset=str(dataset),
        backend=backend_name,
        folder=str(folder),
        strategy=strategy,
        scenes=len(jobs),
        images_written=sum(len(r.written) for r in results.values()),
        images_skipped=sum(len(r.skipped) for r in results.values()),
        images_derived=sum(1 for rec in records for e in rec["images"].values() if not e.get("file")),
        temporaries_removed=removed,
        ground_truth=str(gt_path),
        images_json=str(images_path),
        manifest_updated=manifest_updated,
        versions=dict(sorted(versions.items())),
        seconds={k: round(v, 4) for k, v in total.items()},
    )


# --------------------------------------------------------------------------- one stage


def render_stage_file(
    stage_path: str | Path,
    out_path: str | Path,
    backend: str = "vtk",
    variant: str | None = None,
    options: RenderOptions | None = None,
    force: bool = False,
) -> dict:
    """Render one stage (any stage, hand-written ones included) to one EXR file.

    The variant (``None``: the stage's own selection) is rendered directly with its light
    colour (strategy ``render``), and noise is added when the composed stage has
    ``CCNordNoiseAPI``, exactly as :func:`render_dataset` does for that variant.

    Returns
    -------
    dict
        ``file``, ``sha256``, ``variant``, ``rgb``, ``noise_variance``, ``noise_seed``, ``seconds``.

    Raises
    ------
    InputError
        For a missing or unreadable stage, a variant the stage lacks, an output that exists
        (without ``force``) or does not end in ``.exr``, or an unknown backend.
    RenderFailed
        When the backend fails.
    """
    from ccnord_usd.exr import write_exr

    t0 = time.perf_counter()
    stage_path = Path(stage_path)
    out = Path(out_path)
    if out.suffix.lower() != ".exr":
        raise InputError(f"{out}: output must be an .exr file")
    if out.exists() and not force:
        raise InputError(f"{out}: exists (use --force to overwrite)")
    if out.is_dir():
        raise InputError(f"{out}: is a folder")
    check_writable_folder(out.parent)  # before rendering, not after (issue 10)
    where = str(stage_path)
    checked_stage_sha256(stage_path)  # every layer and asset resolves and reads (issue 10)
    stage = open_stage_for_reading(stage_path)
    if variant is not None:
        names = stage_variant_names(stage, where)
        if variant not in names:
            shown = ", ".join(names[:6]) if names else "no illuminant variant set"
            raise InputError(f"{where}: no illuminant variant {variant!r} (has {shown}{'...' if len(names) > 6 else ''})")
        spec = read_variant_specs(stage, (variant,), where)[0]
    else:
        spec = read_current_variant(stage, where)
    opts = options or RenderOptions()
    opts_dict = options_to_dict(opts)
    backend_cls = load_backend_class(backend)
    backend_name = str(getattr(backend_cls, "name", backend))
    instance = _new_backend(backend)
    try:
        job = SceneJob(scene=stage_path.stem, stage_path=str(stage_path.resolve()), out_dir=str(out.parent), variants=(spec,), base=None, strategy="render", backend=backend_name, options=opts_dict)
        image = finish_image(_render(instance, job, variant, opts), spec)  # type: ignore[arg-type]
    finally:
        instance.close()
    write_exr(out, image, image_attributes(stage_path.stem, spec, backend_name, "render", opts_dict))
    return {
        "file": str(out),
        "sha256": sha256_file(out),
        "variant": spec.name,
        "rgb": [float(format_float32(c)) for c in spec.rgb],  # numbers; each the shortest text of its float32
        "noise_variance": float(spec.noise_variance) if spec.noisy else 0.0,
        "noise_seed": int(spec.noise_seed) if spec.noisy else None,
        "backend": backend_name,
        "seconds": round(time.perf_counter() - t0, 4),
    }
