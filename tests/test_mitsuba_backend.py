"""The Mitsuba 3 backend (issue 15): closed form, VTK agreement, determinism, CLI, bad input."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from render_backends.base import BackendError, RenderOptions, available_backends, get_backend  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"
GENERATED = REPO / "stages" / "examples" / "dataset" / "stages" / "scene_00000.usda"


def _closed_form(width: int, height: int, sub: int = 8) -> np.ndarray:
    """Box-averaged closed form of the analytic plane (camera 3 m above, 35 mm lens, 36 mm aperture)."""
    ws, hs = width * sub, height * sub
    ys, xs = np.mgrid[0:hs, 0:ws].astype(np.float64)
    half_w = 0.5 * 36.0 / 35.0 * 3.0
    half_h = half_w * height / width
    x = ((xs + 0.5) / ws * 2 - 1) * half_w
    y = -((ys + 0.5) / hs * 2 - 1) * half_h
    closed = 0.8 / math.pi * float(np.float32(3.14159265)) / (1.0 + x**2 + y**2) ** 1.5
    return closed.reshape(height, sub, width, sub).mean(axis=(1, 3))


def test_registered_beside_vtk_and_blender():
    names = available_backends()
    assert {"vtk", "blender", "mitsuba", "mitsuba-spectral"} <= set(names)
    assert get_backend("mitsuba").name == "mitsuba" and get_backend("mitsuba-spectral").variant == "scalar_spectral"


@pytest.mark.parametrize("name, spread", [("mitsuba", 5e-3), ("mitsuba-spectral", 1e-1)])
def test_analytic_plane_matches_closed_form(name, spread):
    """Unbiased against the closed form; per-pixel spread from pixel-area (and, spectral, hero-wavelength) sampling
    at 64 samples: measured std 0.2 % (RGB) and 1.9 / 0.4 / 7.3 % (spectral r, g, b)."""
    backend = get_backend(name)()
    img = backend.render(EXAMPLE, None, RenderOptions(samples=64))
    assert img.dtype == np.float32 and img.shape == (64, 96, 3) and img.flags.c_contiguous
    expected = _closed_form(96, 64)
    for c in range(3):
        rel = img[..., c] / expected - 1.0
        assert rel.std() < spread, (name, c, rel.std())
        assert abs(rel.mean()) < 1e-3 + 4.0 * rel.std() / math.sqrt(rel.size), (name, c, rel.mean())
    backend.close()
    with pytest.raises(BackendError):
        backend.render(EXAMPLE, None, RenderOptions(samples=1))


@pytest.mark.parametrize("name, extra", [("mitsuba", {}), ("mitsuba-spectral", {"camera": "nikon-5100"})])
def test_renders_repeat_bit_for_bit_across_instances_and_threads(name, extra):
    a = get_backend(name)().render(EXAMPLE, "orange", RenderOptions(samples=8, resolution=(40, 30), threads=1, extra=extra))
    b = get_backend(name)().render(EXAMPLE, "orange", RenderOptions(samples=8, resolution=(40, 30), threads=2, extra=extra))
    assert a.tobytes() == b.tobytes()


def test_rgb_mitsuba_agrees_with_vtk_on_a_generated_stage():
    """Textured generated scene (19 meshes, soft shadows), direct light only: per-pixel statistics."""
    res = (96, 66)
    vtk_img = get_backend("vtk")().render(GENERATED, None, RenderOptions(supersampling=2, resolution=res))
    mts_img = get_backend("mitsuba")().render(GENERATED, None, RenderOptions(samples=16, resolution=res))
    lit = (vtk_img.max(-1) > 0.02) & (mts_img.max(-1) > 0.02)
    assert lit.mean() > 0.5
    rel = np.abs(mts_img - vtk_img)[lit] / vtk_img[lit]
    assert np.median(rel) < 0.01  # texture orientation, camera, radiometry agree
    ratio = mts_img[lit].mean(axis=0) / vtk_img[lit].mean(axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.01)


def test_render_stage_cli_and_bad_stage(tmp_path):
    from ccnord_usd.exr import read_exr

    out = tmp_path / "plane.exr"
    cmd = [sys.executable, "-m", "ccnord_usd", "render-stage", str(EXAMPLE), "--backend", "mitsuba", "-o", str(out),
           "--samples", "4", "--resolution", "48x32"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    rgb, header = read_exr(out)
    assert rgb.shape == (32, 48, 3) and rgb.min() > 0
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Xform \"Scene\" {}\n")
    res = subprocess.run([sys.executable, "-m", "ccnord_usd", "render-stage", str(bad), "--backend", "mitsuba", "-o",
                          str(tmp_path / "bad.exr")], capture_output=True, text=True)
    assert res.returncode == 2 and str(bad) in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad.exr").exists()
