"""Intrinsic passes of a render run (``ccnord render DIR --passes ...``): files, declaration, resume.

What a scene gets with ``--passes P`` (``P`` any subset of
:data:`render_backends.passes.PASS_NAMES`, or ``all``; docs/passes.md)::

    renders/<b>/scene_NNNNN/<pass>.exr   one OpenEXR per pass (ZSTD, lossless): float32 FLOAT
                                         channels, ids as 32-bit UINT channels
    renders/<b>/scene_NNNNN/passes.usda  the passes declared as UsdRender prims: a layer that
                                         sublayers the scene's stage and adds one RenderProduct
                                         (productName = the file) with one RenderVar per pass

The stage files themselves are not touched (their bytes, and so every generator version's
datasets, stay as they were): the declaration lives in ``passes.usda``, opened like any stage.
Without ``--passes`` nothing here runs and a render writes exactly what it wrote before.

Each pass file and ``passes.usda`` is listed in ``images.json`` / the manifest's ``images`` (so
``ccnord verify`` checks their SHA-256) and in the scene's ``record.json`` under ``passes`` with a
resume key; a rerun skips passes whose key and file hash match.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ccnord_usd.atomic import atomic_path
from ccnord_usd.errors import InputError
from render_backends.passes import (
    PASS_NAMES,
    PASS_SPECS,
    PassSpec,
    backend_passes_for,
    pass_spec,
    class_ids,
    instance_table,
    parse_passes,
    shading_from_canonical,
)

#: The declaration layer written next to a scene's pass files.
PASSES_LAYER = "passes.usda"

#: Version of the pass files and their resume keys.
PASSES_FORMAT = 1

#: Prim names of the pass RenderProducts / RenderVars under /Render/Products and /Render/Vars.
PRIM_NAMES = {"albedo": "Albedo", "shading": "Shading", "depth": "Depth", "normals": "Normals",
              "instance": "InstanceId", "class": "ClassId", "direct": "DiffuseDirect", "indirect": "DiffuseIndirect"}

#: Backends' pass renderers, ``module:function(backend, stage_path, variant, options, names)``.
#: A third-party backend may instead have a ``render_passes(stage_path, variant, options, names)`` method.
PASS_RENDERERS = {
    "vtk": "render_backends.vtk_backend.passes:render_passes",
    "blender": "render_backends.blender_backend.passes:render_passes",
}


def parse_passes_option(text: str | None) -> tuple[str, ...]:
    """``--passes`` as a tuple of pass names (InputError, exit 2, for an unknown name)."""
    try:
        return parse_passes(text)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def pass_renderer(backend: Any) -> Callable[..., dict[str, np.ndarray]]:
    """``f(stage_path, variant, options, names) -> {name: array}`` for a backend instance.

    Raises
    ------
    InputError
        When the backend renders no passes.
    """
    method = getattr(backend, "render_passes", None)
    if callable(method):
        return method
    name = str(getattr(backend, "name", type(backend).__name__))
    target = PASS_RENDERERS.get(name)
    if target is None:
        raise InputError(f"backend {name!r} renders no intrinsic passes (--passes needs one of {', '.join(PASS_RENDERERS)})")
    import importlib

    module, _, attr = target.partition(":")
    fn = getattr(importlib.import_module(module), attr)
    return lambda stage_path, variant, options, names: fn(backend, stage_path, variant, options, names)


# --------------------------------------------------------------------------- EXR files


def write_pass_exr(path: str | os.PathLike[str], data: np.ndarray, spec: PassSpec, attributes: dict[str, str] | None = None,
                   compression: str = "zstd") -> None:
    """Write one pass as OpenEXR, atomically (float32 passes as FLOAT, ids as UINT channels).

    Parameters
    ----------
    path
        Target file.
    data
        (H, W) for one-channel passes, (H, W, 3) for three; converted to ``spec.pixel_type``
        (float values are kept as they are; ids must be non-negative integers < 2^32).
    spec
        The pass (:data:`render_backends.passes.PASS_SPECS`).
    attributes
        Extra string header attributes.
    compression
        ``zip`` or ``zstd`` (lossless).
    """
    import OpenEXR

    from ccnord_usd.exr import EXR_COMPRESSIONS

    arr = np.asarray(data)
    n = len(spec.channels)
    if (n == 1 and arr.ndim != 2) or (n > 1 and (arr.ndim != 3 or arr.shape[2] != n)):
        raise ValueError(f"{path}: pass {spec.name} needs {n} channel(s), got shape {arr.shape}")
    if spec.pixel_type == "uint32":
        if arr.size and (not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > 0xFFFFFFFF or np.any(arr != np.rint(arr))):
            raise ValueError(f"{path}: pass {spec.name} holds values that are not 32-bit unsigned integers")
        arr = arr.astype(np.uint32)
    else:
        arr = arr.astype(np.float32)
    planes = [arr] if n == 1 else [arr[..., i] for i in range(n)]
    header: dict[str, object] = {"compression": getattr(OpenEXR, EXR_COMPRESSIONS[compression]), "type": OpenEXR.scanlineimage}
    for key in sorted(attributes or {}):
        header[str(key)] = str(attributes[key])
    channels = {c: np.ascontiguousarray(p) for c, p in zip(spec.channels, planes)}
    with atomic_path(path) as tmp:
        with OpenEXR.File(header, channels) as f:
            f.write(str(tmp))


class _Plane:
    """One channel's pixels, shaped like the OpenEXR binding's channel objects."""

    def __init__(self, pixels: np.ndarray):
        self.pixels = pixels


def read_pass_exr(path: str | os.PathLike[str], name: str | None = None) -> np.ndarray:
    """Read a pass file written by :func:`write_pass_exr`.

    Returns
    -------
    numpy.ndarray
        float32 (H, W) or (H, W, 3); uint32 (H, W) for ``instance`` and ``class``.

    Raises
    ------
    InputError
        Naming the file when it is missing, unreadable or lacks the pass's channels.
    """
    import OpenEXR

    p = Path(path)
    name = name or p.stem
    try:
        spec = pass_spec(name)
    except KeyError:
        spec = None
    if spec is None:
        raise InputError(f"{p}: {name!r} is not a pass (one of {', '.join(PASS_NAMES)})")
    if not p.is_file():
        raise InputError(f"{p}: no such pass file")
    try:
        with OpenEXR.File(str(p)) as f:
            chans = f.channels()
            planes = []
            if spec.channels == ("R", "G", "B") and "RGB" in chans:  # the binding groups R, G, B
                chans = {c: _Plane(np.asarray(chans["RGB"].pixels)[..., i]) for i, c in enumerate("RGB")}
            for c in spec.channels:
                if c not in chans:
                    raise InputError(f"{p}: pass file has no channel {c!r} (has {sorted(chans)})")
                planes.append(np.asarray(chans[c].pixels))
    except InputError:
        raise
    except Exception as exc:  # OpenEXR raises bare RuntimeError on malformed files
        raise InputError(f"{p}: not a readable OpenEXR file ({exc})") from exc
    want = np.uint32 if spec.pixel_type == "uint32" else np.float32
    if any(pl.dtype != want for pl in planes):
        raise InputError(f"{p}: pass {name} has {planes[0].dtype} pixels, expected {np.dtype(want).name}")
    return np.ascontiguousarray(planes[0] if len(planes) == 1 else np.stack(planes, axis=-1))


def exr_channel_types(path: str | os.PathLike[str]) -> dict[str, str]:
    """Channel name -> ``"float32"``, ``"float16"`` or ``"uint32"`` of an EXR file (for checks)."""
    import OpenEXR

    with OpenEXR.File(str(path)) as f:
        out = {}
        for c, ch in f.channels().items():
            for name in ("R", "G", "B") if c == "RGB" else (c,):  # the binding groups R, G, B
                out[name] = np.asarray(ch.pixels).dtype.name
        return out


# --------------------------------------------------------------------------- declaration


def write_passes_layer(layer_path: Path, stage_path: Path, passes: tuple[str, ...], variant: str | None) -> None:
    """Write ``passes.usda``: sublayers the stage, selects ``variant`` and declares ``passes``.

    One ``RenderProduct`` per pass under ``/Render/Products`` (``productName`` = the pass file,
    relative to the layer's folder) ordering one ``RenderVar`` under ``/Render/Vars`` with the
    pass's ``dataType``, ``sourceName`` and ``sourceType`` (``raw``; ``lpe`` for the direct/indirect split), plus ``ccnord:pass:channels``
    (the EXR channel names) and ``ccnord:pass:pixelType`` (``float32`` or ``uint32``).  The
    products are appended to ``/Render/Settings.products``.  The sublayer path is relative, so a
    dataset folder stays relocatable.  Written atomically; same inputs give the same bytes.
    """
    from pxr import Sdf

    T = Sdf.ValueTypeNames
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.comment = "Intrinsic passes of this render, declared as UsdRender prims (docs/passes.md)"
    layer.subLayerPaths.append(os.path.relpath(stage_path, layer_path.parent).replace(os.sep, "/"))
    root = layer.pseudoRoot
    if variant is not None:
        from pxr import Usd

        stage = Usd.Stage.Open(str(stage_path))  # held: a prim of a collected stage is expired
        default = stage.GetDefaultPrim() if stage is not None else None
        if default:
            over = Sdf.PrimSpec(root, default.GetName(), Sdf.SpecifierOver)
            over.variantSelections["illuminant"] = variant
    render = Sdf.PrimSpec(root, "Render", Sdf.SpecifierOver)
    settings = Sdf.PrimSpec(render, "Settings", Sdf.SpecifierOver)
    rel = Sdf.RelationshipSpec(settings, "products", custom=False)
    products = Sdf.PrimSpec(render, "Products", Sdf.SpecifierDef, "Scope")
    rvars = Sdf.PrimSpec(render, "Vars", Sdf.SpecifierDef, "Scope")
    for name in passes:
        spec = pass_spec(name)
        prim_name = prim_name_of(name)
        rel.targetPathList.appendedItems.append(Sdf.Path(f"/Render/Products/{prim_name}"))
        prod = Sdf.PrimSpec(products, prim_name, Sdf.SpecifierDef, "RenderProduct")
        a = Sdf.AttributeSpec(prod, "productType", T.Token, Sdf.VariabilityUniform)
        a.default = "raster"
        a = Sdf.AttributeSpec(prod, "productName", T.Token)
        a.default = spec.file_name
        ordered = Sdf.RelationshipSpec(prod, "orderedVars", custom=False)
        ordered.targetPathList.explicitItems = [Sdf.Path(f"/Render/Vars/{prim_name}")]
        var = Sdf.PrimSpec(rvars, prim_name, Sdf.SpecifierDef, "RenderVar")
        var.documentation = spec.description
        for attr_name, type_name, value in (("dataType", T.Token, spec.data_type), ("sourceName", T.String, spec.source_name),
                                            ("sourceType", T.Token, spec.source_type)):
            a = Sdf.AttributeSpec(var, attr_name, type_name, Sdf.VariabilityUniform)
            a.default = value
        a = Sdf.AttributeSpec(var, "ccnord:pass:channels", T.StringArray, Sdf.VariabilityUniform, declaresCustom=True)
        a.default = list(spec.channels)
        a = Sdf.AttributeSpec(var, "ccnord:pass:pixelType", T.Token, Sdf.VariabilityUniform, declaresCustom=True)
        a.default = spec.pixel_type
    with atomic_path(layer_path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"{layer_path}: USD could not write the passes layer")


def declared_passes(layer_path: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """The passes ``passes.usda`` declares: name -> ``file``, ``dataType``, ``channels``, ``pixelType``.

    Read through USD composition (the stage's own Color product is left out).
    """
    from pxr import Usd, UsdRender

    stage = Usd.Stage.Open(str(layer_path))
    if stage is None:
        raise InputError(f"{layer_path}: cannot open the passes layer")
    by_prim = {v: k for k, v in PRIM_NAMES.items()}
    by_prim.update({f"Shading{k}": f"shading_{k}" for k in range(64)})
    out: dict[str, dict[str, Any]] = {}
    settings = UsdRender.Settings(stage.GetPrimAtPath("/Render/Settings"))
    for target in settings.GetProductsRel().GetForwardedTargets() if settings else []:
        product = UsdRender.Product(stage.GetPrimAtPath(target))
        name = by_prim.get(target.name)
        if not product or name is None:
            continue
        for var_path in product.GetOrderedVarsRel().GetForwardedTargets():
            var = UsdRender.Var(stage.GetPrimAtPath(var_path))
            prim = var.GetPrim()
            out[name] = {
                "file": str(product.GetProductNameAttr().Get()),
                "dataType": str(var.GetDataTypeAttr().Get()),
                "sourceName": str(var.GetSourceNameAttr().Get()),
                "sourceType": str(var.GetSourceTypeAttr().Get()),
                "channels": [str(c) for c in prim.GetAttribute("ccnord:pass:channels").Get()],
                "pixelType": str(prim.GetAttribute("ccnord:pass:pixelType").Get()),
            }
    return out


# --------------------------------------------------------------------------- one scene


def prim_name_of(name: str) -> str:
    """The RenderProduct / RenderVar prim name of a pass (``Shading<k>`` for ``shading_<k>``)."""
    if name in PRIM_NAMES:
        return PRIM_NAMES[name]
    return "Shading" + name.split("_", 1)[1]


def passes_key(job: Any, name: str, versions: dict[str, str], depends: str = "") -> str:
    """SHA-256 of everything that determines one pass file's bytes (compared on resume)."""
    payload = {
        "format": PASSES_FORMAT,
        "pass": name,
        "backend": job.backend,
        "versions": dict(sorted(versions.items())),
        "options": job.options,
        "stage_sha256": job.stage_sha256,
        "depends": depends,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode("utf-8")).hexdigest()


def _base_variant(job: Any) -> str | None:
    if job.base is not None:
        return job.base.name
    names = [s.name for s in job.variants]
    return "canonical" if "canonical" in names else (names[0] if names else None)


def render_scene_passes(job: Any, backend: Any, versions: dict[str, str], record: dict, seconds: dict[str, float],
                        canonical: Callable[[], tuple[np.ndarray, tuple[float, float, float], str]],
                        lights: Callable[[], list[tuple[np.ndarray, str]]] | None = None) -> dict[str, dict]:
    """Make (or keep, on resume) the pass files of one scene; returns the record's ``passes`` section.

    Parameters
    ----------
    job
        The :class:`ccnord_usd.render.jobs.SceneJob` (``job.passes`` names the passes).
    backend
        The worker's backend instance.
    versions
        The backend's versions (part of every resume key).
    record
        The scene's current record (its ``passes`` entries are reused when they still match).
    seconds
        The scene's timing dict; ``passes`` gets the seconds spent here.
    canonical
        ``() -> (image, rgb, sha256)``: the clean canonical image, its light colour and the SHA-256
        of its stored file (shading is derived from it).
    lights
        Multi-light scenes: ``() -> [(white render of light k, its SHA-256), ...]``; with ``shading``
        each light also gets ``shading_<k>`` (:func:`render_backends.passes.pass_spec`).

    Returns
    -------
    dict
        ``{name: {"file", "sha256", "key"}}`` plus ``"layer": {"file", "sha256"}``, files relative
        to the dataset folder.
    """
    from ccnord_usd.hashing import sha256_file
    from render_backends.base import BackendError

    t0 = time.perf_counter()
    passes = tuple(job.passes)
    light_list = lights() if (lights is not None and "shading" in passes) else []
    if len(light_list) > 1:
        passes = passes + tuple(f"shading_{k}" for k in range(len(light_list)))
    out_dir = job.out_path
    folder_rel = f"renders/{getattr(backend, 'name', job.backend)}/{job.scene}"
    prior = dict(record.get("passes") or {})
    variant = _base_variant(job)
    can_sha = ""
    if "shading" in passes:
        can_sha = canonical()[2]
    depends = {"shading": can_sha, **{f"shading_{k}": sha for k, (_, sha) in enumerate(light_list)}}
    keys = {n: passes_key(job, n, versions, depends.get(n, "")) for n in passes}
    entries: dict[str, dict] = {}
    todo = []
    for n in passes:
        e = prior.get(n)
        path = out_dir / pass_spec(n).file_name
        if e and e.get("key") == keys[n] and path.is_file() and sha256_file(path) == e.get("sha256"):
            entries[n] = e
        else:
            todo.append(n)
    if todo:
        from ccnord_usd.render.pipeline import STORED_COMPRESSION, options_from_dict

        options = options_from_dict(job.options)
        need = backend_passes_for(todo)
        try:
            rendered = pass_renderer(backend)(Path(job.stage_path), variant, options, need) if need else {}
            table = instance_table(Path(job.stage_path), variant) if ("instance" in todo or "class" in todo) else ()
        except (BackendError, ValueError, RuntimeError, OSError) as exc:
            from ccnord_usd.render.pipeline import RenderFailed

            message = " ".join(str(exc).split())
            raise RenderFailed(f"{job.stage_path}: scene {job.scene} passes {','.join(todo)}: {message}") from exc
        attrs_common = {"ccnord:scene": job.scene, "ccnord:backend": str(getattr(backend, "name", job.backend)),
                        "ccnord:options": json.dumps(job.options, sort_keys=True, separators=(",", ":"))}
        for n in todo:
            if n == "shading":
                image, rgb, _ = canonical()
                data = shading_from_canonical(image, rgb, rendered["albedo"])
            elif n.startswith("shading_"):
                data = shading_from_canonical(light_list[int(n.split("_")[1])][0], (1.0, 1.0, 1.0), rendered["albedo"])
            elif n == "class":
                data = class_ids(rendered["instance"], table)
            else:
                data = rendered[n]
            attrs = {**attrs_common, "ccnord:pass": n, "ccnord:pass_description": pass_spec(n).description}
            if n == "instance":
                attrs["ccnord:instances"] = json.dumps({str(i.instance_id): i.path for i in table}, sort_keys=True)
            if n == "class":
                from render_backends.passes import CLASS_LABELS

                attrs["ccnord:class_labels"] = json.dumps(list(CLASS_LABELS))
            path = out_dir / pass_spec(n).file_name
            write_pass_exr(path, data, pass_spec(n), attrs, compression=STORED_COMPRESSION)
            entries[n] = {"file": f"{folder_rel}/{pass_spec(n).file_name}", "sha256": sha256_file(path), "key": keys[n]}
    layer_path = out_dir / PASSES_LAYER
    write_passes_layer(layer_path, Path(job.stage_path), passes, variant)
    result = {n: entries[n] for n in passes}
    result["layer"] = {"file": f"{folder_rel}/{PASSES_LAYER}", "sha256": sha256_file(layer_path)}
    for n in prior:  # passes of an earlier run that this run does not make: their files go
        if n != "layer" and n not in passes and (out_dir / pass_spec(n).file_name).is_file():
            (out_dir / pass_spec(n).file_name).unlink()
    seconds["passes"] = seconds.get("passes", 0.0) + time.perf_counter() - t0
    return result


def pass_files(records: list[dict]) -> dict[str, str]:
    """``{relative path: sha256}`` of every pass file and passes layer in the scene records."""
    out: dict[str, str] = {}
    for record in records:
        for entry in (record.get("passes") or {}).values():
            if isinstance(entry, dict) and entry.get("file"):
                out[str(entry["file"])] = str(entry["sha256"])
    return out


def read_scene_passes(scene_dir: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The pass images stored in one scene folder, under the reader's record keys.

    ``albedo``, ``shading``, ``depth``, ``normals``, ``direct``, ``indirect`` (float32) and
    ``instance_id``, ``class_id`` (uint32), each present only when its file is there.
    """
    keys = {"albedo": "albedo", "shading": "shading", "depth": "depth", "normals": "normals",
            "instance": "instance_id", "class": "class_id", "direct": "direct", "indirect": "indirect"}
    d = Path(scene_dir)
    out = {keys[n]: read_pass_exr(d / PASS_SPECS[n].file_name, n) for n in PASS_NAMES if (d / PASS_SPECS[n].file_name).is_file()}
    per_light = sorted((int(p.stem.split("_")[1]), p) for p in d.glob("shading_*.exr") if p.stem.split("_")[1].isdigit())
    out.update({f"shading_{k}": read_pass_exr(p, f"shading_{k}") for k, p in per_light})
    return out


def canonical_supplier(job: Any, backend: Any, base_image: np.ndarray | None, entries: dict[str, dict]):
    """The ``canonical`` callable of :func:`render_scene_passes` for a scene job (computed once).

    The clean canonical image is the base image rendered in this run (``relight``), else the
    stored ``canonical.exr`` when its record entry is clean, else a fresh clean render of the
    canonical variant (a hand-made stage whose canonical is noisy, or a ``render`` run without it).
    """
    cache: list = []

    def get() -> tuple[np.ndarray, tuple[float, float, float], str]:
        if cache:
            return cache[0]
        from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs

        name = _base_variant(job)
        if job.base is not None and job.base.name == name:
            spec = job.base
        else:
            spec = read_variant_specs(open_stage_for_reading(Path(job.stage_path)), (name,), job.stage_path)[0]
        entry = entries.get(name) or {}
        stored = job.out_path / f"{name}.exr"
        if base_image is not None and job.base is not None and job.base.name == name:
            image = base_image
            sha = str(entry.get("sha256", ""))
        elif entry.get("file") and entry.get("noise_variance") == "0" and stored.is_file():
            from ccnord_usd.exr import read_exr

            image = read_exr(stored)[0]
            sha = str(entry.get("sha256", ""))
        else:
            from ccnord_usd.render.pipeline import _render, options_from_dict

            image = _render(backend, job, name, options_from_dict(job.options))
            sha = hashlib.sha256(np.ascontiguousarray(image, dtype=np.float32).tobytes()).hexdigest()
        cache.append((image, tuple(float(c) for c in spec.rgb), sha))
        return cache[0]

    return get


def drop_scene_passes(out_dir: Path, prior: dict) -> None:
    """Delete the pass files and layer a previous ``--passes`` run left in a scene folder (a run without
    ``--passes`` keeps the folder as a fresh run writes it)."""
    for n, e in (prior.get("passes") or {}).items():
        try:
            name = PASSES_LAYER if n == "layer" else pass_spec(n).file_name
        except KeyError:
            name = None
        if name and isinstance(e, dict):
            (Path(out_dir) / name).unlink(missing_ok=True)


def finish_scene_passes(job: Any, backend: Any, versions: dict[str, str], prior: dict, record: dict,
                        seconds: dict[str, float], base_image: np.ndarray | None) -> dict:
    """The scene record with its ``passes`` section (the hook at the end of ``run_scene_job``).

    Without ``job.passes`` the files of an earlier ``--passes`` run are deleted and ``record`` is
    returned unchanged; otherwise :func:`render_scene_passes` runs and its section is added.
    For a multi-light scene (records with ``light_renders``) the white-light image for the
    shading is the sum of the per-light white renders (all lights together in white).
    """
    if not job.passes:
        drop_scene_passes(job.out_path, prior)
        return record
    supplier = canonical_supplier(job, backend, base_image, record.get("images", {}))
    light_entries = record.get("light_renders") or {}
    if len(light_entries) > 1:
        def supplier():  # noqa: F811 - the multi-light white image replaces the canonical one
            from ccnord_usd.exr import read_exr

            total = None
            digests = []
            for name in sorted(light_entries):
                img = read_exr(job.out_path / f"{name}.exr")[0].astype(np.float64)
                total = img if total is None else total + img
                digests.append(str(light_entries[name].get("sha256", "")))
            sha = hashlib.sha256(":".join(digests).encode()).hexdigest()
            return total.astype(np.float32), (1.0, 1.0, 1.0), sha
    lights = None
    if len(light_entries) > 1:
        def lights():
            from ccnord_usd.exr import read_exr

            return [(read_exr(job.out_path / f"{name}.exr")[0], str(light_entries[name].get("sha256", "")))
                    for name in sorted(light_entries)]
    section = render_scene_passes(job, backend, versions, prior, seconds, supplier, lights)
    return {**record, "passes": section}


def check_passes_rendered(render_dir: Path, scenes: list[str], names: tuple[str, ...]) -> None:
    """Raise InputError naming the first scene pass file of ``names`` that is missing (before an export writes)."""
    for scene in scenes:
        for n in names:
            src = Path(render_dir) / scene / PASS_SPECS[n].file_name
            if not src.is_file():
                raise InputError(f"{src}: pass {n!r} was not rendered for {scene} (ccnord render --passes {n})")


def export_passes(scene_dir: Path, out_dir: Path, scene: str, names: tuple[str, ...], files: dict[str, str],
                  force: bool = False) -> tuple[int, int]:
    """Copy a scene's pass files into an export (``ccnord export --passes``): ``OUT/<scene>/<pass>.exr``.

    Passes are always written as OpenEXR (float32 / UINT, ZIP: readable by every OpenEXR version),
    whatever the export's image format: PNG cannot hold negative normals or 32-bit ids.  A file
    already there with the hash in ``files`` is kept (resume).  Returns ``(written, skipped)``.

    Raises
    ------
    InputError
        When a requested pass was not rendered for the scene (names the missing file).
    """
    import OpenEXR

    from ccnord_usd.hashing import sha256_file

    written = skipped = 0
    if "shading" in names:  # a multi-light scene's per-light shading goes with it
        names = tuple(names) + tuple(p.stem for p in sorted(Path(scene_dir).glob("shading_*.exr")) if p.stem[8:].isdigit())
    for n in names:
        src = Path(scene_dir) / pass_spec(n).file_name
        if not src.is_file():
            raise InputError(f"{src}: pass {n!r} was not rendered for {scene} (ccnord render --passes {n})")
        rel = f"{scene}/{pass_spec(n).file_name}"
        dst = Path(out_dir) / rel
        if not force and dst.is_file() and files.get(rel) == sha256_file(dst):
            skipped += 1
            continue
        with OpenEXR.File(str(src)) as f:
            header = {k: v for k, v in f.header().items() if isinstance(k, str) and k.startswith("ccnord:")}
        write_pass_exr(dst, read_pass_exr(src, n), pass_spec(n), header, compression="zip")
        files[rel] = sha256_file(dst)
        written += 1
    return written, skipped
