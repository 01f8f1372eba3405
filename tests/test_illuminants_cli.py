"""``ccnord illuminants``: text, --json, --plot, --illuminant-source, bad input (exit 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ccnord_usd.cli import main


def test_text_output(capsys) -> None:
    assert main(["illuminants"]) == 0
    out = capsys.readouterr().out
    assert "built-in model" in out
    assert all(f"cluster_{i:02d}" in out for i in range(18)) and all(f"offctc_{i:02d}" in out for i in range(7))


def test_json_output(capsys) -> None:
    assert main(["illuminants", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["space"] == "rg"
    assert [c["name"] for c in data["clusters"]] == [f"cluster_{i:02d}" for i in range(18)]
    for c in data["clusters"]:
        assert len(c["centroid"]) == 3 and max(c["centroid"]) == 1.0 and c["members"] >= 1
    assert [o["name"] for o in data["offctc"]] == [f"offctc_{i:02d}" for i in range(7)]
    for o in data["offctc"]:
        assert len(o["rgb"]) == 3 and len(o["uv"]) == 2 and o["cct"] > 1000 and isinstance(o["duv"], float)
    assert data["catalogue"]["kind"] == "builtin"


def test_json_with_source_file_and_plot(tmp_path: Path, capsys) -> None:
    rng = np.random.default_rng(0)
    rg = rng.uniform([0.2, 0.3], [0.45, 0.45], (120, 2))
    rows = np.concatenate([rg, 1 - rg.sum(1, keepdims=True)], axis=1)
    src = tmp_path / "ill.csv"
    src.write_text("".join(f"{float(a)!r},{float(b)!r},{float(c)!r}\n" for a, b, c in rows))
    png = tmp_path / "plot.png"
    assert main(["illuminants", "--json", "--illuminant-source", f"rgb={src}", "--plot", str(png)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["source"] == "files" and sum(c["members"] for c in data["clusters"]) == 120
    assert data["catalogue"]["files"][0]["path"] == str(src)
    with Image.open(png) as im:
        assert im.format == "PNG" and im.size[0] > 800
        px = np.asarray(im.convert("RGB"))
    assert px.std() > 10  # not blank
    assert not list(tmp_path.glob(".tmp-*"))


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--illuminant-source", "gehler=x.csv"], "unknown source 'gehler'"),
        (["--illuminant-source", "rec"], "expected NAME=PATH"),
        (["--illuminant-source", "rec=/no/such/file.csv"], "/no/such/file.csv: illuminant file not found"),
    ],
)
def test_bad_input_exit_2_one_line(args, needle, capsys) -> None:
    assert main(["illuminants", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and err.startswith("ccnord illuminants: error: ")


def test_malformed_file_exit_2_names_file_and_line(tmp_path: Path, capsys) -> None:
    p = tmp_path / "intel.csv"
    p.write_text("path,Lr,Lg,Lb\na.tiff,0.3,0.4,0.3\nb.tiff,0.3,nan,0.3\n")
    assert main(["illuminants", "--illuminant-source", f"intel-tau={p}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{p}:3: column 3 is NaN" in err


def test_unwritable_plot_path_exit_2(tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    assert main(["illuminants", "--plot", str(blocker / "x.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot write the plot" in err
