"""The VTK backend's option checks, the ``black`` texture wrap, a stage without meshes, and its life cycle.

Real VTK (EGL/llvmpipe) on edited copies of the hand-written analytic plane.
"""

from __future__ import annotations

import numpy as np
import pytest

from render_backends.base import BackendError, RenderOptions
from render_backends.vtk_backend import VTKBackend
from tests.test_coverage_usd_scene import EXAMPLE, PLANE, _stage, _textured, _write_png

OPTS = RenderOptions(supersampling=1, resolution=(24, 16))


@pytest.fixture(scope="module")
def vtk():
    backend = VTKBackend()
    yield backend
    backend.close()


@pytest.mark.parametrize("options, words", [
    (RenderOptions(supersampling=1, resolution=(0, 16)), "bad resolution 0x16"),
    (RenderOptions(supersampling=1, resolution=(24, 16), extra={"light_samples": "many"}), "light_samples must be an integer, got 'many'"),
    (RenderOptions(supersampling=1, resolution=(24, 16), extra={"light_samples": "0"}), "light_samples must be at least 1, got 0"),
    (RenderOptions(supersampling=4, resolution=(4100, 8)), "16400x32 supersampled image exceeds 16384 pixels a side"),
])
def test_bad_options_are_refused(vtk, options, words):
    with pytest.raises(BackendError) as info:
        vtk.render(EXAMPLE, None, options)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_black_wrap_is_black_outside_the_texture_and_clamp_is_not(vtk, tmp_path):
    """Texture coordinates from -0.5 to 1.5 over the plane: the texture covers its middle quarter."""
    _write_png(tmp_path / "t.png", np.full((4, 4, 3), 200, np.uint8))
    images = {}
    for wrap in ("black", "clamp"):
        def edit(stage, wrap=wrap):
            _textured(stage, "../t.png", wrapS=("Token", wrap), wrapT=("Token", wrap), sourceColorSpace=("Token", "raw"))
            st = [(-0.5, -0.5), (1.5, -0.5), (1.5, 1.5), (-0.5, -0.5), (1.5, 1.5), (-0.5, 1.5)]
            stage.GetPrimAtPath(PLANE).GetAttribute("primvars:st").Set([tuple(map(float, x)) for x in st])

        images[wrap] = vtk.render(_stage(tmp_path / wrap, edit), None, RenderOptions(supersampling=1, resolution=(48, 32)))
    # the camera sees x, y in about [-1.54, 1.54] x [-1.03, 1.03] of the 4 x 4 plane; the texture lies on |x|, |y| < 1
    centre = (slice(12, 20), slice(20, 28))
    edge_columns = (slice(None), slice(0, 3))  # |x| > 1.35: outside the texture
    black, clamp = images["black"], images["clamp"]
    assert black[centre].min() > 0.05 and np.allclose(black[centre], clamp[centre], rtol=1e-6)
    assert black[edge_columns].max() == 0.0  # border colour (0, 0, 0, 0)
    assert clamp[edge_columns].min() > 0.0  # the edge texels repeated outwards


def test_a_stage_without_meshes_renders_black(vtk, tmp_path):
    img = vtk.render(_stage(tmp_path, lambda s: s.RemovePrim(PLANE)), None, OPTS)
    assert img.shape == (16, 24, 3) and img.dtype == np.float32 and not img.any()


def test_life_cycle_and_versions():
    with VTKBackend() as backend:
        from importlib.metadata import version

        versions = backend.versions()
        assert versions["backend"] == "vtk" and versions["vtk"] == version("vtk") and versions["usd-core"] == version("usd-core")
        backend.render(EXAMPLE, None, OPTS)
    with pytest.raises(BackendError, match="after close"):
        backend.render(EXAMPLE, None, OPTS)
