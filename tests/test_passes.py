"""Intrinsic passes (issue 14 item 3) with real USD, real VTK, real Blender/Cycles and real EXR files.

Properties proved (docs/passes.md):

* VTK, direct light: ``canonical == albedo * shading * L_canonical`` to float rounding on every
  pixel with albedo > 0 at supersampling 1, and on pixels of one surface at supersampling 2;
* depth of a tilted camera over the analytic plane stage equals the ray-plane closed form, in both
  backends; albedo there is the authored 0.8; normals are the plane's normal in camera space;
* VTK and Blender agree: ids equal and depth to 1e-4 relative on non-edge pixels, normals to a
  1e-4 angle cosine, albedo to the texture-filtering difference of the colour images;
* ``ccnord render --passes`` writes every pass file, declared in ``passes.usda`` with the dataType
  and pixel type the file has, hashed in images.json (``verify`` checks them), readable through
  the reader; resume keeps them; without ``--passes`` the outputs are byte for byte what a render
  writes without passes (and a later run without passes removes them again).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from render_backends.base import RenderOptions
from render_backends.passes import (
    ALL_PASSES,
    CLASS_LABELS,
    PASS_NAMES,
    PASS_SPECS,
    class_id,
    instance_table,
    parse_passes,
    shading_from_canonical,
)

REPO = Path(__file__).resolve().parents[1]
PLANE = REPO / "stages" / "examples" / "plane_point_light.usda"
RES = (72, 50)

#: Relative depth difference allowed between the backends on non-edge pixels: both interpolate float32
#: positions over the same triangles (5e-6 measured where the surface faces the camera), but Cycles'
#: point sample lies within 0.005 pixel of the centre (its smallest filter, 0.01 pixel), which on a
#: grazing surface whose depth changes by ~0.5 % per pixel is 2.5e-5 (measured 2.6e-5 at 40x28).
DEPTH_TOLERANCE = 1e-4


def _blender_available() -> bool:
    from render_backends.blender_backend.backend import DEFAULT_PYTHON, ENV_VAR

    return DEFAULT_PYTHON.is_file() or bool(os.environ.get(ENV_VAR))


needs_blender = pytest.mark.skipif(not _blender_available(), reason="Blender venv absent (bin/setup creates it)")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """One generated scene (seed 5), 72x50, of generator 0.3.0.

    Pinned: the tolerances below are about the backends' physics and filtering, and 0.4.0's ``mosaic``
    texture has chips smaller than a pixel at 72x50, where the supersampled covariance and the two
    renderers' texture filtering, not the passes, set the error (default-generator agreement per pixel:
    tests/test_blender_backend.py::test_vtk_and_blender_agree_per_pixel_on_generated_scenes).
    """
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe

    d = tmp_path_factory.mktemp("passes") / "ds"
    generate_dataset(d, spec_from_recipe(5, 1, resolution=RES, generator_version="0.3.0"), quiet=True)
    return d


@pytest.fixture(scope="module")
def vtk():
    from render_backends.vtk_backend.backend import VTKBackend

    b = VTKBackend()
    yield b
    b.close()


@pytest.fixture(scope="module")
def blender():
    if not _blender_available():
        pytest.skip("Blender venv absent")
    from render_backends.blender_backend.backend import BlenderBackend

    b = BlenderBackend()
    yield b
    b.close()


def _stage(dataset: Path) -> Path:
    return dataset / "stages" / "scene_00000.usda"


def _edge_free(ids: np.ndarray) -> np.ndarray:
    """Pixels whose 3x3 neighbourhood holds one instance id (not on a silhouette), image border excluded."""
    h, w = ids.shape
    ok = np.zeros((h, w), dtype=bool)
    core = ids[1:-1, 1:-1]
    same = np.ones_like(core, dtype=bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            same &= ids[1 + dy : h - 1 + dy, 1 + dx : w - 1 + dx] == core
    ok[1:-1, 1:-1] = same
    return ok


def _tilted_plane_stage(tmp_path: Path, tilt_deg: float, height: float) -> tuple[Path, np.ndarray]:
    """A layer over the plane example: the camera at (0, -h tan(t), h) pitched ``t`` from straight down.

    Returns the layer and the camera's (4, 4) local-to-world matrix (column-vector convention).
    """
    from pxr import Gf, Sdf

    t = math.radians(tilt_deg)
    eye = np.array([0.0, -height * math.tan(t), height])
    rx = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])  # about +X
    m = np.eye(4)
    m[:3, :3] = rx
    m[:3, 3] = eye
    layer = Sdf.Layer.CreateNew(str(tmp_path / "tilted.usda"))
    layer.subLayerPaths.append(str(PLANE))
    layer.defaultPrim = "Scene"
    layer.pseudoRoot.SetInfo("metersPerUnit", 1.0)
    layer.pseudoRoot.SetInfo("upAxis", "Z")
    layer.pseudoRoot.SetInfo("renderSettingsPrimPath", "/Render/Settings")
    scene = Sdf.PrimSpec(layer.pseudoRoot, "Scene", Sdf.SpecifierOver)
    cam = Sdf.PrimSpec(scene, "Camera", Sdf.SpecifierOver)
    a = Sdf.AttributeSpec(cam, "xformOp:transform", Sdf.ValueTypeNames.Matrix4d)
    a.default = Gf.Matrix4d(*[float(x) for x in m.T.reshape(-1)])  # USD: row-vector convention
    a = Sdf.AttributeSpec(cam, "xformOpOrder", Sdf.ValueTypeNames.TokenArray, Sdf.VariabilityUniform)
    a.default = ["xformOp:transform"]
    layer.Save()
    return Path(layer.realPath), m


def _plane_depth_closed_form(m: np.ndarray, width: int, height: int, h_ap: float, v_ap: float, focal: float) -> np.ndarray:
    """Camera-axis distance to the plane z = 0 through every pixel centre (expandAperture conform)."""
    if h_ap / v_ap < width / height:
        h_ap = v_ap * width / height
    else:
        v_ap = h_ap * height / width
    x = ((np.arange(width) + 0.5) / width - 0.5) * h_ap / focal
    y = (0.5 - (np.arange(height) + 0.5) / height) * v_ap / focal
    d_cam = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -np.ones((height, width))), axis=-1)  # axis component 1
    d_world = d_cam @ m[:3, :3].T
    return -m[2, 3] / d_world[..., 2]  # t with eye_z + t d_z = 0; depth along the axis = t


# --------------------------------------------------------------------------- parsing and tables


def test_parse_passes_names_all_none_and_errors():
    assert parse_passes("all") == ALL_PASSES and parse_passes("direct,all") == (*ALL_PASSES, "direct")
    assert parse_passes(None) == () and parse_passes("none") == () and parse_passes("") == ()
    assert parse_passes("class,depth,albedo") == ("albedo", "depth", "class")
    with pytest.raises(ValueError, match=r"--passes: unknown pass 'colour'"):
        parse_passes("depth,colour")


def test_cli_rejects_unknown_pass_with_one_line_exit_2(dataset, tmp_path):
    from tests.conftest import run_ccnord

    d = tmp_path / "ds"
    shutil.copytree(dataset, d)
    proc = run_ccnord("render", str(d), "--passes", "albedo,zdepth", "--workers", "1", "--resolution", "8x6")
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "unknown pass 'zdepth'" in lines[0]
    assert not (d / "renders").exists() or not any((d / "renders").rglob("*.exr"))


def test_class_table_covers_every_generator_kind_and_is_stable():
    from ccnord_usd.scene.meshes import MESH_KINDS

    for kind in MESH_KINDS:
        assert CLASS_LABELS[class_id(kind)] == kind
    assert class_id(None) == 1 and class_id("not-a-label") == 1 and CLASS_LABELS[0] == "background"
    assert len(set(CLASS_LABELS)) == len(CLASS_LABELS)


def test_docs_class_table_is_the_code_table():
    import re

    text = (REPO / "docs" / "passes.md").read_text(encoding="utf-8")
    table = text[text.index("| id | label |"):].split("\n\n", 1)[0]
    pairs = re.findall(r"\| (\d+) \| ([a-z_]+)", table)
    assert {int(i): label for i, label in pairs} == dict(enumerate(CLASS_LABELS))


def test_instance_table_follows_the_stage_and_its_labels(dataset):
    from pxr import Usd, UsdGeom, UsdSemantics

    table = instance_table(_stage(dataset), "canonical")
    stage = Usd.Stage.Open(str(_stage(dataset)))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert [i.path for i in table] == [str(p.GetPath()) for p in meshes]
    assert [i.instance_id for i in table] == list(range(1, len(meshes) + 1))
    for inst, prim in zip(table, meshes):
        labels = UsdSemantics.LabelsAPI(prim, "class").GetLabelsAttr().Get()
        assert inst.label == (str(labels[0]) if labels else None)
        assert CLASS_LABELS[inst.class_id] == (inst.label if inst.label in CLASS_LABELS else "other")


def test_shading_guards_zero_albedo_and_rejects_black_canonical_light():
    canonical = np.array([[[0.2, 0.4, 0.6], [0.0, 0.0, 0.0]]], dtype=np.float32)
    albedo = np.array([[[0.5, 0.5, 0.5], [0.0, 0.0, 0.0]]], dtype=np.float32)
    s = shading_from_canonical(canonical, (1.0, 2.0, 3.0), albedo)
    assert s.dtype == np.float32 and s.shape == (1, 2)
    assert s[0, 0] == pytest.approx(0.2 * 3 / 1.5) and s[0, 1] == 0.0
    with pytest.raises(ValueError, match="channel <= 0"):
        shading_from_canonical(canonical, (1.0, 0.0, 1.0), albedo)


def test_pass_exr_types_and_bad_values(tmp_path):
    from ccnord_usd.render.passes import exr_channel_types, read_pass_exr, write_pass_exr

    ids = np.arange(12, dtype=np.uint32).reshape(3, 4) * 100000
    write_pass_exr(tmp_path / "instance.exr", ids, PASS_SPECS["instance"])
    assert exr_channel_types(tmp_path / "instance.exr") == {"id": "uint32"}
    back = read_pass_exr(tmp_path / "instance.exr")
    assert back.dtype == np.uint32 and np.array_equal(back, ids)
    n = np.random.default_rng(0).normal(size=(3, 4, 3)).astype(np.float32)
    write_pass_exr(tmp_path / "normals.exr", n, PASS_SPECS["normals"])
    assert exr_channel_types(tmp_path / "normals.exr") == {"R": "float32", "G": "float32", "B": "float32"}
    assert np.array_equal(read_pass_exr(tmp_path / "normals.exr"), n)
    with pytest.raises(ValueError, match="32-bit unsigned"):
        write_pass_exr(tmp_path / "class.exr", np.full((2, 2), 1.5), PASS_SPECS["class"])
    assert not (tmp_path / "class.exr").exists()
    with pytest.raises(InputError, match=r"depth\.exr: no such pass file"):
        read_pass_exr(tmp_path / "depth.exr")


# --------------------------------------------------------------------------- VTK exactness


@pytest.mark.parametrize("s", [1, 2])
def test_vtk_canonical_is_albedo_times_shading(dataset, vtk, s):
    from render_backends.usd_scene import read_scene
    from render_backends.vtk_backend.passes import render_passes

    opts = RenderOptions(resolution=RES, supersampling=s)
    canonical = vtk.render(_stage(dataset), "canonical", opts)
    p = render_passes(vtk, _stage(dataset), "canonical", opts, ("albedo", "instance"))
    rgb = np.asarray(read_scene(_stage(dataset), "canonical").light.color, dtype=np.float64)
    shading = shading_from_canonical(canonical, rgb, p["albedo"])
    rebuilt = p["albedo"].astype(np.float64) * shading[..., None] * rgb
    mask = (p["albedo"].sum(axis=2) > 0) & (canonical.sum(axis=2) > 0)
    assert mask.mean() > 0.5
    rel = np.abs(rebuilt - canonical)[mask] / canonical[mask]
    if s == 1:  # one sample per pixel: the identity holds per pixel, to float32 rounding
        assert rel.max() <= 1e-6
    else:  # supersampled: exact per sub-sample; the pixel value mixes sub-samples of different albedo
        # and (slightly) different shading, so the error is their covariance within the pixel
        inner = _edge_free(p["instance"]) & mask
        rel_inner = np.abs(rebuilt - canonical)[inner] / canonical[inner]
        print(f"s=2: median {np.median(rel):.2e}, inner p90 {np.quantile(rel_inner, 0.9):.2e}, max {rel.max():.2e}")
        assert np.median(rel) <= 1e-4 and np.quantile(rel_inner, 0.9) <= 1e-3


def test_vtk_plane_passes_against_the_closed_form(vtk, tmp_path):
    from render_backends.usd_scene import read_scene
    from render_backends.vtk_backend.passes import render_passes

    stage, m = _tilted_plane_stage(tmp_path, 25.0, 3.0)
    cam = read_scene(stage).camera
    w, h = 64, 44
    p = render_passes(vtk, stage, None, RenderOptions(resolution=(w, h), supersampling=2))
    want = _plane_depth_closed_form(m, w, h, cam.horizontal_aperture_mm, cam.vertical_aperture_mm, cam.focal_length_mm)
    hit = p["instance"] == 1
    assert hit.mean() > 0.9
    assert np.abs(p["depth"][hit] / want[hit] - 1).max() <= 2e-5
    assert np.all(p["depth"][~hit] == 0) and np.all(p["instance"][~hit] == 0)
    assert np.array_equal(p["albedo"][_edge_free(p["instance"])], np.full((_edge_free(p["instance"]).sum(), 3), np.float32(0.8)))
    n_cam = m[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # the plane's normal in the camera frame
    assert np.abs(p["normals"][hit] - n_cam).max() <= 1e-6


# --------------------------------------------------------------------------- Blender against VTK


@needs_blender
def test_blender_plane_depth_albedo_and_normals(blender, tmp_path):
    from render_backends.blender_backend.passes import render_passes
    from render_backends.usd_scene import read_scene

    stage, m = _tilted_plane_stage(tmp_path, 25.0, 3.0)
    cam = read_scene(stage).camera
    w, h = 48, 32
    p = render_passes(blender, stage, None, RenderOptions(resolution=(w, h), samples=4))
    want = _plane_depth_closed_form(m, w, h, cam.horizontal_aperture_mm, cam.vertical_aperture_mm, cam.focal_length_mm)
    hit = p["instance"] == 1
    assert hit.mean() > 0.9
    assert np.abs(p["depth"][hit] / want[hit] - 1).max() <= 2e-5
    inner = _edge_free(p["instance"]) & hit
    assert np.abs(p["albedo"][inner] - 0.8).max() <= 1e-6
    assert np.abs(p["normals"][hit] - m[:3, :3].T @ np.array([0.0, 0.0, 1.0])).max() <= 1e-5


@needs_blender
def test_blender_and_vtk_passes_agree_on_a_generated_scene(dataset, vtk, blender):
    from render_backends.blender_backend.passes import render_passes as blender_passes
    from render_backends.vtk_backend.passes import render_passes as vtk_passes

    v = vtk_passes(vtk, _stage(dataset), "canonical", RenderOptions(resolution=RES, supersampling=4))
    b = blender_passes(blender, _stage(dataset), "canonical", RenderOptions(resolution=RES, samples=64))
    inner = _edge_free(v["instance"]) & (v["instance"] > 0)
    assert inner.mean() > 0.5
    assert np.array_equal(b["instance"][inner], v["instance"][inner])  # ids: equal except on edges
    assert (b["instance"] == v["instance"]).mean() >= 0.97
    assert np.abs(b["depth"][inner] / v["depth"][inner] - 1).max() <= DEPTH_TOLERANCE
    assert (b["normals"][inner] * v["normals"][inner]).sum(axis=-1).min() >= 1 - 1e-4
    # albedo: both average the same textures over the pixel, with different samples (VTK: 4x4 bilinear
    # lookups of the texture decoded to linear in float64; Cycles: 64 jittered lookups, its own sRGB decode),
    # so per pixel they agree to the sampling difference, and on average to the decode difference; the
    # bound is the colour images' cross-backend target (bench/bench_cross_backend.py: mean |rel| <= 2 %)
    rel = np.abs(b["albedo"][inner] / v["albedo"][inner] - 1)
    ratio = b["albedo"][inner].mean(axis=0) / v["albedo"][inner].mean(axis=0)
    print(f"albedo blender/vtk - 1: mean {rel.mean():.4f}, median {np.median(rel):.4f}, means ratio {ratio}")
    assert rel.mean() <= 0.02 and np.median(rel) <= 0.01 and np.abs(ratio - 1).max() <= 0.01


@needs_blender
def test_blender_direct_plus_indirect_is_the_canonical_image(dataset, blender):
    from render_backends.blender_backend.passes import render_passes

    opts = RenderOptions(resolution=(48, 34), samples=8, bounces=2)
    p = render_passes(blender, _stage(dataset), "canonical", opts, ("direct", "indirect"))
    canonical = blender.render(_stage(dataset), "canonical", opts)
    assert np.array_equal(blender.last_split_combined, canonical)  # the split's render is the colour render
    total = p["direct"].astype(np.float64) + p["indirect"]
    lit = canonical > 1e-4
    assert np.abs(total - canonical)[lit].max() <= 1e-5 * canonical[lit].max()
    assert np.all(p["direct"] >= 0) and np.all(p["indirect"] >= 0)
    assert 0.0 < p["indirect"].sum() / total.sum() < 0.5  # two bounces add light, less than the direct


def test_vtk_split_is_direct_light_only(dataset, vtk):
    from render_backends.vtk_backend.passes import render_passes

    opts = RenderOptions(resolution=(40, 28), supersampling=1)
    p = render_passes(vtk, _stage(dataset), "canonical", opts, ("direct", "indirect", "depth"))
    assert np.array_equal(p["direct"], vtk.render(_stage(dataset), "canonical", opts))
    assert not p["indirect"].any() and p["indirect"].shape == p["direct"].shape and p["depth"].shape == (28, 40)


# --------------------------------------------------------------------------- the pipeline


def test_render_passes_files_declared_typed_hashed_and_read(dataset, tmp_path):
    from ccnord_usd.reader import open_dataset
    from ccnord_usd.render.passes import declared_passes, exr_channel_types, read_pass_exr
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.verify import verify_dataset

    plain, with_passes = tmp_path / "plain", tmp_path / "passes"
    shutil.copytree(dataset, plain)
    shutil.copytree(dataset, with_passes)
    opts = RenderOptions(resolution=RES, supersampling=2)
    render_dataset(plain, "vtk", "canonical", options=opts, workers=1, quiet=True)
    render_dataset(with_passes, "vtk", "canonical", options=opts, workers=1, quiet=True, passes="all")
    scene = with_passes / "renders" / "vtk" / "scene_00000"
    # default outputs unchanged byte for byte; the pass run adds files only
    for rel in ("renders/vtk/scene_00000/canonical.exr", "renders/vtk/ground_truth.csv"):
        assert (plain / rel).read_bytes() == (with_passes / rel).read_bytes()
    plain_images = json.loads((plain / "renders/vtk/images.json").read_text())
    assert "passes" not in plain_images and not any((plain / "renders/vtk/scene_00000").glob("albedo.exr"))
    # declared and typed as the declaration says
    declared = declared_passes(scene / "passes.usda")
    assert sorted(declared) == sorted(ALL_PASSES)
    for name, decl in declared.items():
        spec = PASS_SPECS[name]
        path = scene / decl["file"]
        assert path.is_file() and decl["dataType"] == spec.data_type and decl["sourceType"] == spec.source_type
        types = exr_channel_types(path)
        assert sorted(types) == sorted(decl["channels"]) and set(types.values()) == {decl["pixelType"]}
    images = json.loads((with_passes / "renders/vtk/images.json").read_text())
    assert images["passes"] == list(ALL_PASSES)
    for name in ALL_PASSES:
        assert f"renders/vtk/scene_00000/{name}.exr" in images["images"]
    assert "renders/vtk/scene_00000/passes.usda" in images["images"]
    manifest = json.loads((with_passes / "manifest.json").read_text())
    assert manifest["renders"]["vtk"]["images"] == images["images"]
    assert verify_dataset(with_passes, quiet=True).ok
    # class ids follow the instance ids through the stage's labels
    inst, cls = read_pass_exr(scene / "instance.exr"), read_pass_exr(scene / "class.exr")
    table = {i.instance_id: i.class_id for i in instance_table(_stage(with_passes), "canonical")}
    assert all(int(c) == table[int(i)] for i, c in set(zip(inst.ravel().tolist(), cls.ravel().tolist())) if i)
    # the reader's record keys
    rec = open_dataset(with_passes)["scene_00000", "canonical"]
    for key, dtype, ndim in (("albedo", np.float32, 3), ("shading", np.float32, 2), ("depth", np.float32, 2),
                             ("normals", np.float32, 3), ("instance_id", np.uint32, 2), ("class_id", np.uint32, 2)):
        assert rec[key].dtype == dtype and rec[key].ndim == ndim and rec[key].shape[:2] == rec["image"].shape[:2]
    assert "albedo" not in open_dataset(plain)["scene_00000", "canonical"]
    # a tampered pass file is caught by verify
    data = bytearray((scene / "depth.exr").read_bytes())
    data[-1] ^= 1
    (scene / "depth.exr").write_bytes(bytes(data))
    report = verify_dataset(with_passes, quiet=True)
    assert not report.ok and "renders/vtk/scene_00000/depth.exr" in report.differing


def test_render_passes_resume_subset_and_removal(dataset, tmp_path):
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.verify import verify_dataset

    d, fresh = tmp_path / "ds", tmp_path / "fresh"
    shutil.copytree(dataset, d)
    shutil.copytree(dataset, fresh)
    opts = RenderOptions(resolution=RES, supersampling=1)
    scene = d / "renders" / "vtk" / "scene_00000"
    render_dataset(d, "vtk", "canonical", options=opts, workers=1, quiet=True, passes="depth,class,shading")
    stamps = {p.name: p.stat().st_mtime_ns for p in scene.glob("*.exr")}
    assert sorted(stamps) == ["canonical.exr", "class.exr", "depth.exr", "shading.exr"]
    render_dataset(d, "vtk", "canonical", options=opts, workers=1, quiet=True, passes="depth,class,shading")
    assert {p.name: p.stat().st_mtime_ns for p in scene.glob("*.exr")} == stamps  # resumed: nothing rewritten
    render_dataset(d, "vtk", "canonical", options=opts, workers=1, quiet=True, passes="depth")
    assert sorted(p.name for p in scene.glob("*.exr")) == ["canonical.exr", "depth.exr"]
    assert verify_dataset(d, quiet=True).ok
    render_dataset(d, "vtk", "canonical", options=opts, workers=1, quiet=True)
    render_dataset(fresh, "vtk", "canonical", options=opts, workers=1, quiet=True)
    for rel in ("renders/vtk/images.json", "renders/vtk/scene_00000/record.json", "manifest.json"):
        assert (d / rel).read_bytes() == (fresh / rel).read_bytes()
    assert sorted(p.name for p in scene.iterdir()) == ["canonical.exr", "record.json"]


def test_multi_light_shading_is_all_lights_in_white(tmp_path):
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.exr import read_exr
    from ccnord_usd.reader import open_dataset
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe

    d = tmp_path / "two_lights"
    generate_dataset(d, spec_from_recipe(3, 1, resolution=(40, 28), lights=2), quiet=True)
    render_dataset(d, "vtk", "canonical", options=RenderOptions(supersampling=1), workers=1, quiet=True,
                   passes="albedo,shading")
    folder = d / "renders" / "vtk" / "scene_00000"
    white = sum(read_exr(folder / f"canonical_light{k}.exr")[0].astype(np.float64) for k in range(2))
    rec = open_dataset(d)["scene_00000", "canonical"]
    mask = (rec["albedo"].sum(axis=2) > 0) & (white.sum(axis=2) > 0)
    rebuilt = rec["albedo"].astype(np.float64) * rec["shading"][..., None]
    assert mask.mean() > 0.5 and (np.abs(rebuilt - white)[mask] / white[mask]).max() <= 1e-6
    # each light alone: shading_k, declared, and summing to the shading
    from ccnord_usd.render.passes import declared_passes

    assert {"shading_0", "shading_1"} <= set(declared_passes(folder / "passes.usda"))
    for k in range(2):
        light = read_exr(folder / f"canonical_light{k}.exr")[0].astype(np.float64)
        part = rec["albedo"].astype(np.float64) * rec[f"shading_{k}"][..., None]
        m = mask & (light.sum(axis=2) > 0)
        assert (np.abs(part - light)[m] / light[m]).max() <= 1e-6
    total = rec["shading_0"].astype(np.float64) + rec["shading_1"]
    assert np.abs(total - rec["shading"])[mask].max() <= 1e-6 * rec["shading"][mask].max()


@needs_blender
def test_both_backends_write_pass_files_that_agree(dataset, tmp_path):
    from ccnord_usd.render.passes import declared_passes, read_pass_exr
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.verify import verify_dataset

    d = tmp_path / "ds"
    shutil.copytree(dataset, d)
    res = (40, 28)
    render_dataset(d, "vtk", "canonical", options=RenderOptions(resolution=res), workers=1, quiet=True,
                   passes="depth,instance,class")
    render_dataset(d, "blender", "canonical", options=RenderOptions(resolution=res, samples=2), workers=1, quiet=True,
                   passes="depth,instance,class", strategy="render")
    assert verify_dataset(d, quiet=True).ok
    folders = {b: d / "renders" / b / "scene_00000" for b in ("vtk", "blender")}
    for folder in folders.values():
        assert sorted(declared_passes(folder / "passes.usda")) == ["class", "depth", "instance"]
    ids = {b: read_pass_exr(f / "instance.exr") for b, f in folders.items()}
    inner = _edge_free(ids["vtk"]) & (ids["vtk"] > 0)
    assert np.array_equal(ids["blender"][inner], ids["vtk"][inner])
    cls = {b: read_pass_exr(f / "class.exr") for b, f in folders.items()}
    assert np.array_equal(cls["blender"][inner], cls["vtk"][inner])
    depth = {b: read_pass_exr(f / "depth.exr") for b, f in folders.items()}
    assert np.abs(depth["blender"][inner] / depth["vtk"][inner] - 1).max() <= DEPTH_TOLERANCE


def test_export_writes_passes_as_exr(dataset, tmp_path):
    from ccnord_usd.cli.export import export_dataset
    from ccnord_usd.render.passes import read_pass_exr
    from ccnord_usd.render.pipeline import render_dataset

    d = tmp_path / "ds"
    shutil.copytree(dataset, d)
    render_dataset(d, "vtk", "canonical", options=RenderOptions(resolution=RES, supersampling=1), workers=1, quiet=True,
                   passes="normals,instance")
    with pytest.raises(InputError, match=r"albedo\.exr: pass 'albedo' was not rendered"):
        export_dataset(d, tmp_path / "bad", variants="canonical", fmt="png16", quiet=True, passes="albedo")
    info = export_dataset(d, tmp_path / "out", variants="canonical", fmt="png16", quiet=True, passes="normals,instance")
    assert info["written"] == 3
    src = d / "renders" / "vtk" / "scene_00000"
    for name in ("normals", "instance"):
        assert np.array_equal(read_pass_exr(tmp_path / "out" / "scene_00000" / f"{name}.exr"), read_pass_exr(src / f"{name}.exr"))
