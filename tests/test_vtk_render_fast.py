"""The banded steps of a VTK render (issue 9) give the bits of the whole-image steps they replace.

``lit_mask`` and ``shadowed_box_filter`` (render_backends/vtk_backend/backend.py) are checked
against the plain whole-image expressions written here, on values that include zeros, NaN,
infinities, negatives and penumbra fractions, with bands small enough to cut images at odd rows.
Real VTK + Embree renders are compared between one-row bands and one band for everything, both
for the supersampled shadow pre-pass (``shadows.PREPASS_BAND_PIXELS``) and the mask / filter
(``backend.BAND_PIXELS``), and the kept read-back buffers are checked not to leak one render
into the next.
"""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.rng import rng_for
from render_backends.base import RenderOptions
from render_backends.vtk_backend import backend as B
from render_backends.vtk_backend import shadows as S
from tests.test_vtk_backend import _shadow_stage


def _lit_like(shape: tuple[int, int], key: int) -> np.ndarray:
    """(H, W, 4) float32 read-back-like values: lit, black, covered or not, a few NaN/inf/negative."""
    g = rng_for(9, key, "test-vtk-render-fast")
    lit = g.uniform(0.0, 3.0, (*shape, 4)).astype(np.float32)
    lit[..., 3] = (g.uniform(size=shape) > 0.2).astype(np.float32)
    black = g.uniform(size=shape) < 0.3
    lit[black, :3] = 0.0
    specials = np.array([np.nan, np.inf, -1.0, -0.0, 1e-45], dtype=np.float32)
    idx = g.integers(0, lit.size, size=max(4, lit.size // 50))
    lit.reshape(-1)[idx] = specials[g.integers(0, specials.size, size=idx.size)]
    return lit


def _reference_box_filter(image: np.ndarray, f: int) -> np.ndarray:
    """The box filter as first written: one float64 accumulator for all channels, sub-images in row-major order."""
    if f == 1:
        return np.ascontiguousarray(image, dtype=np.float32)
    acc = np.zeros((image.shape[0] // f, image.shape[1] // f, image.shape[2]), dtype=np.float64)
    for a in range(f):
        for b in range(f):
            acc += image[a::f, b::f]
    acc /= f * f
    return acc.astype(np.float32)


def _vis_like(shape: tuple[int, int], key: int) -> np.ndarray:
    g = rng_for(9, key, "test-vtk-render-fast-vis")
    vis = np.where(g.uniform(size=shape) < 0.7, np.float32(1.0), np.float32(0.0)).astype(np.float32)
    pen = g.uniform(size=shape) < 0.1
    vis[pen] = (g.integers(0, 17, size=int(pen.sum())) / 16.0).astype(np.float32)
    return vis


@pytest.mark.parametrize("band_pixels", [1, 7, 64, 1 << 20])
@pytest.mark.parametrize("shape", [(1, 1), (3, 5), (12, 18), (31, 9)])
def test_lit_mask_is_the_whole_image_expression(monkeypatch, band_pixels, shape):
    monkeypatch.setattr(B, "BAND_PIXELS", band_pixels)
    lit = _lit_like(shape, shape[0] * 100 + shape[1])[::-1]  # a flipped view, as _grab returns
    want = (lit[..., 3] > 0.5) & ((lit[..., 0] + lit[..., 1] + lit[..., 2]) > 0)
    got = B.lit_mask(lit)
    assert got.dtype == bool and got.shape == shape
    assert np.array_equal(got, want)
    assert want.any() and not want.all() or min(shape) < 3


@pytest.mark.filterwarnings("ignore:invalid value encountered in multiply")
@pytest.mark.parametrize("band_pixels", [1, 40, 1 << 20])
@pytest.mark.parametrize("factor, out_shape", [(1, (5, 7)), (2, (6, 9)), (2, (1, 1)), (3, (7, 4)), (4, (3, 3))])
def test_shadowed_box_filter_is_the_product_then_box_filter_bit_for_bit(monkeypatch, band_pixels, factor, out_shape):
    monkeypatch.setattr(B, "BAND_PIXELS", band_pixels)
    shape = (out_shape[0] * factor, out_shape[1] * factor)
    lit = _lit_like(shape, factor * 1000 + out_shape[0])[::-1]
    vis = _vis_like(shape, factor * 1000 + out_shape[1])
    rgb = np.array(lit[..., :3])
    rgb *= vis[..., None]  # the former in-place product of the read-back
    want = _reference_box_filter(rgb, factor)
    got = B.shadowed_box_filter(lit, vis, factor)
    assert got.dtype == np.float32 and got.flags["C_CONTIGUOUS"] and got.shape == (*out_shape, 3)
    assert got.tobytes() == want.tobytes()  # NaN, -0.0 and inf included, bit for bit


@pytest.mark.filterwarnings("ignore:invalid value encountered")
@pytest.mark.parametrize("factor", [1, 2, 3])
@pytest.mark.parametrize("channels, dtype", [(3, np.float32), (1, np.float32), (4, np.float32), (3, np.float64), (2, np.uint16)])
def test_box_filter_channel_by_channel_is_the_former_filter_bit_for_bit(factor, channels, dtype):
    lit = _lit_like((6 * factor, 5 * factor), 77 * factor + channels)
    image = np.concatenate([lit, lit[..., :1] * 2], axis=2)[..., :channels]
    if np.issubdtype(dtype, np.integer):
        image = np.nan_to_num(np.abs(image) * 1000, posinf=60000).astype(dtype)
    else:
        image = image.astype(dtype)
    got = B.box_filter(image[::-1], factor)
    want = _reference_box_filter(image[::-1], factor)
    assert got.dtype == np.float32 and got.flags["C_CONTIGUOUS"] and got.shape == (6, 5, channels)
    assert got.tobytes() == want.tobytes()


def test_bands_cover_every_row_once_in_whole_blocks(monkeypatch):
    monkeypatch.setattr(B, "BAND_PIXELS", 50)
    for rows, width, factor in [(12, 7, 2), (9, 3, 3), (5, 100, 1), (8, 1000, 4)]:
        bands = list(B._bands(rows, width, factor))
        covered = np.concatenate([np.arange(rows)[b] for b in bands])
        assert np.array_equal(covered, np.arange(rows))
        assert all(b.start % factor == 0 and (b.stop - b.start) % factor == 0 for b in bands)


@pytest.fixture(scope="module")
def backend():
    b = B.VTKBackend()
    yield b
    b.close()


@pytest.mark.parametrize("radius, supersampling", [(0.1, 2), (0.0, 2), (0.1, 3), (0.1, 1)])
def test_renders_do_not_depend_on_the_band_sizes(backend, tmp_path, monkeypatch, radius, supersampling):
    stage = _shadow_stage(tmp_path, radius=radius)
    opts = RenderOptions(supersampling=supersampling)
    monkeypatch.setattr(S, "PREPASS_BAND_PIXELS", 1)  # one output row per pre-pass band
    monkeypatch.setattr(B, "BAND_PIXELS", 1)  # one block row per mask / filter band
    narrow = backend.render(stage, None, opts)
    monkeypatch.setattr(S, "PREPASS_BAND_PIXELS", 1 << 30)  # the whole image in one band
    monkeypatch.setattr(B, "BAND_PIXELS", 1 << 30)
    whole = backend.render(stage, None, opts)
    assert narrow.tobytes() == whole.tobytes()
    lit = whole[..., 0]
    assert (lit == 0).any()  # the shadow is there
    assert (lit > 0).mean() > 0.5


def test_kept_read_back_buffers_do_not_leak_between_renders(backend, tmp_path):
    soft = _shadow_stage(tmp_path / "soft", radius=0.1)
    hard = _shadow_stage(tmp_path / "hard", radius=0.0)
    opts = RenderOptions(supersampling=2)
    first = backend.render(soft, None, opts)
    other = backend.render(hard, None, opts)
    assert first.tobytes() != other.tobytes()
    again = backend.render(soft, None, opts)  # the same buffers, refilled
    assert again.tobytes() == first.tobytes()
    first.fill(-1.0)  # the returned image is the caller's own: writing it changes no later render
    assert backend.render(soft, None, opts).tobytes() == again.tobytes()


def _reference_frame(p: np.ndarray, c: np.ndarray, r: np.float32, offset: float):
    """The ray frame as first written, on (N, 3) points (einsum distance, column-wise axes)."""
    to_c = c[None, :] - p
    dist = np.sqrt(np.einsum("ij,ij->i", to_c, to_c))
    inv = np.float32(1.0) / np.maximum(dist, np.float32(1e-30))
    scale = np.float32(offset) * inv
    tfar = np.float32(1.0) - np.float32(2.0) * scale
    wd = to_c * inv[:, None]
    sign = np.where(wd[:, 2] >= 0, np.float32(1.0), np.float32(-1.0))
    aa = np.float32(-1.0) / (sign + wd[:, 2])
    bb = wd[:, 0] * wd[:, 1] * aa
    u = np.stack([(1.0 + sign * wd[:, 0] ** 2 * aa) * r, sign * bb * r, -sign * wd[:, 0] * r], axis=1)
    v = np.stack([bb * r, (sign + wd[:, 1] ** 2 * aa) * r, -wd[:, 1] * r], axis=1)
    return scale, tfar <= 0, np.maximum(tfar, np.float32(0.0)), u, v


@pytest.mark.filterwarnings("ignore:invalid value encountered", "ignore:divide by zero")
def test_component_major_ray_frames_and_rays_are_the_former_ones_bit_for_bit():
    g = rng_for(9, 1, "test-vtk-render-fast-frames")
    n = 200_000
    p = (g.normal(0.0, 3.0, (n, 3)) * np.exp(g.uniform(-12, 3, (n, 1)))).astype(np.float32)
    p[:50] = [0.5, -0.25, 2.0]  # at the light: distance 0
    p[50:100, :2] = [0.5, -0.25]  # straight below the light (the basis's sign switch)
    c = np.array([0.5, -0.25, 2.0], dtype=np.float32)
    r = np.float32(0.07)
    f = S._ray_frame(np.ascontiguousarray(p.T), c, r, 1e-3)
    scale, near, tfar, u, v = _reference_frame(p, c, r, 1e-3)
    for got, want in [(f.scale, scale), (f.near, near), (f.tfar, tfar), (f.u.T, u), (f.v.T, v)]:
        assert np.ascontiguousarray(got).tobytes() == np.ascontiguousarray(want).tobytes()

    # the rays handed to Embree: d = u*ox + v*oy + c - p, origin = d*scale + p, (N, 3) float32
    class Recorder:
        def occluded(self, origins, dirs, tf):
            self.seen = (origins.copy(), dirs.copy(), tf.copy())
            return np.zeros(origins.shape[0], dtype=bool)

    ox, oy = g.uniform(-1, 1, n).astype(np.float32), g.uniform(-1, 1, n).astype(np.float32)
    rec = Recorder()
    assert (S._cast(rec, np.ascontiguousarray(p.T), f.u, f.v, c, [(ox, oy)], f.scale, f.tfar) == 1).all()
    d = u * ox[:, None]
    d += v * oy[:, None]
    d += c[None, :]
    d -= p
    origins = d * scale[:, None]
    origins += p
    assert rec.seen[0].tobytes() == origins.tobytes() and rec.seen[1].tobytes() == d.tobytes()
    S._cast(rec, np.ascontiguousarray(p.T), None, None, c, [(0.0, 0.0)], f.scale, f.tfar)  # a point light
    d = c[None, :] - p
    assert rec.seen[1].tobytes() == d.tobytes() and rec.seen[0].tobytes() == (d * scale[:, None] + p).tobytes()


def test_versions_are_looked_up_once_and_handed_out_as_copies(backend):
    from importlib.metadata import version

    first = backend.versions()
    assert first["vtk"] == version("vtk") and first["numpy"] == version("numpy") and first["embreex"] == version("embreex")
    assert "gl_renderer" in first
    first["vtk"] = "tampered"
    again = B.VTKBackend().versions()  # another instance of the process: the same lookup
    assert again["vtk"] == version("vtk") and again == backend.versions()


def _look_at_matrices(eye, target, fov_deg: float, aspect: float, near: float = 0.1, far: float = 20.0):
    """(world -> NDC, projection) 4 x 4 float64 of an OpenGL perspective camera at ``eye`` looking at ``target``, z up."""
    e, t = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    fwd = (t - e) / np.linalg.norm(t - e)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    view = np.eye(4)
    view[:3, :3] = np.stack([right, up, -fwd])
    view[:3, 3] = -view[:3, :3] @ e
    f = 1.0 / np.tan(np.radians(fov_deg) / 2.0)
    proj = np.zeros((4, 4))
    proj[0, 0], proj[1, 1] = f / aspect, f
    proj[2, 2], proj[2, 3] = (far + near) / (near - far), 2.0 * far * near / (near - far)
    proj[3, 2] = -1.0
    return proj @ view, proj


@pytest.mark.parametrize("radius, y0", [(0.05, 0), (0.05, 3), (0.0, 2)])
def test_band_grid_pre_pass_is_the_per_pixel_pre_pass(radius, y0):
    """Positions, frames and probe rays for a whole band grid, then masked, equal the per-pixel path
    (gathered points, :func:`_ray_frame`, :func:`_cast` with the parity's rim probe), with real Embree."""
    from embreex import rtcore

    s, w, rows = 2, 23, 7
    sw, sh = w * s, (y0 + rows + 2) * s
    un = S.DepthUnprojector(*_look_at_matrices((0.2, -3.0, 2.0), (0.0, 0.0, 0.3), 45.0, sw / sh), sw, sh)
    g = rng_for(9, y0, "test-vtk-render-fast-prepass")
    depth = g.uniform(0.90, 0.999, (sh, sw)).astype(np.float32)
    cand = g.uniform(size=(rows, w)) < 0.8
    tris = g.uniform(-1.0, 1.0, (40, 3, 3)).astype(np.float32)
    tris[..., 2] = g.uniform(0.5, 1.5, (40, 3))  # occluders between the floor region and the light
    occ = S.OcclusionScene(rtcore.EmbreeDevice(), tris)
    c = np.array([0.3, 0.1, 2.5], dtype=np.float32)
    r = np.float32(radius)
    rim = S.probe_angle_offsets().astype(np.float32)
    band = depth[y0 * s:(y0 + rows) * s]
    got = S._prepass_fraction(occ, band[0::s, 0::s], cand, y0, s, un, c, r, rim, 1e-3)

    rr, cc = np.nonzero(cand)
    rr = rr + y0
    p = un.points(depth[rr * s, cc * s], rr * s, cc * s)
    f = S._ray_frame(p, c, r, 1e-3)
    q = (rr % 2) * 2 + cc % 2
    want = S._cast(occ, p, f.u, f.v, c, [(rim[q, 0], rim[q, 1])], f.scale, f.tfar).astype(np.float32)
    want[f.near] = 1.0
    assert got.tobytes() == want.tobytes()
    assert 0 < want.sum() < want.size  # some rays blocked, some not
    grid = un.grid_points(band[0::s, 0::s], slice(y0 * s, (y0 + rows) * s, s), slice(0, sw, s))
    assert grid[:, cand].tobytes() == p.tobytes()


@pytest.mark.parametrize("shape", [(1, 1), (4, 9), (23, 31)])
def test_vectors_where_is_boolean_indexing(shape):
    g = rng_for(9, shape[0], "test-vtk-render-fast-where")
    a = g.normal(size=(*shape, 3)).astype(np.float32)
    a.reshape(-1)[:3] = [np.nan, -0.0, np.inf]
    for mask in (g.uniform(size=shape) < 0.6, np.zeros(shape, dtype=bool), np.ones(shape, dtype=bool)):
        got = S._vectors_where(a, mask)
        assert got.shape == (int(mask.sum()), 3) and got.dtype == np.float32
        assert got.tobytes() == a[mask].tobytes()


def test_kept_probe_grid_is_all_nan_again_after_each_use(backend, tmp_path):
    stage = _shadow_stage(tmp_path, radius=0.1)
    first = backend.render(stage, None, RenderOptions(supersampling=1))  # s = 1: every shaded sub-pixel probes
    assert S._PROBE_GRIDS and np.isnan(S._PROBE_GRIDS[0]).all()
    assert not S._PROBE_GRID_LOCK.locked()
    with S._PROBE_GRID_LOCK:  # another user holds the kept grid: this render gets a fresh one, same bits
        assert backend.render(stage, None, RenderOptions(supersampling=1)).tobytes() == first.tobytes()
    assert np.isnan(S._PROBE_GRIDS[0]).all()
