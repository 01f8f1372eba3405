"""The shared stage reader (render_backends/usd_scene.py) on unusual but valid USD and on bad stages.

Every stage is real USD: the hand-written example stage is copied and edited with pxr, then read
with :func:`read_scene`.  Expected values come from the edit itself (what was authored), from
closed forms (fan triangulation, the sRGB curve, inverse-transpose normals) or from USD's own
functions, never from the reader's output.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from render_backends.usd_scene import DEFAULT_DIFFUSE, load_texture_pixels, read_scene, srgb_to_linear
from tests.conftest import REPO, run_ccnord

EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"
PLANE = "/Scene/Geometry/Plane"


def _stage(tmp_path: Path, edit=None, name: str = "s.usda") -> Path:
    """A copy of the example stage, edited by ``edit(stage)`` and saved."""
    from pxr import Usd

    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(EXAMPLE, path)
    if edit is not None:
        stage = Usd.Stage.Open(str(path))
        edit(stage)
        stage.GetRootLayer().Save()
    return path


def _bad(tmp_path: Path, edit, *words: str) -> str:
    """read_scene's one-line error for an edited stage; it names the stage and each of ``words``."""
    path = _stage(tmp_path, edit)
    with pytest.raises(ValueError) as info:
        read_scene(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def _mesh(stage, path: str, points, counts, indices):
    from pxr import UsdGeom

    m = UsdGeom.Mesh.Define(stage, path)
    m.CreatePointsAttr(points)
    m.CreateFaceVertexCountsAttr(counts)
    m.CreateFaceVertexIndicesAttr(indices)
    return m


def _textured(stage, file: str, output: str = "rgb", **inputs):
    """Bind /Scene/Looks/Tex (a UsdUVTexture on diffuseColor) to the plane."""
    from pxr import Sdf, UsdShade

    mat = UsdShade.Material.Define(stage, "/Scene/Looks/Tex")
    surf = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/PreviewSurface")
    surf.CreateIdAttr("UsdPreviewSurface")
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    tex = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/Texture")
    tex.CreateIdAttr("UsdUVTexture")
    if file:
        tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
    for key, (tname, value) in inputs.items():
        tex.CreateInput(key, getattr(Sdf.ValueTypeNames, tname)).Set(value)
    tex.CreateOutput(output, Sdf.ValueTypeNames.Float3 if output == "rgb" else Sdf.ValueTypeNames.Float)
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), output)
    UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(PLANE)).Bind(mat)
    return tex


def _write_png(path: Path, array: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray(array).save(path)


# --------------------------------------------------------------------------- texture files


def test_sixteen_bit_grey_png_is_linear_codes_over_65535(tmp_path):
    codes = np.array([[0, 1000, 65535], [32768, 7, 50000]], dtype=np.uint16)
    _write_png(tmp_path / "g16.png", codes)
    pixels, decoded = load_texture_pixels(str(tmp_path / "g16.png"), "auto")
    assert not decoded and pixels.dtype == np.float32 and pixels.shape == (2, 3, 3)
    for c in range(3):  # grey replicated to RGB, no curve for 16-bit data under "auto"
        np.testing.assert_allclose(pixels[..., c], codes / 65535.0, rtol=0, atol=1e-7)


def test_eight_bit_rgba_png_drops_alpha_and_decodes_srgb_per_colour_space(tmp_path):
    rgba = np.zeros((1, 4, 4), np.uint8)
    rgba[0, :, 0] = [0, 10, 128, 255]
    rgba[0, :, 1] = 200
    rgba[0, :, 3] = 17  # alpha, dropped
    _write_png(tmp_path / "rgba.png", rgba)
    raw, dec_raw = load_texture_pixels(str(tmp_path / "rgba.png"), "raw")
    auto, dec_auto = load_texture_pixels(str(tmp_path / "rgba.png"), "auto")
    srgb, dec_srgb = load_texture_pixels(str(tmp_path / "rgba.png"), "sRGB")
    assert (dec_raw, dec_auto, dec_srgb) == (False, True, True) and raw.shape == (1, 4, 3)
    np.testing.assert_allclose(raw[0, :, 0], np.array([0, 10, 128, 255]) / 255.0, atol=1e-7)
    # IEC 61966-2-1 by hand: 10/255 is on the linear segment, 128/255 on the power segment
    want = [0.0, (10 / 255) / 12.92, ((128 / 255 + 0.055) / 1.055) ** 2.4, 1.0]
    np.testing.assert_allclose(auto[0, :, 0], want, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(auto, srgb)
    assert np.all(auto[0, :, 2] == 0)


def test_float_tiff_and_exr_textures_are_taken_as_they_are(tmp_path):
    from PIL import Image

    from ccnord_usd.exr import write_exr

    f = np.array([[0.25, 2.5], [-0.5, 1e-3]], dtype=np.float32)
    Image.fromarray(f, mode="F").save(tmp_path / "f.tif")
    pixels, decoded = load_texture_pixels(str(tmp_path / "f.tif"), "auto")
    assert not decoded
    np.testing.assert_array_equal(pixels[..., 1], f)  # values above 1 and negatives kept, no curve
    rgb = np.random.default_rng(3).random((3, 5, 3), dtype=np.float32) * 4
    write_exr(tmp_path / "t.exr", rgb)
    pixels, decoded = load_texture_pixels(str(tmp_path / "t.exr"), "auto")
    assert not decoded
    np.testing.assert_array_equal(pixels, rgb)


@pytest.mark.parametrize("name, data, words", [
    ("bad.exr", b"not an exr at all", "cannot read EXR texture"),
    ("bad.png", b"\x89PNG\r\n\x1a\nbroken", "cannot read texture image"),
])
def test_unreadable_texture_files_name_the_file(tmp_path, name, data, words):
    (tmp_path / name).write_bytes(data)
    with pytest.raises(ValueError) as info:
        load_texture_pixels(str(tmp_path / name), "auto")
    assert str(info.value).startswith(str(tmp_path / name)) and words in str(info.value)


def test_srgb_decoding_is_odd_and_continuous_at_the_knee():
    x = np.array([-0.5, -0.04045, 0.04045, 0.5])
    y = srgb_to_linear(x)
    assert y[0] == -y[3] and y[1] == -y[2]
    above = ((0.04045 + 1e-12 + 0.055) / 1.055) ** 2.4
    assert abs(y[2] - above) < 1e-7  # both pieces meet at the knee


# --------------------------------------------------------------------------- materials


def test_texture_channel_output_scale_bias_and_wraps_are_applied(tmp_path):
    rgb = np.zeros((2, 2, 3), np.uint8)
    rgb[..., 1] = [[0, 51], [102, 255]]
    _write_png(tmp_path / "tex.png", rgb)

    def edit(stage):
        from pxr import Gf

        _textured(stage, "./tex.png", "g", sourceColorSpace=("Token", "raw"), scale=("Float4", Gf.Vec4f(2, 2, 2, 1)),
                  bias=("Float4", Gf.Vec4f(0.1, 0.1, 0.1, 0)), wrapS=("Token", "mirror"), wrapT=("Token", "useMetadata"))

    scene = read_scene(_stage(tmp_path, edit))
    (mesh,) = scene.meshes
    tex = mesh.material.texture
    assert tex is not None and mesh.material.path == "/Scene/Looks/Tex" and mesh.material.diffuse_color == (1.0, 1.0, 1.0)
    assert (tex.wrap_s, tex.wrap_t, tex.source_color_space, tex.decoded_srgb) == ("mirror", "repeat", "raw", False)
    want = rgb[..., 1] / 255.0 * 2 + 0.1  # the green channel, scaled and biased, on all three channels
    for c in range(3):
        np.testing.assert_allclose(tex.pixels[..., c], want, atol=1e-6)
    assert Path(tex.file) == tmp_path / "tex.png"


def test_a_primvar_reader_names_the_texture_coordinates(tmp_path):
    _write_png(tmp_path / "tex.png", np.full((2, 2, 3), 128, np.uint8))

    def edit(stage):
        from pxr import Sdf, UsdGeom, UsdShade

        tex = _textured(stage, "./tex.png")
        reader = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/Reader")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("uv")
        reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)
        tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
        pv = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(PLANE)).CreatePrimvar(
            "uv", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
        pv.Set([(0.1, 0.2), (0.3, 0.4), (0.5, 0.6), (0.7, 0.8)])

    (mesh,) = read_scene(_stage(tmp_path, edit)).meshes
    # vertex interpolation: corner k of the triangles [0 1 2] [0 2 3] takes the uv of its point
    want = np.array([(0.1, 0.2), (0.3, 0.4), (0.5, 0.6), (0.1, 0.2), (0.5, 0.6), (0.7, 0.8)], np.float32)
    np.testing.assert_allclose(mesh.st, want, atol=1e-7)


def test_unbound_meshes_use_display_colour_or_the_preview_surface_default(tmp_path):
    def edit(stage):
        from pxr import Sdf, UsdGeom, UsdShade

        UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(PLANE)).UnbindAllBindings()
        UsdGeom.Gprim(stage.GetPrimAtPath(PLANE)).GetDisplayColorPrimvar().Set([(0.2, 0.4, 0.6)])
        m = _mesh(stage, "/Scene/Geometry/Bare", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2])
        assert not m.GetPrim().GetAttribute("primvars:displayColor").HasAuthoredValue()
        stage.GetPrimAtPath("/Scene/Geometry/Bare").CreateAttribute("unused", Sdf.ValueTypeNames.Int).Set(1)

    meshes = {m.path: m for m in read_scene(_stage(tmp_path, edit)).meshes}
    assert meshes[PLANE].material.diffuse_color == pytest.approx((0.2, 0.4, 0.6))
    assert meshes["/Scene/Geometry/Bare"].material.diffuse_color == DEFAULT_DIFFUSE
    assert meshes[PLANE].material.texture is None and meshes[PLANE].material.path == ""


def _surface(stage, path: str = "/Scene/Looks/White/PreviewSurface"):
    from pxr import UsdShade

    return UsdShade.Shader(stage.GetPrimAtPath(path))


def test_material_errors_name_the_stage_and_the_material(tmp_path):
    from pxr import Sdf, UsdShade

    def no_surface(stage):
        UsdShade.Material(stage.GetPrimAtPath("/Scene/Looks/White")).GetSurfaceOutput().ClearSources()

    def other_shader(stage):
        _surface(stage).SetShaderId("ND_standard_surface_surfaceshader")

    def reader_on_diffuse(stage):
        r = UsdShade.Shader.Define(stage, "/Scene/Looks/White/Reader")
        r.CreateIdAttr("UsdPrimvarReader_float3")
        r.CreateOutput("result", Sdf.ValueTypeNames.Float3)
        _surface(stage).GetInput("diffuseColor").ConnectToSource(r.ConnectableAPI(), "result")

    _bad(tmp_path / "a", no_surface, "/Scene/Looks/White", "no surface shader")
    _bad(tmp_path / "b", other_shader, "is not UsdPreviewSurface", "ND_standard_surface")
    _bad(tmp_path / "c", reader_on_diffuse, "UsdPrimvarReader_float3", "expected UsdUVTexture")
    _bad(tmp_path / "d", lambda s: _textured(s, "./t.png", "a"), "output 'a'")
    _bad(tmp_path / "e", lambda s: _textured(s, ""), "has no inputs:file")
    _bad(tmp_path / "f", lambda s: _textured(s, "./missing.png"), "'./missing.png' not found")


@pytest.mark.parametrize("inputs, words", [
    ({"sourceColorSpace": ("Token", "linear")}, "unknown sourceColorSpace 'linear'"),
    ({"wrapT": ("Token", "tile")}, "unknown wrapT 'tile'"),
])
def test_bad_texture_inputs_are_named(tmp_path, inputs, words):
    _write_png(tmp_path / "t.png", np.zeros((1, 1, 3), np.uint8))
    (tmp_path / "s").mkdir()
    shutil.copyfile(tmp_path / "t.png", tmp_path / "s" / "t.png")
    _bad(tmp_path / "s", lambda s: _textured(s, "./t.png", **inputs), words)


def test_a_textured_mesh_without_usable_coordinates_is_refused(tmp_path):
    _write_png(tmp_path / "t.png", np.zeros((1, 1, 3), np.uint8))

    def edit(stage):
        _textured(stage, "./t.png")
        stage.GetPrimAtPath(PLANE).GetAttribute("primvars:st").Set([(0, 0), (1, 1)])  # 2 values for 6 corners

    _bad(tmp_path, edit, PLANE, "textured but has no usable primvars:st")


# --------------------------------------------------------------------------- meshes


def test_polygons_are_fan_triangulated(tmp_path):
    pts = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (0, 1, 0), (3, 0, 0), (4, 0, 0), (4.5, 1, 0), (4, 2, 0), (3, 1.5, 0)]

    def edit(stage):
        stage.RemovePrim(PLANE)
        _mesh(stage, "/Scene/Geometry/Poly", pts, [4, 5], [0, 1, 2, 3, 4, 5, 6, 7, 8])

    (mesh,) = read_scene(_stage(tmp_path, edit)).meshes
    assert mesh.triangle_count == (4 - 2) + (5 - 2)
    fans = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7), (4, 7, 8)]
    want = np.array([pts[i] for tri in fans for i in tri], dtype=np.float64)
    np.testing.assert_array_equal(mesh.positions, want)
    # the fans' total area equals the polygons' shoelace areas (2 + 2.25, worked by hand)
    tri = mesh.positions.reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    assert area == pytest.approx(2.0 + 2.25)
    assert np.allclose(mesh.normals, (0, 0, 1))  # counter-clockwise, no normals authored: flat +Z


def test_left_handed_orientation_flips_the_flat_normals(tmp_path):
    def edit(stage):
        from pxr import UsdGeom

        stage.RemovePrim(PLANE)
        m = _mesh(stage, "/Scene/Geometry/Tri", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2])
        m.CreateOrientationAttr(UsdGeom.Tokens.leftHanded)

    (mesh,) = read_scene(_stage(tmp_path, edit)).meshes
    np.testing.assert_allclose(mesh.normals, [(0, 0, -1)] * 3, atol=1e-7)


@pytest.mark.parametrize("interp, values, want", [
    ("vertex", [(0, 0, 2), (0, 1, 1), (1, 0, 1), (0, 0, 1)], [(0, 0, 1), (0, 0.7071068, 0.7071068), (0.7071068, 0, 0.7071068),
                                                              (0, 0, 1), (0.7071068, 0, 0.7071068), (0, 0, 1)]),
    ("uniform", [(0, 1, 1), (1, 0, 0)], [(0, 0.7071068, 0.7071068)] * 3 + [(1, 0, 0)] * 3),
    ("constant", [(0, 3, 4)], [(0, 0.6, 0.8)] * 6),
    ("faceVarying", [(0, 0, 1)] * 5, [(0, 0, 1)] * 6),  # 5 values for 6 corners: not usable, flat normals
])
def test_normal_primvar_interpolations_map_onto_the_corners(tmp_path, interp, values, want):
    def edit(stage):
        from pxr import Sdf, UsdGeom

        prim = stage.GetPrimAtPath(PLANE)
        prim.GetAttribute("normals").Clear()
        pv = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, getattr(UsdGeom.Tokens, interp))
        pv.Set(values)

    (mesh,) = read_scene(_stage(tmp_path, edit)).meshes
    np.testing.assert_allclose(mesh.normals, want, atol=1e-6)


def test_xform_ops_move_points_and_normals_by_the_inverse_transpose(tmp_path):
    def edit(stage):
        from pxr import Gf, UsdGeom

        g = UsdGeom.Xformable(stage.GetPrimAtPath("/Scene/Geometry"))
        g.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
        g.AddRotateXOp().Set(90.0)
        g.AddScaleOp().Set(Gf.Vec3f(1, 4, 1))
        prim = stage.GetPrimAtPath(PLANE)
        prim.GetAttribute("normals").Set([(0, 0.6, 0.8)] * 6)  # tilted normals: the inverse transpose shows

    (mesh,) = read_scene(_stage(tmp_path, edit)).meshes
    # p' = T Rx(90) S p: (x, y, z) -> (x, -4... ) worked by hand: S: (x, 4y, z); Rx(90): (x, -z, 4y); T: + (1, 2, 3)
    src = np.array([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, -2, 0), (2, 2, 0), (-2, 2, 0)], float)
    want = np.stack([src[:, 0] + 1, -src[:, 2] + 2, 4 * src[:, 1] + 3], axis=1)
    np.testing.assert_allclose(mesh.positions, want, atol=1e-12)
    # n' ~ (S^-1 applied, then Rx(90)): (0, 0.6/4, 0.8) -> (0, -0.8, 0.15), normalised
    n = np.array([0.0, -0.8, 0.15])
    np.testing.assert_allclose(mesh.normals, np.repeat((n / np.linalg.norm(n))[None], 6, 0), atol=1e-6)
    # the inverse transpose keeps n . t for every tangent t: local n . t = (0, 0.6, 0.8) . (0, 4, 0) = 2.4
    tangent = want[2] - want[1]  # the local edge (0, 4, 0), transformed
    assert float(mesh.normals[0] @ tangent) == pytest.approx(2.4 / np.linalg.norm(n), rel=1e-6)


def test_instances_guides_and_invisible_meshes(tmp_path):
    def edit(stage):
        from pxr import Gf, Sdf, UsdGeom

        proto = UsdGeom.Xform.Define(stage, "/Proto")
        proto.GetPrim().SetSpecifier(Sdf.SpecifierClass)
        _mesh(stage, "/Proto/Tri", [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0)], [3], [0, 1, 2])
        for k, x in enumerate((0.5, -0.5)):
            inst = UsdGeom.Xform.Define(stage, f"/Scene/Geometry/Inst{k}")
            inst.GetPrim().GetInherits().AddInherit("/Proto")
            inst.GetPrim().SetInstanceable(True)
            inst.AddTranslateOp().Set(Gf.Vec3d(x, 0, 0.2))
        g = _mesh(stage, "/Scene/Geometry/Guide", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2])
        g.CreatePurposeAttr(UsdGeom.Tokens.guide)
        hidden = UsdGeom.Xform.Define(stage, "/Scene/Geometry/Hidden")
        hidden.MakeInvisible()
        _mesh(stage, "/Scene/Geometry/Hidden/Tri", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2])
        _mesh(stage, "/Scene/Geometry/Empty", [], [], [])

    meshes = read_scene(_stage(tmp_path, edit)).meshes
    paths = [m.path for m in meshes]
    assert paths == [PLANE, "/Scene/Geometry/Inst0/Tri", "/Scene/Geometry/Inst1/Tri"]
    np.testing.assert_allclose(meshes[1].positions[0], (0.5, 0, 0.2))
    np.testing.assert_allclose(meshes[2].positions[0], (-0.5, 0, 0.2))


@pytest.mark.parametrize("counts, indices, words", [
    ([3, 2], [0, 1, 2, 0, 2], "a face with fewer than 3 vertices"),
    ([3, 3], [0, 1, 2, 0, 2], "faceVertexCounts sum 6 != 5 faceVertexIndices"),
    ([3, 3], [0, 1, 2, 0, 2, 4], "faceVertexIndices out of range"),
])
def test_bad_topology_is_refused(tmp_path, counts, indices, words):
    def edit(stage):
        prim = stage.GetPrimAtPath(PLANE)
        prim.GetAttribute("faceVertexCounts").Set(counts)
        prim.GetAttribute("faceVertexIndices").Set(indices)

    _bad(tmp_path, edit, PLANE, words)


def test_a_stage_without_meshes_reads_with_empty_bounds(tmp_path):
    scene = read_scene(_stage(tmp_path, lambda s: s.RemovePrim(PLANE)))
    assert scene.meshes == () and scene.triangle_count == 0
    lo, hi = scene.bounds()
    assert lo.tolist() == hi.tolist() == [0.0, 0.0, 0.0]


# --------------------------------------------------------------------------- camera, settings, units


def test_camera_errors(tmp_path):
    from pxr import Gf, UsdGeom

    def cam(stage):
        return UsdGeom.Camera(stage.GetPrimAtPath("/Scene/Camera"))

    _bad(tmp_path / "a", lambda s: s.GetPrimAtPath("/Render/Settings").GetRelationship("camera").SetTargets(["/Scene/Light"]),
         "RenderSettings camera /Scene/Light is not a Camera prim")

    def no_camera(stage):
        stage.RemovePrim("/Scene/Camera")
        stage.GetPrimAtPath("/Render/Settings").GetRelationship("camera").ClearTargets(True)

    _bad(tmp_path / "b", no_camera, "no Camera prim")
    _bad(tmp_path / "c", lambda s: cam(s).GetProjectionAttr().Set(UsdGeom.Tokens.orthographic), "only perspective projection")
    _bad(tmp_path / "d", lambda s: cam(s).GetFocalLengthAttr().Set(0.0), "focalLength and apertures must be positive")
    _bad(tmp_path / "e", lambda s: cam(s).GetClippingRangeAttr().Set(Gf.Vec2f(5, 5)), "bad clippingRange (5.0, 5.0)")
    _bad(tmp_path / "f", lambda s: UsdGeom.Xformable(cam(s).GetPrim()).AddScaleOp().Set(Gf.Vec3f(1, 0, 1)), "singular transform")


def test_settings_are_found_without_the_metadata_and_the_resolution_defaults(tmp_path):
    from ccnord_usd.usd.conventions import DEFAULT_WIDTH

    def no_metadata(stage):  # the metadata names a prim that is no RenderSettings: found by traversal
        stage.SetMetadata("renderSettingsPrimPath", "/Scene/Camera")

    assert read_scene(_stage(tmp_path / "a", no_metadata)).resolution == (96, 64)

    def no_settings(stage):
        stage.RemovePrim("/Render")
        stage.SetMetadata("renderSettingsPrimPath", "")

    w, h = read_scene(_stage(tmp_path / "b", no_settings)).resolution
    assert (w, h) == (DEFAULT_WIDTH, round(DEFAULT_WIDTH * 0.24 / 0.36))  # width fixed, height from the 3:2 aperture

    def unauthored(stage):  # a RenderSettings prim without an authored resolution: USD's schema fallback
        stage.GetPrimAtPath("/Render/Settings").GetAttribute("resolution").Clear()

    assert read_scene(_stage(tmp_path / "u", unauthored)).resolution == (2048, 1080)

    def zero_resolution(stage):
        from pxr import Gf

        stage.GetPrimAtPath("/Render/Settings").GetAttribute("resolution").Set(Gf.Vec2i(0, 64))

    _bad(tmp_path / "c", zero_resolution, "bad resolution 0x64")


def test_a_centimetre_stage_has_the_same_field_of_view(tmp_path):
    """USD lenses are in tenths of a scene unit: 35 mm is 0.35 at 1 m per unit and 35 at 1 cm per unit."""
    from pxr import UsdGeom

    def centimetres(stage):
        UsdGeom.SetStageMetersPerUnit(stage, 0.01)
        cam = UsdGeom.Camera(stage.GetPrimAtPath("/Scene/Camera"))
        for attr in (cam.GetFocalLengthAttr(), cam.GetHorizontalApertureAttr(), cam.GetVerticalApertureAttr()):
            attr.Set(attr.Get() * 100)  # 0.35 tenths of a metre = 35 tenths of a centimetre

    metres = read_scene(EXAMPLE)
    cm = read_scene(_stage(tmp_path, centimetres))
    assert cm.meters_per_unit == 0.01 and metres.meters_per_unit == 1.0
    assert cm.camera.focal_length_mm == pytest.approx(35.0) == metres.camera.focal_length_mm
    assert cm.camera.vertical_fov_deg(96, 64) == pytest.approx(2 * math.degrees(math.atan(12 / 35)))


# --------------------------------------------------------------------------- lights, opening


def test_lights_key_first_colour_temperature_and_bad_values(tmp_path):
    from pxr import Gf, UsdGeom, UsdLux

    def edit(stage):
        a = UsdLux.SphereLight.Define(stage, "/Scene/AFill")  # before "Light" in namespace order
        a.CreateIntensityAttr(2.0)
        a.CreateColorAttr(Gf.Vec3f(0.5, 1.0, 1.0))
        a.CreateEnableColorTemperatureAttr(True)
        a.CreateColorTemperatureAttr(3000.0)
        UsdGeom.Xformable(a.GetPrim()).AddTranslateOp().Set(Gf.Vec3d(0, 1, 2))

    scene = read_scene(_stage(tmp_path, edit))
    assert [lt.path for lt in scene.lights] == ["/Scene/Light", "/Scene/AFill"] and scene.light is scene.lights[0]
    fill = scene.lights[1]
    bb = UsdLux.BlackbodyTemperatureAsRgb(3000.0)
    assert fill.color == pytest.approx((0.5 * bb[0], bb[1], bb[2]))
    assert fill.color[0] / 0.5 > fill.color[2]  # 3000 K: warm
    assert fill.radius == 0.5 and fill.position.tolist() == [0, 1, 2]  # USD's default radius
    np.testing.assert_allclose(fill.radiant_intensity, 2.0 * np.array(fill.color))

    _bad(tmp_path / "d", lambda s: UsdLux.DistantLight.Define(s, "/Scene/Sun"), "only a SphereLight is supported", "DistantLight /Scene/Sun")
    _bad(tmp_path / "r", lambda s: s.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:radius").Set(-1.0), "light /Scene/Light",
         "negative radius")
    _bad(tmp_path / "n", lambda s: s.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:intensity").Set(float("nan")), "non-finite")
    _bad(tmp_path / "z", lambda s: s.RemovePrim("/Scene/Light"), "expected at least one SphereLight, found 0")


def test_missing_and_unreadable_stages(tmp_path):
    with pytest.raises(ValueError, match="no such stage file"):
        read_scene(tmp_path / "none.usda")
    bad = tmp_path / "garbage.usda"
    bad.write_text("#usda 1.0\ndef Xform \"A\" {\n  this is not usd\n")
    with pytest.raises(ValueError) as info:
        read_scene(bad)
    assert str(info.value).startswith(f"{bad}: ") and "\n" not in str(info.value)


def test_render_stage_reports_a_bad_stage_in_one_line(tmp_path):
    """Through the CLI: the reader's error becomes exit 2, one line naming the file; no output written."""
    def edit(stage):
        stage.GetPrimAtPath(PLANE).GetAttribute("faceVertexIndices").Set([0, 1, 2, 0, 2, 9])

    path = _stage(tmp_path, edit)
    out = tmp_path / "o.exr"
    r = run_ccnord("render-stage", str(path), "-o", str(out), "--resolution", "24x16")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "out of range" in lines[0]
    assert not out.exists()


def test_variant_selection_refusals_and_the_file_is_never_modified(tmp_path):
    from render_backends.base import available_backends, get_backend, open_stage_with_variant

    before = EXAMPLE.read_bytes()
    stage = open_stage_with_variant(EXAMPLE, "orange")
    assert tuple(stage.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:color").Get()) == pytest.approx((1, 0.6, 0.25))
    stage.Save()  # even saving: the selection lives in the session layer
    assert EXAMPLE.read_bytes() == before
    no_default = _stage(tmp_path / "a", lambda s: s.ClearDefaultPrim())
    with pytest.raises(ValueError, match="stage has no defaultPrim, cannot select variant 'orange'"):
        open_stage_with_variant(no_default, "orange")
    assert open_stage_with_variant(no_default, None)  # no selection asked: fine

    from pxr import Usd, UsdGeom

    plain = Usd.Stage.CreateNew(str(tmp_path / "plain.usda"))  # a default prim without variant sets
    plain.SetDefaultPrim(UsdGeom.Xform.Define(plain, "/Scene").GetPrim())
    plain.GetRootLayer().Save()
    with pytest.raises(ValueError, match=r"no illuminant variant 'orange' \(has 0: \.\.\.\)"):
        open_stage_with_variant(tmp_path / "plain.usda", "orange")
    with pytest.raises(ValueError, match=r"no illuminant variant 'blue' \(has 2: canonical, orange\.\.\.\)"):
        open_stage_with_variant(EXAMPLE, "blue")
    with pytest.raises(KeyError) as info:
        get_backend("no-such-backend")
    assert "unknown backend 'no-such-backend'; registered: " in str(info.value)
    assert all(name in str(info.value) for name in available_backends())
