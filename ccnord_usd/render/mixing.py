"""Several lights (issue 14): per-light white renders, exact mixing and the per-pixel ground truth.

Light transport is linear in each light's emission, so the image of a scene with lights
``k = 0 .. K-1`` of colours ``L_k`` is

    image = sum_k render_k * L_k          (per channel; plus the variant's noise)

with ``render_k`` the image of light ``k`` alone in white (its intensity, radius and position as
the stage says, every other light off).  The per-light renders are made backend-agnostically: a
small *solo layer* (:func:`write_solo_layer`) sublayers the stage and overrides, locally (local
opinions beat the ``illuminant`` variant's), ``inputs:color = (1, 1, 1)`` on light ``k`` and
``inputs:intensity = 0`` on the others; any backend renders it like any stage.  A rendered
multi-light scene stores ``canonical_light0.exr``, ``canonical_light1.exr``, ... beside its
``canonical.exr`` (:func:`light_render_name`), and every variant is derived by :func:`mix_lights`
(:func:`derive_mixed` with noise).

Ground truth per pixel (:func:`illuminant_map`): ``map(x) = sum_k w_k(x) L_k`` with
``w_k(x) = Y_k(x) / sum_j Y_j(x)``, ``Y_k`` the Rec.709 luminance of ``render_k`` (for a Lambertian
surface and direct light ``render_k = rho * S_k`` per pixel, so ``w_k = S_k / sum_j S_j`` is the
light's share of the shading whatever channel weights are used).  Pixels that no light reaches
(``sum_j Y_j = 0``: background, full shadow) get equal shares ``1 / K``: the map stays finite
there, and the per-pixel metrics leave them out (:mod:`ccnord_usd.constancy.pixelwise`).  With one
light the map is the constant ``L_0``.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

__all__ = [
    "LIGHT_RENDER_PREFIX",
    "REC709_LUMINANCE",
    "light_render_name",
    "scene_light_paths",
    "write_solo_layer",
    "mix_lights",
    "derive_mixed",
    "mixing_probe",
    "light_shares",
    "illuminant_map",
]

#: Per-light renders of a scene are ``<prefix><k>.exr`` in the scene's render folder.
LIGHT_RENDER_PREFIX = "canonical_light"

#: Rec.709 luminance weights (float32) used for the shares.
REC709_LUMINANCE = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


def light_render_name(k: int) -> str:
    """Variant-like name of light ``k``'s white render: ``canonical_light<k>`` (file ``<name>.exr``)."""
    return f"{LIGHT_RENDER_PREFIX}{int(k)}"


def scene_light_paths(stage) -> tuple[str, ...]:
    """Prim paths of every UsdLux SphereLight of a composed stage, ``<defaultPrim>/Light`` first.

    The same order as :attr:`render_backends.usd_scene.SceneData.lights` (the key light, then the
    others in namespace order).
    """
    from pxr import UsdLux

    paths = [str(p.GetPath()) for p in stage.Traverse() if p.IsA(UsdLux.SphereLight)]
    default = stage.GetDefaultPrim()
    key = str(default.GetPath().AppendChild("Light")) if default else ""
    paths.sort(key=lambda p: 0 if p == key else 1)
    return tuple(paths)


def write_solo_layer(stage_path: str | Path, light_paths: tuple[str, ...], k: int, out_path: str | Path) -> Path:
    """Write a layer that shows the stage with light ``k`` alone, in white.

    Parameters
    ----------
    stage_path
        The scene stage (its root layer is sublayered by absolute path).
    light_paths
        Every light's prim path (:func:`scene_light_paths`).
    k
        Index of the light to keep.
    out_path
        Where to write the ``.usda`` layer (a temporary folder: it names ``stage_path`` absolutely).

    Returns
    -------
    Path
        ``out_path``.  The layer copies the root layer's ``defaultPrim``, ``upAxis``,
        ``metersPerUnit`` and ``renderSettingsPrimPath`` (stage metadata is read from the root layer
        only) and holds local ``over``s: ``inputs:color = (1, 1, 1)`` on light ``k``,
        ``inputs:intensity = 0`` on the others.  The ``illuminant`` variant selection is left to the
        caller (it no longer changes any light).
    """
    from pxr import Gf, Sdf

    src = Sdf.Layer.FindOrOpen(str(Path(stage_path).resolve()))
    if src is None:
        raise ValueError(f"{stage_path}: cannot open the stage's root layer")
    if not 0 <= k < len(light_paths):
        raise ValueError(f"{stage_path}: light index {k} outside 0..{len(light_paths) - 1}")
    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.comment = f"light {k} of {stage_path} alone, in white (ccnord_usd.render.mixing)"
    root = layer.pseudoRoot
    for key in ("upAxis", "metersPerUnit", "renderSettingsPrimPath"):
        if src.pseudoRoot.HasInfo(key):
            root.SetInfo(key, src.pseudoRoot.GetInfo(key))
    if src.defaultPrim:
        layer.defaultPrim = src.defaultPrim
    layer.subLayerPaths.append(str(Path(stage_path).resolve()))
    for j, path in enumerate(light_paths):
        spec = Sdf.CreatePrimInLayer(layer, Sdf.Path(path))
        spec.specifier = Sdf.SpecifierOver
        for parent in Sdf.Path(path).GetPrefixes()[:-1]:
            layer.GetPrimAtPath(parent).specifier = Sdf.SpecifierOver
        if j == k:
            attr = Sdf.AttributeSpec(spec, "inputs:color", Sdf.ValueTypeNames.Color3f)
            attr.default = Gf.Vec3f(1.0, 1.0, 1.0)
        else:
            attr = Sdf.AttributeSpec(spec, "inputs:intensity", Sdf.ValueTypeNames.Float)
            attr.default = 0.0
    out = Path(out_path)
    if not layer.Export(str(out)):
        raise OSError(f"{out}: USD could not write the solo layer")
    return out


def mix_lights(renders, colours) -> np.ndarray:
    """``sum_k renders[k] * float32(colours[k])``: the image under the lights' colours.

    Parameters
    ----------
    renders
        K arrays (H, W, 3): each light alone in white.
    colours
        K linear RGB colours (float32 values as authored, held as floats).

    Returns
    -------
    numpy.ndarray
        New C-contiguous float32 (H, W, 3), summed in float32 in the lights' order (the order of
        the VTK backend's own sum).  Black stays black; values above 1, NaN and Inf propagate.
    """
    renders = [np.asarray(r, dtype=np.float32) for r in renders]
    if len(renders) != len(colours) or not renders:
        raise ValueError(f"need one colour per render, got {len(renders)} renders and {len(colours)} colours")
    out = np.zeros(renders[0].shape, dtype=np.float32)
    for r, c in zip(renders, colours):
        if r.shape != out.shape or r.ndim != 3 or r.shape[2] != 3:
            raise ValueError(f"renders must all be (H, W, 3) of one shape, got {r.shape} and {out.shape}")
        out += r * np.asarray(c, dtype=np.float32)
    return out


def derive_mixed(renders, colours, noise_variance: float | None = None, noise_seed: int | None = None) -> np.ndarray:
    """A variant's image of a multi-light scene: :func:`mix_lights`, then the variant's noise.

    The one code path of every derived multi-light image (the pipeline's ``canonical.exr`` and
    ``--materialize`` files, the dataset reader, ``ccnord verify``'s probe).  ``noise_variance``
    None or 0 gives the clean image; noise as :func:`ccnord_usd.render.noise.add_noise`.
    """
    from ccnord_usd.render.noise import add_noise

    img = mix_lights(renders, colours)
    if noise_variance is not None and noise_variance > 0.0:
        img = add_noise(img, float(noise_variance), int(noise_seed if noise_seed is not None else 0))
    return np.ascontiguousarray(img, dtype=np.float32)


def mixing_probe(colours, noise_variance: float | None = None, noise_seed: int | None = None) -> str:
    """SHA-256 (hex) of :func:`derive_mixed` on fixed small probe renders (one per light).

    Light ``k``'s probe is :data:`ccnord_usd.render.relight.PROBE_SHAPE` with values
    ``(i + 7 k) / 120``; a changed colour of any light, noise variance or seed changes the digest
    (recorded at render time, recomputed by ``ccnord verify``).
    """
    from ccnord_usd.render.relight import PROBE_SHAPE

    n = int(np.prod(PROBE_SHAPE))
    probes = [((np.arange(n, dtype=np.float32) + np.float32(7 * k)) / np.float32(120.0)).reshape(PROBE_SHAPE)
              for k in range(len(colours))]
    return hashlib.sha256(derive_mixed(probes, colours, noise_variance, noise_seed).tobytes()).hexdigest()


def light_shares(renders) -> tuple[np.ndarray, np.ndarray]:
    """Each light's share ``w_k`` of every pixel's white-light luminance, and the lit mask.

    Parameters
    ----------
    renders
        K arrays (H, W, 3), each light alone in white.

    Returns
    -------
    shares, lit
        ``(K, H, W)`` float32 shares summing to 1 per pixel (equal shares ``1/K`` where no light
        reaches the pixel), and ``(H, W)`` bool: some light reaches it (total luminance > 0).
        Negative, NaN or infinite luminance counts as 0 (such a pixel is unlit for every light).
    """
    ys = []
    for r in renders:
        y = np.asarray(r, dtype=np.float32) @ REC709_LUMINANCE
        ys.append(np.where(np.isfinite(y) & (y > 0.0), y, np.float32(0.0)))
    y = np.stack(ys).astype(np.float32)
    total = y.sum(axis=0)
    lit = total > 0.0
    k = y.shape[0]
    shares = np.full(y.shape, np.float32(1.0 / k), dtype=np.float32)
    np.divide(y, total[None], out=shares, where=lit[None])
    return shares, lit


def illuminant_map(shares: np.ndarray, colours) -> np.ndarray:
    """``sum_k shares[k] * L_k``: the per-pixel ground-truth illuminant, float32 (H, W, 3).

    ``shares`` from :func:`light_shares` (K, H, W); ``colours`` K linear RGB colours.  With K = 1
    (shares all 1) it is the constant ``L_0``.  Computed per channel on whole planes, written into the
    interleaved output (float32, the lights summed in their order: elementwise IEEE operations, so
    the same bits on every machine); inner loops over three channels are what made a naive
    broadcast four times slower.
    """
    c = np.asarray(colours, dtype=np.float32).reshape(-1, 3)
    s = np.asarray(shares, dtype=np.float32)
    if s.ndim != 3 or s.shape[0] != c.shape[0]:
        raise ValueError(f"shares of shape {s.shape} for {c.shape[0]} colours (need (K, H, W))")
    k, h, w = s.shape
    flat = s.reshape(k, h * w)
    out = np.empty((h * w, 3), dtype=np.float32)
    tmp = np.empty(h * w, dtype=np.float32) if k > 1 else None
    for ch in range(3):
        col = out[:, ch]
        np.multiply(flat[0], c[0, ch], out=col)
        for j in range(1, k):
            np.multiply(flat[j], c[j, ch], out=tmp)
            np.add(col, tmp, out=col)
    return out.reshape(h, w, 3)


def read_light_colours(stage, where: str = "") -> tuple[tuple[float, float, float], ...]:
    """Every SphereLight's ``inputs:color`` in the composed ``stage``, key light first; ``()`` for one light.

    A single-light stage gives ``()`` (its colour is :func:`ccnord_usd.render.relight.read_light_color`'s),
    so single-light jobs and records keep their form.

    Raises
    ------
    InputError
        When a channel is negative, NaN or infinite (the message names ``where`` and the light).
    """
    import math

    from pxr import UsdLux

    from ccnord_usd.errors import InputError

    paths = scene_light_paths(stage)
    if len(paths) <= 1:
        return ()
    out = []
    for path in paths:
        value = UsdLux.LightAPI(stage.GetPrimAtPath(path)).GetColorAttr().Get()
        rgb = (1.0, 1.0, 1.0) if value is None else tuple(float(c) for c in value)
        if len(rgb) != 3 or not all(math.isfinite(c) and c >= 0.0 for c in rgb):
            raise InputError(f"{where}: {path}.inputs:color = {rgb} (must be three finite values >= 0)")
        out.append(rgb)
    return tuple(out)
