"""Turn a :class:`SceneDescription` into a USD stage layer (``DIR/stages/scene_NNNNN.usda``).

Layout (see ``stages/README.md``)::

    /Scene            Xform, CCNordSceneAPI, variant set "illuminant" (26 variants)
      Geometry/<obj>  Mesh or Xform referencing ../assets/meshes/<id>.usdc, bound to a material
      Looks/<mat>     Material -> UsdPreviewSurface <- UsdUVTexture <- UsdPrimvarReader_float2
      Camera          from the sublayer ../assets/layers/camera_rig.usda; transform authored here
      Light           SphereLight (treatAsPoint); inputs:color only inside the variants
    /Render/Settings  from the camera rig sublayer

Generator 0.2.0 stages add (``ccnord_usd.usd.conventions.stage_features``): the lens in tenths
of a scene unit on the camera, ``ColorSpaceAPI`` (``lin_rec709_scene``) on /Scene, model kinds
(Geometry ``group``, objects ``component``), ``primvars:displayColor`` and ``SemanticsLabelsAPI:class``
labels (when the asset pool is given), the light's extent and ``/Render/Products/Color`` +
``/Render/Vars/Color`` declaring the colour output.  Generator 0.1.0 stages are unchanged.

Authoring uses the Sdf layer API only (no composition, no asset resolution), so a
stage is written in a few milliseconds and its bytes depend only on the description.
"""

from __future__ import annotations

import weakref
from pathlib import Path
from typing import Any

import numpy as np
from pxr import Gf, Sdf, Vt

from ccnord_usd.atomic import atomic_path
from ccnord_usd.illuminants.types import Illuminant
from ccnord_usd.scene.description import SceneDescription, scene_name
from ccnord_usd.usd.assets import layer_relpath, mesh_relpath, texture_relpath
from ccnord_usd.usd.conventions import LINEAR_REC709, StageFeatures, mm_to_lens_units, stage_features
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


def _srgb_u8_decode_table() -> np.ndarray:
    """(256,) float64: the linear value of each 8-bit sRGB code, ``c = k / 255`` decoded per IEC 61966-2-1
    (``c / 12.92`` up to 0.04045, else ``((c + 0.055) / 1.055) ** 2.4``), the same float64 operations
    per value as decoding every texel (so indexing it gives the same bits)."""
    c = np.arange(256, dtype=np.float64) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


_SRGB_U8_LINEAR = _srgb_u8_decode_table()

#: mean_linear_albedo's results by texture array (id -> (weak reference, result)): the pool hands
#: out one array per texture, so a texture shown in many scenes is averaged once per process.
_ALBEDO_CACHE: dict[int, tuple[Any, tuple[float, float, float]]] = {}


def mean_linear_albedo(rgb_u8: np.ndarray) -> tuple[float, float, float]:
    """Mean linear Rec.709 albedo of an 8-bit sRGB texture (sRGB decoding per IEC 61966-2-1), float64.

    Parameters
    ----------
    rgb_u8
        ``(..., C)`` sRGB codes 0..255, ``C >= 3`` (channels after the third are ignored).

    Returns
    -------
    tuple of float
        Mean linear R, G, B in [0, 1]: black gives 0, white 1, an empty texture (0, 0, 0); rounded
        to 6 decimals so it is stable across platforms.

    Notes
    -----
    A uint8 array is decoded through a 256-entry table (bit-identical to decoding each texel) and
    its result is cached by array identity while the array lives (pool textures are never changed
    in place), so a texture shown in many scenes costs one pass per process; any other dtype is
    decoded texel by texel with the same formula (values outside 0..255 are not clipped).
    """
    if isinstance(rgb_u8, np.ndarray) and rgb_u8.dtype == np.uint8:
        hit = _ALBEDO_CACHE.get(id(rgb_u8))
        if hit is not None and hit[0]() is rgb_u8:
            return hit[1]
        lin = _SRGB_U8_LINEAR[rgb_u8[..., :3].reshape(-1, 3)]
        result = _rounded_mean(lin)
        if len(_ALBEDO_CACHE) > 4096:  # forget arrays that are gone
            for key in [k for k, v in _ALBEDO_CACHE.items() if v[0]() is None]:
                del _ALBEDO_CACHE[key]
        _ALBEDO_CACHE[id(rgb_u8)] = (weakref.ref(rgb_u8), result)
        return result
    c = np.asarray(rgb_u8, dtype=np.float64)[..., :3].reshape(-1, 3) / 255.0
    return _rounded_mean(np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4))


def _rounded_mean(lin: np.ndarray) -> tuple[float, float, float]:
    mean = lin.mean(axis=0) if lin.shape[0] else np.zeros(3)
    return tuple(round(float(v), 6) for v in mean)  # type: ignore[return-value]


def _semantic_label(kind: str) -> str:
    return "user" if kind.startswith("user:") else kind


def build_stage_layer(scene: SceneDescription, pool: Any | None = None) -> Sdf.Layer:
    """The scene's root layer, in memory.

    ``pool`` (the dataset's :class:`ccnord_usd.scene.pool.AssetPool`) gives the texture pixels and
    mesh kinds behind ``primvars:displayColor`` and the semantic labels of generator 0.2.0 stages;
    without it those two are left out.
    """
    features = stage_features(scene.generator_version)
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
    if features.colour_space:
        s.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[SCENE_API, "ColorSpaceAPI"]))
        add_attr(s, "colorSpace:name", T.Token, LINEAR_REC709, uniform=True)

    _author_looks(s, scene)
    _author_geometry(s, scene, features, pool)
    _author_camera(s, scene, features)
    _author_light(s, scene, features)
    _author_illuminant_variants(s, scene)
    if tuple(scene.resolution) != RIG_RESOLUTION or features.render_products:
        render = Sdf.PrimSpec(root, "Render", Sdf.SpecifierOver)
        settings = Sdf.PrimSpec(render, "Settings", Sdf.SpecifierOver)
        if tuple(scene.resolution) != RIG_RESOLUTION:
            add_attr(settings, "resolution", T.Int2, Gf.Vec2i(*scene.resolution), uniform=True)
        if features.render_products:
            _author_render_products(render, settings)
    return layer


def _author_render_products(render: Sdf.PrimSpec, settings: Sdf.PrimSpec) -> None:
    """The colour output as a RenderProduct with one RenderVar (linear RGB, all light paths: LPE ``C.*``)."""
    add_rel(settings, "products", "/Render/Products/Color")
    products = Sdf.PrimSpec(render, "Products", Sdf.SpecifierDef, "Scope")
    product = Sdf.PrimSpec(products, "Color", Sdf.SpecifierDef, "RenderProduct")
    add_attr(product, "productType", T.Token, "raster", uniform=True)
    add_attr(product, "productName", T.Token, "color.exr")
    add_rel(product, "orderedVars", "/Render/Vars/Color")
    rvars = Sdf.PrimSpec(render, "Vars", Sdf.SpecifierDef, "Scope")
    var = Sdf.PrimSpec(rvars, "Color", Sdf.SpecifierDef, "RenderVar")
    add_attr(var, "dataType", T.Token, "color3f", uniform=True)
    add_attr(var, "sourceName", T.String, "C.*", uniform=True)
    add_attr(var, "sourceType", T.Token, "lpe", uniform=True)


def write_stage(dataset_dir: Path, scene: SceneDescription, pool: Any | None = None) -> Path:
    """Write the scene's stage atomically; returns its path (``pool``: see :func:`build_stage_layer`)."""
    path = dataset_dir / stage_relpath(scene.index)
    layer = build_stage_layer(scene, pool)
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


def _author_geometry(s: Sdf.PrimSpec, scene: SceneDescription, features: StageFeatures, pool: Any | None) -> None:
    geo = Sdf.PrimSpec(s, "Geometry", Sdf.SpecifierDef, "Xform")
    if features.model_kinds:
        geo.SetInfo("kind", "group")
    colours: dict[str, tuple[float, float, float]] = {}

    def bind(prim: Sdf.PrimSpec, tex: str, label: str | None) -> None:
        schemas = ["MaterialBindingAPI"]
        if label is not None:
            schemas.append("SemanticsLabelsAPI:class")
        apply_api(prim, *schemas)
        add_rel(prim, "material:binding", f"/Scene/Looks/{material_name(tex)}")
        if features.display_colors and pool is not None:
            if tex not in colours:
                colours[tex] = mean_linear_albedo(pool.texture(tex))
            add_attr(prim, "primvars:displayColor", T.Color3fArray, Vt.Vec3fArray([Gf.Vec3f(*colours[tex])]),
                     interpolation="constant")
        if label is not None:
            add_attr(prim, "semantics:labels:class", T.TokenArray, [label], uniform=True)

    labelled = features.semantics and pool is not None
    for obj in scene.objects:
        multipart = obj.textures[0][0] != ""
        p = Sdf.PrimSpec(geo, obj.name, Sdf.SpecifierDef, "Xform" if multipart else "Mesh")
        if features.model_kinds:
            p.SetInfo("kind", "component")
        p.referenceList.prependedItems.append(Sdf.Reference(_rel_from_stage(mesh_relpath(obj.mesh))))
        add_attr(p, "xformOp:transform", T.Matrix4d, _matrix(obj.transform))
        add_attr(p, "xformOpOrder", T.TokenArray, ["xformOp:transform"], uniform=True)
        parts = pool.parts(obj.mesh) if labelled else {}
        if multipart:
            for part, tex in obj.textures:
                child = Sdf.PrimSpec(p, part, Sdf.SpecifierOver)
                bind(child, tex, _semantic_label(parts[part].kind) if part in parts else None)
        else:
            mesh = parts.get("") if parts else None
            bind(p, obj.textures[0][1], _semantic_label(mesh.kind) if mesh is not None else None)


def _author_camera(s: Sdf.PrimSpec, scene: SceneDescription, features: StageFeatures) -> None:
    cam = Sdf.PrimSpec(s, "Camera", Sdf.SpecifierOver)
    from ccnord_usd.scene.generate import camera_matrix  # here: importing the generator (trimesh) costs 1-2 s

    add_attr(cam, "xformOp:transform", T.Matrix4d, _matrix(camera_matrix(scene.camera)))
    add_attr(cam, "xformOpOrder", T.TokenArray, ["xformOp:transform"], uniform=True)
    add_attr(cam, "clippingRange", T.Float2, Gf.Vec2f(*scene.camera.clipping_range))
    c = scene.camera
    if features.lens_in_scene_units:  # USD: tenths of a scene unit (metersPerUnit = 1: 35 mm -> 0.35)
        add_attr(cam, "focalLength", T.Float, mm_to_lens_units(c.focal_length_mm, 1.0))
        add_attr(cam, "horizontalAperture", T.Float, mm_to_lens_units(c.horizontal_aperture_mm, 1.0))
        add_attr(cam, "verticalAperture", T.Float, mm_to_lens_units(c.vertical_aperture_mm, 1.0))
    elif tuple(scene.resolution) != RIG_RESOLUTION:
        add_attr(cam, "verticalAperture", T.Float, float(c.vertical_aperture_mm))


def _author_light(s: Sdf.PrimSpec, scene: SceneDescription, features: StageFeatures) -> None:
    from ccnord_usd.scene.lights import light_prim_name

    for k, lt in enumerate(scene.all_lights):  # issue 14: Light, then Light_1, Light_2 of a multi-light scene
        _author_one_light(Sdf.PrimSpec(s, light_prim_name(k), Sdf.SpecifierDef, "SphereLight"), lt, features)


def _author_one_light(light: Sdf.PrimSpec, lt, features: StageFeatures) -> None:
    if features.render_products:  # boundable: the sphere's extent
        r = float(lt.radius)
        add_attr(light, "extent", T.Float3Array, Vt.Vec3fArray([Gf.Vec3f(-r, -r, -r), Gf.Vec3f(r, r, r)]))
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
    variant_names: list[str] = []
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
        for k, colours in enumerate(scene.light_illuminants, start=1):  # issue 14: every extra light's colour
            from ccnord_usd.scene.lights import light_prim_name

            _author_illuminant(Sdf.PrimSpec(vprim, light_prim_name(k), Sdf.SpecifierOver), colours[len(variant_names)])
        variant_names.append(ill.name)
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
