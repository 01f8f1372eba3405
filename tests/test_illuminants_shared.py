"""The real datasets' files in ../shared/data/illuminants/ (skipped where the folder is absent)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ccnord_usd.illuminants import load_catalogue
from ccnord_usd.illuminants import model as model_mod
from ccnord_usd.illuminants.build_model import main as build_main
from ccnord_usd.illuminants.build_model import rebuild
from ccnord_usd.illuminants.loaders import l1_normalise, read_sources

SOURCES = model_mod.shared_sources()
pytestmark = pytest.mark.skipif(
    SOURCES is None,
    reason=f"shared illuminant files not found in {model_mod.shared_illuminant_dir()} (set CCNORD_ILLUMINANT_DIR)",
)


@pytest.fixture(scope="module")
def files_catalogue():
    return load_catalogue(SOURCES)


def test_files_as_documented() -> None:
    files = read_sources(SOURCES)
    assert [(s.name, s.rows, s.normalisation) for s in files] == [
        ("cube+", 1707, "L2"),
        ("rec", 568, "L1"),
        ("intel-tau", 6062, "L2"),
    ]
    assert len(np.unique(files[2].raw, axis=0)) == 3276  # INTEL-TAU repeats (consecutive frames)


def test_rebuild_reproduces_the_committed_model() -> None:
    committed = model_mod.read_model()
    diffs = model_mod.compare_models(committed, rebuild())
    assert diffs == [], diffs[:5]
    assert build_main(["--check"]) == 0


def test_files_catalogue_matches_builtin(files_catalogue) -> None:
    builtin = load_catalogue()
    assert model_mod.compare_models(builtin.model, files_catalogue.model) == []
    assert files_catalogue.model["unique_illuminants"] == 5551
    rec = files_catalogue.manifest_record()
    assert rec["kind"] == "files" and [f["name"] for f in rec["files"]] == ["cube+", "rec", "intel-tau"]
    assert [f["sha256"] for f in rec["files"]] == [s["sha256"] for s in builtin.model["sources"]]
    ills = files_catalogue.scene_illuminants(0, 0)
    assert ills == files_catalogue.scene_illuminants(0, 0) and len(ills) == 26
    assert all(i.source.split(":")[0] in ("cube+", "rec", "intel-tau") for i in ills[1:19])


def test_committed_model_holds_no_row() -> None:
    """No number of the committed model equals a value, or an L1 / rg coordinate, of any row."""
    text = model_mod.BUILTIN_MODEL_PATH.read_text()
    numbers = []

    def walk(x):
        if isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list):
            for v in x:
                walk(v)
        elif isinstance(x, float):
            numbers.append(x)

    walk(json.loads(text))
    model_values = np.array(sorted(set(abs(v) for v in numbers)))
    row_values = []
    for s in read_sources(SOURCES):
        row_values += [s.raw.ravel(), l1_normalise(s.raw).ravel(), (s.raw / s.raw.max(1, keepdims=True)).ravel()]
    rows = np.unique(np.concatenate(row_values))
    rows = rows[(rows != 1.0) & (rows != 0.0)]  # every max-normalised row has a 1
    idx = np.clip(np.searchsorted(rows, model_values), 1, len(rows) - 1)
    nearest = np.minimum(np.abs(rows[idx] - model_values), np.abs(rows[idx - 1] - model_values))
    assert np.all(nearest > 1e-12 * np.maximum(model_values, 1e-300)), model_values[nearest <= 1e-12 * model_values]
    for s in read_sources(SOURCES):
        assert not any(label in text for label in s.labels[:50])
