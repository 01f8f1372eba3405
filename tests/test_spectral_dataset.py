"""``ccnord render DIR --spectral --camera``, ``open_dataset(camera=)``, ``benchmark --camera`` (issue 15).

Real generated stages, real VTK renders (96x68), real EXR files, the real CLI (in process).
"""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest


VARIANTS = "canonical,cluster_00,cluster_01,offctc_02"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """Two generated scenes, 96x68, with the RGB canonical render and its albedo/shading passes, then the
    Nikon spectral render (which reuses those passes).  At 48x34 the mosaic chips of generator 0.5.0's
    scenes are sub-pixel, and the separately filtered albedo x shading passes drift from the render
    (mean CIEDE2000 0.53 against the 0.5 of the consistency test)."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.render.pipeline import render_dataset
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.spectral.dataset import render_spectral_dataset

    d = tmp_path_factory.mktemp("spectral") / "ds"
    generate_dataset(d, spec_from_recipe(5, 2, resolution=(96, 68)), quiet=True)
    fresh = d.parent / "fresh"
    shutil.copytree(d, fresh)
    render_dataset(d, variants="canonical", workers=1, quiet=True, passes="albedo,shading")
    summary = render_spectral_dataset(d, "nikon-5100", variants=VARIANTS, workers=1, quiet=True)
    return d, fresh, summary


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_files_headers_and_ground_truth(dataset):
    from ccnord_usd.exr import read_exr
    from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs
    from ccnord_usd.spectral.cameras import builtin_camera
    from ccnord_usd.spectral.dataset import expected_white

    d, _, summary = dataset
    folder = d / "renders" / "vtk-spectral-nikon-5100"
    assert summary.folder == str(folder) and summary.scenes == 2 and summary.images_written == 8
    assert summary.passes_reused == 2 and summary.manifest_updated
    rows = _rows(folder / "ground_truth.csv")
    assert [(r["scene"], r["variant"]) for r in rows] == [(s, v) for s in ("scene_00000", "scene_00001") for v in VARIANTS.split(",")]
    cam = builtin_camera("nikon-5100").sensitivities
    for r in rows:
        spec = read_variant_specs(open_stage_for_reading(d / "stages" / f"{r['scene']}.usda"), (r["variant"],), "")[0]
        assert (r["r"], r["g"], r["b"]) == expected_white(cam, spec.rgb)
        img, header = read_exr(d / r["file"])
        assert img.dtype == np.float32 and img.shape == (68, 96, 3)
        assert header["ccnord:camera"] == "nikon-5100" and header["ccnord:strategy"] == "spectral"
        assert "chromaticities" not in header  # camera raw is not a colorimetric space
        assert header["ccnord:illuminant"] == " ".join((r["r"], r["g"], r["b"]))
        assert header["ccnord:noise_variance"] == r["noise_variance"]
    assert any(r["noise_variance"] != "0" for r in rows)  # the stage's noise metadata reached the raw images
    # the canonical light is D65 and the camera's white under it has largest channel 1 (its normalisation)
    can = [r for r in rows if r["variant"] == "canonical"][0]
    assert max(float(can[c]) for c in "rgb") == pytest.approx(1.0, abs=1e-6)
    manifest = json.loads((d / "manifest.json").read_text())
    rec = manifest["renders"]["vtk-spectral-nikon-5100"]
    assert rec["spectral"]["camera"]["name"] == "nikon-5100" and rec["spectral"]["render_backend"] == "vtk"
    assert all(k in rec["images"] for k in (r["file"] for r in rows))


def test_raw_images_are_the_relight_of_the_stored_passes(dataset):
    """Every stored raw image is bit-identical to decompose(albedo) -> relight -> the variant's noise."""
    from ccnord_usd.exr import read_exr
    from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs
    from ccnord_usd.render.passes import read_pass_exr
    from ccnord_usd.render.pipeline import finish_image
    from ccnord_usd.spectral.cameras import builtin_camera
    from ccnord_usd.spectral.decompose import decompose_albedo
    from ccnord_usd.spectral.lights import spd_for_rgb
    from ccnord_usd.spectral.reflectances import load_palette_spectra
    from ccnord_usd.spectral.relight import palette_responses, relight_palette

    d, _, _ = dataset
    scene = d / "renders" / "vtk-spectral-nikon-5100" / "scene_00001"
    albedo, shading = read_pass_exr(scene / "albedo.exr"), read_pass_exr(scene / "shading.exr")
    dec = decompose_albedo(albedo)
    specs = read_variant_specs(open_stage_for_reading(d / "stages" / "scene_00001.usda"), tuple(VARIANTS.split(",")), "")
    noisy = 0
    for spec in specs:
        resp = palette_responses(builtin_camera("nikon-5100").sensitivities, spd_for_rgb(np.asarray(spec.rgb), spec.name).values,
                                 load_palette_spectra().spectra)
        want = finish_image(relight_palette(shading, dec.indices, dec.weights, resp), spec)
        got = read_exr(scene / f"{spec.name}.exr")[0]
        assert got.tobytes() == want.tobytes(), spec.name
        noisy += spec.noisy
    assert noisy >= 1


def test_observer_canonical_matches_the_rgb_render(dataset):
    """The camera-invariant canonical (CIE 1931 -> linear Rec.709) against VTK's RGB canonical: mean CIEDE2000 <= 0.5."""
    from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab
    from ccnord_usd.exr import read_exr

    d, _, _ = dataset
    for scene in ("scene_00000", "scene_00001"):
        rgb = read_exr(d / "renders" / "vtk" / scene / "canonical.exr")[0].astype(np.float64)
        spec, header = read_exr(d / "renders" / "vtk-spectral-nikon-5100" / scene / "canonical_rec709.exr")
        xyz = read_exr(d / "renders" / "vtk-spectral-nikon-5100" / scene / "canonical_xyz.exr")[0]
        assert header["ccnord:camera"] == "cie1931-rec709"
        lit = rgb.sum(axis=2) > 0.02
        de = delta_e_ciede2000(linear_rec709_to_lab(spec.astype(np.float64)[lit]), linear_rec709_to_lab(rgb[lit]))
        assert de.mean() <= 0.5, (scene, de.mean())
        # XYZ and Rec.709 of the same observer: Y is the Rec.709 luminance
        y = spec.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])
        assert np.allclose(xyz[..., 1], y, rtol=2e-3, atol=1e-5)


def test_reader_and_benchmark_on_raw_images(dataset, capsys):
    from ccnord_usd import open_dataset
    from ccnord_usd.cli import main
    from ccnord_usd.exr import read_exr

    d, _, _ = dataset
    ds = open_dataset(d, camera="nikon-5100")
    assert len(ds) == 8 and ds.backend == "vtk-spectral-nikon-5100"
    rows = {(r["scene"], r["variant"]): r for r in _rows(d / "renders" / "vtk-spectral-nikon-5100" / "ground_truth.csv")}
    rec = ds["scene_00000", "offctc_02"]
    assert np.array_equal(rec["image"], read_exr(d / rows["scene_00000", "offctc_02"]["file"])[0])
    assert np.array_equal(rec["illuminant"], np.array([float(np.float32(rows["scene_00000", "offctc_02"][c])) for c in "rgb"]))
    rgb = open_dataset(d, variants="canonical")[0]
    assert not np.array_equal(rec["canonical"], rgb["image"])  # raw canonical, not the RGB one
    with pytest.raises(Exception, match="--spectral --camera sigma-sdmerill"):
        open_dataset(d, camera="sigma-sdmerill")
    capsys.readouterr()
    assert main(["benchmark", str(d), "--camera", "nikon-5100", "--methods", "gray_world,shades_of_gray", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["backend"] == "vtk-spectral-nikon-5100" and out["images"] == 6
    per_image = _rows(d / "reports" / "vtk-spectral-nikon-5100" / "per_image.csv")  # beside the RGB reports
    assert out["reports"]["per_image"] == str(d / "reports" / "vtk-spectral-nikon-5100" / "per_image.csv")
    assert not (d / "reports" / "per_image.csv").exists()
    gw = [p for p in per_image if p["method"] == "gray_world"]
    assert len(gw) == 6 and all(float(p["recovery"]) < 45 for p in gw)


def test_resume_and_the_same_bytes_without_reuse(dataset):
    """A rerun writes nothing; a run on a copy without RGB passes renders them itself and gives the same bytes."""
    from ccnord_usd.spectral.dataset import render_spectral_dataset

    d, fresh, _ = dataset
    again = render_spectral_dataset(d, "nikon-5100", variants=VARIANTS, workers=1, quiet=True)
    assert again.images_written == 0 and again.images_skipped == 8
    other = render_spectral_dataset(fresh, "nikon-5100", variants=VARIANTS, workers=1, quiet=True)
    assert other.passes_reused == 0 and other.images_written == 8
    a, b = d / "renders" / "vtk-spectral-nikon-5100", fresh / "renders" / "vtk-spectral-nikon-5100"
    for f in sorted(a.glob("scene_*/*.exr")):
        assert f.read_bytes() == (b / f.relative_to(a)).read_bytes(), f.name
    assert (a / "ground_truth.csv").read_bytes() == (b / "ground_truth.csv").read_bytes()
    victim = b / "scene_00000" / "cluster_01.exr"
    victim.write_bytes(b"broken")
    third = render_spectral_dataset(fresh, "nikon-5100", variants=VARIANTS, workers=1, quiet=True)
    assert third.images_written == 1 and victim.read_bytes() == (a / "scene_00000" / "cluster_01.exr").read_bytes()


def test_verify_checks_camera_white_responses(dataset, capsys):
    from ccnord_usd.cli import main
    from ccnord_usd.reader import read_entries
    from ccnord_usd.spectral.dataset import check_spectral_rows
    from ccnord_usd.verify import VerifyReport

    d, _, _ = dataset
    assert main(["verify", str(d)]) == 0, capsys.readouterr()
    record = json.loads((d / "manifest.json").read_text())["renders"]["vtk-spectral-nikon-5100"]
    entries = read_entries(d, "vtk-spectral-nikon-5100")
    report = VerifyReport()
    check_spectral_rows(d, record, entries, "gt", report)
    assert not report.differing
    import dataclasses

    wrong = [dataclasses.replace(e, rgb=(e.rgb[0] * 1.01, e.rgb[1], e.rgb[2])) if e.variant == "cluster_01" else e for e in entries]
    report = VerifyReport()
    check_spectral_rows(d, record, wrong, "gt", report)
    assert len(report.differing) == 2 and "cluster_01" in report.differing[0]


def test_csv_camera_and_bad_input(dataset, tmp_path, capsys):
    from ccnord_usd.cli import main
    from ccnord_usd.spectral.cameras import builtin_camera
    from ccnord_usd.spectral.grid import WAVELENGTHS_NM

    d, _, _ = dataset
    sens = builtin_camera("sigma-sdmerill").sensitivities * np.array([0.5, 1.0, 0.8])
    csv_path = tmp_path / "my_cam.csv"
    csv_path.write_text("wavelength,r,g,b\n" + "".join(f"{w},{r},{g},{b}\n" for w, (r, g, b) in zip(WAVELENGTHS_NM, sens)))
    capsys.readouterr()
    assert main(["render", str(d), "--spectral", "--camera", str(csv_path), "--variants", "canonical,offctc_02", "--workers", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["camera"] == "my_cam" and out["images_written"] == 4 and out["passes_reused"] == 2
    assert (d / "renders" / "vtk-spectral-my_cam" / "scene_00000" / "offctc_02.exr").is_file()
    for args, message in ((("--spectral",), "--spectral needs --camera"),
                          (("--camera", "nikon-5100"), "--camera needs --spectral"),
                          (("--spectral", "--camera", "leica"), "leica: unknown camera"),
                          (("--spectral", "--camera", "nikon-5100", "--passes", "depth"), "does not take --passes")):
        capsys.readouterr()
        assert main(["render", str(d), *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err


def test_multi_light_dataset_is_refused(tmp_path):
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.errors import InputError
    from ccnord_usd.spec import spec_from_recipe
    from ccnord_usd.spectral.dataset import render_spectral_dataset

    d = tmp_path / "multi"
    generate_dataset(d, spec_from_recipe(5, 1, resolution=(24, 17), lights=2), quiet=True)
    with pytest.raises(InputError, match="2 lights: --spectral renders single-light scenes only"):
        render_spectral_dataset(d, "nikon-5100", workers=1, quiet=True)
    assert not (d / "renders" / "vtk-spectral-nikon-5100").exists()
