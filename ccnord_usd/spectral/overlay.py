"""A spectral overlay of a stage: one layer that gives every illuminant variant's light an SPD.

``write_spectral_overlay(STAGE, OUT)`` writes ``OUT.usda``: a layer whose only sublayer is ``STAGE`` (a relative
path, so the pair moves together) and which, inside each variant of the default prim's ``illuminant`` set,
adds to the scene light ``ccnord:spectral:wavelengths`` and ``ccnord:spectral:spd`` (docs/spectral.md,
"Spectral attributes") plus ``string ccnord:spectral:source`` (how the SPD was made).  The SPD of a variant is
:func:`ccnord_usd.spectral.lights.spd_for_rgb` of its light colour: D65 for the canonical white, the smooth
non-negative fit otherwise (colour error below 0.004 degrees for the catalogue's lights).

One concern per layer, as the stages' variants: the stage file is not modified; RGB backends render the
overlay exactly as the stage (they ignore the attributes); ``mitsuba-spectral`` renders the lights' SPDs.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ccnord_usd.errors import InputError
from ccnord_usd.spectral.grid import WAVELENGTHS_NM

__all__ = ["write_spectral_overlay"]


def write_spectral_overlay(stage_path: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> dict[str, str]:
    """Write the spectral overlay of ``stage_path`` to ``out_path`` (``.usda``, atomically).

    Returns
    -------
    dict
        Variant name -> SPD source (``canonical:D65``, ``fit:cluster_03``, ...).

    Raises
    ------
    InputError
        Naming the file: the stage cannot be opened, has no default prim, no ``illuminant`` variant set, or
        a variant's light colour is unusable; ``out_path`` does not end in ``.usda``.
    """
    from pxr import Sdf, Vt

    from ccnord_usd.atomic import atomic_write_text
    from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs, stage_variant_names
    from ccnord_usd.spectral.lights import spd_for_rgb
    from render_backends.usd_scene import read_scene

    stage_path, out = Path(stage_path), Path(out_path)
    if out.suffix != ".usda":
        raise InputError(f"{out}: the overlay must be a .usda file")
    where = str(stage_path)
    stage = open_stage_for_reading(stage_path)
    root = stage.GetDefaultPrim()
    if not root:
        raise InputError(f"{where}: no defaultPrim")
    names = stage_variant_names(stage, where)
    if not names:
        raise InputError(f"{where}: no illuminant variant set")
    specs = read_variant_specs(stage, names, where)
    try:
        light_path = Sdf.Path(read_scene(stage_path, names[0]).light.path)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    relative = light_path.MakeRelativePath(root.GetPath())
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(os.path.relpath(stage_path.resolve(), out.resolve().parent))
    src = stage.GetRootLayer()
    layer.defaultPrim = root.GetName()
    for key in ("metersPerUnit", "upAxis", "renderSettingsPrimPath"):
        if src.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, src.pseudoRoot.GetInfo(key))
    layer.documentation = f"Spectral overlay of {stage_path.name}: an SPD for each illuminant variant's light (ccnord_usd.spectral.overlay)"
    over_root = Sdf.CreatePrimInLayer(layer, root.GetPath())
    over_root.specifier = Sdf.SpecifierOver
    vset = Sdf.VariantSetSpec(over_root, "illuminant")
    wl = Vt.FloatArray([float(w) for w in WAVELENGTHS_NM])
    sources: dict[str, str] = {}
    for spec in specs:
        try:
            spd = spd_for_rgb(np.asarray(spec.rgb, dtype=np.float64), spec.name)
        except ValueError as exc:
            raise InputError(f"{where}: variant {spec.name}: {exc}") from exc
        parent = Sdf.VariantSpec(vset, spec.name).primSpec
        for element in str(relative).split("/"):
            child = parent.nameChildren.get(element)
            parent = child if child is not None else Sdf.PrimSpec(parent, element, Sdf.SpecifierOver)
        for name, value in (("ccnord:spectral:wavelengths", wl), ("ccnord:spectral:spd", Vt.FloatArray([float(v) for v in spd.values]))):
            attr = Sdf.AttributeSpec(parent, name, Sdf.ValueTypeNames.FloatArray, Sdf.VariabilityVarying, True)
            attr.default = value
        Sdf.AttributeSpec(parent, "ccnord:spectral:source", Sdf.ValueTypeNames.String, Sdf.VariabilityUniform, True).default = spd.name
        sources[spec.name] = spd.name
    atomic_write_text(out, layer.ExportToString())
    return sources
