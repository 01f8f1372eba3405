"""Intrinsic passes from the Blender backend (parent side; the bpy side is :mod:`.worker_passes`).

The same override layer and scene preparation as a colour render, then two Cycles renders in the
long-lived worker (docs/passes.md):

* ``albedo``: Cycles' Diffuse Color pass with the render's samples and pixel filter (so filtered
  over the pixel as the colour image is);
* ``depth``, ``normals``, ``instance``: one point sample at each pixel centre (1 sample, 0.01-pixel
  box filter): ``Depth`` (camera-axis distance, metres), ``Normal`` (world space, turned into the
  camera frame here: ``n_cam = R^T n_world`` with ``R`` the camera's rotation, Blender's camera
  looking down its -Z with +Y up like USD's) and ``IndexOB`` (the instance id, set per object from
  :func:`render_backends.passes.instance_table`).  Background (IndexOB 0): depth and normals 0.

The opt-in split (``direct``, ``indirect``) is one more render, first, with the lights on and the
colour render's bounces, samples and filter: ``direct = DiffCol x DiffDir`` and ``indirect =
DiffCol x DiffInd`` (Cycles keeps the diffuse light passes divided by the colour), so that for the
project's Lambertian materials ``direct + indirect`` is the Combined image.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from render_backends.base import BackendError, RenderOptions
from render_backends.passes import BACKEND_PASSES, GEOMETRY_PASSES, instance_table


def _read_multilayer(path: Path) -> dict[str, np.ndarray]:
    """Channel name -> (H, W) float32 array of a multilayer EXR (``ViewLayer.Depth.Z`` ...)."""
    import OpenEXR

    out: dict[str, np.ndarray] = {}
    with OpenEXR.File(str(path), separate_channels=True) as f:
        for part in f.parts:  # Blender 5 writes one part per pass
            for name, ch in part.channels.items():
                out[name] = np.asarray(ch.pixels, dtype=np.float32)
    return out


def _channel(chans: dict[str, np.ndarray], pass_name: str, comps: str, path: Path) -> np.ndarray:
    """The (H, W) or (H, W, len(comps)) pixels of pass ``pass_name`` (``Diffuse Color``, ``Depth`` ...)."""
    planes = []
    for c in comps:
        key = next((k for k in chans if k.endswith(f".{pass_name}.{c}") or k == f"{pass_name}.{c}"), None)
        if key is None:
            raise BackendError(f"blender: {path.name} has no {pass_name}.{c} channel (has {sorted(chans)[:8]})")
        planes.append(chans[key])
    return planes[0] if len(planes) == 1 else np.stack(planes, axis=-1)


def render_passes(backend, stage_path: Path, variant: str | None, options: RenderOptions,
                  names: tuple[str, ...] = GEOMETRY_PASSES) -> dict[str, np.ndarray]:
    """Render the backend passes ``names`` of ``stage_path`` with a :class:`BlenderBackend`.

    Returns
    -------
    dict
        As :func:`render_backends.vtk_backend.passes.render_passes`: ``albedo`` (H, W, 3) float32,
        ``depth`` (H, W) float32 metres, ``normals`` (H, W, 3) float32 camera space, ``instance``
        (H, W) uint32; 0 on the background.

    Raises
    ------
    StageInputError
        Bad stage or variant (one line naming the file).
    BackendError
        No Blender, Blender failed, or the imported objects do not match the stage's meshes.
    """
    from render_backends.blender_backend.backend import (
        _job_message,
        _job_settings,
        _WorkerCrashed,
        _WorkerTimeout,
    )
    from render_backends.blender_backend.stage_facts import write_override_layer

    unknown = [n for n in names if n not in BACKEND_PASSES]
    if unknown:
        raise BackendError(f"blender: no pass {unknown[0]!r} (renders {', '.join(BACKEND_PASSES)})")
    stage_path = Path(stage_path)
    what, facts, (width, height), extra, pixel_filter = _job_settings(stage_path, variant, options, "render", " passes")
    table = instance_table(stage_path, variant)
    with backend._lock:
        if not backend._finalizer.alive:
            raise BackendError(f"blender: cannot render {what}: backend is closed")
        job_id = next(backend._jobs)
        layer = backend._workdir / f"job{job_id:06d}.usda"
        outputs = {"albedo": backend._workdir / f"job{job_id:06d}_albedo.exr",
                   "geometry": backend._workdir / f"job{job_id:06d}_geometry.exr",
                   "light": backend._workdir / f"job{job_id:06d}_light.exr"}
        write_override_layer(layer, stage_path, facts, variant)
        job = _job_message(facts, layer, outputs["albedo"], (width, height), options, extra, pixel_filter)
        job.update(op="passes", passes=list(names), outputs={k: str(v) for k, v in outputs.items()},
                   instances={i.path: i.instance_id for i in table})
        try:
            try:
                worker = backend._ensure_worker(options.timeout_s)
                worker.truncate_log()
                worker.send(job)
                reply = worker.receive(options.timeout_s)
            except (_WorkerTimeout, _WorkerCrashed) as exc:
                backend._kill_worker()
                raise BackendError(f"blender: {what}: {exc}") from None
            if not reply.get("ok"):
                raise BackendError(f"blender: {what}: {reply.get('error', 'unknown error')}")
            backend.last_seconds = {k: float(v) for k, v in reply.get("seconds", {}).items()}
            out: dict[str, np.ndarray] = {}
            if "albedo" in names:
                chans = _read_multilayer(outputs["albedo"])
                out["albedo"] = np.ascontiguousarray(_channel(chans, "Diffuse Color", "RGB", outputs["albedo"]), dtype=np.float32)
            if set(names) & {"direct", "indirect"}:  # Cycles: Combined = DiffCol x (DiffDir + DiffInd) here
                chans = _read_multilayer(outputs["light"])
                colour = _channel(chans, "Diffuse Color", "RGB", outputs["light"]).astype(np.float64)
                for n, pass_name in (("direct", "Diffuse Direct"), ("indirect", "Diffuse Indirect")):
                    if n in names:
                        light = _channel(chans, pass_name, "RGB", outputs["light"]).astype(np.float64)
                        out[n] = np.ascontiguousarray(colour * light, dtype=np.float32)
                out["_combined"] = _channel(chans, "Combined", "RGB", outputs["light"])
            if set(names) & {"depth", "normals", "instance"}:
                chans = _read_multilayer(outputs["geometry"])
                index = _channel(chans, "Object Index", "X", outputs["geometry"])
                ids = np.rint(index).astype(np.int64)
                if ids.size and (ids.min() < 0 or ids.max() > len(table)):
                    raise BackendError(f"blender: {what}: object index outside 0..{len(table)}")
                covered = ids > 0
                if "instance" in names:
                    out["instance"] = np.ascontiguousarray(ids.astype(np.uint32))
                if "depth" in names:
                    z = _channel(chans, "Depth", "Z", outputs["geometry"]).astype(np.float64)
                    out["depth"] = np.ascontiguousarray(np.where(covered, z, 0.0), dtype=np.float32)
                if "normals" in names:
                    n_world = _channel(chans, "Normal", "XYZ", outputs["geometry"]).astype(np.float64)
                    rot = np.asarray(reply["camera_matrix"], dtype=np.float64)[:3, :3]
                    rot = rot / np.linalg.norm(rot, axis=0, keepdims=True)  # columns: camera axes in world
                    n_cam = n_world @ rot  # row vectors: n_cam = R^T n_world
                    length = np.linalg.norm(n_cam, axis=-1, keepdims=True)
                    n_cam = np.divide(n_cam, length, out=np.zeros_like(n_cam), where=length > 0)
                    out["normals"] = np.ascontiguousarray(np.where(covered[..., None], n_cam, 0.0), dtype=np.float32)
        finally:
            layer.unlink(missing_ok=True)
            for p in outputs.values():
                p.unlink(missing_ok=True)
    for k, v in out.items():
        if v.shape[:2] != (height, width):
            raise BackendError(f"blender: {what}: {k} of shape {v.shape}, expected {(height, width)}")
    backend.last_split_combined = out.pop("_combined", None)  # the light render's Combined (tests)
    return {n: out[n] for n in names}
