"""Stage conventions of generator 0.2.0 (issue 13): lens units, colour space, previews, structure, defaults.

Every test reads real generated stages with real USD; the lens and colour-space readers of both backends
(VTK's ``read_scene`` and Blender's ``read_stage_facts``) and ``ccnord inspect`` are compared with each
other, and Blender's own USD importer is asked what lens it sees.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pxr import Kind, Sdf, Usd, UsdGeom, UsdRender

from ccnord_usd.dataset import generate_dataset
from ccnord_usd.scene.pool import AssetPool
from ccnord_usd.spec import spec_from_recipe
from ccnord_usd.usd.conventions import (LINEAR_REC709, UnsupportedColourSpace, default_resolution, lens_mm_per_unit,
                                        stage_features)
from ccnord_usd.usd.inspect import inspect_stage
from ccnord_usd.usd.stage_writer import mean_linear_albedo
from ccnord_usd.usd.validate import validation_errors
from render_backends.blender_backend.backend import DEFAULT_PYTHON
from render_backends.blender_backend.stage_facts import StageInputError, read_stage_facts
from render_backends.usd_scene import read_scene
from tests.conftest import REPO, run_ccnord

OLD = REPO / "stages" / "examples" / "dataset" / "stages" / "scene_00000.usda"  # generator 0.1.0, committed
PLANE = REPO / "stages" / "examples" / "plane_point_light.usda"
SPEC = dict(resolution=(40, 28))


@pytest.fixture(scope="module")
def new_dataset(tmp_path_factory) -> Path:
    """Two scenes of the default generator (0.2.0): one close-up, one indoor when the recipe draws both."""
    d = tmp_path_factory.mktemp("conv") / "d"
    generate_dataset(d, spec_from_recipe(7, 2, **SPEC), quiet=True)
    return d


def _stages(d: Path) -> list[Path]:
    return sorted((d / "stages").glob("*.usda"))


def test_features_are_off_for_0_1_0_and_on_for_0_2_0() -> None:
    assert stage_features("0.1.0") == type(stage_features("0.1.0"))()
    assert all(vars(stage_features("0.2.0")).values())
    assert lens_mm_per_unit("0.1.0", 1.0) == 1.0
    assert lens_mm_per_unit("0.2.0", 1.0) == 100.0 and lens_mm_per_unit(None, 0.01) == 1.0
    assert lens_mm_per_unit(None, float("nan")) == 100.0


def test_lens_in_tenths_of_a_scene_unit_read_as_millimetres_by_every_reader(new_dataset: Path) -> None:
    for stage_path in _stages(new_dataset) + [OLD]:
        stage = Usd.Stage.Open(str(stage_path))
        cam = UsdGeom.Camera(stage.GetPrimAtPath("/Scene/Camera"))
        authored = cam.GetFocalLengthAttr().Get()
        new = stage_path != OLD
        assert authored == pytest.approx(0.35 if new else 35.0, rel=1e-6)
        vtk = read_scene(stage_path).camera
        facts = read_stage_facts(stage_path, None).camera
        info = inspect_stage(stage_path)["camera"]
        assert vtk.focal_length_mm == pytest.approx(35.0, rel=1e-6) == facts.focal_length
        assert vtk.horizontal_aperture_mm == pytest.approx(36.0, rel=1e-6) == facts.horizontal_aperture
        assert info["focalLength"] == pytest.approx(35.0) and info["horizontalAperture"] == pytest.approx(36.0)
        assert facts.vertical_aperture == pytest.approx(vtk.vertical_aperture_mm, rel=1e-9)
        assert info["mmPerLensUnit"] == (100.0 if new else 1.0)


def test_the_field_of_view_is_unchanged_by_the_lens_unit(tmp_path: Path) -> None:
    a = tmp_path / "a"
    b = tmp_path / "b"
    generate_dataset(a, spec_from_recipe(3, 1, generator_version="0.1.0", **SPEC), quiet=True)
    generate_dataset(b, spec_from_recipe(3, 1, **SPEC), quiet=True)
    fov = []
    for d in (a, b):
        cam = read_scene(_stages(d)[0]).camera
        fov.append(cam.vertical_fov_deg(*SPEC["resolution"]))
    assert fov[0] == pytest.approx(fov[1], rel=1e-6)
    # 36 x 25.2 mm behind a 35 mm lens at 40x28: 2 atan(12.6 / 35)
    assert fov[1] == pytest.approx(math.degrees(2 * math.atan(0.5 * 36.0 * 28 / 40 / 35.0)), rel=1e-5)


def test_colour_space_declared_and_honoured(new_dataset: Path) -> None:
    stage = Usd.Stage.Open(str(_stages(new_dataset)[0]))
    root = stage.GetPrimAtPath("/Scene")
    assert "ColorSpaceAPI" in root.GetAppliedSchemas()
    assert Usd.ColorSpaceAPI(root).GetColorSpaceNameAttr().Get() == LINEAR_REC709
    assert Usd.ColorSpaceAPI.ComputeColorSpaceName(stage.GetPrimAtPath("/Scene/Light"), None) == LINEAR_REC709
    assert inspect_stage(_stages(new_dataset)[0])["colorSpace"] == LINEAR_REC709


def _with_colour_space(src: Path, dst: Path, space: str, prim: str = "/Scene") -> Path:
    layer = Sdf.Layer.FindOrOpen(str(src))
    text = layer.ExportToString()
    out = Sdf.Layer.CreateAnonymous(".usda")
    out.ImportFromString(text)
    spec = out.GetPrimAtPath(prim)
    attr = spec.attributes.get("colorSpace:name") or Sdf.AttributeSpec(spec, "colorSpace:name", Sdf.ValueTypeNames.Token,
                                                                        Sdf.VariabilityUniform)
    attr.default = space
    # Keep the relative asset paths valid: write next to the source.
    out.Export(str(dst))
    return dst


def test_an_unsupported_colour_space_is_refused_by_both_backends(new_dataset: Path) -> None:
    src = _stages(new_dataset)[0]
    bad = _with_colour_space(src, src.parent / "acescg.usda", "lin_ap1_scene")
    with pytest.raises(UnsupportedColourSpace, match="lin_ap1_scene"):
        read_scene(bad)
    with pytest.raises(StageInputError, match="lin_ap1_scene") as exc:
        read_stage_facts(bad, None)
    assert str(bad) in str(exc.value) and "\n" not in str(exc.value)
    r = run_ccnord("render-stage", str(bad), "-o", str(new_dataset / "bad.exr"))
    assert r.returncode == 2 and "lin_ap1_scene" in r.stderr and not (new_dataset / "bad.exr").exists()
    ok = _with_colour_space(src, src.parent / "explicit.usda", LINEAR_REC709)
    assert read_scene(ok).camera.focal_length_mm == pytest.approx(35.0, rel=1e-6)
    bad.unlink()
    ok.unlink()


def test_previews_kinds_semantics_extents_and_render_products(new_dataset: Path) -> None:
    spec = spec_from_recipe(7, 2, **SPEC)
    pool = AssetPool(spec)
    for stage_path in _stages(new_dataset):
        stage = Usd.Stage.Open(str(stage_path))
        geo = stage.GetPrimAtPath("/Scene/Geometry")
        assert Usd.ModelAPI(geo).GetKind() == Kind.Tokens.group
        for obj in geo.GetChildren():
            model = Usd.ModelAPI(obj)
            assert model.GetKind() == Kind.Tokens.component and model.IsModel()
            bound = [p for p in Usd.PrimRange(obj) if p.GetRelationship("material:binding")]
            assert bound
            for p in bound:
                mesh_asset = obj.GetPrimStack()[0].referenceList.prependedItems[0].assetPath.split("/")[-1][:-5]
                parts = pool.parts(mesh_asset)
                kind = (parts[""] if p == obj else parts[p.GetName()]).kind
                assert p.GetAttribute("semantics:labels:class").Get() == [kind]
                assert "SemanticsLabelsAPI:class" in p.GetAppliedSchemas()
                tex = p.GetRelationship("material:binding").GetTargets()[0].name[2:]
                colour = UsdGeom.PrimvarsAPI(p).GetPrimvar("displayColor")
                assert colour.GetInterpolation() == "constant"
                assert np.allclose(np.asarray(colour.Get())[0], mean_linear_albedo(pool.texture(tex)), atol=1e-6)
        for prim in stage.Traverse():
            if prim.IsA(UsdGeom.Boundable):
                assert UsdGeom.Boundable(prim).GetExtentAttr().HasAuthoredValue(), prim.GetPath()
        settings = UsdRender.Settings(stage.GetPrimAtPath("/Render/Settings"))
        products = settings.GetProductsRel().GetForwardedTargets()
        assert [str(p) for p in products] == ["/Render/Products/Color"]
        product = UsdRender.Product(stage.GetPrimAtPath(products[0]))
        var = UsdRender.Var(stage.GetPrimAtPath(product.GetOrderedVarsRel().GetForwardedTargets()[0]))
        assert var.GetDataTypeAttr().Get() == "color3f" and var.GetSourceNameAttr().Get() == "C.*"
        assert var.GetSourceTypeAttr().Get() == "lpe"


def test_mean_linear_albedo_decodes_srgb() -> None:
    assert mean_linear_albedo(np.zeros((2, 2, 3), np.uint8)) == (0.0, 0.0, 0.0)
    assert mean_linear_albedo(np.full((2, 2, 3), 255, np.uint8)) == (1.0, 1.0, 1.0)
    grey = mean_linear_albedo(np.full((1, 1, 3), 188, np.uint8))[0]
    assert grey == pytest.approx(0.5029, abs=1e-3)  # sRGB 188 is about linear 0.5


def test_every_validator_passes_on_every_variant_of_new_stages_and_the_example(new_dataset: Path) -> None:
    from pxr import UsdValidation

    import ccnord_usd  # noqa: F401

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    for stage_path in _stages(new_dataset) + [PLANE]:
        assert validation_errors(stage_path) == [], stage_path
        stage = Usd.Stage.Open(str(stage_path))
        vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("illuminant")
        names = vset.GetVariantNames()
        for name in names:
            with Usd.EditContext(stage, stage.GetSessionLayer()):
                vset.SetVariantSelection(name)
            errors = [e for e in UsdValidation.ValidationContext(validators).Validate(stage)
                      if e.GetType() == UsdValidation.ValidationErrorType.Error]
            assert not errors, (stage_path, name, [e.GetMessage() for e in errors])


def test_one_default_resolution_for_a_stage_without_render_settings(tmp_path: Path) -> None:
    layer = Sdf.Layer.FindOrOpen(str(PLANE))
    out = Sdf.Layer.CreateAnonymous(".usda")
    out.ImportFromString(layer.ExportToString())
    del out.rootPrims["Render"]
    out.pseudoRoot.ClearInfo("renderSettingsPrimPath")
    path = tmp_path / "no_settings.usda"
    out.Export(str(path))
    want = default_resolution(36.0, 24.0)
    assert want == (640, 427)
    assert read_scene(path).resolution == want
    assert read_stage_facts(path, None).resolution == want


BLENDER_IMPORT = r"""
import json, math, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.usd_import(filepath=sys.argv[-1])
cams = [o for o in bpy.context.scene.objects if o.type == "CAMERA"]
c = cams[0].data
print("RESULT " + json.dumps({"lens": c.lens, "sensor_width": c.sensor_width, "angle_x": c.angle_x}))
"""


@pytest.mark.blender
@pytest.mark.skipif(not DEFAULT_PYTHON.is_file(), reason="Blender venv absent (bin/setup creates it)")
def test_blenders_own_importer_sees_a_35_mm_lens(new_dataset: Path, tmp_path: Path) -> None:
    home = tmp_path / "home"
    env = dict(os.environ, HOME=str(home), XDG_CONFIG_HOME=str(home / "c"), XDG_CACHE_HOME=str(home / "k"))
    env.pop("PYTHONPATH", None)
    stage = _stages(new_dataset)[0]
    r = subprocess.run([str(DEFAULT_PYTHON), "-c", BLENDER_IMPORT, str(stage)], capture_output=True, text=True,
                       env=env, timeout=300)
    line = next((x for x in r.stdout.splitlines() if x.startswith("RESULT ")), None)
    assert line, r.stdout[-2000:] + r.stderr[-2000:]
    got = json.loads(line[7:])
    assert got["lens"] == pytest.approx(35.0, rel=1e-4)
    assert got["sensor_width"] == pytest.approx(36.0, rel=1e-4)
    assert got["angle_x"] == pytest.approx(2 * math.atan(18.0 / 35.0), rel=1e-4)
