"""Issue 15 item 1: the spectral schemas (CCNordSpectralLightAPI, CCNordSpectralSurfaceAPI) and the overlay's
palette textures (per texel palette entries and weights, an asset the stage references), on real USD files."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np
import pytest

import ccnord_usd  # noqa: F401  (registers the schemas)
from ccnord_usd.errors import InputError
from ccnord_usd.rng import rng_for
from ccnord_usd.spectral import cameras, lights
from ccnord_usd.spectral.grid import BAND_COUNT, WAVELENGTHS_NM
from ccnord_usd.spectral.overlay import (LIGHT_API, SURFACE_API, read_palette_texture, write_palette_texture,
                                         write_spectral_overlay)
from ccnord_usd.spectral.reflectances import load_palette_spectra, palette_sha256
from ccnord_usd.spectral.relight import palette_responses, relight_palette, relight_spectra

EXAMPLE = Path(__file__).resolve().parent.parent / "stages" / "examples" / "plane_point_light.usda"
TEX_H, TEX_W = 9, 12


def _textured_stage(folder: Path) -> tuple[Path, np.ndarray]:
    """The analytic plane stage plus a second plane with an 8-bit sRGB PNG texture of palette mixes and a
    third with a constant coloured material; returns (stage path, the PNG's uint8 texels)."""
    from PIL import Image
    from pxr import Sdf, Usd, UsdGeom, UsdShade

    from ccnord_usd.scene.textures import srgb_encode

    folder.mkdir(parents=True, exist_ok=True)
    ps = load_palette_spectra()
    rng = rng_for(15, 1, "test-spectral-schema-texture")
    idx = rng.integers(0, ps.rgb.shape[0], size=(TEX_H, TEX_W, 3))
    wts = rng.dirichlet(np.ones(3), size=(TEX_H, TEX_W)) * rng.uniform(0.4, 0.9, size=(TEX_H, TEX_W, 1))
    linear = np.einsum("hwk,hwkc->hwc", wts, ps.rgb[idx])
    texels = np.round(srgb_encode(linear) * 255.0).astype(np.uint8)
    Image.fromarray(texels, "RGB").save(folder / "checker.png")
    shutil.copyfile(EXAMPLE, folder / "scene.usda")  # the layer as written (variants kept)
    stage = Usd.Stage.Open(str(folder / "scene.usda"))
    layer = stage.GetRootLayer()
    for name, x in (("PlaneTex", 4.5), ("PlaneRed", -4.5)):
        Sdf.CopySpec(layer, "/Scene/Geometry/Plane", layer, f"/Scene/Geometry/{name}")
        UsdGeom.Xformable(stage.GetPrimAtPath(f"/Scene/Geometry/{name}")).AddTranslateOp().Set((x, 0.0, 0.0))
    mat = UsdShade.Material.Define(stage, "/Scene/Looks/Tex")
    surf = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/PreviewSurface")
    surf.CreateIdAttr("UsdPreviewSurface")
    reader = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/StReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    tex = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/Texture")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("./checker.png"))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    red = UsdShade.Material.Define(stage, "/Scene/Looks/Red")
    rs = UsdShade.Shader.Define(stage, "/Scene/Looks/Red/PreviewSurface")
    rs.CreateIdAttr("UsdPreviewSurface")
    rs.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((0.45, 0.12, 0.08))
    red.CreateSurfaceOutput().ConnectToSource(rs.ConnectableAPI(), "surface")
    for name, m in (("PlaneTex", mat), ("PlaneRed", red)):
        UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(f"/Scene/Geometry/{name}")).Bind(m)
    layer.Save()
    return folder / "scene.usda", texels


def test_spectral_apis_are_registered_with_their_attributes():
    from pxr import Sdf, Usd

    reg = Usd.SchemaRegistry()
    expect = {
        LIGHT_API: {"ccnord:spectral:wavelengths": Sdf.ValueTypeNames.FloatArray, "ccnord:spectral:spd": Sdf.ValueTypeNames.FloatArray,
                    "ccnord:spectral:source": Sdf.ValueTypeNames.String},
        SURFACE_API: {"ccnord:spectral:wavelengths": Sdf.ValueTypeNames.FloatArray,
                      "ccnord:spectral:reflectance": Sdf.ValueTypeNames.FloatArray,
                      "ccnord:spectral:paletteTexture": Sdf.ValueTypeNames.Asset,
                      "ccnord:spectral:paletteSha256": Sdf.ValueTypeNames.String,
                      "ccnord:spectral:source": Sdf.ValueTypeNames.String},
    }
    for api, props in expect.items():
        assert reg.IsAppliedAPISchema(api) and not reg.IsMultipleApplyAPISchema(api)
        definition = reg.FindAppliedAPIPrimDefinition(api)
        assert definition is not None and set(definition.GetPropertyNames()) == set(props)
        for name, type_name in props.items():
            attr = definition.GetAttributeDefinition(name)
            assert attr.GetTypeName() == type_name, (api, name)
            assert attr.GetDocumentation().strip(), (api, name)
        assert reg.GetSchemaTypeName(reg.GetTypeFromSchemaTypeName(api)) == api


def test_overlay_authors_palette_textures_the_schema_describes(tmp_path):
    from pxr import Usd

    from ccnord_usd.usd.validate import validation_errors
    from render_backends.usd_scene import srgb_to_linear

    stage_path, texels = _textured_stage(tmp_path / "src")
    before = hashlib.sha256(stage_path.read_bytes()).hexdigest()
    out = tmp_path / "o1" / "scene_spectral.usda"
    out.parent.mkdir()
    assert write_spectral_overlay(stage_path, out) == {"canonical": "canonical:D65", "orange": "fit:orange"}
    assert hashlib.sha256(stage_path.read_bytes()).hexdigest() == before  # the stage is not touched
    assert validation_errors(out) == []
    stage = Usd.Stage.Open(str(out))
    light = stage.GetPrimAtPath("/Scene/Light")
    assert LIGHT_API in light.GetAppliedSchemas()
    stage.GetDefaultPrim().GetVariantSets().GetVariantSet("illuminant").SetVariantSelection("orange")
    spd_attr = light.GetAttribute("ccnord:spectral:spd")
    assert not spd_attr.IsCustom() and len(spd_attr.Get()) == BAND_COUNT  # declared by the schema now
    np.testing.assert_allclose(lights.spd_rgb(np.asarray(spd_attr.Get(), dtype=np.float64)), [1.0, 0.6, 0.25], rtol=1e-4)
    # the texture's shader: API, relative asset resolving beside the overlay, palette sha
    shader = stage.GetPrimAtPath("/Scene/Looks/Tex/Texture")
    assert SURFACE_API in shader.GetAppliedSchemas()
    asset = shader.GetAttribute("ccnord:spectral:paletteTexture").Get()
    assert asset.path == "./scene_spectral_textures/checker.palette.npz"
    assert Path(asset.resolvedPath) == (out.parent / "scene_spectral_textures" / "checker.palette.npz").resolve()
    assert shader.GetAttribute("ccnord:spectral:paletteSha256").Get() == palette_sha256()
    idx, wts = read_palette_texture(asset.resolvedPath)
    assert idx.dtype == np.uint16 and wts.dtype == np.float32 and idx.shape == wts.shape == (TEX_H, TEX_W, 4)
    # the decomposition reproduces the texture's linear RGB as the backends decode it
    ps = load_palette_spectra()
    linear = srgb_to_linear(texels / 255.0).astype(np.float32).astype(np.float64)
    mixed = np.einsum("hwk,hwkc->hwc", wts.astype(np.float64), ps.rgb[idx])
    from ccnord_usd.spectral.decompose import decompose_albedo

    inside = ~decompose_albedo(linear, ps.rgb).outside
    assert inside.mean() > 0.8
    np.testing.assert_allclose(mixed[inside], linear[inside], rtol=0, atol=2e-6)  # float32 weights
    # relit under D65 through the CIE 1931 observer (Rec.709): the texture's colour, within the palette's own
    # spectral-vs-RGB differences (31-band sampling of measured spectra), and the per-texel-spectra route
    obs = cameras.builtin_camera("cie1931-rec709")
    d65 = lights.measured_spd("D65").values
    resp = palette_responses(obs.sensitivities, d65, ps.spectra)
    shading = np.ones((TEX_H, TEX_W), dtype=np.float32)
    relit = relight_palette(shading, idx.astype(np.int64), wts.astype(np.float64), resp).astype(np.float64)
    bound = np.einsum("hwk,hwkc->hwc", wts.astype(np.float64), np.abs(resp.responses - ps.rgb)[idx])
    assert np.all(np.abs(relit - mixed) <= bound + 1e-6)
    spectra = np.einsum("hwk,hwkl->hwl", wts.astype(np.float64), ps.spectra[idx])
    np.testing.assert_allclose(relit, relight_spectra(shading, spectra, obs.sensitivities, d65), rtol=1e-5, atol=1e-7)
    # the constant coloured material: its mixed spectrum, whose colour under D65 is the material's
    red = stage.GetPrimAtPath("/Scene/Looks/Red")
    assert SURFACE_API in red.GetAppliedSchemas()
    np.testing.assert_array_equal(red.GetAttribute("ccnord:spectral:wavelengths").Get(), WAVELENGTHS_NM)
    refl = np.asarray(red.GetAttribute("ccnord:spectral:reflectance").Get(), dtype=np.float64)
    assert refl.shape == (BAND_COUNT,) and refl.min() >= 0 and refl.max() <= 1
    colour = relight_spectra(np.ones((1, 1), np.float32), refl[None, None], obs.sensitivities, d65)[0, 0]
    np.testing.assert_allclose(colour, [0.45, 0.12, 0.08], atol=5e-3)


def test_overlay_bytes_are_deterministic_and_the_folder_moves(tmp_path):
    from pxr import Usd

    stage_path, _ = _textured_stage(tmp_path / "src")
    outs = []
    for run in ("a", "b"):
        out = tmp_path / run / "over.usda"
        out.parent.mkdir()
        write_spectral_overlay(stage_path, out)
        outs.append(out)
    a, b = outs
    assert a.read_bytes() == b.read_bytes()
    npz = sorted(p.name for p in (a.parent / "over_textures").iterdir())
    assert npz == ["checker.palette.npz"]
    assert (a.parent / "over_textures" / npz[0]).read_bytes() == (b.parent / "over_textures" / npz[0]).read_bytes()
    # the overlay and its textures folder move together with the stage (all paths relative)
    moved = tmp_path / "moved"
    shutil.copytree(tmp_path / "src", moved / "src")
    shutil.copytree(tmp_path / "a", moved / "a")
    stage = Usd.Stage.Open(str(moved / "a" / "over.usda"))
    asset = stage.GetPrimAtPath("/Scene/Looks/Tex/Texture").GetAttribute("ccnord:spectral:paletteTexture").Get()
    assert Path(asset.resolvedPath) == (moved / "a" / "over_textures" / "checker.palette.npz").resolve()


def test_read_palette_texture_refuses_bad_files_in_one_line(tmp_path):
    sha = palette_sha256()
    size = load_palette_spectra().rgb.shape[0]
    idx = np.zeros((2, 3, 4), dtype=np.int64)
    wts = np.full((2, 3, 4), 0.25)
    good = tmp_path / "good.palette.npz"
    write_palette_texture(good, idx, wts, sha)
    got_i, got_w = read_palette_texture(good)
    np.testing.assert_array_equal(got_i, idx)
    np.testing.assert_array_equal(got_w, wts)
    cases = {
        "other_sha": lambda p: write_palette_texture(p, idx, wts, "0" * 64),
        "range": lambda p: write_palette_texture(p, np.full_like(idx, size), wts, sha),
        "sum": lambda p: write_palette_texture(p, idx, np.full((2, 3, 4), 0.3), sha),
        "negative": lambda p: write_palette_texture(p, idx, np.full((2, 3, 4), -0.1), sha),
        "dtype": lambda p: np.savez(p, indices=idx.astype(np.int32), weights=wts.astype(np.float32), palette_sha256=np.array(sha)),
        "shape": lambda p: np.savez(p, indices=idx.astype(np.uint16), weights=wts[:, :2].astype(np.float32), palette_sha256=np.array(sha)),
        "k": lambda p: np.savez(p, indices=np.zeros((2, 3, 5), np.uint16), weights=np.zeros((2, 3, 5), np.float32), palette_sha256=np.array(sha)),
        "missing": lambda p: np.savez(p, indices=idx.astype(np.uint16)),
        "garbage": lambda p: p.write_bytes(b"not a zip"),
    }
    for name, make in cases.items():
        path = tmp_path / f"{name}.palette.npz"
        with open(path, "wb"):
            pass
        make(path)
        with pytest.raises(InputError) as info:
            read_palette_texture(path)
        msg = str(info.value)
        assert msg.startswith(str(path)) and "\n" not in msg, (name, msg)
    with pytest.raises(ValueError):
        write_palette_texture(tmp_path / "bad.npz", idx, np.full((2, 3, 4), np.nan), sha)


def test_chart_stage_applies_the_spectral_schemas_like_the_overlay(tmp_path):
    """The spectral chart (ccnord_usd.spectral.chart) applies CCNordSpectralSurfaceAPI on every tile material
    and CCNordSpectralLightAPI on its light, as the overlay does, so its spectra are schema properties (with
    the schema's types and documentation) and every registered UsdValidation validator passes; an RGB-only
    chart applies neither."""
    from pxr import Usd

    from ccnord_usd.spectral.chart import write_chart_stage
    from ccnord_usd.usd.validate import validation_errors

    ps = load_palette_spectra()
    entries = (np.arange(12).reshape(3, 4) * 97 + 3) % len(ps.names)
    d65 = lights.measured_spd("D65")
    write_chart_stage(tmp_path / "c.usda", entries, ps.rgb[entries], ps.spectra[entries], d65.rgb, d65.values, (24, 16))
    write_chart_stage(tmp_path / "w.usda", entries, np.ones((3, 4, 3)), None, (1.0, 1.0, 1.0), None, (24, 16))
    assert validation_errors(tmp_path / "c.usda") == []
    stage = Usd.Stage.Open(str(tmp_path / "c.usda"))
    materials = [p for p in stage.Traverse() if p.GetTypeName() == "Material"]
    assert len(materials) == 12
    for prim in materials:
        assert SURFACE_API in prim.GetAppliedSchemas()
        attr = prim.GetAttribute("ccnord:spectral:reflectance")
        defn = prim.GetPrimDefinition().GetAttributeDefinition("ccnord:spectral:reflectance")  # via the schema
        assert defn and defn.GetDocumentation().startswith("Reflectance in [0, 1]")
        assert not attr.IsCustom() and attr.GetTypeName() == defn.GetTypeName() and len(attr.Get()) == BAND_COUNT
    light = stage.GetPrimAtPath("/Scene/Light")
    assert LIGHT_API in light.GetAppliedSchemas()
    assert not light.GetAttribute("ccnord:spectral:spd").IsCustom()
    assert light.GetPrimDefinition().GetAttributeDefinition("ccnord:spectral:spd")
    np.testing.assert_allclose(np.asarray(light.GetAttribute("ccnord:spectral:wavelengths").Get()), WAVELENGTHS_NM)
    white = Usd.Stage.Open(str(tmp_path / "w.usda"))
    assert not any(SURFACE_API in p.GetAppliedSchemas() or LIGHT_API in p.GetAppliedSchemas() for p in white.Traverse())
