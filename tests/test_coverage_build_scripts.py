"""The committed data files are what their build scripts make (palette, reflectance spectra), byte for byte.

The scripts' own ``--check`` modes run in-process (colour-science's measured data, no network).
"""

from __future__ import annotations

import json

import pytest

from ccnord_usd.scene import build_palette

pytestmark = pytest.mark.filterwarnings("ignore::colour.utilities.ColourRuntimeWarning")


def test_the_palette_is_reproduced_and_a_changed_copy_is_not(tmp_path, capsys):
    assert build_palette.main(["--check"]) == 0
    assert "reproduced" in capsys.readouterr().out
    out = tmp_path / "palette.json"
    assert build_palette.main(["--out", str(out)]) == 0
    assert out.read_bytes() == build_palette.PALETTE_PATH.read_bytes()
    record = json.loads(out.read_text())
    assert f"{len(record['entries'])} entries" in capsys.readouterr().out
    record["entries"][0]["rgb"][0] += 1e-6
    out.write_text(json.dumps(record, indent=1))
    assert build_palette.main(["--out", str(out), "--check"]) == 1
    assert "differs from the rebuild" in capsys.readouterr().err
    assert build_palette.main(["--out", str(tmp_path / "none.json"), "--check"]) == 1


def test_the_reflectance_spectra_are_reproduced(capsys):
    from ccnord_usd.spectral import build_spectra

    assert build_spectra.main(["--check"]) == 0
    assert "reproduced" in capsys.readouterr().out
