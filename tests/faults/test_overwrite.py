"""Nothing is overwritten without --force; the demo is rerunnable."""

from __future__ import annotations

from tests.faults.conftest import RESOLUTION, SCENES, SEED, cli, error_lines, tree_digest


def test_render_with_other_options_refused_without_force(ren_copy, capsys):
    before = tree_digest(ren_copy)
    rc, _, err = cli(capsys, "render", ren_copy, "--workers", "1", "--supersampling", "1")
    assert rc == 2 and "pass --force" in error_lines(err)[-1]
    assert tree_digest(ren_copy) == before
    rc, _, err = cli(capsys, "render", ren_copy, "--workers", "1", "--supersampling", "1", "--force")
    assert rc == 0, err
    assert tree_digest(ren_copy) != before


def test_a_stored_image_without_the_render_header_is_named_not_an_empty_options_line(ren_copy, capsys):
    import numpy as np

    from ccnord_usd.exr import read_exr, write_exr

    exr = sorted((ren_copy / "renders" / "vtk").glob("scene_*/canonical.exr"))[0]
    write_exr(exr, read_exr(exr)[0])  # the same pixels, no ccnord:* header
    before = tree_digest(ren_copy)
    rc, _, err = cli(capsys, "render", ren_copy, "--workers", "1", "--supersampling", "1")
    line = error_lines(err)[-1]
    assert rc == 2 and str(exr) in line and "without the ccnord:options / ccnord:strategy header" in line, err
    assert "options ;" not in line and tree_digest(ren_copy) == before
    assert np.isfinite(read_exr(exr)[0]).all()


def test_render_same_options_other_variants_needs_no_force(ren_copy, capsys):
    assert cli(capsys, "render", ren_copy, "--workers", "1", "--variants", "canonical")[0] == 0


def test_illuminants_plot_not_overwritten(tmp_path, capsys):
    png = tmp_path / "p.png"
    png.write_bytes(b"mine")
    rc, _, err = cli(capsys, "illuminants", "--plot", png)
    assert rc == 2 and "pass --force" in err and png.read_bytes() == b"mine"


def test_demo_rerun_reuses_and_force_regenerates(tmp_path, generated, capsys):
    d = tmp_path / "demo"
    argv = ["demo", d, "--scenes", str(SCENES), "--seed", str(SEED), "--resolution", RESOLUTION]
    rc, out, err = cli(capsys, *argv)
    assert rc == 0, err
    first = tree_digest(d, skip=("reports/",))
    rc, out, err = cli(capsys, *argv)
    assert rc == 0 and "reusing the dataset" in out, err
    assert tree_digest(d, skip=("reports/",)) == first
    rc, out, err = cli(capsys, *argv, "--force")
    assert rc == 0, err
    assert tree_digest(d, skip=("reports/",)) == first  # regenerated: the same bytes
    rc, _, err = cli(capsys, "demo", d, "--scenes", "1", "--seed", str(SEED), "--resolution", RESOLUTION)
    assert rc == 2 and "holds another dataset" in err
