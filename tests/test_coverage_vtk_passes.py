"""VTK intrinsic passes (render_backends/vtk_backend/passes.py): refusals, the split passes, and units.

Real VTK (EGL/llvmpipe) on the hand-written analytic plane: a camera 3 scene units above a 4 x 4
plane of albedo 0.8 whose view it fills, so depth, normals, ids and albedo have closed forms.
"""

from __future__ import annotations

import numpy as np
import pytest

from render_backends.base import BackendError, RenderOptions
from render_backends.vtk_backend import VTKBackend
from render_backends.vtk_backend.passes import render_passes
from tests.test_coverage_usd_scene import EXAMPLE, _stage

OPTS = RenderOptions(supersampling=1, resolution=(24, 16))


@pytest.fixture(scope="module")
def vtk():
    backend = VTKBackend()
    yield backend
    backend.close()


@pytest.mark.parametrize("options, names, words", [
    (OPTS, ("albedo", "glossy"), "no pass 'glossy'"),
    (RenderOptions(supersampling=0, resolution=(24, 16)), ("depth",), "supersampling must be a positive integer, got 0"),
    (RenderOptions(supersampling=1.5, resolution=(24, 16)), ("depth",), "got 1.5"),
    (RenderOptions(supersampling=1, resolution=(24, 0)), ("depth",), "bad resolution 24x0"),
])
def test_bad_requests_are_refused(vtk, options, names, words):
    with pytest.raises(BackendError) as info:
        render_passes(vtk, EXAMPLE, None, options, names)
    assert words in str(info.value) and "\n" not in str(info.value)


def test_a_closed_backend_renders_no_passes():
    backend = VTKBackend()
    backend.close()
    with pytest.raises(BackendError, match="after close"):
        render_passes(backend, EXAMPLE, None, OPTS, ("depth",))


def test_split_passes_are_the_colour_render_and_zero(vtk):
    colour = vtk.render(EXAMPLE, "orange", OPTS)
    only = render_passes(vtk, EXAMPLE, "orange", OPTS, ("indirect", "direct"))
    assert list(only) == ["indirect", "direct"]  # in the order asked for
    assert only["direct"].tobytes() == colour.tobytes()
    assert only["indirect"].shape == colour.shape and not only["indirect"].any()
    mixed = render_passes(vtk, EXAMPLE, "orange", OPTS, ("direct", "depth"))
    assert set(mixed) == {"direct", "depth"} and mixed["direct"].tobytes() == colour.tobytes()


@pytest.mark.parametrize("metres_per_unit", [1.0, 0.01])
def test_plane_passes_have_their_closed_forms_in_metres(vtk, tmp_path, metres_per_unit):
    from pxr import UsdGeom

    path = _stage(tmp_path, lambda s: UsdGeom.SetStageMetersPerUnit(s, metres_per_unit)) if metres_per_unit != 1.0 else EXAMPLE
    p = render_passes(vtk, path, None, OPTS)
    assert p["instance"].dtype == np.uint32 and np.all(p["instance"] == 1)  # the plane fills the view: one id
    # depth along the camera axis: the camera is 3 units above the plane, reported in metres
    np.testing.assert_allclose(p["depth"], 3.0 * metres_per_unit, rtol=1e-5)
    # camera looks straight down -Z: the plane's +Z normal is +Z in camera space too
    np.testing.assert_allclose(p["normals"], np.broadcast_to((0.0, 0.0, 1.0), p["normals"].shape), atol=1e-5)
    np.testing.assert_allclose(p["albedo"], 0.8, atol=1e-6)
    assert set(vtk.last_timings) >= {"read_stage_s", "albedo_s", "geometry_s", "triangles"}
