"""The shipped off-CTC lights: what compute_offctc_lights gives, to the BLAS kernel's last digits."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ccnord_usd.illuminants import offctc


def _numbers(light: offctc.OffCtcLight) -> np.ndarray:
    ill = light.illuminant
    vals = [*ill.rgb, *ill.xy, *ill.uv, ill.cct, ill.duv, *light.nominal_uv, *light.nominal_xy, *light.nominal_rgb]
    return np.array(vals, dtype=np.float64)


def test_shipped_lights_are_the_computed_ones_to_the_kernels_rounding() -> None:
    shipped, computed = offctc.shipped_offctc_lights(), offctc.compute_offctc_lights()
    assert [s.label for s in shipped] == [d[0] for d in offctc.OFFCTC_DEFINITIONS]
    for s, c in zip(shipped, computed):
        assert (s.gamut_mapped, s.illuminant.name, s.illuminant.source) == (c.gamut_mapped, c.illuminant.name, c.illuminant.source)
        np.testing.assert_allclose(_numbers(s), _numbers(c), rtol=1e-7, atol=1e-9)


def test_make_offctc_lights_uses_the_table_only_for_the_project_definitions() -> None:
    assert offctc.make_offctc_lights() is offctc.shipped_offctc_lights()
    other = tuple((label, cct + 10.0, duv) for label, cct, duv in offctc.OFFCTC_DEFINITIONS)
    lights = offctc.make_offctc_lights(other)
    assert lights[1].nominal_cct == 100010.0


def test_the_file_is_its_own_document(tmp_path) -> None:
    text = offctc.OFFCTC_LIGHTS_PATH.read_text(encoding="utf-8")
    assert offctc.offctc_lights_document(offctc.shipped_offctc_lights()) == text
    doc = json.loads(text)
    doc["definitions"][0][1] = 999.0
    bad = tmp_path / "lights.json"
    bad.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(ValueError, match="definitions"):
        offctc.shipped_offctc_lights.__wrapped__(bad)
    bad.write_text(json.dumps({**doc, "offctc_version": 99}), encoding="utf-8")
    with pytest.raises(ValueError, match="version"):
        offctc.shipped_offctc_lights.__wrapped__(bad)


def test_signed_zero_survives_the_file() -> None:
    lights = offctc.shipped_offctc_lights()
    assert all(dataclasses.is_dataclass(x) for x in lights)
    duvs = [x.illuminant.duv for x in lights]
    assert any(d == 0.0 for d in duvs)  # locus-end: -0.0 with the SkylakeX kernel, kept as written
    assert str(json.loads(offctc.OFFCTC_LIGHTS_PATH.read_text())["lights"][1]["illuminant"]["duv"]) == str(duvs[1])
