"""Chromaticity diagram of a catalogue (CIE 1960 UCS, colour-science plotting on matplotlib).

Drawn: the spectral locus, the Planckian locus with iso-temperature lines (from
colour-science), the source illuminants coloured by cluster (the real members for
a ``files`` catalogue; draws from the model for the ``builtin`` one, since the
model holds no member), the 18 centroids labelled with their index, and the 7
off-locus lights labelled with their name (a thin line from the nominal
chromaticity to the rendered one where the gamut policy moved a light), and the
Rec.709 triangle.  All chromaticities read the triplets as linear Rec.709.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ccnord_usd.atomic import atomic_path
from ccnord_usd.illuminants import colorimetry
from ccnord_usd.illuminants.catalogue import Catalogue
from ccnord_usd.rng import rng_for

#: Model draws per cluster shown for a built-in catalogue.
DRAWS_PER_CLUSTER = 80


def source_points_uv(cat: Catalogue) -> tuple[np.ndarray, np.ndarray]:
    """(uv (n, 2), cluster index (n,)) of the points to scatter: members, or model draws."""
    if cat.kind == "files":
        uv = np.array([m.uv for members in cat.members for m in members], dtype=np.float64)
        lab = np.concatenate([np.full(len(members), j) for j, members in enumerate(cat.members)])
        return uv, lab
    rgbs = [cat.draw_cluster_rgb(rng_for(0, i, "illuminant-plot"))[0] for i in range(DRAWS_PER_CLUSTER)]
    rgb = np.concatenate(rgbs, axis=0)
    lab = np.tile(np.arange(len(cat.clusters)), DRAWS_PER_CLUSTER)
    return colorimetry.rgb_to_uv(rgb), lab


def plot_catalogue(cat: Catalogue, path: Path | str, dpi: int = 150) -> Path:
    """Write the chromaticity diagram of ``cat`` to ``path`` (PNG, written atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import colour.plotting as cp
    import matplotlib.pyplot as plt

    cp.colour_style()
    fig, ax = plt.subplots(figsize=(10, 7.5))
    cp.plot_planckian_locus_in_chromaticity_diagram_CIE1960UCS(
        illuminants=[],
        axes=ax,
        show=False,
        title=None,
    )
    uv, lab = source_points_uv(cat)
    cmap = plt.get_cmap("tab20")
    colours = [cmap(j % 20) for j in range(len(cat.clusters))]
    ax.scatter(uv[:, 0], uv[:, 1], s=3, c=[colours[j] for j in lab], alpha=0.7, linewidths=0, zorder=5,
               label="dataset illuminants" if cat.kind == "files" else "draws from the built-in model")
    cent = np.array([e["uv"] for e in cat.model["clusters"]])
    ax.scatter(cent[:, 0], cent[:, 1], s=40, c=colours, edgecolors="black", linewidths=0.8, zorder=6, label="cluster centroids")
    for j, (u, v) in enumerate(cent):
        ax.annotate(f"{j:02d}", (u, v), xytext=(4, 3), textcoords="offset points", fontsize=7, zorder=7)
    # Rec.709 triangle
    prim = colorimetry.rgb_to_uv(np.eye(3))
    tri = np.vstack([prim, prim[:1]])
    ax.plot(tri[:, 0], tri[:, 1], color="0.35", linewidth=0.8, linestyle="--", zorder=4, label="Rec.709 gamut")
    for o in cat.offctc:
        u, v = o.illuminant.uv
        if o.gamut_mapped:
            nu, nv = o.nominal_uv
            ax.plot([nu, u], [nv, v], color="black", linewidth=0.6, zorder=6)
            ax.scatter([nu], [nv], marker="x", s=25, color="black", zorder=7)
        ax.scatter([u], [v], marker="*", s=140, color=np.clip(o.illuminant.rgb, 0, 1), edgecolors="black", linewidths=0.8, zorder=8)
        ax.annotate(f"{o.illuminant.name} {o.label}", (u, v), xytext=(6, -10), textcoords="offset points", fontsize=7, zorder=9)
    ax.scatter([], [], marker="*", s=80, color="white", edgecolors="black", label="offctc lights (x: nominal, out of gamut)")
    ax.set_xlim(0.10, 0.47)
    ax.set_ylim(0.22, 0.40)
    ax.set_aspect("equal")
    src = "files: " + ", ".join(s.name for s in cat.files) if cat.kind == "files" else "built-in model"
    ax.set_title(f"CC-NORD illuminant catalogue ({src}), CIE 1960 UCS, triplets read as linear Rec.709", fontsize=10)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", bbox_inches="tight")
    plt.close(fig)
    return target
