"""The faster shadow pass (issue 9) gives the renders the former code gave, bit for bit.

The pieces that changed in render_backends/vtk_backend/shadows.py are checked against plain
definitions written here (brute-force 3 x 3 agreement, per-pixel eye distances), and whole real
VTK + Embree renders are compared between the sparse and the dense agreement test.
"""

from __future__ import annotations

import numpy as np
import pytest

from render_backends.base import RenderOptions
from render_backends.vtk_backend import shadows as S
from ccnord_usd.rng import rng_for
from tests.test_vtk_backend import _shadow_stage


def _brute_uniform(grid: np.ndarray) -> np.ndarray:
    """All finite values of each 3 x 3 neighbourhood equal (outside and NaN ignored), by loops."""
    h, w = grid.shape
    out = np.zeros((h, w), dtype=bool)
    for y in range(h):
        for x in range(w):
            vals = [grid[j, i] for j in range(max(0, y - 1), min(h, y + 2)) for i in range(max(0, x - 1), min(w, x + 2))
                    if not np.isnan(grid[j, i])]
            out[y, x] = bool(vals) and min(vals) == max(vals)
    return out


@pytest.mark.parametrize("shape", [(1, 1), (1, 7), (6, 1), (9, 13), (17, 10)])
def test_neighbourhood_uniform_matches_the_definition(shape):
    g = rng_for(4, shape[0] * 100 + shape[1], "test-shadows-uniform")
    grid = g.choice(np.array([0.0, 0.25, 1.0, np.nan], dtype=np.float32), size=shape, p=[0.4, 0.05, 0.4, 0.15])
    want = _brute_uniform(grid)
    assert np.array_equal(S._neighbourhood_uniform(grid), want)
    rows, cols = np.nonzero(np.ones(shape, dtype=bool))
    assert np.array_equal(S._uniform_at(grid, rows, cols), want[rows, cols])
    assert want.any() and not want.all() or min(shape) == 1


def test_block_eye_range_is_the_min_and_max_of_the_per_pixel_distances():
    from vtkmodules.vtkRenderingCore import vtkCamera

    cam = vtkCamera()
    cam.SetPosition(0.3, -2.0, 1.5)
    cam.SetFocalPoint(0.0, 0.5, 0.2)
    cam.SetViewAngle(40.0)
    cam.SetClippingRange(0.05, 30.0)
    w, h, s = 12, 8, 2
    proj = np.array([[cam.GetProjectionTransformMatrix(w / h, -1, 1).GetElement(i, j) for j in range(4)] for i in range(4)])
    full = np.array([[cam.GetCompositeProjectionTransformMatrix(w / h, -1, 1).GetElement(i, j) for j in range(4)] for i in range(4)])
    un = S.DepthUnprojector(full, proj, w * s, h * s)
    g = rng_for(4, 0, "test-shadows-depth")
    depth = g.uniform(0.0, 1.0, (h * s, w * s)).astype(np.float32)
    depth[0, 0] = 1.0  # background
    dist = un.eye_distance(depth).reshape(h, s, w, s)
    blocks = depth.reshape(h, s, w, s)
    lo, hi = un.block_eye_range(blocks.min(axis=(1, 3)), blocks.max(axis=(1, 3)))
    assert np.array_equal(lo, dist.min(axis=(1, 3)))
    assert np.array_equal(hi, dist.max(axis=(1, 3)))
    assert (hi > lo).all()


@pytest.fixture(scope="module")
def backend():
    from render_backends.vtk_backend import VTKBackend

    b = VTKBackend()
    yield b
    b.close()


@pytest.mark.parametrize("radius, supersampling", [(0.1, 2), (0.1, 1), (0.0, 2)])
def test_sparse_and_dense_agreement_tests_render_the_same_bits(backend, tmp_path, monkeypatch, radius, supersampling):
    stage = _shadow_stage(tmp_path, radius=radius)
    opts = RenderOptions(supersampling=supersampling)
    monkeypatch.setattr(S, "SPARSE_UNIFORM_FRACTION", 1.0)  # always the gathers
    sparse = backend.render(stage, None, opts)
    monkeypatch.setattr(S, "SPARSE_UNIFORM_FRACTION", 0.0)  # always the whole grid
    dense = backend.render(stage, None, opts)
    assert sparse.tobytes() == dense.tobytes()
    lit = sparse[..., 0]
    assert (lit == 0).any() or radius > 0  # a shadow is there (hard: fully dark pixels)
    if radius > 0:
        assert ((lit > 0.05 * lit.max()) & (lit < 0.95 * lit.max())).any()  # a penumbra was refined
