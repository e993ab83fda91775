"""The NumPy OpenEXR reader (for Blender's own Python) against OpenImageIO on the same files.

OpenImageIO writes scanline EXRs — one or several parts, half and float channels, NONE / ZIPS / ZIP
compression — and both readers must give the same values bit for bit. Damaged files (truncated, random bytes,
a lying header) must raise ValueError naming the file, never return garbage. The PNG writer is checked by
reading its files back with OpenImageIO.
"""

import numpy as np
import OpenImageIO as oiio
import pytest
from hypothesis import given
from hypothesis import strategies as st

from warpcam.io.exr import read_render_passes
from warpcam.io.openexr import read_exr_channels
from warpcam.io.png import png_bytes, write_png


def write_exr(path, parts):
    """``parts``: [(pixels (H, W, C) float32, channel names, oiio type name, compression)]; one file."""
    specs = []
    for pixels, names, fmt, comp in parts:
        H, W, C = pixels.shape
        spec = oiio.ImageSpec(W, H, C, fmt)
        spec.channelnames = tuple(names)
        spec.attribute("compression", comp)
        specs.append(spec)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), specs), oiio.geterror()
    for k, (pixels, *_rest) in enumerate(parts):
        if k:
            assert out.open(str(path), specs[k], "AppendSubimage"), out.geterror()
        assert out.write_image(np.ascontiguousarray(pixels)), out.geterror()
    out.close()


def read_oiio(path):
    inp = oiio.ImageInput.open(str(path))
    parts, sub = [], 0
    while inp.seek_subimage(sub, 0):
        spec = inp.spec()
        pixels = inp.read_image(sub, 0, 0, spec.nchannels, "float")
        parts.append({n: pixels[:, :, c] for c, n in enumerate(spec.channelnames)})
        sub += 1
    inp.close()
    return parts


names = st.lists(st.text(alphabet="ABCXYZxyz.", min_size=1, max_size=6).filter(lambda s: s.strip(".") == s),
                 min_size=1, max_size=5, unique=True)
part = st.tuples(st.integers(1, 40), st.integers(1, 40), names, st.sampled_from(["half", "float"]),
                 st.sampled_from(["none", "zip", "zips"]))


@given(parts=st.lists(part, min_size=1, max_size=3), seed=st.integers(0, 2**31 - 1))
def test_same_values_as_openimageio(tmp_path_factory, parts, seed):
    rng = np.random.default_rng(seed)
    path = tmp_path_factory.mktemp("exr") / "x.exr"
    H0, W0 = parts[0][:2]                       # OIIO's multi-part writer wants one size for every part
    spec = [(rng.normal(0, 100, (H0, W0, len(n))).astype(np.float32), n, fmt, comp) for _, _, n, fmt, comp in parts]
    write_exr(path, spec)
    ours, ref = read_exr_channels(path), read_oiio(path)
    assert len(ours) == len(ref) == len(parts)
    for (header, channels), expected, (_, _, n, _, comp) in zip(ours, ref, parts, strict=True):
        assert sorted(channels) == sorted(expected) == sorted(n)
        assert header["compression"] == comp.upper()
        for name in n:
            assert np.array_equal(channels[name].astype(np.float32), expected[name], equal_nan=True), name


def test_blender_channel_layout_through_both_readers(tmp_path):
    """A Blender-style multilayer file (one part per pass, as Blender 5 writes) → the same RenderPasses."""
    rng = np.random.default_rng(3)
    pos = rng.normal(0, 10, (12, 17, 3)).astype(np.float32)
    depth = rng.uniform(1, 50, (12, 17, 1)).astype(np.float32)
    depth[0, 0] = 1e10
    write_exr(tmp_path / "r.exr", [(pos, ["ViewLayer.Position.X", "ViewLayer.Position.Y", "ViewLayer.Position.Z"],
                                    "float", "zip"), (depth, ["ViewLayer.Depth.Z"], "float", "zip")])
    a = read_render_passes(tmp_path / "r.exr", reader="numpy")
    b = read_render_passes(tmp_path / "r.exr", reader="oiio")
    np.testing.assert_array_equal(a.position, pos)
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.depth, b.depth)
    assert a.layer == b.layer == "ViewLayer" and not a.geometry_mask[0, 0]


def test_damaged_files_raise_value_error(tmp_path):
    rng = np.random.default_rng(5)
    good = tmp_path / "good.exr"          # smooth values: ZIP shrinks every chunk, so its zlib stream is there
    smooth = np.broadcast_to(np.linspace(0, 1, 9, dtype=np.float32)[None, :, None], (20, 9, 2))
    write_exr(good, [(smooth, ["A", "B"], "float", "zip")])
    data = good.read_bytes()
    bad = tmp_path / "bad.exr"
    cases = [data[:n] for n in (0, 3, 8, 40, len(data) // 2, len(data) - 1)]
    cases += [b"\x76\x2f\x31\x01" + bytes(rng.integers(0, 256, 200, dtype=np.uint8)) for _ in range(20)]
    flipped = bytearray(data)
    flipped[len(data) - 30:len(data) - 20] = b"\xff" * 10          # corrupt the zlib stream of the last chunk
    cases.append(bytes(flipped))
    for blob in cases:
        bad.write_bytes(blob)
        with pytest.raises(ValueError, match=r"bad\.exr"):
            read_exr_channels(bad)
    with pytest.raises(FileNotFoundError):
        read_exr_channels(tmp_path / "missing.exr")


def test_refuses_codecs_it_does_not_read(tmp_path):
    write_exr(tmp_path / "piz.exr", [(np.ones((4, 4, 1), np.float32), ["Z"], "float", "piz")])
    with pytest.raises(ValueError, match="compression PIZ is not read here"):
        read_exr_channels(tmp_path / "piz.exr")


@given(shape=st.sampled_from([(1, 1), (7, 3), (2, 9, 1), (5, 4, 3), (3, 6, 4)]), seed=st.integers(0, 1000))
def test_png_reads_back_with_openimageio(tmp_path_factory, shape, seed):
    a = np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)
    path = write_png(tmp_path_factory.mktemp("png") / "x.png", a)
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), cfg)
    back = inp.read_image("uint8")
    inp.close()
    np.testing.assert_array_equal(back.reshape(a.shape), a)


@pytest.mark.parametrize("bad", [np.zeros((4, 4), np.float32), np.zeros((0, 3), np.uint8),
                                 np.zeros((2, 2, 2), np.uint8), np.zeros(5, np.uint8)])
def test_png_refuses_what_it_cannot_write(bad):
    with pytest.raises(ValueError, match="image must"):
        png_bytes(bad)
