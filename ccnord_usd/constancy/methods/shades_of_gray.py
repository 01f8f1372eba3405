"""Shades of Gray: the Minkowski p-norm of the scene is achromatic.

Default p = 5 (van de Weijer's demo settings, ``general_cc(0, 5, 0)``); p = 1 is
Gray World, p = inf White Patch.  Values are normalised by their maximum before
powering, so any p is safe from overflow.  Masks (border, saturation) as Gray
World; negative pixels count as ``|I|`` (``general_cc.m``'s ``abs()``).

References
----------
G. D. Finlayson, E. Trezzi, "Shades of Gray and Colour Constancy", CIC 2004.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy.methods.general import general_cc


def shades_of_gray(
    image: np.ndarray, mask: np.ndarray | None = None, *, p: float = 5.0, saturation_level: float | None = 1.0
) -> np.ndarray:
    """Shades of Gray estimate (unit-norm RGB)."""
    return general_cc(image, 0, p, 0.0, mask, saturation_level=saturation_level)
