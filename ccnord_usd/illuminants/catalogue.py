"""The illuminant catalogue: 26 illuminants per scene (canonical, 18 cluster draws, 7 off-locus lights).

Two kinds of catalogue, with the same interface:

``builtin``
    From the committed cluster model (no external file).  A scene's cluster
    illuminant is a draw from a 2-D normal in rg chromaticity with the cluster's
    centroid and covariance, truncated to the cluster's own Mahalanobis radius
    (at most 3), and to renderable colours (every channel at least 1% of the
    largest, after reading the triplet as linear Rec.709).
``files``
    From the datasets' files given by the user: the clustering is recomputed
    (deterministically) and a scene's cluster illuminant is one of the cluster's
    real unique members, drawn uniformly.

Either way the draws for (dataset seed, scene index) come from
``rng_for(dataset_seed, scene_index, "illuminant")`` and nothing else.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import clustering, colorimetry, model as model_mod
from ccnord_usd.illuminants.loaders import SOURCE_NAMES, SourceTriplets, read_sources
from ccnord_usd.illuminants.offctc import OFFCTC_VERSION, OffCtcLight, make_offctc_lights
from ccnord_usd.illuminants.types import CANONICAL, CLUSTER_NAMES, Illuminant
from ccnord_usd.rng import rng_for

#: RNG purpose of the per-scene cluster draws.
RNG_PURPOSE = "illuminant"
#: Candidates drawn per cluster and scene for the built-in model (first acceptable one is used).
N_CANDIDATES = 16
CATALOGUE_VERSION = 1


def _opt(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def _illuminants(
    names: Sequence[str], family: str, clusters: Sequence[int], rgb: NDArray[np.float64], sources: Sequence[str]
) -> list[Illuminant]:
    """Illuminant records for max-normalised, renderable ``rgb`` (n, 3)."""
    desc = colorimetry.describe_rgb(rgb)
    xy, uv, cd = desc["xy"].tolist(), desc["uv"].tolist(), desc["cct_duv"].tolist()
    out = []
    for i, name in enumerate(names):
        t, d = cd[i]
        out.append(
            Illuminant(
                name=name,
                family=family,
                cluster=int(clusters[i]),
                rgb=(float(rgb[i, 0]), float(rgb[i, 1]), float(rgb[i, 2])),
                xy=(xy[i][0], xy[i][1]),
                uv=(uv[i][0], uv[i][1]),
                cct=None if t != t else t,  # NaN -> None
                duv=None if d != d else d,
                source=sources[i],
            )
        )
    return out


def canonical_illuminant() -> Illuminant:
    """The canonical (white) light: rgb (1, 1, 1), i.e. D65 in the rendering RGB."""
    return _illuminants([CANONICAL], "canonical", [-1], np.ones((1, 3)), ["canonical: rendering white (D65)"])[0]


@dataclass
class Catalogue:
    """The illuminants of a dataset.  Build with :func:`load_catalogue`.

    Attributes
    ----------
    kind
        ``"builtin"`` or ``"files"``.
    model
        The cluster model record (committed JSON, or computed from the files).
    clusters
        The 18 clusters' statistics (rg chromaticity).
    offctc
        The 7 out-of-ordinary lights.
    canonical
        The canonical light.
    files
        The source files read (empty for ``builtin``).
    """

    kind: str
    model: dict[str, Any]
    clusters: tuple[clustering.ClusterStats, ...]
    offctc: tuple[OffCtcLight, ...]
    canonical: Illuminant
    files: tuple[SourceTriplets, ...] = ()
    model_path: Path | None = None
    #: files kind: per cluster, the members as Illuminant records.
    members: tuple[tuple[Illuminant, ...], ...] = ()
    #: files kind: per cluster, the members' rg chromaticities (for plots).
    members_rg: tuple[NDArray[np.float64], ...] = ()
    _model_sha256: str = field(default="", repr=False)
    _centroid_rg: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    _chol: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2, 2)), repr=False)
    _radius: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0), repr=False)
    _counts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64), repr=False)
    _fixed_tail: tuple[Illuminant, ...] = field(default=(), repr=False)
    _table: dict[str, Any] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._model_sha256 = model_mod.model_sha256(self.model)
        self._centroid_rg = np.array([c.centroid_rg for c in self.clusters], dtype=np.float64)
        self._chol = np.array([c.cholesky_rg for c in self.clusters], dtype=np.float64)
        self._radius = np.array([c.draw_radius for c in self.clusters], dtype=np.float64)
        self._counts = np.array([len(m) for m in self.members], dtype=np.int64)
        self._fixed_tail = tuple(o.illuminant for o in self.offctc)

    # ------------------------------------------------------------------ draws
    def draw_cluster_rgb(self, rng: np.random.Generator) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Built-in model draws: (18, 3) max-normalised rgb and which clusters fell back to the centroid.

        Each candidate is an exact draw of a 2-D standard normal conditioned on
        ``|z| <= R`` (R the cluster's draw radius): angle uniform, radius by the
        inverse CDF of the truncated Rayleigh law,
        ``r = sqrt(-2 ln(1 - u (1 - exp(-R^2 / 2))))``, mapped to rg by the
        cluster's centroid and Cholesky factor.  ``N_CANDIDATES`` candidates per
        cluster are always drawn (a fixed stream); the first whose channels are all
        at least ``MIN_CHANNEL`` of the largest is used, else (never seen for the
        built-in model) the centroid.  A one-member cluster (R = 0) gives its centroid.
        """
        u = rng.random((len(self.clusters), N_CANDIDATES, 2))
        tail = -np.expm1(-0.5 * self._radius**2)  # 1 - exp(-R^2/2), accurate for small R
        r = np.sqrt(-2.0 * np.log1p(-u[..., 0] * tail[:, None]))
        theta = 2.0 * np.pi * u[..., 1]
        z = np.stack([r * np.cos(theta), r * np.sin(theta)], axis=-1)
        rg = self._centroid_rg[:, None, :] + np.einsum("kij,knj->kni", self._chol, z)
        b = 1.0 - rg[..., 0] - rg[..., 1]
        l1 = np.concatenate([rg, b[..., None]], axis=-1)
        top = l1.max(axis=-1)
        ok = (l1.min(axis=-1) >= colorimetry.MIN_CHANNEL * top) & (top > 0)
        k = np.arange(len(self.clusters))
        first = np.argmax(ok, axis=1)
        found = ok[k, first]
        cent = np.concatenate([self._centroid_rg, 1.0 - self._centroid_rg.sum(axis=1, keepdims=True)], axis=1)
        chosen = np.where(found[:, None], l1[k, first], cent)
        rgb, _ = colorimetry.into_rendering_gamut(chosen)
        return rgb, ~found

    def scene_illuminants(self, dataset_seed: int, scene_index: int) -> tuple[Illuminant, ...]:
        """The 26 illuminants of one scene, in ``VARIANT_NAMES`` order.

        ``canonical``; ``cluster_00`` .. ``cluster_17`` (one draw per cluster from
        ``rng_for(dataset_seed, scene_index, "illuminant")``); ``offctc_00`` ..
        ``offctc_06`` (fixed).  Same arguments, same result (bit for bit).
        """
        rng = rng_for(dataset_seed, scene_index, RNG_PURPOSE)
        if self.kind == "files":
            pick = rng.integers(0, self._counts)
            drawn = [self.members[j][int(pick[j])] for j in range(len(self.clusters))]
        else:
            rgb, fell_back = self.draw_cluster_rgb(rng)
            srcs = [
                f"builtin-model:{n}" + (" centroid" if fb else " draw") for n, fb in zip(CLUSTER_NAMES, fell_back.tolist())
            ]
            drawn = _illuminants(CLUSTER_NAMES, "cluster", range(len(CLUSTER_NAMES)), rgb, srcs)
        return (self.canonical, *drawn, *self._fixed_tail)

    # --------------------------------------------------------------- records
    @property
    def model_sha256(self) -> str:
        return self._model_sha256

    def manifest_record(self) -> dict[str, Any]:
        """What the manifest stores so ``verify`` can rebuild the same catalogue (JSON-serialisable)."""
        clus = self.model["clustering"]
        rec: dict[str, Any] = {
            "catalogue_version": CATALOGUE_VERSION,
            "kind": self.kind,
            "files": [
                {
                    "name": s.name,
                    "path": str(s.path),
                    "sha256": s.sha256,
                    "rows": s.rows,
                    "normalisation": s.normalisation,
                }
                for s in self.files
            ],
            "model": {
                "version": self.model["version"],
                "sha256": self._model_sha256,
                "path": "ccnord_usd/data/illuminant_model.json" if self.kind == "builtin" else None,
                "unique_illuminants": self.model["unique_illuminants"],
            },
            "clustering": {
                "space": clus["space"],
                "k": clus["k"],
                "random_state": clus["random_state"],
                "n_init": clus["n_init"],
                "scikit_learn": clus["scikit_learn"],
            },
            "draw": {
                "rng_purpose": RNG_PURPOSE,
                "method": (
                    "uniform over the cluster's unique members"
                    if self.kind == "files"
                    else f"truncated normal in rg, {N_CANDIDATES} candidates, radius min(max member radius, "
                    f"{clustering.MAX_DRAW_RADIUS}), min channel {colorimetry.MIN_CHANNEL}"
                ),
            },
            "offctc_version": OFFCTC_VERSION,
            "rendering_rgb": colorimetry.RENDERING_RGB,
            "table_sha256": hashlib.sha256(
                json.dumps(self.table(), sort_keys=True, separators=(",", ":")).encode("utf-8")
            ).hexdigest(),
        }
        return rec

    def table(self) -> dict[str, Any]:
        """The illuminant table (JSON-serialisable): clusters and the 7 off-locus lights."""
        if self._table is None:
            clusters = []
            for c, e in zip(self.clusters, self.model["clusters"]):
                clusters.append(
                    {
                        "name": e["name"],
                        "centroid": list(e["centroid_rgb"]),
                        "centroid_rg": list(c.centroid_rg),
                        "members": c.members,
                        "members_by_source": dict(e.get("members_by_source", {})),
                        "spread": {
                            "std_rg": list(e["std_rg"]),
                            "covariance_rg": [list(r) for r in c.covariance_rg],
                            "max_radius": c.max_radius,
                        },
                        "xy": list(e["xy"]),
                        "uv": list(e["uv"]),
                        "cct": e["cct"],
                        "duv": e["duv"],
                    }
                )
            offctc = []
            for o in self.offctc:
                i = o.illuminant
                offctc.append(
                    {
                        "name": i.name,
                        "label": o.label,
                        "rgb": list(i.rgb),
                        "cct": i.cct,
                        "duv": i.duv,
                        "uv": list(i.uv),
                        "xy": list(i.xy),
                        "gamut_mapped": o.gamut_mapped,
                        "nominal": {
                            "cct": o.nominal_cct,
                            "duv": o.nominal_duv,
                            "uv": list(o.nominal_uv),
                            "xy": list(o.nominal_xy),
                            "rgb": list(o.nominal_rgb),
                        },
                    }
                )
            c0 = self.canonical
            self._table = {
                "source": self.kind,
                "space": self.model["clustering"]["space"],
                "space_definition": self.model["clustering"]["definition"],
                "rendering_rgb": colorimetry.RENDERING_RGB,
                "unique_illuminants": self.model["unique_illuminants"],
                "canonical": {"name": c0.name, "rgb": list(c0.rgb), "cct": c0.cct, "duv": c0.duv, "uv": list(c0.uv), "xy": list(c0.xy)},
                "clusters": clusters,
                "offctc": offctc,
            }
        return json.loads(json.dumps(self._table))  # a deep copy


def parse_illuminant_sources(values: Sequence[str] | None) -> dict[str, Path]:
    """Parse ``--illuminant-source NAME=PATH`` values into a ``sources`` mapping.

    NAME is one of ``cube+``, ``rec``, ``intel-tau``, ``rgb`` (case-insensitive);
    each may appear once; PATH must be an existing file.

    Raises
    ------
    InputError
        Missing ``=``, unknown or repeated name, missing file.
    """
    out: dict[str, Path] = {}
    for value in values or ():
        name, sep, path = str(value).partition("=")
        name = name.strip().lower()
        if not sep or not name or not path:
            raise InputError(f"--illuminant-source {value!r}: expected NAME=PATH with NAME one of {', '.join(SOURCE_NAMES)}")
        if name not in SOURCE_NAMES:
            raise InputError(f"--illuminant-source {value!r}: unknown source {name!r} (known: {', '.join(SOURCE_NAMES)})")
        if name in out:
            raise InputError(f"--illuminant-source {value!r}: source {name!r} given twice")
        p = Path(path)
        if p.is_dir():
            raise InputError(f"{p}: is a directory, expected an illuminant CSV file (from --illuminant-source {name}=...)")
        if not p.is_file():
            raise InputError(f"{p}: illuminant file not found (from --illuminant-source {name}=...)")
        out[name] = p
    return out


def load_catalogue(
    sources: Mapping[str, Path | str] | None = None,
    *,
    seed: int = clustering.DEFAULT_SEED,
    n_init: int = clustering.DEFAULT_N_INIT,
    model_path: Path | None = None,
) -> Catalogue:
    """Build the illuminant catalogue.

    Parameters
    ----------
    sources
        None or empty: the built-in model (no external file).  Otherwise a
        mapping from source name (``cube+``, ``rec``, ``intel-tau``, ``rgb``) to a
        file path: the files are read, pooled, de-duplicated and clustered.
    seed, n_init
        k-means ``random_state`` and ``n_init`` (files only; the built-in model
        was built with 0 and 10).
    model_path
        Another model JSON instead of the committed one (built-in kind only).

    Raises
    ------
    InputError
        A bad file (message names file and line), fewer than 18 unique illuminants, a bad model file.
    """
    offctc = make_offctc_lights()
    canonical = canonical_illuminant()
    if not sources:
        path = model_mod.BUILTIN_MODEL_PATH if model_path is None else Path(model_path)
        model = model_mod.read_model(path)
        return Catalogue(
            kind="builtin",
            model=model,
            clusters=model_mod.model_clusters(model, str(path)),
            offctc=offctc,
            canonical=canonical,
            model_path=path,
        )
    files = read_sources({k: Path(v) for k, v in sources.items()})
    model, pooled, result = model_mod.compute_model(files, seed=seed, n_init=n_init)
    rgb, _ = colorimetry.into_rendering_gamut(pooled.l1)
    provenance = [pooled.provenance(i) for i in range(pooled.l1.shape[0])]
    labels = result.labels.tolist()
    names = [CLUSTER_NAMES[j] for j in labels]
    all_members = _illuminants(names, "cluster", labels, rgb, provenance)
    rg = clustering.l1_to_rg(pooled.l1)
    members = tuple(tuple(m for m, lab in zip(all_members, labels) if lab == j) for j in range(len(CLUSTER_NAMES)))
    members_rg = tuple(rg[result.labels == j] for j in range(len(CLUSTER_NAMES)))
    return Catalogue(
        kind="files",
        model=model,
        clusters=result.clusters,
        offctc=offctc,
        canonical=canonical,
        files=files,
        members=members,
        members_rg=members_rg,
    )

