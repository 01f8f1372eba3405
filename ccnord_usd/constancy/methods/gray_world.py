"""Gray World: the average reflectance of a scene is achromatic.

Estimate = mean of each channel over the kept pixels; ``general_cc(0, 1, 0)``
(1-pixel border and saturated pixels, max channel >= ``saturation_level``
3x3 dilated, removed, as in the reference code).  Negative pixels (noise)
count as ``|I|``, as ``general_cc.m``'s ``abs()``.  Computed in float64.

References
----------
G. Buchsbaum, "A spatial processor model for object colour perception",
J. Franklin Inst. 310(1), 1980.
"""

from __future__ import annotations

import numpy as np

from ccnord_usd.constancy.methods.general import general_cc


def gray_world(image: np.ndarray, mask: np.ndarray | None = None, *, saturation_level: float | None = 1.0) -> np.ndarray:
    """Gray World estimate (unit-norm RGB); see :func:`general_cc` for conventions."""
    return general_cc(image, 0, 1.0, 0.0, mask, saturation_level=saturation_level)
