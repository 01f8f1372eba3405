"""``ccnord package``: one scene as a .usdz that reopens with every variant and resolving textures."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from pxr import Usd, UsdShade

from ccnord_usd.usd.validate import validation_errors
from tests.conftest import REPO, run_ccnord

DATASET = REPO / "stages" / "examples" / "dataset"


def test_package_keeps_variants_textures_and_the_stage_bytes(tmp_path: Path) -> None:
    stage = DATASET / "stages" / "scene_00000.usda"
    out = tmp_path / "scene.usdz"
    r = run_ccnord("package", str(stage), "-o", str(out))
    assert r.returncode == 0, r.stderr
    with zipfile.ZipFile(out) as z:
        names = z.namelist()
        assert names[0] == "stages/scene_00000.usda"  # USDZ: the root layer first
        assert z.read(names[0]) == stage.read_bytes()
        assert "assets/layers/camera_rig.usda" in names
        assert all(i.compress_type == zipfile.ZIP_STORED for i in z.infolist())
    opened = Usd.Stage.Open(str(out))
    root = opened.GetDefaultPrim()
    vset = root.GetVariantSets().GetVariantSet("illuminant")
    assert len(vset.GetVariantNames()) == 26
    textures = []
    for prim in opened.Traverse():
        if prim.IsA(UsdShade.Shader) and prim.GetAttribute("inputs:file"):
            asset = prim.GetAttribute("inputs:file").Get()
            textures.append(asset)
    assert textures and all(a.resolvedPath.startswith(str(out) + "[assets/textures/") for a in textures)
    meshes = [p for p in opened.Traverse() if p.GetTypeName() == "Mesh" and p.GetAttribute("points").Get()]
    assert meshes
    with Usd.EditContext(opened, opened.GetSessionLayer()):
        vset.SetVariantSelection("cluster_03")
    assert opened.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:color").Get() is not None
    assert validation_errors(out) == []
    # The dataset folder is not needed any more: the package alone is the scene.
    again = Usd.Stage.Open(str(out))
    assert sorted(str(p.GetPath()) for p in again.Traverse()) == sorted(str(p.GetPath()) for p in opened.Traverse())


def test_package_bad_input(tmp_path: Path) -> None:
    stage = DATASET / "stages" / "scene_00000.usda"
    r = run_ccnord("package", str(tmp_path / "none.usda"), "-o", str(tmp_path / "a.usdz"))
    assert r.returncode == 2 and "no such stage" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = run_ccnord("package", str(stage), "-o", str(tmp_path / "a.zip"))
    assert r.returncode == 2 and ".usdz" in r.stderr
    out = tmp_path / "b.usdz"
    assert run_ccnord("package", str(stage), "-o", str(out)).returncode == 0
    r = run_ccnord("package", str(stage), "-o", str(out))
    assert r.returncode == 2 and "--force" in r.stderr
    assert run_ccnord("package", str(stage), "-o", str(out), "--force").returncode == 0
    broken = tmp_path / "broken.usda"
    broken.write_text(stage.read_text().replace("@../assets/textures/", "@../missing/"))
    r = run_ccnord("package", str(broken), "-o", str(tmp_path / "c.usdz"))
    assert r.returncode == 2 and "do not resolve" in r.stderr and not (tmp_path / "c.usdz").exists()
    assert not list(tmp_path.glob(".tmp-*"))
