"""Multi-light scenes (issue 14 items 1-2): generation, per-light renders, exact mixing, per-pixel truth.

Real parts throughout: generated datasets (generator 0.2.0, whose single-light bytes are guarded by
tests/test_generator_versions.py), real VTK renders at tiny resolutions, real EXR files, the dataset
reader, ``ccnord verify`` and ``ccnord export``; one Blender render of the hand-written two-light
stage (stages/examples/two_lights.usda) at 48x32.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdLux

from ccnord_usd.cli import main
from ccnord_usd.exr import read_exr, write_exr
from ccnord_usd.reader import open_dataset
from ccnord_usd.render.mixing import derive_mixed, light_shares, mix_lights, scene_light_paths, write_solo_layer
from ccnord_usd.scene.exposure import REC709_LUMINANCE, SceneRayCaster, scene_meshes
from ccnord_usd.spec import DatasetSpec, spec_from_recipe
from render_backends.base import RenderOptions, open_stage_with_variant

REPO = Path(__file__).resolve().parents[1]
TWO_LIGHTS = REPO / "stages" / "examples" / "two_lights.usda"
ORANGE, BLUE = (1.0, 0.6, 0.25), (0.3, 0.6, 1.0)
GEN = "0.2.0"  # a frozen scene model: other sessions' work on the newest version cannot move these numbers


def _generate(out: Path, lights: int | None, scenes: int = 1, seed: int = 21, res: str = "64x44") -> Path:
    argv = ["generate", str(out), "--scenes", str(scenes), "--seed", str(seed), "--resolution", res,
            "--generator-version", GEN, "-q"]
    if lights is not None:
        argv += ["--lights", str(lights)]
    assert main(argv) == 0
    return out


def _hashes(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(root.rglob("*")) if p.is_file()}


def _colours(stage_path: Path, variant: str) -> list[tuple[float, ...]]:
    stage = open_stage_with_variant(stage_path, variant)
    return [tuple(float(c) for c in UsdLux.LightAPI(stage.GetPrimAtPath(p)).GetColorAttr().Get()) for p in scene_light_paths(stage)]


@pytest.fixture(scope="module")
def vtk():
    from render_backends.vtk_backend.backend import VTKBackend

    b = VTKBackend()
    yield b
    b.close()


@pytest.fixture(scope="module")
def rendered2(tmp_path_factory) -> Path:
    """A rendered 2-light dataset (1 scene, 64x44, VTK)."""
    d = _generate(tmp_path_factory.mktemp("ml2") / "d", 2)
    assert main(["render", str(d), "--workers", "1", "--json"]) == 0
    return d


# ----------------------------------------------------------------------------------- spec and CLI


def test_the_lights_setting_is_left_out_for_one_light_and_checked() -> None:
    one = spec_from_recipe(3, 2)
    assert "lights" not in one.to_json() and DatasetSpec.from_json(one.to_json()).lights == 1
    three = spec_from_recipe(3, 2, lights=3)
    assert three.to_json()["lights"] == 3 and DatasetSpec.from_json(three.to_json()) == three
    with pytest.raises(ValueError, match="lights must be an integer in"):
        spec_from_recipe(3, 2, lights=4)
    with pytest.raises(ValueError, match="needs generator 0.2.0"):
        spec_from_recipe(3, 2, lights=2, generator_version="0.1.0")


def test_cli_rejects_four_lights_in_one_line(tmp_path: Path, capsys) -> None:
    assert main(["generate", str(tmp_path / "d"), "--scenes", "1", "--seed", "1", "--lights", "4", "-q"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lights" in err[0]
    assert not (tmp_path / "d" / "manifest.json").exists()


def test_one_light_is_todays_dataset_byte_for_byte(tmp_path: Path) -> None:
    a = _generate(tmp_path / "a", None, scenes=2)
    b = _generate(tmp_path / "b", 1, scenes=2)
    assert _hashes(a) == _hashes(b)
    stage = Usd.Stage.Open(str(a / "stages" / "scene_00000.usda"))
    assert len(scene_light_paths(stage)) == 1
    assert "lights" not in json.loads((a / "manifest.json").read_text())["spec"]


# ------------------------------------------------------------------------------ generated stages


def test_extra_lights_keep_the_scene_and_the_key_colours(tmp_path: Path) -> None:
    one = _generate(tmp_path / "one", None, scenes=2, seed=8)
    three = _generate(tmp_path / "three", 3, scenes=2, seed=8)
    for index in range(2):
        s1 = one / "stages" / f"scene_{index:05d}.usda"
        s3 = three / "stages" / f"scene_{index:05d}.usda"
        st3 = Usd.Stage.Open(str(s3))
        assert scene_light_paths(st3) == ("/Scene/Light", "/Scene/Light_1", "/Scene/Light_2")
        st1 = Usd.Stage.Open(str(s1))
        # same camera, geometry and key-light position (the extra lights have their own rng)
        for path in ("/Scene/Camera", "/Scene/Geometry/obj_00"):
            a = st1.GetPrimAtPath(path).GetAttribute("xformOp:transform").Get()
            assert a == st3.GetPrimAtPath(path).GetAttribute("xformOp:transform").Get()
        key1 = st1.GetPrimAtPath("/Scene/Light").GetAttribute("xformOp:translate").Get()
        assert key1 == st3.GetPrimAtPath("/Scene/Light").GetAttribute("xformOp:translate").Get()
        positions = [np.array(st3.GetPrimAtPath(p).GetAttribute("xformOp:translate").Get()) for p in scene_light_paths(st3)]
        assert min(np.linalg.norm(positions[i] - positions[j]) for i in range(3) for j in range(i)) > 0.05
        cluster = {tuple(round(c, 6) for c in _colours(s1, f"cluster_{j:02d}")[0]) for j in range(18)}
        assert _colours(s3, "canonical") == [(1.0, 1.0, 1.0)] * 3
        for variant in ("cluster_00", "cluster_07", "offctc_00", "offctc_06"):
            key, *extra = _colours(s3, variant)
            assert key == _colours(s1, variant)[0]  # the key light keeps the paper's colour of the variant
            for c in extra:
                assert tuple(round(v, 6) for v in c) in cluster  # drawn from the scene's cluster lights
                assert c != key


def test_exposure_holds_for_the_sum_of_the_lights(tmp_path: Path) -> None:
    from ccnord_usd.dataset import catalogue_for
    from ccnord_usd.scene.generate import exposure_rule, generate_scene
    from ccnord_usd.scene.pool import AssetPool

    spec = spec_from_recipe(8, 3, resolution=(64, 44), generator_version=GEN, lights=3)
    pool = AssetPool(spec)
    rule = exposure_rule(spec)
    for index in range(3):
        scene = generate_scene(spec, pool, catalogue_for(spec), index)
        assert len(scene.all_lights) == 3
        caster = SceneRayCaster(scene_meshes(scene.objects[:1], pool) + scene_meshes(scene.objects[1:], pool), enclosure=1)
        hits = caster.camera_hits(scene.camera, scene.resolution)
        total = sum(caster.estimate(scene.camera, scene.resolution, lt.position, hits=hits).radiance * lt.intensity
                    for lt in scene.all_lights)
        y = total @ REC709_LUMINANCE
        assert np.percentile(y, rule.percentile) <= rule.target * (1 + 1e-9)
        assert np.percentile(y, 50) <= rule.median_max
        assert np.percentile(y, rule.percentile) >= 0.25 * rule.target  # exposed, not just dark
        for lt in scene.all_lights[1:]:
            assert 0 < lt.radius <= 0.5 * lt.min_distance + 1e-12


# ------------------------------------------------------------------------- per-light renders (VTK)


@pytest.mark.parametrize("lights", [2, 3])
def test_vtk_derived_variants_equal_full_renders(tmp_path: Path, vtk, lights: int) -> None:
    d = _generate(tmp_path / "d", lights, res="56x39")
    assert main(["render", str(d), "--workers", "1", "--json"]) == 0
    folder = d / "renders" / "vtk" / "scene_00000"
    assert sorted(p.name for p in folder.glob("canonical_light*.exr")) == [f"canonical_light{k}.exr" for k in range(lights)]
    ds = open_dataset(d)
    renders, _shares, lit = ds.light_renders("scene_00000", lights)
    assert np.array_equal(ds["scene_00000", "canonical"]["image"], mix_lights(renders, [(1.0, 1.0, 1.0)] * lights))
    stage = d / "stages" / "scene_00000.usda"
    opts = RenderOptions()
    for variant in ("cluster_04", "offctc_02"):
        full = vtk.render(stage, variant, opts)
        mixed = mix_lights(renders, _colours(stage, variant))
        on = full > 0
        assert on.mean() > 0.5
        rel = np.abs(mixed[on].astype(np.float64) - full[on]) / full[on]
        assert rel.max() <= 1e-6, rel.max()
        assert np.array_equal(mixed[~on], full[~on])
        rec = ds["scene_00000", variant]
        want = derive_mixed(renders, _colours(stage, variant), rec["noise_variance"] or None, rec["noise_seed"])
        assert np.array_equal(rec["image"], want)  # the reader's derived image, noise included


def test_reader_map_and_export_of_a_two_light_dataset(rendered2: Path, tmp_path: Path) -> None:
    ds = open_dataset(rendered2)
    rec = ds["scene_00000", "cluster_02"]
    m = rec["illuminant_map"]
    assert m.dtype == np.float32 and m.shape == rec["image"].shape
    assert rec["lights"].shape == (2, 3)
    renders, shares, lit = ds.light_renders("scene_00000", 2)
    y = [r.astype(np.float64) @ REC709_LUMINANCE for r in renders]
    w0 = np.where(lit, y[0] / np.where(lit, y[0] + y[1], 1.0), 0.5)
    want = w0[..., None] * rec["lights"][0] + (1 - w0[..., None]) * rec["lights"][1]
    assert np.abs(m - want).max() < 1e-5
    assert np.allclose(m[~lit], rec["lights"].mean(axis=0), atol=1e-6)  # black pixels: equal shares
    out = tmp_path / "exp"
    assert main(["export", str(rendered2), str(out), "--variants", "cluster_02", "--illuminant-map", "--quiet"]) == 0
    assert np.array_equal(read_exr(out / "scene_00000" / "cluster_02_illuminant_map.exr")[0], m)
    with open(rendered2 / "renders" / "vtk" / "ground_truth.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(len(r["lights"].split(";")) == 2 for r in rows)


def test_verify_checks_the_per_light_renders(rendered2: Path, tmp_path: Path) -> None:
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(rendered2, copy)
    assert main(["verify", str(copy), "-q"]) == 0
    path = copy / "renders" / "vtk" / "scene_00000" / "canonical_light1.exr"
    img, _ = read_exr(path)
    write_exr(path, img * np.float32(1.5))
    assert main(["verify", str(copy), "-q"]) == 1


def test_single_light_renders_keep_their_form(tmp_path: Path) -> None:
    d = _generate(tmp_path / "d", None, res="40x28")
    assert main(["render", str(d), "--workers", "1", "--json"]) == 0
    folder = d / "renders" / "vtk"
    assert not list(folder.rglob("canonical_light*"))
    record = json.loads((folder / "scene_00000" / "record.json").read_text())
    assert "light_renders" not in record and all("lights_rgb" not in e for e in record["images"].values())
    header = (folder / "ground_truth.csv").read_text().splitlines()[0]
    assert header == "scene,variant,file,r,g,b,noise_variance,noise_seed"
    rec = open_dataset(d)["scene_00000", "cluster_01"]
    assert rec["illuminant_map"].shape == rec["image"].shape
    assert np.array_equal(rec["illuminant_map"][5, 7], rec["illuminant"].astype(np.float32))
    assert rec["lit"] is None


# --------------------------------------------------------------------- the hand-written two lights


def _closed_form_map(width: int, height: int, row: int, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shares of Light at pixel centres of ``row`` and the white image there (two_lights.usda)."""
    fw, fh = 3.0 * 0.36 / 0.35, 3.0 * 0.24 / 0.35  # field of the camera 3 m above the plane
    x = ((cols + 0.5) / width - 0.5) * fw
    y = (0.5 - (row + 0.5) / height) * fh
    s0 = math.pi / ((x + 0.8) ** 2 + y**2 + 1.0) ** 1.5
    s1 = 2 * math.pi / ((x - 0.8) ** 2 + y**2 + 1.0) ** 1.5
    return s0 / (s0 + s1), 0.8 / math.pi * (s0 + s1)


def test_two_lights_stage_map_has_its_closed_form(tmp_path: Path, vtk) -> None:
    stage = Usd.Stage.Open(str(TWO_LIGHTS))
    paths = scene_light_paths(stage)
    assert paths == ("/Scene/Light", "/Scene/Light_1")
    opts = RenderOptions(resolution=(96, 64), supersampling=3)
    renders = [vtk.render(write_solo_layer(TWO_LIGHTS, paths, k, tmp_path / f"solo{k}.usda"), "mixed", opts) for k in range(2)]
    shares, lit = light_shares(renders)
    assert lit.all()
    row, cols = 31, np.arange(96)
    w0, white = _closed_form_map(96, 64, row, cols)
    assert np.abs(shares[0, row] - w0).max() < 2e-3
    assert w0[0] > 0.5 > w0[-1]  # the line runs from Light's side to Light_1's
    total = (renders[0] + renders[1])[row, :, 1]
    assert np.abs(total / white - 1).max() < 5e-3
    full = vtk.render(TWO_LIGHTS, "mixed", opts)
    mixed = mix_lights(renders, [ORANGE, BLUE])
    assert (np.abs(mixed.astype(np.float64) - full) / full).max() <= 1e-6
    from ccnord_usd.render.mixing import illuminant_map

    m = illuminant_map(shares, [ORANGE, BLUE])[row]
    want = w0[:, None] * np.array(ORANGE) + (1 - w0[:, None]) * np.array(BLUE)
    assert np.abs(m - want).max() < 2e-3


@pytest.mark.blender
@pytest.mark.skipif(not (REPO / ".venv-blender" / "bin" / "python").is_file() and not os.environ.get("CCNORD_BLENDER"),
                    reason="Blender venv absent and $CCNORD_BLENDER unset")
def test_blender_mixes_two_lights_within_sampling_noise(tmp_path: Path) -> None:
    from render_backends.base import get_backend

    b = get_backend("blender")()
    try:
        paths = scene_light_paths(Usd.Stage.Open(str(TWO_LIGHTS)))
        opts = RenderOptions(resolution=(48, 32), samples=32, threads=2)
        full = b.render(TWO_LIGHTS, "mixed", opts)
        again = b.render(TWO_LIGHTS, "mixed", RenderOptions(resolution=(48, 32), samples=32, threads=2, extra={"seed": "7"}))
        renders = [b.render(write_solo_layer(TWO_LIGHTS, paths, k, tmp_path / f"solo{k}.usda"), "canonical", opts) for k in range(2)]
    finally:
        b.close()
    mixed = mix_lights(renders, [ORANGE, BLUE])
    noise = float(np.sqrt(np.mean((full.astype(np.float64) - again) ** 2)))
    diff = float(np.sqrt(np.mean((full.astype(np.float64) - mixed) ** 2)))
    assert noise > 0 and diff <= 2.0 * noise, (diff, noise)
    assert abs(float(mixed.mean()) / float(full.mean()) - 1) < 0.01
    # and the per-pixel truth of the Blender renders follows the closed form too (noisy: loose bound)
    shares, _lit = light_shares(renders)
    w0, _white = _closed_form_map(48, 32, 15, np.arange(48))
    assert np.median(np.abs(shares[0, 15] - w0)) < 0.05


def test_strategy_render_of_a_multi_light_dataset_has_no_per_pixel_truth(tmp_path: Path) -> None:
    d = _generate(tmp_path / "d", 2, res="32x22")
    assert main(["render", str(d), "--workers", "1", "--strategy", "render", "--variants", "canonical,cluster_01", "--json"]) == 0
    assert not list((d / "renders" / "vtk").rglob("canonical_light*"))
    rec = open_dataset(d)["scene_00000", "cluster_01"]
    assert rec["stored"] and rec["illuminant_map"] is None and rec["lit"] is None
    assert rec["lights"].shape == (2, 3)
