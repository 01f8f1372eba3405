"""The Blender side of the Blender backend: runs inside Blender's Python (``bpy``).

Started by :class:`render_backends.blender_backend.backend.BlenderBackend` as one
long-lived process, either as ``python worker.py --reply-fd N`` (a Python with the
``bpy`` module) or as ``blender -b --factory-startup --python worker.py --
--reply-fd N``.  It reads one JSON request per line on stdin and writes one JSON
reply per line to the inherited file descriptor ``N`` (Blender's stdout is noisy,
so replies never go there).  Requests:

``{"op": "versions"}``
    reply ``{"ok": true, "versions": {...}}``.
``{"op": "render", "usd": PATH, "output": PATH, ...}``
    reset Blender to empty factory settings, import ``usd`` (a small override layer
    written by the parent that sublayers the stage and selects the variant), fix
    what the importer leaves out (see :func:`prepare_scene`), render with Cycles
    on the CPU and write a float32 RGB OpenEXR to ``output``; reply
    ``{"ok": true, "seconds": {...}}`` or ``{"ok": false, "error": "..."}``.
``{"op": "save_blend", "blend": PATH, ...}`` (the render request's fields)
    prepare the scene exactly as for ``render``, pack the textures into it, record the
    stage facts as custom properties of the scene (``ccnord_*``) and save it as the
    ``.blend`` file ``blend`` (``ccnord export-blend``); reply ``{"ok": true}``.
``{"op": "passes", ...}`` (the render request's fields and more)
    the intrinsic passes (albedo, depth, normals, instance ids) as multilayer EXR files;
    see :mod:`worker_passes`.
``{"op": "quit"}``
    exit.

Only the standard library and ``bpy`` are used here: the parent has done all USD
reading (with usd-core) and sends plain values.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback

#: Bumped when anything here changes the pixels (recorded by ``versions()``).
WORKER_VERSION = "1"


def _reply(fd: int, message: dict) -> None:
    """Write one JSON line to the reply descriptor (all of it, even on short writes)."""
    data = (json.dumps(message, sort_keys=True) + "\n").encode("utf-8")
    while data:
        n = os.write(fd, data)
        data = data[n:]


def versions() -> dict[str, str]:
    """Versions of Blender and the pieces that shape the pixels."""
    import bpy

    return {
        "blender": bpy.app.version_string,
        "blender_build_hash": bpy.app.build_hash.decode() if isinstance(bpy.app.build_hash, bytes) else str(bpy.app.build_hash),
        "blender_usd": ".".join(str(v) for v in bpy.app.usd.version),
        "blender_ocio": ".".join(str(v) for v in bpy.app.ocio.version),
        "blender_worker": WORKER_VERSION,
    }


def _principled_to_diffuse(material) -> int:
    """Replace every Principled BSDF of ``material`` by a Lambertian Diffuse BSDF.

    The stage contract's materials are purely diffuse (roughness 1, metallic 0,
    specular colour black); Cycles' Diffuse BSDF with roughness 0 is exactly
    Lambertian (``rho / pi``), with no Fresnel-weighted specular layer, coat or
    sheen to switch off.  The base colour (constant or linked texture) and a linked
    normal are carried over.  Returns the number of nodes replaced.
    """
    if material.node_tree is None:
        return 0
    tree = material.node_tree
    replaced = 0
    for node in [n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"]:
        diffuse = tree.nodes.new("ShaderNodeBsdfDiffuse")
        diffuse.location = node.location
        base = node.inputs["Base Color"]
        if base.is_linked:
            tree.links.new(base.links[0].from_socket, diffuse.inputs["Color"])
        else:
            diffuse.inputs["Color"].default_value = tuple(base.default_value)
        diffuse.inputs["Roughness"].default_value = 0.0
        normal = node.inputs.get("Normal")
        if normal is not None and normal.is_linked:
            tree.links.new(normal.links[0].from_socket, diffuse.inputs["Normal"])
        for out in node.outputs:
            for link in list(out.links):
                tree.links.new(diffuse.outputs["BSDF"], link.to_socket)
        tree.nodes.remove(node)
        replaced += 1
    return replaced


def _norm(path: str) -> str:
    import bpy

    return os.path.normcase(os.path.realpath(bpy.path.abspath(path)))


def prepare_scene(job: dict) -> dict:
    """Import the job's USD layer into an empty scene and set every render setting.

    Returns counts of what was fixed (for the reply and the tests).
    """
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(
        filepath=job["usd"],
        import_cameras=True,
        import_lights=True,
        import_materials=True,
        import_meshes=True,
        import_usd_preview=True,
        import_subdivision=False,
        import_textures_mode="IMPORT_NONE",
        create_world_material=False,
        light_intensity_scale=1.0,
        set_frame_range=False,
        read_mesh_uvs=True,
        read_mesh_colors=False,
        scale=1.0,
        merge_parent_xform=False,
    )
    scene = bpy.context.scene
    fixed = {"materials": 0, "images": 0, "lights": 0}

    # Camera: the one named by /Render/Settings (by prim name; the importer names objects after prims).
    cameras = [o for o in scene.objects if o.type == "CAMERA"]
    want = job["camera"]
    cam = next((o for o in cameras if o.name == want["name"]), None) or (cameras[0] if len(cameras) == 1 else None)
    if cam is None:
        raise RuntimeError(f"camera {want['name']!r} not found after USD import (cameras: {[o.name for o in cameras]})")
    scene.camera = cam
    cdata = cam.data
    # Only ratios matter for the field of view; set them from the stage.  When the image
    # aspect differs from the aperture's (a resolution override), follow UsdRender's
    # default aspectRatioConformPolicy "expandAperture": the image shows all of the
    # aperture and more along the other axis.
    width, height = (int(v) for v in job["resolution"])
    h_ap, v_ap = float(want["horizontal_aperture"]), float(want["vertical_aperture"])
    cdata.type = "PERSP"
    cdata.sensor_width = h_ap
    cdata.sensor_height = v_ap
    cdata.sensor_fit = "VERTICAL" if width * v_ap > h_ap * height else "HORIZONTAL"
    cdata.lens = float(want["focal_length"])
    cdata.shift_x = 0.0
    cdata.shift_y = 0.0
    cdata.clip_start, cdata.clip_end = (float(v) for v in want["clipping_range"])
    cdata.dof.use_dof = False

    # Lights: radius for soft shadows (the importer makes treatAsPoint lights radius 0).
    lights = {o.name: o for o in scene.objects if o.type == "LIGHT"}
    for spec in job["lights"]:
        obj = lights.get(spec["name"])
        if obj is None:
            raise RuntimeError(f"light {spec['name']!r} not found after USD import (lights: {sorted(lights)})")
        ldata = obj.data
        ldata.use_shadow = True
        ldata.cycles.max_bounces = 1024
        if spec["kind"] != "SphereLight":
            continue  # other UsdLux lights stay as Blender's importer made them
        if ldata.type != "POINT":
            raise RuntimeError(f"light {spec['name']!r} imported as {ldata.type}, expected POINT")
        if spec["treat_as_point"]:
            # Blender's importer maps a treatAsPoint, normalize=0 light onto a POINT light of
            # radius 0 and energy pi * intensity (exposure and colour kept), whose radiant
            # intensity is the stage contract's I * 2^exposure * colour.  Giving it the stage's
            # radius for soft shadows changes that: with Blender's normalize off the emission
            # scales with the sphere's area (pi r^2 measured); with normalize on it is
            # independent of the radius and exactly a quarter of the radius-0 value.  So:
            # normalize on, energy times 4 (the plane test checks both radii).
            if spec["normalize"]:
                raise RuntimeError(f"light {spec['name']!r}: treatAsPoint with normalize=1 is outside the stage contract")
            ldata.normalize = True
            ldata.energy = ldata.energy * 4.0
            ldata.shadow_soft_size = float(spec["radius"])
        # A sphere light of uniform radiance, no artificial near-surface falloff.
        ldata.use_soft_falloff = False
        fixed["lights"] += 1
    if len(lights) != len(job["lights"]):
        raise RuntimeError(f"stage has {len(job['lights'])} lights, import gave {len(lights)}")

    # Materials: Lambertian.
    for mat in bpy.data.materials:
        fixed["materials"] += _principled_to_diffuse(mat)

    # Textures: the colour space the stage states (sRGB or raw), by resolved file path.
    spaces = {os.path.normcase(os.path.realpath(p)): cs for p, cs in job["textures"].items()}
    for img in bpy.data.images:
        if img.source != "FILE":
            continue
        key = _norm(img.filepath)
        if key not in spaces:
            raise RuntimeError(f"texture {img.filepath!r} imported but not listed by the stage")
        img.colorspace_settings.name = "sRGB" if spaces[key] == "sRGB" else "Non-Color"
        img.alpha_mode = "NONE"
        fixed["images"] += 1

    # World: black, no hidden ambient light.
    world = bpy.data.worlds.new("ccnord_black")
    if world.node_tree is None:  # Blender 5 worlds have node trees already (use_nodes is deprecated)
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    bg.inputs["Strength"].default_value = 0.0
    scene.world = world

    # Cycles, CPU, deterministic and linear.
    r = scene.render
    r.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.samples = int(job["samples"])
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.seed = int(job["seed"])
    c.use_animated_seed = False
    c.light_sampling_threshold = 0.0
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.use_guiding = False
    c.time_limit = 0.0
    bounces = int(job["bounces"])
    c.max_bounces = bounces
    c.diffuse_bounces = bounces
    c.glossy_bounces = bounces
    c.transmission_bounces = bounces
    c.volume_bounces = 0
    c.transparent_max_bounces = 0
    c.caustics_reflective = False
    c.caustics_refractive = False
    c.blur_glossy = 0.0
    c.pixel_filter_type = job["pixel_filter"]
    c.filter_width = float(job["filter_width"])
    c.film_exposure = 1.0
    c.use_fast_gi = False
    r.film_transparent = False
    r.threads_mode = "FIXED"
    r.threads = int(job["threads"])
    r.resolution_x, r.resolution_y = (int(v) for v in job["resolution"])
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.use_border = False
    r.use_motion_blur = False
    r.use_compositing = False
    r.use_sequencer = False
    r.dither_intensity = 0.0
    r.use_persistent_data = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.view_settings.use_curve_mapping = False
    if hasattr(scene.view_settings, "use_white_balance"):
        scene.view_settings.use_white_balance = False
    if bpy.data.colorspace.working_space != "Linear Rec.709":
        bpy.data.colorspace.working_space = "Linear Rec.709"
    im = r.image_settings
    im.file_format = "OPEN_EXR"
    im.color_mode = "RGB"
    im.color_depth = "32"
    im.exr_codec = "ZIP"
    r.use_file_extension = False
    r.filepath = job["output"]
    return fixed


def render(job: dict) -> dict:
    """Handle one render request; returns the reply."""
    import bpy

    t0 = time.perf_counter()
    fixed = prepare_scene(job)
    t1 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    t2 = time.perf_counter()
    if not os.path.isfile(job["output"]):
        raise RuntimeError("Cycles finished but wrote no image")
    return {"ok": True, "fixed": fixed, "seconds": {"import": t1 - t0, "render": t2 - t1}}


def save_blend(job: dict) -> dict:
    """Handle one save request: the scene as ``render`` would render it, saved as a .blend file."""
    import bpy

    t0 = time.perf_counter()
    fixed = prepare_scene(job)
    scene = bpy.context.scene
    scene.render.filepath = "//" + os.path.splitext(os.path.basename(job["blend_name"]))[0] + ".exr"
    for key, value in sorted(job.get("properties", {}).items()):
        scene["ccnord_" + key] = value
    for img in bpy.data.images:
        if img.source == "FILE" and not img.packed_file:
            img.pack()
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 backup next to the file
    bpy.ops.wm.save_as_mainfile(filepath=job["blend"], check_existing=False, compress=True, relative_remap=False)
    return {"ok": True, "fixed": fixed, "seconds": {"export": time.perf_counter() - t0}}


def _save_coverage() -> None:
    """Save the coverage data of this process, when the test suite measures it.

    Coverage starts in the worker by itself (the ``.pth`` file of ``coverage`` in the Blender
    venv, with the configuration that ``patch = subprocess`` passes in the environment) but
    saves only at interpreter exit, which ``os._exit`` skips; this saves it first. A no-op
    where coverage is not installed or not running.
    """
    try:
        import coverage
    except ImportError:
        return
    cov = coverage.Coverage.current()
    if cov is not None:
        cov.stop()
        cov.save()


def main(argv: list[str]) -> int:
    if "--" in argv:  # blender -b --python worker.py -- --reply-fd N
        argv = argv[argv.index("--") + 1 :]
    else:
        argv = argv[1:]
    if len(argv) < 2 or argv[0] != "--reply-fd":
        print("usage: worker.py --reply-fd N", file=sys.stderr)
        return 2
    fd = int(argv[1])
    try:
        import bpy  # noqa: F401
    except Exception as exc:  # the reply tells the parent why this Python is no Blender
        _reply(fd, {"ok": False, "ready": False, "error": f"cannot import bpy: {exc}"})
        return 1
    _reply(fd, {"ok": True, "ready": True, "versions": versions()})
    for line in sys.stdin:
        line = line.strip()
        if not line:
            continue
        try:
            req = json.loads(line)
            op = req.get("op")
            if op == "quit":
                _reply(fd, {"ok": True})
                return 0
            if op == "versions":
                reply = {"ok": True, "versions": versions()}
            elif op == "render":
                reply = render(req)
            elif op == "save_blend":
                reply = save_blend(req)
            elif op == "passes":  # intrinsic passes (issue 14): worker_passes.py beside this file
                sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
                from worker_passes import render_passes

                reply = render_passes(req, prepare_scene)
            else:
                reply = {"ok": False, "error": f"unknown op {op!r}"}
        except Exception as exc:  # reported to the parent, the worker stays usable
            traceback.print_exc()
            reply = {"ok": False, "error": f"{type(exc).__name__}: {exc}".splitlines()[0]}
        sys.stdout.flush()
        sys.stderr.flush()
        _reply(fd, reply)
    return 0


if __name__ == "__main__":
    code = main(sys.argv)
    sys.stdout.flush()
    sys.stderr.flush()
    _save_coverage()
    # bpy's atexit handlers can be slow or noisy; the parent only needs the exit code.
    os._exit(code)
