"""Per-pixel colour constancy (issue 14): per-pixel estimates, angular error maps and their summaries.

A multi-light image has a per-pixel ground truth (the reader's ``illuminant_map``, see
:mod:`ccnord_usd.render.mixing`).  A method may return a *per-pixel estimate*, an (H, W, 3) array,
instead of 3 numbers (:func:`pixel_estimate`); a global estimate is the same colour at every pixel.
Both are scored against the map by the angle between the estimate and the truth at every *lit*
pixel (some light reaches it, :func:`ccnord_usd.render.mixing.light_shares`), summarised as

``pixel_mean``     mean angular error over the lit pixels (degrees)
``pixel_median``   median
``pixel_worst25``  mean of the worst quarter of the lit pixels

An estimate pixel of norm 0 has no colour: its error counts as 90 degrees (the largest angle between
two non-negative colours).  Images without a lit pixel give NaN summaries.

The per-pixel baseline :func:`local_gray_world` is Gray World in square windows: the estimate at a
pixel is the mean colour of the window around it (a box filter per channel), the global Gray World
colour where the window is black.
"""

from __future__ import annotations

import math

import numpy as np

from ccnord_usd.errors import InputError

__all__ = [
    "PIXEL_METRICS",
    "LOCAL_WINDOW",
    "is_pixel_estimate",
    "pixel_estimate",
    "global_from_pixels",
    "angular_error_map",
    "summarize_pixels",
    "pixel_metrics",
    "local_gray_world",
    "scene_truth",
    "pixelwise_csv",
    "pixelwise_markdown",
]

#: Summary statistics of the per-pixel angular error.
PIXEL_METRICS = ("pixel_mean", "pixel_median", "pixel_worst25")

#: Window edge (pixels at 1400x965) of :func:`local_gray_world`; scaled with the image width.
LOCAL_WINDOW = 63


def is_pixel_estimate(value: object) -> bool:
    """True when an estimator's result is an (H, W, 3) array (a per-pixel estimate)."""
    return isinstance(value, np.ndarray) and value.ndim == 3 and value.shape[2] == 3


def pixel_estimate(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray | None:
    """A per-pixel estimate checked against the image ``shape``, as float32; None for a global one.

    Raises
    ------
    InputError
        When the array's shape is not the image's, or a value is negative, NaN or infinite (the
        message names the method).
    """
    if not is_pixel_estimate(value):
        return None
    est = np.asarray(value, dtype=np.float32)
    if est.shape != tuple(shape):
        raise InputError(f"estimator {name!r} returned a per-pixel estimate of shape {est.shape}, the image is {tuple(shape)}")
    if not np.isfinite(est).all() or (est < 0).any():
        raise InputError(f"estimator {name!r} returned a per-pixel estimate with negative, NaN or infinite values")
    return est


def global_from_pixels(estimate: np.ndarray, lit: np.ndarray | None = None) -> np.ndarray:
    """One colour for a per-pixel estimate: the mean of its unit vectors over ``lit`` (all pixels if None).

    Returns float64 (3,); pixels of norm 0 are left out, and (1, 1, 1) comes back when none is left
    (so the global metrics of a method that gives no colour anywhere are defined).
    """
    e = np.asarray(estimate, dtype=np.float64).reshape(-1, 3)
    if lit is not None:
        e = e[np.asarray(lit, dtype=bool).reshape(-1)]
    n = np.linalg.norm(e, axis=1)
    keep = n > 0
    if not keep.any():
        return np.ones(3)
    return (e[keep] / n[keep, None]).mean(axis=0)


def angular_error_map(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Angle in degrees between ``estimate`` and ``truth`` at every pixel, float32 (H, W).

    Either may be (3,) (the same colour everywhere) or (H, W, 3).  Computed in float64 (float32's
    ``arccos`` just below 1 resolves only about 0.02 degrees).  A pixel where either has norm 0
    gets 90 degrees; the cosine is clipped to [-1, 1] before ``arccos``.
    """
    e = np.asarray(estimate, dtype=np.float64)  # float64: float32's arccos near 1 is 0.02 degrees coarse
    t = np.asarray(truth, dtype=np.float64)
    if e.ndim == 1 and t.ndim == 1:
        raise ValueError("at least one of estimate and truth must be an (H, W, 3) map")
    dot = np.einsum("...c,...c->...", np.broadcast_to(e, np.broadcast_shapes(e.shape, t.shape)), t)
    ne = np.sqrt(np.einsum("...c,...c->...", e, e))
    nt = np.sqrt(np.einsum("...c,...c->...", t, t))
    denom = ne * nt
    cos = np.divide(dot, denom, out=np.zeros(np.broadcast_shapes(np.shape(dot), np.shape(denom)), dtype=np.float64),
                    where=denom > 0)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).astype(np.float32)


def summarize_pixels(errors: np.ndarray, lit: np.ndarray | None = None) -> dict[str, float]:
    """:data:`PIXEL_METRICS` of an angular error map over ``lit`` pixels (all if None), float64.

    NaN errors are left out; no pixel left gives NaN for every statistic.
    """
    err = np.asarray(errors, dtype=np.float64)
    if lit is not None:
        err = err[np.asarray(lit, dtype=bool)]
    err = err[np.isfinite(err)].reshape(-1)
    if err.size == 0:
        return {m: math.nan for m in PIXEL_METRICS}
    q = max(1, int(math.ceil(0.25 * err.size)))
    worst = np.partition(err, err.size - q)[err.size - q:]  # the q largest (no full sort)
    return {"pixel_mean": float(err.mean()), "pixel_median": float(np.median(err)), "pixel_worst25": float(worst.mean())}


def pixel_metrics(estimate: np.ndarray, truth_map: np.ndarray, lit: np.ndarray | None) -> dict[str, float]:
    """:func:`summarize_pixels` of :func:`angular_error_map` (a global or per-pixel estimate)."""
    return summarize_pixels(angular_error_map(estimate, truth_map), lit)


def local_gray_world(image: np.ndarray, window: int | None = None) -> np.ndarray:
    """Gray World in square windows: the per-pixel baseline (float32 (H, W, 3)).

    Parameters
    ----------
    image
        (H, W, 3) linear image; negatives (noise) are set to 0, NaN/Inf to 0.
    window
        Window edge in pixels (odd); default :data:`LOCAL_WINDOW` scaled by ``W / 1400``, at least 3.

    Returns
    -------
    numpy.ndarray
        The box-filtered image (``scipy.ndimage.uniform_filter``, edges by reflection): each pixel's
        estimate is its window's mean colour; where that is black, the image's mean colour (itself
        replaced by (1, 1, 1) for a black image).
    """
    from scipy.ndimage import uniform_filter

    img = np.nan_to_num(np.asarray(image, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    img = np.maximum(img, 0.0)
    if window is None:
        window = max(3, int(round(LOCAL_WINDOW * img.shape[1] / 1400.0)) | 1)
    out = np.stack([uniform_filter(img[..., c], size=int(window), mode="reflect") for c in range(3)], axis=-1)
    out = np.maximum(out, 0.0)  # the filter's float rounding can leave tiny negatives
    black = out.max(axis=-1) <= 0.0
    if black.any():
        mean = img.reshape(-1, 3).mean(axis=0)
        out[black] = mean if mean.max() > 0 else np.ones(3, dtype=np.float32)
    return out.astype(np.float32)


def scene_truth(ds, scene: str, variant: str) -> tuple[np.ndarray, np.ndarray] | None:
    """The per-pixel ground truth and lit mask of one multi-light image of reader ``ds``; None for one
    light, or for a multi-light scene without per-light renders (``--strategy render``)."""
    entry = ds.entries[ds._index[(scene, variant)]]
    if not entry.lights or not ds.has_light_renders(scene, len(entry.lights)):
        return None
    _renders, _shares, lit = ds.light_renders(scene, len(entry.lights))
    return ds.illuminant_map(entry), lit


def pixelwise_csv(result) -> str:
    """``per_pixel.csv``: one row per method and multi-light image with :data:`PIXEL_METRICS`."""
    import csv
    import io

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("method", "scene", "variant", "lights", "estimate", *PIXEL_METRICS))
    for mr in result.methods:
        for i, values in sorted(mr.pixel_errors.items()):
            rec = result.images[i]
            w.writerow((mr.spec.name, rec.scene, rec.variant, len(rec.lights), mr.pixel_kind.get(i, "global"),
                        *(f"{values[m]:.6f}" for m in PIXEL_METRICS)))
    return buf.getvalue()


def pixelwise_markdown(result) -> list[str]:
    """The report section for the multi-light images (empty when the dataset has none)."""
    rows = [(mr, [mr.pixel_errors[i] for i in sorted(mr.pixel_errors)]) for mr in result.methods if mr.pixel_errors]
    if not rows:
        return []
    n = max(len(v) for _, v in rows)
    lines = [
        "### Multi-light images: per-pixel angular error",
        "",
        f"{n} multi-light test images. Angular error (degrees) between each method's estimate (per-pixel, or its "
        "global estimate at every pixel) and the per-pixel ground truth `illuminant_map` over the lit pixels; "
        "per image mean, median and worst-25 % mean, then the mean and median of those over the images "
        "(see docs/multilight.md).",
        "",
        "| Method | Estimate | Px mean (mean) | Px mean (med.) | Px median (mean) | Px W.25% (mean) |",
        "| --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for mr, values in rows:
        arr = {m: np.array([v[m] for v in values], dtype=np.float64) for m in PIXEL_METRICS}
        kind = "per-pixel" if any(k == "per-pixel" for k in mr.pixel_kind.values()) else "global"

        def agg(x: np.ndarray, fn) -> str:
            x = x[np.isfinite(x)]
            return f"{float(fn(x)):.3f}" if x.size else "\u2013"

        lines.append(f"| {mr.spec.label} | {kind} | {agg(arr['pixel_mean'], np.mean)} | {agg(arr['pixel_mean'], np.median)} | "
                     f"{agg(arr['pixel_median'], np.mean)} | {agg(arr['pixel_worst25'], np.mean)} |")
    lines.append("")
    return lines
