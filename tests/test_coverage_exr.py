"""ccnord_usd/exr.py with real OpenEXR files: round trips of unusual values, channel layouts, bad files."""

from __future__ import annotations

import numpy as np
import pytest

from ccnord_usd.errors import InputError
from ccnord_usd.exr import REC709_CHROMATICITIES, read_exr, write_exr


@pytest.mark.parametrize("compression", ["zip", "zstd"])
def test_round_trip_keeps_every_float32_value_and_the_header(tmp_path, compression):
    img = np.array([[[0.0, -1.5, np.inf], [np.nan, 3e38, 1e-45]], [[-0.0, 1.0, 65504.0], [0.18, -np.inf, 2.0**-24]]],
                   dtype=np.float32)
    path = tmp_path / "sub" / "x.exr"  # the folder is created
    write_exr(path, img.astype(np.float64), {"ccnord:scene": "scene_00001", "ccnord:n": 7}, compression=compression)
    back, header = read_exr(path)
    assert back.dtype == np.float32 and back.shape == (2, 2, 3)
    assert back.tobytes() == img.tobytes()  # bit for bit: NaN, infinities, -0, denormals, huge values
    assert header["ccnord:scene"] == "scene_00001" and header["ccnord:n"] == "7"  # values are strings
    assert tuple(header["chromaticities"]) == pytest.approx(REC709_CHROMATICITIES)
    assert not list(path.parent.glob(".tmp-*"))


def test_equal_pixels_give_equal_bytes(tmp_path):
    img = np.random.default_rng(5).random((7, 9, 3), dtype=np.float32)
    write_exr(tmp_path / "a.exr", img, {"k": "v"})
    write_exr(tmp_path / "b.exr", img.copy(), {"k": "v"})
    assert (tmp_path / "a.exr").read_bytes() == (tmp_path / "b.exr").read_bytes()


def test_wrong_shapes_are_refused_naming_the_file(tmp_path):
    for shape in ((4, 4), (4, 4, 4), (4, 4, 3, 1)):
        with pytest.raises(ValueError) as info:
            write_exr(tmp_path / "bad.exr", np.zeros(shape, np.float32))
        assert str(info.value).startswith(f"{tmp_path / 'bad.exr'}: expected an (H, W, 3) image") and str(shape) in str(info.value)
    assert not list(tmp_path.iterdir())  # nothing written, no temporary left


def test_separate_channels_of_mixed_types_are_read_as_rgb(tmp_path):
    import OpenEXR

    r = np.full((3, 2), 0.5, np.float16)
    g = np.arange(6, dtype=np.float32).reshape(3, 2)
    b = np.full((3, 2), -2.0, np.float32)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"R": r, "G": g, "B": b}) as f:
        f.write(str(tmp_path / "mixed.exr"))
    rgb, _ = read_exr(tmp_path / "mixed.exr")
    assert rgb.dtype == np.float32 and rgb.shape == (3, 2, 3)
    np.testing.assert_array_equal(rgb[..., 0], 0.5)
    np.testing.assert_array_equal(rgb[..., 1], g)
    np.testing.assert_array_equal(rgb[..., 2], -2.0)


def test_bad_files_are_one_line_input_errors(tmp_path):
    import OpenEXR

    with pytest.raises(InputError, match="no such image"):
        read_exr(tmp_path / "none.exr")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Y": np.zeros((2, 2), np.float32)}) as f:
        f.write(str(tmp_path / "grey.exr"))
    with pytest.raises(InputError) as info:
        read_exr(tmp_path / "grey.exr")
    assert f"{tmp_path / 'grey.exr'}: OpenEXR file has no R, G, B channels (has ['Y'])" == str(info.value)
    (tmp_path / "text.exr").write_text("hello")
    with pytest.raises(InputError) as info:
        read_exr(tmp_path / "text.exr")
    assert str(info.value).startswith(f"{tmp_path / 'text.exr'}: not a readable OpenEXR file")
    (tmp_path / "folder.exr").mkdir()
    with pytest.raises(InputError, match="no such image"):
        read_exr(tmp_path / "folder.exr")
