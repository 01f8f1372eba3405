"""Composition rules of generator 0.2.0, measured on the coarse ray-cast estimate of a scene.

A camera and light pair is *acceptable* when, on the estimate of :mod:`ccnord_usd.scene.exposure`
(after the exposure rule has set the intensity):

- every camera ray hits geometry (``miss_fraction <= MAX_MISS_FRACTION``): the support surface,
  backdrop or room fills the frame behind the objects;
- at most :data:`MAX_BLACK_FRACTION` of the rays see a pitch-black point (canonical luminance below
  :data:`BLACK_LEVEL`: unlit, shadowed or lit too weakly), and at most :data:`MAX_UNLIT_FRACTION`
  see an unlit one (facing away from the light or shadowed): the light lights what the camera sees;
- the lighting is even enough: the median of ``cos / d^2`` over the points seen is at least
  :data:`MIN_LIGHTING_EVENNESS` of its 99th percentile (no light right next to a visible surface);
- no single object fills more than :data:`MAX_OBJECT_COVERAGE` of the frame, and no object's
  unlit part covers more than :data:`MAX_OBJECT_UNLIT_COVERAGE` of it: nothing large and dark right
  in front of the lens.

The generator tries a bounded number of cameras and lights drawn from the scene's rng and keeps the
first acceptable pair, or the pair with the lowest :meth:`CompositionReport.score` when none is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccnord_usd.scene.exposure import ExposureEstimate

__all__ = [
    "BLACK_LEVEL",
    "MAX_MISS_FRACTION",
    "MAX_BLACK_FRACTION",
    "MAX_UNLIT_FRACTION",
    "MAX_OBJECT_COVERAGE",
    "MAX_OBJECT_UNLIT_COVERAGE",
    "MIN_LIGHTING_EVENNESS",
    "CompositionReport",
    "composition_report",
]

#: Canonical luminance below which a pixel counts as pitch black (the issue's 1e-3).
BLACK_LEVEL = 1e-3
#: Largest fraction of camera rays that may leave the scene.
MAX_MISS_FRACTION = 0.0
#: Largest fraction of camera rays that may see a pitch-black point.
MAX_BLACK_FRACTION = 0.06
#: Largest fraction of camera rays that may see an unlit (back-facing or shadowed) point.
MAX_UNLIT_FRACTION = 0.06
#: Largest fraction of the frame one object (not the support, backdrop or room) may fill.
MAX_OBJECT_COVERAGE = 0.45
#: Largest fraction of the frame the unlit part of one object may fill.
MAX_OBJECT_UNLIT_COVERAGE = 0.03
#: Smallest ratio of the median to the 99th percentile of the lighting (``cos / d^2`` of the lit
#: points seen): a light so close to some visible surface that the exposure leaves the rest dark fails.
MIN_LIGHTING_EVENNESS = 0.25


@dataclass(frozen=True)
class CompositionReport:
    """Composition facts of one camera/light pair on the coarse grid (fractions of all rays).

    ``median_luminance`` (after exposure) is recorded, not ruled on: it follows the surfaces'
    reflectances more than the camera and light (the exposure rule caps it at the spec's
    ``exposure_median_max``).
    """

    miss_fraction: float
    unlit_fraction: float
    black_fraction: float
    max_object_coverage: float
    max_object_unlit_coverage: float
    median_luminance: float
    lighting_evenness: float

    @property
    def acceptable(self) -> bool:
        """All rules of the module docstring hold."""
        return (
            self.miss_fraction <= MAX_MISS_FRACTION
            and self.black_fraction <= MAX_BLACK_FRACTION
            and self.unlit_fraction <= MAX_UNLIT_FRACTION
            and self.max_object_coverage <= MAX_OBJECT_COVERAGE
            and self.max_object_unlit_coverage <= MAX_OBJECT_UNLIT_COVERAGE
            and self.lighting_evenness >= MIN_LIGHTING_EVENNESS
        )

    def score(self) -> float:
        """How far the pair is from acceptable (0 when acceptable; lower is better)."""
        return (
            10.0 * max(self.miss_fraction - MAX_MISS_FRACTION, 0.0)
            + max(self.black_fraction - MAX_BLACK_FRACTION, 0.0)
            + max(self.unlit_fraction - MAX_UNLIT_FRACTION, 0.0)
            + max(self.max_object_coverage - MAX_OBJECT_COVERAGE, 0.0)
            + max(self.max_object_unlit_coverage - MAX_OBJECT_UNLIT_COVERAGE, 0.0)
            + max(MIN_LIGHTING_EVENNESS - self.lighting_evenness, 0.0)
        )


def composition_report(estimate: ExposureEstimate, intensity: float, support_objects: int = 1) -> CompositionReport:
    """The composition facts of ``estimate`` with the light at ``intensity``.

    Parameters
    ----------
    estimate
        The unit-intensity estimate.
    intensity
        The light intensity chosen by the exposure rule (black pixels are judged after exposure).
    support_objects
        The first ``support_objects`` objects are the support surface / backdrop / room, which may
        fill the whole frame.
    """
    n = max(estimate.miss.size, 1)
    y = estimate.luminance * float(intensity)
    hit = ~estimate.miss
    black = hit & (y < BLACK_LEVEL) | estimate.miss
    objs = estimate.obj[hit & (estimate.obj >= support_objects)] - support_objects
    unlit_objs = estimate.obj[estimate.unlit & (estimate.obj >= support_objects)] - support_objects
    cover = float(np.bincount(objs).max()) / n if objs.size else 0.0
    unlit_cover = float(np.bincount(unlit_objs).max()) / n if unlit_objs.size else 0.0
    return CompositionReport(
        miss_fraction=float(estimate.miss.sum()) / n,
        unlit_fraction=float(estimate.unlit.sum()) / n,
        black_fraction=float(black.sum()) / n,
        max_object_coverage=cover,
        max_object_unlit_coverage=unlit_cover,
        median_luminance=float(np.median(y)) if y.size else 0.0,
        lighting_evenness=_evenness(estimate.shading[hit]),
    )


def _evenness(shading: np.ndarray) -> float:
    """Median over 99th percentile of the lighting of the hits (0 when nothing is lit)."""
    if shading.size == 0:
        return 0.0
    top = float(np.percentile(shading, 99.0))
    return float(np.median(shading)) / top if top > 0.0 else 0.0
