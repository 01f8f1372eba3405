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

The lights of :data:`OFFCTC_DEFINITIONS` are shipped as data
(``ccnord_usd/data/offctc_lights.json``), like the Planckian table: colour-science's
``CCT_to_uv_Ohno2013`` integrates Planck's law with a BLAS dot product, and OpenBLAS picks
its kernel from the CPU (``SkylakeX`` on an Intel Xeon with AVX-512, ``Haswell`` on an AMD EPYC
or where ``OPENBLAS_CORETYPE=Haswell`` is set), which changes the computed uv by up to 1e-9 and
so the rendered colours' last digits, and every stage's bytes. The shipped values are those
computed with the ``SkylakeX`` kernel (colour-science 0.4.7, numpy 2.4.6), the values every
dataset of generators 0.1.0-0.5.0 was made with; :func:`compute_offctc_lights` recomputes
them (``python -m ccnord_usd.illuminants.offctc --write`` rewrites the file).
"""

from __future__ import annotations

import functools
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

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

#: The shipped lights of :data:`OFFCTC_DEFINITIONS` (see the module docstring for why).
OFFCTC_LIGHTS_PATH = Path(__file__).resolve().parent.parent / "data" / "offctc_lights.json"
OFFCTC_LIGHTS_FORMAT = "ccnord-usd off-CTC lights"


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
    """The lights of ``definitions``: the shipped values for the project's own definitions, else computed.

    Parameters
    ----------
    definitions
        (label, nominal CCT in K, nominal Duv) of offctc_00 .. offctc_06.

    Returns
    -------
    tuple of OffCtcLight
        For :data:`OFFCTC_DEFINITIONS` the lights read from :data:`OFFCTC_LIGHTS_PATH` (the same bits
        on every machine); for other definitions :func:`compute_offctc_lights` (last digits depend on
        the BLAS kernel).
    """
    if tuple(definitions) == OFFCTC_DEFINITIONS:
        return shipped_offctc_lights()
    return compute_offctc_lights(definitions)


def _light_from_record(rec: dict) -> OffCtcLight:
    ill = dict(rec["illuminant"])
    for key in ("rgb", "xy", "uv"):
        ill[key] = tuple(float(v) for v in ill[key])
    fields = dict(rec)
    fields["illuminant"] = Illuminant(**ill)
    for key in ("nominal_uv", "nominal_xy", "nominal_rgb"):
        fields[key] = tuple(float(v) for v in fields[key])
    return OffCtcLight(**fields)


@functools.cache
def shipped_offctc_lights(path: Path = OFFCTC_LIGHTS_PATH) -> tuple[OffCtcLight, ...]:
    """The lights of :data:`OFFCTC_DEFINITIONS` as shipped in ``path`` (JSON; floats round-trip exactly).

    Raises
    ------
    ValueError
        The file is not this format, or its definitions are not :data:`OFFCTC_DEFINITIONS`.
    """
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if doc.get("format") != OFFCTC_LIGHTS_FORMAT or doc.get("offctc_version") != OFFCTC_VERSION:
        raise ValueError(f"{path}: not an off-CTC light table of version {OFFCTC_VERSION}")
    if tuple((str(a), float(b), float(c)) for a, b, c in doc["definitions"]) != OFFCTC_DEFINITIONS:
        raise ValueError(f"{path}: its definitions are not OFFCTC_DEFINITIONS")
    return tuple(_light_from_record(rec) for rec in doc["lights"])


def offctc_lights_document(lights: tuple[OffCtcLight, ...]) -> str:
    """The JSON text of :data:`OFFCTC_LIGHTS_PATH` for ``lights`` (sorted keys, exact float reprs)."""
    doc = {
        "format": OFFCTC_LIGHTS_FORMAT,
        "offctc_version": OFFCTC_VERSION,
        "computed_with": "compute_offctc_lights(), colour-science 0.4.7, numpy 2.4.6, OpenBLAS kernel SkylakeX",
        "definitions": [list(d) for d in OFFCTC_DEFINITIONS],
        "lights": [asdict(light) for light in lights],
    }
    return json.dumps(doc, indent=1, sort_keys=True, allow_nan=False) + "\n"


def compute_offctc_lights(definitions: tuple[tuple[str, float, float], ...] = OFFCTC_DEFINITIONS) -> tuple[OffCtcLight, ...]:
    """Compute the lights from their (label, CCT, Duv) definitions (no randomness; last digits BLAS-dependent)."""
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


if __name__ == "__main__":  # python -m ccnord_usd.illuminants.offctc [--write]
    text = offctc_lights_document(compute_offctc_lights())
    if "--write" in sys.argv[1:]:
        from ccnord_usd.atomic import atomic_write_bytes

        atomic_write_bytes(OFFCTC_LIGHTS_PATH, text.encode("utf-8"))
    else:
        sys.stdout.write(text)
