"""generate validates every input before the first expensive step and leaves nothing that blocks a rerun."""

from __future__ import annotations

import json

import pytest

from tests.faults.conftest import cli, error_lines


def _recipe(tmp_path, **changes):
    from ccnord_usd.spec import load_recipe

    r = load_recipe()
    for k, v in changes.items():
        if v is None:
            r.pop(k)
        else:
            r[k] = v
    p = tmp_path / "recipe.json"
    p.write_text(json.dumps(r))
    return p


def _fails_cleanly(capsys, out, *argv, words):
    rc, _, err = cli(capsys, "generate", out, "--scenes", "2", "--resolution", "40x28", "-q", *argv)
    assert rc == 2, err
    lines = error_lines(err)
    assert len(lines) == 1 and "Traceback" not in err and words in lines[0], err
    assert not out.exists()  # nothing half-written, no empty folder


@pytest.mark.parametrize("seed,words", [(2**63, "below 2^63"), (2**64 + 5, "below 2^63")])
def test_seed_bounds(tmp_path, capsys, seed, words):
    _fails_cleanly(capsys, tmp_path / "d", "--seed", str(seed), words=words)


@pytest.mark.parametrize("size", [0, 100000])
def test_texture_size_bounds(tmp_path, capsys, size):
    _fails_cleanly(capsys, tmp_path / "d", "--seed", "1", "--recipe", _recipe(tmp_path, texture_size=size), words="texture_size")


@pytest.mark.parametrize("key", ["resolution", "setups", "noise", "texture_size"])
def test_recipe_missing_key_names_it(tmp_path, capsys, key):
    _fails_cleanly(capsys, tmp_path / "d", "--seed", "1", "--recipe", _recipe(tmp_path, **{key: None}), words=f"no key '{key}'")


def test_bad_user_mesh_before_any_stage(tmp_path, capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "good.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    (meshes / "bad.obj").write_text("this is not a mesh\n")
    _fails_cleanly(capsys, tmp_path / "d", "--seed", "1", "--user-meshes", meshes, words="bad.obj")


def test_bad_user_texture_before_any_stage(tmp_path, capsys):
    tex = tmp_path / "tex"
    tex.mkdir()
    (tex / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 20)
    _fails_cleanly(capsys, tmp_path / "d", "--seed", "1", "--user-textures", tex, words="broken.png")


def test_bad_user_mesh_with_force_keeps_the_old_dataset(ren_copy, tmp_path, capsys):
    from tests.faults.conftest import tree_digest

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "bad.obj").write_text("garbage\n")
    before = tree_digest(ren_copy)
    rc, _, err = cli(capsys, "generate", ren_copy, "--scenes", "1", "--seed", "1", "--user-meshes", meshes, "--force", "-q")
    assert rc == 2 and "bad.obj" in err
    assert tree_digest(ren_copy) == before
