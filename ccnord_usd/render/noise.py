"""Sensor-like noise: zero-mean Gaussian white noise from a stage's ``CCNordNoiseAPI``.

The generator applies ``CCNordNoiseAPI`` to the default prim only inside the variants whose
image is noisy, with ``ccnord:noise:variance`` (double, on the image's [0, 1] exposure scale,
e.g. 1e-4 or 2e-4 as in CC-NORD) and ``ccnord:noise:seed`` (int64).  The pipeline reads both
from the composed stage with that variant selected and adds

    z_k   = PCG64(SeedSequence(seed).spawn(8)[k]).standard_normal(float32)   for row block k
    noise = float32(sqrt(variance)) * z                                       (float32)
    noisy = clean + noise                                                     (float32 add)

The image's rows are split into ``NOISE_BLOCKS`` (8) fixed blocks (``numpy.linspace`` bounds),
each drawn in C order over (row, column, channel) from its own child stream of the seed, so
the blocks can be drawn by several threads at once while the values stay the same bit for bit
whatever the thread count, and on every machine with the same numpy (PCG64, SeedSequence and
``Generator.standard_normal`` are stable streams by numpy's policy for ``Generator``).
float32 draws (numpy's float32 ziggurat) halve the memory traffic of a float64 draw; their
resolution (2^-24 relative) is far below the noise itself.

Negative values are kept: a dark pixel plus noise can go below 0 and a bright one above 1.
Clipping at 0 would make the noise non-zero-mean on dark pixels (a positive bias that grows as
the signal falls) and would change its variance; estimators and the benchmark get the unbiased
image and may clip themselves if they need to.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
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


#: Fixed number of row blocks (independent child streams) of a noise field.
NOISE_BLOCKS = 8
#: Threads drawing the blocks (the values do not depend on it).
NOISE_THREADS = max(1, min(2, os.cpu_count() or 1))

_pool: ThreadPoolExecutor | None = None


def _blocks(height: int) -> list[tuple[int, int]]:
    bounds = np.linspace(0, height, NOISE_BLOCKS + 1).astype(np.int64)
    return [(int(bounds[k]), int(bounds[k + 1])) for k in range(NOISE_BLOCKS)]


def _check(variance: float, seed: int) -> None:
    if not math.isfinite(variance) or variance < 0.0:
        raise ValueError(f"noise variance must be finite and >= 0, got {variance!r}")
    if seed < 0:
        raise ValueError(f"noise seed must be >= 0, got {seed}")


def _draw_into(out: np.ndarray, variance: float, seed: int, base: np.ndarray | None) -> np.ndarray:
    """Fill ``out`` (float32, rows first) with the noise of (variance, seed), plus ``base`` if given."""
    global _pool
    sigma = np.float32(math.sqrt(variance))
    children = np.random.SeedSequence(int(seed)).spawn(NOISE_BLOCKS)

    def fill(k: int) -> None:
        lo, hi = rows[k]
        if hi <= lo:
            return
        block = out[lo:hi]
        np.random.Generator(np.random.PCG64(children[k])).standard_normal(size=block.shape, dtype=np.float32, out=block)
        block *= sigma
        if base is not None:
            block += base[lo:hi]

    rows = _blocks(out.shape[0])
    if NOISE_THREADS > 1 and out.size >= 1 << 16:
        if _pool is None:
            _pool = ThreadPoolExecutor(NOISE_THREADS, thread_name_prefix="ccnord-noise")
        list(_pool.map(fill, range(NOISE_BLOCKS)))  # numpy releases the GIL while filling
    else:
        for k in range(NOISE_BLOCKS):
            fill(k)
    return out


def noise_field(shape: tuple[int, ...], variance: float, seed: int) -> np.ndarray:
    """The float32 noise field added to an image of ``shape`` (see the module docstring).

    A variance of 0 gives exact zeros.
    """
    _check(variance, seed)
    if variance == 0.0:
        return np.zeros(shape, np.float32)
    return _draw_into(np.empty(shape, np.float32), variance, seed, None)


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
        A new float32 array, bit-equal to ``image + noise_field(image.shape, variance, seed)``;
        ``image`` is not modified.  Negative results and results above 1 are kept (see the module
        docstring); NaN or Inf pixels stay NaN or Inf.
    """
    _check(variance, seed)
    img = np.ascontiguousarray(image, dtype=np.float32)
    if variance == 0.0:
        return img.copy()
    return _draw_into(np.empty(img.shape, np.float32), variance, seed, img)
