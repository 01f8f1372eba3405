"""A spectral overlay of a stage: one layer that gives every illuminant variant's light an SPD.

``write_spectral_overlay(STAGE, OUT)`` writes ``OUT.usda``: a layer whose only sublayer is ``STAGE`` (a relative
path, so the pair moves together) and which, inside each variant of the default prim's ``illuminant`` set,
adds to the scene light ``ccnord:spectral:wavelengths`` and ``ccnord:spectral:spd`` (docs/spectral.md,
"Spectral attributes") plus ``string ccnord:spectral:source`` (how the SPD was made).  The SPD of a variant is
:func:`ccnord_usd.spectral.lights.spd_for_rgb` of its light colour: D65 for the canonical white, the smooth
non-negative fit otherwise (colour error below 0.004 degrees for the catalogue's lights).

The overlay's ``illuminant`` variants are the stage's **spectral illuminant variant set** (issue 15 item 1):
one variant per illuminant, each giving the light its SPD; the light carries ``CCNordSpectralLightAPI``
(schemas/schema.usda), the schema that declares those attributes.

Surfaces (the schema ``CCNordSpectralSurfaceAPI``): every material bound to a rendered mesh gets spectra.

- A **textured** material: its texture, decoded to linear exactly as the backends decode it
  (:func:`render_backends.usd_scene.read_scene`, which uses ``load_texture_pixels`` / ``srgb_to_linear`` and
  applies the UsdUVTexture's ``scale`` and ``bias``), is decomposed texel by texel into palette entries and
  weights (:func:`ccnord_usd.spectral.decompose.decompose_albedo`) and written beside the overlay as
  ``<overlay stem>_textures/<texture stem>.palette.npz`` (:func:`write_palette_texture`; read it with
  :func:`read_palette_texture`).  The texture's ``UsdUVTexture`` shader prim gets the API,
  ``asset ccnord:spectral:paletteTexture`` (relative to the overlay, so the folder moves as a whole) and
  ``string ccnord:spectral:paletteSha256`` (the reflectance palette the indices name).
- A **constant-colour** material: the Material prim gets the API, ``ccnord:spectral:wavelengths`` and
  ``ccnord:spectral:reflectance``, the mixed spectrum ``sum_k w_k R_k`` of its colour's decomposition (what
  ``mitsuba-spectral`` renders).

One concern per layer, as the stages' variants: the stage file is not modified; RGB backends render the
overlay exactly as the stage (they ignore the attributes); ``mitsuba-spectral`` renders the lights' SPDs and
the constant materials' reflectances.
"""

from __future__ import annotations

import hashlib
import io
import os
import zipfile
from pathlib import Path

import numpy as np

from ccnord_usd.errors import InputError
from ccnord_usd.spectral.grid import WAVELENGTHS_NM
from ccnord_usd.usd_schemas import SPECTRAL_LIGHT_API, SPECTRAL_SURFACE_API

__all__ = ["PALETTE_TEXTURE_SUFFIX", "LIGHT_API", "SURFACE_API", "write_spectral_overlay", "write_palette_texture",
           "palette_texture_bytes", "read_palette_texture"]

#: File name ending of a texture's palette decomposition.
PALETTE_TEXTURE_SUFFIX = ".palette.npz"
#: The applied API schemas (schemas/schema.usda) the overlay authors.
LIGHT_API = SPECTRAL_LIGHT_API
SURFACE_API = SPECTRAL_SURFACE_API
#: How the surfaces' spectra are made (``ccnord:spectral:source``).
SURFACE_SOURCE = "palette-decomposition"
#: Largest per-texel weight sum a palette texture may hold (the float32 rounding of weights summing to <= 1).
WEIGHT_SUM_TOLERANCE = 1e-6
#: The zip entries' timestamp (the earliest a zip can hold): the bytes do not depend on the clock.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def palette_texture_bytes(indices: np.ndarray, weights: np.ndarray, palette_sha256: str) -> bytes:
    """The bytes of a palette texture (``.palette.npz``), the same for the same input on every run.

    A zip (``np.load`` reads it) of three ``.npy`` members: ``indices`` uint16 ``(h, w, K)``, ``weights``
    float32 ``(h, w, K)`` and ``palette_sha256`` (a 0-d unicode array).  ``np.savez`` stamps the members with
    the current time; here every member has the fixed date 1980-01-01 and deflate level 6 (so two runs give
    identical bytes).

    Raises
    ------
    ValueError
        For indices outside uint16, shapes that are not equal ``(h, w, K)`` with ``1 <= K <= 4``, or weights
        that are not finite.
    """
    idx = np.asarray(indices)
    wts = np.asarray(weights)
    if idx.ndim != 3 or idx.shape != wts.shape or not 1 <= idx.shape[2] <= 4:
        raise ValueError(f"indices and weights must both be (h, w, K) with K <= 4, got {idx.shape} and {wts.shape}")
    if idx.size and (idx.min() < 0 or idx.max() > np.iinfo(np.uint16).max):
        raise ValueError("palette indices must fit uint16")
    if not np.all(np.isfinite(wts)):
        raise ValueError("weights must be finite")
    members = {"indices": np.ascontiguousarray(idx, dtype=np.uint16),
               "weights": np.ascontiguousarray(wts, dtype=np.float32),
               "palette_sha256": np.array(str(palette_sha256))}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for name, arr in members.items():
            member = io.BytesIO()
            np.lib.format.write_array(member, arr, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue(), compresslevel=6)
    return buf.getvalue()


def write_palette_texture(path: str | os.PathLike[str], indices: np.ndarray, weights: np.ndarray,
                          palette_sha256: str) -> str:
    """Write :func:`palette_texture_bytes` to ``path`` atomically; returns the file's sha256 (hex)."""
    from ccnord_usd.atomic import atomic_write_bytes

    data = palette_texture_bytes(indices, weights, palette_sha256)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(path, data)
    return hashlib.sha256(data).hexdigest()


def read_palette_texture(path: str | os.PathLike[str], palette_sha256: str | None = None,
                         palette_size: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Read and check a palette texture (``.palette.npz``, :func:`palette_texture_bytes`).

    Parameters
    ----------
    path
        The file.
    palette_sha256
        The sha256 of the palette the caller's spectra belong to (default: the committed reflectance
        palette's, :func:`ccnord_usd.spectral.reflectances.palette_sha256`).
    palette_size
        Number of palette entries (default: the committed palette's).

    Returns
    -------
    (indices, weights)
        ``(h, w, K)`` uint16 palette indices and ``(h, w, K)`` float32 weights (unitless): texel ``(i, j)``
        (row 0 = top of the texture) has the reflectance ``sum_k weights[i, j, k] R_indices[i, j, k](lambda)``.

    Raises
    ------
    InputError
        One line naming the file: unreadable or not a palette texture, a member missing, wrong dtype or shape
        (not ``(h, w, K)`` uint16 / float32 with ``1 <= K <= 4``), an index outside the palette, a weight that is
        negative, not finite, or weights summing above ``1 + WEIGHT_SUM_TOLERANCE``, or a palette sha256 other
        than the expected one (the indices would name other spectra).
    """
    from ccnord_usd.errors import InputError

    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            names = set(z.files)
            missing = sorted({"indices", "weights", "palette_sha256"} - names)
            if missing:
                raise InputError(f"{p}: not a palette texture (no {', '.join(missing)})")
            idx, wts, sha = z["indices"], z["weights"], z["palette_sha256"]
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 - any unreadable file is reported the same way
        raise InputError(f"{p}: cannot read palette texture ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from exc
    if idx.dtype != np.uint16 or wts.dtype != np.float32:
        raise InputError(f"{p}: indices must be uint16 and weights float32, got {idx.dtype} and {wts.dtype}")
    if idx.ndim != 3 or idx.shape != wts.shape or not 1 <= idx.shape[2] <= 4:
        raise InputError(f"{p}: indices and weights must both be (h, w, K) with 1 <= K <= 4, got {idx.shape} and {wts.shape}")
    if sha.dtype.kind != "U" or sha.ndim != 0:
        raise InputError(f"{p}: palette_sha256 must be a string")
    if palette_sha256 is None or palette_size is None:
        from ccnord_usd.scene.reflectances import load_palette
        from ccnord_usd.spectral.reflectances import palette_sha256 as committed_sha

        palette_sha256 = committed_sha() if palette_sha256 is None else palette_sha256
        palette_size = len(load_palette().names) if palette_size is None else palette_size
    if str(sha) != palette_sha256:
        raise InputError(f"{p}: made for palette sha256 {str(sha)[:12]}..., the spectra belong to {palette_sha256[:12]}...")
    if idx.size and int(idx.max()) >= palette_size:
        raise InputError(f"{p}: palette index {int(idx.max())} outside the palette's {palette_size} entries")
    if not np.all(np.isfinite(wts)) or (wts.size and float(wts.min()) < 0.0):
        raise InputError(f"{p}: weights must be finite and >= 0")
    if wts.size and float(wts.sum(axis=2, dtype=np.float64).max()) > 1.0 + WEIGHT_SUM_TOLERANCE:
        raise InputError(f"{p}: weights of a texel sum above 1")
    return idx, wts


def _apply_api(spec, api: str) -> None:
    """Prepend ``api`` to the prim spec's ``apiSchemas`` list op."""
    from pxr import Sdf

    spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=[api]))


def _texture_shader_path(stage, material_path: str) -> str | None:
    """Path of the UsdUVTexture shader feeding ``diffuseColor`` of a material's surface, or None."""
    from pxr import UsdShade

    material = UsdShade.Material(stage.GetPrimAtPath(material_path))
    if not material:
        return None
    surface = material.ComputeSurfaceSource()[0]
    if not surface:
        return None
    inp = surface.GetInput("diffuseColor")
    if not inp:
        return None
    sources = inp.GetConnectedSources()[0]
    if not sources:
        return None
    return str(sources[0].source.GetPrim().GetPath())


def _add_surfaces(layer, stage, scene, out: Path) -> None:
    """Author the surfaces' spectra (module docstring) into ``layer``; palette textures beside ``out``."""
    from pxr import Sdf, Vt

    from ccnord_usd.spectral.decompose import decompose_albedo
    from ccnord_usd.spectral.reflectances import load_palette_spectra, palette_sha256

    spectra = load_palette_spectra()
    sha = palette_sha256()
    wl = Vt.FloatArray([float(w) for w in WAVELENGTHS_NM])
    folder_name = f"{out.stem}_textures"
    materials = {}
    for mesh in scene.meshes:
        if mesh.material.path:
            materials.setdefault(mesh.material.path, mesh.material)
    written: dict[bytes, str] = {}  # pixels' digest -> relative asset path (one decomposition per texture)
    used_names: set[str] = set()
    for mpath in sorted(materials):
        material = materials[mpath]
        if material.texture is None:
            dec = decompose_albedo(np.asarray([material.diffuse_color], dtype=np.float64), spectra.rgb)
            reflectance = np.einsum("k,kl->l", dec.weights[0], spectra.spectra[dec.indices[0]])
            spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(mpath))
            _apply_api(spec, SURFACE_API)
            Sdf.AttributeSpec(spec, "ccnord:spectral:wavelengths", Sdf.ValueTypeNames.FloatArray).default = wl
            Sdf.AttributeSpec(spec, "ccnord:spectral:reflectance", Sdf.ValueTypeNames.FloatArray).default = \
                Vt.FloatArray([float(min(max(v, 0.0), 1.0)) for v in reflectance])
            Sdf.AttributeSpec(spec, "ccnord:spectral:source", Sdf.ValueTypeNames.String, Sdf.VariabilityUniform).default = SURFACE_SOURCE
            continue
        shader_path = _texture_shader_path(stage, mpath)
        if shader_path is None:  # read_scene found the texture, so this does not happen for a readable stage
            continue
        pixels = np.ascontiguousarray(material.texture.pixels)
        digest = hashlib.sha256(pixels.tobytes() + str(pixels.shape).encode()).digest()
        if digest not in written:
            stem = Path(material.texture.file).stem
            name, n = stem, 1
            while name in used_names:
                n += 1
                name = f"{stem}_{n}"
            used_names.add(name)
            dec = decompose_albedo(pixels, spectra.rgb)
            write_palette_texture(out.parent / folder_name / f"{name}{PALETTE_TEXTURE_SUFFIX}", dec.indices, dec.weights, sha)
            written[digest] = f"./{folder_name}/{name}{PALETTE_TEXTURE_SUFFIX}"
        spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(shader_path))
        _apply_api(spec, SURFACE_API)
        Sdf.AttributeSpec(spec, "ccnord:spectral:paletteTexture", Sdf.ValueTypeNames.Asset, Sdf.VariabilityUniform).default = \
            Sdf.AssetPath(written[digest])
        Sdf.AttributeSpec(spec, "ccnord:spectral:paletteSha256", Sdf.ValueTypeNames.String, Sdf.VariabilityUniform).default = sha
        Sdf.AttributeSpec(spec, "ccnord:spectral:source", Sdf.ValueTypeNames.String, Sdf.VariabilityUniform).default = SURFACE_SOURCE


def write_spectral_overlay(stage_path: str | os.PathLike[str], out_path: str | os.PathLike[str]) -> dict[str, str]:
    """Write the spectral overlay of ``stage_path`` to ``out_path`` (``.usda``, atomically).

    Besides the layer, one palette texture per texture file a bound material uses is written (atomically)
    into ``<out stem>_textures/`` beside it (module docstring).  Deterministic: the same stage gives the same
    bytes, layer and palette textures.

    Returns
    -------
    dict
        Variant name -> SPD source (``canonical:D65``, ``fit:cluster_03``, ...).

    Raises
    ------
    InputError
        Naming the file: the stage cannot be opened, has no default prim, no ``illuminant`` variant set, or
        a variant's light colour is unusable, a texture holds NaN or infinite texels; ``out_path`` does not end
        in ``.usda``.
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
        scene = read_scene(stage_path, names[0])
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    light_path = Sdf.Path(scene.light.path)
    relative = light_path.MakeRelativePath(root.GetPath())
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(os.path.relpath(stage_path.resolve(), out.resolve().parent))
    src = stage.GetRootLayer()
    layer.defaultPrim = root.GetName()
    for key in ("metersPerUnit", "upAxis", "renderSettingsPrimPath"):
        if src.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, src.pseudoRoot.GetInfo(key))
    layer.documentation = (f"Spectral overlay of {stage_path.name}: an SPD for each illuminant variant's light, "
                           "palette spectra for the surfaces (ccnord_usd.spectral.overlay)")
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
            attr = Sdf.AttributeSpec(parent, name, Sdf.ValueTypeNames.FloatArray, Sdf.VariabilityVarying)
            attr.default = value
        Sdf.AttributeSpec(parent, "ccnord:spectral:source", Sdf.ValueTypeNames.String, Sdf.VariabilityUniform).default = spd.name
        sources[spec.name] = spd.name
    _apply_api(Sdf.CreatePrimInLayer(layer, light_path), LIGHT_API)
    try:
        _add_surfaces(layer, stage, scene, out)
    except ValueError as exc:
        raise InputError(f"{where}: {exc}") from exc
    atomic_write_text(out, layer.ExportToString())
    return sources
