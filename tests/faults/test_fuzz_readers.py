"""Property-based fuzzing of every reader of outside data (hypothesis).

Each reader gets mutated real files (truncated, bytes flipped, values replaced by arbitrary JSON)
or arbitrary text, and must raise only its documented error type with a one-line message, and
write nothing.  A few dozen to a hundred examples per reader (CI time); ``CCNORD_FUZZ_EXAMPLES``
scales them.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ccnord_usd.errors import InputError

SCALE = float(os.environ.get("CCNORD_FUZZ_EXAMPLES", "1"))


def _settings(n: int):
    return settings(max_examples=max(1, int(n * SCALE)), deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large])


def _listing(d: Path) -> list[tuple[str, int]]:
    return sorted((p.relative_to(d).as_posix(), p.stat().st_size) for p in d.rglob("*") if p.is_file())


def _one_line(exc: BaseException) -> None:
    text = str(exc)
    assert text and "\n" not in text and "\t" not in text, repr(text)


json_values = st.recursive(st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=True) | st.text(max_size=8),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
                           max_leaves=6)


@st.composite
def mutated_bytes(draw, original: bytes):
    """``original`` truncated, with flipped bytes, or with a slice replaced."""
    data = bytearray(original)
    kind = draw(st.sampled_from(["truncate", "flip", "splice"]))
    if kind == "truncate":
        return bytes(data[: draw(st.integers(0, max(0, len(data) - 1)))])
    if kind == "flip":
        for _ in range(draw(st.integers(1, 8))):
            i = draw(st.integers(0, len(data) - 1))
            data[i] = draw(st.integers(0, 255))
        return bytes(data)
    a = draw(st.integers(0, len(data)))
    b = draw(st.integers(a, min(len(data), a + 64)))
    return bytes(data[:a]) + draw(st.binary(max_size=32)) + bytes(data[b:])


def _replace_value(obj, path: list[int], value):
    """``obj`` with the value reached by ``path`` (indices into sorted keys / list items) replaced."""
    if not path or not isinstance(obj, (dict, list)) or not obj:
        return value
    if isinstance(obj, dict):
        keys = sorted(obj)
        k = keys[path[0] % len(keys)]
        return {**obj, k: _replace_value(obj[k], path[1:], value)}
    i = path[0] % len(obj)
    return [*obj[:i], _replace_value(obj[i], path[1:], value), *obj[i + 1:]]


# --------------------------------------------------------------------------- manifest


@pytest.fixture(scope="module")
def manifest_ds(tmp_path_factory, generated) -> Path:
    d = tmp_path_factory.mktemp("fz") / "ds"
    shutil.copytree(generated, d)
    return d


def test_fuzz_manifest(manifest_ds, generated):
    from ccnord_usd.dataset_files import check_stages_match_manifest, foreign_files
    from ccnord_usd.manifest import load_manifest
    from ccnord_usd.render.pipeline import discover_stages

    original = (generated / "manifest.json").read_bytes()
    parsed = json.loads(original)
    stages = discover_stages(manifest_ds)
    before = _listing(manifest_ds)

    @_settings(60)
    @given(st.one_of(mutated_bytes(original),
                     st.tuples(st.lists(st.integers(0, 50), max_size=4), json_values).map(
                         lambda pv: json.dumps(_replace_value(parsed, pv[0], pv[1])).encode())))
    def check(data):
        (manifest_ds / "manifest.json").write_bytes(data)
        before_m = _listing(manifest_ds)
        try:
            m = load_manifest(manifest_ds)
            check_stages_match_manifest(manifest_ds, stages)
            foreign_files(manifest_ds, m)
        except InputError as exc:
            _one_line(exc)
        assert _listing(manifest_ds) == before_m

    try:
        check()
    finally:
        (manifest_ds / "manifest.json").write_bytes(original)
    assert _listing(manifest_ds) == before


# --------------------------------------------------------------------------- recipe


def test_fuzz_recipe():
    from ccnord_usd.spec import load_recipe, spec_from_recipe

    base = load_recipe()

    @_settings(200)
    @given(st.lists(st.integers(0, 50), max_size=3), json_values, st.booleans())
    def check(path, value, drop):
        r = _replace_value(base, path, value)
        if drop and isinstance(r, dict) and r:
            r = {k: v for k, v in r.items() if k != sorted(r)[path[0] % len(r) if path else 0]}
        try:
            spec_from_recipe(1, 1, r)
        except ValueError as exc:  # the CLI turns it into InputError (exit 2) naming the recipe
            _one_line(exc)

    check()


# --------------------------------------------------------------------------- illuminant CSVs


@pytest.mark.parametrize("name", ["rgb", "cube+", "intel-tau"])
def test_fuzz_illuminant_csv(tmp_path, name):
    from ccnord_usd.illuminants.loaders import read_source

    good = "r,g,b\n" + "".join(f"{0.2 + i / 100},{0.4},{0.3 - i / 200}\n" for i in range(20))
    path = tmp_path / "ill.csv"

    @_settings(60)
    @given(st.one_of(st.text(max_size=300), mutated_bytes(good.encode()).map(lambda b: b.decode("latin-1"))))
    def check(text):
        path.write_text(text, encoding="latin-1" if any(ord(c) > 255 for c in text) is False else "utf-8",
                        errors="surrogateescape")
        before = _listing(tmp_path)
        try:
            read_source(name, path)
        except InputError as exc:
            _one_line(exc)
        assert _listing(tmp_path) == before

    check()


# --------------------------------------------------------------------------- ground truth


def test_fuzz_ground_truth_csv(ren_copy, rendered):
    from ccnord_usd.reader import read_entries

    gt = ren_copy / "renders" / "vtk" / "ground_truth.csv"
    original = (rendered / "renders" / "vtk" / "ground_truth.csv").read_bytes()

    @_settings(120)
    @given(mutated_bytes(original))
    def check(data):
        gt.write_bytes(data)
        before = _listing(ren_copy)
        try:
            read_entries(ren_copy, "vtk")
        except InputError as exc:
            _one_line(exc)
        assert _listing(ren_copy) == before

    check()


# --------------------------------------------------------------------------- EXR headers


def test_fuzz_exr_header(tmp_path, rendered):
    """Bytes of the header (the first 600 bytes) changed: read_exr raises InputError or reads pixels."""
    import subprocess
    import sys

    original = (rendered / "renders" / "vtk" / "scene_00000" / "canonical.exr").read_bytes()
    cases = tmp_path / "cases"
    cases.mkdir()
    head = original[:600]

    @_settings(80)
    @given(mutated_bytes(head))
    def collect(h):
        (cases / f"c{len(list(cases.iterdir())):04d}.exr").write_bytes(h + original[600:] if len(h) == 600 else h)

    collect()
    # In a child process: a crash of the OpenEXR library would show as a signal, not kill pytest.
    script = (
        "import sys, pathlib\n"
        "from ccnord_usd.exr import read_exr\nfrom ccnord_usd.errors import InputError\n"
        "bad = []\n"
        "for p in sorted(pathlib.Path(sys.argv[1]).iterdir()):\n"
        "    try:\n        read_exr(p)\n"
        "    except InputError as e:\n"
        "        if '\\n' in str(e) or not str(e): bad.append((p.name, repr(str(e))))\n"
        "    except Exception as e:\n        bad.append((p.name, type(e).__name__ + ': ' + str(e)[:80]))\n"
        "print(repr(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", script, str(cases)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, (r.returncode, r.stderr[-500:])
    assert r.stdout.strip() == "[]", r.stdout


# --------------------------------------------------------------------------- stage files


def test_fuzz_stage_file(gen_copy, generated):
    from ccnord_usd.render.jobs import open_stage_for_reading, read_variant_specs, stage_variant_names
    from ccnord_usd.stage_deps import checked_stage_sha256

    stage = gen_copy / "stages" / "scene_00000.usda"
    original = (generated / "stages" / "scene_00000.usda").read_bytes()

    @_settings(40)
    @given(mutated_bytes(original))
    def check(data):
        stage.write_bytes(data)
        before = _listing(gen_copy)
        try:
            checked_stage_sha256(stage)
            s = open_stage_for_reading(stage)
            names = stage_variant_names(s, str(stage))
            read_variant_specs(s, tuple(names[:3]), str(stage))
        except InputError as exc:
            _one_line(exc)
        assert _listing(gen_copy) == before

    check()
