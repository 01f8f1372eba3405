"""Generation speed-ups that must not change a byte (issue 9): worker processes share the pool's
textures through files, the parent of a chunked run does not import the scene builders, and the
stage writer's mean albedo is decoded through a table and cached per texture.  Real CLI, USD, PNG.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from tests.conftest import REPO, run_ccnord


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_two_workers_write_the_bytes_of_one_and_leave_no_shared_textures(tmp_path):
    """(bench: 20 scenes of seeds 1 and 2, generators 0.3.0 and 0.4.0, at 1400x965, against the code before.)"""
    out = {}
    for workers in (1, 2):
        d = tmp_path / f"w{workers}"
        if workers == 2:  # a killed chunked run's shared texture, wrong for this spec: removed, never read
            stale = d / "assets" / "textures" / ".tmp-pool-tex_0000.npy"
            stale.parent.mkdir(parents=True)
            np.save(stale, np.full((256, 256, 3), 7, np.uint8))
        r = run_ccnord("generate", str(d), "--scenes", "4", "--seed", "31", "--resolution", "64x44",
                       "--generator-version", "0.4.0", "--workers", str(workers), "-q")
        assert r.returncode == 0, r.stderr
        out[workers] = _tree(d)
    assert out[1] == out[2]
    assert not [rel for rel in out[2] if "/.tmp-" in rel or rel.startswith(".tmp-")]
    assert any(rel.startswith("assets/textures/tex_") for rel in out[2])


def test_a_shared_texture_is_read_back_not_built_again(tmp_path):
    from ccnord_usd.dataset import SHARED_TEXTURE_PREFIX, SharedTexturePool, remove_shared_textures, shared_texture_dir
    from ccnord_usd.scene.pool import AssetPool
    from ccnord_usd.spec import spec_from_recipe

    spec = spec_from_recipe(5, 3, resolution=(64, 44))
    folder = shared_texture_dir(tmp_path)
    first = SharedTexturePool(AssetPool(spec), folder)
    built = first.texture("tex_0003")
    assert np.array_equal(built, AssetPool(spec).texture("tex_0003"))  # what a plain pool builds
    assert (folder / f"{SHARED_TEXTURE_PREFIX}tex_0003.npy").is_file()
    # another worker reads the file: a marker written there comes back, so nothing was rebuilt
    marker = np.full_like(built, 7)
    np.save(folder / f"{SHARED_TEXTURE_PREFIX}tex_0004.npy", marker)
    second = SharedTexturePool(AssetPool(spec), folder)
    assert np.array_equal(second.texture("tex_0004"), marker)
    got = second.texture("tex_0003")
    assert got.dtype == np.uint8 and np.array_equal(got, built)
    assert second.texture("tex_0003") is got  # one array per texture and process
    assert second.texture_ids() == AssetPool(spec).texture_ids()  # the rest is the wrapped pool's
    remove_shared_textures(tmp_path)
    assert not list(folder.glob(f"{SHARED_TEXTURE_PREFIX}*"))


def test_a_chunked_generation_parent_does_not_import_the_scene_builders():
    code = ("import sys, ccnord_usd.cli.dataset, ccnord_usd.dataset, ccnord_usd.render.executor, ccnord_usd.manifest; "
            "print(sorted(m for m in sys.modules if m == 'trimesh' or m.startswith('ccnord_usd.scene.generate')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def _albedo_per_texel(rgb_u8: np.ndarray) -> tuple[float, float, float]:
    """IEC 61966-2-1 decoding of every texel, float64, mean, 6 decimals (the definition)."""
    c = np.asarray(rgb_u8, dtype=np.float64)[..., :3].reshape(-1, 3) / 255.0
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    mean = lin.mean(axis=0) if lin.shape[0] else np.zeros(3)
    return tuple(round(float(v), 6) for v in mean)


def test_mean_linear_albedo_by_table_equals_the_per_texel_decoding():
    from ccnord_usd.scene.pool import AssetPool
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.usd.stage_writer import mean_linear_albedo

    pool = AssetPool(spec_from_recipe(9, 2, resolution=(64, 44)))
    for t in pool.texture_ids()[:24]:
        tex = pool.texture(t)
        assert mean_linear_albedo(tex) == _albedo_per_texel(tex)
        assert mean_linear_albedo(tex) == _albedo_per_texel(tex)  # cached: the same answer
    rng = np.random.default_rng(3)
    for shape in [(0, 0, 3), (1, 1, 3), (5, 7, 4), (64, 3, 3)]:
        a = rng.integers(0, 256, shape, dtype=np.uint8)
        assert mean_linear_albedo(a) == _albedo_per_texel(a)
    assert mean_linear_albedo(np.full((2, 2, 3), 255, np.uint8)) == (1.0, 1.0, 1.0)
    assert mean_linear_albedo(np.full((2, 2, 3), 188.0)) == _albedo_per_texel(np.full((2, 2, 3), 188.0))  # not uint8
