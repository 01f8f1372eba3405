"""Light values are checked by the product that reaches the pixels; output is finite and non-negative."""

from __future__ import annotations

import re
import textwrap

import pytest

from tests.faults.conftest import cli, error_lines


def _set(stage, attr, value):
    text = stage.read_text()
    new, n = re.subn(rf"(float inputs:{attr} = )[-0-9.e+]+", rf"\g<1>{value}", text)
    assert n >= 1
    stage.write_text(new)


@pytest.mark.parametrize("attr,value,words", [("exposure", "200", "overflow"), ("intensity", "-6", "negative")])
def test_bad_light_product_is_rejected_before_rendering(gen_copy, tmp_path, capsys, attr, value, words):
    stage = gen_copy / "stages" / "scene_00000.usda"
    _set(stage, attr, value)
    rc, _, err = cli(capsys, "render-stage", stage, "-o", tmp_path / "x.exr")
    assert rc == 2 and not (tmp_path / "x.exr").exists()
    line = error_lines(err)[-1]
    assert words in line and "scene_00000.usda" in line and "Light" in line
    # the dataset render refuses too (the manifest check would also flag the changed stage in verify)
    rc, _, err = cli(capsys, "render", gen_copy, "--workers", "1")
    assert rc == 2 and words in error_lines(err)[-1]
    assert not list(gen_copy.rglob("*.exr"))


BACKEND = textwrap.dedent('''
    import numpy as np

    class NanBackend:
        name = "nanbackend"

        def versions(self):
            return {"nanbackend": "1"}

        def render(self, stage_path, variant, options):
            img = np.full((4, 5, 3), 0.5, np.float32)
            img[1, 2, 0] = np.nan
            img[2, 2, 1] = -1.0
            return img

        def close(self):
            pass
''')


def test_backend_output_must_be_finite_and_non_negative(gen_copy, tmp_path, capsys, monkeypatch):
    (tmp_path / "fault_backend.py").write_text(BACKEND)
    monkeypatch.syspath_prepend(str(tmp_path))
    rc, _, err = cli(capsys, "render", gen_copy, "--workers", "1", "--backend", "fault_backend:NanBackend")
    assert rc == 2
    line = error_lines(err)[-1]
    assert "1 NaN/inf and 1 negative" in line and "nothing written" in line
    assert not list(gen_copy.rglob("*.exr"))
