"""The VTK backend and the USD scene reader, with real USD files, real VTK (EGL/llvmpipe) and real Embree.

Stages are written here with only standard UsdGeom/UsdShade/UsdLux/UsdRender prims (as a person
would write them by hand), plus the hand-written example ``stages/examples/plane_point_light.usda``.
Resolutions are small; timings live in ``bench/bench_vtk.py``.

Tolerances (measured with VTK 9.7.2, Mesa 22.3.6 llvmpipe, embreex 4.4.0):

* analytic plane: relative error 5e-7 at supersampling 1 (float32 lighting in the fragment shader);
  asserted below ``ANALYTIC_RTOL`` = 1e-5.
* colour variants: VTK multiplies the light colour in float32, so render(white) * c and render(c)
  differ by float32 rounding, about 1.2e-7 relative; asserted below ``VARIANT_RTOL`` = 1e-5.
* textures: float32 textures are filtered in float; inside blocks of equal texels the value is
  exact to float32 rounding; asserted below ``TEXTURE_RTOL`` = 1e-5.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from render_backends.base import BackendError, RenderOptions
from render_backends.usd_scene import read_scene, srgb_to_linear

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"

ANALYTIC_RTOL = 1e-5
VARIANT_RTOL = 1e-5
TEXTURE_RTOL = 1e-5


# ----------------------------------------------------------------------------- stage writing helpers


def _write_stage(path: Path, meshes: list[dict], light: dict, camera: dict, resolution=(48, 32),
                 variants: dict[str, tuple] | None = None, render_settings: bool = True) -> Path:
    """Write a contract-style stage with standard prims only.

    ``meshes``: dicts with points (V,3), indices (T*3,), normals (T*3,3) faceVarying,
    optional st (T*3,2), ``color`` or ``texture`` (file, colour space), optional ``translate``,
    optional ``file`` (write the mesh into its own .usdc layer and reference it).
    """
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade, Vt

    path.parent.mkdir(parents=True, exist_ok=True)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    scene = UsdGeom.Xform.Define(stage, "/Scene")
    stage.SetDefaultPrim(scene.GetPrim())
    UsdGeom.Scope.Define(stage, "/Scene/Looks")
    UsdGeom.Xform.Define(stage, "/Scene/Geometry")

    def author_mesh(mesh_stage, prim_path, m):
        mesh = UsdGeom.Mesh.Define(mesh_stage, prim_path)
        pts = np.asarray(m["points"], dtype=np.float64)
        idx = np.asarray(m["indices"], dtype=np.int64)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray([3] * (idx.size // 3)))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([int(i) for i in idx]))
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(m["normals"], dtype=np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreateDoubleSidedAttr(False)
        if "st" in m:
            pv = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
            pv.Set(Vt.Vec2fArray.FromNumpy(np.asarray(m["st"], dtype=np.float32)))
        return mesh

    for i, m in enumerate(meshes):
        name = m.get("name", f"Mesh{i}")
        prim_path = f"/Scene/Geometry/{name}"
        if "file" in m:
            layer_path = path.parent / m["file"]
            layer_path.parent.mkdir(parents=True, exist_ok=True)
            sub = Usd.Stage.CreateNew(str(layer_path))
            author_mesh(sub, "/Mesh", m)
            sub.SetDefaultPrim(sub.GetPrimAtPath("/Mesh"))
            sub.GetRootLayer().Save()
            mesh = UsdGeom.Mesh.Define(stage, prim_path)
            mesh.GetPrim().GetReferences().AddReference(os.path.relpath(layer_path, path.parent))
        else:
            mesh = author_mesh(stage, prim_path, m)
        if "translate" in m or "rotate_z" in m:
            xf = UsdGeom.Xformable(mesh)
            if "translate" in m:
                xf.AddTranslateOp().Set(Gf.Vec3d(*m["translate"]))
            if "rotate_z" in m:
                xf.AddRotateZOp().Set(float(m["rotate_z"]))
        mat = UsdShade.Material.Define(stage, f"/Scene/Looks/M{i}")
        surf = UsdShade.Shader.Define(stage, f"/Scene/Looks/M{i}/PreviewSurface")
        surf.CreateIdAttr("UsdPreviewSurface")
        surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(1.0)
        surf.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
        surf.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
        surf.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(0, 0, 0))
        diffuse = surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
        if "texture" in m:
            file, space = m["texture"]
            tex = UsdShade.Shader.Define(stage, f"/Scene/Looks/M{i}/Texture")
            tex.CreateIdAttr("UsdUVTexture")
            tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
            tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
            tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
            tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
            reader = UsdShade.Shader.Define(stage, f"/Scene/Looks/M{i}/StReader")
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
            tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
            diffuse.ConnectToSource(tex.ConnectableAPI(), "rgb")
        else:
            diffuse.Set(Gf.Vec3f(*m.get("color", (0.8, 0.8, 0.8))))
        mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)
    cam = UsdGeom.Camera.Define(stage, "/Scene/Camera")
    cam.CreateFocalLengthAttr(camera.get("focal", 35.0))
    cam.CreateHorizontalApertureAttr(camera.get("h_ap", 36.0))
    cam.CreateVerticalApertureAttr(camera.get("v_ap", 24.0))
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.1, 100.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(*camera["translate"]))
    if "rotate_xyz" in camera:
        cam.AddRotateXYZOp().Set(Gf.Vec3f(*camera["rotate_xyz"]))
    lt = UsdLux.SphereLight.Define(stage, "/Scene/Light")
    lt.CreateIntensityAttr(light.get("intensity", math.pi))
    lt.CreateExposureAttr(light.get("exposure", 0.0))
    lt.CreateNormalizeAttr(False)
    lt.CreateRadiusAttr(light.get("radius", 0.0))
    lt.CreateTreatAsPointAttr(True)
    lt.AddTranslateOp().Set(Gf.Vec3d(*light["translate"]))
    vset = scene.GetPrim().GetVariantSets().AddVariantSet("illuminant")
    for name, color in (variants or {"canonical": (1.0, 1.0, 1.0)}).items():
        vset.AddVariant(name)
        vset.SetVariantSelection(name)
        with vset.GetVariantEditContext():
            stage.OverridePrim("/Scene/Light").CreateAttribute("inputs:color", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*color))
    vset.SetVariantSelection(next(iter(variants or {"canonical": 0})))
    if render_settings:
        settings = UsdRender.Settings.Define(stage, "/Render/Settings")
        settings.CreateResolutionAttr(Gf.Vec2i(*resolution))
        settings.CreateCameraRel().SetTargets([cam.GetPath()])
        stage.SetMetadata("renderSettingsPrimPath", "/Render/Settings")
    stage.GetRootLayer().Save()
    return path


def _quad(half: float, z: float = 0.0, tiles: float = 1.0) -> dict:
    """An upward-facing square of half-size ``half`` at height ``z`` (two triangles), st over [0, tiles]."""
    pts = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]])
    idx = np.array([0, 1, 2, 0, 2, 3])
    st = np.array([[0, 0], [1, 0], [1, 1], [0, 0], [1, 1], [0, 1]], dtype=np.float64) * tiles
    return {"points": pts, "indices": idx, "normals": np.tile([0.0, 0.0, 1.0], (6, 1)), "st": st}


def _floor_coordinates(width: int, height: int, cam_h: float, focal: float, h_ap: float, s: int = 1):
    """World (x, y) where the rays through pixel (sub-)centres of a camera looking straight down hit z = 0."""
    ws, hs = width * s, height * s
    ys, xs = np.mgrid[0:hs, 0:ws].astype(np.float64)
    half_w = 0.5 * h_ap / focal * cam_h
    half_h = half_w * height / width
    x = ((xs + 0.5) / ws * 2 - 1) * half_w
    y = -((ys + 0.5) / hs * 2 - 1) * half_h
    return x, y


def _box_down(a: np.ndarray, s: int) -> np.ndarray:
    h, w = a.shape[0] // s, a.shape[1] // s
    return a.reshape(h, s, w, s, *a.shape[2:]).mean(axis=(1, 3))


@pytest.fixture(scope="module")
def backend():
    from render_backends.vtk_backend import VTKBackend

    b = VTKBackend()
    yield b
    b.close()


# ----------------------------------------------------------------------------- radiometry


@pytest.mark.parametrize("supersampling", [1, 2, 3])
def test_analytic_plane_matches_closed_form(backend, supersampling):
    """stages/examples/plane_point_light.usda: pixel = 0.8/pi * I * h / (h^2 + r^2)^1.5 (box-averaged over sub-pixels)."""
    img = backend.render(EXAMPLE, None, RenderOptions(supersampling=supersampling))
    assert img.dtype == np.float32 and img.shape == (64, 96, 3) and img.flags.c_contiguous
    x, y = _floor_coordinates(96, 64, 3.0, 35.0, 36.0, supersampling)
    intensity = float(np.float32(3.14159265))
    closed = 0.8 / math.pi * intensity * 1.0 / (1.0 + x**2 + y**2) ** 1.5
    expected = _box_down(closed, supersampling)
    for c in range(3):
        np.testing.assert_allclose(img[..., c], expected, rtol=ANALYTIC_RTOL, atol=0)
    assert img.min() > 0  # the plane fills the view


def test_resolution_override_conforms_aperture_by_expanding(backend):
    """A square image from a 36 x 24 mm aperture: USD's expandAperture keeps the 36 mm width."""
    img = backend.render(EXAMPLE, None, RenderOptions(supersampling=1, resolution=(64, 64)))
    assert img.shape == (64, 64, 3)
    x, y = _floor_coordinates(64, 64, 3.0, 35.0, 36.0)
    closed = 0.8 / math.pi * float(np.float32(3.14159265)) / (1.0 + x**2 + y**2) ** 1.5
    np.testing.assert_allclose(img[..., 0], closed, rtol=ANALYTIC_RTOL)


def test_render_is_bit_identical_across_renders_and_instances(backend, tmp_path):
    from render_backends.vtk_backend import VTKBackend

    stage = _shadow_stage(tmp_path, radius=0.1)
    opts = RenderOptions(supersampling=2)
    first = backend.render(stage, None, opts)
    backend.render(EXAMPLE, None, RenderOptions(supersampling=1, resolution=(40, 30)))  # other size in between
    again = backend.render(stage, None, opts)
    other = VTKBackend()
    try:
        fresh = other.render(stage, None, opts)
    finally:
        other.close()
    assert first.tobytes() == again.tobytes() == fresh.tobytes()


def test_hand_edited_variant_renders_its_colour(backend, tmp_path):
    """A variant added by editing the .usda text: render(white) * colour == render(colour)."""
    text = EXAMPLE.read_text()
    teal = '''        "teal" {
            over "Light"
            {
                color3f inputs:color = (0.2, 0.7, 0.9)
            }
        }
    }
}
'''
    head, sep, _ = text.rpartition('        "orange" {')
    edited = head + sep + text.split('        "orange" {', 1)[1]
    edited = edited.replace('''                color3f inputs:color = (1, 0.6, 0.25)
            }
        }
    }
}
''', '''                color3f inputs:color = (1, 0.6, 0.25)
            }
        }
''' + teal, 1)
    stage = tmp_path / "edited.usda"
    stage.write_text(edited)
    opts = RenderOptions(supersampling=1)
    white = backend.render(stage, "canonical", opts)
    for name, colour in (("teal", (0.2, 0.7, 0.9)), ("orange", (1.0, 0.6, 0.25))):
        coloured = backend.render(stage, name, opts)
        np.testing.assert_allclose(coloured, white * np.asarray(colour, dtype=np.float32), rtol=VARIANT_RTOL, atol=0)
    assert read_scene(stage, "teal").light.color == pytest.approx((0.2, 0.7, 0.9), rel=1e-6)
    with pytest.raises(ValueError, match="edited.usda"):
        backend.render(stage, "no_such_variant", opts)


def test_exposure_and_intensity_scale_linearly(backend, tmp_path):
    base = dict(translate=(0, 0, 1.0))
    a = _write_stage(tmp_path / "a.usda", [_quad(2.0)], dict(base, intensity=2.0, exposure=0.0), dict(translate=(0, 0, 3.0)))
    b = _write_stage(tmp_path / "b.usda", [_quad(2.0)], dict(base, intensity=0.5, exposure=3.0), dict(translate=(0, 0, 3.0)))
    opts = RenderOptions(supersampling=1)
    ia, ib = backend.render(a, None, opts), backend.render(b, None, opts)
    np.testing.assert_allclose(ib, 2.0 * ia, rtol=1e-6)  # 0.5 * 2^3 = 4 = 2 * 2
    # a point light 1 m above the plane centre: 0.8 / pi * I * h / (h^2 + r^2)^1.5
    x, y = _floor_coordinates(48, 32, 3.0, 35.0, 36.0)
    np.testing.assert_allclose(ia[..., 1], 0.8 / math.pi * 2.0 / (1 + x**2 + y**2) ** 1.5, rtol=ANALYTIC_RTOL)


# ----------------------------------------------------------------------------- textures


def _block_texture(n_blocks: int = 4, block: int = 4, seed: int = 3) -> np.ndarray:
    """uint8 (n*block, n*block, 3) image of constant ``block x block`` texel blocks."""
    rng = np.random.default_rng(seed)
    vals = rng.integers(10, 250, size=(n_blocks, n_blocks, 3), dtype=np.uint8)
    return np.repeat(np.repeat(vals, block, axis=0), block, axis=1)


@pytest.mark.parametrize("space", ["sRGB", "auto", "raw"])
def test_textured_plane_renders_the_texture_value(backend, tmp_path, space):
    from PIL import Image

    tex = _block_texture()
    (tmp_path / "tex").mkdir()
    Image.fromarray(tex).save(tmp_path / "tex" / "blocks.png")
    m = _quad(1.0)
    m["texture"] = ("tex/blocks.png", space)
    width, height, focal, cam_h = 96, 64, 36.0, 2.0
    stage = _write_stage(tmp_path / "stages" / "tex.usda", [m], dict(translate=(0, 0, 1.0)),
                         dict(translate=(0, 0, cam_h), focal=focal), resolution=(width, height))
    stage = stage.with_name("tex.usda")
    # keep the texture path relative to the stage
    shutil.copytree(tmp_path / "tex", stage.parent / "tex", dirs_exist_ok=True)
    img = backend.render(stage, None, RenderOptions(supersampling=1))
    x, y = _floor_coordinates(width, height, cam_h, focal, 36.0)
    geometry = 1.0 / (1.0 + x**2 + y**2) ** 1.5  # I = pi cancels the 1/pi; h = 1
    # texel centres of the 16x16 texture over [-1, 1]^2; row 0 of the file is the top (t = 1)
    n = tex.shape[0]
    col = (x + 1) / 2 * n - 0.5
    row = (1 - (y + 1) / 2) * n - 0.5
    decoded = srgb_to_linear(tex / 255.0) if space in ("sRGB", "auto") else tex / 255.0
    # pixels whose bilinear footprint lies inside one constant block
    inside = ((np.floor(col) // 4) == (np.ceil(col) // 4)) & ((np.floor(row) // 4) == (np.ceil(row) // 4))
    inside &= (col > 0) & (row > 0) & (col < n - 1) & (row < n - 1)
    assert inside.sum() > 1000
    ri, ci = np.rint(row[inside]).astype(int), np.rint(col[inside]).astype(int)
    expected = decoded[ri, ci] * geometry[inside][:, None]
    np.testing.assert_allclose(img[inside], expected, rtol=TEXTURE_RTOL, atol=1e-7)


def test_exr_texture_is_read_raw_and_above_one(backend, tmp_path):
    from ccnord_usd.exr import write_exr

    values = np.full((8, 8, 3), (1.5, 0.25, 0.0625), dtype=np.float32)
    write_exr(tmp_path / "hdr.exr", values)
    m = _quad(1.0)
    m["texture"] = ("hdr.exr", "raw")
    stage = _write_stage(tmp_path / "hdr.usda", [m], dict(translate=(0, 0, 1.0)), dict(translate=(0, 0, 2.0), focal=36.0))
    img = backend.render(stage, None, RenderOptions(supersampling=1))
    np.testing.assert_allclose(img[16, 24] / img[16, 24, 1], (6.0, 1.0, 0.25), rtol=1e-5)
    assert img.max() > 1.0  # nothing clamps: 1.5 * 1 at the centre


# ----------------------------------------------------------------------------- shadows


def _shadow_stage(tmp_path: Path, radius: float, half: float = 0.25) -> Path:
    """Floor (albedo 0.8) under a light 2 m up; a square occluder of half-size ``half`` 1 m up (in its own .usdc, placed by a translate)."""
    floor = _quad(3.0)
    occluder = _quad(half, z=0.0)
    occluder.update(color=(0.5, 0.5, 0.5), translate=(0.0, 0.0, 1.0), file="../assets/meshes/occluder.usdc", name="Occluder")
    return _write_stage(tmp_path / "stages" / f"shadow_{radius}_{half}.usda", [floor, occluder],
                        dict(translate=(0, 0, 2.0), radius=radius), dict(translate=(0, 0, 4.0), focal=36.0),
                        resolution=(96, 96 * 2 // 3))


@pytest.mark.parametrize("supersampling", [1, 2])
def test_hard_shadow_behind_occluder(backend, tmp_path, supersampling):
    half = 0.26  # shadow edge at 0.52 m: inside a pixel (pixels are 4/96 m), so ss=2 anti-aliases it
    stage = _shadow_stage(tmp_path, radius=0.0, half=half)
    width, height = 96, 64
    img = backend.render(stage, None, RenderOptions(supersampling=supersampling))
    x, y = _floor_coordinates(width, height, 4.0, 36.0, 36.0)
    # camera at z=4 sees the occluder (z=1) over |x|,|y| < half * 4/3; its shadow on the floor is |x|,|y| < 2 * half
    m = np.maximum(np.abs(x), np.abs(y))
    umbra = (m > half * 4 / 3 + 0.05) & (m < 2 * half - 0.05)
    lit = m > 2 * half + 0.05
    assert umbra.sum() > 50
    assert np.all(img[umbra] == 0.0)
    xs, ys = _floor_coordinates(width, height, 4.0, 36.0, 36.0, supersampling)
    expected = _box_down(0.8 * 2.0 / (4.0 + xs**2 + ys**2) ** 1.5, supersampling)
    np.testing.assert_allclose(img[lit][:, 0], expected[lit], rtol=ANALYTIC_RTOL)
    # the occluder's top is lit: 0.5 * 1 / 1^2 at its centre
    assert float(img[height // 2, width // 2, 0]) == pytest.approx(0.5, rel=1e-3)
    # the shadow edge is anti-aliased with supersampling: pixels strictly between 0 and lit
    edge_row = img[np.abs(y[:, 0]).argmin(), :, 0] / expected[np.abs(y[:, 0]).argmin()]
    partial = (edge_row > 0.01) & (edge_row < 0.99)
    assert (partial.sum() > 0) == (supersampling > 1)


def test_shadow_helpers():
    from render_backends.vtk_backend.shadows import _neighbourhood_uniform, subpixel_sample_offsets, vogel_disk

    pts = vogel_disk(64)
    assert np.all(np.hypot(pts[:, 0], pts[:, 1]) < 1.0) and abs(pts.mean(axis=0)).max() < 0.05
    offs = subpixel_sample_offsets(2, 3)
    assert offs.shape == (4, 3, 2) and len({tuple(o) for o in offs.reshape(-1, 2)}) == 12
    grid = np.full((5, 6), np.nan, dtype=np.float32)
    grid[1:4, 1:5] = 1.0
    grid[2, 4] = 0.0
    u = _neighbourhood_uniform(grid)
    assert u[0, 0] and u[1, 1] and not u[1, 3] and not u[3, 5] and u[3, 1]


def test_soft_shadow_has_penumbra_of_the_light_radius(backend, tmp_path):
    radius = 0.1
    stage = _shadow_stage(tmp_path, radius=radius)
    width, height = 96, 64
    img = backend.render(stage, None, RenderOptions(supersampling=2, extra={"light_samples": "32"}))[..., 0]
    x, y = _floor_coordinates(width, height, 4.0, 36.0, 36.0)
    xs, ys = _floor_coordinates(width, height, 4.0, 36.0, 36.0, 2)
    expected = _box_down(0.8 * 2.0 / (4.0 + xs**2 + ys**2) ** 1.5, 2)  # unshadowed, box-filtered like the render
    ratio = img / expected
    # along the +x axis (|y| small): umbra up to 0.5 - r = 0.4, penumbra 0.4..0.6, lit beyond (pixel size 0.042 m)
    row = np.abs(y[:, 0]).argmin()
    xr, rr = x[row], ratio[row]
    assert np.all(rr[(xr > 0.34) & (xr < 0.37)] == 0.0)
    assert np.all(np.abs(rr[xr > 0.65] - 1.0) < 1e-5)
    pen = (xr > 0.44) & (xr < 0.56)
    assert pen.sum() >= 2 and np.all((rr[pen] > 0.0) & (rr[pen] < 1.0))
    assert np.all(np.diff(rr[(xr > 0.38) & (xr < 0.64)]) >= -0.05)  # rises outwards (sampling noise allowed)
    edge = np.abs(xr - 0.5).argmin()
    assert rr[edge] == pytest.approx(0.5, abs=0.15)  # half the disk visible at the hard-shadow edge


# ----------------------------------------------------------------------------- the USD reader


def test_reader_resolution_fallback_transforms_and_errors(tmp_path):
    m = _quad(0.5)
    m.update(translate=(1.0, 2.0, 0.5), rotate_z=90.0)
    stage = _write_stage(tmp_path / "s.usda", [m], dict(translate=(0, 0, 1.0)), dict(translate=(0, 0, 3.0), v_ap=18.0),
                         render_settings=False)
    scene = read_scene(stage)
    assert scene.resolution == (640, 320)  # 640 x 640 * 18/36
    p = scene.meshes[0].positions
    # rotate 90 degrees about z, then translate: (-0.5, -0.5) -> (0.5, -0.5) + (1, 2)
    np.testing.assert_allclose(p[0], (1.5, 1.5, 0.5), atol=1e-6)
    np.testing.assert_allclose(scene.meshes[0].normals, np.tile([0, 0, 1], (6, 1)), atol=1e-6)
    np.testing.assert_allclose(scene.light.position, (0, 0, 1))
    with pytest.raises(ValueError, match="no such stage file"):
        read_scene(tmp_path / "missing.usda")
    bad = tmp_path / "nolight.usda"
    bad.write_text(stage.read_text().replace('def SphereLight "Light"', 'def Xform "NotALight"'))
    with pytest.raises(ValueError, match=r"nolight\.usda.*SphereLight"):
        read_scene(bad)
    m2 = _quad(0.5)
    m2["texture"] = ("missing.png", "sRGB")
    missing_tex = _write_stage(tmp_path / "notex.usda", [m2], dict(translate=(0, 0, 1.0)), dict(translate=(0, 0, 3.0)))
    with pytest.raises(ValueError, match=r"notex\.usda.*missing\.png"):
        read_scene(missing_tex)


def test_srgb_decode_is_the_exact_piecewise_curve():
    enc = np.array([0.0, 0.04045, 0.5, 1.0, 10 / 255])
    lin = srgb_to_linear(enc)
    assert lin[0] == 0.0 and lin[3] == 1.0
    assert lin[1] == pytest.approx(0.04045 / 12.92, rel=1e-15)
    assert lin[2] == pytest.approx(((0.5 + 0.055) / 1.055) ** 2.4, rel=1e-15)
    assert lin[4] == pytest.approx(10 / 255 / 12.92, rel=1e-15)


def test_options_are_validated(backend):
    with pytest.raises(BackendError, match="supersampling"):
        backend.render(EXAMPLE, None, RenderOptions(supersampling=0))


def test_versions_name_vtk_and_the_gl_driver(backend):
    v = backend.versions()
    assert v["vtk"] and v["embreex"] and "gl_renderer" in v


# ----------------------------------------------------------------------------- missing driver


def test_missing_egl_driver_gives_one_line_message_with_packages(tmp_path):
    """Point glvnd at a vendor file that does not exist: no EGL device, so the backend must refuse cleanly."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["__EGL_VENDOR_LIBRARY_FILENAMES"] = str(tmp_path / "no_such_vendor.json")
    code = (
        "from render_backends.base import BackendError\n"
        "from render_backends.vtk_backend import VTKBackend\n"
        "try:\n    VTKBackend()\nexcept BackendError as e:\n    print('ERR', e)\nelse:\n    print('NO ERROR')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    line = proc.stdout.strip()
    assert line.startswith("ERR") and "\n" not in line
    for package in ("libegl1", "libegl-mesa0", "libgl1-mesa-dri"):
        assert package in line
