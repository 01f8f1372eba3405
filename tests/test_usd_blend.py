"""``ccnord export-blend``: the .blend renders (Cycles, bounces 0) within 1 % of the Blender backend's image."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.exr import read_exr
from render_backends.base import RenderOptions
from render_backends.blender_backend.backend import DEFAULT_PYTHON, BlenderBackend
from tests.conftest import REPO, run_ccnord

pytestmark = [pytest.mark.blender,
              pytest.mark.skipif(not DEFAULT_PYTHON.is_file(), reason="Blender venv absent (bin/setup creates it)")]

RENDER_BLEND = r"""
import sys, bpy
bpy.ops.wm.open_mainfile(filepath=sys.argv[-2])
scene = bpy.context.scene
scene.render.filepath = sys.argv[-1]
bpy.ops.render.render(write_still=True)
print("PROPS", scene["ccnord_variant"], scene["ccnord_bounces"], len(bpy.data.images), all(i.packed_file for i in bpy.data.images if i.source == "FILE"))
"""


def _render_blend(blend: Path, out: Path, tmp: Path) -> str:
    env = dict(os.environ, HOME=str(tmp / "home"), XDG_CONFIG_HOME=str(tmp / "home" / "c"), XDG_CACHE_HOME=str(tmp / "home" / "k"))
    r = subprocess.run([str(DEFAULT_PYTHON), "-c", RENDER_BLEND, str(blend), str(out)], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0 and out.is_file(), r.stdout[-2000:] + r.stderr[-2000:]
    return next(x for x in r.stdout.splitlines() if x.startswith("PROPS"))


def test_export_blend_renders_the_backends_image(tmp_path: Path) -> None:
    stage = REPO / "stages" / "examples" / "dataset" / "stages" / "scene_00000.usda"  # textured, soft shadows
    blend = tmp_path / "moved" / "scene.blend"
    r = run_ccnord("export-blend", str(stage), "--variant", "cluster_03", "-o", str(blend), "--samples", "16",
                   "--resolution", "48x33")
    assert r.returncode == 0, r.stderr
    props = _render_blend(blend, tmp_path / "from_blend.exr", tmp_path)
    _, variant, bounces, n_images, packed = props.split()
    assert variant == "cluster_03" and bounces == "0" and int(n_images) > 0 and packed == "True"
    with BlenderBackend() as backend:
        want = backend.render(stage, "cluster_03", RenderOptions(samples=16, resolution=(48, 33)))
    got, _ = read_exr(tmp_path / "from_blend.exr")
    assert got.shape == want.shape == (33, 48, 3)
    assert want.mean() > 1e-3
    rel = float(np.abs(got.astype(np.float64) - want).mean() / want.mean())
    print(f"export-blend: mean |blend - backend| / mean = {rel:.3e}")
    assert rel < 0.01, rel


def test_export_blend_bad_input(tmp_path: Path) -> None:
    plane = REPO / "stages" / "examples" / "plane_point_light.usda"
    r = run_ccnord("export-blend", str(plane), "-o", str(tmp_path / "x.usd"))
    assert r.returncode == 2 and ".blend" in r.stderr
    r = run_ccnord("export-blend", str(tmp_path / "none.usda"), "-o", str(tmp_path / "x.blend"))
    assert r.returncode == 2 and "no such stage" in r.stderr
    r = run_ccnord("export-blend", str(plane), "--variant", "nope", "-o", str(tmp_path / "x.blend"))
    assert r.returncode == 2 and "nope" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.blend").exists() and not list(tmp_path.glob(".tmp-*"))
