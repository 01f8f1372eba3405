"""Gray-Edge: the Minkowski p-norm of image derivatives is achromatic.

1st order: per-channel gradient magnitude sqrt(Lx^2 + Ly^2); 2nd order:
sqrt(Lxx^2 + 4 Lxy^2 + Lyy^2); Gaussian scale sigma = 2, p = 5
(``general_cc(1, 5, 2)`` and ``general_cc(2, 5, 2)``, the reference demo).
Derivatives use ``gDer.m``'s normalised kernels (see
:mod:`ccnord_usd.constancy.methods._derivatives`) on the signed image (noise
stays signed; the edge magnitude is non-negative), replicated edges; a border
of ``floor(sigma) + 1`` pixels and saturated pixels (3x3 dilated) are removed.

References
----------
J. van de Weijer, Th. Gevers, A. Gijsenij, "Edge-Based Color Constancy", IEEE TIP 16(9), 2007.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy.methods.general import general_cc


def gray_edge_1(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    p: float = 5.0,
    sigma: float = 2.0,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """1st-order Gray-Edge estimate (unit-norm RGB)."""
    return general_cc(image, 1, p, sigma, mask, saturation_level=saturation_level)


def gray_edge_2(
    image: np.ndarray,
    mask: np.ndarray | None = None,
    *,
    p: float = 5.0,
    sigma: float = 2.0,
    saturation_level: float | None = 1.0,
) -> np.ndarray:
    """2nd-order Gray-Edge estimate (unit-norm RGB)."""
    return general_cc(image, 2, p, sigma, mask, saturation_level=saturation_level)
