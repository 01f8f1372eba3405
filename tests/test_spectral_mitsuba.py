"""Spectral relight against Mitsuba's spectral transport on a chart stage of palette spectra (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from ccnord_usd.spectral import cameras, lights  # noqa: E402
from ccnord_usd.spectral.chart import ChartLayout, tile_index_image, write_chart_stage  # noqa: E402
from ccnord_usd.spectral.reflectances import load_palette_spectra  # noqa: E402
from ccnord_usd.spectral.relight import palette_responses, relight_palette  # noqa: E402
from render_backends.base import BackendError, RenderOptions, get_backend  # noqa: E402

RES = (48, 32)


@pytest.fixture(scope="module")
def chart(tmp_path_factory):
    folder = tmp_path_factory.mktemp("chart")
    ps = load_palette_spectra()
    layout = ChartLayout()
    entries = (np.arange(12).reshape(3, 4) * 7 + 3) % len(ps.names)
    spd = lights.measured_spd("FL11")
    spectral, white = folder / "chart.usda", folder / "white.usda"
    write_chart_stage(spectral, entries, ps.rgb[entries], ps.spectra[entries], spd.rgb, spd.values, RES, layout)
    write_chart_stage(white, entries, np.ones((3, 4, 3)), None, (1.0, 1.0, 1.0), None, RES, layout)
    shading = get_backend("mitsuba")().render(white, None, RenderOptions(samples=8))[..., 1]
    reference = get_backend("mitsuba-spectral")().render(spectral, None, RenderOptions(samples=128))
    index, clear = tile_index_image(layout, *RES)
    return ps, entries, spd, shading, reference, index, clear, spectral


def _predict(ps, entries, spd_values, shading, index):
    resp = palette_responses(cameras.builtin_camera("cie1931-rec709").sensitivities, spd_values, ps.spectra)
    on = index >= 0
    return relight_palette(shading, np.where(on, entries.ravel()[np.maximum(index, 0)], 0), on.astype(np.float64), resp)


def test_relight_matches_mitsuba_spectral_under_fl11(chart):
    ps, entries, spd, shading, reference, index, clear, _ = chart
    pred = _predict(ps, entries, spd.values, shading, index)
    lit = clear & (pred.min(axis=-1) > 1e-4)
    assert lit.sum() > 200
    rel = (reference[lit] - pred[lit]) / pred[lit]
    assert np.all(np.abs(rel.mean(axis=0)) < 0.03)  # bias (1024 samples, bench: <= 1.8 % per channel)
    # the wrong light (CIE A instead of FL11) is far off: the comparison can fail
    wrong = _predict(ps, entries, lights.measured_spd("A").values, shading, index)
    bad = (reference[lit] - wrong[lit]) / wrong[lit]
    assert np.abs(bad.mean(axis=0)).max() > 0.1


def test_rgb_backends_ignore_spectral_attributes_and_spectral_one_uses_them(chart, tmp_path):
    ps, entries, spd, _, reference, _, _, spectral = chart
    rgb = get_backend("mitsuba")().render(spectral, None, RenderOptions(samples=8))
    assert rgb.shape == reference.shape and np.abs(rgb.mean() / reference.mean() - 1) < 0.2
    broken = tmp_path / "broken.usda"
    broken.write_text(spectral.read_text().replace("float[] ccnord:spectral:spd = [", "float[] ccnord:spectral:spd = [-1, ", 1))
    with pytest.raises(BackendError, match=str(broken)):
        get_backend("mitsuba-spectral")().render(broken, None, RenderOptions(samples=1))


def test_spectral_overlay_gives_each_variant_an_spd(tmp_path):
    """The overlay leaves RGB composition alone and mitsuba-spectral renders the fitted SPD of 'orange'."""
    import math

    from ccnord_usd.errors import InputError
    from ccnord_usd.spectral.overlay import write_spectral_overlay
    from render_backends.usd_scene import read_scene

    example = __import__("pathlib").Path(__file__).resolve().parent.parent / "stages" / "examples" / "plane_point_light.usda"
    out = tmp_path / "plane_spectral.usda"
    assert write_spectral_overlay(example, out) == {"canonical": "canonical:D65", "orange": "fit:orange"}
    assert read_scene(out, "orange").light.color == read_scene(example, "orange").light.color
    img = get_backend("mitsuba-spectral")().render(out, "orange", RenderOptions(samples=32, resolution=(48, 32)))
    ys, xs = np.mgrid[0:32 * 4, 0:48 * 4].astype(np.float64)
    half_w = 0.5 * 36.0 / 35.0 * 3.0
    x = ((xs + 0.5) / (48 * 4) * 2 - 1) * half_w
    y = -((ys + 0.5) / (32 * 4) * 2 - 1) * half_w * 32 / 48
    closed = (0.8 / math.pi * float(np.float32(3.14159265)) / (1 + x**2 + y**2) ** 1.5).reshape(32, 4, 48, 4).mean(axis=(1, 3))
    ratio = img.reshape(-1, 3).mean(axis=0) / closed.mean()
    np.testing.assert_allclose(ratio, [1.0, 0.6, 0.25], rtol=0.03)
    with pytest.raises(InputError):
        write_spectral_overlay(example, tmp_path / "x.usdc")


@pytest.mark.parametrize("camera, spd_name", [("nikon-5100", "FL11"), ("sigma-sdmerill", "A")])
def test_mitsuba_camera_film_agrees_with_spectral_integration(tmp_path, camera, spd_name):
    """Camera raw from Mitsuba's specfilm (full transport) against sum_lambda S_c E R on a chart: per-tile ratios
    to a white chart, and the white's chromaticity against white_response."""
    from ccnord_usd.constancy.metrics import recovery_angular_error

    ps = load_palette_spectra()
    layout = ChartLayout()
    entries = (np.arange(12).reshape(3, 4) * 7 + 3) % len(ps.names)
    spd = lights.measured_spd(spd_name)
    write_chart_stage(tmp_path / "c.usda", entries, ps.rgb[entries], ps.spectra[entries], spd.rgb, spd.values, RES, layout)
    write_chart_stage(tmp_path / "w.usda", entries, np.ones((3, 4, 3)), np.ones((3, 4, 31)), spd.rgb, spd.values, RES, layout)
    backend = get_backend("mitsuba-spectral")()
    opts = RenderOptions(samples=64, extra={"camera": camera})
    chart_raw, white_raw = backend.render(tmp_path / "c.usda", None, opts), backend.render(tmp_path / "w.usda", None, opts)
    cam = cameras.load_camera(camera)
    resp = palette_responses(cam.sensitivities, spd.values, ps.spectra)
    index, clear = tile_index_image(layout, *RES)
    on = index >= 0
    pred = relight_palette(np.ones(RES[::-1], dtype=np.float32), np.where(on, entries.ravel()[np.maximum(index, 0)], 0),
                           on.astype(np.float64), resp) / resp.white
    lit = clear & (white_raw.min(axis=-1) > 0)
    rel = chart_raw[lit] / white_raw[lit] / pred[lit] - 1.0
    assert np.all(np.abs(rel.mean(axis=0)) < 0.01)
    assert recovery_angular_error(white_raw[lit].mean(axis=0), resp.white) < 1.0


def test_camera_film_refuses_negative_lobes_and_rgb_variant():
    from pathlib import Path

    example = Path(__file__).resolve().parent.parent / "stages" / "examples" / "plane_point_light.usda"
    with pytest.raises(BackendError, match="negative"):
        get_backend("mitsuba-spectral")().render(example, None, RenderOptions(samples=1, extra={"camera": "cie1931-rec709"}))
    with pytest.raises(BackendError, match="spectral variant"):
        get_backend("mitsuba")().render(example, None, RenderOptions(samples=1, extra={"camera": "nikon-5100"}))
    with pytest.raises(BackendError, match="unknown camera"):
        get_backend("mitsuba-spectral")().render(example, None, RenderOptions(samples=1, extra={"camera": "nikon"}))


def test_render_stage_camera_cli(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    from ccnord_usd.exr import read_exr

    example = Path(__file__).resolve().parent.parent / "stages" / "examples" / "plane_point_light.usda"
    out = tmp_path / "raw.exr"
    base = [sys.executable, "-m", "ccnord_usd", "render-stage", str(example), "-o", str(out), "--samples", "2", "--resolution", "24x16"]
    subprocess.run(base + ["--backend", "mitsuba-spectral", "--camera", "sigma-sdmerill"], check=True, capture_output=True)
    rgb, header = read_exr(out)
    assert rgb.shape == (16, 24, 3) and json.loads(header["ccnord:options"])["extra"] == {"camera": "sigma-sdmerill"}
    res = subprocess.run(base + ["--backend", "vtk", "--camera", "sigma-sdmerill", "--force"], capture_output=True, text=True)
    assert res.returncode == 2 and "--camera needs --backend mitsuba-spectral" in res.stderr


@pytest.mark.parametrize("camera, variant, rgb", [("nikon-5100", "canonical", (1.0, 1.0, 1.0)), ("sigma-sdmerill", "orange", (1.0, 0.6, 0.25))])
def test_camera_film_is_in_spectral_mode_units(camera, variant, rgb):
    """Analytic plane through a camera film (light SPD from its colour): mean = closed form * white_response."""
    import sys
    from pathlib import Path

    from ccnord_usd.spectral.integrate import white_response

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_mitsuba_backend import EXAMPLE, _closed_form

    img = get_backend("mitsuba-spectral")().render(EXAMPLE, variant, RenderOptions(samples=32, resolution=(48, 32), extra={"camera": camera}))
    cam = cameras.load_camera(camera)
    expected = _closed_form(48, 32).mean() * white_response(cam.sensitivities, lights.spd_for_rgb(np.array(rgb), variant).values)
    np.testing.assert_allclose(img.reshape(-1, 3).mean(axis=0), expected, rtol=0.01)
