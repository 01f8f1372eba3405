"""The 7 out-of-ordinary lights ``offctc_00`` .. ``offctc_06``.

The paper renders every scene under 7 lights "from the beginning and end and
also away from the color temperature curve" without listing them.  This project
defines them by a nominal (CCT, Duv): the two ends of the Planckian locus as far
as colour-science's CCT range goes (1000 K and 100000 K), and five lights well
off the locus (|Duv| >= 0.05, where no common benchmark has illuminants), spread
round the white point in hue:

===========  ============  =========  =======  ==================================================
name         label         CCT (K)    Duv      kind of light
===========  ============  =========  =======  ==================================================
offctc_00    locus-start   1000       0        start of the locus: deep amber, flame / very warm LED
offctc_01    locus-end     100000     0        end of the locus: deep blue, clear-sky-like
offctc_02    green         5000       +0.060   green: mercury vapour / poor fluorescent, green LED
offctc_03    magenta       5000       -0.060   magenta: red + blue LED mixtures
offctc_04    purple        12000      -0.080   purple: horticultural (grow-light) LEDs
offctc_05    cyan          12000      +0.050   cyan: aquarium / underwater, cyan LED
offctc_06    rose          2500       -0.050   rose/pink: retail (meat, bakery) display lights
===========  ============  =========  =======  ==================================================

The nominal uv is the Planckian point offset by Duv along the locus normal
(colour-science's ``CCT_to_uv_Ohno2013``).  Rec.709 cannot reproduce every one of
them: ``locus-start`` (like every Planckian light below 1910 K) lies
outside the triangle and has negative blue.  Such lights go through
:func:`ccnord_usd.illuminants.colorimetry.into_rendering_gamut` (desaturate
towards D65 along the straight xy line until the smallest channel is 1% of the
largest); the recorded xy, uv, CCT and Duv are those of the light as rendered,
and the nominal values are kept beside them in the catalogue table.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ccnord_usd.illuminants import colorimetry
from ccnord_usd.illuminants.types import OFFCTC_NAMES, Illuminant

#: (label, nominal CCT in K, nominal Duv) of offctc_00 .. offctc_06.
OFFCTC_DEFINITIONS: tuple[tuple[str, float, float], ...] = (
    ("locus-start", 1000.0, 0.0),
    ("locus-end", 100000.0, 0.0),
    ("green", 5000.0, 0.060),
    ("magenta", 5000.0, -0.060),
    ("purple", 12000.0, -0.080),
    ("cyan", 12000.0, 0.050),
    ("rose", 2500.0, -0.050),
)
OFFCTC_VERSION = 1


@dataclass(frozen=True)
class OffCtcLight:
    """One out-of-ordinary light: nominal definition and the light as rendered."""

    illuminant: Illuminant
    label: str
    nominal_cct: float
    nominal_duv: float
    nominal_uv: tuple[float, float]
    nominal_xy: tuple[float, float]
    nominal_rgb: tuple[float, float, float]
    gamut_mapped: bool


def _opt(v: float) -> float | None:
    return None if not np.isfinite(v) else float(v)


def make_offctc_lights(definitions: tuple[tuple[str, float, float], ...] = OFFCTC_DEFINITIONS) -> tuple[OffCtcLight, ...]:
    """Compute the lights from their (label, CCT, Duv) definitions (deterministic, no randomness)."""
    if len(definitions) != len(OFFCTC_NAMES):
        raise ValueError(f"need {len(OFFCTC_NAMES)} definitions, got {len(definitions)}")
    cd = np.array([[t, d] for _, t, d in definitions], dtype=np.float64)
    uv_nom = colorimetry.CCT_Duv_to_uv(cd)
    xy_nom = colorimetry.uv_to_xy(uv_nom)
    rgb_nom = colorimetry.xy_to_rgb(xy_nom)
    rgb, mapped = colorimetry.into_rendering_gamut(rgb_nom)
    desc = colorimetry.describe_rgb(rgb)
    out = []
    for i, (label, t, d) in enumerate(definitions):
        ill = Illuminant(
            name=OFFCTC_NAMES[i],
            family="offctc",
            cluster=-1,
            rgb=tuple(float(c) for c in rgb[i]),  # type: ignore[arg-type]
            xy=(float(desc["xy"][i, 0]), float(desc["xy"][i, 1])),
            uv=(float(desc["uv"][i, 0]), float(desc["uv"][i, 1])),
            cct=_opt(desc["cct_duv"][i, 0]),
            duv=_opt(desc["cct_duv"][i, 1]),
            source=f"offctc:{label} (nominal {t:g} K, Duv {d:+.3f})",
        )
        out.append(
            OffCtcLight(
                illuminant=ill,
                label=label,
                nominal_cct=float(t),
                nominal_duv=float(d),
                nominal_uv=(float(uv_nom[i, 0]), float(uv_nom[i, 1])),
                nominal_xy=(float(xy_nom[i, 0]), float(xy_nom[i, 1])),
                nominal_rgb=tuple(float(c) for c in rgb_nom[i]),  # type: ignore[arg-type]
                gamut_mapped=bool(mapped[i]),
            )
        )
    return tuple(out)
