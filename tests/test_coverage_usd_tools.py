"""ccnord_usd/usd/validate.py and ccnord_usd/usd_schemas.py on real stages and a real USD plug-in registry."""

from __future__ import annotations

import os
import subprocess
import sys

from ccnord_usd.usd.validate import validation_errors
from ccnord_usd.usd_schemas import ILLUMINANT_API, NOISE_API, SCENE_API, SCHEMA_DIR, plugin_env, schema_is_known
from tests.conftest import REPO
from tests.test_coverage_usd_scene import EXAMPLE, PLANE, _stage


def test_a_valid_stage_has_no_errors_and_each_broken_rule_is_reported(tmp_path):
    from pxr import UsdShade

    assert validation_errors(EXAMPLE) == []

    def break_three(stage):
        stage.ClearDefaultPrim()
        stage.ClearMetadata("metersPerUnit")
        stage.GetPrimAtPath(PLANE).RemoveAPI(UsdShade.MaterialBindingAPI)  # its binding stays

    errors = validation_errors(_stage(tmp_path, break_three))
    assert errors == sorted(errors) and len(errors) == 3
    text = "\n".join(errors)
    assert "defaultPrim" in text and "metersPerUnit" in text and f"MaterialBindingAPI applied on the prim <{PLANE}>" in text
    assert all(": " in e and not e.startswith("?") for e in errors)  # "<validator>: <message>"


def test_the_projects_schemas_are_known_and_others_are_not():
    for name in (SCENE_API, ILLUMINANT_API, NOISE_API):
        assert schema_is_known(name), name
    assert not schema_is_known("CCNordNoSuchAPI")


def test_plugin_env_puts_the_plugin_first_and_once():
    folder = str(SCHEMA_DIR.resolve())
    assert plugin_env({}) == {"PXR_PLUGINPATH_NAME": folder}
    previous = os.pathsep.join(["/opt/a", folder, "", "/opt/b"])
    assert plugin_env({"PXR_PLUGINPATH_NAME": previous}) == {"PXR_PLUGINPATH_NAME": os.pathsep.join([folder, "/opt/a", "/opt/b"])}


def test_a_plain_pxr_process_sees_the_schemas_through_plugin_env():
    """What `ccnord env` prints works: a Python that never imports ccnord_usd knows the API schemas."""
    env = {**os.environ, **plugin_env({})}
    code = f"from pxr import Usd; print(Usd.SchemaRegistry().FindAppliedAPIPrimDefinition({NOISE_API!r}) is not None)"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120, cwd="/")
    assert out.stdout.strip() == "True", out.stderr
    no_env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    out = subprocess.run([sys.executable, "-c", code], env=no_env, capture_output=True, text=True, timeout=120, cwd="/")
    assert out.stdout.strip() == "False", out.stderr  # without it USD does not know them: the variable matters


def test_a_missing_plugin_folder_is_a_clear_error(tmp_path):
    env = {**os.environ, "CCNORD_SCHEMA_DIR": str(tmp_path / "none")}
    out = subprocess.run([sys.executable, "-c", "import ccnord_usd"], env=env, capture_output=True, text=True, timeout=120, cwd=REPO)
    assert out.returncode != 0
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: ") and str(tmp_path / "none" / "plugInfo.json") in last and "CCNORD_SCHEMA_DIR" in last
