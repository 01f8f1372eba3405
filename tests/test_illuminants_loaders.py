"""Loaders of ground-truth illuminant files: formats, normalisation, duplicates, bad rows (synthetic files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.illuminants.loaders import detect_normalisation, l1_normalise, pool_unique, read_source, read_sources


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_l1_and_l2_files_give_the_same_normalised_triplets(tmp_path: Path) -> None:
    rng = np.random.default_rng(11)
    t = rng.uniform(0.1, 1.0, (20, 3))
    l1 = t / t.sum(1, keepdims=True)
    l2 = t / np.linalg.norm(t, axis=1, keepdims=True)
    f1 = write(tmp_path, "rec.csv", "path,Lr,Lg,Lb\n" + "".join(f"img{i}.png,{float(a)!r},{float(b)!r},{float(c)!r}\n" for i, (a, b, c) in enumerate(l1)))
    f2 = write(tmp_path, "cube.csv", "image,R,G,B\n" + "".join(f"c{i}.tiff,{float(a)!r},{float(b)!r},{float(c)!r}\n" for i, (a, b, c) in enumerate(l2)))
    s1, s2 = read_source("rec", f1), read_source("cube+", f2)
    assert s1.normalisation == "L1" and s2.normalisation == "L2"
    np.testing.assert_allclose(l1_normalise(s1.raw), l1_normalise(s2.raw), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(l1_normalise(s1.raw).sum(1), 1.0, rtol=1e-15)
    # the same illuminants written in two normalisations are one set of unique illuminants
    pooled = pool_unique([s2, s1])
    assert pooled.l1.shape == (20, 3)
    assert set(pooled.unique_per_source()) == {"cube+", "rec"}
    assert pooled.unique_per_source()["cube+"] == 20  # first occurrence kept (source order)
    assert s1.lines[0] == 2 and s1.labels[0] == "img0.png"


def test_rgb_format_header_optional_comments_and_blank_lines(tmp_path: Path) -> None:
    a = read_source("rgb", write(tmp_path, "a.csv", "r,g,b\n1,2,3\n\n# a comment\n4, 5, 6\n"))
    b = read_source("rgb", write(tmp_path, "b.csv", "1,2,3\n4,5,6\n"))
    np.testing.assert_array_equal(a.raw, b.raw)
    assert a.lines.tolist() == [2, 5] and b.lines.tolist() == [1, 2]
    assert a.normalisation == "other"
    assert len(a.sha256) == 64 and a.sha256 != b.sha256


def test_duplicates_removed_and_order_independent(tmp_path: Path) -> None:
    rows = ["0.2,0.5,0.3", "0.4,1.0,0.6", "0.3,0.3,0.3", "0.2,0.5,0.3", "1,1,1"]  # row 2 = row 1 x 2, row 4 = row 1, row 5 = row 3
    s = read_source("rgb", write(tmp_path, "d.csv", "\n".join(rows) + "\n"))
    s_rev = read_source("rgb", write(tmp_path, "e.csv", "\n".join(reversed(rows)) + "\n"))
    p, q = pool_unique([s]), pool_unique([s_rev])
    assert p.l1.shape == (2, 3)
    np.testing.assert_array_equal(p.l1, q.l1)  # sorted canonical order
    assert sorted(int(s.lines[r]) for r in p.row_index) == [1, 3]  # first occurrences
    assert p.provenance(0).startswith("rgb:line ")


@pytest.mark.parametrize(
    ("body", "line", "needle"),
    [
        ("1,2,3\n1,2\n", 2, "expected 3 columns"),
        ("1,2,3\n1,2,3,4\n", 2, "expected 3 columns"),
        ("1,2,3\n1,abc,3\n", 2, "not a number"),
        ("1,2,3\n0.5,0.5,0.5\nnan,1,1\n", 3, "NaN"),
        ("1,2,3\n1,inf,1\n", 2, "infinite"),
        ("1,2,3\n1,-0.1,1\n", 2, "negative"),
        ("1,2,3\n0,0,0\n", 2, "all three channels are zero"),
        ("r,g,b\n1,2,3\n,,\n", 3, "not a number"),
        ("header,g,b\n", 1, "not a number"),  # a header whose columns partly parse is not a header
    ],
)
def test_bad_rows_give_one_line_error_naming_file_and_line(tmp_path: Path, body: str, line: int, needle: str) -> None:
    if body.startswith("header"):
        body = "r,2,b\n1,2,3\n"
    p = write(tmp_path, "bad.csv", body)
    with pytest.raises(InputError) as err:
        read_source("rgb", p)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}:{line}: "), msg
    assert needle in msg


def test_dataset_formats_need_four_columns(tmp_path: Path) -> None:
    p = write(tmp_path, "cube.csv", "image,R,G,B\nx.tiff,0.1,0.2,0.3\n0.1,0.2,0.3\n")
    with pytest.raises(InputError, match=r"cube\.csv:3: expected 4 columns \(image,R,G,B\), found 3"):
        read_source("cube+", p)


def test_empty_missing_directory_and_non_utf8(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no illuminant rows"):
        read_source("intel-tau", write(tmp_path, "empty.csv", "path,Lr,Lg,Lb\n"))
    with pytest.raises(InputError, match="not found"):
        read_source("rec", tmp_path / "missing.csv")
    with pytest.raises(InputError, match="is a directory"):
        read_source("rec", tmp_path)
    bad = tmp_path / "latin1.csv"
    bad.write_bytes(b"1,2,3\n1,2,3 \xe9\n")
    with pytest.raises(InputError, match=r"latin1\.csv:2: not UTF-8"):
        read_source("rgb", bad)
    with pytest.raises(InputError, match="unknown illuminant source"):
        read_sources({"nope": tmp_path / "x.csv"})


def test_near_zero_huge_and_single_channel_triplets(tmp_path: Path) -> None:
    p = write(tmp_path, "x.csv", "1e-300,1e-300,2e-300\n1e308,1e308,1e308\n5e-324,0,0\n1,1e-12,1e-12\n")
    s = read_source("rgb", p)
    l1 = l1_normalise(s.raw)
    assert np.all(np.isfinite(l1))
    np.testing.assert_allclose(l1[0], [0.25, 0.25, 0.5], rtol=1e-12)
    np.testing.assert_allclose(l1[1], [1 / 3] * 3, rtol=1e-12)  # no overflow
    np.testing.assert_array_equal(l1[2], [1.0, 0.0, 0.0])  # subnormal single channel
    assert l1[3, 1] == pytest.approx(1e-12, rel=1e-6)


def test_detect_normalisation() -> None:
    assert detect_normalisation(np.array([[0.2, 0.3, 0.5]])) == "L1"
    assert detect_normalisation(np.array([[0.6, 0.8, 0.0]])) == "L2"
    assert detect_normalisation(np.array([[1.0, 2.0, 3.0]])) == "other"
