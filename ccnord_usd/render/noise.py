"""Sensor-like noise: zero-mean Gaussian white noise from a stage's ``CCNordNoiseAPI``.

The generator applies ``CCNordNoiseAPI`` to the default prim only inside the variants whose
image is noisy, with ``ccnord:noise:variance`` (double, on the image's [0, 1] exposure scale,
e.g. 1e-4 or 2e-4 as in CC-NORD) and ``ccnord:noise:seed`` (int64).  The pipeline reads both
from the composed stage with that variant selected and adds

    noise = float32( PCG64(seed).normal(0, sqrt(variance), size=(H, W, 3)) )     (float64 draw)
    noisy = clean + noise                                                       (float32 add)

drawn in C order over (row, column, channel), so the same stage gives the same noise bit for
bit on every machine with the same numpy bit generator (PCG64 and ``Generator.normal`` are
stable across numpy versions by numpy's policy for ``Generator``).

Negative values are kept: a dark pixel plus noise can go below 0 and a bright one above 1.
Clipping at 0 would make the noise non-zero-mean on dark pixels (a positive bias that grows as
the signal falls) and would change its variance; estimators and the benchmark get the unbiased
image and may clip themselves if they need to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ccnord_usd.errors import InputError
from ccnord_usd.usd_schemas import NOISE_API

VARIANCE_ATTR = "ccnord:noise:variance"
SEED_ATTR = "ccnord:noise:seed"


@dataclass(frozen=True)
class NoiseSpec:
    """Variance and seed of one image's noise.

    Attributes
    ----------
    variance
        Variance of the zero-mean Gaussian noise (>= 0, finite) on the [0, 1] image scale.
    seed
        Non-negative seed of numpy's PCG64 bit generator.
    """

    variance: float
    seed: int


def read_noise(stage, where: str = "") -> NoiseSpec | None:
    """The noise the composed ``stage`` asks for: None when its default prim lacks ``CCNordNoiseAPI``.

    Parameters
    ----------
    stage
        A composed ``Usd.Stage`` (with the wanted variant selected).
    where
        The stage path, for messages.

    Raises
    ------
    InputError
        When the API is applied but the variance is missing, negative, NaN or infinite, or the
        seed is missing or negative.
    """
    prim = stage.GetDefaultPrim()
    if not prim or NOISE_API not in prim.GetAppliedSchemas():
        return None
    var_attr = prim.GetAttribute(VARIANCE_ATTR)
    seed_attr = prim.GetAttribute(SEED_ATTR)
    variance = var_attr.Get() if var_attr else None
    seed = seed_attr.Get() if seed_attr else None
    if variance is None or seed is None:
        raise InputError(f"{where}: {prim.GetPath()} has {NOISE_API} but no {VARIANCE_ATTR if variance is None else SEED_ATTR} value")
    variance = float(variance)
    if not math.isfinite(variance) or variance < 0.0:
        raise InputError(f"{where}: {prim.GetPath()}.{VARIANCE_ATTR} = {variance!r} (must be finite and >= 0)")
    seed = int(seed)
    if seed < 0:
        raise InputError(f"{where}: {prim.GetPath()}.{SEED_ATTR} = {seed} (must be >= 0)")
    return NoiseSpec(variance=variance, seed=seed)


def noise_field(shape: tuple[int, ...], variance: float, seed: int) -> np.ndarray:
    """The float32 noise field added to an image of ``shape``.

    Drawn in float64 by ``numpy.random.Generator(PCG64(seed)).normal(0, sqrt(variance), shape)``
    and cast to float32.  A variance of 0 gives exact zeros.
    """
    if not math.isfinite(variance) or variance < 0.0:
        raise ValueError(f"noise variance must be finite and >= 0, got {variance!r}")
    if seed < 0:
        raise ValueError(f"noise seed must be >= 0, got {seed}")
    rng = np.random.Generator(np.random.PCG64(int(seed)))
    draw = rng.normal(0.0, math.sqrt(variance), size=shape)  # float64
    return draw.astype(np.float32)


def add_noise(image: np.ndarray, variance: float, seed: int) -> np.ndarray:
    """``image`` plus zero-mean Gaussian noise of ``variance`` drawn from ``seed``, as float32.

    Parameters
    ----------
    image
        (H, W, 3) linear image (converted to float32).
    variance, seed
        See :func:`noise_field`.

    Returns
    -------
    numpy.ndarray
        A new float32 array; ``image`` is not modified.  Negative results and results above 1
        are kept (see the module docstring); NaN or Inf pixels stay NaN or Inf.
    """
    img = np.asarray(image, dtype=np.float32)
    noisy = noise_field(img.shape, variance, seed)
    noisy += img  # the same float32 sum as img + noise, without another (H, W, 3) buffer
    return noisy
