"""``ccnord inspect`` on multi-light stages and ``ccnord export`` rerun after a failure (real USD, VTK, EXR).

The expected values are read from the stage with pxr directly (variant selection in a session layer
of a separately opened stage), never from the code under test.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from tests.conftest import REPO

LIGHT_PATHS_3 = ["/Scene/Light", "/Scene/Light_1", "/Scene/Light_2"]


def run_ccnord(capsys, *args: str) -> SimpleNamespace:
    """``ccnord ARGS`` in this process (the CLI's own ``main``): exit code, standard output and error."""
    from ccnord_usd.cli import main

    capsys.readouterr()
    code = main(list(args))
    out = capsys.readouterr()
    return SimpleNamespace(returncode=code, stdout=out.out, stderr=out.err)


@pytest.fixture(scope="module")
def three_light_stage(tmp_path_factory) -> Path:
    """One generated close-up/room scene with three lights (generator default, 48x32)."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe

    d = tmp_path_factory.mktemp("ml") / "d"
    generate_dataset(d, spec_from_recipe(4, 1, resolution=(48, 32), lights=3), quiet=True)
    return d / "stages" / "scene_00000.usda"


def _pxr_colours(stage_path: Path, variant: str) -> dict[str, tuple[float, ...]]:
    """Each SphereLight's composed ``inputs:color`` with ``variant`` selected (pxr, independent of inspect)."""
    from pxr import Usd, UsdLux

    stage = Usd.Stage.Open(str(stage_path))
    with Usd.EditContext(stage, stage.GetSessionLayer()):
        stage.GetDefaultPrim().GetVariantSet("illuminant").SetVariantSelection(variant)
    return {str(p.GetPath()): tuple(float(c) for c in p.GetAttribute("inputs:color").Get())
            for p in stage.Traverse() if p.IsA(UsdLux.SphereLight)}


def test_inspect_lists_every_light_with_its_own_values(three_light_stage, capsys):
    from pxr import Usd

    r = run_ccnord(capsys, "inspect", str(three_light_stage), "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert [lt["path"] for lt in info["lights"]] == LIGHT_PATHS_3
    assert info["light"] == info["lights"][0]  # the single-light key stays the key light
    stage = Usd.Stage.Open(str(three_light_stage))
    for lt in info["lights"]:
        prim = stage.GetPrimAtPath(lt["path"])
        assert lt["type"] == "SphereLight"
        assert lt["intensity"] == pytest.approx(float(prim.GetAttribute("inputs:intensity").Get()), rel=1e-7)
        assert lt["radius"] == pytest.approx(float(prim.GetAttribute("inputs:radius").Get()), rel=1e-7)
    assert len({tuple(lt["position"]) for lt in info["lights"]}) == 3  # three different places


def test_inspect_reports_each_lights_colour_in_every_variant(three_light_stage, capsys):
    info = json.loads(run_ccnord(capsys, "inspect", str(three_light_stage), "--json").stdout)
    by_name = {v["name"]: v for v in info["variants"]}
    assert len(by_name) == len(info["variants"]) > 2
    differing = 0
    for name in ("canonical", "cluster_00", "cluster_05", "offctc_00"):
        want = _pxr_colours(three_light_stage, name)
        got = {lt["path"]: tuple(lt["color"]) for lt in by_name[name]["lights"]}
        assert got.keys() == want.keys()
        for path in LIGHT_PATHS_3:
            assert got[path] == pytest.approx(want[path], abs=1e-7)
        assert tuple(by_name[name]["color"]) == pytest.approx(want["/Scene/Light"], abs=1e-7)
        differing += len(set(got.values())) > 1
    # canonical: every light white; the cluster/off-CTC variants give extra lights other colours
    assert set(_pxr_colours(three_light_stage, "canonical").values()) == {(1.0, 1.0, 1.0)}
    assert differing >= 3


def test_inspect_text_has_one_line_per_light(three_light_stage, capsys):
    r = run_ccnord(capsys, "inspect", str(three_light_stage))
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("light ")]
    assert [ln.split()[1] for ln in lines] == LIGHT_PATHS_3
    cluster = [ln for ln in r.stdout.splitlines() if ln.strip().startswith("cluster_00 ")]
    assert len(cluster) == 1 and "Light_1 rgb" in cluster[0] and "Light_2 rgb" in cluster[0]


def test_inspect_of_a_one_light_stage_lists_that_light_only(capsys):
    r = run_ccnord(capsys, "inspect", str(REPO / "stages" / "examples" / "plane_point_light.usda"), "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert len(info["lights"]) == 1 and info["lights"][0] == info["light"]
    assert all(len(v["lights"]) == 1 for v in info["variants"])


# --- export: a failed export does not block its rerun, a user's files are never overwritten ---


@pytest.fixture(scope="module")
def rendered(tmp_path_factory) -> Path:
    from ccnord_usd.render.pipeline import render_dataset
    from render_backends.base import RenderOptions
    from tests.test_render_pipeline import make_dataset

    root = make_dataset(tmp_path_factory.mktemp("exp") / "d", 2)
    render_dataset(root, options=RenderOptions(supersampling=1, resolution=(40, 28)), workers=1, quiet=True)
    return root


def _export(capsys, rendered: Path, out: Path, *extra: str):
    return run_ccnord(capsys, "export", str(rendered), str(out), "--variants", "canonical,cluster_00", "--json", *extra)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_failed_export_is_rerun_without_force(rendered, tmp_path, capsys):
    broken = rendered / "renders" / "vtk" / "scene_00001" / "canonical.exr"
    good = broken.read_bytes()
    out = tmp_path / "out"
    try:
        broken.write_bytes(good[: len(good) // 2])  # a truncated stored image: the export stops at scene 1
        r = _export(capsys, rendered, out)
        assert r.returncode == 2 and "canonical.exr" in r.stderr.strip().splitlines()[-1]
        assert (out / "scene_00000" / "canonical.exr").is_file()  # it had written scene 0 already
    finally:
        broken.write_bytes(good)
    r = _export(capsys, rendered, out)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["images"] == info["written"] + info["skipped"] == 4
    # the result is the one an uninterrupted export gives, byte for byte
    fresh = tmp_path / "fresh"
    assert _export(capsys, rendered, fresh).returncode == 0
    assert _files(out) == _files(fresh)
    # and the folder is an export folder now: another selection is still refused
    r = run_ccnord(capsys, "export", str(rendered), str(out), "--variants", "canonical", "--format", "png16")
    assert r.returncode == 2 and "another export" in r.stderr


def test_a_folder_with_only_leftovers_is_written_a_users_file_is_not(rendered, tmp_path, capsys):
    leftovers = tmp_path / "left"
    (leftovers / "scene_00000").mkdir(parents=True)
    (leftovers / "scene_00001").mkdir()
    (leftovers / "scene_00000" / ".tmp-canonical-0123456789abcdef.exr").write_bytes(b"partial")
    r = _export(capsys, rendered, leftovers)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["temporaries_removed"] == 1
    assert not list(leftovers.rglob(".tmp-*"))
    assert (leftovers / "export.json").is_file()

    for rel in ("notes.txt", "scene_00000/canonical.exr"):  # a user's file, top level or where an image goes
        user = tmp_path / rel.replace("/", "_")
        (user / rel).parent.mkdir(parents=True, exist_ok=True)
        (user / rel).write_bytes(b"my data")
        r = _export(capsys, rendered, user)
        assert r.returncode == 2 and "not an export folder" in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and str(user) in r.stderr
        assert _files(user) == {rel: b"my data"}
