"""Unresolved or corrupt layers are errors, and the resume key covers every layer and asset."""

from __future__ import annotations

import shutil

from tests.faults.conftest import cli, error_lines


def _room_mesh(d):
    """The room mesh scene_00000 references."""
    import re

    text = (d / "stages" / "scene_00000.usda").read_text()
    return d / "assets" / "meshes" / re.search(r"meshes/([^@]+\.usdc)@", text).group(1)


def test_missing_mesh_fails_render_naming_it_and_restoring_renders(gen_copy, rendered, tmp_path, capsys):
    from tests.faults.conftest import tree_digest

    mesh = _room_mesh(gen_copy)
    moved = tmp_path / mesh.name
    shutil.move(mesh, moved)
    rc, _, err = cli(capsys, "render", gen_copy, "--workers", "1")
    assert rc == 2
    lines = error_lines(err)
    assert lines[-1].startswith("ccnord render: error:") and mesh.name in lines[-1]
    assert not list((gen_copy / "renders").rglob("*.exr")) if (gen_copy / "renders").exists() else True
    rc, _, err = cli(capsys, "render-stage", gen_copy / "stages" / "scene_00000.usda", "-o", tmp_path / "x.exr")
    assert rc == 2 and mesh.name in err and not (tmp_path / "x.exr").exists()
    shutil.move(moved, mesh)
    assert cli(capsys, "render", gen_copy, "--workers", "1")[0] == 0
    assert tree_digest(gen_copy / "renders") == tree_digest(rendered / "renders")


def test_corrupt_mesh_fails_render_naming_it(gen_copy, capsys):
    mesh = _room_mesh(gen_copy)
    mesh.write_bytes(mesh.read_bytes()[:100])
    rc, _, err = cli(capsys, "render", gen_copy, "--workers", "1")
    assert rc == 2
    assert mesh.name in error_lines(err)[-1] and "corrupt" in err


def test_changed_asset_changes_the_resume_key(ren_copy, capsys):
    """A texture replaced after rendering: the scenes using it render again (not 'already done')."""
    import json

    texs = sorted((ren_copy / "assets" / "textures").glob("*.png"))
    texs[0].write_bytes(texs[1].read_bytes())
    rc, out, err = cli(capsys, "render", ren_copy, "--workers", "1", "--json")
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["images_written"] >= 1


def test_unchanged_dataset_resumes_everything(ren_copy, capsys):
    import json

    rc, out, _ = cli(capsys, "render", ren_copy, "--workers", "1", "--json")
    assert rc == 0 and json.loads(out)["images_written"] == 0


def test_render_stage_checks_output_before_rendering(gen_copy, tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    rc, _, err = cli(capsys, "render-stage", gen_copy / "stages" / "scene_00000.usda", "-o", f / "x.exr")
    assert rc == 2 and "not writable" in err and "s/it" not in err
