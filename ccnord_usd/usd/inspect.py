"""Read a scene stage back into a plain summary (``ccnord inspect``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ccnord_usd.errors import InputError


def inspect_stage(stage_path: Path) -> dict[str, Any]:
    """Summary of a stage: setup, prims, cameras, lights, the illuminant variants with colours and noise.

    ``camera`` is the camera the backends render through (the RenderSettings ``camera`` target, else the
    first Camera prim: :func:`ccnord_usd.usd.conventions.render_camera_path`), with ``source`` saying
    which rule chose it (``"render settings"`` or ``"first camera"``); absent when the stage has none.
    ``cameras`` lists every Camera prim in traversal order (the same keys, without ``source``).

    Each variant is composed in turn (selection in the session layer, the file is
    never modified) and its light colours, illuminant metadata and noise read back.

    Every light of the stage (every prim with ``UsdLux.LightAPI``, in traversal order, the key
    light ``/Scene/Light`` first in generated stages) is listed under ``lights``, and each
    variant's colours and illuminant metadata per light under the variant's ``lights``. The
    single-light keys (``light``; a variant's ``color``, ``cct``, ...) stay, for the first light.
    """
    from pxr import Usd, UsdGeom, UsdLux

    import ccnord_usd  # noqa: F401
    from ccnord_usd.usd.conventions import colour_space_of, render_camera_path, render_resolution, stage_lens_mm_per_unit

    p = Path(stage_path)
    if not p.is_file():
        raise InputError(f"{p}: no such stage")
    stage = Usd.Stage.Open(str(p))
    if stage is None:
        raise InputError(f"{p}: not a readable USD stage")
    root = stage.GetDefaultPrim()
    if not root:
        raise InputError(f"{p}: stage has no defaultPrim")

    def _get(prim, name, default=None):
        a = prim.GetAttribute(name)
        v = a.Get() if a and a.HasValue() else default
        return v.item() if hasattr(v, "item") else v

    info: dict[str, Any] = {
        "stage": str(p),
        "defaultPrim": str(root.GetPath()),
        "upAxis": str(UsdGeom.GetStageUpAxis(stage)),
        "metersPerUnit": UsdGeom.GetStageMetersPerUnit(stage),
        "setup": _get(root, "ccnord:setup"),
        "datasetSeed": _get(root, "ccnord:datasetSeed"),
        "sceneIndex": _get(root, "ccnord:sceneIndex"),
        "generatorVersion": _get(root, "ccnord:generatorVersion"),
        "colorSpace": colour_space_of(root),
        "prims": [{"path": str(x.GetPath()), "type": str(x.GetTypeName())} for x in stage.Traverse()],
    }
    # Millimetres, read as the backends read them (ccnord_usd.usd.conventions): USD's tenths of a
    # scene unit, or millimetres in generator 0.1.0 stages; the authored values are kept beside them.
    mm = stage_lens_mm_per_unit(stage)

    def _camera_summary(prim) -> dict[str, Any]:
        cam = UsdGeom.Camera(prim)
        m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
        authored = {k: float(getattr(cam, f"Get{k[0].upper()}{k[1:]}Attr")().Get())
                    for k in ("focalLength", "horizontalAperture", "verticalAperture")}
        return {
            "path": str(prim.GetPath()),
            "position": list(m.ExtractTranslation()),
            "focalLength": round(authored["focalLength"] * mm, 4),
            "horizontalAperture": round(authored["horizontalAperture"] * mm, 4),
            "verticalAperture": round(authored["verticalAperture"] * mm, 4),
            "lensUnit": "mm",
            "authoredLens": authored,
            "mmPerLensUnit": mm,
        }

    # Every camera, and the one the backends render through (ccnord_usd.usd.conventions.render_camera_path).
    info["cameras"] = [_camera_summary(x) for x in stage.Traverse() if x.IsA(UsdGeom.Camera)]
    cam_path, cam_source = render_camera_path(stage)
    if cam_path is not None:
        cam_prim = stage.GetPrimAtPath(cam_path)
        if not cam_prim or not cam_prim.IsA(UsdGeom.Camera):
            raise InputError(f"{p}: the RenderSettings camera {cam_path} is not a Camera prim")
        info["camera"] = {**_camera_summary(cam_prim), "source": cam_source}
    # The size the backends render (ccnord_usd.usd.conventions.render_resolution) and where it comes from:
    # "authored", "schema fallback" (RenderSettings without a resolution: UsdRender's) or "default" (none).
    aperture = (info["camera"]["horizontalAperture"], info["camera"]["verticalAperture"]) if "camera" in info else (0.0, 0.0)
    (width, height), info["resolutionSource"] = render_resolution(stage, *aperture)
    info["resolution"] = [width, height]
    lights = [x for x in stage.Traverse() if x.HasAPI(UsdLux.LightAPI)]
    def _light_summary(light) -> dict[str, Any]:
        m = UsdGeom.Xformable(light).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
        return {
            "path": str(light.GetPath()),
            "type": str(light.GetTypeName()),
            "position": list(m.ExtractTranslation()),
            "intensity": _get(light, "inputs:intensity"),
            "exposure": _get(light, "inputs:exposure", 0.0),
            "radius": _get(light, "inputs:radius"),
            "treatAsPoint": _get(light, "treatAsPoint"),
        }

    def _light_colour(light) -> dict[str, Any]:
        colour = light.GetAttribute("inputs:color").Get()
        entry: dict[str, Any] = {"path": str(light.GetPath()),
                                 "color": [float(c) for c in colour] if colour is not None else None}
        for key in ("family", "cluster", "cct", "duv", "source"):
            entry[key] = _get(light, f"ccnord:illuminant:{key}")
        for key in ("xy", "uv"):
            v = _get(light, f"ccnord:illuminant:{key}")
            entry[key] = [float(c) for c in v] if v is not None else None
        return entry

    if lights:
        info["lights"] = [_light_summary(light) for light in lights]
        info["light"] = info["lights"][0]
    variants = []
    vsets = root.GetVariantSets()
    if vsets.HasVariantSet("illuminant"):
        vset = vsets.GetVariantSet("illuminant")
        info["variantSets"] = list(vsets.GetNames())
        info["defaultVariant"] = vset.GetVariantSelection()
        with Usd.EditContext(stage, stage.GetSessionLayer()):
            for name in vset.GetVariantNames():
                vset.SetVariantSelection(name)
                entry: dict[str, Any] = {"name": name}
                if lights:
                    per_light = [_light_colour(stage.GetPrimAtPath(x.GetPath())) for x in lights]
                    entry.update({k: v for k, v in per_light[0].items() if k != "path"})
                    entry["lights"] = per_light
                r = stage.GetPrimAtPath(root.GetPath())
                entry["noise"] = ({"variance": _get(r, "ccnord:noise:variance"), "seed": _get(r, "ccnord:noise:seed")}
                                  if "CCNordNoiseAPI" in r.GetAppliedSchemas() else None)
                variants.append(entry)
            stage.GetSessionLayer().Clear()
    info["variants"] = variants
    return info
