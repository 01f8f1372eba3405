"""The illuminant catalogue: built-in model draws, file-based clustering, determinism, records (synthetic data)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import VARIANT_NAMES, load_catalogue, parse_illuminant_sources
from ccnord_usd.illuminants import colorimetry as cm
from ccnord_usd.illuminants import model as model_mod
from ccnord_usd.illuminants.offctc import OFFCTC_DEFINITIONS


@pytest.fixture(scope="module")
def builtin():
    return load_catalogue()


def synthetic_triplets(n_blobs: int = 24, per_blob: int = 12, seed: int = 5) -> np.ndarray:
    """Positive triplets in blobs along a warm-to-cool curve, at random scales."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, n_blobs)
    centres = np.stack([0.45 - 0.3 * t, 0.40 + 0.05 * np.sin(3 * t)], axis=1)
    rg = (centres[:, None, :] + rng.normal(0, 0.008, (n_blobs, per_blob, 2))).reshape(-1, 2)
    l1 = np.concatenate([rg, 1 - rg.sum(1, keepdims=True)], axis=1)
    return l1 * rng.uniform(0.5, 3.0, (len(l1), 1))


def write_rgb(path: Path, rows: np.ndarray, header: bool = True) -> Path:
    text = ("r,g,b\n" if header else "") + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in rows)
    path.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------------ built-in model


def test_builtin_scene_illuminants_structure(builtin) -> None:
    ills = builtin.scene_illuminants(7, 3)
    assert tuple(i.name for i in ills) == VARIANT_NAMES and len(ills) == 26
    assert ills[0].family == "canonical" and ills[0].rgb == (1.0, 1.0, 1.0) and ills[0].cluster == -1
    assert [i.cluster for i in ills[1:19]] == list(range(18))
    assert all(i.family == "cluster" for i in ills[1:19]) and all(i.family == "offctc" for i in ills[19:])
    assert ills[0].cct == pytest.approx(6504, abs=1)  # D65
    for i in ills:
        assert max(i.rgb) == 1.0 and min(i.rgb) > 0.0
        np.testing.assert_allclose(i.xy, cm.rgb_to_xy(i.rgb), rtol=1e-12)
        np.testing.assert_allclose(i.uv, cm.rgb_to_uv(i.rgb), rtol=1e-12)
        assert all(type(v) is float for v in (*i.rgb, *i.xy, *i.uv))


def test_builtin_draws_deterministic_and_per_scene(builtin) -> None:
    a = builtin.scene_illuminants(7, 3)
    assert a == builtin.scene_illuminants(7, 3)
    assert a == load_catalogue().scene_illuminants(7, 3)  # a fresh catalogue draws the same
    b = builtin.scene_illuminants(7, 4)
    c = builtin.scene_illuminants(8, 3)
    for other in (b, c):
        assert all(x.rgb != y.rgb for x, y in zip(a[1:19], other[1:19]))
        assert a[19:] == other[19:] and a[0] == other[0]  # offctc and canonical are fixed


def test_builtin_draws_are_physical_and_follow_the_model(builtin) -> None:
    rgbs = []
    for i in range(400):
        rgb, fell_back = builtin.draw_cluster_rgb(np.random.default_rng(i))
        assert not fell_back.any()
        rgbs.append(rgb)
    rgb = np.stack(rgbs)  # (400, 18, 3)
    assert rgb.min() >= cm.MIN_CHANNEL - 1e-15 and np.all(rgb.max(axis=2) == 1.0)
    l1 = rgb / rgb.sum(axis=2, keepdims=True)
    for j, c in enumerate(builtin.clusters):
        d = l1[:, j, :2] - np.array(c.centroid_rg)
        z = np.linalg.solve(np.array(c.cholesky_rg), d.T)
        assert np.sqrt((z**2).sum(axis=0)).max() <= c.draw_radius + 1e-9  # truncated at the cluster's radius
        if c.members > 2:  # the sample mean is near the centroid (truncation is symmetric)
            assert np.abs(z.mean(axis=1)).max() < 0.25
            assert 0.3 < z.std(axis=1).min() and z.std(axis=1).max() < 1.1


def test_builtin_model_record_and_table(builtin) -> None:
    t = builtin.table()
    json.dumps(t, allow_nan=False)
    assert t["space"] == "rg" and len(t["clusters"]) == 18 and len(t["offctc"]) == 7
    for c in t["clusters"]:
        assert {"name", "centroid", "members", "spread"} <= set(c) and max(c["centroid"]) == 1.0
    assert sum(c["members"] for c in t["clusters"]) == t["unique_illuminants"]
    for o in t["offctc"]:
        assert {"name", "rgb", "cct", "duv", "uv", "xy"} <= set(o)
    rec = builtin.manifest_record()
    json.dumps(rec, allow_nan=False)
    assert rec["kind"] == "builtin" and rec["files"] == []
    assert rec["model"]["sha256"] == model_mod.model_sha256(model_mod.read_model())
    assert rec["clustering"] == {**rec["clustering"], "space": "rg", "k": 18, "random_state": 0, "n_init": 10}
    assert "attribution" in builtin.model and "CC BY-NC 4.0" in builtin.model["attribution"]


def test_offctc_lights(builtin) -> None:
    rows = builtin.table()["offctc"]
    assert [o["name"] for o in rows] == [f"offctc_{i:02d}" for i in range(7)]
    for o, (label, t, d) in zip(rows, OFFCTC_DEFINITIONS):
        assert o["label"] == label and min(o["rgb"]) >= cm.MIN_CHANNEL - 1e-15
        if not o["gamut_mapped"]:  # rendered as defined
            assert o["cct"] == pytest.approx(t, rel=1e-4) and o["duv"] == pytest.approx(d, abs=1e-5)
            np.testing.assert_allclose(o["uv"], o["nominal"]["uv"], atol=1e-12)
    assert [o["gamut_mapped"] for o in rows] == [True] + [False] * 6  # only the 1000 K light is outside Rec.709
    assert rows[0]["cct"] < 1200 and min(rows[0]["nominal"]["rgb"]) < 0
    assert rows[1]["cct"] > 99000
    assert all(abs(o["duv"]) >= 0.05 - 1e-6 for o in rows[2:])


def test_builtin_model_edge_cases(tmp_path: Path) -> None:
    model = model_mod.read_model()
    # a one-member cluster: every draw is its centroid
    model["clusters"][5]["max_radius"] = 0.0
    p = tmp_path / "m.json"
    p.write_text(model_mod.model_to_json(model))
    cat = load_catalogue(model_path=p)
    ills = [cat.scene_illuminants(1, i)[6] for i in range(5)]
    assert len({i.rgb for i in ills}) == 1 and ills[0].source.endswith("draw")
    np.testing.assert_allclose(ills[0].rgb, cm.max_normalise(model["clusters"][5]["centroid_rgb"]), rtol=1e-12)
    # corrupt or foreign model files are input errors naming the file
    p.write_text("{not json")
    with pytest.raises(InputError, match=rf"{p}:1: not valid JSON"):
        load_catalogue(model_path=p)
    bad = model_mod.read_model()
    bad["clusters"][2]["centroid_rg"] = [0.7, 0.5]
    p.write_text(model_mod.model_to_json(bad))
    with pytest.raises(InputError, match=r"clusters\[2\]: centroid_rg .* not a positive chromaticity"):
        load_catalogue(model_path=p)
    bad["clusters"] = bad["clusters"][:17]
    bad["clusters"][2]["centroid_rg"] = [0.3, 0.4]
    p.write_text(model_mod.model_to_json(bad))
    with pytest.raises(InputError, match="17 clusters, expected 18"):
        load_catalogue(model_path=p)


# ---------------------------------------------------------------------- from files


def test_files_catalogue_clusters_and_draws_members(tmp_path: Path) -> None:
    rows = synthetic_triplets()
    dup = np.concatenate([rows, rows[:40] * 2.5])  # 40 repeats at another scale
    p = write_rgb(tmp_path / "ill.csv", dup)
    cat = load_catalogue({"rgb": p})
    assert cat.kind == "files"
    assert sum(len(m) for m in cat.members) == len(rows) == cat.model["unique_illuminants"]
    assert all(len(m) >= 1 for m in cat.members)
    rec = cat.manifest_record()
    assert rec["kind"] == "files" and rec["files"][0]["path"] == str(p)
    assert rec["files"][0]["sha256"] == hashlib.sha256(p.read_bytes()).hexdigest() and rec["files"][0]["rows"] == len(dup)
    json.dumps(rec, allow_nan=False)
    json.dumps(cat.table(), allow_nan=False)
    member_rgb = [{m.rgb for m in ms} for ms in cat.members]
    seen = set()
    for i in range(30):
        ills = cat.scene_illuminants(2, i)
        assert tuple(x.name for x in ills) == VARIANT_NAMES
        for j, ill in enumerate(ills[1:19]):
            assert ill.rgb in member_rgb[j] and ill.cluster == j and ill.source.startswith("rgb:line ")
        seen.add(ills[1:19])
    assert len(seen) == 30 and cat.scene_illuminants(2, 4) == cat.scene_illuminants(2, 4)


def test_files_clustering_deterministic_and_row_order_free(tmp_path: Path) -> None:
    rows = synthetic_triplets(seed=9)
    (tmp_path / "other").mkdir()
    a = load_catalogue({"rgb": write_rgb(tmp_path / "a.csv", rows)})
    b = load_catalogue({"rgb": write_rgb(tmp_path / "other" / "a.csv", rows)})
    shuffled = rows[np.random.default_rng(1).permutation(len(rows))]
    c = load_catalogue({"rgb": write_rgb(tmp_path / "c.csv", shuffled, header=False)})
    assert a.model == b.model and a.model_sha256 == b.model_sha256
    assert a.model["clusters"] == c.model["clusters"]  # only the file hash differs
    # canonical cluster order: ascending centroid CCT
    ccts = [e["cct"] for e in a.model["clusters"]]
    assert ccts == sorted(ccts)
    # another k-means seed is allowed and recorded
    d = load_catalogue({"rgb": tmp_path / "a.csv"}, seed=3)
    assert d.manifest_record()["clustering"]["random_state"] == 3


def test_fewer_unique_illuminants_than_k(tmp_path: Path) -> None:
    rows = synthetic_triplets(n_blobs=17, per_blob=1)
    p = write_rgb(tmp_path / "few.csv", np.concatenate([rows, rows * 3.0]))  # 34 rows, 17 unique
    with pytest.raises(InputError, match=rf"{p}: 17 unique illuminant\(s\), k-means with k = 18 needs at least 18"):
        load_catalogue({"rgb": p})


def test_exactly_k_unique_illuminants_and_near_zero_channel(tmp_path: Path) -> None:
    rows = synthetic_triplets(n_blobs=18, per_blob=1)
    rows[0] = [1.0, 1e-12, 0.5]  # a near-zero channel: clustered as given, rendered >= MIN_CHANNEL
    cat = load_catalogue({"rgb": write_rgb(tmp_path / "k.csv", rows)})
    assert [len(m) for m in cat.members] == [1] * 18
    assert all(c.max_radius == 0.0 for c in cat.clusters)
    ills = cat.scene_illuminants(0, 0)
    assert all(min(i.rgb) >= cm.MIN_CHANNEL - 1e-15 for i in ills)
    assert cat.scene_illuminants(0, 1)[1:19] == ills[1:19]  # one member each: always the same


def test_pooling_several_sources(tmp_path: Path) -> None:
    rows = synthetic_triplets(seed=2)
    l2 = rows / np.linalg.norm(rows, axis=1, keepdims=True)
    cube = tmp_path / "cube.csv"
    cube.write_text("image,R,G,B\n" + "".join(f"c{i}.tiff,{float(a)!r},{float(b)!r},{float(c)!r}\n" for i, (a, b, c) in enumerate(l2[:150])))
    rec = tmp_path / "rec.csv"
    l1 = rows / rows.sum(1, keepdims=True)
    rec.write_text("path,Lr,Lg,Lb\n" + "".join(f"r{i}.png,{float(a)!r},{float(b)!r},{float(c)!r}\n" for i, (a, b, c) in enumerate(l1[100:])))
    cat = load_catalogue({"rec": rec, "cube+": cube})
    assert cat.model["unique_illuminants"] == len(rows)  # 50 rows in both files count once
    assert [s["name"] for s in cat.model["sources"]] == ["cube+", "rec"]
    assert [s["unique"] for s in cat.model["sources"]] == [150, len(rows) - 150]
    assert [s["normalisation"] for s in cat.model["sources"]] == ["L2", "L1"]


def test_bad_file_is_input_error(tmp_path: Path) -> None:
    p = tmp_path / "bad.csv"
    p.write_text("image,R,G,B\nx.tiff,0.1,0.2,0.3\ny.tiff,0.1,-0.2,0.3\n")
    with pytest.raises(InputError, match=rf"^{p}:3: column 3 is negative"):
        load_catalogue({"cube+": p})


def test_parse_illuminant_sources(tmp_path: Path) -> None:
    f = tmp_path / "a.csv"
    f.write_text("1,2,3\n")
    assert parse_illuminant_sources([f"cube+={f}", f"RGB={f}"]) == {"cube+": f, "rgb": f}
    assert parse_illuminant_sources([]) == {} and parse_illuminant_sources(None) == {}
    for bad, msg in (
        (["cube"], "expected NAME=PATH"),
        ([f"gehler={f}"], "unknown source 'gehler'"),
        ([f"rec={f}", f"rec={f}"], "given twice"),
        ([f"rec={tmp_path / 'no.csv'}"], "not found"),
        ([f"rec={tmp_path}"], "is a directory"),
    ):
        with pytest.raises(InputError, match=msg):
            parse_illuminant_sources(bad)
