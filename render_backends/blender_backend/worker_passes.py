"""The Blender side of the intrinsic passes: runs inside Blender's Python (``bpy``), called by worker.py.

Request ``{"op": "passes", ...}``: the render request's fields plus ``instances`` (prim path ->
instance id, from :func:`render_backends.passes.instance_table`), ``passes`` (which of
``albedo``, ``depth``, ``normals``, ``instance``, ``direct``, ``indirect``) and ``outputs``
(``albedo``, ``geometry`` and ``light``: multilayer OpenEXR paths).  The scene is prepared exactly as for a colour render
(:func:`worker.prepare_scene`), every mesh object gets its instance id as ``pass_index`` (its
prim path rebuilt from the object's parent chain, the importer naming objects after prims), the
lights are switched off (except for the light render), then Cycles renders:

* ``albedo`` -- the Diffuse Color pass (``DiffCol``) with the request's samples and pixel filter,
  so it is filtered over the pixel like the colour image;
* ``light`` (only for the opt-in ``direct`` / ``indirect`` passes, rendered first, lights on, the
  request's bounces, samples and filter: the colour render itself) -- Combined, Diffuse Color,
  Diffuse Direct and Diffuse Indirect;
* ``geometry`` -- one sample per pixel with a 0.01-pixel box filter (a point sample at the pixel
  centre, no anti-aliasing): ``Depth`` (distance along the camera axis, Blender units = metres after
  the importer's unit conversion), ``Normal`` (world space) and ``IndexOB`` (the pass index).

Reply ``{"ok": true, "camera_matrix": 4x4 rows (world), "seconds": {...}}``; the parent turns the
world normals into camera space and the depth of the background (no object) into 0.
"""

from __future__ import annotations

import os
import re
import time

_SUFFIX = re.compile(r"\.\d{3}$")


def _prim_path(obj) -> str:
    """The USD prim path an imported object came from, rebuilt from its parent chain."""
    names = []
    o = obj
    while o is not None:
        names.append(o.name)
        o = o.parent
    return "/" + "/".join(reversed(names))


def _match(obj, instances: dict[str, int]) -> int | None:
    path = _prim_path(obj)
    if path in instances:
        return instances[path]
    stripped = "/".join(_SUFFIX.sub("", part) for part in path.split("/"))  # Blender's name.001 for clashes
    return instances.get(stripped)


def render_passes(job: dict, prepare_scene) -> dict:
    """Handle one passes request (module docstring); returns the reply."""
    import bpy

    t0 = time.perf_counter()
    prepare_scene(job)
    scene = bpy.context.scene
    instances = {str(k): int(v) for k, v in job["instances"].items()}
    seen: dict[int, str] = {}
    for obj in scene.objects:
        if obj.type != "MESH":
            continue
        inst = _match(obj, instances)
        if inst is None:
            raise RuntimeError(f"mesh object {_prim_path(obj)!r} matches no prim of the instance table")
        if inst in seen:
            raise RuntimeError(f"mesh objects {seen[inst]!r} and {_prim_path(obj)!r} both match instance {inst}")
        seen[inst] = _prim_path(obj)
        obj.pass_index = inst
    missing = sorted(set(instances.values()) - set(seen))
    if missing:
        raise RuntimeError(f"{len(missing)} prims of the instance table were not imported as meshes (ids {missing[:5]})")
    vl = scene.view_layers[0]
    im = scene.render.image_settings
    if hasattr(im, "media_type"):  # Blender 5: multilayer EXR is a media type of its own
        im.media_type = "MULTI_LAYER_IMAGE"
    im.file_format = "OPEN_EXR_MULTILAYER"
    im.color_depth = "32"
    im.exr_codec = "ZIP"
    c = scene.cycles
    seconds = {"import": time.perf_counter() - t0}
    want = set(job["passes"])
    if want & {"direct", "indirect"}:  # the colour render's settings, lights on, with the diffuse split
        t = time.perf_counter()
        vl.use_pass_diffuse_color = vl.use_pass_diffuse_direct = vl.use_pass_diffuse_indirect = True
        vl.use_pass_z = vl.use_pass_normal = vl.use_pass_object_index = False
        scene.render.filepath = job["outputs"]["light"]
        bpy.ops.render.render(write_still=True)
        if not os.path.isfile(job["outputs"]["light"]):
            raise RuntimeError("Cycles finished but wrote no light-pass file")
        vl.use_pass_diffuse_direct = vl.use_pass_diffuse_indirect = False
        seconds["light"] = time.perf_counter() - t
    for obj in scene.objects:
        if obj.type == "LIGHT":
            obj.hide_render = True  # no other pass needs light
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 0
    if "albedo" in want:
        t = time.perf_counter()
        vl.use_pass_diffuse_color = True
        vl.use_pass_z = vl.use_pass_normal = vl.use_pass_object_index = False
        scene.render.filepath = job["outputs"]["albedo"]
        bpy.ops.render.render(write_still=True)
        if not os.path.isfile(job["outputs"]["albedo"]):
            raise RuntimeError("Cycles finished but wrote no albedo file")
        seconds["albedo"] = time.perf_counter() - t
    if want & {"depth", "normals", "instance"}:
        t = time.perf_counter()
        vl.use_pass_diffuse_color = False
        vl.use_pass_z = vl.use_pass_normal = vl.use_pass_object_index = True
        c.samples = 1
        c.pixel_filter_type = "BOX"
        c.filter_width = 0.01
        scene.render.filepath = job["outputs"]["geometry"]
        bpy.ops.render.render(write_still=True)
        if not os.path.isfile(job["outputs"]["geometry"]):
            raise RuntimeError("Cycles finished but wrote no geometry-pass file")
        seconds["geometry"] = time.perf_counter() - t
    m = scene.camera.matrix_world
    return {"ok": True, "camera_matrix": [[float(m[i][j]) for j in range(4)] for i in range(4)], "seconds": seconds}
