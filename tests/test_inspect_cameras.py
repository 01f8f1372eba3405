"""``ccnord inspect`` on a stage with two cameras reports the one the backends render through, and lists both.

Real USD stages (the hand-written example with a second camera added); the expected camera is the one the
VTK backend's own stage reader (``render_backends.usd_scene.read_scene``) picks, and the expected values
are read with pxr directly.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.conftest import REPO
from tests.faults.conftest import cli, error_lines

EXAMPLE = REPO / "stages" / "examples" / "plane_point_light.usda"

SECOND_CAMERA = """
    def Camera "TopCamera"
    {
        float2 clippingRange = (0.1, 100)
        float focalLength = 0.5
        float horizontalAperture = 0.36
        float verticalAperture = 0.24
        token projection = "perspective"
        double3 xformOp:translate = (0.25, 0, 5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }

    def SphereLight "Light"
"""


def _two_camera_stage(folder: Path, camera_rel: str | None) -> Path:
    """The example stage with ``/Scene/TopCamera`` after ``/Scene/Camera``; the RenderSettings ``camera``
    relationship set to ``camera_rel`` (None: the relationship removed)."""
    text = EXAMPLE.read_text()
    assert text.count('    def SphereLight "Light"\n') == 1 and text.count("rel camera = </Scene/Camera>") == 1
    text = text.replace('\n    def SphereLight "Light"\n', SECOND_CAMERA, 1)
    text = text.replace("        rel camera = </Scene/Camera>\n", "" if camera_rel is None else f"        rel camera = <{camera_rel}>\n")
    path = folder / "two_cameras.usda"
    path.write_text(text)
    return path


def _inspect_json(capsys, stage: Path) -> dict:
    rc, out, err = cli(capsys, "inspect", stage, "--json")
    assert rc == 0, err
    return json.loads(out)


@pytest.mark.parametrize("camera_rel,want,source", [("/Scene/TopCamera", "/Scene/TopCamera", "render settings"),
                                                     ("/Scene/Camera", "/Scene/Camera", "render settings"),
                                                     (None, "/Scene/Camera", "first camera")])
def test_inspect_reports_the_rendered_camera_and_lists_all(tmp_path, capsys, camera_rel, want, source):
    from pxr import Usd, UsdGeom

    from render_backends.usd_scene import read_scene

    stage_path = _two_camera_stage(tmp_path, camera_rel)
    info = _inspect_json(capsys, stage_path)
    assert read_scene(stage_path).camera.path == want  # the VTK backend renders through this camera
    assert info["camera"]["path"] == want and info["camera"]["source"] == source
    assert [c["path"] for c in info["cameras"]] == ["/Scene/Camera", "/Scene/TopCamera"]
    stage = Usd.Stage.Open(str(stage_path))
    for c in info["cameras"] + [info["camera"]]:
        prim = stage.GetPrimAtPath(c["path"])
        cam = UsdGeom.Camera(prim)
        assert c["focalLength"] == pytest.approx(cam.GetFocalLengthAttr().Get() * 100.0)  # tenths of a metre -> mm
        assert c["position"] == pytest.approx(list(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(0).ExtractTranslation()))
    assert {k: v for k, v in info["camera"].items() if k != "source"} == next(c for c in info["cameras"] if c["path"] == want)
    rc, out, _ = cli(capsys, "inspect", stage_path)
    assert rc == 0
    lines = out.splitlines()
    assert [ln for ln in lines if ln.startswith("camera ")][0].split()[1:4] == [want, f"({source.split()[0]}", f"{source.split()[1]})"]
    assert "cameras    2: /Scene/Camera, /Scene/TopCamera" in lines


def test_a_render_settings_camera_that_is_not_a_camera_is_one_line(tmp_path, capsys):
    stage_path = _two_camera_stage(tmp_path, "/Scene/Light")
    rc, _, err = cli(capsys, "inspect", stage_path)
    assert rc == 2
    lines = error_lines(err)
    assert len(lines) == 1 and str(stage_path) in lines[0] and "/Scene/Light is not a Camera" in lines[0]


def test_a_one_camera_stage_has_one_entry_and_no_cameras_line(capsys):
    info = _inspect_json(capsys, EXAMPLE)
    assert [c["path"] for c in info["cameras"]] == [info["camera"]["path"]] == ["/Scene/Camera"]
    rc, out, _ = cli(capsys, "inspect", EXAMPLE)
    assert rc == 0 and not [ln for ln in out.splitlines() if ln.startswith("cameras ")]
