"""What the Blender worker needs to know about a stage, read with usd-core in the parent.

Blender's USD importer brings geometry, materials, the camera and the lights
through, but not the render resolution, the light radius of a ``treatAsPoint``
light, or (reliably) the textures' colour spaces; and it reads a file, so the
variant selection has to be in a file too.  This module reads those facts from
the composed stage (with the variant selected) and writes the small override
layer that the worker imports.  Pure reading: nothing here touches the stage's
files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ccnord_usd.usd.conventions import (UnsupportedColourSpace, check_colour_space, render_camera_path, render_resolution,
                                        stage_lens_mm_per_unit)
from render_backends.base import BackendError, StageInputError  # StageInputError: importable from here as before


@dataclass(frozen=True)
class CameraFacts:
    """A perspective camera; apertures and focal length in millimetres (read per ccnord_usd.usd.conventions)."""

    name: str
    focal_length: float
    horizontal_aperture: float
    vertical_aperture: float
    clipping_range: tuple[float, float]


@dataclass(frozen=True)
class LightFacts:
    """One UsdLux light as the worker needs it."""

    name: str
    kind: str
    treat_as_point: bool
    normalize: bool
    radius: float


@dataclass(frozen=True)
class StageFacts:
    """Everything about a stage (with a variant selected) that the worker is told."""

    default_prim: str
    up_axis: str
    meters_per_unit: float
    #: The image size every backend uses (:func:`ccnord_usd.usd.conventions.render_resolution`): the
    #: RenderSettings resolution, authored or UsdRender's fallback, or without RenderSettings the default.
    resolution: tuple[int, int] | None
    camera: CameraFacts
    lights: tuple[LightFacts, ...]
    #: Resolved texture file -> "sRGB" or "raw".
    textures: dict[str, str] = field(default_factory=dict)


_LINEAR_EXTENSIONS = (".exr", ".hdr", ".tif", ".tiff")


def _texture_colour_space(file_path: str, authored: str) -> str:
    """``sRGB`` or ``raw`` for a UsdUVTexture (``auto``: 8-bit formats are sRGB, float formats raw)."""
    if authored in ("sRGB", "raw"):
        return authored
    return "raw" if file_path.lower().endswith(_LINEAR_EXTENSIONS) else "sRGB"


def read_stage_facts(stage_path: Path, variant: str | None) -> StageFacts:
    """Open ``stage_path`` with ``variant`` selected and collect the worker's facts.

    Raises
    ------
    StageInputError
        One line naming the file: the stage cannot be opened, lacks the variant, has
        no usable camera, names a texture that does not resolve, or uses something
        the backend does not translate (aperture offsets, orthographic cameras).
    """
    from pxr import Usd, UsdGeom, UsdLux, UsdShade

    from render_backends.base import open_stage_with_variant

    if not Path(stage_path).is_file():
        raise StageInputError(f"{stage_path}: no such stage")
    try:
        stage = open_stage_with_variant(Path(stage_path), variant)
    except ValueError as exc:
        raise StageInputError(str(exc)) from None
    except Exception as exc:  # pxr's Tf errors: malformed layers
        raise StageInputError(f"{stage_path}: cannot open USD stage: {str(exc).splitlines()[0]}") from None

    default_prim = stage.GetDefaultPrim()
    if not default_prim:
        raise StageInputError(f"{stage_path}: stage has no defaultPrim")

    # Render settings (found as every reader finds them: ccnord_usd.usd.conventions): camera, then resolution.
    camera_path, _source = render_camera_path(stage)  # the rule every backend and `ccnord inspect` use
    cameras = [p for p in stage.Traverse() if p.IsA(UsdGeom.Camera)]
    if camera_path is None:
        raise StageInputError(f"{stage_path}: no Camera prim")
    camera_prim = stage.GetPrimAtPath(camera_path)
    if not camera_prim or not camera_prim.IsA(UsdGeom.Camera):
        raise StageInputError(f"{stage_path}: render-settings camera {camera_path} is not a Camera")
    cam = UsdGeom.Camera(camera_prim)
    if cam.GetProjectionAttr().Get() != UsdGeom.Tokens.perspective:
        raise StageInputError(f"{stage_path}: camera {camera_prim.GetPath()} is not perspective")
    if (cam.GetHorizontalApertureOffsetAttr().Get() or 0.0) != 0.0 or (cam.GetVerticalApertureOffsetAttr().Get() or 0.0) != 0.0:
        raise StageInputError(f"{stage_path}: camera {camera_prim.GetPath()} has aperture offsets (not supported by the Blender backend)")
    names = [p.GetName() for p in cameras]
    if names.count(camera_prim.GetName()) > 1:
        raise StageInputError(f"{stage_path}: several cameras are named {camera_prim.GetName()!r} (Blender objects need unique names)")
    clip = cam.GetClippingRangeAttr().Get()
    # Millimetres for Blender's lens and sensor (USD: tenths of a scene unit; generator 0.1.0 stages: mm).
    mm = stage_lens_mm_per_unit(stage)
    camera = CameraFacts(
        name=camera_prim.GetName(),
        focal_length=float(cam.GetFocalLengthAttr().Get()) * mm,
        horizontal_aperture=float(cam.GetHorizontalApertureAttr().Get()) * mm,
        vertical_aperture=float(cam.GetVerticalApertureAttr().Get()) * mm,
        clipping_range=(float(clip[0]), float(clip[1])),
    )
    if not (camera.focal_length > 0 and camera.horizontal_aperture > 0 and camera.vertical_aperture > 0):
        raise StageInputError(f"{stage_path}: camera {camera_prim.GetPath()} has non-positive focal length or aperture")
    # authored, else UsdRender's schema fallback, else (no RenderSettings) the 640-wide default (stages/README.md)
    resolution, _source = render_resolution(stage, camera.horizontal_aperture, camera.vertical_aperture)
    try:
        check_colour_space(stage, str(stage_path))
    except UnsupportedColourSpace as exc:
        raise StageInputError(str(exc)) from None

    # Lights.
    lights: list[LightFacts] = []
    for prim in stage.Traverse():
        if not prim.HasAPI(UsdLux.LightAPI):
            continue
        light = UsdLux.LightAPI(prim)
        treat = False
        radius = 0.0
        if prim.IsA(UsdLux.SphereLight):
            sphere = UsdLux.SphereLight(prim)
            treat = bool(sphere.GetTreatAsPointAttr().Get())
            radius = float(sphere.GetRadiusAttr().Get() or 0.0)
            if not radius >= 0.0:
                raise StageInputError(f"{stage_path}: light {prim.GetPath()} has radius {radius}")
        lights.append(
            LightFacts(
                name=prim.GetName(),
                kind=prim.GetTypeName(),
                treat_as_point=treat,
                normalize=bool(light.GetNormalizeAttr().Get()),
                radius=radius,
            )
        )
    light_names = [light.name for light in lights]
    if len(set(light_names)) != len(light_names):
        raise StageInputError(f"{stage_path}: lights need unique prim names for Blender ({', '.join(light_names)})")

    # Textures and the colour space each is to be decoded in.
    textures: dict[str, str] = {}
    for prim in stage.Traverse():
        if not prim.IsA(UsdShade.Shader):
            continue
        shader = UsdShade.Shader(prim)
        if shader.GetIdAttr().Get() != "UsdUVTexture":
            continue
        file_input = shader.GetInput("file")
        asset = file_input.Get() if file_input else None
        if asset is None or not asset.path:
            continue
        resolved = asset.resolvedPath
        if not resolved or not Path(resolved).is_file():
            raise StageInputError(f"{stage_path}: texture {asset.path!r} of {prim.GetPath()} does not resolve to a file")
        cs_input = shader.GetInput("sourceColorSpace")
        authored = (cs_input.Get() if cs_input else None) or "auto"
        space = _texture_colour_space(resolved, str(authored))
        key = str(Path(resolved).resolve())
        if textures.get(key, space) != space:
            raise StageInputError(f"{stage_path}: texture {asset.path!r} is read both as sRGB and as raw")
        textures[key] = space

    return StageFacts(
        default_prim=default_prim.GetName(),
        up_axis=str(UsdGeom.GetStageUpAxis(stage)),
        meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)),
        resolution=resolution,
        camera=camera,
        lights=tuple(lights),
        textures=textures,
    )


def write_override_layer(path: Path, stage_path: Path, facts: StageFacts, variant: str | None) -> None:
    """Write the layer the worker imports: it sublayers the stage and selects ``variant``.

    The layer repeats the stage's ``defaultPrim``, ``upAxis`` and ``metersPerUnit``
    (an importer reads them from the root layer) and authors the ``illuminant``
    variant selection on the default prim; a sublayer's own asset paths still
    resolve relative to that sublayer, so the stage's relative references work.

    Raises
    ------
    BackendError
        One line naming ``path`` when the layer cannot be written.
    """
    from pxr import Sdf

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(str(Path(stage_path).resolve()))
    layer.defaultPrim = facts.default_prim
    layer.pseudoRoot.SetInfo("upAxis", facts.up_axis)
    layer.pseudoRoot.SetInfo("metersPerUnit", facts.meters_per_unit)
    if variant is not None:
        spec = Sdf.PrimSpec(layer.pseudoRoot, facts.default_prim, Sdf.SpecifierOver)
        spec.variantSelections["illuminant"] = variant
    try:
        exported = layer.Export(str(path))
    except Exception as exc:  # pxr's Tf errors (an unwritable folder): one line naming the file
        raise BackendError(f"{path}: cannot write the override layer for {stage_path} ({_first_line(exc)})") from None
    if not exported:
        raise BackendError(f"{path}: cannot write the override layer for {stage_path}")


def _first_line(exc: Exception) -> str:
    """The first non-empty line of a (pxr, multi-line) error message, tabs stripped."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__
