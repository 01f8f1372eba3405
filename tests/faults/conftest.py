"""Fixtures of the fault-injection suite: one tiny generated and rendered dataset, copied per test."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

#: Small on purpose: every test copies these folders.
SCENES = 2
SEED = 3
RESOLUTION = "48x34"


def cli(capsys, *argv: str) -> tuple[int, str, str]:
    """Run the real ``ccnord`` CLI in this process; (exit code, stdout, stderr)."""
    from ccnord_usd.cli import main

    capsys.readouterr()
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


def tree_digest(folder: Path, skip: tuple[str, ...] = ()) -> dict[str, str]:
    """``{relative path: SHA-256}`` of every file under ``folder``."""
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        rel = p.relative_to(folder).as_posix()
        if p.is_file() and not any(rel.startswith(s) for s in skip):
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def error_lines(err: str) -> list[str]:
    """stderr lines that are not progress bars."""
    return [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip() and "it/s]" not in ln and "s/it]" not in ln]


@pytest.fixture(scope="session")
def generated(tmp_path_factory) -> Path:
    """A generated dataset (no renders): stages, assets, manifest."""
    from ccnord_usd.cli import main

    d = tmp_path_factory.mktemp("faults") / "generated"
    assert main(["generate", str(d), "--scenes", str(SCENES), "--seed", str(SEED), "--resolution", RESOLUTION, "-q"]) == 0
    return d


@pytest.fixture(scope="session")
def rendered(tmp_path_factory, generated) -> Path:
    """The generated dataset rendered with VTK (canonical stored, the rest derived)."""
    from ccnord_usd.cli import main

    d = tmp_path_factory.mktemp("faults") / "rendered"
    shutil.copytree(generated, d)
    assert main(["render", str(d), "--workers", "1", "--json"]) == 0
    return d


@pytest.fixture()
def gen_copy(tmp_path, generated) -> Path:
    d = tmp_path / "ds"
    shutil.copytree(generated, d)
    return d


@pytest.fixture()
def ren_copy(tmp_path, rendered) -> Path:
    d = tmp_path / "ds"
    shutil.copytree(rendered, d)
    return d


@pytest.fixture(scope="session")
def hand_rendered(tmp_path_factory) -> Path:
    """Two hand-written one-light stages (tests/test_render_pipeline.py) rendered with VTK at 40x28:
    canonical stored, the other variants derived.  Faster than ``rendered``; copy it before changing it."""
    from ccnord_usd.render.pipeline import render_dataset
    from render_backends.base import RenderOptions
    from tests.test_render_pipeline import make_dataset

    root = make_dataset(tmp_path_factory.mktemp("faults") / "hand", 2)
    render_dataset(root, options=RenderOptions(supersampling=1, resolution=(40, 28)), workers=1, quiet=True)
    return root
