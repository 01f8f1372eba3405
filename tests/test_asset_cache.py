"""The stage reader's per-process asset cache (render_backends/asset_cache.py) on real USD files.

Two real stages (copies of the example stage) reference one shared mesh layer (``.usdc``) and one
shared PNG texture, as generated datasets do.  What the cache returns is compared bit for bit with
a read that bypasses it (``cache=False``) and with the file decoded directly; the rewritten files are
real rewrites on disk.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from render_backends.asset_cache import AssetCache, file_identity
from render_backends.usd_scene import load_texture_pixels, read_scene
from tests.conftest import REPO

EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"
SHARED = "/Scene/Geometry/Shared"


def _png(path: Path, offset: int) -> None:
    """A 4x4 8-bit RGB PNG whose codes are ``(offset + 7 * i) % 256`` (rewritten atomically)."""
    from PIL import Image

    codes = ((offset + 7 * np.arange(48)) % 256).astype(np.uint8).reshape(4, 4, 3)
    tmp = path.with_suffix(".tmp.png")
    Image.fromarray(codes).save(tmp)
    os.replace(tmp, path)


def _mesh_layer(path: Path, lift: float) -> None:
    """A quad (two triangles, faceVarying normals and st) at height ``lift``, written as a new .usdc file."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    tmp = path.with_name("tmp_" + path.name)
    if tmp.exists():
        tmp.unlink()
    stage = Usd.Stage.CreateNew(str(tmp))
    mesh = UsdGeom.Mesh.Define(stage, "/Mesh")
    mesh.CreatePointsAttr(Vt.Vec3fArray([(-1, -1, lift), (1, -1, lift), (1, 1, lift), (-1, 1, lift)]))
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    mesh.CreateNormalsAttr(Vt.Vec3fArray([(0, 0.6, 0.8)] * 4))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
    st.Set(Vt.Vec2fArray([(0, 0), (1, 0), (1, 1), (0, 1)]))
    stage.SetDefaultPrim(mesh.GetPrim())
    stage.GetRootLayer().Save()
    del stage
    os.replace(tmp, path)


def _scene(folder: Path, name: str, shift: float) -> Path:
    """A copy of the example stage with ``Shared``: a reference to ``assets/quad.usdc``, moved by
    ``shift`` along x and textured with ``assets/tex.png``."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

    path = folder / name
    shutil.copyfile(EXAMPLE, path)
    stage = Usd.Stage.Open(str(path))
    prim = stage.DefinePrim(SHARED, "Mesh")
    prim.GetReferences().AddReference("./assets/quad.usdc")
    UsdGeom.Xformable(prim).AddTranslateOp().Set(Gf.Vec3d(shift, 0.0, 0.5))
    mat = UsdShade.Material.Define(stage, "/Scene/Looks/Tex")
    surf = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/PreviewSurface")
    surf.CreateIdAttr("UsdPreviewSurface")
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
    tex = UsdShade.Shader.Define(stage, "/Scene/Looks/Tex/Texture")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set("./assets/tex.png")
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
    tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(mat)
    stage.GetRootLayer().Save()
    return path


@pytest.fixture()
def dataset(tmp_path: Path) -> tuple[Path, Path, Path]:
    """(stage 1, stage 2, assets folder): two stages sharing one mesh layer and one texture."""
    assets = tmp_path / "assets"
    assets.mkdir()
    _png(assets / "tex.png", 3)
    _mesh_layer(assets / "quad.usdc", 0.0)
    return _scene(tmp_path, "s1.usda", 0.0), _scene(tmp_path, "s2.usda", 1.5), assets


def _shared(scene):
    return next(m for m in scene.meshes if m.path == SHARED)


def _assert_same_scene(a, b) -> None:
    """Every mesh array and texture of two reads of a stage, bit for bit."""
    assert [m.path for m in a.meshes] == [m.path for m in b.meshes]
    for x, y in zip(a.meshes, b.meshes):
        for name in ("positions", "normals", "st"):
            u, v = getattr(x, name), getattr(y, name)
            assert (u is None) == (v is None)
            if u is not None:
                assert u.dtype == v.dtype and u.shape == v.shape and u.tobytes() == v.tobytes(), (x.path, name)
        assert (x.material.texture is None) == (y.material.texture is None)
        if x.material.texture is not None:
            assert x.material.texture.pixels.tobytes() == y.material.texture.pixels.tobytes()


def test_second_stage_reuses_the_decoded_texture_and_mesh_arrays_bit_identically(dataset):
    s1, s2, assets = dataset
    cache = AssetCache(settle_ns=0)
    a1, a2 = read_scene(s1, cache=cache), read_scene(s2, cache=cache)
    assert cache.hits >= 3  # stage 2: the texture, the shared mesh's geometry and its st
    _assert_same_scene(a1, read_scene(s1, cache=False))
    _assert_same_scene(a2, read_scene(s2, cache=False))
    m1, m2 = _shared(a1), _shared(a2)
    assert m1.material.texture.pixels is m2.material.texture.pixels and m1.st is m2.st  # served, not re-read
    direct, _ = load_texture_pixels(str(assets / "tex.png"), "sRGB")
    assert m1.material.texture.pixels.tobytes() == direct.tobytes()
    # each stage's own transform: shifted by 1.5 along x, the same y and z
    np.testing.assert_array_equal(m2.positions[:, 0] - m1.positions[:, 0], 1.5)
    np.testing.assert_array_equal(m2.positions[:, 1:], m1.positions[:, 1:])
    np.testing.assert_allclose(m1.normals, np.tile([0.0, 0.6, 0.8], (6, 1)), atol=1e-7)


def test_shared_cached_arrays_are_read_only_and_each_stage_owns_its_positions(dataset):
    s1, s2, _ = dataset
    cache = AssetCache(settle_ns=0)
    read_scene(s1, cache=cache)
    mesh = _shared(read_scene(s2, cache=cache))
    for shared in (mesh.material.texture.pixels, mesh.st):
        with pytest.raises(ValueError):
            shared[0] = 0.0
    mesh.positions[0, 0] = 99.0  # the stage's own array: writable, and not what the next read returns
    assert _shared(read_scene(s2, cache=cache)).positions[0, 0] != 99.0


def test_a_rewritten_texture_is_decoded_again_even_with_its_old_mtime(dataset):
    s1, _, assets = dataset
    cache = AssetCache(settle_ns=0)
    tex = assets / "tex.png"
    before = _shared(read_scene(s1, cache=cache)).material.texture.pixels.copy()
    old = os.stat(tex)
    time.sleep(0.05)  # past the file system's timestamp tick, so the rewrite's ctime differs
    _png(tex, 100)
    os.utime(tex, ns=(old.st_atime_ns, old.st_mtime_ns))  # the same mtime as before
    after = _shared(read_scene(s1, cache=cache)).material.texture.pixels
    fresh, _ = load_texture_pixels(str(tex), "sRGB")
    assert after.tobytes() == fresh.tobytes() and after.tobytes() != before.tobytes()


def test_a_replaced_mesh_layer_is_read_again(dataset):
    s1, _, assets = dataset
    cache = AssetCache(settle_ns=0)
    before = _shared(read_scene(s1, cache=cache)).positions.copy()
    _mesh_layer(assets / "quad.usdc", 0.25)  # new content, a new inode
    scene = read_scene(s1, cache=cache)
    _assert_same_scene(scene, read_scene(s1, cache=False))
    np.testing.assert_array_equal(_shared(scene).positions[:, 2] - before[:, 2], 0.25)


def test_files_modified_just_now_are_read_but_not_cached(dataset):
    s1, _, assets = dataset
    assert file_identity(assets / "tex.png") is None  # written a moment ago (default settle time)
    assert file_identity(assets / "tex.png", now_ns=time.time_ns() + 10**10) is not None
    cache = AssetCache()
    _assert_same_scene(read_scene(s1, cache=cache), read_scene(s1, cache=False))
    assert len(cache) == 0 and cache.nbytes == 0


def test_the_byte_bound_evicts_the_least_recently_used(dataset):
    cache = AssetCache(max_bytes=100)
    cache.put("a", "A", 40)
    cache.put("b", "B", 40)
    assert cache.get("a") == "A"  # now b is the least recently used
    cache.put("c", "C", 40)
    assert "b" not in cache and cache.get("a") == "A" and cache.get("c") == "C" and cache.nbytes == 80
    cache.put("huge", "H", 101)  # larger than the bound: not stored, nothing evicted for it
    assert "huge" not in cache and len(cache) == 2
    # through the reader: room for the texture (4x4x3 float32 = 192 bytes) only, then a second texture
    s1, s2, assets = dataset
    small = AssetCache(max_bytes=200, settle_ns=0)
    read_scene(s1, cache=small)
    assert small.nbytes <= 200 and len(small) == 1
    _png(assets / "tex.png", 50)
    read_scene(s2, cache=small)
    assert small.nbytes <= 200 and len(small) == 1
    fresh, _ = load_texture_pixels(str(assets / "tex.png"), "sRGB")
    assert _shared(read_scene(s2, cache=small)).material.texture.pixels.tobytes() == fresh.tobytes()


def test_vtk_renders_through_the_process_cache_are_bit_identical_to_cold_reads(dataset):
    """A VTK render of stage 2 served from the process cache (stage 1 read first) equals its render
    with the cache emptied, byte for byte; the cache did serve it."""
    from render_backends.asset_cache import process_cache
    from render_backends.base import RenderOptions
    from render_backends.vtk_backend.backend import VTKBackend

    s1, s2, _ = dataset
    time.sleep(2.1)  # let the files settle (asset_cache.SETTLE_NS) so the process cache takes them
    cache = process_cache()
    cache.clear()
    options = RenderOptions(resolution=(48, 32), supersampling=2)
    with VTKBackend() as backend:
        backend.render(s1, None, options)
        hits = cache.hits
        warm = backend.render(s2, None, options)
        assert cache.hits >= hits + 3  # the texture, the shared mesh's geometry and its st
        cache.clear()
        cold = backend.render(s2, None, options)
    assert warm.tobytes() == cold.tobytes() and float(warm.max()) > 0
