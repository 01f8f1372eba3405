"""Which RenderSettings prim and resolution a stage gets: one rule for the VTK reader, the Blender backend's stage
facts and ``ccnord inspect`` (ccnord_usd.usd.conventions.render_settings_prim / render_resolution; stages/README.md):
the authored resolution, else UsdRender's schema fallback, else (no RenderSettings prim) 640 wide.  Real USD files,
real VTK and Blender renders through ``render-stage``."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from ccnord_usd.exr import read_exr
from ccnord_usd.usd.conventions import DEFAULT_WIDTH
from ccnord_usd.usd.inspect import inspect_stage
from render_backends.blender_backend.backend import DEFAULT_PYTHON, ENV_VAR
from render_backends.blender_backend.stage_facts import read_stage_facts
from render_backends.usd_scene import read_scene
from tests.conftest import REPO, run_ccnord

PLANE = REPO / "stages" / "examples" / "plane_point_light.usda"
AUTHORED = "        uniform int2 resolution = (96, 64)\n"


def _schema_fallback() -> tuple[int, int]:
    from pxr import Usd

    value = Usd.SchemaRegistry().FindConcretePrimDefinition("RenderSettings").GetAttributeFallbackValue("resolution")
    return int(value[0]), int(value[1])


def _variant(folder: Path, name: str) -> Path:
    """The example plane stage edited as ``name`` says (text edits of the hand-written layer)."""
    text = PLANE.read_text(encoding="utf-8")
    assert AUTHORED in text and 'renderSettingsPrimPath = "/Render/Settings"' in text
    if name == "moved":  # the settings under another path, and no metadata pointing at them
        text = (text.replace('def Scope "Render"', 'def Scope "Output"').replace("</Render/", "</Output/")
                .replace('renderSettingsPrimPath = "/Render/Settings"', ""))
    elif name == "unauthored":
        text = text.replace(AUTHORED, "")
    elif name == "none":
        start = text.index('def Scope "Render"')
        text = text[:start].replace('renderSettingsPrimPath = "/Render/Settings"', "")
    path = folder / f"{name}.usda"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("name, source", [("moved", "authored"), ("unauthored", "schema fallback"), ("none", "default")])
def test_every_reader_finds_the_same_settings_and_resolution(tmp_path, name, source):
    path = _variant(tmp_path, name)
    want = {"moved": (96, 64), "unauthored": _schema_fallback(), "none": (DEFAULT_WIDTH, round(DEFAULT_WIDTH * 24 / 36))}[name]
    assert read_scene(path).resolution == want
    assert read_stage_facts(path, None).resolution == want
    info = inspect_stage(path)
    assert tuple(info["resolution"]) == want and info["resolutionSource"] == source


def test_inspect_names_the_resolution_and_its_source(tmp_path):
    r = run_ccnord("inspect", str(_variant(tmp_path, "unauthored")))
    assert r.returncode == 0, r.stderr
    w, h = _schema_fallback()
    assert f"resolution [{w}, {h}] (schema fallback)" in r.stdout


@pytest.mark.skipif(not DEFAULT_PYTHON.is_file() and not os.environ.get(ENV_VAR), reason="Blender venv absent")
def test_vtk_and_blender_render_moved_settings_at_their_resolution(tmp_path):
    """Settings found by traversal (no renderSettingsPrimPath): both backends render 96x64 (Blender rendered
    the 640-wide default before: it only looked at /Render/Settings)."""
    stage = _variant(tmp_path, "moved")
    for backend, extra in (("vtk", ("--supersampling", "1")), ("blender", ("--samples", "2"))):
        out = tmp_path / f"{backend}.exr"
        r = run_ccnord("render-stage", str(stage), "-o", str(out), "--backend", backend, *extra)
        assert r.returncode == 0, r.stderr
        image, _ = read_exr(out)
        assert image.shape == (64, 96, 3) and float(image.max()) > 0.0, backend
