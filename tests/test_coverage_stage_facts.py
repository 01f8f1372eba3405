"""What the Blender backend reads from a stage in the parent (render_backends/blender_backend/stage_facts.py).

Real USD stages (the hand-written example, edited with pxr); the facts are compared with what was
authored and with the shared reader (render_backends/usd_scene.py), which every other backend uses.
No Blender is needed: this is the usd-core side of the backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from render_backends.base import BackendError
from render_backends.blender_backend.stage_facts import StageInputError, read_stage_facts, write_override_layer
from render_backends.usd_scene import read_scene
from tests.test_coverage_usd_scene import EXAMPLE, PLANE, _stage, _textured, _write_png


def _refused(tmp_path: Path, edit, *words: str, variant: str | None = None) -> str:
    path = _stage(tmp_path, edit)
    with pytest.raises(StageInputError) as info:
        read_stage_facts(path, variant)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg, msg
    assert isinstance(info.value, InputError) and isinstance(info.value, BackendError)  # exit 2, and a backend error
    for w in words:
        assert w in msg, msg
    return msg


def _facts_of(tmp_path: Path, edit):
    return read_stage_facts(_stage(tmp_path, edit), None)


def test_the_example_stage_facts_are_what_was_authored():
    f = read_stage_facts(EXAMPLE, "orange")
    assert (f.default_prim, f.up_axis, f.meters_per_unit, f.resolution) == ("Scene", "Z", 1.0, (96, 64))
    assert (f.camera.name, f.camera.clipping_range) == ("Camera", (pytest.approx(0.1), 100.0))
    # tenths of a scene unit at 1 m per unit: 0.35 -> 35 mm, 0.36 x 0.24 -> 36 x 24 mm
    assert (f.camera.focal_length, f.camera.horizontal_aperture, f.camera.vertical_aperture) == pytest.approx((35, 36, 24))
    (light,) = f.lights
    assert (light.name, light.kind, light.treat_as_point, light.normalize, light.radius) == ("Light", "SphereLight", True, False, 0.0)
    assert f.textures == {}


def test_unopenable_stages_and_unknown_variants(tmp_path):
    with pytest.raises(StageInputError, match="no such stage"):
        read_stage_facts(tmp_path / "none.usda", None)
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef \"A\" {\n  garbage\n")
    with pytest.raises(StageInputError) as info:
        read_stage_facts(bad, None)
    assert str(info.value).startswith(f"{bad}: cannot open USD stage") and "\n" not in str(info.value)
    with pytest.raises(StageInputError) as info:
        read_stage_facts(EXAMPLE, "no_such_variant")
    assert str(EXAMPLE) in str(info.value) and "no_such_variant" in str(info.value)


def test_camera_and_settings_refusals(tmp_path):
    from pxr import UsdGeom

    _refused(tmp_path / "a", lambda s: s.ClearDefaultPrim(), "stage has no defaultPrim")
    _refused(tmp_path / "b", lambda s: s.GetPrimAtPath("/Render/Settings").GetRelationship("camera").SetTargets(["/Scene/Light"]),
             "render-settings camera /Scene/Light is not a Camera")

    def two_cameras(stage):
        stage.GetPrimAtPath("/Render/Settings").GetRelationship("camera").ClearTargets(True)
        UsdGeom.Camera.Define(stage, "/Scene/Other")

    facts = _facts_of(tmp_path / "c", two_cameras)  # no settings camera: the first Camera, as VTK and inspect choose
    assert facts.camera.name == "Camera"
    _refused(tmp_path / "c2", lambda s: [s.GetPrimAtPath("/Render/Settings").GetRelationship("camera").ClearTargets(True),
                                         s.RemovePrim("/Scene/Camera")], "no Camera prim")
    _refused(tmp_path / "d", lambda s: UsdGeom.Camera(s.GetPrimAtPath("/Scene/Camera")).GetProjectionAttr().Set("orthographic"),
             "camera /Scene/Camera is not perspective")
    _refused(tmp_path / "e", lambda s: UsdGeom.Camera(s.GetPrimAtPath("/Scene/Camera")).GetHorizontalApertureOffsetAttr().Set(0.01),
             "has aperture offsets")

    def same_name(stage):
        UsdGeom.Scope.Define(stage, "/Scene/Spare")
        UsdGeom.Camera.Define(stage, "/Scene/Spare/Camera")

    _refused(tmp_path / "f", same_name, "several cameras are named 'Camera'")
    _refused(tmp_path / "g", lambda s: UsdGeom.Camera(s.GetPrimAtPath("/Scene/Camera")).GetFocalLengthAttr().Set(0.0),
             "non-positive focal length or aperture")
    _refused(tmp_path / "h", lambda s: s.GetDefaultPrim().GetAttribute("colorSpace:name").Set("srgb_rec709_scene"),
             "srgb_rec709_scene")


def test_resolution_defaults_agree_with_the_shared_reader(tmp_path):
    def no_settings(stage):
        stage.RemovePrim("/Render")
        stage.SetMetadata("renderSettingsPrimPath", "")

    def unauthored(stage):
        stage.GetPrimAtPath("/Render/Settings").GetAttribute("resolution").Clear()

    for sub, edit, want in (("a", no_settings, (640, 427)), ("b", unauthored, (2048, 1080))):
        path = _stage(tmp_path / sub, edit)
        assert read_stage_facts(path, None).resolution == read_scene(path).resolution == want


def test_light_facts_and_refusals(tmp_path):
    from pxr import Gf, UsdGeom, UsdLux

    def sun_and_sphere(stage):
        sun = UsdLux.DistantLight.Define(stage, "/Scene/Sun")
        sun.CreateNormalizeAttr(True)
        s = UsdLux.SphereLight.Define(stage, "/Scene/Bulb")
        s.CreateRadiusAttr(0.25)
        UsdGeom.Xformable(s.GetPrim()).AddTranslateOp().Set(Gf.Vec3d(0, 0, 2))

    facts = read_stage_facts(_stage(tmp_path / "a", sun_and_sphere), None)
    by_name = {lt.name: lt for lt in facts.lights}
    assert set(by_name) == {"Light", "Sun", "Bulb"}
    assert (by_name["Sun"].kind, by_name["Sun"].normalize, by_name["Sun"].radius, by_name["Sun"].treat_as_point) == (
        "DistantLight", True, 0.0, False)
    assert (by_name["Bulb"].radius, by_name["Bulb"].treat_as_point) == (0.25, False)

    _refused(tmp_path / "b", lambda s: s.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:radius").Set(-0.5),
             "light /Scene/Light has radius -0.5")

    def duplicate(stage):
        UsdGeom.Scope.Define(stage, "/Scene/More")
        UsdLux.SphereLight.Define(stage, "/Scene/More/Light")

    _refused(tmp_path / "c", duplicate, "lights need unique prim names", "Light, Light")


def test_texture_colour_spaces(tmp_path):
    from ccnord_usd.exr import write_exr

    (tmp_path / "a").mkdir()
    _write_png(tmp_path / "a" / "t.png", np.zeros((1, 1, 3), np.uint8))
    write_exr(tmp_path / "a" / "t.exr", np.zeros((1, 1, 3), np.float32))

    def three(stage):
        from pxr import Sdf, UsdShade

        _textured(stage, "./t.png")  # auto, 8-bit: sRGB
        for k, (file, space) in enumerate((("./t.exr", "auto"), ("./t.png", None))):
            t = UsdShade.Shader.Define(stage, f"/Scene/Looks/Extra{k}")
            t.CreateIdAttr("UsdUVTexture")
            t.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(file)
            if space:
                t.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        UsdShade.Shader.Define(stage, "/Scene/Looks/NoFile").CreateIdAttr("UsdUVTexture")  # no file: skipped

    facts = read_stage_facts(_stage(tmp_path / "a", three), None)
    assert facts.textures == {str((tmp_path / "a" / "t.png").resolve()): "sRGB", str((tmp_path / "a" / "t.exr").resolve()): "raw"}

    def both(stage):
        from pxr import Sdf, UsdShade

        _textured(stage, "./t.png", sourceColorSpace=("Token", "raw"))
        t = UsdShade.Shader.Define(stage, "/Scene/Looks/Again")
        t.CreateIdAttr("UsdUVTexture")
        t.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("./t.png")
        t.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")

    _refused(tmp_path / "a", both, "texture './t.png' is read both as sRGB and as raw")
    _refused(tmp_path / "m", lambda s: _textured(s, "./missing.png"), "texture './missing.png' of /Scene/Looks/Tex/Texture does not resolve")


def test_the_override_layer_selects_the_variant_and_repeats_the_stage_metadata(tmp_path):
    from pxr import Usd, UsdGeom

    def centimetres(stage):
        UsdGeom.SetStageMetersPerUnit(stage, 0.01)

    path = _stage(tmp_path, centimetres)
    facts = read_stage_facts(path, "orange")
    layer = tmp_path / "override.usda"
    write_override_layer(layer, path, facts, "orange")
    stage = Usd.Stage.Open(str(layer))
    assert stage.GetDefaultPrim().GetPath() == "/Scene"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 0.01 and UsdGeom.GetStageUpAxis(stage) == "Z"
    assert tuple(stage.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:color").Get()) == pytest.approx((1, 0.6, 0.25))
    assert stage.GetPrimAtPath(PLANE)  # the stage's own content, through the sublayer
    plain = tmp_path / "plain.usda"
    write_override_layer(plain, path, facts, None)  # no variant: the stage's own selection
    assert tuple(Usd.Stage.Open(str(plain)).GetPrimAtPath("/Scene/Light").GetAttribute("inputs:color").Get()) == (1, 1, 1)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(BackendError) as info:  # a folder under a regular file: pxr's error, in one line
        write_override_layer(tmp_path / "a_file" / "o.usda", path, facts, None)
    msg = str(info.value)
    assert msg.startswith(f"{tmp_path / 'a_file' / 'o.usda'}: cannot write the override layer") and "\n" not in msg
