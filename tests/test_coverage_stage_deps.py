"""What an image depends on (ccnord_usd/stage_deps.py): layers and assets of real composed stages, light values.

Stages are written with pxr: a root layer that sublayers a second layer and references a third,
and a texture asset; then files are removed, corrupted or changed to see each refusal and the
resume digest react.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.stage_deps import check_light_values, checked_stage_sha256, composed_stage_sha256, safe_str, stage_dependencies
from tests.test_coverage_usd_scene import _stage, _textured, _write_png


def _composed(folder: Path) -> Path:
    """folder/root.usda: sublayers layers/extra.usda, references parts/part.usda, a texture tex/t.png."""
    from pxr import Sdf, Usd, UsdGeom

    (folder / "layers").mkdir(parents=True)
    (folder / "parts").mkdir()
    (folder / "tex").mkdir()
    _write_png(folder / "tex" / "t.png", np.full((2, 2, 3), 90, np.uint8))
    part = Usd.Stage.CreateNew(str(folder / "parts" / "part.usda"))
    UsdGeom.Xform.Define(part, "/Part")
    part.SetDefaultPrim(part.GetPrimAtPath("/Part"))
    part.GetRootLayer().Save()
    extra = Sdf.Layer.CreateNew(str(folder / "layers" / "extra.usda"))
    extra.Save()
    root = _stage(folder, lambda s: _textured(s, "./tex/t.png"), name="root.usda")
    stage = Usd.Stage.Open(str(root))
    stage.GetRootLayer().subLayerPaths.append("./layers/extra.usda")
    stage.DefinePrim("/Scene/Part").GetReferences().AddReference("./parts/part.usda")
    stage.GetRootLayer().Save()
    return root


def test_every_layer_and_asset_is_listed(tmp_path):
    root = _composed(tmp_path / "d")
    deps = stage_dependencies(root)
    rel = sorted(p.relative_to((tmp_path / "d").resolve()).as_posix() for p in deps.files)
    assert rel == ["layers/extra.usda", "parts/part.usda", "root.usda", "tex/t.png"]
    assert deps.stage == root.resolve()


def test_the_digest_follows_content_not_location(tmp_path):
    root = _composed(tmp_path / "d")
    digest = composed_stage_sha256(root)
    shutil.copytree(tmp_path / "d", tmp_path / "copy")
    assert composed_stage_sha256(tmp_path / "copy" / "root.usda") == digest  # a moved dataset keeps its keys
    _write_png(tmp_path / "copy" / "tex" / "t.png", np.full((2, 2, 3), 91, np.uint8))
    assert composed_stage_sha256(tmp_path / "copy" / "root.usda") != digest  # one texel of the texture: a new key
    (tmp_path / "d" / "parts" / "part.usda").write_text((tmp_path / "d" / "parts" / "part.usda").read_text() + "\n")
    assert composed_stage_sha256(root) != digest  # a referenced layer's bytes too


@pytest.mark.parametrize("remove, words", [
    ("tex/t.png", "unresolved asset(s)"),
    ("parts/part.usda", "unresolved asset(s)"),
    ("layers/extra.usda", "unresolved asset(s)"),
])
def test_a_missing_dependency_is_refused(tmp_path, remove, words):
    root = _composed(tmp_path / "d")
    (tmp_path / "d" / remove).unlink()
    with pytest.raises(InputError) as info:
        stage_dependencies(root)
    msg = str(info.value)
    assert msg.startswith(str(root.resolve())) and words in msg and Path(remove).name in msg and "\n" not in msg


def test_a_corrupt_layer_is_named(tmp_path):
    root = _composed(tmp_path / "d")
    (tmp_path / "d" / "parts" / "part.usda").write_text("#usda 1.0\ndef Xform \"Part\" {\n  broken ((\n")
    with pytest.raises(InputError) as info:
        stage_dependencies(root)
    msg = str(info.value)
    assert msg.startswith(str((tmp_path / "d" / "parts" / "part.usda").resolve())) and "unreadable USD layer used by" in msg
    assert "\n" not in msg
    with pytest.raises(InputError, match="no such stage"):
        stage_dependencies(tmp_path / "none.usda")


def _light(stage, **values):
    light = stage.GetPrimAtPath("/Scene/Light")
    for name, value in values.items():
        light.GetAttribute(f"inputs:{name}").Set(value)


@pytest.mark.parametrize("values, words", [
    ({"exposure": 200.0}, "above 1e+12 (the image would overflow to inf/NaN)"),
    ({"intensity": 1e11, "exposure": 4.0}, "above 1e+12"),
    ({"intensity": -6.0}, "negative intensity -6"),
    ({"color": (1.0, -0.1, 1.0)}, "would give a negative image"),
    ({"intensity": float("inf")}, "not finite"),
])
def test_light_values_that_would_break_the_pixels_are_refused(tmp_path, values, words):
    path = _stage(tmp_path, lambda s: _light(s, **values))
    with pytest.raises(InputError) as info:
        checked_stage_sha256(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: light /Scene/Light: ") and words in msg


def test_sane_light_values_pass_and_unopenable_stages_are_named(tmp_path):
    path = _stage(tmp_path / "ok", lambda s: _light(s, intensity=1e9, exposure=9.0))  # 5.1e11: below the bound
    check_light_values(path)
    assert checked_stage_sha256(path) == composed_stage_sha256(path)
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef \"A\" {\n  nonsense\n")
    with pytest.raises(InputError) as info:
        check_light_values(bad)
    assert str(info.value).startswith(f"{bad}: cannot open USD stage")


def test_safe_str_of_an_undecodable_message():
    class Undecodable(Exception):
        def __str__(self):
            raise UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")

    assert safe_str(ValueError("plain")) == "plain"
    assert safe_str(Undecodable()).startswith("Undecodable (message not decodable")
