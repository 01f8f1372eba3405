"""One definition of a dataset's files: verify reports strangers, render refuses a mismatched
stage set, generate --force removes the old dataset (renders and reports too) and no user file."""

from __future__ import annotations

import shutil

from tests.faults.conftest import RESOLUTION, SEED, cli, error_lines, tree_digest


def test_verify_reports_a_copied_stage_and_render_refuses_it(ren_copy, capsys):
    stages = ren_copy / "stages"
    shutil.copy(stages / "scene_00000.usda", stages / "scene_00005.usda")
    rc, out, _ = cli(capsys, "verify", ren_copy, "-q")
    assert rc == 1 and "stages/scene_00005.usda (not in the manifest)" in out
    rc, _, err = cli(capsys, "render", ren_copy, "--workers", "1")
    assert rc == 2 and "scene_00005.usda: stage not in the manifest" in error_lines(err)[-1]


def test_verify_reports_extra_render_files(ren_copy, capsys):
    extra = ren_copy / "renders" / "vtk" / "scene_00000" / "warm.exr"
    shutil.copy(ren_copy / "renders" / "vtk" / "scene_00000" / "canonical.exr", extra)
    rc, out, _ = cli(capsys, "verify", ren_copy, "-q")
    assert rc == 1 and "renders/vtk/scene_00000/warm.exr (not in the manifest)" in out


def test_verify_catches_ground_truth_swap_and_deletion(ren_copy, capsys):
    gt = ren_copy / "renders" / "vtk" / "ground_truth.csv"
    lines = gt.read_text().splitlines()
    i = next(i for i, ln in enumerate(lines[1:], 1) if ln.split(",")[3] != ln.split(",")[4])
    row = lines[i].split(",")
    row[3], row[4] = row[4], row[3]
    lines[i] = ",".join(row)
    gt.write_text("\n".join(lines) + "\n")
    assert cli(capsys, "verify", ren_copy, "-q")[0] == 1
    gt.unlink()
    rc, out, _ = cli(capsys, "verify", ren_copy, "-q")
    assert rc == 1 and "ground_truth.csv" in out


def test_render_with_missing_stage_is_an_error(gen_copy, capsys):
    (gen_copy / "stages" / "scene_00001.usda").unlink()
    rc, _, err = cli(capsys, "render", gen_copy, "--workers", "1")
    assert rc == 2 and "scene_00001.usda: stage listed in the manifest is missing" in err
    assert not (gen_copy / "renders").exists()


def test_render_with_truncated_manifest_fails_before_rendering(gen_copy, capsys):
    m = gen_copy / "manifest.json"
    m.write_bytes(m.read_bytes()[: len(m.read_bytes()) // 2])
    rc, _, err = cli(capsys, "render", gen_copy, "--workers", "1")
    assert rc == 2 and "manifest.json: malformed manifest" in err
    assert not (gen_copy / "renders").exists()


def test_render_without_stages_is_an_error(tmp_path, capsys):
    rc, _, err = cli(capsys, "render", tmp_path, "--workers", "1")
    assert rc == 2 and "no stages folder" in err


def test_force_replaces_renders_and_reports_and_keeps_user_files(ren_copy, capsys):
    (ren_copy / "reports").mkdir()
    (ren_copy / "reports" / "benchmark.md").write_text("old report")
    user = [ren_copy / "stages" / "notes.txt", ren_copy / "assets" / "my_mesh.obj", ren_copy / "reports" / "mine.txt",
            ren_copy / "README.txt"]
    for p in user:
        p.write_text("user file")
    rc, _, err = cli(capsys, "generate", ren_copy, "--scenes", "1", "--seed", str(SEED + 1), "--resolution", RESOLUTION, "-q", "--force")
    assert rc == 0, err
    assert not (ren_copy / "renders").exists() and not (ren_copy / "reports" / "benchmark.md").exists()
    assert all(p.read_text() == "user file" for p in user)
    assert not (ren_copy / "stages" / "scene_00001.usda").exists()
    rc, out, _ = cli(capsys, "verify", ren_copy, "-q")
    assert rc == 1 and "stages/notes.txt (not in the manifest)" in out  # the stranger is reported, not deleted


def test_interrupted_generate_restarts_without_force(gen_copy, generated, capsys):
    """A generate that died before its manifest: the rerun starts again (no 'pass --force')."""
    (gen_copy / "manifest.json").unlink()
    (gen_copy / "stages" / ".tmp-scene_00001.usda.x").write_text("half")
    rc, _, err = cli(capsys, "generate", gen_copy, "--scenes", "2", "--seed", str(SEED), "--resolution", RESOLUTION, "-q")
    assert rc == 0, err
    assert tree_digest(gen_copy) == tree_digest(generated)
