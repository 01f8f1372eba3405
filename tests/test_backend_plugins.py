"""A third render backend plugs in through the ``ccnord_usd.backends`` entry-point group, without touching the core."""

from __future__ import annotations

import os
import textwrap
from pathlib import Path

import numpy as np

from ccnord_usd.exr import read_exr
from tests.conftest import REPO, run_ccnord

PLUGIN = '''
"""A minimal third backend: every pixel is the composed light colour times its intensity / pi."""

import numpy as np


class LightColourBackend:
    name = "lightcolour"

    def render(self, stage_path, variant, options):
        from pxr import UsdLux
        from render_backends.base import open_stage_with_variant

        stage = open_stage_with_variant(stage_path, variant)
        light = next(UsdLux.SphereLight(p) for p in stage.Traverse() if p.IsA(UsdLux.SphereLight))
        colour = np.array(light.GetColorAttr().Get(), dtype=np.float32)
        value = colour * np.float32(light.GetIntensityAttr().Get() / np.pi)
        w, h = options.resolution or (8, 6)
        return np.ascontiguousarray(np.broadcast_to(value, (h, w, 3)), dtype=np.float32)

    def versions(self):
        return {"backend": self.name, "version": "1"}

    def close(self):
        pass
'''


def _install_plugin(folder: Path) -> dict[str, str]:
    folder.mkdir()
    (folder / "lightcolour_backend.py").write_text(textwrap.dedent(PLUGIN))
    dist = folder / "lightcolour_backend-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: lightcolour-backend\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[ccnord_usd.backends]\nlightcolour = lightcolour_backend:LightColourBackend\n")
    return {"PYTHONPATH": os.pathsep.join([str(folder), str(REPO), os.environ.get("PYTHONPATH", "")])}


def test_third_backend_is_found_listed_and_renders(tmp_path: Path) -> None:
    env = _install_plugin(tmp_path / "plugin")
    r = run_ccnord("render", "--list-backends", env=env)
    assert r.returncode == 0 and "lightcolour" in r.stdout and "vtk" in r.stdout, r.stdout + r.stderr
    out = tmp_path / "orange.exr"
    stage = REPO / "stages" / "examples" / "plane_point_light.usda"
    r = run_ccnord("render-stage", str(stage), "--backend", "lightcolour", "--variant", "orange", "-o", str(out),
                   "--resolution", "12x9", env=env)
    assert r.returncode == 0, r.stdout + r.stderr
    img, header = read_exr(out)
    assert img.shape == (9, 12, 3)
    expected = np.array([1.0, 0.6, 0.25], np.float32) * np.float32(3.14159265 / np.pi)
    np.testing.assert_allclose(img[0, 0], expected, rtol=1e-6)
    # without the plug-in on the path the name is unknown: a one-line error, exit 2
    r = run_ccnord("render-stage", str(stage), "--backend", "lightcolour", "-o", str(tmp_path / "x.exr"))
    assert r.returncode == 2 and "lightcolour" in r.stderr
