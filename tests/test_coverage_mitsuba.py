"""Refusals and bookkeeping of the Mitsuba 3 backends (render_backends/mitsuba_backend/backend.py).

Real stages (the hand-written example, edited with pxr) and real Mitsuba; every refusal is a
one-line BackendError naming the stage (or the option) and the problem.  The renders that do run
are tiny (16x12, a few samples).
"""

from __future__ import annotations

from importlib.metadata import version

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from render_backends.base import BackendError, RenderOptions, get_backend  # noqa: E402
from render_backends.mitsuba_backend.backend import (  # noqa: E402
    ATTR_REFLECTANCE,
    ATTR_SPD,
    ATTR_WAVELENGTHS,
    read_spectral_attributes,
)
from render_backends.usd_scene import read_scene  # noqa: E402
from tests.test_coverage_usd_scene import EXAMPLE, _stage, _textured, _write_png  # noqa: E402

SMALL = RenderOptions(samples=2, resolution=(16, 12))
MATERIAL = "/Scene/Looks/White"


def _spectral(prim_path: str, values_attr: str, wavelengths, values):
    def edit(stage):
        from pxr import Sdf

        prim = stage.GetPrimAtPath(prim_path)
        if wavelengths is not None:
            prim.CreateAttribute(ATTR_WAVELENGTHS, Sdf.ValueTypeNames.FloatArray).Set(wavelengths)
        prim.CreateAttribute(values_attr, Sdf.ValueTypeNames.FloatArray).Set(values)
    return edit


def _one_line(exc: BaseException, *words: str) -> None:
    msg = str(exc)
    assert "\n" not in msg, msg
    for w in words:
        assert w in msg, msg


@pytest.mark.parametrize("wavelengths, values, words", [
    (None, [0.5, 0.5], f"needs {ATTR_WAVELENGTHS} of the same length"),
    ([400.0, 500.0, 600.0], [0.5, 0.5], "of the same length (>= 2)"),
    ([500.0, 400.0], [0.5, 0.5], "wavelengths increasing"),
    ([400.0, 500.0], [0.5, -0.1], "values >= 0"),
    ([400.0, 500.0], [0.5, 1.5], f"{ATTR_REFLECTANCE} above 1"),
])
def test_bad_spectral_reflectances_are_refused(tmp_path, wavelengths, values, words):
    path = _stage(tmp_path, _spectral(MATERIAL, ATTR_REFLECTANCE, wavelengths, values))
    with pytest.raises(BackendError) as info:
        read_spectral_attributes(path, None, read_scene(path))
    _one_line(info.value, str(path), MATERIAL, words)


def test_spectral_attributes_are_read_as_authored(tmp_path):
    edit_m = _spectral(MATERIAL, ATTR_REFLECTANCE, [400.0, 550.0, 700.0], [0.2, 0.5, 0.9])
    edit_l = _spectral("/Scene/Light", ATTR_SPD, [380.0, 780.0], [1.0, 3.0])
    path = _stage(tmp_path, lambda s: (edit_m(s), edit_l(s)))
    materials, spd = read_spectral_attributes(path, None, read_scene(path))
    assert materials == {MATERIAL: [(400.0, pytest.approx(0.2)), (550.0, 0.5), (700.0, pytest.approx(0.9))]}
    assert spd == [(380.0, 1.0), (780.0, 3.0)]
    assert read_spectral_attributes(EXAMPLE, None, read_scene(EXAMPLE)) == ({}, None)  # none authored
    with pytest.raises(BackendError, match="no_such"):
        read_spectral_attributes(EXAMPLE, "no_such", read_scene(EXAMPLE))


def test_a_spectral_reflectance_on_a_textured_material_is_refused(tmp_path):
    _write_png(tmp_path / "t.png", np.full((2, 2, 3), 100, np.uint8))
    path = _stage(tmp_path, lambda s: (_textured(s, "./t.png"),
                                       _spectral("/Scene/Looks/Tex", ATTR_REFLECTANCE, [400.0, 700.0], [0.5, 0.5])(s)))
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba-spectral")().render(path, None, SMALL)
    _one_line(info.value, str(path), "/Scene/Looks/Tex", "spectral reflectance on a textured material")


def test_light_and_camera_refusals(tmp_path):
    from pxr import UsdGeom

    neg = _stage(tmp_path / "n", lambda s: s.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:intensity").Set(-2.0))
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba")().render(neg, None, SMALL)
    _one_line(info.value, str(neg), "light intensity", "not finite and >= 0")

    off = _stage(tmp_path / "o", lambda s: UsdGeom.Camera(s.GetPrimAtPath("/Scene/Camera")).GetVerticalApertureOffsetAttr().Set(0.02))
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba")().render(off, None, SMALL)
    _one_line(info.value, str(off), "aperture offsets are not supported")

    dark = _stage(tmp_path / "d", _spectral("/Scene/Light", ATTR_SPD, [400.0, 700.0], [0.0, 0.0]))
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba-spectral")().render(dark, None, SMALL)
    _one_line(info.value, str(dark), "light SPD has no visible power")

    # visible to Mitsuba's CIE tables (380-395 nm), but nothing on the spectral mode's 400-700 nm grid
    violet = _stage(tmp_path / "v", _spectral("/Scene/Light", ATTR_SPD, [380.0, 395.0], [1.0, 1.0]))
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba-spectral")().render(violet, None, RenderOptions(samples=2, resolution=(16, 12), extra={"camera": "nikon-5100"}))
    _one_line(info.value, str(violet), "no power on 400-700 nm")

    black = _stage(tmp_path / "b", lambda s: s.GetPrimAtPath("/Scene/Light").GetAttribute("inputs:color").Set((0.0, 0.0, 0.0)))
    with pytest.raises(BackendError) as info:  # a camera film needs the light's SPD; black has none
        get_backend("mitsuba-spectral")().render(black, None, RenderOptions(samples=2, resolution=(16, 12), extra={"camera": "nikon-5100"}))
    _one_line(info.value, str(black), "light colour", "not black")


def test_bad_resolution_bad_stage_and_closed_backend():
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba")().render(EXAMPLE, None, RenderOptions(samples=1, resolution=(0, 12)))
    _one_line(info.value, "bad resolution 0x12")
    with pytest.raises(BackendError) as info:
        get_backend("mitsuba")().render(EXAMPLE.parent / "no_such_stage.usda", None, SMALL)
    _one_line(info.value, "no_such_stage.usda", "no such stage file")
    with get_backend("mitsuba")() as backend:
        img = backend.render(EXAMPLE, "orange", SMALL)
        assert img.shape == (12, 16, 3) and img.dtype == np.float32
        # the orange variant's colour (1, 0.6, 0.25) reaches the pixels in its ratios (white plane, one light)
        lit = img[..., 0] > 0
        np.testing.assert_allclose(img[lit][:, 1] / img[lit][:, 0], 0.6, rtol=1e-5)
        np.testing.assert_allclose(img[lit][:, 2] / img[lit][:, 0], 0.25, rtol=1e-5)
        assert set(backend.last_timings) == {"read_stage_s", "build_s", "render_s", "triangles"}
        assert backend.last_timings["triangles"] == 2
    with pytest.raises(BackendError, match="after close"):
        backend.render(EXAMPLE, None, SMALL)


def test_versions_name_what_affects_the_pixels():
    for name, variant in (("mitsuba", "scalar_rgb"), ("mitsuba-spectral", "scalar_spectral")):
        v = get_backend(name)().versions()
        assert (v["backend"], v["variant"]) == (name, variant)
        for dist in ("mitsuba", "drjit", "numpy", "usd-core", "Pillow"):
            assert v[dist] == version(dist)
