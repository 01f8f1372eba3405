"""The illuminant cluster model (ccnord_usd/illuminants/model.py, build_model.py) without the shared data files.

A synthetic ``rgb`` source (seeded triplets, written as a real CSV file) is clustered by the real
code; the record is checked against statistics computed here from the pooled points, and the
build script's write / check / refuse paths run through its ``main``.  The built-in model is
tampered with to show that ``read_model`` names each problem.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants import build_model
from ccnord_usd.illuminants.loaders import read_source
from ccnord_usd.illuminants.model import (
    BUILTIN_MODEL_PATH,
    MODEL_FORMAT,
    compare_models,
    compute_model,
    model_sha256,
    model_to_json,
    read_model,
)
from ccnord_usd.illuminants.types import CLUSTER_NAMES


@pytest.fixture(scope="module")
def rgb_source(tmp_path_factory) -> Path:
    """150 distinct positive triplets of any scale, 10 of them repeated (rescaled: the same chromaticity)."""
    rng = np.random.default_rng(20)
    base = rng.uniform(0.05, 1.0, size=(150, 3)) * rng.uniform(0.5, 300.0, size=(150, 1))
    rows = np.vstack([base, base[:10] * 7.0])
    path = tmp_path_factory.mktemp("src") / "lights.csv"
    path.write_text("r,g,b\n# synthetic\n" + "".join(f"{float(r)!r},{float(g)!r},{float(b)!r}\n" for r, g, b in rows))
    return path


def test_the_model_of_a_source_holds_its_statistics(rgb_source):
    model, pooled, result = compute_model([read_source("rgb", rgb_source)], seed=3, n_init=2)
    assert model["format"] == MODEL_FORMAT and model["unique_illuminants"] == pooled.l1.shape[0] == 150  # repeats dropped
    clusters = model["clusters"]
    assert [c["name"] for c in clusters] == list(CLUSTER_NAMES)
    assert sum(c["members"] for c in clusters) == 150
    assert all(c["members_by_source"] == {"rgb": c["members"]} for c in clusters)
    ccts = [c["cct"] for c in clusters if c["cct"] is not None]
    assert ccts == sorted(ccts)  # ordered by ascending CCT of the centroid
    rg = pooled.l1[:, :2]
    for j, c in enumerate(clusters):  # centroid and covariance are the members' mean and covariance in rg
        members = rg[result.labels == j]
        assert members.shape[0] == c["members"]
        np.testing.assert_allclose(c["centroid_rg"], members.mean(axis=0), rtol=0, atol=1e-12)
        if members.shape[0] > 2:
            cov = np.asarray(c["covariance_rg"])
            assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) >= -1e-15)
            chol = np.asarray(c["cholesky_rg"])
            np.testing.assert_allclose(chol @ chol.T, cov, atol=1e-12)
            # the largest Mahalanobis distance of a member (the metric of the model's draws, L L^T)
            white = np.linalg.solve(chol, (members - np.asarray(c["centroid_rg"])).T)
            assert c["max_radius"] == pytest.approx(np.sqrt((white**2).sum(axis=0)).max(), rel=1e-6)
    src = model["sources"][0]
    assert (src["name"], src["rows"], src["unique"], src["file"]) == ("rgb", 160, 150, "lights.csv")


def test_build_script_writes_checks_and_refuses(rgb_source, tmp_path, capsys):
    out = tmp_path / "model.json"
    args = ["--source", f"rgb={rgb_source}", "--seed", "3", "--n-init", "2", "--out", str(out)]
    assert build_model.main(args) == 0
    written = read_model(out)
    assert out.read_text() == model_to_json(written)
    assert f"sha256 {model_sha256(written)}" in capsys.readouterr().out
    assert build_model.main([*args, "--check"]) == 0
    assert "reproduced" in capsys.readouterr().out
    tampered = json.loads(out.read_text())
    tampered["clusters"][4]["centroid_rg"][0] += 1e-6
    out.write_text(model_to_json(tampered))
    assert build_model.main([*args, "--check"]) == 1
    assert "clusters[4].centroid_rg[0]" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("r,g,b\n1,2,x\n")
    assert build_model.main(["--source", f"rgb={bad}", "--out", str(tmp_path / "m2.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("build_model: error: ") and "bad.csv" in err and not (tmp_path / "m2.json").exists()


def test_compare_models_tolerances_and_shapes():
    a = {"x": 1.0, "l": [1, 2], "clustering": {"scikit_learn": "1.0"}, "s": "a"}
    assert compare_models(a, {**a, "x": 1.0 + 1e-12, "clustering": {"scikit_learn": "9.9"}}) == []
    diffs = compare_models(a, {"x": 1.1, "l": [1, 2, 3], "clustering": {"scikit_learn": "1.0"}, "s": "b", "new": 0})
    text = "\n".join(diffs)
    assert "keys differ (['new'])" in text and "x: 1.0 != 1.1" in text and "l: length 2 != 3" in text and "s: 'a' != 'b'" in text
    assert compare_models({"x": 1.0}, {"x": "1.0"}) == ["x: 1.0 != '1.0'"]


def _tampered(tmp_path: Path, change) -> Path:
    model = json.loads(BUILTIN_MODEL_PATH.read_text())
    change(model)
    path = tmp_path / "m.json"
    path.write_text(json.dumps(model))
    return path


@pytest.mark.parametrize("change, words", [
    (lambda m: m.update(format="something else"), "not a 'ccnord-usd illuminant cluster model' file"),
    (lambda m: m.update(version=99), "model version 99, this program reads 1"),
    (lambda m: m["clusters"][2]["centroid_rg"].__setitem__(0, "x"), "clusters[2]: expected a finite number, got 'x'"),
    (lambda m: m["clusters"][2].update(members=0), "clusters[2]: members must be a positive integer"),
    (lambda m: m["clusters"][3]["covariance_rg"].pop(), "clusters[3]: centroid_rg must have 2 numbers"),
    (lambda m: m["clusters"][5].update(centroid_rg=[0.7, 0.4]), "clusters[5]: centroid_rg [0.7, 0.4] is not a positive chromaticity"),
    (lambda m: m["clusters"][1].pop("max_radius"), "not an illuminant cluster model (missing or bad field 'max_radius')"),
    (lambda m: m["clusters"].pop(), f"{len(CLUSTER_NAMES) - 1} clusters, expected {len(CLUSTER_NAMES)}"),
])
def test_read_model_names_each_problem(tmp_path, change, words):
    path = _tampered(tmp_path, change)
    with pytest.raises(InputError) as info:
        read_model(path)
    assert str(info.value).startswith(str(path)) and words in str(info.value)


def test_read_model_file_errors(tmp_path):
    with pytest.raises(InputError, match="cannot read the illuminant model"):
        read_model(tmp_path / "none.json")
    (tmp_path / "broken.json").write_text('{\n "format": \n')
    with pytest.raises(InputError) as info:
        read_model(tmp_path / "broken.json")
    assert str(info.value).startswith(f"{tmp_path / 'broken.json'}:3: not valid JSON")
    assert read_model()["format"] == MODEL_FORMAT  # the built-in model itself validates
