"""Input validation and small numerical helpers shared by every estimator.

Conventions (every estimator in :mod:`ccnord_usd.constancy.methods` follows them):

* The input is a linear RGB image of shape (H, W, 3), any real dtype.  It is
  converted to float64.  NaN or Inf anywhere raises :class:`InvalidImageError`
  (a :class:`ccnord_usd.errors.InputError` and a :class:`ValueError`).
* Negative values (sensor or added noise, spread around 0) follow ONE policy,
  that of van de Weijer's ``general_cc.m``: they stay signed through linear
  steps (sums, projections, filters) and the absolute value is taken where a
  method needs a non-negative quantity, at the point where the reference takes
  it.  Gray World / Shades of Gray / White Patch: ``|I|`` (general_cc's
  ``abs()`` of unfiltered data); Gray-Edge and Weighted Gray-Edge: derivatives
  of the signed image, then their magnitude (general_cc's ``abs()`` after
  ``gDer``); PCA: signed projections and ``X^T X``, ``abs()`` of the eigenvector
  (Cheng's code); LSRS: signed sums and block maxima (Gao's code).  Methods
  that need non-negative pixels themselves (logarithms, chromaticities,
  histograms) take ``|I|`` at the input: the helpers' default,
  :data:`NEGATIVE_POLICY` = ``"abs"`` (:func:`apply_negative_policy`).
  Taking ``|I|`` before a linear step instead biases it (folded noise does not
  average out): on 16 noisy images (noise s.d. 0.005-0.03, up to 32 % black)
  it moved Gray-Edge up to 1.9, LSRS 2.0 and PCA 0.49 degrees away from the
  authors' code; clipping to 0 moved Gray World up to 2.0 degrees.
* Values far above 1 (HDR) are accepted; the saturation mask of a method only
  removes pixels at or above its ``saturation_level`` (``None`` disables it).
* ``mask`` is an optional (H, W) boolean array, True where a pixel may be used.
* Fallbacks: if the masks together remove every pixel, the method uses every
  pixel of the image instead; if the estimate is still not a usable vector
  (black image: all-zero or non-finite statistics), it returns the neutral
  estimate (1, 1, 1) / sqrt(3).  No estimator returns NaN or a zero vector.
* The returned estimate is a float64 (3,) vector, non-negative, unit L2 norm.
  A single channel may be 0 (a strongly coloured light really has a zero
  channel); :func:`ccnord_usd.constancy.metrics.von_kries_correct` guards the
  division.
* Shared work (:func:`shared_image_work`): inside ``with shared_image_work(img):``
  the intermediates that several estimators compute from the same read-only
  image (float64 planes, saturation masks, Gaussian derivatives) are computed
  once and reused (:func:`shared`); outside it every call computes its own.
  The values are the same either way (the same functions on the same input):
  sharing changes run time, never an estimate.
"""

from __future__ import annotations

import contextlib
import contextvars
import math
from collections.abc import Callable, Hashable, Iterator
from typing import Any

import numpy as np
from scipy import ndimage

from ccnord_usd.errors import InputError

#: The neutral (achromatic) estimate: (1, 1, 1) / sqrt(3).
NEUTRAL: np.ndarray = np.full(3, 1.0 / math.sqrt(3.0))
NEUTRAL.setflags(write=False)


#: The policy for negative pixel values shared by every estimator: ``"abs"``
#: (``|I|``, as ``general_cc.m`` does).  ``"keep"`` (signed values, for linear
#: filtering before the absolute value is taken) and ``"clip"`` (0) are the
#: other choices accepted by the helpers.
NEGATIVE_POLICY = "abs"
_NEGATIVE_CHOICES = ("abs", "keep", "clip")


class InvalidImageError(InputError, ValueError):
    """An image that no estimator accepts (wrong shape, empty, NaN or Inf)."""


def _check_finite(arr: np.ndarray) -> float:
    """Raise InvalidImageError if ``arr`` holds NaN or Inf (max and min propagate both: no mask array).

    Returns the peak, the largest absolute value (0.0 for a black image).
    """
    hi, lo = arr.max(), arr.min()
    if arr.dtype.kind in "iub":
        return max(float(hi), -float(lo))
    if np.isfinite(hi) and np.isfinite(lo):
        return max(float(hi), -float(lo))
    bad = int(np.count_nonzero(~np.isfinite(arr)))
    raise InvalidImageError(f"image contains {bad} NaN or Inf value(s); estimators need finite linear RGB")


def _validated(image: np.ndarray) -> np.ndarray:
    """``image`` as an array after the checks every method shares (shape, pixels, dtype, finite)."""
    return _validated_and_peak(image)[0]


def _validated_and_peak(image: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`_validated` and the image's peak (largest absolute value), from the same pass."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise InvalidImageError(f"expected an (H, W, 3) RGB image, got shape {arr.shape}")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise InvalidImageError(f"image has no pixels (shape {arr.shape})")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer) or arr.dtype == bool):
        raise InvalidImageError(f"image must hold real numbers, got dtype {arr.dtype}")
    return arr, _check_finite(arr)


class SharedWork:
    """The estimators' shared intermediates of one image (:func:`shared_image_work`).

    A re-usable context manager: each ``with work:`` block makes it the active cache of
    this thread / task; the values stay between blocks, so a caller can time every method
    in its own block and still share.  ``values[key]`` holds what :func:`shared` computed.
    """

    __slots__ = ("image", "values", "_tokens")

    def __init__(self, image: np.ndarray | None) -> None:
        self.image = image
        self.values: dict[Hashable, Any] = {}
        self._tokens: list[contextvars.Token] = []

    def __enter__(self) -> "SharedWork":
        self._tokens.append(_ACTIVE.set(self if self.image is not None else None))
        return self

    def __exit__(self, *exc: object) -> None:
        _ACTIVE.reset(self._tokens.pop())

    def clear(self) -> None:
        """Drop the cached values (memory: about 200 MB for a 1400x965 image)."""
        self.values.clear()


_ACTIVE: contextvars.ContextVar[SharedWork | None] = contextvars.ContextVar("ccnord_shared_image_work", default=None)


def shared_image_work(image: np.ndarray) -> SharedWork:
    """Share the estimators' common intermediates of ``image``: ``with shared_image_work(img): ...``.

    ``image`` must be a read-only ndarray (``image.flags.writeable`` False: the benchmark
    makes its images read-only), so that what was computed from it stays true; a writeable
    array shares nothing.  Only calls that receive this very object share (identity, not
    equality).  Cached arrays are read-only.  The returned :class:`SharedWork` can be
    entered again (``with work:``) and keeps its values until it is dropped or cleared.
    """
    arr = image if isinstance(image, np.ndarray) and not image.flags.writeable else None
    return SharedWork(arr)


def shared(image: object, key: Hashable, compute: Callable[[], Any]) -> Any:
    """``compute()``, or its value cached for ``(image, key)`` inside :func:`shared_image_work`.

    ``compute`` must be a pure function of ``image`` (and of the parameters in ``key``).
    Arrays in the value (an array or a tuple holding arrays) are made read-only when cached;
    callers must not modify what they get (copy first).
    """
    work = _ACTIVE.get()
    if work is None or work.image is not image:
        return compute()
    if key not in work.values:
        value = compute()
        for v in value if isinstance(value, tuple) else (value,):
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        work.values[key] = value
    return work.values[key]


def abs_planes64(image: np.ndarray) -> np.ndarray:
    """Read-only :func:`as_linear_image` ``(image, planes=True)``: validated (3, H, W) float64 ``|I|``.

    Shared within :func:`shared_image_work` (Gray World, Shades of Gray, BB-CC, GI and MSGP
    use the same planes).  Do not modify the result.
    """
    return shared(image, "abs_planes64", lambda: as_linear_image(image, planes=True, negative="abs"))


def signed_planes64(image: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Read-only :func:`as_planes64` ``(image, negative="keep")``: signed planes / 2**k, 2**k, the input.

    Shared within :func:`shared_image_work` (the Gray-Edge family, Weighted Gray-Edge, LSRS).
    Do not modify the planes.
    """
    return shared(image, "signed_planes64", lambda: as_planes64(image, negative="keep"))


def saturated_input_pixels(image: np.ndarray, level: float | None, *, dilate: bool = False) -> np.ndarray:
    """Read-only :func:`saturated_pixels` of the validated input at ``level`` (``dilate``: :func:`dilate33` of it).

    Shared within :func:`shared_image_work`.  Do not modify the result.
    """
    if dilate:
        return shared(image, ("saturated_dilated", level), lambda: dilate33(saturated_input_pixels(image, level).copy()))
    return shared(image, ("saturated", level), lambda: saturated_pixels(validated_image(image), level))


def apply_negative_policy(arr: np.ndarray, negative: str = NEGATIVE_POLICY) -> np.ndarray:
    """Apply a negative-value policy to a float array in place (and return it).

    ``"abs"``: ``|x|`` (the shared policy, :data:`NEGATIVE_POLICY`); ``"keep"``:
    unchanged; ``"clip"``: ``max(x, 0)``.
    """
    if negative == "abs":
        np.abs(arr, out=arr)
    elif negative == "clip":
        np.maximum(arr, arr.dtype.type(0), out=arr)
    elif negative != "keep":
        raise ValueError(f"negative must be one of {_NEGATIVE_CHOICES}, got {negative!r}")
    return arr


def validated_image(image: np.ndarray) -> np.ndarray:
    """The input as an (H, W, 3) array after the shared checks (no copy, no conversion)."""
    return _validated(image)


def validated_image_and_peak(image: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`validated_image` and the peak (largest absolute value; 0.0 for a black image)."""
    return _validated_and_peak(image)


def as_linear_image(
    image: np.ndarray,
    *,
    clip_negative: bool | None = None,
    planes: bool = False,
    negative: str = NEGATIVE_POLICY,
) -> np.ndarray:
    """Validate an (H, W, 3) linear RGB image and return it as a float64 copy.

    With ``planes=True`` the copy is channel-first, (3, H, W) C-contiguous, which
    makes per-channel filtering and reductions several times faster.

    Parameters
    ----------
    image
        (H, W, 3) real array.  H, W >= 1.
    clip_negative
        Deprecated spelling kept for callers: ``True`` means ``negative="clip"``,
        ``False`` means ``negative="keep"``; ``None`` (default) uses ``negative``.
    negative
        Policy for negative values (noise): ``"abs"`` (default, the shared
        policy: ``|I|`` as in ``general_cc.m``), ``"keep"`` or ``"clip"``.

    Raises
    ------
    InvalidImageError
        Wrong shape, no pixels, non-real dtype, or any NaN / Inf value.
    """
    if clip_negative is not None:
        negative = "clip" if clip_negative else "keep"
    arr = _validated(image)
    out = np.array(arr.transpose(2, 0, 1) if planes else arr, dtype=np.float64, order="C", copy=True)
    return apply_negative_policy(out, negative)


def as_scaled_planes(image: np.ndarray, *, negative: str = NEGATIVE_POLICY) -> tuple[np.ndarray, float]:
    """Validated (3, H, W) float32 planes divided by the image's peak, and the peak.

    For methods that filter whole images: float32 halves the memory traffic
    (the rendered EXRs are float32 already) and statistics are accumulated in
    float64.  Dividing by the peak (largest absolute value; 1 for a black
    image) first means huge values cannot overflow and tiny ones do not become
    subnormal.  Absolute thresholds of a method (saturation level, dark level)
    must be divided by the returned peak.  Negatives follow ``negative`` (default
    the shared policy ``"abs"``: ``|I|``); NaN / Inf raise
    :class:`InvalidImageError` as in :func:`as_linear_image`.
    """
    arr, peak = _validated_and_peak(image)
    if not peak > 0.0:
        return np.zeros((3, *arr.shape[:2]), dtype=np.float32), 1.0
    src = arr.transpose(2, 0, 1)
    if arr.dtype == np.float32 and 1e-30 < peak < 1e30:
        out = np.array(src, dtype=np.float32, order="C", copy=True)
        out *= np.float32(1.0 / peak)
    else:
        out = np.array(np.asarray(src, dtype=np.float64) * (1.0 / peak), dtype=np.float32, order="C")
    return apply_negative_policy(out, negative), peak


def as_planes64(image: np.ndarray, *, negative: str = NEGATIVE_POLICY) -> tuple[np.ndarray, float, np.ndarray]:
    """Validated (3, H, W) float64 planes divided by a power of two, that power, and the validated input.

    For methods whose result depends on small differences between pixels
    (rankings, maxima) or that must follow float64 reference code closely: the
    division by ``2**k`` (``k`` chosen so that the peak absolute value lies in
    [1, 2); ``2**0`` for a black image) is exact, so the order of pixels and
    every ratio are those of the input, while huge values cannot overflow in
    squares and tiny ones do not become subnormal.  The third return value is
    the validated (H, W, 3) input array (not a copy) for masks that must be
    computed on the original values (saturation: ``max == level``).
    """
    arr, peak = _validated_and_peak(image)
    scale = 1.0
    if peak > 0.0:
        scale = math.ldexp(1.0, math.frexp(peak)[1] - 1)
    out = np.array(arr.transpose(2, 0, 1), dtype=np.float64, order="C", copy=True)
    if scale != 1.0:
        out *= 1.0 / scale
    return apply_negative_policy(out, negative), scale, arr


def saturated_pixels(arr: np.ndarray, level: float | None, *, equal: bool = False) -> np.ndarray:
    """(H, W) bool: pixels of an (H, W, 3) image whose largest channel reaches ``level`` (not dilated).

    ``equal=True`` tests ``max == level`` (Gijsenij's ``weightedGE.m``) instead of
    ``max >= level`` (``general_cc.m``).  ``level=None``: no pixel.  The test is
    made on the values given (the original input, before any scaling).
    """
    if level is None:
        return np.zeros(arr.shape[:2], dtype=bool)
    cmax = np.maximum(np.maximum(arr[..., 0], arr[..., 1]), arr[..., 2])
    return cmax == level if equal else cmax >= level


def dilate33(sat: np.ndarray) -> np.ndarray:
    """3x3 dilation of a boolean (H, W) mask (outside the image counts as False: ``dilation33.m``)."""
    if not sat.any():
        return sat
    return ndimage.binary_dilation(sat, structure=np.ones((3, 3), dtype=bool))


def as_mask(mask: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    """An (H, W) boolean 'use this pixel' mask; ``None`` means every pixel."""
    if mask is None:
        return np.ones(shape, dtype=bool)
    m = np.asarray(mask)
    if m.shape != tuple(shape):
        raise InvalidImageError(f"mask shape {m.shape} does not match image shape {tuple(shape)}")
    return m.astype(bool, copy=True)


def channel_max(planes: np.ndarray) -> np.ndarray:
    """Per-pixel largest channel of a (3, H, W) image."""
    return np.maximum(np.maximum(planes[0], planes[1]), planes[2])


def channel_sum(planes: np.ndarray) -> np.ndarray:
    """Per-pixel channel sum of a (3, H, W) image."""
    return planes[0] + planes[1] + planes[2]


def saturation_keep(
    planes: np.ndarray, level: float | None, *, dilate: bool = True, scale: float = 1.0
) -> np.ndarray:
    """True where a pixel of a (3, H, W) image is *not* saturated (max channel < ``level``).

    Optionally dilated 3x3, following van de Weijer's ``general_cc``: neighbours
    of a clipped pixel are removed too.  ``level=None`` keeps every pixel.
    ``scale``: the planes are the image divided by ``scale`` (see :func:`as_scaled_planes`).
    """
    if level is None:
        return np.ones(planes.shape[1:], dtype=bool)
    sat = channel_max(planes) >= float(level) / scale
    if dilate and sat.any():
        sat = ndimage.binary_dilation(sat, structure=np.ones((3, 3), dtype=bool))
    return ~sat


def remove_border(keep: np.ndarray, width: int) -> np.ndarray:
    """Set a border of ``width`` pixels of ``keep`` to False (in place; returns it)."""
    w = int(width)
    if w > 0:
        keep[:w, :] = False
        keep[-w:, :] = False
        keep[:, :w] = False
        keep[:, -w:] = False
    return keep


def or_all(keep: np.ndarray) -> np.ndarray:
    """The documented fallback: a mask that removes every pixel becomes 'all pixels'."""
    if keep.any():
        return keep
    return np.ones_like(keep, dtype=bool)


def finish(estimate: np.ndarray) -> np.ndarray:
    """Return a unit-norm, non-negative float64 (3,) estimate; neutral if unusable.

    Tiny negative components (round-off) are set to 0.  An estimate that is not
    finite or whose largest component is not positive becomes :data:`NEUTRAL`.
    """
    e = np.asarray(estimate, dtype=np.float64).reshape(3).copy()
    if not np.isfinite(e).all():
        return NEUTRAL.copy()
    e = np.maximum(e, 0.0)
    m = e.max()
    if not m > 0.0:
        return NEUTRAL.copy()
    e = e / m  # normalise before squaring: no overflow or underflow for huge or tiny values
    return e / math.sqrt(float(e @ e))


def integer_power(x: np.ndarray, p: float, *, overwrite: bool = False) -> np.ndarray:
    """``x ** p`` for non-negative ``x``, by repeated multiplication when ``p`` is a small integer.

    ``overwrite=True`` lets the function use ``x`` as scratch space (the caller no longer needs
    it): the same multiplications in the same order (the same bits), with fewer temporaries.
    The first factor of the result keeps the memory it is in (``x``'s, or a square's), and the
    next square goes to a new array: no copy.
    """
    if float(p).is_integer() and 1 <= p <= 32:
        n = int(p)
        result = None
        base, owned = x, overwrite
        while n:
            if n & 1:
                if result is None:
                    if owned:  # base's memory becomes the result: the next square is a new array
                        result, owned = base, False
                    else:  # the caller's array: never returned, never written
                        result = base.copy()
                else:
                    np.multiply(result, base, out=result)
            n >>= 1
            if n:
                if owned:
                    np.multiply(base, base, out=base)
                else:
                    base, owned = base * base, True
        return result  # type: ignore[return-value]
    return np.power(x, p)


def minkowski_mean(
    values: np.ndarray, p: float, weights: np.ndarray | None = None, *, overwrite: bool = False
) -> float:
    """Scale-safe Minkowski mean ``(mean(v^p))^(1/p)`` of non-negative values.

    The values are divided by their maximum before powering, so neither huge
    values nor large ``p`` overflow, and tiny values do not underflow to 0 for
    the largest element.  ``p = inf`` gives the maximum.  Returns 0 for no
    values or all-zero values.

    Parameters
    ----------
    values
        1-D non-negative array.
    p
        Minkowski norm, > 0 (1 = mean, inf = max).
    weights
        Optional boolean selection (same shape).
    overwrite
        ``values`` may be used as scratch space (a temporary of the caller's): the same
        result, fewer passes over memory.
    """
    if not p > 0:
        raise ValueError(f"Minkowski norm must be > 0, got {p}")
    if weights is not None:
        v, overwrite = values[weights], True
    else:
        v = values
    if v.size == 0:
        return 0.0
    return minkowski_mean_given_max(v, float(v.max()), p, overwrite=overwrite)


#: Elements per chunk of the scaling and power of :func:`minkowski_mean_given_max` (L2-resident).
MINKOWSKI_CHUNK = 16384


def minkowski_mean_given_max(v: np.ndarray, m: float, p: float, *, overwrite: bool = False) -> float:
    """:func:`minkowski_mean` of the non-empty array ``v`` whose maximum ``m`` the caller has (``float(v.max())``).

    0 when ``m`` is not positive (NaN included), ``m`` for ``p = inf``.  For a 1-D float32 / float64
    ``v`` the scaling by ``1 / m`` and the power run per chunk of :data:`MINKOWSKI_CHUNK` values (the
    same element-wise operations: the same values), then the mean over the whole array.
    ``overwrite``: ``v`` may be used as scratch space.
    """
    if not m > 0.0:
        return 0.0
    if math.isinf(p):
        return m
    factor = 1.0 / m if v.dtype == np.float64 else np.float32(1.0 / m)
    if v.ndim != 1 or v.dtype not in (np.float32, np.float64):
        scaled = np.multiply(v, factor, out=v) if overwrite else v * factor
        return m * float(np.mean(integer_power(scaled, p, overwrite=True), dtype=np.float64)) ** (1.0 / p)
    scaled = v if overwrite else np.empty_like(v)
    for a in range(0, v.size, MINKOWSKI_CHUNK):
        seg = scaled[a : a + MINKOWSKI_CHUNK]
        np.multiply(v[a : a + MINKOWSKI_CHUNK], factor, out=seg)
        powered = integer_power(seg, p, overwrite=True)
        if powered is not seg:  # a non-integer p: np.power's new array
            seg[...] = powered
    return m * float(np.mean(scaled, dtype=np.float64)) ** (1.0 / p)
