"""Benchmark of the VTK backend: seconds per render, peak memory, supersampling error against run time.

Usage::

    .venv/bin/python bench/bench_vtk.py [--cores 1] [--repeats 7] [--reference-ss 8] [--out bench_vtk.json]

Scenes (all 1400x965, the paper's resolution):

* ``synthetic``: written here, following stages/README.md: a textured floor and 19 textured meshes
  (spheres, boxes, cylinders, cones, capsules; 8-bit sRGB PNG textures of 512x512), each in its own
  ``../assets/meshes/*.usdc`` layer placed by an ``xformOp`` chain; a SphereLight of radius 0.05 m
  with ``I = pi d_min^2``.
* ``generated_*``: scenes from the project's generator (``ccnord_usd.dataset.generate_dataset``),
  when it is importable.
* ``*_hard``: the same stage with the light's radius overridden to 0 in a small layer on top
  (point light, hard shadows).

Measured: median / min / max seconds per canonical render (whole ``VTKBackend.render``: reading the
stage, rasterising, shadow rays, box filter) after one warm-up render, with the per-step medians;
peak RSS; then, for supersampling factors 1..4, the error against a render at ``--reference-ss``
(max abs, mean abs, RMSE, max relative over pixels above 5 % of the image maximum) and the run
time.  Wall times are inflated when other processes share the cores (see the load average
printed first); the CPU time of the process (VTK's llvmpipe threads included) is printed too.  ``--cores 1`` pins the process (and llvmpipe's and Embree's threads) to one core.

``--baseline-shadows REV`` (e.g. ``4355b27``) instead compares the shadow pass of git revision REV
(its ``render_backends/vtk_backend/shadows.py``, loaded beside today's) with today's, interleaved
in one process on the same scenes at supersampling 1, 2 and 3: whether the renders are
bit-identical, and the CPU seconds per render and per step (median over ``--repeats``).
``--baseline REV`` does the same with REV's whole backend (``backend.py``, ``shadows.py``,
``gl_probe.py``; both share the process's one GL window); ``--only NAMES`` keeps some scenes.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


# ----------------------------------------------------------------------------- the synthetic scene


def _uv_and_normals(mesh, kind: str, tile_m: float):
    """faceVarying (normals, st) for a trimesh mesh: smooth normals for round shapes, cylindrical st."""
    corners = mesh.vertices[mesh.faces].reshape(-1, 3)
    if kind in ("box",):
        normals = np.repeat(mesh.face_normals, 3, axis=0)
    else:
        normals = mesh.vertex_normals[mesh.faces].reshape(-1, 3)
    ang = np.arctan2(corners[:, 1], corners[:, 0])
    tri_ang = ang.reshape(-1, 3)
    # unwrap the seam per triangle
    ref = tri_ang[:, :1]
    tri_ang = np.where(tri_ang - ref > math.pi, tri_ang - 2 * math.pi, np.where(tri_ang - ref < -math.pi, tri_ang + 2 * math.pi, tri_ang))
    radius = max(float(np.abs(corners[:, :2]).max()), 1e-3)
    s = tri_ang.reshape(-1) * radius / tile_m
    t = corners[:, 2] / tile_m
    if kind == "box":
        s = (corners[:, 0] + corners[:, 1]) / tile_m
    return normals, np.stack([s, t], axis=1)


def _texture_png(path: Path, rng: np.random.Generator, size: int = 512) -> None:
    from PIL import Image

    base = rng.uniform(40, 230, size=3)
    alt = rng.uniform(40, 230, size=3)
    yy, xx = np.mgrid[0:size, 0:size]
    period = int(rng.integers(16, 96))
    pattern = ((xx // period + yy // period) % 2).astype(np.float64)
    noise = rng.normal(0, 8, size=(size, size, 1))
    img = base * (1 - pattern[..., None]) + alt * pattern[..., None] + noise
    Image.fromarray(np.clip(np.rint(img), 0, 255).astype(np.uint8)).save(path)


def write_synthetic_scene(root: Path, n_objects: int = 19, seed: int = 5) -> Path:
    """Write ``root/stages/scene.usda`` with assets in ``root/assets``; returns the stage path."""
    import trimesh
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade, Vt

    rng = np.random.default_rng(seed)
    (root / "stages").mkdir(parents=True, exist_ok=True)
    (root / "assets" / "meshes").mkdir(parents=True, exist_ok=True)
    (root / "assets" / "textures").mkdir(parents=True, exist_ok=True)
    stage_path = root / "stages" / "scene.usda"
    stage = Usd.Stage.CreateNew(str(stage_path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    scene = UsdGeom.Xform.Define(stage, "/Scene")
    stage.SetDefaultPrim(scene.GetPrim())
    UsdGeom.Scope.Define(stage, "/Scene/Looks")
    UsdGeom.Xform.Define(stage, "/Scene/Geometry")
    objects = [("floor", trimesh.creation.box(extents=(8.0, 8.0, 0.02)), (0.0, 0.0, -0.01), 0.0)]
    kinds = ["sphere", "box", "cylinder", "cone", "capsule"]
    placed: list[tuple[float, float, float]] = []
    for i in range(n_objects):
        kind = kinds[i % len(kinds)]
        size = float(rng.uniform(0.15, 0.4))
        if kind == "sphere":
            m = trimesh.creation.icosphere(subdivisions=4, radius=size)
            m.apply_translation((0, 0, size))
        elif kind == "box":
            m = trimesh.creation.box(extents=(size * 1.6, size * 1.2, size * 1.4))
            m.apply_translation((0, 0, size * 0.7))
        elif kind == "cylinder":
            m = trimesh.creation.cylinder(radius=size * 0.6, height=size * 2, sections=96)
            m.apply_translation((0, 0, size))
        elif kind == "cone":
            m = trimesh.creation.cone(radius=size * 0.7, height=size * 2, sections=96)
        else:
            m = trimesh.creation.capsule(height=size * 1.5, radius=size * 0.5, count=[48, 48])
            m.apply_translation((0, 0, size * 1.25))
        for _ in range(200):
            xy = rng.uniform(-1.8, 1.8, size=2)
            if all(math.hypot(xy[0] - px, xy[1] - py) > size + pr + 0.05 for px, py, pr in placed):
                break
        placed.append((float(xy[0]), float(xy[1]), size))
        objects.append((f"{kind}_{i:02d}", m, (float(xy[0]), float(xy[1]), 0.0), float(rng.uniform(0, 360))))
    for i, (name, m, translate, yaw) in enumerate(objects):
        normals, st = _uv_and_normals(m, "box" if name == "floor" or name.startswith("box") else "round", 0.5)
        layer = root / "assets" / "meshes" / f"{name}.usdc"
        sub = Usd.Stage.CreateNew(str(layer))
        mesh = UsdGeom.Mesh.Define(sub, "/Mesh")
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(m.vertices, dtype=np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(m.faces), 3, dtype=np.int32)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(m.faces, dtype=np.int32).reshape(-1)))
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(normals.astype(np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateDoubleSidedAttr(False)
        pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        pv.Set(Vt.Vec2fArray.FromNumpy(st.astype(np.float32)))
        sub.SetDefaultPrim(mesh.GetPrim())
        sub.GetRootLayer().Save()
        prim = UsdGeom.Mesh.Define(stage, f"/Scene/Geometry/{name}")
        prim.GetPrim().GetReferences().AddReference(f"../assets/meshes/{name}.usdc")
        xf = UsdGeom.Xformable(prim)
        rot = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 0, 1), yaw))
        xf.AddTransformOp().Set(rot * Gf.Matrix4d().SetTranslate(Gf.Vec3d(*translate)))
        tex_file = root / "assets" / "textures" / f"tex_{i:02d}.png"
        _texture_png(tex_file, rng)
        mat = UsdShade.Material.Define(stage, f"/Scene/Looks/M_{name}")
        surf = UsdShade.Shader.Define(stage, f"/Scene/Looks/M_{name}/PreviewSurface")
        surf.CreateIdAttr("UsdPreviewSurface")
        surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
        surf.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
        surf.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        surf.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
        tex = UsdShade.Shader.Define(stage, f"/Scene/Looks/M_{name}/Texture")
        tex.CreateIdAttr("UsdUVTexture")
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(f"../assets/textures/{tex_file.name}")
        tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
        tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
        tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
        reader = UsdShade.Shader.Define(stage, f"/Scene/Looks/M_{name}/StReader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
        surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
        mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(prim.GetPrim()).Bind(mat)
    light_pos = Gf.Vec3d(0.8, -0.6, 2.2)
    d_min = 2.2 - 0.8  # below the lowest distance to the tallest object top (about 0.8 m high at most)
    lt = UsdLux.SphereLight.Define(stage, "/Scene/Light")
    lt.CreateIntensityAttr(math.pi * d_min**2)
    lt.CreateExposureAttr(0.0)
    lt.CreateNormalizeAttr(False)
    lt.CreateRadiusAttr(0.05)
    lt.CreateTreatAsPointAttr(True)
    lt.AddTranslateOp().Set(light_pos)
    cam = UsdGeom.Camera.Define(stage, "/Scene/Camera")
    cam.CreateFocalLengthAttr(30.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(36.0 * 965 / 1400)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    eye = Gf.Vec3d(0.0, -4.2, 2.6)
    look = Gf.Matrix4d().SetLookAt(eye, Gf.Vec3d(0, 0, 0.25), Gf.Vec3d(0, 0, 1)).GetInverse()
    UsdGeom.Xformable(cam).AddTransformOp().Set(look)
    vset = scene.GetPrim().GetVariantSets().AddVariantSet("illuminant")
    for name, color in (("canonical", (1.0, 1.0, 1.0)), ("warm", (1.0, 0.7, 0.4))):
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            stage.OverridePrim("/Scene/Light").CreateAttribute("inputs:color", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    vset.SetVariantSelection("canonical")
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateResolutionAttr(Gf.Vec2i(1400, 965))
    settings.CreateCameraRel().SetTargets([cam.GetPath()])
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")
    stage.GetRootLayer().Save()
    return stage_path


def hard_shadow_variant(stage_path: Path) -> Path:
    """A layer next to ``stage_path`` that sublayers it and sets the light's radius to 0."""
    from render_backends.usd_scene import read_scene

    light = read_scene(stage_path).light.path
    parts = [p for p in light.split("/") if p]
    out = stage_path.with_name(stage_path.stem + "_hard.usda")
    body = "".join(f'{"    " * i}over "{p}"\n{"    " * i}{{\n' for i, p in enumerate(parts))
    body += f'{"    " * len(parts)}float inputs:radius = 0\n'
    body += "".join(f'{"    " * i}}}\n' for i in reversed(range(len(parts))))
    header = f'#usda 1.0\n(\n    defaultPrim = "{parts[0]}"\n    renderSettingsPrimPath = "/Render/Settings"\n    subLayers = [@./{stage_path.name}@]\n)\n\n'
    out.write_text(header + body)
    return out


# ----------------------------------------------------------------------------- measuring


def _time_renders(backend, stage: Path, options, repeats: int) -> dict:
    backend.render(stage, None, options)  # warm-up: texture decode/upload, shader compile, window size
    times, cpu, steps = [], [], []
    for _ in range(repeats):
        c, t = time.process_time(), time.perf_counter()
        backend.render(stage, None, options)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
        steps.append(dict(backend.last_timings))
    keys = [k for k in steps[0] if k.endswith("_s")]
    return {
        "median_s": statistics.median(times), "min_s": min(times), "max_s": max(times), "repeats": repeats,
        "cpu_median_s": statistics.median(cpu), "cpu_min_s": min(cpu), "cpu_max_s": max(cpu),
        "steps_median_s": {k: statistics.median(s[k] for s in steps) for k in keys},
        "shaded_fraction": steps[0]["shaded_fraction"], "triangles": steps[0]["triangles"],
    }


def _errors(img: np.ndarray, ref: np.ndarray) -> dict:
    d = img.astype(np.float64) - ref.astype(np.float64)
    bright = ref > 0.05 * float(ref.max())
    rel = np.abs(d[bright]) / ref[bright]
    return {"max_abs": float(np.abs(d).max()), "mean_abs": float(np.abs(d).mean()), "rmse": float(np.sqrt((d**2).mean())),
            "p99_abs": float(np.quantile(np.abs(d), 0.99)), "max_rel_bright": float(rel.max()) if rel.size else 0.0}


def shadow_map_timing(stage: Path, supersampling: int, repeats: int, map_size: int = 2048) -> dict:
    """Seconds per frame of the alternative design: VTK's vtkShadowMapPass with a spot light (timing only).

    The same actors, light position and float colour attachment as the backend, but shadows from a
    ``map_size``^2 shadow map of a spot light (cone 80 degrees) aimed at the scene's centre instead of
    shadow rays; run in its own process (``--shadow-map-timing``).  The two vtkShadowMapPass bugs
    (textured receivers darkened, aspect ratio) are not fixed here: they do not change the cost.
    """
    from vtkmodules.vtkRenderingOpenGL2 import vtkCameraPass, vtkRenderPassCollection, vtkSequencePass, vtkShadowMapPass

    from render_backends.base import RenderOptions
    from render_backends.usd_scene import read_scene
    from render_backends.vtk_backend import VTKBackend, box_filter

    backend = VTKBackend()
    backend.render(stage, None, RenderOptions(supersampling=supersampling))  # window, textures, target size
    scene = read_scene(stage, None)  # textures from the process asset cache, as the backend reads them
    w, h = scene.resolution
    sw, sh = w * supersampling, h * supersampling
    backend._build(scene, sw, sh)
    ren = backend._renderer
    light = ren.GetLights().GetItemAsObject(0)
    lo, hi = scene.bounds()
    light.SetFocalPoint(*((lo + hi) / 2))
    light.SetConeAngle(80.0)
    shadows = vtkShadowMapPass()
    shadows.GetShadowMapBakerPass().SetResolution(map_size)
    passes = vtkRenderPassCollection()
    passes.AddItem(shadows.GetShadowMapBakerPass())
    passes.AddItem(shadows)
    seq = vtkSequencePass()
    seq.SetPasses(passes)
    cam_pass = vtkCameraPass()
    cam_pass.SetDelegatePass(seq)
    ren.SetPass(cam_pass)
    backend._grab(sw, sh)
    times, cpu = [], []
    for i in range(repeats):
        light.SetPosition(*(scene.light.position + 1e-4 * (i + 1)))  # a moved light forces a new shadow map
        c, t = time.process_time(), time.perf_counter()
        rgba, _ = backend._grab(sw, sh)
        box_filter(rgba[..., :3], supersampling)
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "cpu_median_s": statistics.median(cpu), "map_size": map_size}


def _baseline_modules(rev: str, work: Path, whole_backend: bool):
    """Revision ``rev``'s ``shadows.py`` (and, with ``whole_backend``, its ``backend.py`` and ``gl_probe.py``)
    loaded beside today's as the package ``baseline_vtk`` (imports of ``render_backends.vtk_backend.*``
    rewritten to it; everything else, e.g. ``usd_scene``, is today's)."""
    import importlib
    import subprocess

    pkg = work / "baseline_vtk"
    pkg.mkdir(exist_ok=True)
    (pkg / "__init__.py").write_text("")
    for name in (("shadows", "backend", "gl_probe") if whole_backend else ("shadows",)):
        src = subprocess.run(["git", "-C", str(REPO), "show", f"{rev}:render_backends/vtk_backend/{name}.py"],
                             check=True, capture_output=True, text=True).stdout
        (pkg / f"{name}.py").write_text(src.replace("render_backends.vtk_backend.", "baseline_vtk."))
    sys.path.insert(0, str(work))
    try:
        return {n: importlib.import_module(f"baseline_vtk.{n}") for n in ("shadows", "backend") if (pkg / f"{n}.py").is_file()}
    finally:
        sys.path.remove(str(work))


def compare_shadows(rev: str, scenes: dict[str, Path], repeats: int, work: Path, out: Path | None,
                    whole_backend: bool = False, supersamplings: tuple[int, ...] = (1, 2, 3)) -> int:
    """Revision ``rev``'s shadow pass (``whole_backend``: its whole backend) against today's: bit-identity
    and CPU seconds, interleaved in one process (see the module docstring)."""
    import render_backends.vtk_backend.backend as bk
    import render_backends.vtk_backend.shadows as today
    from render_backends.base import RenderOptions
    from render_backends.vtk_backend import VTKBackend

    base = _baseline_modules(rev, work, whole_backend)
    backend = VTKBackend()
    if whole_backend:
        base["backend"]._SHARED_GL = bk._SHARED_GL  # one GL window per process (destroying one breaks the other)
        backends = {"baseline": base["backend"].VTKBackend(), "today": backend}
    else:
        backends = {"baseline": backend, "today": backend}

    def use(key: str) -> None:
        if not whole_backend:
            mod = base["shadows"] if key == "baseline" else today
            bk.light_visibility, bk.OcclusionScene, bk.DepthUnprojector = mod.light_visibility, mod.OcclusionScene, mod.DepthUnprojector

    what = "backend" if whole_backend else "shadow pass"
    report: dict = {"revision": rev, "compared": what, "load_average_at_start": os.getloadavg(), "scenes": {}}
    print(f"# {what} of {rev} vs today (CPU s per render, median of {repeats}; load {os.getloadavg()[0]:.1f})")
    print("| scene | ss | identical | baseline CPU s | today CPU s | today/baseline | baseline shadows wall s | today shadows wall s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    try:
        for name, stage in scenes.items():
            for ss in supersamplings:
                opts = RenderOptions(supersampling=ss)
                cpu = {k: [] for k in backends}
                sh = {k: [] for k in backends}
                imgs = {}
                for key, b in backends.items():  # warm-up (window size, textures)
                    use(key)
                    b.render(stage, None, opts)
                for _ in range(repeats):
                    for key, b in backends.items():
                        use(key)
                        c = time.process_time()
                        imgs[key] = b.render(stage, None, opts)
                        cpu[key].append(time.process_time() - c)
                        sh[key].append(b.last_timings["shadows_s"])  # wall seconds of the shadow step
                same = imgs["baseline"].tobytes() == imgs["today"].tobytes()
                row = {"identical": same, **{f"{k}_cpu_s": statistics.median(v) for k, v in cpu.items()},
                       **{f"{k}_cpu_all_s": v for k, v in cpu.items()},
                       **{f"{k}_shadows_wall_s": statistics.median(v) for k, v in sh.items()}}
                report["scenes"][f"{name}@ss{ss}"] = row
                print(f"| {name} | {ss} | {same} | {row['baseline_cpu_s']:.3f} | {row['today_cpu_s']:.3f} | "
                      f"{row['today_cpu_s'] / row['baseline_cpu_s']:.2f} | {row['baseline_shadows_wall_s']:.3f} | "
                      f"{row['today_shadows_wall_s']:.3f} |", flush=True)
    finally:
        use("today")
        for b in backends.values():
            b.close()
    report["load_average_at_end"] = os.getloadavg()
    print(f"(load average at the end {os.getloadavg()[0]:.1f})")
    if out:
        out.write_text(json.dumps(report, indent=2, sort_keys=True))
    return 0 if all(r["identical"] for r in report["scenes"].values()) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cores", type=int, default=1, help="pin to this many cores (0 = no pinning; default 1)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--reference-ss", type=int, default=8, help="supersampling of the reference (default 8)")
    ap.add_argument("--generated", type=int, default=2, help="generated scenes to include (default 2, 0 = none)")
    ap.add_argument("--skip-ss-study", action="store_true")
    ap.add_argument("--out", type=Path, help="also write the results as JSON here")
    ap.add_argument("--shadow-map-timing", nargs=2, metavar=("STAGE", "SS"), help=argparse.SUPPRESS)
    ap.add_argument("--baseline-shadows", metavar="REV", help="compare REV's shadows.py with today's (see above)")
    ap.add_argument("--baseline", metavar="REV", help="compare REV's whole VTK backend with today's (see above)")
    ap.add_argument("--ss", default="1,2,3", help="supersampling factors of the comparison (default 1,2,3)")
    ap.add_argument("--generator-version", default=None, help="generator version of the generated scenes (default: the newest)")
    ap.add_argument("--only", default=None, help="comma-separated scene names to keep (e.g. generated_00000,synthetic)")
    args = ap.parse_args(argv)
    if args.cores > 0:
        os.sched_setaffinity(0, set(sorted(os.sched_getaffinity(0))[: args.cores]))
    if args.shadow_map_timing:
        r = shadow_map_timing(Path(args.shadow_map_timing[0]), int(args.shadow_map_timing[1]), args.repeats)
        print(json.dumps(r))
        return 0
    from render_backends.base import RenderOptions
    from render_backends.vtk_backend import VTKBackend

    work = Path(tempfile.mkdtemp(prefix="bench_vtk_"))
    scenes: dict[str, Path] = {"synthetic": write_synthetic_scene(work / "synthetic")}
    if args.generated > 0:
        try:
            from ccnord_usd.dataset import generate_dataset
            from ccnord_usd.spec import spec_from_recipe

            extra = {"generator_version": args.generator_version} if args.generator_version else {}
            generate_dataset(work / "generated", spec_from_recipe(2024, args.generated, **extra), quiet=True)
            for p in sorted((work / "generated" / "stages").glob("scene_*.usda")):
                scenes[f"generated_{p.stem[-5:]}"] = p
        except Exception as exc:  # noqa: BLE001 - the generator is optional here
            print(f"(generated scenes skipped: {exc})", file=sys.stderr)
    for name in list(scenes):
        scenes[f"{name}_hard"] = hard_shadow_variant(scenes[name])
    if args.only:
        keep = set(args.only.split(","))
        scenes = {k: v for k, v in scenes.items() if k in keep}
    if args.baseline_shadows or args.baseline:
        return compare_shadows(args.baseline or args.baseline_shadows, scenes, args.repeats, work, args.out,
                               whole_backend=bool(args.baseline), supersamplings=tuple(int(x) for x in args.ss.split(",")))
    backend = VTKBackend()
    results: dict = {
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpu": platform.processor() or platform.machine(),
                    "cores_used": len(os.sched_getaffinity(0)), "cores_total": os.cpu_count(),
                    "LP_NUM_THREADS": os.environ.get("LP_NUM_THREADS", "(unset)")},
        "versions": backend.versions(), "renders": {}, "supersampling_study": {},
    }
    results["machine"]["load_average_at_start"] = os.getloadavg()
    print(f"# VTK backend benchmark ({results['machine']['cores_used']} of {os.cpu_count()} cores; "
          f"{results['versions'].get('gl_renderer')}; load average {os.getloadavg()[0]:.1f})")
    print("| scene | ss | median s | min s | max s | CPU median s | read | raster | shadows | filter | shaded | triangles |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, stage in scenes.items():
        for ss in (1, 2):
            r = _time_renders(backend, stage, RenderOptions(supersampling=ss), args.repeats)
            results["renders"][f"{name}@ss{ss}"] = r
            st = r["steps_median_s"]
            print(f"| {name} | {ss} | {r['median_s']:.3f} | {r['min_s']:.3f} | {r['max_s']:.3f} | {r['cpu_median_s']:.3f} | {st['read_stage_s']:.3f} | "
                  f"{st['rasterise_s']:.3f} | {st['shadows_s']:.3f} | {st['filter_s']:.3f} | {r['shaded_fraction']:.2f} | {r['triangles']} |",
                  flush=True)
    results["peak_rss_after_timing_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print("\n## alternative: vtkShadowMapPass (spot light, 2048^2 map), seconds per frame incl. float read-back")
    print("| scene | ss | median s | min s | max s | CPU median s |")
    print("| --- | --- | --- | --- | --- | --- |")
    results["shadow_map_pass"] = {}
    import subprocess

    for ss in (1, 2) if "synthetic" in scenes else ():  # (--only may leave it out)
        proc = subprocess.run([sys.executable, __file__, "--cores", str(args.cores), "--repeats", str(args.repeats),
                               "--shadow-map-timing", str(scenes["synthetic"]), str(ss)], capture_output=True, text=True)
        try:
            r = json.loads(proc.stdout.strip().splitlines()[-1])
        except (IndexError, json.JSONDecodeError):
            print(f"(shadow-map timing failed: {proc.stderr.strip()[-300:]})")
            continue
        results["shadow_map_pass"][f"synthetic@ss{ss}"] = r
        print(f"| synthetic | {ss} | {r['median_s']:.3f} | {r['min_s']:.3f} | {r['max_s']:.3f} | {r['cpu_median_s']:.3f} |", flush=True)
    if not args.skip_ss_study:
        study_scenes = [n for n in ("synthetic", "synthetic_hard") if n in scenes]
        study_scenes += [n for n in scenes if n.startswith("generated_") and not n.endswith("_hard")][:1]
        print(f"\n## supersampling against a reference at ss={args.reference_ss} (1400x965)")
        print("| scene | ss | s/render | max abs | mean abs | RMSE | p99 abs | max rel (ref > 5% max) |")
        print("| --- | --- | --- | --- | --- | --- | --- | --- |")
        for name in study_scenes:
            t = time.perf_counter()
            ref = backend.render(scenes[name], None, RenderOptions(supersampling=args.reference_ss))
            ref_time = time.perf_counter() - t
            rows = {"reference_s": ref_time}
            for ss in (1, 2, 3, 4):
                t = time.perf_counter()
                img = backend.render(scenes[name], None, RenderOptions(supersampling=ss))
                dt = time.perf_counter() - t
                e = _errors(img, ref)
                rows[f"ss{ss}"] = dict(e, seconds=dt)
                print(f"| {name} | {ss} | {dt:.3f} | {e['max_abs']:.4f} | {e['mean_abs']:.2e} | {e['rmse']:.2e} | {e['p99_abs']:.2e} | "
                      f"{e['max_rel_bright']:.3f} |", flush=True)
            results["supersampling_study"][name] = rows
            del ref
    results["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(f"\npeak RSS: {results['peak_rss_mib']:.0f} MiB ({'after the renders above' if args.skip_ss_study else f'includes the ss={args.reference_ss} reference renders'}; "
          f"{results['peak_rss_after_timing_mib']:.0f} MiB after the timing table)")
    if args.out:
        args.out.write_text(json.dumps(results, indent=2, sort_keys=True))
    backend.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
