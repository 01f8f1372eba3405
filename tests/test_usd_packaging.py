"""The package as a USD user and a wheel user meet it (issue 13, parts 1 and 2).

- The built wheel, installed into a fresh virtual environment, carries the schema plug-in, the shared
  layers and the recipe: ``ccnord generate`` and ``ccnord render-stage`` work from it.
- ``ccnord env`` prints ``PXR_PLUGINPATH_NAME``; a plain ``pxr`` process given only that (no
  ``import ccnord_usd``) sees every applied schema of a generated stage and the schemas' documentation.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from tests.conftest import REPO, run_ccnord

_SCHEMAS = ("CCNordSceneAPI", "CCNordIlluminantAPI", "CCNordNoiseAPI")


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PXR_PLUGINPATH_NAME", "CCNORD_SCHEMA_DIR", "PYTHONPATH")}
    return env


def test_env_prints_the_plugin_path_of_the_package() -> None:
    r = run_ccnord("env", env={"PXR_PLUGINPATH_NAME": "/elsewhere/plugins"})
    assert r.returncode == 0, r.stderr
    line = r.stdout.strip()
    assert line.startswith("export PXR_PLUGINPATH_NAME=")
    value = line.split("=", 1)[1].strip("'")
    first, rest = value.split(os.pathsep, 1)
    assert Path(first, "plugInfo.json").is_file() and Path(first, "generatedSchema.usda").is_file()
    assert Path(first).resolve() == (REPO / "ccnord_usd" / "schemas").resolve()
    assert rest == "/elsewhere/plugins"
    ps = run_ccnord("env", "--shell", "powershell")
    assert ps.stdout.startswith("$env:PXR_PLUGINPATH_NAME = '")


_PLAIN_USD = r"""
import json, sys
from pxr import Usd
assert "ccnord_usd" not in sys.modules
stage = Usd.Stage.Open(sys.argv[1])
seen = {}
for prim in stage.Traverse():
    for name in prim.GetAppliedSchemas():
        seen.setdefault(name, str(prim.GetPath()))
root = stage.GetDefaultPrim()
vset = root.GetVariantSets().GetVariantSet("illuminant")
for name in vset.GetVariantNames():  # the noise schema lives inside some variants
    vset.SetVariantSelection(name)
    for prim in stage.Traverse():
        for s in prim.GetAppliedSchemas():
            seen.setdefault(s, str(prim.GetPath()))
reg = Usd.SchemaRegistry()
docs = {n: (reg.FindAppliedAPIPrimDefinition(n).GetDocumentation() if reg.FindAppliedAPIPrimDefinition(n) else None)
        for n in %r}
print(json.dumps({"seen": seen, "docs": docs, "modules": "ccnord_usd" in sys.modules}))
""" % (_SCHEMAS,)


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory) -> Path:
    """Two generated scenes at 32x22 pixels (the default generator)."""
    from ccnord_usd.dataset import generate_dataset
    from ccnord_usd.spec import spec_from_recipe

    d = tmp_path_factory.mktemp("usd_pkg") / "dataset"
    generate_dataset(d, spec_from_recipe(11, 2, resolution=(32, 22)), quiet=True)
    return d


def _plain_usd(stage: Path, env: dict[str, str]) -> dict:
    r = subprocess.run([sys.executable, "-c", _PLAIN_USD, str(stage)], capture_output=True, text=True, env=env,
                       cwd=stage.parent, timeout=120)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_a_plain_usd_process_with_only_the_env_line_sees_every_schema(tiny_dataset: Path) -> None:
    stage = tiny_dataset / "stages" / "scene_00000.usda"
    without = _plain_usd(stage, _clean_env())
    assert not (set(without["seen"]) & set(_SCHEMAS))  # the failure issue 13 describes: schemas vanish
    line = run_ccnord("env").stdout.strip()
    name, value = line.removeprefix("export ").split("=", 1)
    env = _clean_env()
    env[name] = value.strip("'")
    info = _plain_usd(stage, env)
    assert info["modules"] is False
    assert set(_SCHEMAS) <= set(info["seen"]), info["seen"]
    assert info["seen"]["CCNordSceneAPI"] == "/Scene"
    assert info["seen"]["CCNordIlluminantAPI"] == "/Scene/Light"
    for n in _SCHEMAS:
        assert info["docs"][n] and len(info["docs"][n]) > 20


def _build_wheel(tmp: Path) -> Path:
    """Build the wheel from a copy of the working tree (no build files left in the checkout)."""
    src = tmp / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for pkg in ("ccnord_usd", "render_backends"):
        shutil.copytree(REPO / pkg, src / pkg, ignore=ignore)
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp / "dist"), str(src)],
                       capture_output=True, text=True, timeout=300)
    wheels = sorted((tmp / "dist").glob("ccnord_usd-*.whl"))
    if r.returncode != 0 or not wheels:
        if "setuptools" in r.stderr and ("No matching distribution" in r.stderr or "Could not find" in r.stderr):
            pytest.skip("cannot build a wheel here: no setuptools for the isolated build (offline)")
        raise AssertionError(f"pip wheel failed:\n{r.stderr[-3000:]}")
    return wheels[0]


def test_the_built_wheel_installs_and_generates_and_renders(tmp_path: Path) -> None:
    wheel = _build_wheel(tmp_path)
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # The dependencies come from the test's own environment (offline); a path listed in a .pth file does not
    # have its own .pth files run, so the checkout's editable install stays invisible to the fresh venv.
    (site / "_ccnord_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-index", "--no-deps", "-q", str(wheel)],
                   check=True, capture_output=True, timeout=300)
    work = tmp_path / "work"
    work.mkdir()
    env = _clean_env()
    where = subprocess.run([str(py), "-c", "import ccnord_usd, render_backends; print(ccnord_usd.__file__); print(render_backends.__file__)"],
                           capture_output=True, text=True, env=env, cwd=work, timeout=120)
    assert where.returncode == 0, where.stderr
    for line in where.stdout.split():
        assert Path(line).resolve().is_relative_to(site.resolve()), line
    ccnord = venv / "bin" / "ccnord"
    g = subprocess.run([str(ccnord), "generate", "ds", "--scenes", "1", "--seed", "5", "--resolution", "32x22", "-q"],
                       capture_output=True, text=True, env=env, cwd=work, timeout=300)
    assert g.returncode == 0, g.stderr
    stage = work / "ds" / "stages" / "scene_00000.usda"
    assert (work / "ds" / "assets" / "layers" / "camera_rig.usda").is_file()
    r = subprocess.run([str(ccnord), "render-stage", str(stage), "--variant", "canonical", "-o", "c.exr"],
                       capture_output=True, text=True, env=env, cwd=work, timeout=300)
    assert r.returncode == 0, r.stderr
    from ccnord_usd.exr import read_exr

    img, _ = read_exr(work / "c.exr")
    assert img.shape[:2] == (22, 32) and float(img.max()) > 0
    e = subprocess.run([str(ccnord), "env"], capture_output=True, text=True, env=env, cwd=work, timeout=60)
    assert e.returncode == 0 and str(site.resolve()) in e.stdout
