"""The illuminant record shared by the catalogue, the stage writer and the backends."""

from __future__ import annotations

from dataclasses import dataclass

#: Variant names of the ``illuminant`` variant set, in order (26).
CANONICAL = "canonical"
CLUSTER_NAMES: tuple[str, ...] = tuple(f"cluster_{i:02d}" for i in range(18))
OFFCTC_NAMES: tuple[str, ...] = tuple(f"offctc_{i:02d}" for i in range(7))
VARIANT_NAMES: tuple[str, ...] = (CANONICAL, *CLUSTER_NAMES, *OFFCTC_NAMES)


@dataclass(frozen=True)
class Illuminant:
    """One illuminant of a scene, as one variant of the ``illuminant`` variant set.

    Attributes
    ----------
    name
        Variant name: ``canonical``, ``cluster_00`` .. ``cluster_17`` or ``offctc_00`` .. ``offctc_06``.
    family
        ``canonical``, ``cluster`` or ``offctc``.
    cluster
        Cluster index 0..17 for the cluster family, else -1.
    rgb
        Colour of the light in the project's linear rendering RGB (linear Rec.709
        primaries, D65 white), scaled so its largest channel is 1; canonical is (1, 1, 1).
    xy, uv
        CIE 1931 xy and CIE 1960 uv chromaticity of ``rgb``.
    cct, duv
        Correlated colour temperature (K) and signed Duv, or None where undefined.
    source
        Provenance: e.g. ``builtin-model:cluster_03`` or ``cube+:row 412``.
    """

    name: str
    family: str
    cluster: int
    rgb: tuple[float, float, float]
    xy: tuple[float, float]
    uv: tuple[float, float]
    cct: float | None
    duv: float | None
    source: str
