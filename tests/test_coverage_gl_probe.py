"""The headless-EGL probe of the VTK backend (render_backends/vtk_backend/gl_probe.py) under real broken set-ups.

Each case runs in a fresh interpreter whose environment breaks one layer of the real EGL stack:
an unloadable ``libEGL.so.1`` first on the library path, no glvnd vendor file, no Mesa DRI driver.
The probe must name that layer, and the backend (and ``ccnord render-stage``) must refuse in one
line with the Debian packages, instead of crashing the interpreter in VTK.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from render_backends.vtk_backend.gl_probe import EGL_DEBIAN_PACKAGES, install_hint, probe_egl
from tests.conftest import REPO

EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"

PROBE = ("from render_backends.vtk_backend.gl_probe import probe_egl\n"
         "from render_backends.base import BackendError\n"
         "from render_backends.vtk_backend import VTKBackend\n"
         "print('PROBE', probe_egl())\n"
         "try:\n    VTKBackend()\nexcept BackendError as e:\n    print('ERR', e)\nelse:\n    print('NO ERROR')\n")


def _broken_env(tmp_path: Path, case: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["VTK_DEFAULT_OPENGL_WINDOW"] = "vtkEGLRenderWindow"
    if case == "no-library":
        lib = tmp_path / "lib"
        lib.mkdir()
        (lib / "libEGL.so.1").write_bytes(b"not a shared object")  # found first, cannot be loaded
        env["LD_LIBRARY_PATH"] = f"{lib}:{env.get('LD_LIBRARY_PATH', '')}".rstrip(":")
    elif case == "no-vendor":
        env["__EGL_VENDOR_LIBRARY_DIRS"] = str(tmp_path / "no_vendors")
        env.pop("__EGL_VENDOR_LIBRARY_FILENAMES", None)
    elif case == "no-driver":
        env["LIBGL_DRIVERS_PATH"] = str(tmp_path / "no_dri")
    return env


def test_the_probe_passes_here():
    """The test machine has headless EGL (bin/setup installs it): the probe finds a device."""
    assert probe_egl() is None


@pytest.mark.parametrize("case, words", [
    ("no-library", "libEGL.so.1 not found"),
    ("no-vendor", "no EGL device found"),
    ("no-driver", "no EGL device initialises (the Mesa DRI/llvmpipe driver is missing)"),
])
def test_each_broken_layer_is_named_and_the_backend_refuses_in_one_line(tmp_path, case, words):
    proc = subprocess.run([sys.executable, "-c", PROBE], env=_broken_env(tmp_path, case), capture_output=True, text=True,
                          timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    lines = dict(line.split(" ", 1) for line in proc.stdout.strip().splitlines())
    assert words in lines["PROBE"]
    assert lines["ERR"].startswith("vtk backend: no usable headless OpenGL/EGL driver (") and words in lines["ERR"]
    assert lines["ERR"].endswith(install_hint()) and all(p in lines["ERR"] for p in EGL_DEBIAN_PACKAGES)


def test_render_stage_without_a_driver_is_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "o.exr"
    proc = subprocess.run([sys.executable, "-m", "ccnord_usd", "render-stage", str(EXAMPLE), "-o", str(out), "--resolution", "16x12"],
                          env=_broken_env(tmp_path, "no-driver"), capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 2 and not out.exists()  # the set-up is the user's to fix: exit 2
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("ccnord")]
    assert len(errors) == 1 and "no usable headless OpenGL/EGL driver" in errors[0] and "apt-get install" in errors[0]
    assert "Traceback" not in proc.stderr
