"""The declarative core on real generated USD stages: determinism, variants, schemas, minimality, verify."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdLux, UsdShade

import ccnord_usd  # noqa: F401
from ccnord_usd.dataset import catalogue_for, generate_dataset
from ccnord_usd.hashing import sha256_file
from ccnord_usd.illuminants.types import VARIANT_NAMES
from ccnord_usd.manifest import load_manifest
from ccnord_usd.spec import DatasetSpec, spec_from_recipe
from ccnord_usd.usd.validate import validation_errors
from ccnord_usd.verify import verify_dataset
from tests.conftest import run_ccnord


def _stages(d: Path) -> list[Path]:
    return sorted((d / "stages").glob("scene_*.usda"))


def _tree_hashes(d: Path) -> dict[str, str]:
    return {p.relative_to(d).as_posix(): sha256_file(p) for p in sorted(d.rglob("*")) if p.is_file()}


def test_layout_and_manifest(small_dataset: Path) -> None:
    m = load_manifest(small_dataset)
    assert [s["name"] for s in m["scenes"]] == [f"scene_{i:05d}" for i in range(6)]
    assert len(_stages(small_dataset)) == 6
    for s in m["scenes"]:
        assert sha256_file(small_dataset / s["stage"]) == s["sha256"]
        for rel in s["assets"]:
            assert sha256_file(small_dataset / rel) == m["files"][rel]
    assert m["spec"]["seed"] == 11 and m["spec"]["resolution"] == [160, 110]
    for dep in ("usd-core", "numpy", "trimesh"):
        assert m["dependencies"][dep] not in ("", "not installed")
    # every file on disk is in the manifest and vice versa
    on_disk = {k for k in _tree_hashes(small_dataset) if k != "manifest.json" and not k.startswith("renders/")}
    assert on_disk == set(m["files"])


def test_generation_is_byte_identical_across_processes_and_hash_seeds(tmp_path: Path) -> None:
    for name, hash_seed in (("a", "0"), ("b", "12345")):
        r = run_ccnord("generate", str(tmp_path / name), "--scenes", "3", "--seed", "5", "--resolution", "64x44", "-q",
                       env={"PYTHONHASHSEED": hash_seed})
        assert r.returncode == 0, r.stderr
    assert _tree_hashes(tmp_path / "a") == _tree_hashes(tmp_path / "b")


def test_different_seeds_give_different_scenes(tmp_path: Path) -> None:
    a = generate_dataset(tmp_path / "a", spec_from_recipe(1, 2, resolution=(64, 44)), quiet=True).manifest
    b = generate_dataset(tmp_path / "b", spec_from_recipe(2, 2, resolution=(64, 44)), quiet=True).manifest
    assert a["scenes"][0]["sha256"] != b["scenes"][0]["sha256"]
    assert a["scenes"][1]["sha256"] != b["scenes"][1]["sha256"]


def test_every_stage_has_the_26_variants_with_the_catalogue_colours(small_dataset: Path) -> None:
    m = load_manifest(small_dataset)
    catalogue = catalogue_for(DatasetSpec.from_json(m["spec"]))
    for path in _stages(small_dataset):
        stage = Usd.Stage.Open(str(path))
        root = stage.GetDefaultPrim()
        assert root.GetPath() == Sdf.Path("/Scene")
        assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
        vsets = root.GetVariantSets()
        assert vsets.GetNames() == ["illuminant"]  # no variant set but illuminant
        vset = vsets.GetVariantSet("illuminant")
        assert vset.GetVariantNames() == sorted(VARIANT_NAMES)
        assert vset.GetVariantSelection() == "canonical"
        index = root.GetAttribute("ccnord:sceneIndex").Get()
        expected = {ill.name: ill for ill in catalogue.scene_illuminants(11, index)}
        for name in VARIANT_NAMES:
            vset.SetVariantSelection(name)
            light = UsdLux.SphereLight(stage.GetPrimAtPath("/Scene/Light"))
            colour = np.array(light.GetColorAttr().Get(), dtype=np.float64)
            np.testing.assert_allclose(colour, expected[name].rgb, rtol=0, atol=1e-7)
            assert light.GetPrim().GetAttribute("ccnord:illuminant:family").Get() == expected[name].family
            assert light.GetPrim().HasAPI("CCNordIlluminantAPI")
        # Outside the variants nothing authors the colour (which would hide a variant's opinion).
        layer = Sdf.Layer.FindOrOpen(str(path))
        assert layer.GetAttributeAtPath("/Scene/Light.inputs:color") is None


def test_noise_schema_exactly_where_the_policy_says(small_dataset: Path) -> None:
    m = load_manifest(small_dataset)
    noisy_total = 0
    for scene in m["scenes"]:
        stage = Usd.Stage.Open(str(small_dataset / scene["stage"]))
        vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("illuminant")
        for name in VARIANT_NAMES:
            vset.SetVariantSelection(name)
            root = stage.GetDefaultPrim()
            has = root.HasAPI("CCNordNoiseAPI")
            assert has == (name in scene["noise"]), (scene["name"], name)
            if has:
                noisy_total += 1
                assert root.GetAttribute("ccnord:noise:variance").Get() == scene["noise"][name]["variance"]
                assert root.GetAttribute("ccnord:noise:seed").Get() == scene["noise"][name]["seed"]
                assert scene["noise"][name]["variance"] in (1e-4, 2e-4)
        assert "canonical" not in scene["noise"]
    assert 0 < noisy_total < 6 * 25  # some images are noisy, not all


def test_stages_pass_all_usd_validators(small_dataset: Path) -> None:
    for path in _stages(small_dataset):
        assert validation_errors(path) == [], path


def test_stage_minimality(small_dataset: Path) -> None:
    m = load_manifest(small_dataset)
    used_files: set[str] = set()
    for scene in m["scenes"]:
        path = small_dataset / scene["stage"]
        stage = Usd.Stage.Open(str(path))
        prims = list(stage.Traverse())
        bound = set()
        for p in prims:
            if p.IsA(UsdGeom.Mesh):
                mat, _ = UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial()
                assert mat, f"{path}: {p.GetPath()} has no material"
                bound.add(mat.GetPath())
                assert p.GetAttribute("normals").HasValue() and p.GetAttribute("primvars:st").HasValue()
        materials = {p.GetPath() for p in prims if p.IsA(UsdShade.Material)}
        assert materials == bound, f"{path}: unbound materials {materials - bound}"
        lights = [p for p in prims if p.HasAPI(UsdLux.LightAPI)]
        assert len(lights) == 1 and lights[0].GetTypeName() == "SphereLight"
        assert lights[0].GetAttribute("treatAsPoint").Get() is True
        assert lights[0].GetAttribute("inputs:radius").Get() > 0
        names = {p.GetName() for p in prims}
        if scene["setup"] == "closeup":
            assert "Room" not in names and "Surface" in names
        else:
            assert "Room" in names and "Surface" not in names
        for p in prims:  # no empty groups
            if p.GetTypeName() in ("Xform", "Scope") and p.GetPath() != Sdf.Path("/Scene"):
                assert p.GetChildren(), f"{path}: empty {p.GetPath()}"
        # the stage's dependencies are exactly the assets the manifest lists
        layers, assets, unresolved = UsdUtils_compute(path)
        deps = {Path(x).resolve().relative_to(small_dataset.resolve()).as_posix() for x in layers + assets}
        deps.discard(scene["stage"])
        assert deps == set(scene["assets"]), path
        assert unresolved == []
        used_files |= deps | {scene["stage"]}
    assert used_files == set(m["files"])  # no asset written that nothing uses


def UsdUtils_compute(path: Path):
    from pxr import UsdUtils

    layers, assets, unresolved = UsdUtils.ComputeAllDependencies(str(path))
    return [lyr.realPath for lyr in layers], list(assets), list(unresolved)


def test_scene_geometry_rules(small_dataset: Path) -> None:
    """No interpenetration, the light clear of all geometry and bounding the exposure, content in view."""
    m = load_manifest(small_dataset)
    previous: set[str] | None = None
    for scene in m["scenes"]:
        stage = Usd.Stage.Open(str(small_dataset / scene["stage"]))
        cache = UsdGeom.XformCache()
        discs, all_points = [], []
        for p in stage.Traverse():
            if not p.IsA(UsdGeom.Mesh):
                continue
            pts = np.array(p.GetAttribute("points").Get(), dtype=np.float64)
            mtx = np.array(cache.GetLocalToWorldTransform(p), dtype=np.float64)
            world = pts @ mtx[:3, :3] + mtx[3, :3]
            all_points.append(world)
            if p.GetName().startswith("obj_"):
                centre = mtx[3, :2]
                discs.append((centre, np.max(np.linalg.norm(world[:, :2] - centre, axis=1))))
                assert world[:, 2].min() == pytest.approx(0.0, abs=1e-5)  # resting on the support
        for i in range(len(discs)):
            for j in range(i + 1, len(discs)):
                assert np.linalg.norm(discs[i][0] - discs[j][0]) >= discs[i][1] + discs[j][1]
        light = stage.GetPrimAtPath("/Scene/Light")
        lpos = np.array(cache.GetLocalToWorldTransform(light).ExtractTranslation())
        d_min_sampled = min(np.linalg.norm(w - lpos, axis=1).min() for w in all_points)
        radius = light.GetAttribute("inputs:radius").Get()
        assert d_min_sampled > radius  # the light sphere is clear of all geometry
        if stage.GetPrimAtPath("/Scene").GetAttribute("ccnord:generatorVersion").Get() == "0.1.0":
            intensity = light.GetAttribute("inputs:intensity").Get()
            d_bound = math.sqrt(intensity / math.pi)
            assert d_bound <= d_min_sampled + 1e-4  # 0.1.0: intensity = pi * d_min^2 with d_min a true lower bound
            assert d_bound > radius
        # 0.2.0 exposes from a ray-cast estimate of the image: tests/test_scene_exposure.py
        # the camera looks at the content: object centres project inside the frame
        cam = UsdGeom.Camera(stage.GetPrimAtPath("/Scene/Camera")).GetCamera()
        frustum = cam.frustum
        inside = [frustum.Intersects(gf_point(c, 0.05)) for c, _ in discs]
        if scene["setup"] == "closeup":
            assert all(inside), scene["name"]  # close-up: every object in the frame
        elif stage.GetPrimAtPath("/Scene").GetAttribute("ccnord:generatorVersion").Get() == "0.1.0":
            assert sum(inside) >= (len(inside) + 1) // 2, scene["name"]  # indoor: camera inside the room faces the content
        else:
            # 0.2.0 keeps the camera 0.7 m clear of furniture and limits what one object may cover
            # (tests/test_scene_composition.py), so fewer pieces fit the frame; it still faces the content.
            assert sum(inside) >= max(1, len(inside) // 3), scene["name"]
        assets = set(scene["assets"])
        if previous is not None:
            assert assets - previous, f"{scene['name']} repeats every asset of the previous scene"
        previous = assets


def gf_point(c, z):
    from pxr import Gf

    return Gf.Vec3d(float(c[0]), float(c[1]), float(z))


def test_verify_passes_then_names_a_changed_stage_and_asset(small_dataset: Path, tmp_path: Path) -> None:
    d = tmp_path / "copy"
    shutil.copytree(small_dataset, d)
    report = verify_dataset(d)
    assert report.ok, report.to_json()
    r = run_ccnord("verify", str(d))
    assert r.returncode == 0, r.stdout + r.stderr
    stage = d / "stages" / "scene_00002.usda"
    data = bytearray(stage.read_bytes())
    data[len(data) // 2] ^= 0x01
    stage.write_bytes(bytes(data))
    asset = sorted((d / "assets" / "textures").glob("*.png"))[0]
    data = bytearray(asset.read_bytes())
    data[-20] ^= 0x01
    asset.write_bytes(bytes(data))
    (d / "assets" / "layers" / "camera_rig.usda").unlink()
    r = run_ccnord("verify", str(d))
    assert r.returncode == 1
    assert "differs: stages/scene_00002.usda" in r.stdout
    assert f"differs: assets/textures/{asset.name}" in r.stdout
    assert "missing: assets/layers/camera_rig.usda" in r.stdout
    r = run_ccnord("verify", str(d), "--json")
    assert r.returncode == 1 and not json.loads(r.stdout)["ok"]


def test_cli_bad_input(small_dataset: Path, tmp_path: Path) -> None:
    # refuses to overwrite a dataset without --force; nothing changes
    before = _tree_hashes(small_dataset)
    r = run_ccnord("generate", str(small_dataset), "--scenes", "1", "--seed", "1")
    assert r.returncode == 2 and "already holds a dataset" in r.stderr and str(small_dataset) in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert _tree_hashes(small_dataset) == before
    # missing, malformed and newer-format manifests
    r = run_ccnord("verify", str(tmp_path / "nothing"))
    assert r.returncode == 2 and "manifest.json" in r.stderr
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "manifest.json").write_text("{ not json")
    r = run_ccnord("verify", str(bad))
    assert r.returncode == 2 and "malformed manifest" in r.stderr
    newer = json.loads((small_dataset / "manifest.json").read_text())
    newer["format_version"] = 99
    (bad / "manifest.json").write_text(json.dumps(newer))
    r = run_ccnord("verify", str(bad))
    assert r.returncode == 2 and "newer" in r.stderr
    r = run_ccnord("inspect", str(tmp_path / "none.usda"))
    assert r.returncode == 2 and "none.usda" in r.stderr
    r = run_ccnord("generate", str(tmp_path / "x"), "--scenes", "0", "--seed", "1")
    assert r.returncode == 2
    r = run_ccnord("generate", str(tmp_path / "x"), "--scenes", "1", "--seed", "1", "--resolution", "abc")
    assert r.returncode == 2


def test_force_replaces(tmp_path: Path) -> None:
    d = tmp_path / "d"
    assert run_ccnord("generate", str(d), "--scenes", "2", "--seed", "3", "--resolution", "64x44", "-q").returncode == 0
    r = run_ccnord("generate", str(d), "--scenes", "1", "--seed", "4", "--resolution", "64x44", "-q", "--force")
    assert r.returncode == 0, r.stderr
    report = verify_dataset(d)
    assert len(_stages(d)) == 1 and report.ok, report.to_json()


def test_inspect_lists_variants_and_noise(small_dataset: Path) -> None:
    r = run_ccnord("inspect", str(small_dataset / "stages" / "scene_00000.usda"), "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert len(info["variants"]) == 26 and info["defaultVariant"] == "canonical"
    assert info["resolution"] == [160, 110]
    assert info["light"]["treatAsPoint"] is True
    m = load_manifest(small_dataset)
    noisy = {v["name"] for v in info["variants"] if v["noise"]}
    assert noisy == set(m["scenes"][0]["noise"])
    r = run_ccnord("inspect", str(small_dataset / "stages" / "scene_00000.usda"))
    assert r.returncode == 0 and "cluster_17" in r.stdout


def test_help_on_every_command() -> None:
    for cmd in ("generate", "verify", "inspect", "illuminants", "render", "render-stage", "benchmark", "demo"):
        r = run_ccnord(cmd, "--help")
        assert r.returncode == 0 and "usage" in r.stdout


def test_user_meshes_and_textures_join_the_pools(tmp_path: Path) -> None:
    import trimesh
    from PIL import Image

    meshes, textures = tmp_path / "meshes", tmp_path / "textures"
    meshes.mkdir()
    textures.mkdir()
    trimesh.creation.icosphere(subdivisions=2, radius=3.0).export(meshes / "ball.obj")
    trimesh.creation.box(extents=(1.0, 2.0, 0.5)).export(meshes / "brick.ply")
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 255, (40, 60, 3), dtype=np.uint8)).save(textures / "noise.png")
    d = tmp_path / "d"
    r = run_ccnord("generate", str(d), "--scenes", "8", "--seed", "9", "--resolution", "64x44", "-q",
                   "--user-meshes", str(meshes), "--user-textures", str(textures))
    assert r.returncode == 0, r.stderr
    m = load_manifest(d)
    files = set(m["files"])
    assert m["spec"]["user_meshes"] == str(meshes) and m["spec"]["user_textures"] == str(textures)
    assert any(f.startswith("assets/textures/user_tex_") for f in files) or any(
        f.startswith("assets/meshes/user_mesh_") for f in files)
    assert verify_dataset(d).ok
    r = run_ccnord("generate", str(tmp_path / "e"), "--scenes", "1", "--seed", "9", "--user-meshes", str(tmp_path / "nope"))
    assert r.returncode == 2 and "nope" in r.stderr


def test_generation_from_the_real_illuminant_files_is_recorded_and_verifies(tmp_path: Path) -> None:
    from ccnord_usd.illuminants import model as model_mod
    from ccnord_usd.hashing import sha256_file as sha

    sources = model_mod.shared_sources()
    if sources is None:
        pytest.skip(f"shared illuminant files not found in {model_mod.shared_illuminant_dir()}")
    d = tmp_path / "real"
    args = [f"--illuminant-source={name}={path}" for name, path in sorted(sources.items())]
    r = run_ccnord("generate", str(d), "--scenes", "2", "--seed", "4", "--resolution", "64x44", "-q", *args)
    assert r.returncode == 0, r.stderr
    m = load_manifest(d)
    assert m["illuminant_source"]["kind"] == "files"
    recorded = json.dumps(m["illuminant_source"])
    for path in sources.values():
        assert sha(path) in recorded  # each file's SHA-256 is in the manifest
    info = json.loads(run_ccnord("inspect", str(d / "stages" / "scene_00000.usda"), "--json").stdout)
    cluster_sources = [v["source"] for v in info["variants"] if v["name"].startswith("cluster_")]
    assert all(s.split(":")[0] in sources for s in cluster_sources)  # drawn from real members
    assert run_ccnord("verify", str(d)).returncode == 0


def test_verify_catches_a_tampered_manifest(small_dataset: Path, tmp_path: Path) -> None:
    """The manifest is itself compared with the regenerated one (issue 16): a recorded hash edited to
    match a tampered file, or an invented entry, is caught even when every file is untouched."""
    d = tmp_path / "copy"
    shutil.copytree(small_dataset, d)
    path = d / "manifest.json"
    manifest = json.loads(path.read_text())
    rel = sorted(k for k in manifest["files"] if k.startswith("stages/"))[0]
    entry = manifest["files"][rel]
    if isinstance(entry, dict):
        key = next(k for k, v in entry.items() if isinstance(v, str) and len(v) == 64)
        entry[key] = "0" * 64
    else:
        manifest["files"][rel] = "0" * 64
    manifest["files"]["stages/scene_99999.usda"] = manifest["files"][rel]
    path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    r = run_ccnord("verify", str(d))
    assert r.returncode == 1, r.stdout + r.stderr
    assert "differs: manifest.json" in r.stdout
    assert "missing: stages/scene_99999.usda" in r.stdout
    assert f"differs: {rel}" not in r.stdout  # the stage itself is intact


# --- verify and the manifest in process, on a one-scene dataset (issue 16) ---------------------------------
# Small and in-process so that mutation testing (bench/mutation.py) can run them once per mutant.


@pytest.fixture(scope="module")
def one_scene(tmp_path_factory) -> Path:
    """A generated dataset of one scene at 16x12 pixels, small pools (about 1 s to regenerate)."""
    d = tmp_path_factory.mktemp("one") / "dataset"
    generate_dataset(d, spec_from_recipe(11, 1, resolution=(16, 12), texture_size=32), quiet=True)
    return d


def _copy_of(src: Path, tmp_path: Path) -> Path:
    d = tmp_path / "copy"
    shutil.copytree(src, d)
    return d


def test_verify_checks_every_recorded_file_and_the_manifest(one_scene: Path, tmp_path: Path) -> None:
    """One check per file the manifest records plus one for the manifest; a missing file and a
    changed file are told apart, and either alone makes the report fail."""
    d = _copy_of(one_scene, tmp_path)
    files = sorted(load_manifest(d)["files"])
    rep = verify_dataset(d)
    assert rep.to_json() == {"ok": True, "checked": len(files) + 1, "differing": [], "missing": [],
                             "version_notes": []}
    mesh = next(f for f in files if f.startswith("assets/meshes/"))
    (d / mesh).unlink()
    rep = verify_dataset(d)
    assert (rep.ok, rep.missing, rep.differing, rep.checked) == (False, [mesh], [], len(files) + 1)
    assert rep.to_json()["ok"] is False
    shutil.copy2(one_scene / mesh, d / mesh)
    stage = next(f for f in files if f.startswith("stages/"))
    (d / stage).write_bytes((d / stage).read_bytes() + b"\n")
    rep = verify_dataset(d)
    assert (rep.ok, rep.missing, rep.differing) == (False, [], [stage])


def test_verify_names_a_file_the_manifest_does_not_know(one_scene: Path, tmp_path: Path) -> None:
    """A foreign file under stages/ is reported; one the manifest lists but generation does not make is
    reported as differing when present (and the manifest with it), as missing when absent."""
    d = _copy_of(one_scene, tmp_path)
    (d / "stages" / "notes.txt").write_text("x")
    rep = verify_dataset(d)
    assert rep.differing == ["stages/notes.txt (not in the manifest)"] and rep.missing == [] and not rep.ok
    path = d / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["files"]["stages/notes.txt"] = sha256_file(d / "stages" / "notes.txt")
    manifest["files"]["stages/gone.usda"] = "0" * 64
    path.write_text(json.dumps(manifest))
    rep = verify_dataset(d)
    assert rep.differing == ["stages/notes.txt", "manifest.json"] and rep.missing == ["stages/gone.usda"]
    assert rep.checked == len(manifest["files"]) + 1


def test_verify_notes_dependency_versions_that_differ(one_scene: Path, tmp_path: Path) -> None:
    """A recorded version other than the running one gives a note naming both (a missing entry reads
    None); the manifest then differs from the regenerated one."""
    from ccnord_usd.manifest import dependency_versions

    d = _copy_of(one_scene, tmp_path)
    path = d / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["dependencies"]["numpy"] = "0.0.1"
    del manifest["dependencies"]["scipy"]
    path.write_text(json.dumps(manifest))
    rep = verify_dataset(d)
    running = dependency_versions()
    assert rep.version_notes == [f"numpy: manifest has 0.0.1, running {running['numpy']}",
                                 f"scipy: manifest has None, running {running['scipy']}"]
    assert rep.differing == ["manifest.json"] and rep.missing == []


def test_verify_refuses_a_malformed_spec_naming_the_manifest(one_scene: Path, tmp_path: Path) -> None:
    d = _copy_of(one_scene, tmp_path)
    path = d / "manifest.json"
    good = json.loads(path.read_text())
    from ccnord_usd.errors import InputError

    for spoil in (lambda s: s.pop("seed"), lambda s: s.update(resolution=[16]), lambda s: s.update(scenes="x"),
                  lambda s: s.update(setups=None)):
        manifest = json.loads(json.dumps(good))
        spoil(manifest["spec"])
        path.write_text(json.dumps(manifest))
        with pytest.raises(InputError) as info:
            verify_dataset(d)
        assert str(info.value).startswith(f"{path}: malformed spec in manifest (")
        assert "\n" not in str(info.value)


def test_verify_regenerates_in_a_temporary_folder_and_removes_orphans(one_scene: Path, tmp_path: Path,
                                                                      monkeypatch) -> None:
    """The regeneration goes to a ``ccnord-verify-<pid>-`` folder of the temporary directory, which is gone
    afterwards; such folders of dead processes (a verify killed with -9) are removed, others stay."""
    import os
    import subprocess
    import sys
    import tempfile

    d = _copy_of(one_scene, tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    (tmp / f"ccnord-verify-{dead}-abc").mkdir()
    (tmp / f"ccnord-verify-{os.getpid()}-live").mkdir()
    (tmp / f"other-{dead}-abc").mkdir()
    seen: list[str] = []
    real = tempfile.TemporaryDirectory

    def watching(*args, **kwargs):
        t = real(*args, **kwargs)
        seen.append(t.name)
        return t

    monkeypatch.setattr(tempfile, "TemporaryDirectory", watching)
    assert verify_dataset(d).ok
    assert sorted(p.name for p in tmp.iterdir()) == sorted([f"ccnord-verify-{os.getpid()}-live", f"other-{dead}-abc"])
    assert len(seen) == 1 and Path(seen[0]).parent == tmp
    assert Path(seen[0]).name.startswith(f"ccnord-verify-{os.getpid()}-")


def test_manifest_text_is_canonical_and_load_refuses_bad_manifests(tmp_path: Path) -> None:
    """dumps: sorted keys, one-space indent, ASCII, a trailing newline, no NaN; load_manifest names the file
    and the problem for each kind of bad manifest and reads a good one back."""
    from ccnord_usd.errors import InputError
    from ccnord_usd.manifest import MANIFEST_NAME, dumps, load_manifest, new_manifest, write_manifest
    from ccnord_usd.version import MANIFEST_FORMAT_VERSION

    text = dumps({"b": 1, "a": {"d": [1, 2], "c": "é"}})
    assert text == '{\n "a": {\n  "c": "\\u00e9",\n  "d": [\n   1,\n   2\n  ]\n },\n "b": 1\n}\n'
    with pytest.raises(ValueError):
        dumps({"x": float("nan")})
    m = new_manifest({"generator_version": "9.9.9", "seed": 1}, {"s": 1}, {"t": 2}, [{"stage": "x"}],
                     {"b.usda": "2", "a.usda": "1"})
    assert m["format_version"] == MANIFEST_FORMAT_VERSION and m["generator"] == {"name": "ccnord-usd", "version": "9.9.9"}
    assert list(m["files"]) == ["a.usda", "b.usda"] and m["spec"] == {"generator_version": "9.9.9", "seed": 1}
    assert (m["illuminant_source"], m["illuminants"], m["scenes"]) == ({"s": 1}, {"t": 2}, [{"stage": "x"}])
    from ccnord_usd.version import LEGACY_GENERATOR_VERSION

    assert new_manifest({}, {}, {}, [], {})["generator"]["version"] == LEGACY_GENERATOR_VERSION
    d = tmp_path / "d"
    d.mkdir()
    path = write_manifest(d, m)
    assert path == d / MANIFEST_NAME and path.read_text() == dumps(m)
    assert load_manifest(d) == m
    cases = [
        ("{ not json", "malformed manifest: Expecting property name enclosed in double quotes at line 1 column 3"),
        ("[1]", "malformed manifest: top level is not an object"),
        ('{"format_version": "1"}', "malformed manifest: no integer format_version"),
        (json.dumps({**m, "format_version": MANIFEST_FORMAT_VERSION + 1}),
         f"manifest format {MANIFEST_FORMAT_VERSION + 1} is newer than this ccnord-usd understands "
         f"({MANIFEST_FORMAT_VERSION}); upgrade ccnord-usd"),
    ] + [(json.dumps({k: v for k, v in m.items() if k != key}), f"malformed manifest: missing key {key!r}")
         for key in ("generator", "spec", "scenes", "files")]
    for body, message in cases:
        path.write_text(body)
        with pytest.raises(InputError) as info:
            load_manifest(d)
        assert str(info.value) == f"{path}: {message}"
    path.write_text(json.dumps({**m, "format_version": MANIFEST_FORMAT_VERSION}))
    assert load_manifest(d)["format_version"] == MANIFEST_FORMAT_VERSION  # the current format is read
    path.write_bytes(b"\xff\xfe{}")
    with pytest.raises(InputError, match=r"unreadable manifest"):
        load_manifest(d)
    path.unlink()
    with pytest.raises(InputError) as info:
        load_manifest(d)
    assert str(info.value) == f"{path}: no manifest (is {d} a dataset made by 'ccnord generate'?)"


def test_record_renders_adds_one_backend_and_keeps_the_rest(tmp_path: Path) -> None:
    from ccnord_usd.manifest import dumps, load_manifest, new_manifest, record_renders, write_manifest

    d = tmp_path / "d"
    d.mkdir()
    m = new_manifest({"seed": 1}, {}, {}, [], {"a": "1"})
    write_manifest(d, m)
    record_renders(d, "vtk", {"images": {"r/v.exr": "ab"}})
    record_renders(d, "blender", {"images": {}})
    record_renders(d, "vtk", {"images": {"r/v.exr": "cd"}})
    got = load_manifest(d)
    assert list(got["renders"]) == ["blender", "vtk"]  # sorted, the second vtk record replaced the first
    assert got["renders"]["vtk"] == {"images": {"r/v.exr": "cd"}} and got["renders"]["blender"] == {"images": {}}
    assert {k: v for k, v in got.items() if k != "renders"} == m
    assert (d / "manifest.json").read_text() == dumps(got)


def test_dependency_versions_are_the_installed_ones() -> None:
    from importlib.metadata import version

    from ccnord_usd.manifest import OUTPUT_DEPENDENCIES, dependency_versions

    got = dependency_versions()
    assert list(got) == [*OUTPUT_DEPENDENCIES, "zlib (Pillow)"]
    assert got["numpy"] == np.__version__ and got["usd-core"] == version("usd-core")
    assert dependency_versions(("numpy", "no-such-distribution-xyz")) == {
        "numpy": np.__version__, "no-such-distribution-xyz": "not installed", "zlib (Pillow)": got["zlib (Pillow)"]}
    from PIL import features

    assert got["zlib (Pillow)"] == str(features.version("zlib"))
