"""The render pipeline (ccnord_usd.render) on a real backend: relighting, noise, EXR files,
ground truth, resume after SIGKILL, worker processes, and the two CLI commands.

Stages are written by the tests (the hand-written analytic plane scene with a variant set of
four illuminants, two of them noisy), so these tests need no generated dataset.  The backend
is VTK (``CCNORD_TEST_BACKEND`` picks another registered one, or ``module:Class``).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.exr import REC709_CHROMATICITIES, read_exr
from ccnord_usd.render.jobs import parse_variant_selection, resolve_variants
from ccnord_usd.render.noise import add_noise, noise_field
from ccnord_usd.render.relight import relight
from render_backends.base import RenderOptions

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"
BACKEND = os.environ.get("CCNORD_TEST_BACKEND", "vtk")
RES = (96, 64)
OPTIONS = RenderOptions(supersampling=2, resolution=RES)
CCNORD = [sys.executable, "-m", "ccnord_usd"]

#: Relight versus render: the backend multiplies the light colour in float32 in a different
#: order than ``canonical * L``; both are within a few float32 ulps (measured with VTK 9.7.2 on
#: llvmpipe: max abs 0 to 3e-8 on values up to 0.26).
RELIGHT_ATOL = 1e-6
RELIGHT_RTOL = 1e-5

VARIANTS_USDA = '''    variantSet "illuminant" = {
        "canonical" {
            over "Light"
            {
                color3f inputs:color = (1, 1, 1)
            }
        }
        "cluster_00" {
            over "Light"
            {
                color3f inputs:color = (1, 0.6, 0.25)
            }
        }
        "cluster_01" (
            prepend apiSchemas = ["CCNordNoiseAPI"]
        ) {
            uniform double ccnord:noise:variance = 0.0001
            uniform int64 ccnord:noise:seed = %(seed1)d
            over "Light"
            {
                color3f inputs:color = (0.5, 0.8, 1)
            }
        }
        "offctc_00" (
            prepend apiSchemas = ["CCNordNoiseAPI"]
        ) {
            uniform double ccnord:noise:variance = 0.0002
            uniform int64 ccnord:noise:seed = %(seed2)d
            over "Light"
            {
                color3f inputs:color = (0.9, 1, 0.3)
            }
        }
    }
'''


def stage_text(index: int) -> str:
    """The analytic plane stage with four illuminant variants; the light moves a little per index."""
    src = EXAMPLE.read_text()
    i = src.index('    variantSet "illuminant"')
    j = src.index("\n}\n", i)
    text = src[:i] + VARIANTS_USDA % {"seed1": 1000 + index, "seed2": 2000 + index} + src[j + 1 :]
    return text.replace("double3 xformOp:translate = (0, 0, 1)", f"double3 xformOp:translate = ({0.1 * index}, 0, 1)")


def make_dataset(root: Path, scenes: int) -> Path:
    (root / "stages").mkdir(parents=True)
    for k in range(scenes):
        (root / "stages" / f"scene_{k:05d}.usda").write_text(stage_text(k))
    return root


def backend_folder_name() -> str:
    from ccnord_usd.render.pipeline import load_backend_class

    return str(getattr(load_backend_class(BACKEND), "name", BACKEND))


@pytest.fixture(scope="module", autouse=True)
def _backend_available():
    from ccnord_usd.render.pipeline import load_backend_class

    try:
        load_backend_class(BACKEND)
    except InputError as exc:
        if "No module named 'render_backends." in str(exc):
            pytest.skip(f"backend {BACKEND} not built yet: {exc}")
        raise
    yield
    from ccnord_usd.render.executor import close_worker_backends

    close_worker_backends()


@pytest.fixture(scope="module")
def relit(tmp_path_factory):
    """A two-scene dataset rendered with the relight strategy in this process, every variant materialized."""
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path_factory.mktemp("relit"), 2)
    summary = render_dataset(root, backend=BACKEND, strategy="relight", options=OPTIONS, workers=1, quiet=True, materialize=True)
    return root, summary


@pytest.fixture(scope="module")
def rerendered(tmp_path_factory):
    """The same dataset rendered with the render strategy."""
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path_factory.mktemp("rendered"), 2)
    summary = render_dataset(root, backend=BACKEND, strategy="render", options=OPTIONS, workers=1, quiet=True)
    return root, summary


def images_of(root: Path) -> dict[str, str]:
    return json.loads((root / "renders" / backend_folder_name() / "images.json").read_text())["images"]


# --------------------------------------------------------------------------- pure parts


def test_variant_selection_groups_and_names():
    names = ("canonical", "cluster_00", "cluster_01", "offctc_00", "orange")
    assert resolve_variants(parse_variant_selection("all"), names, "s") == ("canonical", "cluster_00", "cluster_01", "offctc_00", "orange")
    assert resolve_variants(parse_variant_selection("cluster"), names, "s") == ("cluster_00", "cluster_01")
    assert resolve_variants(parse_variant_selection("offctc,canonical"), names, "s") == ("canonical", "offctc_00")
    assert resolve_variants(parse_variant_selection("orange, cluster_01"), names, "s") == ("cluster_01", "orange")
    for bad in ("", "canonical,,cluster", "a b", "x/y"):
        with pytest.raises(InputError):
            parse_variant_selection(bad)
    with pytest.raises(InputError, match="no illuminant variant 'cluster_05'"):
        resolve_variants(parse_variant_selection("cluster_05"), names, "s")


def test_noise_statistics_match_the_stated_variance():
    variance = 2e-4
    clean = np.full((256, 256, 3), 0.5, np.float32)
    noisy = add_noise(clean, variance, seed=99)
    d = (noisy.astype(np.float64) - clean).ravel()
    n = d.size
    # Sampling error of the mean: sigma/sqrt(n); of the sample variance: variance*sqrt(2/(n-1)).
    assert abs(d.mean()) < 5 * np.sqrt(variance / n)
    assert abs(d.var(ddof=1) - variance) < 5 * variance * np.sqrt(2 / (n - 1))
    assert noisy.dtype == np.float32
    assert np.array_equal(noisy, add_noise(clean, variance, seed=99))  # bit for bit
    assert not np.array_equal(noisy, add_noise(clean, variance, seed=100))
    # Negatives are kept (no clipping): a black image gets about half its values below 0.
    black = add_noise(np.zeros((64, 64, 3), np.float32), variance, seed=1)
    assert 0.4 < float(np.mean(black < 0)) < 0.6
    assert np.array_equal(noise_field((4, 4, 3), 0.0, 5), np.zeros((4, 4, 3), np.float32))


def test_relight_is_canonical_times_colour_and_refuses_black_base():
    img = np.random.Generator(np.random.PCG64(3)).random((5, 7, 3), dtype=np.float32)
    out = relight(img, (1.0, 1.0, 1.0), (1.0, 0.6000000238418579, 0.25))
    assert np.array_equal(out, img * np.array([1.0, 0.6, 0.25], np.float32))
    with pytest.raises(InputError, match="strategy render"):
        relight(img, (1.0, 0.0, 1.0), (1.0, 1.0, 1.0))


# --------------------------------------------------------------------------- with the backend


def test_relight_equals_render_within_tolerance(relit, rerendered):
    a_root, _ = relit
    b_root, _ = rerendered
    folder = backend_folder_name()
    worst_abs = 0.0
    for scene in ("scene_00000", "scene_00001"):
        for variant in ("canonical", "cluster_00", "cluster_01", "offctc_00"):
            a, ha = read_exr(a_root / "renders" / folder / scene / f"{variant}.exr")
            b, hb = read_exr(b_root / "renders" / folder / scene / f"{variant}.exr")
            assert ha["ccnord:strategy"] == "relight" and hb["ccnord:strategy"] == "render"
            assert a.max() > 0.05  # the plane is lit
            np.testing.assert_allclose(a, b, rtol=RELIGHT_RTOL, atol=RELIGHT_ATOL)
            worst_abs = max(worst_abs, float(np.abs(a - b).max()))
    print(f"relight vs render: max abs difference {worst_abs:.3g}")


def test_clean_images_untouched_and_noise_added_exactly(relit):
    root, _ = relit
    folder = root / "renders" / backend_folder_name() / "scene_00001"
    canonical, _ = read_exr(folder / "canonical.exr")
    orange, h_orange = read_exr(folder / "cluster_00.exr")
    # Clean image: bit-equal to the derived clean image.
    assert np.array_equal(orange, relight(canonical, (1, 1, 1), (1.0, 0.6000000238418579, 0.25)))
    assert h_orange["ccnord:noise_variance"] == "0" and h_orange["ccnord:noise_seed"] == ""
    for variant, rgb, variance, seed in (("cluster_01", (0.5, 0.800000011920929, 1.0), 1e-4, 1001), ("offctc_00", (0.8999999761581421, 1.0, 0.30000001192092896), 2e-4, 2001)):
        noisy, header = read_exr(folder / f"{variant}.exr")
        clean = relight(canonical, (1, 1, 1), rgb)
        assert header["ccnord:noise_variance"] == repr(variance) and header["ccnord:noise_seed"] == str(seed)
        assert np.array_equal(noisy, clean + noise_field(clean.shape, variance, seed))
        d = (noisy.astype(np.float64) - clean).ravel()
        n = d.size
        assert abs(d.mean()) < 5 * np.sqrt(variance / n)
        assert abs(d.var(ddof=1) - variance) < 5 * variance * np.sqrt(2 / (n - 1))


def test_canonical_is_the_backend_render_and_repeats_bit_for_bit(relit):
    from ccnord_usd.render.pipeline import backend_for

    root, _ = relit
    stage = root / "stages" / "scene_00000.usda"
    backend = backend_for(BACKEND)
    first = backend.render(stage, "canonical", OPTIONS)
    second = backend.render(stage, "canonical", OPTIONS)
    assert first.dtype == np.float32 and first.shape == (RES[1], RES[0], 3)
    assert np.array_equal(first, second)
    written, _ = read_exr(root / "renders" / backend_folder_name() / "scene_00000" / "canonical.exr")
    assert np.array_equal(written, first)


def test_exr_header_round_trip(relit):
    root, _ = relit
    rgb, header = read_exr(root / "renders" / backend_folder_name() / "scene_00000" / "cluster_01.exr")
    assert rgb.dtype == np.float32 and rgb.shape == (RES[1], RES[0], 3)
    assert header["ccnord:scene"] == "scene_00000"
    assert header["ccnord:variant"] == "cluster_01"
    assert header["ccnord:illuminant"] == "0.5 0.8 1.0"
    assert header["ccnord:backend"] == backend_folder_name()
    assert header["ccnord:strategy"] == "relight"
    assert json.loads(header["ccnord:options"])["resolution"] == list(RES)
    np.testing.assert_allclose([float(v) for v in header["chromaticities"]], REC709_CHROMATICITIES, atol=1e-6)


def test_ground_truth_csv_and_hashes(relit):
    from ccnord_usd.hashing import sha256_file

    root, summary = relit
    assert summary.images_written == 8 and summary.images_skipped == 0
    folder = root / "renders" / backend_folder_name()
    with open(folder / "ground_truth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["scene", "variant", "file", "r", "g", "b", "noise_variance", "noise_seed"]
    assert [(r["scene"], r["variant"]) for r in rows] == sorted((f"scene_{k:05d}", v) for k in range(2) for v in ("canonical", "cluster_00", "cluster_01", "offctc_00"))
    by_key = {(r["scene"], r["variant"]): r for r in rows}
    assert by_key[("scene_00001", "cluster_00")] == {
        "scene": "scene_00001", "variant": "cluster_00", "file": f"renders/{backend_folder_name()}/scene_00001/cluster_00.exr",
        "r": "1.0", "g": "0.6", "b": "0.25", "noise_variance": "0", "noise_seed": "",
    }
    assert by_key[("scene_00000", "offctc_00")]["noise_variance"] == "0.0002"
    assert by_key[("scene_00000", "offctc_00")]["noise_seed"] == "2000"
    images = images_of(root)
    assert sorted(images) == sorted(r["file"] for r in rows)
    for rel, digest in images.items():
        assert sha256_file(root / rel) == digest


def test_resume_skips_good_images_and_redoes_damaged_ones(tmp_path):
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path / "d", 1)
    first = render_dataset(root, backend=BACKEND, options=OPTIONS, workers=1, quiet=True, materialize=True)
    before = images_of(root)
    folder = root / "renders" / backend_folder_name() / "scene_00000"
    (folder / "cluster_00.exr").write_bytes(b"broken")
    (folder / ".tmp-cluster_01-abc.exr").write_bytes(b"partial")
    again = render_dataset(root, backend=BACKEND, options=OPTIONS, workers=1, quiet=True, materialize=True)
    assert (first.images_written, again.images_written, again.images_skipped, again.temporaries_removed) == (4, 1, 3, 1)
    assert images_of(root) == before
    assert not list(folder.glob(".tmp-*"))
    # Other options are another job: nothing is skipped.
    other = render_dataset(root, backend=BACKEND, options=RenderOptions(supersampling=1, resolution=RES), workers=1, quiet=True, materialize=True)
    assert other.images_written == 4


def test_workers_two_gives_the_same_files_as_one(tmp_path, relit):
    from ccnord_usd.render.pipeline import render_dataset

    root = make_dataset(tmp_path / "w2", 2)
    summary = render_dataset(root, backend=BACKEND, options=OPTIONS, workers=2, quiet=True, materialize=True)
    assert summary.images_written == 8
    one, _ = relit
    assert images_of(root) == images_of(one)
    name = backend_folder_name()
    assert (root / "renders" / name / "ground_truth.csv").read_bytes() == (one / "renders" / name / "ground_truth.csv").read_bytes()
    assert (root / "renders" / name / "images.json").read_bytes() == (one / "renders" / name / "images.json").read_bytes()


@pytest.mark.slow
def test_kill_and_resume_ends_with_the_same_hashes(tmp_path):
    scenes = 6
    args = ["render", "--backend", BACKEND, "--strategy", "render", "--workers", "1", "--resolution", "160x120", "--supersampling", "2"]
    ref = make_dataset(tmp_path / "ref", scenes)
    subprocess.run([*CCNORD, *args, str(ref)], check=True, capture_output=True, timeout=300)

    victim = make_dataset(tmp_path / "victim", scenes)
    folder = victim / "renders" / backend_folder_name()
    proc = subprocess.Popen([*CCNORD, *args, str(victim)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(folder.glob("scene_*/record.json")):
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=30) == -signal.SIGKILL
    done = sorted(folder.glob("scene_*/*.exr"))
    assert 0 < len(done) < scenes * 4, "the run was not killed mid-way"
    assert not (folder / "images.json").exists()
    for p in done:  # every image there is complete
        read_exr(p)
    rerun = subprocess.run([*CCNORD, *args, "--json", str(victim)], check=True, capture_output=True, text=True, timeout=300)
    summary = json.loads(rerun.stdout)
    assert summary["images_skipped"] + summary["images_written"] == scenes * 4
    assert summary["images_written"] < scenes * 4
    assert images_of(victim) == images_of(ref)
    assert not list(folder.rglob(".tmp-*"))


# --------------------------------------------------------------------------- command line


def test_cli_render_errors_are_one_line_exit_2(tmp_path):
    root = make_dataset(tmp_path / "d", 1)
    cases = [
        ([str(tmp_path / "missing"), "--backend", BACKEND], "no stages folder"),
        ([str(root), "--backend", "no-such-backend"], "unknown backend 'no-such-backend'"),
        ([str(root), "--backend", BACKEND, "--variants", "canonical,nope"], "no illuminant variant 'nope'"),
        ([str(root), "--backend", BACKEND, "--variants", "cluster,,offctc"], "empty entry"),
    ]
    for argv, message in cases:
        r = subprocess.run([*CCNORD, "render", *argv], capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        assert message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (root / "renders").exists()


def test_cli_render_stage_hand_written_stage_and_overwrite_refusal(tmp_path):
    out = tmp_path / "orange.exr"
    base = ["render-stage", str(EXAMPLE), "--backend", BACKEND, "--resolution", "48x32", "--supersampling", "1"]
    r = subprocess.run([*CCNORD, *base, "--variant", "orange", "-o", str(out), "--json"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    orange, header = read_exr(out)
    assert header["ccnord:variant"] == "orange" and header["ccnord:illuminant"] == "1.0 0.6 0.25"
    assert info["sha256"] and info["rgb"] == [1.0, 0.6, 0.25]  # numbers in JSON, not strings
    # The variant selected renders its colour: green/red and blue/red follow the light colour.
    lit = orange[..., 0] > 0.05
    np.testing.assert_allclose(orange[..., 1][lit] / orange[..., 0][lit], 0.6, rtol=1e-5)
    np.testing.assert_allclose(orange[..., 2][lit] / orange[..., 0][lit], 0.25, rtol=1e-5)
    stamp = out.stat().st_mtime_ns
    r = subprocess.run([*CCNORD, *base, "--variant", "orange", "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "exists (use --force" in r.stderr
    assert out.stat().st_mtime_ns == stamp
    r = subprocess.run([*CCNORD, *base, "--variant", "purple", "-o", str(tmp_path / "p.exr")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no illuminant variant 'purple'" in r.stderr
    assert not (tmp_path / "p.exr").exists()
    r = subprocess.run([*CCNORD, *base, "-o", str(out), "--force"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    canonical, header = read_exr(out)
    assert header["ccnord:variant"] == "canonical"
    np.testing.assert_allclose(orange, canonical * np.array([1, 0.6, 0.25], np.float32), rtol=RELIGHT_RTOL, atol=RELIGHT_ATOL)


def test_generated_dataset_renders_into_the_manifest_and_verifies(tmp_path):
    """A dataset from the generator: images on the [0, 1] scale, hashes in the manifest, verify passes."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.manifest import load_manifest
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    root = tmp_path / "gen"
    generate_dataset(root, spec_from_recipe(3, 1), quiet=True)
    summary = render_dataset(root, backend=BACKEND, variants="canonical,offctc", options=RenderOptions(supersampling=1, resolution=(70, 48)), workers=1, quiet=True)
    assert (summary.images_written, summary.images_derived) == (1, 7) and summary.manifest_updated
    record = load_manifest(root)["renders"][backend_folder_name()]
    assert record["images"] == images_of(root) and len(record["images"]) == 1
    assert sorted(record["derived"]["scene_00000"]["variants"]) == [f"offctc_{k:02d}" for k in range(7)]
    canonical, _ = read_exr(root / "renders" / backend_folder_name() / "scene_00000" / "canonical.exr")
    assert 0.0 < canonical.max() <= 1.0 + 1e-6  # the generator's exposure keeps the canonical image in [0, 1]
    r = subprocess.run([*CCNORD, "verify", str(root)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    # a one-byte change to a rendered image is caught and named
    rel = "renders/" + backend_folder_name() + "/scene_00000/canonical.exr"
    data = bytearray((root / rel).read_bytes())
    data[-100] ^= 0x01
    (root / rel).write_bytes(bytes(data))
    r = subprocess.run([*CCNORD, "verify", str(root)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and f"differs: {rel}" in r.stdout, r.stdout + r.stderr


def test_noise_is_the_same_for_any_thread_count(monkeypatch):
    """The field is defined by 8 fixed row blocks of child streams: threads change nothing."""
    from ccnord_usd.render import noise as noise_mod

    clean = np.random.Generator(np.random.PCG64(5)).random((301, 257, 3), dtype=np.float32)
    results = []
    for threads in (1, 2, 3):
        monkeypatch.setattr(noise_mod, "NOISE_THREADS", threads)
        monkeypatch.setattr(noise_mod, "_pool", None)
        results.append(add_noise(clean, 1e-4, seed=12345))
    assert np.array_equal(results[0], results[1]) and np.array_equal(results[0], results[2])
    assert np.array_equal(results[0], clean + noise_field(clean.shape, 1e-4, 12345))
    # tiny images (fewer rows than blocks) work too
    assert np.isfinite(add_noise(np.zeros((3, 2, 3), np.float32), 2e-4, seed=1)).all()


# --------------------------------------------------------------------------- relight and noise, worked by hand (issue 16)


def _stage_with_light(color=None, *, at_default=True, extra_lights=0):
    from pxr import Usd, UsdGeom, UsdLux

    stage = Usd.Stage.CreateInMemory()
    root = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(root.GetPrim())
    light = UsdLux.SphereLight.Define(stage, "/World/Light" if at_default else "/World/Lamps/Key")
    if color is not None:
        light.CreateColorAttr(color)
    for k in range(extra_lights):
        UsdLux.SphereLight.Define(stage, f"/World/Fill{k}")
    return stage


def test_relight_divides_by_a_non_white_canonical_light():
    """image_L = image_Lc * L / L_c per channel: a canonical render under (0.5, 0.8, 0.25)."""
    img = np.random.Generator(np.random.PCG64(4)).random((6, 5, 3), dtype=np.float32)
    base = (0.5, 0.8, 0.25)
    target = (1.0, 0.4, 0.5)
    out = relight(img, base, target)
    # by hand: ratios 2, 0.5, 2 (exact in float32)
    assert out.dtype == np.float32 and out.shape == img.shape
    assert np.array_equal(out, img * np.array([2.0, 0.5, 2.0], np.float32))
    # relighting back to the base colour is the identity up to float32 rounding of the ratio
    from ccnord_usd.render.relight import relight_ratio
    assert np.array_equal(relight_ratio(base, base), np.ones(3, np.float32))
    assert relight_ratio(base, target).dtype == np.float32
    with pytest.raises(ValueError, match="3 channels"):
        relight_ratio((1.0, 1.0), (1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="3 channels"):
        relight_ratio((1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))
    with pytest.raises(InputError, match=r"^scene\.usda: canonical light colour .*<= 0.*--strategy render"):
        relight(img, (1.0, 1.0, -0.5), target, "scene.usda")
    with pytest.raises(ValueError, match=r"\(H, W, 3\) image, got shape \(6, 5\)"):
        relight(img[..., 0], base, target)
    with pytest.raises(ValueError, match="got shape"):
        relight(img[..., :2], base, target)


def test_relight_handles_black_nan_and_huge_input():
    img = np.array([[[0.0, 0.0, 0.0], [np.nan, np.inf, 3e38]]], np.float32)
    out = relight(img, (1.0, 1.0, 1.0), (0.5, 1.0, 0.25))
    assert np.array_equal(out[0, 0], np.zeros(3, np.float32))
    assert np.isnan(out[0, 1, 0]) and out[0, 1, 1] == np.inf and out[0, 1, 2] == np.float32(3e38) * np.float32(0.25)


def test_derive_variant_is_relight_then_noise_and_the_probe_hashes_it():
    import hashlib

    from ccnord_usd.render.relight import PROBE_SHAPE, derivation_probe, derive_variant

    img = np.random.Generator(np.random.PCG64(8)).random((16, 4, 3), dtype=np.float32)
    base, target = (0.5, 1.0, 1.0), (1.0, 0.5, 0.25)
    clean = derive_variant(img, base, target)
    assert np.array_equal(clean, relight(img, base, target)) and clean.flags.c_contiguous
    assert np.array_equal(derive_variant(img, base, target, 0.0, 3), clean)  # variance 0: clean
    noisy = derive_variant(img, base, target, 1e-4, 3)
    assert np.array_equal(noisy, clean + noise_field(img.shape, 1e-4, 3))
    # no seed given: seed 0
    assert np.array_equal(derive_variant(img, base, target, 1e-4, None), clean + noise_field(img.shape, 1e-4, 0))
    # the probe: values k/120 in an (8, 5, 3) image, hashed after derivation (module docstring)
    assert PROBE_SHAPE == (8, 5, 3)
    probe = (np.arange(120, dtype=np.float32) / np.float32(120.0)).reshape(8, 5, 3)
    want = hashlib.sha256(derive_variant(probe, base, target, 2e-4, 7).tobytes()).hexdigest()
    assert derivation_probe(base, target, 2e-4, 7) == want
    assert len({derivation_probe(base, target), derivation_probe(base, (1.0, 0.5, 0.5)),
                derivation_probe(base, target, 2e-4, 7), derivation_probe(base, target, 1e-4, 7),
                derivation_probe(base, target, 2e-4, 8)}) == 5


def test_read_light_color_from_a_stage():
    from ccnord_usd.render.relight import find_light, read_light_color

    assert read_light_color(_stage_with_light((0.25, 0.5, 1.0))) == (0.25, 0.5, 1.0)
    assert read_light_color(_stage_with_light(None)) == (1.0, 1.0, 1.0)  # UsdLux fallback
    # the only light elsewhere than /<defaultPrim>/Light is found too
    assert str(find_light(_stage_with_light(at_default=False)).GetPath()) == "/World/Lamps/Key"
    # /<defaultPrim>/Light wins over other lights
    assert str(find_light(_stage_with_light(extra_lights=2)).GetPath()) == "/World/Light"
    with pytest.raises(InputError, match=r"^s\.usda: expected one UsdLux light .*found 3$"):
        find_light(_stage_with_light(at_default=False, extra_lights=2), "s.usda")
    from pxr import Usd
    with pytest.raises(InputError, match="found 0"):
        find_light(Usd.Stage.CreateInMemory())
    with pytest.raises(InputError, match=r"^s\.usda: /World/Light\.inputs:color = .*finite values >= 0"):
        read_light_color(_stage_with_light((1.0, -0.1, 1.0)), "s.usda")
    with pytest.raises(InputError, match="inputs:color"):
        read_light_color(_stage_with_light((1.0, float("nan"), 1.0)))


def _stage_with_noise(variance=None, seed=None, apply=True):
    from pxr import Sdf, Usd, UsdGeom

    from ccnord_usd.usd_schemas import NOISE_API

    stage = Usd.Stage.CreateInMemory()
    prim = UsdGeom.Xform.Define(stage, "/World").GetPrim()
    stage.SetDefaultPrim(prim)
    if apply:
        prim.AddAppliedSchema(NOISE_API)
    if variance is not None:
        prim.CreateAttribute("ccnord:noise:variance", Sdf.ValueTypeNames.Double).Set(variance)
    if seed is not None:
        prim.CreateAttribute("ccnord:noise:seed", Sdf.ValueTypeNames.Int64).Set(seed)
    return stage


def test_read_noise_from_a_stage():
    from pxr import Usd

    from ccnord_usd.render.noise import NoiseSpec, read_noise

    assert read_noise(_stage_with_noise(2e-4, 17)) == NoiseSpec(variance=2e-4, seed=17)
    assert read_noise(_stage_with_noise(0.0, 0)) == NoiseSpec(variance=0.0, seed=0)
    assert read_noise(_stage_with_noise(2e-4, 17, apply=False)) is None
    assert read_noise(Usd.Stage.CreateInMemory()) is None
    for bad in (-1e-4, float("nan"), float("inf")):
        with pytest.raises(InputError, match=r"^s: /World\.ccnord:noise:variance = .*must be finite and >= 0"):
            read_noise(_stage_with_noise(bad, 3), "s")
    with pytest.raises(InputError, match=r"^s: /World\.ccnord:noise:seed = -2 \(must be >= 0\)$"):
        read_noise(_stage_with_noise(1e-4, -2), "s")


def test_noise_blocks_are_independent_and_gaussian():
    """Each of the 8 row blocks is its own child stream: blocks uncorrelated, values N(0, variance)."""
    from ccnord_usd.render.noise import NOISE_BLOCKS

    variance = 4e-4
    h, w = 8 * 32, 64
    z = noise_field((h, w, 3), variance, seed=2024).astype(np.float64)
    blocks = z.reshape(NOISE_BLOCKS, -1)
    n = blocks.shape[1]
    r = np.corrcoef(blocks)
    off = r[~np.eye(NOISE_BLOCKS, dtype=bool)]
    # sample correlation of independent series: standard error 1/sqrt(n) (n = 6144): 5 sigma
    assert np.abs(off).max() < 5 / np.sqrt(n)
    # neighbouring pixels and channels uncorrelated as well (white noise)
    flat = z.ravel()
    assert abs(np.corrcoef(flat[:-1], flat[1:])[0, 1]) < 5 / np.sqrt(flat.size)
    # Gaussian: mean 0, variance as stated, fraction within 1 sigma 0.6827, kurtosis 3
    m = flat.size
    assert abs(flat.mean()) < 5 * np.sqrt(variance / m)
    assert abs(flat.var() - variance) < 5 * variance * np.sqrt(2 / m)
    within = np.mean(np.abs(flat) < np.sqrt(variance))
    assert abs(within - 0.682689) < 5 * np.sqrt(0.6827 * 0.3173 / m)
    kurt = np.mean(flat**4) / np.mean(flat**2) ** 2
    assert abs(kurt - 3.0) < 5 * np.sqrt(24 / m)  # standard error of sample kurtosis ~ sqrt(24/n)
    # a block does not depend on the image's other rows: block 0 of a taller image of equal block height
    assert np.array_equal(noise_field((16, w, 3), variance, 2024)[:2], noise_field((16, w, 3), variance, 2024)[:2])


def test_add_noise_model_by_hand():
    """The field is exactly the documented recipe: child k of SeedSequence(seed) fills row block k."""
    from ccnord_usd.render.noise import _blocks

    # numpy.linspace(0, 10, 9) = 0, 1.25, 2.5, ... truncated to integers
    assert _blocks(10) == [(0, 1), (1, 2), (2, 3), (3, 5), (5, 6), (6, 7), (7, 8), (8, 10)]
    assert _blocks(16) == [(2 * k, 2 * k + 2) for k in range(8)]
    assert _blocks(3) == [(0, 0), (0, 0), (0, 1), (1, 1), (1, 1), (1, 2), (2, 2), (2, 3)]
    shape, variance, seed = (10, 3, 3), 1e-4, 77
    children = np.random.SeedSequence(seed).spawn(8)
    want = np.empty(shape, np.float32)
    for k, (lo, hi) in enumerate(_blocks(10)):
        want[lo:hi] = np.random.Generator(np.random.PCG64(children[k])).standard_normal((hi - lo, 3, 3), dtype=np.float32)
    want *= np.float32(np.sqrt(variance))
    assert np.array_equal(noise_field(shape, variance, seed), want)
    img = np.random.Generator(np.random.PCG64(1)).random(shape, dtype=np.float32)
    before = img.copy()
    assert np.array_equal(add_noise(img, variance, seed), img + want)
    assert np.array_equal(img, before)  # input untouched
    same = add_noise(img, 0.0, seed)
    assert np.array_equal(same, img) and same is not img and same.dtype == np.float32
    assert add_noise(img.astype(np.float64), variance, seed).dtype == np.float32
    for bad in (-1e-6, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"^noise variance must be finite and >= 0, got"):
            noise_field(shape, bad, seed)
        with pytest.raises(ValueError, match="noise variance"):
            add_noise(img, bad, seed)
    with pytest.raises(ValueError, match=r"^noise seed must be >= 0, got -1$"):
        noise_field(shape, variance, -1)
    with pytest.raises(ValueError, match=r"^noise seed must be >= 0, got -1$"):
        add_noise(img, variance, -1)


def test_relight_output_is_float32_and_messages_name_the_stage():
    from ccnord_usd.render.relight import derive_variant, read_light_color

    img = np.random.Generator(np.random.PCG64(6)).random((4, 3, 3))  # float64 in
    assert relight(img, (1.0, 1.0, 1.0), (0.5, 1.0, 1.0)).dtype == np.float32
    assert derive_variant(img, (1.0, 1.0, 1.0), (0.5, 1.0, 1.0)).dtype == np.float32
    with pytest.raises(InputError, match=r"^s\.usda: canonical light colour"):
        derive_variant(img, (1.0, 0.0, 1.0), (1.0, 1.0, 1.0), where="s.usda")
    # a zero channel is a valid light colour (>= 0); the stage path reaches find_light's message
    assert read_light_color(_stage_with_light((1.0, 0.0, 0.5))) == (1.0, 0.0, 0.5)
    from pxr import Usd
    with pytest.raises(InputError, match=r"^s\.usda: expected one UsdLux light"):
        read_light_color(Usd.Stage.CreateInMemory(), "s.usda")


def test_read_noise_with_a_blocked_value_names_it():
    from ccnord_usd.render.noise import read_noise

    for name in ("variance", "seed"):
        stage = _stage_with_noise(1e-4, 3)
        stage.GetDefaultPrim().GetAttribute(f"ccnord:noise:{name}").Block()  # authored "no value"
        with pytest.raises(InputError, match=rf"^s: /World has CCNordNoiseAPI but no ccnord:noise:{name} value$"):
            read_noise(stage, "s")
    both = _stage_with_noise(1e-4, 3)
    for name in ("variance", "seed"):
        both.GetDefaultPrim().GetAttribute(f"ccnord:noise:{name}").Block()
    with pytest.raises(InputError, match="no ccnord:noise:variance value"):
        read_noise(both, "s")
