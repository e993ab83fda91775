"""``warpcam.io.archives`` (tagged .npz) and ``warpcam.io.points.memmap_npy`` against NumPy's own files."""

import numpy as np
import pytest

from warpcam.io.archives import read_archive, write_archive
from warpcam.io.points import memmap_npy


def test_archive_round_trip_and_refusals(tmp_path):
    arrays = {"a": np.arange(6.0).reshape(2, 3), "n": np.array(7), "s": np.array(["x", "yz"])}
    path = write_archive(tmp_path / "x.npz", "test/1", arrays)
    back = read_archive(path, "test/1", ["a", "n", "s"], what="test archive")
    for k, v in arrays.items():
        np.testing.assert_array_equal(back[k], v)
    with pytest.raises(ValueError, match=r"not a test archive \(format 'test/1', expected 'other/1'\)"):
        read_archive(path, "other/1", ["a"], what="test archive")
    with pytest.raises(ValueError, match=r"test archive lacks \['b'\]"):
        read_archive(path, "test/1", ["a", "b"], what="test archive")
    np.save(tmp_path / "one.npy", np.zeros(3))
    with pytest.raises(ValueError, match=r"a single array, not an \.npz archive"):
        read_archive(tmp_path / "one.npy", "test/1", ["a"])
    (tmp_path / "cut.npz").write_bytes(path.read_bytes()[:40])
    with pytest.raises(ValueError, match="cannot read"):
        read_archive(tmp_path / "cut.npz", "test/1", ["a"])
    with pytest.raises(ValueError, match="'format' is the archive's tag"):
        write_archive(tmp_path / "y.npz", "t", {"format": np.zeros(1)})


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.int32])
def test_memmap_npy_maps_what_np_save_wrote(tmp_path, dtype):
    a = np.random.default_rng(0).normal(size=(50, 4)).astype(dtype)
    np.save(tmp_path / "p.npy", a)
    m = memmap_npy(tmp_path / "p.npy")
    assert isinstance(m, np.memmap) and not m.flags.writeable
    np.testing.assert_array_equal(m, a)


def test_memmap_npy_refuses_wrong_shapes_and_kinds(tmp_path):
    np.save(tmp_path / "two.npy", np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"must have shape \(N, 3\) or \(N, 4\), got \(4, 2\)"):
        memmap_npy(tmp_path / "two.npy")
    np.save(tmp_path / "c.npy", np.zeros((4, 3), np.complex64))
    with pytest.raises(ValueError, match="must be real numbers"):
        memmap_npy(tmp_path / "c.npy")
