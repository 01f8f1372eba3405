"""The cluster model: what k-means over the unique illuminants gives, as a JSON-able record.

The built-in model (``ccnord_usd/data/illuminant_model.json``) is this record
computed by ``python -m ccnord_usd.illuminants.build_model`` from the three
datasets' files in ``../shared/data/illuminants/``.  It holds only statistics
(centroids, covariances, member counts); no bounding boxes or other order statistics, which would be
values of single rows, no row of the files.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import clustering, colorimetry
from ccnord_usd.illuminants.loaders import DUPLICATE_DECIMALS, SHARED_FILE_NAMES, PooledIlluminants, SourceTriplets
from ccnord_usd.illuminants.types import CLUSTER_NAMES

MODEL_FORMAT = "ccnord-usd illuminant cluster model"
MODEL_VERSION = 1
#: The committed built-in model.
BUILTIN_MODEL_PATH = Path(__file__).resolve().parent.parent / "data" / "illuminant_model.json"

ATTRIBUTION = (
    "Statistics computed by the ccnord-usd project from the ground-truth illuminants of Cube+ "
    "(Banic, Koscevic, Loncaric), the Recommended ColorChecker dataset (Hemrit, Finlayson et al.; "
    "reprocessed Gehler-Shi) and INTEL-TAU field images (Laakom et al.), as published in the "
    "repository OguzhanUlucan/HybridCC (commit c325134, Dataset/{cube,gehler,intel}/test_csv/test.csv) "
    "under CC BY-NC 4.0 (https://creativecommons.org/licenses/by-nc/4.0/). No row of those files is "
    "included here; only cluster centroids, covariances, member counts and values derived from them."
)


def shared_illuminant_dir() -> Path:
    """Folder of the shared dataset files: ``$CCNORD_ILLUMINANT_DIR`` or ``<repo>/../shared/data/illuminants``."""
    env = os.environ.get("CCNORD_ILLUMINANT_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "shared" / "data" / "illuminants"


def shared_sources(folder: Path | None = None) -> dict[str, Path] | None:
    """The three shared files as a ``sources`` mapping, or None where any is missing."""
    folder = shared_illuminant_dir() if folder is None else folder
    paths = {name: folder / fname for name, fname in SHARED_FILE_NAMES.items()}
    return paths if all(p.is_file() for p in paths.values()) else None


def _f(v: float) -> float | None:
    """JSON float: None for NaN / infinity."""
    v = float(v)
    return v if np.isfinite(v) else None


def build_model(
    pooled: PooledIlluminants,
    result: clustering.ClusterResult,
    seed: int,
    n_init: int,
) -> dict[str, Any]:
    """The model record of a clustering (only statistics; JSON-serialisable)."""
    import sklearn

    per_source: list[dict[str, int]] = []
    for j in range(len(result.clusters)):
        sel = pooled.source_index[result.labels == j]
        per_source.append({s.name: int(np.sum(sel == i)) for i, s in enumerate(pooled.sources)})
    unique_by_source = pooled.unique_per_source()
    centroids_rgb = np.stack([c.centroid_rgb for c in result.clusters])
    desc = colorimetry.describe_rgb(centroids_rgb)
    clusters = []
    for j, c in enumerate(result.clusters):
        clusters.append(
            {
                "name": CLUSTER_NAMES[j] if len(result.clusters) == len(CLUSTER_NAMES) else f"cluster_{j:02d}",
                "members": c.members,
                "members_by_source": per_source[j],
                "centroid_rg": list(c.centroid_rg),
                "covariance_rg": [list(r) for r in c.covariance_rg],
                "cholesky_rg": [list(r) for r in c.cholesky_rg],
                "std_rg": [float(np.sqrt(c.covariance_rg[0][0])), float(np.sqrt(c.covariance_rg[1][1]))],
                "max_radius": c.max_radius,
                "centroid_rgb": [float(v) for v in centroids_rgb[j]],
                "xy": [float(v) for v in desc["xy"][j]],
                "uv": [float(v) for v in desc["uv"][j]],
                "cct": _f(desc["cct_duv"][j, 0]),
                "duv": _f(desc["cct_duv"][j, 1]),
            }
        )
    return {
        "format": MODEL_FORMAT,
        "version": MODEL_VERSION,
        "attribution": ATTRIBUTION,
        "rendering_rgb": colorimetry.RENDERING_RGB,
        "interpretation": (
            "The datasets' triplets are camera-raw RGB of different cameras; as in the paper they are used as "
            "given. Clustering uses their rg chromaticity; for rendering and for xy/uv/CCT/Duv a triplet is read "
            "as linear Rec.709 (D65) RGB, scaled to a largest channel of 1."
        ),
        "clustering": {
            "space": clustering.SPACE,
            "definition": clustering.SPACE_DEFINITION,
            "k": len(result.clusters),
            "method": "scikit-learn KMeans, algorithm lloyd, init k-means++, single thread, points sorted",
            "random_state": int(seed),
            "n_init": int(n_init),
            "max_iter": clustering.MAX_ITER,
            "tol": clustering.TOL,
            "duplicate_decimals": DUPLICATE_DECIMALS,
            "order": "ascending CCT of the centroid (read as linear Rec.709)",
            "scikit_learn": sklearn.__version__,
            "inertia": result.inertia,
            "n_iter": result.n_iter,
        },
        "sources": [
            {
                "name": s.name,
                "file": s.path.name,
                "sha256": s.sha256,
                "rows": s.rows,
                "unique": unique_by_source[s.name],
                "normalisation": s.normalisation,
            }
            for s in pooled.sources
        ],
        "unique_illuminants": int(pooled.l1.shape[0]),
        "clusters": clusters,
    }


def model_sha256(model: Mapping[str, Any]) -> str:
    """SHA-256 of the model's canonical JSON (sorted keys, no whitespace)."""
    return hashlib.sha256(json.dumps(model, sort_keys=True, separators=(",", ":")).encode("utf-8")).hexdigest()


def model_to_json(model: Mapping[str, Any]) -> str:
    """The committed text form of a model (indented, key order kept, exact float repr)."""
    return json.dumps(model, indent=1, allow_nan=False) + "\n"


def _num(v: Any, where: str) -> float:
    if not isinstance(v, (int, float)) or isinstance(v, bool) or not np.isfinite(v):
        raise InputError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def model_clusters(model: Mapping[str, Any], where: str) -> tuple[clustering.ClusterStats, ...]:
    """The clusters of a model record, validated (raises InputError naming ``where``)."""
    try:
        entries = model["clusters"]
        out = []
        for j, e in enumerate(entries):
            w = f"{where}: clusters[{j}]"
            c = [_num(v, w) for v in e["centroid_rg"]]
            cov = [[_num(v, w) for v in row] for row in e["covariance_rg"]]
            ch = [[_num(v, w) for v in row] for row in e["cholesky_rg"]]
            members = e["members"]
            if not isinstance(members, int) or members < 1:
                raise InputError(f"{w}: members must be a positive integer")
            if len(c) != 2 or len(cov) != 2 or len(ch) != 2 or any(len(r) != 2 for r in cov + ch):
                raise InputError(f"{w}: centroid_rg must have 2 numbers and covariance_rg, cholesky_rg 2x2")
            if min(c[0], c[1], 1.0 - c[0] - c[1]) <= 0.0:
                raise InputError(f"{w}: centroid_rg {c} is not a positive chromaticity")
            out.append(
                clustering.ClusterStats(
                    index=j,
                    members=members,
                    centroid_rg=(c[0], c[1]),
                    covariance_rg=((cov[0][0], cov[0][1]), (cov[1][0], cov[1][1])),
                    cholesky_rg=((ch[0][0], 0.0), (ch[1][0], ch[1][1])),
                    max_radius=max(_num(e["max_radius"], w), 0.0),
                )
            )
    except (KeyError, TypeError) as exc:
        raise InputError(f"{where}: not an illuminant cluster model (missing or bad field {exc})") from None
    if len(out) != len(CLUSTER_NAMES):
        raise InputError(f"{where}: {len(out)} clusters, expected {len(CLUSTER_NAMES)}")
    return tuple(out)


def read_model(path: Path = BUILTIN_MODEL_PATH) -> dict[str, Any]:
    """Read and validate a model JSON file (InputError naming the file on any problem)."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read the illuminant model ({exc.strerror or exc})") from None
    try:
        model = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    if not isinstance(model, dict) or model.get("format") != MODEL_FORMAT:
        raise InputError(f"{path}: not a {MODEL_FORMAT!r} file")
    if model.get("version") != MODEL_VERSION:
        raise InputError(f"{path}: model version {model.get('version')!r}, this program reads {MODEL_VERSION}")
    model_clusters(model, str(path))
    return model


def compute_model(
    sources: Sequence[SourceTriplets],
    seed: int = clustering.DEFAULT_SEED,
    n_init: int = clustering.DEFAULT_N_INIT,
) -> tuple[dict[str, Any], PooledIlluminants, clustering.ClusterResult]:
    """Pool, de-duplicate and cluster the sources; return (model record, pooled points, clustering)."""
    from ccnord_usd.illuminants.loaders import pool_unique

    pooled = pool_unique(sources)
    what = ", ".join(str(s.path) for s in sources)
    result = clustering.kmeans_rg(pooled.l1, k=len(CLUSTER_NAMES), seed=seed, n_init=n_init, what=what)
    return build_model(pooled, result, seed, n_init), pooled, result


def compare_models(a: Mapping[str, Any], b: Mapping[str, Any], rel_tol: float = 1e-9, abs_tol: float = 1e-12) -> list[str]:
    """Differences between two model records (numbers within tolerance count as equal).

    ``clustering.scikit_learn`` (a version string) is not compared.
    """
    diffs: list[str] = []

    def walk(x: Any, y: Any, where: str) -> None:
        if where == "clustering.scikit_learn":
            return
        if isinstance(x, dict) and isinstance(y, dict):
            if set(x) != set(y):
                diffs.append(f"{where}: keys differ ({sorted(set(x) ^ set(y))})")
            for k in x:
                if k in y:
                    walk(x[k], y[k], f"{where}.{k}" if where else k)
        elif isinstance(x, list) and isinstance(y, list):
            if len(x) != len(y):
                diffs.append(f"{where}: length {len(x)} != {len(y)}")
            for i, (p, q) in enumerate(zip(x, y)):
                walk(p, q, f"{where}[{i}]")
        elif isinstance(x, float) or isinstance(y, float):
            if not (isinstance(x, (int, float)) and isinstance(y, (int, float))):
                diffs.append(f"{where}: {x!r} != {y!r}")
            elif abs(x - y) > max(abs_tol, rel_tol * max(abs(x), abs(y))):
                diffs.append(f"{where}: {x!r} != {y!r}")
        elif x != y:
            diffs.append(f"{where}: {x!r} != {y!r}")

    walk(a, b, "")
    return diffs
