"""Intrinsic passes from the VTK backend: albedo, depth, normals and instance ids (docs/passes.md).

Three rasterisations of the actors :meth:`VTKBackend._build` makes for the colour image (same
geometry, camera and textures), each with a fragment-shader replacement of VTK's lighting code
(``//VTK::Light::Impl``) and the RGBA32F colour attachment the colour render uses:

1. **albedo**, at the colour render's ``s x s`` supersampling: the fragment colour is the
   material's ``diffuseColor`` (VTK multiplies the float texture in afterwards, exactly as it does
   for the lit image), box-filtered like the colour image.  So ``lit / albedo`` is the lighting
   term alone, per sub-pixel, to float rounding.
2. **normals**, one sample per pixel centre (the renderer's viewport shrunk to the lower-left
   ``1/s`` of the supersampled window, so nothing is re-allocated): the interpolated view-space
   normal ``normalVCVSOutput``, normalised.  VTK's view coordinates are the USD camera frame
   (+X right, +Y up, looking down -Z).
3. **depth and ids**, same pixel centres: ``R = -z`` of the fragment's view-space position
   (scene units, float32 from the interpolated vertex position, no depth-buffer quantisation),
   ``G`` = the instance id, carried as the actor's diffuse colour (one shader program for all
   actors).  No blending, no anti-aliasing: ids are exact integers.

Coverage (alpha) marks the background: depth, normals and ids are 0 there.  Lighting and shadows
are not computed: these passes cost rasterisation and read-back only (bench/bench_passes.py).

The opt-in split passes: VTK renders direct light only, so ``direct`` is the colour render itself
(:meth:`VTKBackend.render`, one more full render) and ``indirect`` is 0.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from render_backends.base import BackendError, RenderOptions
from render_backends.passes import BACKEND_PASSES, GEOMETRY_PASSES, instance_table_of_stage

_ALBEDO_GLSL = "//VTK::Light::Impl\n  gl_FragData[0] = vec4(diffuseColor, 1.0);\n"
_NORMAL_GLSL = "//VTK::Light::Impl\n  gl_FragData[0] = vec4(normalize(normalVCVSOutput), 1.0);\n"
_DEPTH_ID_GLSL = "//VTK::Light::Impl\n  gl_FragData[0] = vec4(-vertexVC.z, diffuseColorUniform.r, 0.0, 1.0);\n"


def _actors(renderer) -> list:
    coll = renderer.GetActors()
    coll.InitTraversal()
    return [coll.GetNextActor() for _ in range(coll.GetNumberOfItems())]


def _set_shader(actors: list, glsl: str) -> None:
    for actor in actors:
        sp = actor.GetShaderProperty()
        sp.ClearAllFragmentShaderReplacements()
        sp.AddFragmentShaderReplacement("//VTK::Light::Impl", True, glsl, False)


def _grab_viewport(window, width: int, height: int) -> np.ndarray:
    """Render; the (height, width, 4) float32 lower-left region of the float attachment, row 0 = top."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkFloatArray

    window.Render()
    rgba = vtkFloatArray()
    window.GetRGBAPixelData(0, 0, width - 1, height - 1, 0, rgba, 0)
    img = vtk_to_numpy(rgba)
    if img.size != width * height * 4:
        raise BackendError(f"vtk backend: read back {img.size} pass values for {width}x{height}")
    return img.reshape(height, width, 4)[::-1]


def render_passes(backend, stage_path: Path, variant: str | None, options: RenderOptions,
                  names: tuple[str, ...] = GEOMETRY_PASSES) -> dict[str, np.ndarray]:
    """Render the backend passes ``names`` of ``stage_path`` with a :class:`VTKBackend`.

    Parameters
    ----------
    backend
        An open :class:`render_backends.vtk_backend.backend.VTKBackend` (its GL window, texture
        cache and scene building are reused).
    stage_path, variant, options
        As for :meth:`VTKBackend.render` (``supersampling`` and ``resolution`` are honoured).
    names
        Any of ``albedo``, ``depth``, ``normals``, ``instance``, ``direct``, ``indirect``.

    Returns
    -------
    dict
        ``albedo`` (H, W, 3) float32; ``depth`` (H, W) float32 metres along the camera axis;
        ``normals`` (H, W, 3) float32 unit camera-space normals; ``instance`` (H, W) uint32;
        ``direct`` (H, W, 3) the colour render, ``indirect`` zeros of its shape.
        Background pixels are 0 in all of them.  ``backend.last_timings`` gets the seconds.

    Raises
    ------
    StageUnusable
        Unusable stage (one line naming the file; an InputError, a BackendError and a ValueError).
    BackendError
        Closed backend, bad options, or a stage whose meshes do not match its id table.
    """
    from render_backends.base import open_stage_with_variant
    from render_backends.vtk_backend.backend import box_filter, read_stage_or_refuse

    unknown = [n for n in names if n not in BACKEND_PASSES]
    if unknown:
        raise BackendError(f"vtk backend: no pass {unknown[0]!r} (renders {', '.join(BACKEND_PASSES)})")
    if backend._closed:
        raise BackendError("vtk backend: render_passes() after close()")
    s = int(options.supersampling)
    if s < 1 or s != options.supersampling:
        raise BackendError(f"vtk backend: supersampling must be a positive integer, got {options.supersampling!r}")
    split = {}
    if "direct" in names or "indirect" in names:  # direct light only: the colour render is all of it
        image = backend.render(stage_path, variant, options)
        split = {"direct": image, "indirect": np.zeros_like(image)}
        names_raster = tuple(n for n in names if n not in split)
        if not names_raster:
            return {n: split[n] for n in names}
        return {**render_passes(backend, stage_path, variant, options, names_raster), **{n: split[n] for n in names if n in split}}
    t0 = time.perf_counter()
    scene = read_stage_or_refuse(stage_path, variant, None)
    width, height = options.resolution or scene.resolution
    if width <= 0 or height <= 0:
        raise BackendError(f"vtk backend: bad resolution {width}x{height}")
    sw, sh = width * s, height * s
    out: dict[str, np.ndarray] = {}
    table = ()
    if "instance" in names:
        table = instance_table_of_stage(open_stage_with_variant(Path(stage_path), variant))
        if tuple(i.path for i in table) != tuple(m.path for m in scene.meshes):
            raise BackendError(f"vtk backend: {stage_path}: rendered meshes do not match the stage's instance table")
    backend._ensure_window()
    backend._attach_float_target(sw, sh)
    backend._build(scene, sw, sh)
    renderer, window = backend._renderer, backend._window
    actors = _actors(renderer)
    t1 = time.perf_counter()
    try:
        if "albedo" in names:
            _set_shader(actors, _ALBEDO_GLSL)
            out["albedo"] = box_filter(_grab_viewport(window, sw, sh)[..., :3], s)
        t2 = time.perf_counter()
        for actor in actors:  # geometry passes: no texture modulation
            actor.SetTexture(None)
        renderer.SetViewport(0.0, 0.0, 1.0 / s, 1.0 / s)
        coverage = None
        if "normals" in names:
            _set_shader(actors, _NORMAL_GLSL)
            rgba = _grab_viewport(window, width, height)
            coverage = rgba[..., 3] > 0.5
            normals = np.where(coverage[..., None], rgba[..., :3], 0.0).astype(np.float32)
            out["normals"] = np.ascontiguousarray(normals)
        if "depth" in names or "instance" in names:
            for actor, inst in zip(actors, range(1, len(actors) + 1)):
                actor.GetProperty().SetDiffuseColor(float(inst), 0.0, 0.0)
            _set_shader(actors, _DEPTH_ID_GLSL)
            rgba = _grab_viewport(window, width, height)
            coverage = rgba[..., 3] > 0.5
            if "depth" in names:
                depth = np.where(coverage, rgba[..., 0].astype(np.float64) * scene.meters_per_unit, 0.0)
                out["depth"] = np.ascontiguousarray(depth, dtype=np.float32)
            if "instance" in names:
                ids = np.where(coverage, np.rint(rgba[..., 1]), 0.0)
                if ids.size and (ids.min() < 0 or ids.max() > len(actors)):
                    raise BackendError(f"vtk backend: {stage_path}: id pass read back ids outside 0..{len(actors)}")
                out["instance"] = np.ascontiguousarray(ids.astype(np.uint32))
        t3 = time.perf_counter()
    finally:
        renderer.SetViewport(0.0, 0.0, 1.0, 1.0)
        for actor in actors:
            actor.GetShaderProperty().ClearAllFragmentShaderReplacements()
        renderer.RemoveAllViewProps()
    backend.last_timings = {"read_stage_s": t1 - t0, "albedo_s": t2 - t1, "geometry_s": t3 - t2,
                            "triangles": scene.triangle_count}
    return {n: out[n] for n in names}
