"""A dataset's camera-raw images: ``ccnord render DIR --spectral --camera NAME|FILE.csv`` (issue 15).

Per scene (single-light stages; a multi-light stage is refused), with the chosen backend:

1. the clean white render of the ``canonical`` variant and the ``albedo`` pass (issue 14's pass machinery,
   :mod:`ccnord_usd.render.passes`), and from them the ``shading`` pass
   (:func:`render_backends.passes.shading_from_canonical`).  When ``renders/<backend>/<scene>`` already holds
   ``albedo`` and ``shading`` passes made with the same backend, versions, options and stage (their resume
   keys match), they are reused and nothing is rendered;
2. the albedo is decomposed into palette entries and weights (:func:`ccnord_usd.spectral.decompose.decompose_albedo`),
   so every texel has a measured reflectance spectrum ``sum_k w_k R_k``;
3. every selected variant's raw image is the spectral relight
   (:func:`ccnord_usd.spectral.relight.relight_palette`) under the variant light's SPD
   (:func:`ccnord_usd.spectral.lights.spd_for_rgb` of its colour: D65 for the canonical white, the fit
   otherwise), then the variant's noise is added exactly as the RGB path adds it
   (:func:`ccnord_usd.render.pipeline.finish_image`: same variance and seed, on the raw image's scale, where a
   perfect white under D65 at unit shading has largest channel 1, as in the RGB mode);
4. the camera-invariant canonical images: the canonical variant through the CIE 1931 observer as XYZ
   (``cie1931-xyz``) and linear Rec.709 (``cie1931-rec709``), clean.

Exact for direct light from one light (``raw_c = shading * sum S_c E R``); indirect light (Blender with
bounces) enters only through the white render's shading, so its colour is approximated (the bounced light's
spectrum is taken to be the light's, not the light times the other surfaces' spectra).

Layout (``<folder>`` = ``<backend>-spectral-<camera>``, :func:`spectral_folder_name`)::

    DIR/renders/<folder>/scene_NNNNN/<variant>.exr      camera raw, float32 R G B (ZSTD), every selected variant
    DIR/renders/<folder>/scene_NNNNN/canonical_xyz.exr  CIE XYZ of the canonical variant (chromaticities: XYZ)
    DIR/renders/<folder>/scene_NNNNN/canonical_rec709.exr  linear Rec.709 of it (the observer, not a camera)
    DIR/renders/<folder>/scene_NNNNN/albedo.exr, shading.exr  the passes the relight used
    DIR/renders/<folder>/scene_NNNNN/record.json        resume record (keys, hashes, decomposition summary)
    DIR/renders/<folder>/camera.csv                     the sensitivities used (31 bands, normalised)
    DIR/renders/<folder>/ground_truth.csv               scene,variant,file,r,g,b,noise_variance,noise_seed
    DIR/renders/<folder>/images.json                    hashes; the manifest's renders.<folder> (``spectral`` key)

``ground_truth.csv`` has the RGB mode's columns; ``r, g, b`` are the camera's response to a perfect white under
the variant's SPD (:func:`ccnord_usd.spectral.integrate.white_response`, float32 text): the camera-specific
ground truth.  Every variant is stored (no derived rows), so :func:`ccnord_usd.open_dataset` with
``camera=NAME`` and ``ccnord benchmark --camera NAME`` read the folder as any render folder.

EXR headers: the RGB path's ``ccnord:`` attributes (``ccnord:illuminant`` is the white response,
``ccnord:strategy`` is ``spectral``) plus ``ccnord:camera``, ``ccnord:camera_source``,
``ccnord:camera_sha256``, ``ccnord:light_rgb`` (the variant's Rec.709 light colour) and ``ccnord:spd``; raw
images carry no ``chromaticities`` (they are not in a colorimetric space).

Resume: each file's key is the SHA-256 of the backend, its versions, the options, the composed stage, the
camera's sensitivities, the palette spectra, :data:`SPECTRAL_FORMAT` and the variant's colour and noise; a
rerun skips files whose key and hash match and ends with the same bytes as an uninterrupted run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ccnord_usd.errors import InputError

__all__ = ["SPECTRAL_FORMAT", "SpectralJob", "SpectralSummary", "spectral_folder_name", "render_spectral_dataset",
           "run_spectral_scene", "camera_table_csv", "read_camera_table", "expected_white"]

#: Version of the spectral files and resume keys (change it when the bytes for the same inputs change).
SPECTRAL_FORMAT = 1

#: Observer images written per scene: file stem -> camera.
OBSERVER_IMAGES = {"canonical_xyz": "cie1931-xyz", "canonical_rec709": "cie1931-rec709"}

#: OpenEXR chromaticities of CIE XYZ (red, green, blue, white x y).
XYZ_CHROMATICITIES = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0 / 3.0, 1.0 / 3.0)

_FOLDER = re.compile(r"^[A-Za-z0-9_.\-]+$")


def spectral_folder_name(backend: str, camera: str) -> str:
    """``<backend>-spectral-<camera>``: the render folder of a camera's raw images.

    Raises
    ------
    InputError
        When the name would hold other characters than letters, digits, ``_ . -`` (rename the CSV file).
    """
    name = f"{backend}-spectral-{camera}"
    if not _FOLDER.match(name):
        raise InputError(f"camera {camera!r}: its name makes an unusable folder name {name!r} (use letters, digits, _ . -)")
    return name


def camera_table_csv(sensitivities: np.ndarray) -> str:
    """``camera.csv`` text: ``wavelength,r,g,b`` on the grid, every value as its shortest float64 text."""
    from ccnord_usd.spectral.grid import WAVELENGTHS_NM

    lines = ["wavelength,r,g,b"]
    for wl, row in zip(WAVELENGTHS_NM, np.asarray(sensitivities, dtype=np.float64)):
        lines.append(",".join([repr(float(wl))] + [repr(float(v)) for v in row]))
    return "\n".join(lines) + "\n"


def read_camera_table(path: str | Path) -> np.ndarray:
    """The ``(31, 3)`` float64 sensitivities of a ``camera.csv`` written by :func:`camera_table_csv` (exact).

    Raises
    ------
    InputError
        Naming the file for a missing file or one that is not 31 rows of the grid.
    """
    from ccnord_usd.spectral.grid import BAND_COUNT, WAVELENGTHS_NM

    p = Path(path)
    try:
        rows = p.read_text(encoding="utf-8").strip().splitlines()[1:]
        table = np.array([[float(v) for v in r.split(",")] for r in rows], dtype=np.float64)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: unreadable camera table ({exc})") from None
    if table.shape != (BAND_COUNT, 4) or not np.array_equal(table[:, 0], WAVELENGTHS_NM):
        raise InputError(f"{p}: camera table must have {BAND_COUNT} rows on the spectral grid")
    return np.ascontiguousarray(table[:, 1:])


def _sha(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True).encode("utf-8")).hexdigest()


def _array_sha(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


def expected_white(sensitivities: np.ndarray, rgb) -> tuple[str, str, str]:
    """The ground truth of a light of Rec.709 colour ``rgb`` through ``sensitivities``, as float32 text.

    ``white_response(S, spd_for_rgb(rgb))``: what ``ground_truth.csv`` holds (``ccnord verify`` recomputes it).
    """
    from ccnord_usd.render.pipeline import format_float32
    from ccnord_usd.spectral.integrate import white_response
    from ccnord_usd.spectral.lights import spd_for_rgb

    white = white_response(sensitivities, spd_for_rgb(np.asarray(rgb, dtype=np.float64), "light").values)
    return tuple(format_float32(c) for c in white)  # type: ignore[return-value]


@dataclass(frozen=True)
class SpectralJob:
    """One scene of a spectral render (plain values: pickled to worker processes).

    Attributes
    ----------
    scene_job
        The scene's :class:`ccnord_usd.render.jobs.SceneJob` (strategy ``relight``: ``base`` is the canonical
        variant; ``out_dir`` is the spectral folder's scene folder).
    camera
        The ``--camera`` value (a built-in name, or a CSV path made absolute).
    camera_sha256
        SHA-256 of the camera's float64 sensitivities (part of every key).
    folder
        The spectral render folder's name (:func:`spectral_folder_name`).
    rgb_folder
        ``DIR/renders/<backend>`` (its passes are reused when their keys match).
    """

    scene_job: Any
    camera: str
    camera_sha256: str
    folder: str
    rgb_folder: str


@dataclass
class SpectralSceneResult:
    """What a worker reports for one scene (:func:`run_spectral_scene`)."""

    scene: str
    record: dict
    written: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    versions: dict[str, str] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)
    reused_passes: bool = False


def _base_key(job: SpectralJob, versions: dict[str, str]) -> dict:
    from ccnord_usd.spectral.reflectances import SPECTRA_PATH

    sj = job.scene_job
    return {
        "format": SPECTRAL_FORMAT,
        "backend": sj.backend,
        "versions": dict(sorted(versions.items())),
        "options": sj.options,
        "stage_sha256": sj.stage_sha256,
        "camera_sha256": job.camera_sha256,
        "spectra_sha256": hashlib.sha256(SPECTRA_PATH.read_bytes()).hexdigest(),
        "canonical": dataclasses.asdict(sj.base),
    }


def _variant_key(base: dict, spec) -> str:
    from ccnord_usd.render.pipeline import _spec_dict

    return _sha({**base, "variant": _spec_dict(spec)})


def _file_ok(path: Path, entry: dict | None, key: str) -> bool:
    from ccnord_usd.hashing import sha256_file

    return bool(entry) and entry.get("key") == key and path.is_file() and sha256_file(path) == entry.get("sha256")


def _write_rgb_exr(path: Path, image: np.ndarray, attributes: dict[str, str], chromaticities: tuple[float, ...] | None) -> None:
    """float32 R G B OpenEXR (ZSTD), atomically; ``chromaticities`` None writes none (camera raw)."""
    import OpenEXR

    from ccnord_usd.atomic import atomic_path
    from ccnord_usd.exr import EXR_COMPRESSIONS
    from ccnord_usd.render.pipeline import STORED_COMPRESSION

    img = np.ascontiguousarray(image, dtype=np.float32)
    header: dict[str, object] = {"compression": getattr(OpenEXR, EXR_COMPRESSIONS[STORED_COMPRESSION]),
                                 "type": OpenEXR.scanlineimage}
    if chromaticities is not None:
        header["chromaticities"] = tuple(float(c) for c in chromaticities)
    for k in sorted(attributes):
        header[str(k)] = str(attributes[k])
    channels = {c: np.ascontiguousarray(img[..., i]) for i, c in enumerate("RGB")}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


def _reusable_rgb_passes(job: SpectralJob, versions: dict[str, str]) -> tuple[np.ndarray, np.ndarray] | None:
    """The albedo and shading of ``renders/<backend>/<scene>`` when their resume keys match this job, else None."""
    from ccnord_usd.render.passes import passes_key, read_pass_exr
    from ccnord_usd.render.pipeline import read_record

    sj = job.scene_job
    folder = Path(job.rgb_folder) / sj.scene
    record = read_record(folder)
    passes = record.get("passes") or {}
    canonical = (record.get("images") or {}).get("canonical") or {}
    if "albedo" not in passes or "shading" not in passes or canonical.get("noise_variance") != "0":
        return None
    keys = {"albedo": passes_key(sj, "albedo", versions), "shading": passes_key(sj, "shading", versions, str(canonical.get("sha256", "")))}
    for n in ("albedo", "shading"):
        if not _file_ok(folder / f"{n}.exr", passes[n], keys[n]):
            return None
    return read_pass_exr(folder / "albedo.exr", "albedo"), read_pass_exr(folder / "shading.exr", "shading")


def _scene_passes(job: SpectralJob, backend: Any, versions: dict[str, str], base_key: dict, prior: dict,
                  seconds: dict[str, float]) -> tuple[np.ndarray, np.ndarray, dict, bool]:
    """Albedo and shading of the scene: kept (resume), reused from the RGB folder, or rendered; their entries."""
    from ccnord_usd.hashing import sha256_file
    from ccnord_usd.render.passes import pass_renderer, read_pass_exr, write_pass_exr
    from ccnord_usd.render.pipeline import STORED_COMPRESSION, RenderFailed, _render, options_from_dict
    from render_backends.base import BackendError
    from render_backends.passes import PASS_SPECS, shading_from_canonical

    sj = job.scene_job
    out_dir = sj.out_path
    keys = {n: _sha({**base_key, "pass": n}) for n in ("albedo", "shading")}
    old = prior.get("passes") or {}
    t0 = time.perf_counter()
    if all(_file_ok(out_dir / f"{n}.exr", old.get(n), keys[n]) for n in keys):
        albedo, shading = read_pass_exr(out_dir / "albedo.exr", "albedo"), read_pass_exr(out_dir / "shading.exr", "shading")
        seconds["check"] += time.perf_counter() - t0
        return albedo, shading, {n: old[n] for n in keys}, False
    reused = _reusable_rgb_passes(job, versions)
    if reused is not None:
        albedo, shading = reused
        seconds["check"] += time.perf_counter() - t0
    else:
        options = options_from_dict(sj.options)
        canonical = _render(backend, sj, sj.base.name, options)  # clean: noise is added per variant below
        try:
            albedo = pass_renderer(backend)(Path(sj.stage_path), sj.base.name, options, ("albedo",))["albedo"]
        except (BackendError, ValueError, RuntimeError, OSError) as exc:
            raise RenderFailed(f"{sj.stage_path}: scene {sj.scene} albedo pass: {' '.join(str(exc).split())}") from exc
        shading = shading_from_canonical(canonical, sj.base.rgb, albedo)
        seconds["render"] += time.perf_counter() - t0
    t0 = time.perf_counter()
    entries = {}
    attrs = {"ccnord:scene": sj.scene, "ccnord:backend": str(getattr(backend, "name", sj.backend)),
             "ccnord:options": json.dumps(sj.options, sort_keys=True, separators=(",", ":"))}
    for n, data in (("albedo", albedo), ("shading", shading)):
        path = out_dir / f"{n}.exr"
        write_pass_exr(path, data, PASS_SPECS[n], {**attrs, "ccnord:pass": n}, compression=STORED_COMPRESSION)
        entries[n] = {"file": f"renders/{job.folder}/{sj.scene}/{n}.exr", "sha256": sha256_file(path), "key": keys[n]}
    seconds["write"] += time.perf_counter() - t0
    return albedo, shading, entries, reused is not None


def run_spectral_scene(job: SpectralJob) -> SpectralSceneResult:
    """Make (or keep, on resume) the camera-raw images of one scene (the function executors map over jobs)."""
    from ccnord_usd.atomic import atomic_write_text
    from ccnord_usd.hashing import sha256_file
    from ccnord_usd.render.pipeline import (RECORD_NAME, _json, backend_for, finish_image, format_float32, format_rgb,
                                            image_attributes, read_record)
    from ccnord_usd.spectral.cameras import builtin_camera, load_camera
    from ccnord_usd.spectral.decompose import decompose_albedo
    from ccnord_usd.spectral.lights import spd_for_rgb
    from ccnord_usd.spectral.reflectances import load_palette_spectra
    from ccnord_usd.spectral.relight import palette_responses, relight_palette

    sj = job.scene_job
    out_dir = sj.out_path
    backend = backend_for(sj.backend)
    versions = {str(k): str(v) for k, v in dict(backend.versions()).items()}
    label = str(getattr(backend, "name", sj.backend))
    seconds = {"render": 0.0, "decompose": 0.0, "relight": 0.0, "write": 0.0, "check": 0.0}
    result = SpectralSceneResult(scene=sj.scene, record={}, versions=versions, seconds=seconds)
    camera = load_camera(job.camera)
    if _array_sha(camera.sensitivities) != job.camera_sha256:
        raise InputError(f"{job.camera}: camera changed while rendering")
    base_key = _base_key(job, versions)
    prior = read_record(out_dir)
    entries: dict[str, dict] = dict(prior.get("images", {}))
    observers: dict[str, dict] = dict(prior.get("observer_images", {}))
    todo = []
    t0 = time.perf_counter()
    for spec in sj.variants:
        key = _variant_key(base_key, spec)
        if _file_ok(out_dir / f"{spec.name}.exr", entries.get(spec.name), key):
            result.skipped.append(spec.name)
        else:
            todo.append((spec, key))
    obs_todo = [(stem, _sha({**base_key, "observer": cam})) for stem, cam in OBSERVER_IMAGES.items()]
    obs_todo = [(s, k) for s, k in obs_todo if not _file_ok(out_dir / f"{s}.exr", observers.get(s), k)]
    seconds["check"] += time.perf_counter() - t0
    passes = dict(prior.get("passes") or {})
    decomposition = prior.get("decomposition")
    if todo or obs_todo or not passes:
        albedo, shading, passes, result.reused_passes = _scene_passes(job, backend, versions, base_key, prior, seconds)
        t0 = time.perf_counter()
        dec = decompose_albedo(albedo)
        decomposition = dec.summary()
        seconds["decompose"] += time.perf_counter() - t0
        spectra = load_palette_spectra().spectra
        options_attr = json.dumps(sj.options, sort_keys=True, separators=(",", ":"))

        def record() -> dict:
            kept = {n: e for n, e in sorted(entries.items()) if (out_dir / f"{n}.exr").is_file()}
            return {"format": SPECTRAL_FORMAT, "scene": sj.scene, "camera": camera.name, "images": kept,
                    "observer_images": dict(sorted(observers.items())), "passes": passes,
                    "decomposition": decomposition}

        for spec, key in todo:
            t0 = time.perf_counter()
            spd = spd_for_rgb(np.asarray(spec.rgb, dtype=np.float64), spec.name)
            resp = palette_responses(camera.sensitivities, spd.values, spectra)
            raw = finish_image(relight_palette(shading, dec.indices, dec.weights, resp), spec)
            seconds["relight"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            attrs = image_attributes(sj.scene, spec, label, "spectral", sj.options)
            attrs.update({"ccnord:illuminant": format_rgb(resp.white), "ccnord:camera": camera.name,
                          "ccnord:camera_source": camera.source, "ccnord:camera_sha256": job.camera_sha256,
                          "ccnord:light_rgb": format_rgb(spec.rgb), "ccnord:spd": spd.name})
            path = out_dir / f"{spec.name}.exr"
            _write_rgb_exr(path, raw, attrs, None)
            entries[spec.name] = {
                "file": f"renders/{job.folder}/{sj.scene}/{spec.name}.exr",
                "sha256": sha256_file(path),
                "key": key,
                "rgb": [format_float32(c) for c in resp.white],
                "light_rgb": [format_float32(c) for c in spec.rgb],
                "spd": spd.name,
                "noise_variance": repr(float(spec.noise_variance)) if spec.noisy else "0",
                "noise_seed": str(int(spec.noise_seed)) if spec.noisy else "",
                "strategy": "spectral",
            }
            atomic_write_text(out_dir / RECORD_NAME, _json(record()))  # a run killed mid-scene keeps what it finished
            seconds["write"] += time.perf_counter() - t0
            result.written.append(spec.name)
        for stem, key in obs_todo:
            t0 = time.perf_counter()
            observer = builtin_camera(OBSERVER_IMAGES[stem])
            spd = spd_for_rgb(np.asarray(sj.base.rgb, dtype=np.float64), sj.base.name)
            img = relight_palette(shading, dec.indices, dec.weights, palette_responses(observer.sensitivities, spd.values, spectra))
            seconds["relight"] += time.perf_counter() - t0
            t0 = time.perf_counter()
            attrs = {"ccnord:scene": sj.scene, "ccnord:variant": sj.base.name, "ccnord:backend": label,
                     "ccnord:strategy": "spectral", "ccnord:options": options_attr, "ccnord:camera": observer.name,
                     "ccnord:camera_source": observer.source, "ccnord:spd": spd.name,
                     "ccnord:light_rgb": format_rgb(sj.base.rgb)}
            chroma = XYZ_CHROMATICITIES if stem == "canonical_xyz" else None
            if chroma is None:
                from ccnord_usd.exr import REC709_CHROMATICITIES

                chroma = REC709_CHROMATICITIES
            path = out_dir / f"{stem}.exr"
            _write_rgb_exr(path, img, attrs, chroma)
            observers[stem] = {"file": f"renders/{job.folder}/{sj.scene}/{stem}.exr", "sha256": sha256_file(path),
                               "key": key, "camera": observer.name}
            seconds["write"] += time.perf_counter() - t0
        final = record()
    else:
        final = {**prior, "images": {n: e for n, e in sorted(entries.items()) if (out_dir / f"{n}.exr").is_file()}}
    if final != prior:
        atomic_write_text(out_dir / RECORD_NAME, _json(final))
    result.record = final
    return result


@dataclass
class SpectralSummary:
    """Outcome of :func:`render_spectral_dataset` (``--json`` prints it)."""

    dataset: str
    backend: str
    camera: str
    folder: str
    scenes: int
    images_written: int
    images_skipped: int
    passes_reused: int
    outside_texels: int
    max_outside_distance: float
    ground_truth: str
    images_json: str
    manifest_updated: bool
    versions: dict[str, str]
    seconds: dict[str, float]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def render_spectral_dataset(dataset_dir: str | Path, camera: str, backend: str = "vtk", variants: str = "all",
                            options: Any = None, workers: int | None = None, quiet: bool = False,
                            scheduler: str | None = None, executor: Any = None) -> SpectralSummary:
    """Render every scene of a dataset to a camera's raw images (module docstring).

    Parameters
    ----------
    dataset_dir
        Dataset folder with ``stages/scene_NNNNN.usda``.
    camera
        Built-in camera name or a ``wavelength,r,g,b`` CSV path (``ccnord cameras``).
    backend
        Registered backend that renders the ``albedo`` pass (``vtk``, ``blender``).
    variants
        Variant selection (as ``ccnord render --variants``).
    options
        :class:`render_backends.base.RenderOptions` (defaults when None).
    workers, quiet, scheduler, executor
        As :func:`ccnord_usd.render.pipeline.render_dataset`.

    Raises
    ------
    InputError
        For an unknown camera or backend, a bad variant list, a stage without a ``canonical`` variant or with
        more than one light, a camera name that makes no folder name (all before anything is rendered).
    RenderFailed
        When the backend fails; finished files stay, and a rerun resumes.
    """
    from ccnord_usd.atomic import atomic_write_text, remove_stale_temporaries
    from ccnord_usd.dataset_files import check_stages_match_manifest
    from ccnord_usd.render.jobs import parse_variant_selection
    from ccnord_usd.render.passes import PASS_RENDERERS
    from ccnord_usd.render.pipeline import (RECORD_FORMAT, STORAGE_FORMAT, _json, _record_in_manifest, discover_stages,
                                            ground_truth_csv, load_backend_class, options_to_dict, plan_scene,
                                            run_scene_jobs, summed_seconds)
    from ccnord_usd.spectral.cameras import load_camera
    from render_backends.base import RenderOptions

    t_start = time.perf_counter()
    dataset = Path(dataset_dir).resolve()
    cam = load_camera(camera)
    camera_arg = str(Path(camera).resolve()) if str(camera).lower().endswith(".csv") or Path(camera).is_file() else str(camera)
    selection = parse_variant_selection(variants)
    stages = discover_stages(dataset)
    check_stages_match_manifest(dataset, stages)
    backend_cls = load_backend_class(backend)
    backend_name = str(getattr(backend_cls, "name", backend))
    if backend_name not in PASS_RENDERERS and not callable(getattr(backend_cls, "render_passes", None)):
        raise InputError(f"backend {backend_name!r} renders no albedo pass: --spectral needs one of {', '.join(PASS_RENDERERS)}")
    folder_name = spectral_folder_name(backend_name, cam.name)
    folder = dataset / "renders" / folder_name
    opts = options_to_dict(options or RenderOptions())
    camera_sha = _array_sha(cam.sensitivities)
    jobs = []
    for scene, path in stages:
        sj = plan_scene(scene, path, folder / scene, selection, "relight", backend, opts)
        if len(sj.base.lights_rgb) > 1:
            raise InputError(f"{path}: {len(sj.base.lights_rgb)} lights: --spectral renders single-light scenes only")
        jobs.append(SpectralJob(sj, camera_arg, camera_sha, folder_name, str(dataset / "renders" / backend_name)))
    folder.mkdir(parents=True, exist_ok=True)
    removed = remove_stale_temporaries(folder)
    atomic_write_text(folder / "camera.csv", camera_table_csv(cam.sensitivities))
    results: dict[str, SpectralSceneResult] = run_scene_jobs(run_spectral_scene, jobs, folder, workers=workers, scheduler=scheduler,
                                                             executor=executor, desc=f"render {folder_name}", quiet=quiet)
    records = [results[j.scene_job.scene].record for j in jobs]
    versions = next(iter(results.values())).versions if results else {}
    gt_text = ground_truth_csv(records)
    atomic_write_text(folder / "ground_truth.csv", gt_text)
    images = {}
    for rec in records:
        for section in ("images", "observer_images", "passes"):
            images.update({e["file"]: e["sha256"] for e in (rec.get(section) or {}).values()})
    camera_csv = f"renders/{folder_name}/camera.csv"
    from ccnord_usd.hashing import sha256_file

    images[camera_csv] = sha256_file(folder / "camera.csv")
    record = {
        "format": RECORD_FORMAT,
        "storage_format": STORAGE_FORMAT,
        "backend": folder_name,
        "folder": f"renders/{folder_name}",
        "backend_versions": dict(sorted(versions.items())),
        "ground_truth": {"file": "ground_truth.csv", "sha256": hashlib.sha256(gt_text.encode("utf-8")).hexdigest()},
        "images": dict(sorted(images.items())),
        "derived": {},
        "spectral": {"format": SPECTRAL_FORMAT, "render_backend": backend_name, "camera": cam.to_dict(),
                     "camera_sha256": camera_sha, "camera_table": camera_csv,
                     "observer_images": sorted(OBSERVER_IMAGES), "options": opts},
    }
    atomic_write_text(folder / "images.json", _json(record))
    manifest_updated = _record_in_manifest(dataset, folder_name, record)
    total = summed_seconds(results.values())
    total["wall"] = time.perf_counter() - t_start
    decs = [r.get("decomposition") or {} for r in records]
    return SpectralSummary(
        dataset=str(dataset), backend=backend_name, camera=cam.name, folder=str(folder), scenes=len(jobs),
        images_written=sum(len(r.written) for r in results.values()),
        images_skipped=sum(len(r.skipped) for r in results.values()),
        passes_reused=sum(1 for r in results.values() if r.reused_passes),
        outside_texels=int(sum(int(d.get("outside", 0)) for d in decs)),
        max_outside_distance=float(max([float(d.get("max_distance", 0.0)) for d in decs] or [0.0])),
        ground_truth=str(folder / "ground_truth.csv"), images_json=str(folder / "images.json"),
        manifest_updated=manifest_updated, versions=dict(sorted(versions.items())),
        seconds={k: round(v, 4) for k, v in total.items()},
    )


def check_spectral_rows(dataset: Path, record: dict, entries: list, gt_rel: str, report: Any) -> None:
    """``ccnord verify``: each spectral row's colour is the camera's white response to its stage light's SPD."""
    from ccnord_usd.render.pipeline import discover_stages, format_float32
    from ccnord_usd.verify import rows_with_stage_specs

    spectral = record.get("spectral") or {}
    try:
        sens = read_camera_table(dataset / str(spectral.get("camera_table", "")))
        stages = dict(discover_stages(dataset))
    except InputError as exc:
        report.differing.append(f"{gt_rel} ({exc})")
        return
    for e, spec in rows_with_stage_specs(stages, entries, gt_rel, report):
        want = expected_white(sens, spec.rgb)
        noise = (float(spec.noise_variance) if spec.noisy else 0.0, int(spec.noise_seed) if spec.noisy else None)
        if tuple(format_float32(c) for c in e.rgb) != want or (e.noise_variance, e.noise_seed) != noise:
            report.differing.append(f"{gt_rel} ({e.scene} {e.variant}: camera white or noise differs from the stage)")


def camera_name_of(camera: str) -> str:
    """The camera name a ``--camera`` value renders under: a built-in name as given, a CSV file's stem."""
    from ccnord_usd.spectral.cameras import BUILTIN_CAMERAS

    text = str(camera)
    if text in BUILTIN_CAMERAS:
        return text
    return Path(text).stem if text.lower().endswith(".csv") or Path(text).is_file() else text  # as load_camera names it


def camera_render_folder(root: str | Path, backend: str, camera: str) -> str:
    """The render folder name of ``camera``'s raw images of ``backend`` (for the reader and the benchmark).

    Raises
    ------
    InputError
        When ``root/renders/<backend>-spectral-<camera>`` does not exist (names the command that makes it).
    """
    folder = spectral_folder_name(backend, camera_name_of(camera))
    path = Path(root) / "renders" / folder
    if not (path / "ground_truth.csv").is_file():
        raise InputError(f"{path}: no camera-raw renders of camera {camera!r} "
                         f"(make them with: ccnord render {root} --spectral --camera {camera} --backend {backend})")
    return folder
