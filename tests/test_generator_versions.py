"""Generator versions: an older scene model still makes its datasets byte for byte.

``tests/data/generator_0.1.0_dataset.json`` holds the SHA-256 of every file of a small dataset made by the
first generator (commit cfb1b21, before generator versions were selectable), and
``tests/data/generator_0.2.0_dataset.json`` those of the same dataset made by generator 0.2.0 (commit
54cfa98, when 0.2.0 was the default), ``tests/data/generator_0.3.0_dataset.json`` by generator 0.3.0
(commit acfca7c, when 0.3.0 was the default), ``tests/data/generator_0.4.0_dataset.json`` by generator 0.4.0
(commit 5a97832, when 0.4.0 was the default), ``tests/data/generator_0.5.0_dataset.json`` by generator 0.5.0
(commit 5922873, when 0.5.0 was the default; six scenes, so the facing rule's re-composition is covered),
``tests/data/generator_0.6.0_dataset.json`` by generator 0.6.0 (the same command; scene 0, a close-up, draws other
textures than 0.5.0's).  Today's code, asked for any of these versions, must
reproduce each of those files exactly; new datasets record the newest version.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from pxr import Usd

from ccnord_usd.cli import main
from ccnord_usd.dataset import generate_dataset
from ccnord_usd.manifest import load_manifest
from ccnord_usd.spec import DatasetSpec, spec_from_recipe
from ccnord_usd.version import GENERATOR_VERSION, GENERATOR_VERSIONS, LEGACY_GENERATOR_VERSION

GOLDEN = Path(__file__).parent / "data" / "generator_0.1.0_dataset.json"
GOLDEN_0_2_0 = Path(__file__).parent / "data" / "generator_0.2.0_dataset.json"
GOLDEN_0_3_0 = Path(__file__).parent / "data" / "generator_0.3.0_dataset.json"
GOLDEN_0_4_0 = Path(__file__).parent / "data" / "generator_0.4.0_dataset.json"
GOLDEN_0_5_0 = Path(__file__).parent / "data" / "generator_0.5.0_dataset.json"
GOLDEN_0_6_0 = Path(__file__).parent / "data" / "generator_0.6.0_dataset.json"


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


def test_generator_0_1_0_reproduces_the_first_datasets_byte_for_byte(tmp_path: Path) -> None:
    golden = json.loads(GOLDEN.read_text())
    cmd = golden["command"]
    out = tmp_path / "d"
    rc = main(["generate", str(out), "--scenes", str(cmd["scenes"]), "--seed", str(cmd["seed"]),
               "--resolution", "{}x{}".format(*cmd["resolution"]), "--generator-version", LEGACY_GENERATOR_VERSION, "-q"])
    assert rc == 0
    assert _hashes(out) == golden["sha256"]


def test_generator_0_2_0_reproduces_its_datasets_byte_for_byte(tmp_path: Path) -> None:
    golden = json.loads(GOLDEN_0_2_0.read_text())
    cmd = golden["command"]
    out = tmp_path / "d"
    rc = main(["generate", str(out), "--scenes", str(cmd["scenes"]), "--seed", str(cmd["seed"]),
               "--resolution", "{}x{}".format(*cmd["resolution"]), "--generator-version", "0.2.0", "-q"])
    assert rc == 0
    assert _hashes(out) == golden["sha256"]
    assert "0.2.0" in GENERATOR_VERSIONS


def test_generator_0_3_0_reproduces_its_datasets_byte_for_byte(tmp_path: Path) -> None:
    golden = json.loads(GOLDEN_0_3_0.read_text())
    cmd = golden["command"]
    out = tmp_path / "d"
    rc = main(["generate", str(out), "--scenes", str(cmd["scenes"]), "--seed", str(cmd["seed"]),
               "--resolution", "{}x{}".format(*cmd["resolution"]), "--generator-version", "0.3.0", "-q"])
    assert rc == 0
    assert _hashes(out) == golden["sha256"]
    assert "0.3.0" in GENERATOR_VERSIONS and GENERATOR_VERSION != "0.3.0"  # no longer the default, still reproduced


@pytest.mark.parametrize(("version", "golden_path"), [("0.4.0", GOLDEN_0_4_0), ("0.5.0", GOLDEN_0_5_0), ("0.6.0", GOLDEN_0_6_0)])
def test_generator_0_4_0_and_later_reproduce_their_datasets_byte_for_byte(tmp_path: Path, version: str, golden_path: Path) -> None:
    golden = json.loads(golden_path.read_text())
    args = [str(golden["command"][k]) for k in ("scenes", "seed")]
    rc = main(["generate", str(tmp_path / "d"), "--scenes", args[0], "--seed", args[1], "-q",
               "--resolution", "x".join(str(v) for v in golden["command"]["resolution"]), "--generator-version", version])
    assert (rc, _hashes(tmp_path / "d")) == (0, golden["sha256"])
    assert GENERATOR_VERSIONS.index("0.4.0") < GENERATOR_VERSIONS.index("0.5.0") < GENERATOR_VERSIONS.index("0.6.0")  # older ones still reproduced


def test_a_manifest_without_generator_version_is_read_as_the_first_version() -> None:
    spec = spec_from_recipe(1, 2, generator_version=LEGACY_GENERATOR_VERSION)
    d = spec.to_json()
    assert "generator_version" not in d  # the form the first manifests have
    assert DatasetSpec.from_json(d).generator_version == LEGACY_GENERATOR_VERSION
    newer = spec_from_recipe(1, 2)
    assert newer.generator_version == GENERATOR_VERSION != LEGACY_GENERATOR_VERSION
    assert DatasetSpec.from_json(newer.to_json()) == newer


def test_new_datasets_record_their_generator_version_in_manifest_and_stages(tmp_path: Path) -> None:
    spec = spec_from_recipe(4, 1, resolution=(64, 44))
    generate_dataset(tmp_path / "d", spec, quiet=True)
    manifest = load_manifest(tmp_path / "d")
    assert manifest["generator"]["version"] == GENERATOR_VERSION
    assert manifest["spec"]["generator_version"] == GENERATOR_VERSION
    stage = Usd.Stage.Open(str(tmp_path / "d" / "stages" / "scene_00000.usda"))
    assert stage.GetPrimAtPath("/Scene").GetAttribute("ccnord:generatorVersion").Get() == GENERATOR_VERSION


def test_an_unknown_generator_version_is_bad_input(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["generate", str(tmp_path / "d"), "--scenes", "1", "--seed", "1", "--generator-version", "9.9.9", "-q"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "generator_version" in err[0] and "9.9.9" in err[0]
    assert not (tmp_path / "d").exists()
    assert GENERATOR_VERSIONS[-1] == GENERATOR_VERSION


def test_generation_does_not_depend_on_the_blas_thread_count(tmp_path: Path) -> None:
    """One BLAS thread (as on a 1-core machine or a Dask worker) makes the same bytes as the golden."""
    import os
    import subprocess
    import sys

    golden = json.loads(GOLDEN.read_text())
    cmd = golden["command"]
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    out = tmp_path / "d"
    subprocess.run([sys.executable, "-m", "ccnord_usd", "generate", str(out), "--scenes", str(cmd["scenes"]),
                    "--seed", str(cmd["seed"]), "--resolution", "{}x{}".format(*cmd["resolution"]),
                    "--generator-version", LEGACY_GENERATOR_VERSION, "-q"], check=True, env=env)
    assert _hashes(out) == golden["sha256"]


def test_the_default_generator_does_not_depend_on_the_blas_thread_count(tmp_path: Path) -> None:
    """The newest generator (chroma jitter, retexturing: more float64 matrix products) makes the same
    bytes with one BLAS thread as in this process."""
    import os
    import subprocess
    import sys

    args = ["generate", "--scenes", "3", "--seed", "11", "--resolution", "140x97", "-q"]
    assert main([args[0], str(tmp_path / "a"), *args[1:]]) == 0
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    subprocess.run([sys.executable, "-m", "ccnord_usd", args[0], str(tmp_path / "b"), *args[1:]], check=True, env=env)
    a, b = _hashes(tmp_path / "a"), _hashes(tmp_path / "b")
    assert a == b
    assert a != json.loads(GOLDEN_0_2_0.read_text())["sha256"]  # a new version: new bytes
    assert a != json.loads(GOLDEN_0_3_0.read_text())["sha256"]
    assert a != json.loads(GOLDEN_0_4_0.read_text())["sha256"]
