"""Turn a :class:`SceneDescription` into a USD stage layer (``DIR/stages/scene_NNNNN.usda``).

Layout (see ``stages/README.md``)::

    /Scene            Xform, CCNordSceneAPI, variant set "illuminant" (26 variants)
      Geometry/<obj>  Mesh or Xform referencing ../assets/meshes/<id>.usdc, bound to a material
      Looks/<mat>     Material -> UsdPreviewSurface <- UsdUVTexture <- UsdPrimvarReader_float2
      Camera          from the sublayer ../assets/layers/camera_rig.usda; transform authored here
      Light           SphereLight (treatAsPoint); inputs:color only inside the variants
    /Render/Settings  from the camera rig sublayer

Authoring uses the Sdf layer API only (no composition, no asset resolution), so a
stage is written in a few milliseconds and its bytes depend only on the description.
"""

from __future__ import annotations

from pathlib import Path

from pxr import Gf, Sdf

from ccnord_usd.atomic import atomic_path
from ccnord_usd.illuminants.types import Illuminant
from ccnord_usd.scene.description import SceneDescription, scene_name
from ccnord_usd.scene.generate import camera_matrix
from ccnord_usd.usd.assets import layer_relpath, mesh_relpath, texture_relpath
from ccnord_usd.usd.sdf_helpers import add_attr, add_rel, apply_api, connect
from ccnord_usd.usd_schemas import ILLUMINANT_API, NOISE_API, SCENE_API

T = Sdf.ValueTypeNames
RIG_RESOLUTION = (1400, 965)


def stage_relpath(index: int) -> str:
    """Path of a scene stage relative to the dataset folder."""
    return f"stages/{scene_name(index)}.usda"


def _rel_from_stage(dataset_relpath: str) -> str:
    return "../" + dataset_relpath


def material_name(texture_id: str) -> str:
    """Name of the material that shows texture ``texture_id``."""
    return f"M_{texture_id}"


def build_stage_layer(scene: SceneDescription) -> Sdf.Layer:
    """The scene's root layer, in memory."""
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.comment = f"CC-NORD scene {scene.index} of dataset seed {scene.dataset_seed}, ccnord-usd {scene.generator_version}"
    root = layer.pseudoRoot
    root.SetInfo("upAxis", "Z")
    root.SetInfo("metersPerUnit", 1.0)
    root.SetInfo("renderSettingsPrimPath", "/Render/Settings")
    layer.defaultPrim = "Scene"
    layer.subLayerPaths.append(_rel_from_stage(layer_relpath("camera_rig.usda")))

    s = Sdf.PrimSpec(root, "Scene", Sdf.SpecifierDef, "Xform")
    s.SetInfo("kind", "assembly")
    apply_api(s, SCENE_API)
    add_attr(s, "ccnord:setup", T.Token, scene.setup, uniform=True)
    add_attr(s, "ccnord:datasetSeed", T.Int64, int(scene.dataset_seed), uniform=True)
    add_attr(s, "ccnord:sceneIndex", T.Int, int(scene.index), uniform=True)
    add_attr(s, "ccnord:generatorVersion", T.String, scene.generator_version, uniform=True)

    _author_looks(s, scene)
    _author_geometry(s, scene)
    _author_camera(s, scene)
    _author_light(s, scene)
    _author_illuminant_variants(s, scene)
    if tuple(scene.resolution) != RIG_RESOLUTION:
        render = Sdf.PrimSpec(root, "Render", Sdf.SpecifierOver)
        settings = Sdf.PrimSpec(render, "Settings", Sdf.SpecifierOver)
        add_attr(settings, "resolution", T.Int2, Gf.Vec2i(*scene.resolution), uniform=True)
    return layer


def write_stage(dataset_dir: Path, scene: SceneDescription) -> Path:
    """Write the scene's stage atomically; returns its path."""
    path = dataset_dir / stage_relpath(scene.index)
    layer = build_stage_layer(scene)
    with atomic_path(path) as tmp:
        if not layer.Export(str(tmp)):
            raise OSError(f"{path}: USD could not write the stage")
    return path


def _author_looks(s: Sdf.PrimSpec, scene: SceneDescription) -> None:
    looks = Sdf.PrimSpec(s, "Looks", Sdf.SpecifierDef, "Scope")
    for tex in scene.texture_ids():
        m = Sdf.PrimSpec(looks, material_name(tex), Sdf.SpecifierDef, "Material")
        base = f"/Scene/Looks/{m.name}"
        connect(m, "outputs:surface", T.Token, f"{base}/PreviewSurface.outputs:surface")
        surf = Sdf.PrimSpec(m, "PreviewSurface", Sdf.SpecifierDef, "Shader")
        add_attr(surf, "info:id", T.Token, "UsdPreviewSurface", uniform=True)
        connect(surf, "inputs:diffuseColor", T.Color3f, f"{base}/Texture.outputs:rgb")
        add_attr(surf, "inputs:roughness", T.Float, 1.0)
        add_attr(surf, "inputs:metallic", T.Float, 0.0)
        add_attr(surf, "inputs:useSpecularWorkflow", T.Int, 1)
        add_attr(surf, "inputs:specularColor", T.Color3f, Gf.Vec3f(0.0, 0.0, 0.0))
        add_attr(surf, "outputs:surface", T.Token, None)
        tx = Sdf.PrimSpec(m, "Texture", Sdf.SpecifierDef, "Shader")
        add_attr(tx, "info:id", T.Token, "UsdUVTexture", uniform=True)
        add_attr(tx, "inputs:file", T.Asset, Sdf.AssetPath(_rel_from_stage(texture_relpath(tex))))
        add_attr(tx, "inputs:sourceColorSpace", T.Token, "sRGB")
        add_attr(tx, "inputs:wrapS", T.Token, "repeat")
        add_attr(tx, "inputs:wrapT", T.Token, "repeat")
        connect(tx, "inputs:st", T.Float2, f"{base}/StReader.outputs:result")
        add_attr(tx, "outputs:rgb", T.Float3, None)
        rd = Sdf.PrimSpec(m, "StReader", Sdf.SpecifierDef, "Shader")
        add_attr(rd, "info:id", T.Token, "UsdPrimvarReader_float2", uniform=True)
        add_attr(rd, "inputs:varname", T.String, "st")
        add_attr(rd, "outputs:result", T.Float2, None)


def _matrix(m) -> Gf.Matrix4d:
    return Gf.Matrix4d(*[float(x) for row in m for x in row])


def _author_geometry(s: Sdf.PrimSpec, scene: SceneDescription) -> None:
    geo = Sdf.PrimSpec(s, "Geometry", Sdf.SpecifierDef, "Xform")
    for obj in scene.objects:
        multipart = obj.textures[0][0] != ""
        p = Sdf.PrimSpec(geo, obj.name, Sdf.SpecifierDef, "Xform" if multipart else "Mesh")
        p.referenceList.prependedItems.append(Sdf.Reference(_rel_from_stage(mesh_relpath(obj.mesh))))
        add_attr(p, "xformOp:transform", T.Matrix4d, _matrix(obj.transform))
        add_attr(p, "xformOpOrder", T.TokenArray, ["xformOp:transform"], uniform=True)
        if multipart:
            for part, tex in obj.textures:
                child = Sdf.PrimSpec(p, part, Sdf.SpecifierOver)
                apply_api(child, "MaterialBindingAPI")
                add_rel(child, "material:binding", f"/Scene/Looks/{material_name(tex)}")
        else:
            apply_api(p, "MaterialBindingAPI")
            add_rel(p, "material:binding", f"/Scene/Looks/{material_name(obj.textures[0][1])}")


def _author_camera(s: Sdf.PrimSpec, scene: SceneDescription) -> None:
    cam = Sdf.PrimSpec(s, "Camera", Sdf.SpecifierOver)
    add_attr(cam, "xformOp:transform", T.Matrix4d, _matrix(camera_matrix(scene.camera)))
    add_attr(cam, "xformOpOrder", T.TokenArray, ["xformOp:transform"], uniform=True)
    add_attr(cam, "clippingRange", T.Float2, Gf.Vec2f(*scene.camera.clipping_range))
    if tuple(scene.resolution) != RIG_RESOLUTION:
        add_attr(cam, "verticalAperture", T.Float, float(scene.camera.vertical_aperture_mm))


def _author_light(s: Sdf.PrimSpec, scene: SceneDescription) -> None:
    light = Sdf.PrimSpec(s, "Light", Sdf.SpecifierDef, "SphereLight")
    lt = scene.light
    add_attr(light, "treatAsPoint", T.Bool, True)
    add_attr(light, "inputs:radius", T.Float, float(lt.radius))
    add_attr(light, "inputs:intensity", T.Float, float(lt.intensity))
    add_attr(light, "inputs:exposure", T.Float, float(lt.exposure))
    add_attr(light, "inputs:normalize", T.Bool, False)
    add_attr(light, "xformOp:translate", T.Double3, Gf.Vec3d(*lt.position))
    add_attr(light, "xformOpOrder", T.TokenArray, ["xformOp:translate"], uniform=True)


def _author_illuminant_variants(s: Sdf.PrimSpec, scene: SceneDescription) -> None:
    vset = Sdf.VariantSetSpec(s, "illuminant")
    noise = dict(scene.noise)
    for ill in scene.illuminants:
        variant = Sdf.VariantSpec(vset, ill.name)
        vprim = variant.primSpec
        n = noise.get(ill.name)
        if n is not None:
            apply_api(vprim, NOISE_API)
            add_attr(vprim, "ccnord:noise:variance", T.Double, float(n.variance), uniform=True)
            add_attr(vprim, "ccnord:noise:seed", T.Int64, int(n.seed), uniform=True)
        light = Sdf.PrimSpec(vprim, "Light", Sdf.SpecifierOver)
        _author_illuminant(light, ill)
    s.variantSetNameList.prependedItems.append("illuminant")
    s.variantSelections["illuminant"] = "canonical"


def _author_illuminant(light: Sdf.PrimSpec, ill: Illuminant) -> None:
    apply_api(light, ILLUMINANT_API)
    add_attr(light, "inputs:color", T.Color3f, Gf.Vec3f(*ill.rgb))
    add_attr(light, "ccnord:illuminant:family", T.Token, ill.family, uniform=True)
    add_attr(light, "ccnord:illuminant:cluster", T.Int, int(ill.cluster), uniform=True)
    add_attr(light, "ccnord:illuminant:xy", T.Float2, Gf.Vec2f(*ill.xy), uniform=True)
    add_attr(light, "ccnord:illuminant:uv", T.Float2, Gf.Vec2f(*ill.uv), uniform=True)
    add_attr(light, "ccnord:illuminant:cct", T.Float, float(ill.cct) if ill.cct is not None else 0.0, uniform=True)
    add_attr(light, "ccnord:illuminant:duv", T.Float, float(ill.duv) if ill.duv is not None else 0.0, uniform=True)
    add_attr(light, "ccnord:illuminant:source", T.String, ill.source, uniform=True)
