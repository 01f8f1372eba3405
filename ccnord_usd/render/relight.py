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
