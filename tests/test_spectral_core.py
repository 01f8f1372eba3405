"""Spectral mode core (issue 15): grid, cameras, lights, palette spectra, integration, relight."""

from __future__ import annotations

import json
import subprocess
import sys

import colour
import numpy as np
import pytest

from ccnord_usd.constancy.ciede2000 import delta_e_ciede2000, linear_rec709_to_lab
from ccnord_usd.errors import InputError
from ccnord_usd.rng import rng_for
from ccnord_usd.spectral import cameras, lights
from ccnord_usd.spectral.grid import BAND_COUNT, WAVELENGTHS_NM, resample
from ccnord_usd.spectral.integrate import camera_response, white_response
from ccnord_usd.spectral.reflectances import load_palette_spectra
from ccnord_usd.spectral.relight import palette_responses, relight_palette, relight_spectra

GRID = colour.SpectralShape(400, 700, 10)
CMFS = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]


def _sd(values: np.ndarray) -> colour.SpectralDistribution:
    return colour.SpectralDistribution(dict(zip(WAVELENGTHS_NM.tolist(), np.asarray(values).tolist())))


def test_grid_is_31_bands_and_resample_keeps_the_samples():
    assert BAND_COUNT == 31 and WAVELENGTHS_NM[0] == 400 and WAVELENGTHS_NM[-1] == 700
    sd = colour.SDS_ILLUMINANTS["FL11"]  # 5 nm data: the 10 nm band centres are its own samples
    got = resample(np.asarray(sd.wavelengths), np.asarray(sd.values))
    np.testing.assert_array_equal(got, np.asarray([sd[w] for w in WAVELENGTHS_NM]))
    with pytest.raises(ValueError):
        resample(np.array([500.0, 400.0]), np.array([1.0, 2.0]))


@pytest.mark.parametrize("illuminant", ["D65", "A", "FL11", "LED-B3"])
def test_integration_matches_colour_science_sd_to_xyz(illuminant):
    """XYZ of single surfaces through the cie1931-xyz camera equal colour-science's own sd_to_XYZ on the grid."""
    xyz_cam = cameras.builtin_camera("cie1931-xyz").sensitivities
    spd = lights.measured_spd(illuminant).values
    cc = colour.characterisation.SDS_COLOURCHECKERS["BabelColor Average"]
    cmfs = CMFS.copy().align(GRID)
    ill = colour.SDS_ILLUMINANTS[illuminant].copy().align(GRID)
    for name in ("dark skin", "orange", "cyan", "white 9.5 (.05 D)"):
        r = resample(np.asarray(cc[name].wavelengths), np.asarray(cc[name].values), outside="edge")
        ours = camera_response(xyz_cam, spd, r, dtype=np.float64) / white_response(xyz_cam, spd)[1] * 100.0
        theirs = colour.sd_to_XYZ(_sd(r), cmfs, ill, method="Integration")
        np.testing.assert_allclose(ours, theirs, rtol=1e-9, atol=1e-9)


def test_observer_rec709_is_the_palette_convention():
    obs = cameras.builtin_camera("cie1931-rec709")
    d65 = lights.measured_spd("D65").values
    np.testing.assert_allclose(white_response(obs.sensitivities, d65), [1.0, 1.0, 1.0], atol=1e-12)
    ps = load_palette_spectra()
    got = camera_response(obs.sensitivities, d65, ps.spectra, dtype=np.float64)
    de = delta_e_ciede2000(linear_rec709_to_lab(got), linear_rec709_to_lab(ps.rgb))
    measured = np.array([m == "measured" for m in ps.methods])
    assert measured.sum() == 92 and de[measured].mean() < 0.1 and de[measured].max() < 0.2  # 31-band sampling only
    assert de[~measured].max() < 0.01  # recovered (Otsu 2018 + colour match) and flat spectra
    assert ps.spectra.min() >= 0.0 and ps.spectra.max() <= 1.0


def test_spectral_image_matches_rgb_canonical_under_d65():
    """Consistency target: synthetic albedo image of palette mixes, shading ramp, mean CIEDE2000 <= 0.5."""
    ps = load_palette_spectra()
    rng = rng_for(15, 0, "test-spectral-consistency")
    h, w, k = 48, 64, 2
    idx = rng.integers(0, ps.spectra.shape[0], size=(h, w, k))
    wts = rng.dirichlet(np.ones(k), size=(h, w)) * rng.uniform(0.3, 1.0, size=(h, w, 1))
    shading = np.linspace(0.2, 1.0, w, dtype=np.float32)[None, :].repeat(h, axis=0)
    rgb_canonical = (shading[..., None] * np.einsum("hwk,hwkc->hwc", wts, ps.rgb[idx])).astype(np.float32)
    obs = cameras.builtin_camera("cie1931-rec709")
    resp = palette_responses(obs.sensitivities, lights.measured_spd("D65").values, ps.spectra)
    spectral = relight_palette(shading, idx, wts, resp)
    assert spectral.dtype == np.float32 and spectral.shape == (h, w, 3)
    de = delta_e_ciede2000(linear_rec709_to_lab(spectral), linear_rec709_to_lab(rgb_canonical))
    assert de.mean() <= 0.5
    # the palette route equals the per-pixel-spectra route
    spectra = np.einsum("hwk,hwkl->hwl", wts, ps.spectra[idx])
    direct = relight_spectra(shading, spectra, obs.sensitivities, lights.measured_spd("D65").values)
    np.testing.assert_allclose(spectral, direct, rtol=1e-5, atol=1e-7)
    # under another light the camera sees something else than the RGB mode's colour times the light
    nikon = cameras.builtin_camera("nikon-5100")
    raw = relight_palette(shading, idx, wts, palette_responses(nikon.sensitivities, lights.measured_spd("FL11").values, ps.spectra))
    assert not np.allclose(raw, spectral, rtol=0.05)


def test_metamer_pair_equal_for_observer_under_d65_separated_elsewhere():
    """R2 = R1 + a metameric black of (observer x D65): equal colours under D65, different under FL11 and for Nikon."""
    obs = cameras.builtin_camera("cie1931-rec709").sensitivities
    d65 = lights.measured_spd("D65").values
    a = (obs * d65[:, None]).T  # (3, 31)
    _, _, vt = np.linalg.svd(a)
    null = vt[3:]  # 28 metameric blacks
    bump = np.sin(np.linspace(0, 3 * np.pi, BAND_COUNT))
    black = null.T @ (null @ bump)  # the part of a wavy spectrum invisible to the observer under D65
    r1 = np.full(BAND_COUNT, 0.5)
    r2 = r1 + 0.4 * black / np.abs(black).max()
    assert r2.min() >= 0.0 and r2.max() <= 1.0
    c1, c2 = (camera_response(obs, d65, r, dtype=np.float64) for r in (r1, r2))
    np.testing.assert_allclose(c1, c2, atol=1e-12)
    lab = lambda rgb: linear_rec709_to_lab(rgb)  # noqa: E731
    fl11 = lights.measured_spd("FL11").values
    d_fl11 = float(delta_e_ciede2000(lab(camera_response(obs, fl11, r1, dtype=np.float64)), lab(camera_response(obs, fl11, r2, dtype=np.float64))))
    nikon = cameras.builtin_camera("nikon-5100").sensitivities
    n1, n2 = (camera_response(nikon, d65, r, dtype=np.float64) for r in (r1, r2))
    assert d_fl11 > 1.0  # the observer separates them under a fluorescent lamp
    assert np.abs(n1 - n2).max() / n1.max() > 0.01  # the camera separates them under D65 itself


def test_light_spds():
    a = lights.measured_spd("A")
    p = lights.planckian_spd(2856.0)  # CIE A is a 2856 K blackbody (c2 = 1.435e-2 at 2848 K)
    assert np.abs(p.values - a.values).max() < 0.01 * a.values.max()
    d = lights.daylight_spd(6504.0)
    assert max(abs(c - 1.0) for c in d.rgb) < 2e-3
    for rgb in ((1.0, 0.037, 0.01), (0.05, 1.0, 0.94), (0.99, 0.21, 1.0), (1.0, 0.81, 0.24)):
        fit = lights.fit_spd_to_rgb(np.array(rgb))
        assert fit.values.min() >= 0.0 and max(fit.rgb) == pytest.approx(1.0)
        err = lights.fit_error(fit, np.array(rgb))
        assert err["angular_deg"] < 0.01 and err["xy_distance"] < 1e-4
    assert lights.spd_for_rgb(np.ones(3), "canonical").rgb == lights.measured_spd("D65").rgb
    with pytest.raises(ValueError):
        lights.fit_spd_to_rgb(np.zeros(3))
    with pytest.raises(ValueError):
        lights.planckian_spd(float("nan"))


def test_builtin_cameras_and_csv_round_trip(tmp_path):
    for name in cameras.BUILTIN_CAMERAS:
        cam = cameras.builtin_camera(name)
        white = white_response(cam.sensitivities, lights.measured_spd("D65").values)
        if name == "cie1931-xyz":
            assert white[1] == pytest.approx(1.0, abs=1e-12)
        else:
            assert white.max() == pytest.approx(1.0, abs=1e-12)
    sigma = cameras.builtin_camera("sigma-sdmerill")
    assert sigma.measured_range_nm == (400.0, 680.0) and np.all(sigma.sensitivities[-2:] == 0)
    nikon = colour.MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"]
    path = tmp_path / "my_nikon.csv"
    rows = "\n".join(f"{w:g},{r!r},{g!r},{b!r}" for w, (r, g, b) in zip(nikon.wavelengths, 3.0 * nikon.values))
    path.write_text("# Nikon from colour-science, times 3\nwavelength,r,g,b\n" + rows + "\n")
    cam = cameras.load_camera(str(path))
    assert cam.name == "my_nikon"
    np.testing.assert_allclose(cam.sensitivities, cameras.builtin_camera("nikon-5100").sensitivities, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty camera file"),
        ("wl,r,g,b\n400,1,1,1\n", "header must be"),
        ("wavelength,r,g,b\n400,1,1\n500,1,1,1\n", "line 2: expected 4 values"),
        ("wavelength,r,g,b\n400,1,x,1\n500,1,1,1\n", "line 2: not a number"),
        ("wavelength,r,g,b\n400,1,1,1\n400,1,1,1\n", "line 3: wavelength 400 not above"),
        ("wavelength,r,g,b\n0.4,1,1,1\n0.5,1,1,1\n", "line 2: wavelength 0.4 outside"),
        ("wavelength,r,g,b\n400,1,-1,1\n500,1,1,1\n", "line 2: negative sensitivity"),
        ("wavelength,r,g,b\n400,1,nan,1\n500,1,1,1\n", "line 2: non-finite"),
        ("wavelength,r,g,b\n400,1,1,1\n", "at least 2 rows"),
        ("wavelength,r,g,b\n800,1,1,1\n900,1,1,1\n", "no sensitivity on 400-700"),
        ("wavelength,r,g,b\n400,1e308,1,1\n700,1e308,1,1\n", "unusable sensitivities"),
    ],
)
def test_bad_camera_csv(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        cameras.load_camera(str(path))
    assert str(exc.value).startswith(str(path)) and message in str(exc.value) and "\n" not in str(exc.value)


def test_cameras_cli(tmp_path):
    out = subprocess.run([sys.executable, "-m", "ccnord_usd", "cameras", "--json"], capture_output=True, text=True, check=True)
    records = json.loads(out.stdout)
    assert [r["name"] for r in records] == list(cameras.BUILTIN_CAMERAS)
    assert records[1]["measured_range_nm"] == [400.0, 680.0] and records[0]["grid_nm"] == [400.0, 700.0, 10.0]
    bad = tmp_path / "bad.csv"
    bad.write_text("wavelength,r,g,b\n400,1,1\n")
    res = subprocess.run([sys.executable, "-m", "ccnord_usd", "cameras", "--camera", str(bad)], capture_output=True, text=True)
    assert res.returncode == 2 and str(bad) in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_relight_is_deterministic_and_checks_input():
    ps = load_palette_spectra()
    cam = cameras.builtin_camera("sigma-sdmerill")
    resp = palette_responses(cam.sensitivities, lights.planckian_spd(3000).values, ps.spectra)
    rng = rng_for(15, 1, "test-spectral-relight")
    idx = rng.integers(0, len(ps.names), size=(20, 30, 3))
    wts = rng.random((20, 30, 3)) / 3
    shading = rng.random((20, 30)).astype(np.float32)
    shading[0, 0] = 0.0
    a = relight_palette(shading, idx, wts, resp)
    b = relight_palette(shading, idx, wts, resp)
    assert a.tobytes() == b.tobytes() and np.all(a[0, 0] == 0)
    with pytest.raises(ValueError):
        relight_palette(shading, idx + len(ps.names), wts, resp)
    with pytest.raises(ValueError):
        relight_palette(shading[:5], idx, wts, resp)


def test_chart_rendered_by_vtk_matches_spectral_relight_under_d65(tmp_path):
    """Consistency target on a rendered scene: VTK's RGB canonical of a chart of palette entries against the
    spectral relight of VTK's white shading render (observer -> Rec.709, D65): mean CIEDE2000 <= 0.5."""
    from ccnord_usd.spectral.chart import ChartLayout, tile_index_image, write_chart_stage
    from render_backends.base import RenderOptions, get_backend

    ps = load_palette_spectra()
    layout = ChartLayout()
    entries = (np.arange(12).reshape(3, 4) * 131 + 5) % len(ps.names)
    d65 = lights.measured_spd("D65")
    w, h = 72, 48
    write_chart_stage(tmp_path / "c.usda", entries, ps.rgb[entries], ps.spectra[entries], d65.rgb, d65.values, (w, h), layout)
    write_chart_stage(tmp_path / "w.usda", entries, np.ones((3, 4, 3)), None, (1.0, 1.0, 1.0), None, (w, h), layout)
    vtk = get_backend("vtk")()
    canonical = vtk.render(tmp_path / "c.usda", None, RenderOptions(supersampling=1))
    shading = vtk.render(tmp_path / "w.usda", None, RenderOptions(supersampling=1))[..., 1]
    index, clear = tile_index_image(layout, w, h)
    on = index >= 0
    obs = cameras.builtin_camera("cie1931-rec709")
    pred = relight_palette(shading, np.where(on, entries.ravel()[np.maximum(index, 0)], 0), on.astype(np.float64),
                           palette_responses(obs.sensitivities, d65.values, ps.spectra))
    sel = clear & (canonical.max(axis=-1) > 1e-3)
    assert sel.sum() > 500
    de = delta_e_ciede2000(linear_rec709_to_lab(pred[sel]), linear_rec709_to_lab(canonical[sel]))
    assert de.mean() <= 0.5
    # a camera is not the observer: Nikon raw differs from the canonical image by far more
    nikon = relight_palette(shading, np.where(on, entries.ravel()[np.maximum(index, 0)], 0), on.astype(np.float64),
                            palette_responses(cameras.builtin_camera("nikon-5100").sensitivities, d65.values, ps.spectra))
    assert delta_e_ciede2000(linear_rec709_to_lab(nikon[sel]), linear_rec709_to_lab(canonical[sel])).mean() > 2.0


def test_spectral_overlay_cli(tmp_path):
    from pathlib import Path

    from pxr import Usd

    example = Path(__file__).resolve().parent.parent / "stages" / "examples" / "plane_point_light.usda"
    out = tmp_path / "over.usda"
    cmd = [sys.executable, "-m", "ccnord_usd", "spectral-overlay", str(example), "-o", str(out), "--json"]
    info = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    assert info["variants"] == {"canonical": "canonical:D65", "orange": "fit:orange"}
    stage = Usd.Stage.Open(str(out))
    vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("illuminant")
    vset.SetVariantSelection("orange")
    spd = np.asarray(stage.GetPrimAtPath("/Scene/Light").GetAttribute("ccnord:spectral:spd").Get())
    assert spd.shape == (BAND_COUNT,)
    np.testing.assert_allclose(lights.spd_rgb(spd.astype(np.float64)), [1.0, 0.6, 0.25], rtol=1e-4)
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "exists" in again.stderr


def test_camera_csv_fuzz_gives_a_camera_or_one_line_input_error(tmp_path):
    """Arbitrary (mutated) CSV text: a valid Camera or an InputError naming the file, never another exception."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    good = "wavelength,r,g,b\n" + "\n".join(f"{w},{0.1 + w / 1000},{0.5},{0.9 - w / 1000}" for w in range(400, 701, 20)) + "\n"
    path = tmp_path / "fuzz.csv"

    @settings(max_examples=150, deadline=None, database=None, derandomize=True)
    @given(st.lists(st.tuples(st.integers(0, len(good)), st.sampled_from(list(",.-e\n x0123456789nan#")), st.booleans()), max_size=6))
    def check(edits):
        text = list(good)
        for pos, ch, insert in edits:
            pos = min(pos, len(text))
            if insert or pos == len(text):
                text.insert(pos, ch)
            else:
                text[pos] = ch
        path.write_text("".join(text))
        try:
            cam = cameras.camera_from_csv(path)
        except InputError as exc:
            assert str(exc).startswith(str(path)) and "\n" not in str(exc)
        else:
            assert cam.sensitivities.shape == (BAND_COUNT, 3) and np.all(np.isfinite(cam.sensitivities))
            assert cam.sensitivities.min() >= 0

    check()
