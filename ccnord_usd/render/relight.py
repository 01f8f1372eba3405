"""Relighting: the image under light colour L from the canonical image, per channel.

With one light, no emission other than it, RGB rendering and a renderer linear in the light's
emission (VTK with the project's settings, Cycles with fixed seed), the image under light
colour L is the image under the canonical colour L_c scaled per channel:

    image_L = image_Lc * (L / L_c)          (L_c = (1, 1, 1) in generated stages)

Shadows, falloff and textures do not depend on the colour, so nothing else changes.  The ratio
is formed in float64 and cast to float32, and the product is float32, so relighting a canonical
image with L_c = 1 is exactly ``canonical * float32(L)``.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.errors import InputError

#: Attribute of the scene light that carries the colour.
COLOR_ATTR = "inputs:color"


def find_light(stage, where: str = ""):
    """The scene light prim: ``<defaultPrim>/Light`` (the stage contract), else the only UsdLux light.

    Raises
    ------
    InputError
        When there is no light, or several and none at ``<defaultPrim>/Light``.
    """
    from pxr import UsdLux

    prim = stage.GetDefaultPrim()
    if prim:
        light = stage.GetPrimAtPath(prim.GetPath().AppendChild("Light"))
        if light and light.HasAPI(UsdLux.LightAPI):
            return light
    lights = [p for p in stage.Traverse() if p.HasAPI(UsdLux.LightAPI)]
    if len(lights) != 1:
        raise InputError(f"{where}: expected one UsdLux light (at /<defaultPrim>/Light), found {len(lights)}")
    return lights[0]


def read_light_color(stage, where: str = "") -> tuple[float, float, float]:
    """The scene light's ``inputs:color`` in the composed ``stage`` (UsdLux fallback (1, 1, 1)).

    Raises
    ------
    InputError
        When a channel is negative, NaN or infinite.
    """
    from pxr import UsdLux

    light = find_light(stage, where)
    value = UsdLux.LightAPI(light).GetColorAttr().Get()
    rgb = (1.0, 1.0, 1.0) if value is None else tuple(float(c) for c in value)
    if len(rgb) != 3 or not all(math.isfinite(c) and c >= 0.0 for c in rgb):
        raise InputError(f"{where}: {light.GetPath()}.{COLOR_ATTR} = {rgb} (must be three finite values >= 0)")
    return rgb  # type: ignore[return-value]


def relight_ratio(base_rgb: tuple[float, float, float], target_rgb: tuple[float, float, float], where: str = "") -> np.ndarray:
    """Per-channel factor ``target / base`` as float32 (3,).

    Raises
    ------
    InputError
        When a channel of ``base_rgb`` is not positive (the canonical image then carries no
        information about that channel; render that variant instead: ``--strategy render``).
    """
    base = np.asarray(base_rgb, dtype=np.float64)
    target = np.asarray(target_rgb, dtype=np.float64)
    if base.shape != (3,) or target.shape != (3,):
        raise ValueError(f"colours must have 3 channels, got {base.shape} and {target.shape}")
    if not np.all(base > 0.0):
        raise InputError(f"{where}: canonical light colour {tuple(base)} has a channel <= 0; relighting needs all > 0 (use --strategy render)")
    return (target / base).astype(np.float32)


def relight(canonical: np.ndarray, base_rgb: tuple[float, float, float], target_rgb: tuple[float, float, float], where: str = "") -> np.ndarray:
    """The image under ``target_rgb`` from ``canonical`` rendered under ``base_rgb``.

    Parameters
    ----------
    canonical
        (H, W, 3) linear image under ``base_rgb``.
    base_rgb, target_rgb
        Light colours (linear RGB).

    Returns
    -------
    numpy.ndarray
        New float32 (H, W, 3) array ``canonical * float32(target / base)``.  Black stays black;
        values above 1, NaN and Inf are scaled like any other value (no clipping).
    """
    img = np.asarray(canonical, dtype=np.float32)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {img.shape}")
    return img * relight_ratio(base_rgb, target_rgb, where)


def derive_variant(
    canonical: np.ndarray,
    base_rgb: tuple[float, float, float],
    target_rgb: tuple[float, float, float],
    noise_variance: float | None = None,
    noise_seed: int | None = None,
    where: str = "",
) -> np.ndarray:
    """A variant's image from the canonical image: :func:`relight`, then the variant's noise.

    This is the one code path of every derived image: ``ccnord render --materialize`` writes
    its result, the dataset reader (:mod:`ccnord_usd.reader`), ``ccnord export`` and
    ``ccnord verify`` compute it, so all of them give the same bits.

    Parameters
    ----------
    canonical
        (H, W, 3) image rendered under ``base_rgb``.
    base_rgb, target_rgb
        Light colours; float32 values (as authored in the stage) held as floats.
    noise_variance, noise_seed
        The variant's noise (:func:`ccnord_usd.render.noise.add_noise`); None or a variance of
        0 gives the clean image.

    Returns
    -------
    numpy.ndarray
        New C-contiguous float32 (H, W, 3) array.  NaN, Inf, negatives and values above 1 are
        scaled (and get noise) like any other value.
    """
    from ccnord_usd.render.noise import add_noise

    img = np.ascontiguousarray(relight(canonical, base_rgb, target_rgb, where), dtype=np.float32)
    if noise_variance is not None and noise_variance > 0.0:
        img = add_noise(img, float(noise_variance), int(noise_seed if noise_seed is not None else 0))
    return img


#: Shape of the probe image whose derivation is hashed at render time (8 rows: one per noise block).
PROBE_SHAPE = (8, 5, 3)


def derivation_probe(
    base_rgb: tuple[float, float, float],
    target_rgb: tuple[float, float, float],
    noise_variance: float | None = None,
    noise_seed: int | None = None,
) -> str:
    """SHA-256 (hex) of :func:`derive_variant` applied to a fixed small probe image.

    The probe (``PROBE_SHAPE``, values ``k / 120``) exercises the same colour product and
    the start of each of the noise seed's row-block streams as the full-size image, at
    microseconds per variant.  It is recorded for every derived variant at render time and
    recomputed by ``ccnord verify``: a changed colour, noise variance or seed, or a numpy whose
    random streams differ, changes it.
    """
    import hashlib

    probe = (np.arange(int(np.prod(PROBE_SHAPE)), dtype=np.float32) / np.float32(120.0)).reshape(PROBE_SHAPE)
    out = derive_variant(probe, base_rgb, target_rgb, noise_variance, noise_seed)
    return hashlib.sha256(out.tobytes()).hexdigest()
