"""Illuminant-estimation errors and the image correction used for CIEDE2000.

Angular errors (degrees)
------------------------
* Recovery error: ``arccos(e . e_hat / (|e| |e_hat|))`` (Hordley & Finlayson 2006).
* Reproduction error (Finlayson & Zakizadeh 2014): the angle between the
  white surface reproduced with the estimate, ``e / e_hat``, and (1, 1, 1):
  ``arccos(sum(e / e_hat) / (|e / e_hat| sqrt(3)))``.

Vectors are divided by their largest component before any product (no
overflow or underflow for huge or tiny vectors); the angle is computed as
``atan2(|a x b|, a . b)``, equal to the arccos of the cosine clipped to
[-1, 1] but accurate near 0 (parallel vectors give exactly 0, never NaN).  An all-zero *estimate*
is treated as the neutral estimate (1, 1, 1), as the estimators' own fallback;
estimate channels are floored at ``CHANNEL_FLOOR`` times the largest channel
before dividing (an estimate with a zero channel gives a large but finite
reproduction error).  A ground truth that is zero, negative or not finite,
and a non-finite estimate, raise ``ValueError``.

Correction for CIEDE2000 (see :func:`delta_e_corrected`)
--------------------------------------------------------
Von Kries diagonal correction ``I_c / e_c`` of the *test image* with the
estimate and with the ground truth; each corrected image is scaled so that its
mean Rec.709 luminance over the counted pixels equals the reference's (the
canonical white-light render when given, else the ground-truth-corrected
image), so the score measures colour, not brightness.  Linear Rec.709 / D65
RGB -> CIE XYZ (matrix from the Rec.709 primaries and the D65 white point) ->
CIELAB with the white (1, 1, 1) (Y = 1); values are not clipped (negatives
from noise go through CIELAB's linear segment).  Counted pixels: finite in
the test image and the reference, and with reference luminance above
``LUMINANCE_FLOOR`` times the reference's largest luminance (unlit pixels:
black shadows and background, would only add zeros); if none qualifies,
every finite pixel counts.  The score is the mean CIEDE2000 over the counted
pixels.

Computation: both corrections are per-channel factors (``1 / e`` times the exposure factor),
so each is folded with RGB -> XYZ / white into one 3x3 matrix, and CIELAB and CIEDE2000 are
evaluated in float32 by :func:`ccnord_usd.constancy.ciede2000.mean_delta_e_rgb` on the
counted pixels (float32, as the EXRs store them; the mean luminances are float64, from the
counted pixels' float64 channel means).  The score differs from the same definition
evaluated in float64 (``dtype=np.float64``) by at most
:data:`ccnord_usd.constancy.ciede2000.FLOAT32_MEAN_BOUND` (1e-4 ΔE00; measured on full-size
renders, see docs/benchmark.md); the estimate equal to the ground truth (any scale) gives
exactly 0.
"""

from __future__ import annotations

import numpy as np

from dataclasses import dataclass

from ccnord_usd.constancy.ciede2000 import (
    RGB_TO_XYZ,
    RGB_TO_XYZ_WHITE,
    lab_chroma,
    lab_planes,
    mean_delta_e_rgb,
    rec709_luminance,
)

#: Estimate channels below this fraction of the largest channel are raised to it before dividing.
CHANNEL_FLOOR = 1e-6
#: Pixels darker than this fraction of the reference's largest luminance are not counted in CIEDE2000.
LUMINANCE_FLOOR = 1e-3


def _counted_indices(ref_y: np.ndarray, finite: np.ndarray) -> np.ndarray:
    """Flat indices of the counted pixels: finite, and reference luminance ``ref_y`` strictly above
    ``LUMINANCE_FLOOR`` times its largest finite value; every finite pixel when none is (or when the
    reference is black everywhere).  ``finite`` must have at least one True entry."""
    top = float(ref_y[finite].max())
    counted = finite & (ref_y > LUMINANCE_FLOOR * top) if top > 0 else finite
    if not counted.any():
        counted = finite
    return np.flatnonzero(counted)


def _as_vectors(v: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape[-1:] != (3,):
        raise ValueError(f"{name} must have a last axis of length 3, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or Inf")
    return a


def _scaled_truth(truth: np.ndarray) -> np.ndarray:
    t = _as_vectors(truth, "ground truth")
    if (t < 0).any():
        raise ValueError("ground-truth illuminant has a negative component")
    m = t.max(axis=-1, keepdims=True)
    if not (m > 0).all():
        raise ValueError("ground-truth illuminant is a zero vector")
    return t / m


def _scaled_estimate(estimate: np.ndarray) -> np.ndarray:
    e = _as_vectors(estimate, "estimate")
    m = np.abs(e).max(axis=-1, keepdims=True)
    zero = m == 0
    e = np.where(zero, 1.0, e / np.where(zero, 1.0, m))
    return e


def _angle_between_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between vectors (..., 3) in degrees as atan2(|a x b|, a . b).

    Mathematically arccos of the clipped cosine, but accurate near 0 and 180
    degrees (parallel vectors give exactly 0, where arccos(1 - 1e-16) would
    give about 1e-6 degrees).
    """
    cross = np.cross(a, b)
    s = np.sqrt((cross * cross).sum(axis=-1))
    c = (a * b).sum(axis=-1)
    return np.degrees(np.arctan2(s, c))


def recovery_angular_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray | float:
    """Recovery angular error in degrees; broadcasts over leading axes."""
    e = _scaled_estimate(estimate)
    t = _scaled_truth(truth)
    out = _angle_between_deg(e, t)
    return float(out) if out.ndim == 0 else out


def floored_estimate(estimate: np.ndarray) -> np.ndarray:
    """Estimate scaled to max 1 with every channel at least ``CHANNEL_FLOOR`` (safe divisor)."""
    e = _scaled_estimate(estimate)
    return np.maximum(e, CHANNEL_FLOOR)


def reproduction_angular_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray | float:
    """Reproduction angular error in degrees (Finlayson & Zakizadeh 2014)."""
    e = floored_estimate(estimate)
    t = _scaled_truth(truth)
    w = t / e
    w = w / w.max(axis=-1, keepdims=True)
    out = _angle_between_deg(w, np.ones_like(w))
    return float(out) if out.ndim == 0 else out


def von_kries_correct(image: np.ndarray, illuminant: np.ndarray) -> np.ndarray:
    """Diagonal (von Kries) correction ``image / illuminant`` per channel, float64.

    The illuminant is scaled to max 1 and floored (:func:`floored_estimate`), so a
    zero channel never divides by zero.
    """
    img = np.asarray(image, dtype=np.float64)
    return img / floored_estimate(illuminant)


@dataclass(frozen=True)
class CiedeReference:
    """What :func:`delta_e_corrected` shares between estimates on one image (from :func:`reference_for`).

    Attributes
    ----------
    lab
        (3, N) CIELAB of the ground-truth-corrected, exposure-scaled counted pixels (``dtype``).
    idx
        Flat indices of the N counted pixels.
    target_y
        The mean Rec.709 luminance every corrected image is scaled to.
    pixels
        (3, N) counted test-image pixels, channel-first, in ``dtype``.
    channel_mean
        (3,) float64 mean of the counted pixels per channel (mean luminance of a correction).
    dtype
        The CIELAB / CIEDE2000 precision (float32 by default).
    chroma
        (N,) ``sqrt(a^2 + b^2)`` of ``lab`` in ``dtype`` (computed once per image), or None.
    """

    lab: np.ndarray
    idx: np.ndarray
    target_y: float
    pixels: np.ndarray
    channel_mean: np.ndarray
    dtype: type = np.float32
    chroma: np.ndarray | None = None


def _correction_matrix(channel_mean: np.ndarray, divisor: np.ndarray, target_y: float | None) -> tuple[np.ndarray, float]:
    """RGB -> XYZ/white matrix of the correction ``rgb / divisor`` scaled to mean luminance ``target_y``
    (unscaled when its mean luminance is not positive, or ``target_y`` is None), and that luminance."""
    k = 1.0 / divisor
    y = float(channel_mean @ (RGB_TO_XYZ[1] * k))
    if target_y is not None and y > 0:
        k = k * (target_y / y)
    return RGB_TO_XYZ_WHITE * k[None, :], y


def delta_e_from_reference(ref: CiedeReference, estimate: np.ndarray) -> float:
    """Mean CIEDE2000 of the image corrected with ``estimate`` against the reference ``ref``."""
    m, _ = _correction_matrix(ref.channel_mean, floored_estimate(estimate), ref.target_y)
    return mean_delta_e_rgb(ref.pixels, m, ref.lab, dtype=ref.dtype, reference_chroma=ref.chroma)


def delta_e_corrected(
    image: np.ndarray,
    estimate: np.ndarray,
    truth: np.ndarray,
    canonical: np.ndarray | None = None,
    *,
    reference_lab: CiedeReference | None = None,
    dtype=np.float32,
) -> float:
    """Mean CIEDE2000 between the image corrected with the estimate and with the ground truth.

    See the module docstring for the exact definition.

    Parameters
    ----------
    image
        (H, W, 3) linear test image.
    estimate, truth
        Illuminant RGB vectors (any scale).
    canonical
        Optional (H, W, 3) white-light render of the same scene: the exposure
        reference and the source of the counted-pixel mask.
    reference_lab
        Optional cache from :func:`reference_for` (same image, truth and canonical); when
        given, ``image``, ``truth``, ``canonical`` and ``dtype`` are not used.
    dtype
        CIELAB / CIEDE2000 precision: float32 (default; within
        :data:`~ccnord_usd.constancy.ciede2000.FLOAT32_MEAN_BOUND` of float64) or float64.
    """
    ref = reference_lab if reference_lab is not None else reference_for(image, truth, canonical, dtype=dtype)
    return delta_e_from_reference(ref, estimate)


def counted_pixels(canonical: np.ndarray) -> tuple[np.ndarray, float]:
    """Flat indices of the counted pixels and their mean Rec.709 luminance, for any *finite* test image of this canonical.

    What :func:`reference_for` derives from ``canonical`` alone when the test image has no NaN or
    Inf (the benchmark rejects such images): the same mask and target luminance, computed once per
    scene instead of once per test image.  Pass the result as ``reference_for(..., counted=...)``.
    """
    can = np.asarray(canonical)
    if can.ndim != 3 or can.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) canonical image, got shape {can.shape}")
    refimg = can.reshape(-1, 3)
    finite = np.isfinite(refimg).all(axis=1)
    if not finite.any():
        raise ValueError("no finite pixels to compare")
    ref_y = rec709_luminance(np.where(finite[:, None], refimg, 0.0))
    idx = _counted_indices(ref_y, finite)
    return idx, float(ref_y[idx].mean())


def reference_for(
    image: np.ndarray,
    truth: np.ndarray,
    canonical: np.ndarray | None = None,
    *,
    dtype=np.float32,
    counted: tuple[np.ndarray, float] | None = None,
) -> CiedeReference:
    """The counted pixels, target luminance and Lab of the ground-truth-corrected image (:class:`CiedeReference`).

    ``counted``: :func:`counted_pixels` of ``canonical`` (computed once per scene), valid when
    ``image`` is finite everywhere (ValueError if a counted pixel is not); the result is the same.
    """
    if counted is not None and canonical is not None:
        img = np.asarray(image)
        if img.ndim != 3 or img.shape != np.shape(canonical):
            raise ValueError(f"image shape {img.shape} does not match the canonical image's {np.shape(canonical)}")
        idx, target_y = counted
        px64 = img.reshape(-1, 3)[idx].astype(np.float64)
        if not np.isfinite(px64).all():
            raise ValueError("counted pixels given for an image with NaN or Inf")
        return _reference_from_counted(px64, idx, target_y, floored_estimate(truth), dtype)
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {img.shape}")
    flat = img.reshape(-1, 3)
    if canonical is not None:
        can = np.asarray(canonical)
        if can.shape != img.shape:
            raise ValueError(f"canonical image shape {can.shape} differs from the test image's {img.shape}")
        refimg = can.reshape(-1, 3)
    else:
        refimg = None
    finite = np.isfinite(flat).all(axis=1)
    if refimg is not None:
        finite &= np.isfinite(refimg).all(axis=1)
    if not finite.any():
        raise ValueError("no finite pixels to compare")
    t = floored_estimate(truth)
    if refimg is not None:
        ref_y = rec709_luminance(np.where(finite[:, None], refimg, 0.0))
    else:  # the ground-truth-corrected image is the reference
        ref_y = rec709_luminance(np.where(finite[:, None], flat, 0.0) / t)
    idx = _counted_indices(ref_y, finite)
    target_y = float(ref_y[idx].mean())
    px64 = flat[idx].astype(np.float64)
    return _reference_from_counted(px64, idx, target_y, t, dtype)


def _reference_from_counted(px64: np.ndarray, idx: np.ndarray, target_y: float, t: np.ndarray, dtype) -> CiedeReference:
    """:class:`CiedeReference` of the counted pixels ``px64`` ((N, 3) float64) with the floored truth ``t``."""
    channel_mean = px64.mean(axis=0)
    pixels = np.ascontiguousarray(px64.T, dtype=dtype)
    m, y = _correction_matrix(channel_mean, t, target_y if target_y > 0 else None)
    if not (y > 0 and target_y > 0):
        target_y = y
    lab = lab_planes(pixels, m, dtype=dtype)
    return CiedeReference(lab, idx, target_y, pixels, channel_mean, dtype, lab_chroma(lab, dtype=dtype))
