"""Shared fixtures: small generated datasets (real USD files on disk)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")

REPO = Path(__file__).resolve().parent.parent


def run_ccnord(*args: str, env: dict[str, str] | None = None, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    """Run the real ``ccnord`` CLI in a subprocess and capture its output."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    return subprocess.run([sys.executable, "-m", "ccnord_usd", *args], capture_output=True, text=True, env=full_env,
                          cwd=cwd, timeout=timeout)


@pytest.fixture(scope="session")
def small_dataset(tmp_path_factory) -> Path:
    """A generated dataset: 6 scenes, seed 11, 160x110 pixels."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe

    d = tmp_path_factory.mktemp("ds") / "dataset"
    generate_dataset(d, spec_from_recipe(11, 6, resolution=(160, 110)), quiet=True)
    return d
