"""The Blender/Cycles backend with real Blender (bpy 5.0.1 in .venv-blender), small images.

Tolerances (stated once): with direct light only, a point light and a box pixel
filter of one pixel, the only Monte Carlo noise left in a Cycles image of a
Lambertian plane is the integration over each pixel's footprint.  Against the
closed form averaged over the pixel it was measured (96x64) at max 3.4e-3 / std
8.4e-4 with 16 samples, 1.0e-3 / 2.2e-4 with 64 and 2.7e-4 / 6.7e-5 with 256
(about 1/N: Cycles' samples are quasi-random); the mean over the plane is below
1e-5.  The tests use 64 samples: 0.2 % per pixel, 0.01 % on average.
"""

from __future__ import annotations

import math
import os
import stat
import time
from pathlib import Path

import numpy as np
import pytest

from render_backends.base import BackendError, RenderOptions, get_backend
from render_backends.blender_backend.backend import DEFAULT_PYTHON, ENV_VAR

pytestmark = [
    pytest.mark.blender,
    pytest.mark.skipif(
        not DEFAULT_PYTHON.is_file() and not os.environ.get(ENV_VAR),
        reason=f"Blender venv {DEFAULT_PYTHON} absent (bin/setup creates it) and ${ENV_VAR} unset",
    ),
]

REPO = Path(__file__).resolve().parents[1]
PLANE = REPO / "stages" / "examples" / "plane_point_light.usda"
ORANGE = np.array([1.0, 0.6, 0.25])


@pytest.fixture(scope="module")
def backend():
    b = get_backend("blender")()
    yield b
    b.close()


def plane_closed_form(
    width: int, height: int, albedo: float = 0.8, intensity: float = math.pi, sub: int = 8
) -> tuple[np.ndarray, np.ndarray]:
    """Closed form of the analytic plane scene averaged over each pixel, and a mask of plane pixels.

    Camera 3 m above the plane looking down (focal 35, horizontal aperture 36,
    horizontally fitted), light 1 m above the plane centre.  ``sub`` x ``sub``
    points per pixel average the closed form over the pixel (Cycles' box filter of
    width 1 does the same by Monte Carlo).
    """
    fx = 35.0 / 36.0 * width
    offsets = (np.arange(sub) + 0.5) / sub
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float64)
    value = np.zeros((height, width))
    for oy in offsets:
        for ox in offsets:
            x = (xs + ox - width / 2) / fx * 3.0
            y = -(ys + oy - height / 2) / fx * 3.0
            value += albedo / math.pi * intensity / (1.0 + x * x + y * y) ** 1.5
    value /= sub * sub
    xc = (xs + 0.5 - width / 2) / fx * 3.0
    yc = -(ys + 0.5 - height / 2) / fx * 3.0
    inside = (np.abs(xc) < 1.9) & (np.abs(yc) < 1.9)
    return value, inside


def write_plane_override(tmp_path: Path, exposure: float, intensity: float, radius: float, camera_z: float | None = None) -> Path:
    """A stage that sublayers the analytic plane and changes its light (and camera height)."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateNew(str(tmp_path / "plane_override.usda"))
    layer.subLayerPaths.append(str(PLANE))
    layer.defaultPrim = "Scene"
    layer.pseudoRoot.SetInfo("upAxis", "Z")
    layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)
    layer.pseudoRoot.SetInfo("renderSettingsPrimPath", "/Render/Settings")
    scene = Sdf.PrimSpec(layer.pseudoRoot, "Scene", Sdf.SpecifierOver)
    light = Sdf.PrimSpec(scene, "Light", Sdf.SpecifierOver)
    for name, value in (("inputs:exposure", exposure), ("inputs:intensity", intensity), ("inputs:radius", radius)):
        Sdf.AttributeSpec(light, name, Sdf.ValueTypeNames.Float).default = value
    if camera_z is not None:
        from pxr import Gf

        camera = Sdf.PrimSpec(scene, "Camera", Sdf.SpecifierOver)
        Sdf.AttributeSpec(camera, "xformOp:translate", Sdf.ValueTypeNames.Double3).default = Gf.Vec3d(0, 0, camera_z)
    layer.Save()
    return Path(layer.realPath)


def test_plane_matches_closed_form(backend, tmp_path):
    img = backend.render(PLANE, "canonical", RenderOptions(samples=64, threads=2))
    assert img.dtype == np.float32 and img.shape == (64, 96, 3) and img.flags.c_contiguous
    ref, inside = plane_closed_form(96, 64)
    rel = img[inside] / ref[inside, None] - 1.0
    assert np.abs(rel).max() < 2e-3 and abs(rel.mean()) < 1e-4, (np.abs(rel).max(), rel.mean())
    assert np.all(img[~inside] >= 0)
    # Exposure doubles, intensity halves; a radius for soft shadows keeps the radiant intensity.
    other = write_plane_override(tmp_path, exposure=1.0, intensity=math.pi / 2, radius=0.1)
    img2 = backend.render(other, "canonical", RenderOptions(samples=64, threads=2))
    rel2 = img2[inside] / ref[inside, None] - 1.0
    # Sampling the sphere adds noise (measured max 6.3e-3, std about 1e-3 at 64 samples), no bias.
    assert np.abs(rel2).max() < 1.5e-2 and rel2.std() < 3e-3 and abs(rel2.mean()) < 1e-4, (np.abs(rel2).max(), rel2.std(), rel2.mean())


def test_background_is_black(backend, tmp_path):
    """No hidden world light: seen from 10 m, everything around the 4 m plane is exactly 0."""
    high = write_plane_override(tmp_path, exposure=0.0, intensity=math.pi, radius=0.0, camera_z=10.0)
    img = backend.render(high, "canonical", RenderOptions(samples=4, threads=2, resolution=(48, 32)))
    assert np.all(img[:, :6] == 0) and np.all(img[:, -6:] == 0) and np.all(img[:3] == 0)
    assert img[16, 24].min() > 0.7


def test_resolution_override_keeps_the_horizontal_field_of_view(backend):
    img = backend.render(PLANE, None, RenderOptions(samples=32, threads=2, resolution=(64, 48)))
    assert img.shape == (48, 64, 3)
    ref, inside = plane_closed_form(64, 48)  # 4:3 image of a 3:2 aperture: horizontal fit, more seen vertically
    rel = img[inside] / ref[inside, None] - 1.0
    assert np.abs(rel).max() < 5e-3 and abs(rel.mean()) < 1e-4, (np.abs(rel).max(), rel.mean())


def test_white_times_colour_equals_colour_variant(backend):
    opts = RenderOptions(samples=8, threads=2, resolution=(64, 48))
    white = backend.render(PLANE, "canonical", opts)
    orange = backend.render(PLANE, "orange", opts)
    as_authored = backend.render(PLANE, None, opts)
    assert np.array_equal(white, as_authored)  # the stage's own selection is canonical
    expected = white * ORANGE.astype(np.float32)
    np.testing.assert_allclose(orange, expected, rtol=2e-6, atol=1e-7)
    assert not np.allclose(orange[..., 2], white[..., 2])


def test_repeated_renders_bit_identical_across_restarts(backend):
    opts = RenderOptions(samples=4, threads=2, resolution=(64, 48), bounces=2)
    a = backend.render(PLANE, "orange", opts)
    b = backend.render(PLANE, "orange", opts)
    assert a.tobytes() == b.tobytes()
    fresh = get_backend("blender")()
    try:
        c = fresh.render(PLANE, "orange", RenderOptions(samples=4, threads=1, resolution=(64, 48), bounces=2))
    finally:
        fresh.close()
    assert a.tobytes() == c.tobytes()  # another process and another thread count
    seeded = backend.render(PLANE, "orange", RenderOptions(samples=4, threads=2, resolution=(64, 48), bounces=2, extra={"seed": "5"}))
    assert seeded.shape == a.shape


def _srgb_to_linear(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def write_textured_dataset(root: Path) -> tuple[Path, dict[str, np.ndarray]]:
    """A dataset-like folder: two textured plane meshes in assets/ referenced by a stage.

    Left plane (x in [-2, 0]): 8-bit PNG, sourceColorSpace sRGB; right plane (x in
    [0, 2]): float EXR, sourceColorSpace raw.  Each texture's top half (v > 0.5, +y)
    and bottom half have different colours.  Returns the stage and the expected
    linear albedos per (plane, half).
    """
    from PIL import Image
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade

    from ccnord_usd.exr import write_exr

    (root / "assets" / "meshes").mkdir(parents=True)
    (root / "assets" / "textures").mkdir(parents=True)
    (root / "stages").mkdir()
    png_top, png_bottom = np.array([200, 60, 20], np.uint8), np.array([30, 120, 240], np.uint8)
    tex = np.zeros((16, 16, 3), np.uint8)
    tex[:8], tex[8:] = png_top, png_bottom
    Image.fromarray(tex, "RGB").save(root / "assets" / "textures" / "left.png")
    exr_top, exr_bottom = np.array([0.7, 0.2, 0.05], np.float32), np.array([0.1, 0.5, 0.3], np.float32)
    ftex = np.zeros((16, 16, 3), np.float32)
    ftex[:8], ftex[8:] = exr_top, exr_bottom
    write_exr(root / "assets" / "textures" / "right.exr", ftex)

    for name, x0 in (("left", -2.0), ("right", 0.0)):
        mesh_stage = Usd.Stage.CreateNew(str(root / "assets" / "meshes" / f"{name}.usdc"))
        mesh = UsdGeom.Mesh.Define(mesh_stage, "/Mesh")
        mesh_stage.SetDefaultPrim(mesh.GetPrim())
        UsdGeom.SetStageUpAxis(mesh_stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(mesh_stage, 1.0)
        pts = [(x0, -2, 0), (x0 + 2, -2, 0), (x0 + 2, 2, 0), (x0, 2, 0)]
        mesh.CreatePointsAttr(pts)
        mesh.CreateFaceVertexCountsAttr([3, 3])
        mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 0, 2, 3])
        mesh.CreateNormalsAttr([(0, 0, 1)] * 6)
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set([(0, 0), (1, 0), (1, 1), (0, 0), (1, 1), (0, 1)])
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateDoubleSidedAttr(False)
        mesh_stage.Save()

    stage = Usd.Stage.CreateNew(str(root / "stages" / "scene_00000.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")
    scene = UsdGeom.Xform.Define(stage, "/Scene")
    stage.SetDefaultPrim(scene.GetPrim())
    for name, space in (("left", "sRGB"), ("right", "raw")):
        mat = UsdShade.Material.Define(stage, f"/Scene/Looks/M_{name}")
        surf = UsdShade.Shader.Define(stage, f"/Scene/Looks/M_{name}/PreviewSurface")
        surf.CreateIdAttr("UsdPreviewSurface")
        surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
        surf.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
        surf.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        surf.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
        reader = UsdShade.Shader.Define(stage, f"/Scene/Looks/M_{name}/StReader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
        texture = UsdShade.Shader.Define(stage, f"/Scene/Looks/M_{name}/Texture")
        texture.CreateIdAttr("UsdUVTexture")
        ext = "png" if name == "left" else "exr"
        texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(f"../assets/textures/{name}.{ext}")
        texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
        texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(texture.ConnectableAPI(), "rgb")
        mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        geom = stage.DefinePrim(f"/Scene/Geometry/{name}", "Mesh")
        geom.GetReferences().AddReference(f"../assets/meshes/{name}.usdc")
        UsdShade.MaterialBindingAPI.Apply(geom).Bind(mat)
    cam = UsdGeom.Camera.Define(stage, "/Scene/Camera")
    cam.CreateFocalLengthAttr(35.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 3))
    light = UsdLux.SphereLight.Define(stage, "/Scene/Light")
    light.CreateIntensityAttr(math.pi)
    light.CreateExposureAttr(0.0)
    light.CreateNormalizeAttr(False)
    light.CreateRadiusAttr(0.0)
    light.CreateTreatAsPointAttr(True)
    light.AddTranslateOp().Set(Gf.Vec3d(0, 0, 1))
    vset = scene.GetPrim().GetVariantSets().AddVariantSet("illuminant")
    vset.AddVariant("canonical")
    vset.SetVariantSelection("canonical")
    with vset.GetVariantEditContext():
        stage.OverridePrim("/Scene/Light").CreateAttribute("inputs:color", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(1, 1, 1))
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateResolutionAttr(Gf.Vec2i(96, 64))
    settings.CreateCameraRel().SetTargets([cam.GetPath()])
    stage.Save()
    expected = {
        ("left", "top"): _srgb_to_linear(png_top / 255.0),
        ("left", "bottom"): _srgb_to_linear(png_bottom / 255.0),
        ("right", "top"): exr_top.astype(np.float64),
        ("right", "bottom"): exr_bottom.astype(np.float64),
    }
    return root / "stages" / "scene_00000.usda", expected


def test_textured_meshes_keep_their_colour_spaces(backend, tmp_path):
    stage, expected = write_textured_dataset(tmp_path / "ds")
    img = backend.render(stage, "canonical", RenderOptions(samples=8, threads=2))
    ref, inside = plane_closed_form(96, 64, albedo=1.0)
    albedo = img / ref[..., None]
    # Pixel centres well inside each quadrant (texture filtering blurs the seams).
    fx = 35.0 / 36.0 * 96
    ys, xs = np.mgrid[0:64, 0:96]
    x = (xs + 0.5 - 48) / fx * 3.0
    y = -(ys + 0.5 - 32) / fx * 3.0
    for (plane, half), rho in expected.items():
        sel = inside & (np.abs(np.abs(x) - 1.0) < 0.6) & (np.abs(np.abs(y) - 1.0) < 0.6)
        sel &= (x < 0) if plane == "left" else (x > 0)
        sel &= (y > 0) if half == "top" else (y < 0)
        got = albedo[sel].mean(axis=0)
        np.testing.assert_allclose(got, rho, rtol=5e-3, atol=2e-4, err_msg=f"{plane} {half}")


def test_missing_variant_is_bad_input(backend):
    from ccnord_usd.errors import InputError

    with pytest.raises(InputError, match="no illuminant variant 'purple'"):
        backend.render(PLANE, "purple", RenderOptions(samples=1, resolution=(8, 8)))


def _script(path: Path, body: str) -> Path:
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return path


def test_missing_blender_gives_one_line_error(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "no-such-blender"))
    b = get_backend("blender")()
    try:
        with pytest.raises(BackendError) as info:
            b.render(PLANE, "orange", RenderOptions(samples=1, resolution=(8, 8)))
    finally:
        b.close()
    msg = str(info.value)
    assert "\n" not in msg and "plane_point_light.usda" in msg and "orange" in msg and "not found" in msg


def test_failing_blender_is_retried_once_then_reported(monkeypatch, tmp_path):
    calls = tmp_path / "calls"
    monkeypatch.setenv(ENV_VAR, str(_script(tmp_path / "python", f"echo started >> {calls}; echo 'Fatal: no bpy here' >&2; exit 1")))
    b = get_backend("blender")()
    try:
        with pytest.raises(BackendError) as info:
            b.render(PLANE, "orange", RenderOptions(samples=1, resolution=(8, 8)))
        leftovers = list(b._workdir.glob("*.exr"))
    finally:
        b.close()
    msg = str(info.value)
    assert "\n" not in msg and "plane_point_light.usda" in msg and "orange" in msg
    assert "exited (code 1)" in msg and "no bpy here" in msg
    assert calls.read_text().count("started") == 2  # one retry with a fresh subprocess
    assert leftovers == []


def test_hanging_blender_times_out(monkeypatch, tmp_path):
    monkeypatch.setenv(ENV_VAR, str(_script(tmp_path / "python", "exec sleep 60")))
    b = get_backend("blender")()
    t0 = time.monotonic()
    try:
        with pytest.raises(BackendError) as info:
            b.render(PLANE, "canonical", RenderOptions(samples=1, resolution=(8, 8), timeout_s=1.5))
    finally:
        b.close()
    assert time.monotonic() - t0 < 10
    msg = str(info.value)
    assert "timed out" in msg and "canonical" in msg and "\n" not in msg


def test_crash_during_render_restarts_the_worker(backend, tmp_path):
    """Killing the worker between jobs: the next render restarts it and gives the same image."""
    import signal

    opts = RenderOptions(samples=4, threads=2, resolution=(32, 24))
    a = backend.render(PLANE, "canonical", opts)
    os.kill(backend._worker.proc.pid, signal.SIGKILL)
    backend._worker.proc.wait()
    b = backend.render(PLANE, "canonical", opts)
    assert a.tobytes() == b.tobytes()


def test_worker_dying_mid_job_is_retried_once(monkeypatch, tmp_path):
    """A worker that starts, takes the job and dies: one restart, then a one-line error."""
    calls = tmp_path / "calls"
    body = (
        f"echo started >> {calls}\n"  # arguments: -B worker.py --reply-fd N
        """echo '{"ok": true, "ready": true, "versions": {}}' > /proc/self/fd/$4\n"""
        "read line; echo 'Segmentation fault' >&2; kill -SEGV $$"
    )
    monkeypatch.setenv(ENV_VAR, str(_script(tmp_path / "python", body)))
    b = get_backend("blender")()
    try:
        with pytest.raises(BackendError) as info:
            b.render(PLANE, "orange", RenderOptions(samples=1, resolution=(8, 8)))
    finally:
        b.close()
    msg = str(info.value)
    assert "failed twice" in msg and "Segmentation fault" in msg and "orange" in msg and "\n" not in msg
    assert calls.read_text().count("started") == 2


def test_garbage_collection_ends_the_subprocess():
    import gc

    b = get_backend("blender")()
    b.render(PLANE, "canonical", RenderOptions(samples=1, resolution=(8, 8)))
    proc, workdir = b._worker.proc, b._workdir
    assert proc.poll() is None and workdir.is_dir()
    del b
    gc.collect()
    assert proc.poll() is not None  # ended and reaped
    assert not workdir.exists()


def test_backend_switch_on_an_existing_dataset(tmp_path):
    """Render a generated dataset with VTK, then with Blender: both sets of images and ground truth."""
    from ccnord_usd.cli import main
    from ccnord_usd.exr import read_exr

    ds = tmp_path / "ds"
    # Generator 0.3.0: at 40x28 the 0.4.0 mosaic's chips are sub-pixel and the two renderers' texture
    # filtering alone moves the image means by ~1.4 % (the per-pixel test below uses the default generator).
    gen = ["--generator-version", "0.3.0"]
    assert main(["generate", str(ds), "--scenes", "1", "--seed", "5", "--resolution", "40x28", *gen, "-q"]) == 0
    common = ["--variants", "canonical,cluster_00", "--workers", "1", "--materialize"]  # every variant as a file
    assert main(["render", str(ds), "--backend", "vtk", *common]) == 0
    assert main(["render", str(ds), "--backend", "blender", "--samples", "16", *common]) == 0
    for name in ("vtk", "blender"):
        root = ds / "renders" / name
        assert (root / "ground_truth.csv").is_file()
        images = sorted((root / "scene_00000").glob("*.exr"))
        assert [p.stem for p in images] == ["canonical", "cluster_00"]
    v, _ = read_exr(ds / "renders" / "vtk" / "scene_00000" / "canonical.exr")
    b, hdr = read_exr(ds / "renders" / "blender" / "scene_00000" / "canonical.exr")
    assert hdr["ccnord:backend"] == "blender" and b.shape == v.shape == (28, 40, 3)
    # Same physics at bounces 0: the image means agree closely; per pixel (the README's 2 % promise):
    # test_vtk_and_blender_agree_per_pixel_on_generated_scenes.  Tolerance 1 % per channel: the means of
    # 1120 pixels average Cycles' per-pixel noise at 16 samples (~0.6 % mean abs, docs/blender_backend.md) and
    # the two anti-aliasings of edges; measured -0.24 to -0.26 % here (a missing pi or falloff would be >> 1 %).
    ratio = b.reshape(-1, 3).mean(axis=0) / v.reshape(-1, 3).mean(axis=0) - 1.0
    assert np.all(np.abs(ratio) < 0.01), ratio


def test_folders_of_killed_backends_are_removed(tmp_path):
    import subprocess
    import tempfile

    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = Path(tempfile.gettempdir()) / f"ccnord-blender-{dead.pid}-stale"
    (stale / "home").mkdir(parents=True, exist_ok=True)
    alive = Path(tempfile.gettempdir()) / f"ccnord-blender-{os.getppid()}-alive"
    alive.mkdir(exist_ok=True)
    try:
        b = get_backend("blender")()
        b.close()
        assert not stale.exists()
        assert alive.exists()  # its process (our parent) still runs
    finally:
        alive.rmdir()


def test_vtk_and_blender_agree_per_pixel_on_generated_scenes(tmp_path, monkeypatch):
    """The README's cross-backend promise, per pixel (issue 16): VTK and Cycles at bounces 0 on generated
    scenes, compared where ``bench/bench_cross_backend.py`` compares (lit in both, away from shadow and
    silhouette edges found on a grey-material VTK render), relative difference ``blender / vtk - 1`` per pixel.

    Tolerances (96x66, Cycles 64 samples, VTK supersampling 4; measured on two scenes of seed 3 at load ~7:
    mean abs 0.77 / 1.35 %, median abs 0.33 / 0.72 %, mean signed -0.03 / -0.43 %, 78-82 % of pixels compared):

    * mean abs <= 2 %: the README's promise itself (there measured at 350x241: 0.02-0.22 % on 0.3.0 scenes, 0.42-1.95 % on 0.4.0; at this small
      size each pixel integrates more texels, and the two renderers filter textures differently);
    * median abs <= 1.5 %: Cycles noise at 64 samples is ~0.2 % mean abs (docs/blender_backend.md), texture
      filtering adds up to ~0.7 % at 96x66; 1.5 % is 2x the worst measured;
    * |mean signed| <= 1 %: no systematic offset (a wrong light normalisation, falloff or colour space
      would shift every pixel by far more: pi is 214 %, a 10 % radius error ~20 %);
    * compared >= 50 % of the pixels: the comparison cannot pass by masking most of the image out.
    """
    monkeypatch.syspath_prepend(str(REPO / "bench"))  # the benchmark's own definitions of "lit" and "edge"
    from bench_cross_backend import edge_mask, lit, write_grey_override

    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe

    size = (96, 66)
    generate_dataset(tmp_path / "ds", spec_from_recipe(3, 2, resolution=size), quiet=True)
    vtk = get_backend("vtk")()
    blender = get_backend("blender")()
    try:
        for stage in sorted((tmp_path / "ds" / "stages").glob("scene_*.usda")):
            grey = write_grey_override(stage, tmp_path / f"{stage.stem}_grey.usda")
            vopt = RenderOptions(supersampling=4, resolution=size)
            v = vtk.render(stage, "canonical", vopt).astype(np.float64)
            shading = vtk.render(grey, "canonical", vopt)
            b = blender.render(stage, "canonical", RenderOptions(samples=64, bounces=0, resolution=size)).astype(np.float64)
            keep = lit(v) & lit(b) & ~edge_mask(shading)
            rel = b[keep] / v[keep] - 1.0  # per pixel and channel; lit(v) keeps v well above 0
            where = f"{stage.name}: compared {keep.mean():.1%}, mean {rel.mean():.3%}, mean abs {np.abs(rel).mean():.3%}"
            assert keep.mean() >= 0.5, where
            assert np.abs(rel).mean() <= 0.02, where
            assert np.median(np.abs(rel)) <= 0.015, where
            assert abs(rel.mean()) <= 0.01, where
    finally:
        vtk.close()
        blender.close()
