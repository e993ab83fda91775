"""Image writing through OpenImageIO: round trips per format and dtype, atomic writes, clear errors."""

import os

import numpy as np
import OpenImageIO as oiio
import pytest

from warpcam.io.images import write_image


def _read(path):
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        spec = inp.spec()
        return inp.read_image(spec.format), spec
    finally:
        inp.close()


def _ramp(shape, dtype):
    a = np.arange(np.prod(shape), dtype=np.float64).reshape(shape)
    if np.dtype(dtype).kind == "u":
        return (a * 997 % (np.iinfo(dtype).max + 1)).astype(dtype)
    return (a * 0.37 - 5.5).astype(dtype)  # negative and fractional values survive


@pytest.mark.parametrize("ext, dtype, oiio_type", [
    (".png", np.uint8, "uint8"), (".png", np.uint16, "uint16"),
    (".tif", np.uint8, "uint8"), (".tiff", np.uint16, "uint16"), (".tif", np.float32, "float"),
    (".exr", np.float32, "float"), (".exr", np.float16, "half"),
])
@pytest.mark.parametrize("channels", [None, 1, 3])
def test_round_trip(tmp_path, ext, dtype, oiio_type, channels):
    shape = (5, 7) if channels is None else (5, 7, channels)
    a = _ramp(shape, dtype)
    p = write_image(tmp_path / f"img{ext}", a)
    assert p == tmp_path / f"img{ext}"
    back, spec = _read(p)
    assert (spec.width, spec.height, spec.nchannels) == (7, 5, channels or 1)
    assert str(spec.format) == oiio_type
    np.testing.assert_array_equal(back.reshape(shape), a)
    assert os.listdir(tmp_path) == [p.name]  # no temporary file left


def test_electron_image_to_exr_keeps_values(tmp_path):
    e = np.random.default_rng(0).gamma(2.0, 300.0, (64, 48)).astype(np.float32)
    e[0, 0] = 1.5e6  # a saturated star's core: EXR float keeps it
    back, _ = _read(write_image(tmp_path / "stars.exr", e, attributes={"ImageDescription": "electrons"}))
    np.testing.assert_array_equal(back[..., 0], e)


def test_overwrite_is_atomic_and_keeps_old_file_on_error(tmp_path):
    p = tmp_path / "a.png"
    write_image(p, np.zeros((4, 4), np.uint8))
    write_image(p, np.full((4, 4), 9, np.uint8))
    assert _read(p)[0].max() == 9
    with pytest.raises(ValueError, match="PNG stores uint8, uint16, got float32"):
        write_image(p, np.ones((4, 4), np.float32))
    assert _read(p)[0].max() == 9 and os.listdir(tmp_path) == ["a.png"]
    assert oct(os.stat(p).st_mode & 0o777) != oct(0o600)  # not mkstemp's private mode


@pytest.mark.parametrize("name, array, message", [
    ("x.jpg", np.zeros((2, 2), np.uint8), r"unsupported image extension '\.jpg'; use one of \.exr, \.png"),
    ("x", np.zeros((2, 2), np.uint8), "unsupported image extension ''"),
    ("x.png", np.zeros((2, 2), np.float32), r"quantise first, or write \.tif / \.exr"),
    ("x.exr", np.zeros((2, 2), np.float64), r"OpenEXR stores float16, float32, got float64 \(convert"),
    ("x.exr", np.zeros((2, 2), np.uint16), "OpenEXR stores float16, float32, got uint16"),
    ("x.tif", np.zeros((2, 2), np.float16), "TIFF stores uint8, uint16, float32, got float16"),
    ("x.tif", np.zeros((2, 2), bool), "TIFF stores uint8, uint16, float32, got bool"),
    ("x.png", np.zeros((2, 2, 5), np.uint8), r"shape \(H, W\) or \(H, W, C\) with C in 1..4, got \(2, 2, 5\)"),
    ("x.png", np.zeros(4, np.uint8), r"got \(4,\)"),
    ("x.png", np.zeros((0, 3), np.uint8), r"got \(0, 3\)"),
])
def test_bad_requests_write_nothing(tmp_path, name, array, message):
    with pytest.raises(ValueError, match=message):
        write_image(tmp_path / name, array)
    assert os.listdir(tmp_path) == []


def test_missing_directory_and_bad_attributes(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_image(tmp_path / "no" / "x.png", np.zeros((2, 2), np.uint8))
    with pytest.raises(ValueError, match="attributes must map str"):
        write_image(tmp_path / "x.png", np.zeros((2, 2), np.uint8), attributes={"a": [1]})
    assert os.listdir(tmp_path) == []


def test_a_name_that_is_not_utf8_is_refused_before_writing(tmp_path):
    """A file name with bytes that are not UTF-8 (os.fsdecode's surrogates): OpenImageIO cannot open it, so it
    is refused with the name, and nothing is written."""
    name = os.fsdecode(b"s\xff.png")
    with pytest.raises(ValueError, match="not valid UTF-8"):
        write_image(tmp_path / name, np.zeros((4, 4), np.uint8))
    assert list(tmp_path.iterdir()) == []
    write_image(tmp_path / "süd.png", np.zeros((4, 4), np.uint8))  # UTF-8 beyond ASCII is fine
    assert oiio.ImageInput.open(str(tmp_path / "süd.png")).spec().width == 4
