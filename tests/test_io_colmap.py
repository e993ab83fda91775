"""COLMAP sparse models against COLMAP's own Python bindings (pycolmap) and against hostile files."""

import struct

import numpy as np
import pycolmap
import pytest
from camera_format_cases import assert_same_P, pinhole_cameras, points_in_front, random_camera
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from strategies import rotations

import warpcam as wc
from warpcam.geometry.rotation_formats import R_from_quaternion, quaternion_from_R
from warpcam.io.colmap import read_colmap, write_colmap

TOL_PX = 1e-6


def cameras(n=6, seed=1):
    rng = np.random.default_rng(seed)
    return [random_camera(rng, f"img_{i:03d}.png", square=i % 2 == 0) for i in range(n)]


# -- quaternions (the rotation part of images.txt) --------------------------------------------------------------

@given(rotations())
def test_quaternion_matches_scipy(R):
    q = quaternion_from_R(R)
    x, y, z, w = Rotation.from_matrix(R).as_quat()                      # SciPy: scalar last
    ref = np.array([w, x, y, z]) * (1 if w >= 0 else -1)
    np.testing.assert_allclose(q, ref, atol=1e-12)
    np.testing.assert_allclose(R_from_quaternion(q), R, atol=1e-14)


def test_quaternion_hamilton_convention():
    """A 90° turn about +z: q = (cos 45°, 0, 0, sin 45°) maps +x to +y (Eigen / COLMAP convention)."""
    q = [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)]
    np.testing.assert_allclose(R_from_quaternion(q) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    with pytest.raises(ValueError, match="unit norm"):
        R_from_quaternion([1.0, 0.1, 0.0, 0.0])


# -- against pycolmap -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("binary", [False, True])
def test_pycolmap_reads_warpcam_model(tmp_path, binary):
    cams = cameras()
    write_colmap(tmp_path / "sparse", cams, binary=binary)
    rec = pycolmap.Reconstruction(str(tmp_path / "sparse"))
    assert rec.num_images() == len(cams)
    worst = 0.0
    for cam in cams:
        image = rec.find_image_with_name(cam.name)
        X = points_in_front(cam, 200, np.random.default_rng(7))
        ours = wc.project_points(cam.P, X)
        theirs = np.array([image.project_point(x) for x in X])
        worst = max(worst, np.abs(ours - theirs).max())
        np.testing.assert_allclose(image.projection_center(), cam.C, rtol=1e-12, atol=1e-12)
        expected = "SIMPLE_PINHOLE" if cam.K[0, 0] == cam.K[1, 1] else "PINHOLE"
        assert image.camera.model.name == expected
    assert worst < TOL_PX


def _pycolmap_model(cams):
    rec = pycolmap.Reconstruction()
    for i, cam in enumerate(cams, start=1):
        K = cam.K
        rec.add_camera_with_trivial_rig(pycolmap.Camera(model="PINHOLE", width=cam.width, height=cam.height,
                                                        params=[K[0, 0], K[1, 1], K[0, 2], K[1, 2]], camera_id=i))
        pose = pycolmap.Rigid3d(pycolmap.Rotation3d(cam.R), cam.t)
        rec.add_image_with_trivial_frame(pycolmap.Image(name=cam.name, camera_id=i, image_id=10 * i), pose)
    return rec


@pytest.mark.parametrize("binary", [False, True])
def test_model_written_by_pycolmap_reads_back(tmp_path, binary):
    """pycolmap ≥ 3.12 writes rigs and frames too; the images file still holds each pose."""
    cams = cameras(5, seed=3)
    rec = _pycolmap_model(cams)
    (rec.write_binary if binary else rec.write_text)(str(tmp_path))
    assert (tmp_path / ("rigs.bin" if binary else "rigs.txt")).is_file()
    records = read_colmap(tmp_path)
    assert [r.camera.name for r in records] == [c.name for c in cams]
    for rec_, cam in zip(records, cams, strict=True):
        assert_same_P(rec_.camera, cam, rtol=1e-12)
        X = points_in_front(cam, 100)
        assert np.abs(wc.project_points(rec_.camera.P, X) - wc.project_points(cam.P, X)).max() < TOL_PX


def test_a_named_file_picks_its_encoding(tmp_path):
    """Both encodings in one folder (``colmap model_converter --output_type TXT`` into the model's own folder),
    here with different cameras written by pycolmap: the directory reads the binary model (COLMAP's preference),
    a named ``.txt`` file the text model, a named ``.bin`` file the binary one."""
    text_cams, bin_cams = cameras(3, seed=5), cameras(4, seed=6)
    _pycolmap_model(text_cams).write_text(str(tmp_path))
    _pycolmap_model(bin_cams).write_binary(str(tmp_path))
    for path, want in [(tmp_path, bin_cams), (tmp_path / "cameras.txt", text_cams),
                       (tmp_path / "images.txt", text_cams), (tmp_path / "points3D.bin", bin_cams)]:
        got = wc.io.read_cameras(path)
        assert [r.camera.name for r in got] == [c.name for c in want]
        for rec_, cam in zip(got, want, strict=True):
            assert_same_P(rec_.camera, cam, rtol=1e-12)


def test_pixel_convention_is_colmaps(tmp_path):
    """COLMAP's centered principal point is (W/2, H/2) (its FAQ): a point on the axis lands on (cx, cy) exactly."""
    cam = wc.Camera(wc.K_from_params(1000.0, 1000.0, 320.0, 240.0), np.eye(3), [0, 0, 0], 640, 480, "c.png")
    write_colmap(tmp_path, [cam])
    rec = pycolmap.Reconstruction(str(tmp_path))
    assert rec.cameras[1].params.tolist() == [1000.0, 320.0, 240.0]
    np.testing.assert_array_equal(rec.images[1].project_point([0.0, 0.0, 5.0]), [320.0, 240.0])


# -- round trips and layout -------------------------------------------------------------------------------------

@given(st.lists(pinhole_cameras(), min_size=1, max_size=4), st.booleans())
def test_round_trip(tmp_path_factory, cams, binary):
    d = tmp_path_factory.mktemp("m")
    write_colmap(d / "model", cams, binary=binary)
    records = read_colmap(d / "model")
    assert len(records) == len(cams)
    for rec, cam in zip(records, cams, strict=True):
        assert_same_P(rec.camera, cam, rtol=1e-12)


def test_one_camera_per_distinct_intrinsics(tmp_path):
    K1, K2 = wc.K_from_params(900.0, 900.0, 320, 240), wc.K_from_params(900.0, 901.0, 320, 240)
    R = wc.R_from_euler([0.1, 0.2, 0.3], "xyz")
    cams = [wc.Camera(K, R, [i, 0, 0], 640, 480, f"{i}.png") for i, K in enumerate([K1, K2, K1, K2, K1])]
    write_colmap(tmp_path, cams)
    lines = [ln for ln in (tmp_path / "cameras.txt").read_text().splitlines() if not ln.startswith("#")]
    assert lines == ["1 SIMPLE_PINHOLE 640 480 900.0 320.0 240.0", "2 PINHOLE 640 480 900.0 901.0 320.0 240.0"]
    images = [ln.split() for ln in (tmp_path / "images.txt").read_text().splitlines() if ln and ln[0] != "#"]
    assert [row[8] for row in images] == ["1", "2", "1", "2", "1"]
    assert (tmp_path / "points3D.txt").is_file()


def test_repeated_names_get_the_frame(tmp_path):
    cam = cameras(1)[0]
    recs = [wc.io.CameraRecord(wc.Camera(cam.K, cam.R, cam.C + i, cam.width, cam.height, "Cam"), frame=i)
            for i in (1, 2)]
    write_colmap(tmp_path, recs)
    assert [r.camera.name for r in read_colmap(tmp_path)] == ["Cam_0001", "Cam_0002"]
    recs = [wc.io.CameraRecord(wc.Camera(cam.K, cam.R, cam.C + i, cam.width, cam.height, n), frame=i)
            for i, n in ((1, "a.png"), (2, "a.png"), (3, "Camera.001"), (4, "Camera.001"))]
    write_colmap(tmp_path, recs)  # the frame goes before an image's suffix: the names stay image files
    assert [r.camera.name for r in read_colmap(tmp_path)] == ["a_0001.png", "a_0002.png", "Camera.001_0003",
                                                              "Camera.001_0004"]
    assert {im.name for im in pycolmap.Reconstruction(str(tmp_path)).images.values()} == {
        "a_0001.png", "a_0002.png", "Camera.001_0003", "Camera.001_0004"}


# -- what COLMAP's pinhole models cannot hold -------------------------------------------------------------------

def test_refuses_skew_and_orthographic(tmp_path):
    skewed = wc.Camera(wc.K_from_params(900.0, 900.0, 320, 240, skew_px=0.5), np.eye(3), [0, 0, 0], 640, 480, "s")
    with pytest.raises(ValueError, match=r"no skew; camera 0 \('s'\) has K\[0, 1\] = 0.5"):
        write_colmap(tmp_path / "a", [skewed])
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0, 50.0, 320, 240), np.eye(3), [0, 0, 0], 640, 480, "o")
    with pytest.raises(ValueError, match=r"perspective \(pinhole\) cameras; camera 0 \('o'\) is orthographic"):
        write_colmap(tmp_path / "b", [ortho])
    spaced = wc.Camera(wc.K_from_params(900.0), np.eye(3), [0, 0, 0], 640, 480, "a b.png")
    with pytest.raises(ValueError, match="whitespace"):
        write_colmap(tmp_path / "c", [spaced])
    write_colmap(tmp_path / "c", [spaced], binary=True)                  # binary names may hold spaces
    assert read_colmap(tmp_path / "c")[0].camera.name == "a b.png"
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_all_or_nothing_and_stale_files(tmp_path):
    write_colmap(tmp_path, cameras(2))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0), np.eye(3), [0, 0, 0], 64, 64, "o")
    with pytest.raises(ValueError):
        write_colmap(tmp_path, [*cameras(2), ortho])
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    (tmp_path / "rigs.bin").write_bytes(b"old")                          # another model's rig file
    write_colmap(tmp_path, cameras(3), binary=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cameras.bin", "images.bin", "points3D.bin"]
    assert len(read_colmap(tmp_path)) == 3


# -- hostile input ----------------------------------------------------------------------------------------------

def _text_model(tmp_path, cameras_txt, images_txt):
    (tmp_path / "cameras.txt").write_text(cameras_txt)
    (tmp_path / "images.txt").write_text(images_txt)
    return tmp_path


GOOD_CAM = "1 PINHOLE 640 480 900 910 320 240\n"
GOOD_IMG = "1 1 0 0 0 0 0 5 1 a.png\n\n"


@pytest.mark.parametrize(("cams", "imgs", "match"), [
    ("1 PINHOLE 640 480 900 910 320\n", GOOD_IMG, r"cameras.txt:1: camera model PINHOLE has 4 parameters, got 3"),
    ("1 PINHOLE 640 480 900 nan 320 240\n", GOOD_IMG, r"cameras.txt:1: parameter 1 of camera 1 must be finite"),
    ("# c\n1 PINHOLE 640 x 900 910 320 240\n", GOOD_IMG, r"cameras.txt:2: HEIGHT must be an integer"),
    ("1 WEIRD 640 480 1 2 3\n", GOOD_IMG, r"cameras.txt:1: unknown camera model 'WEIRD'"),
    (GOOD_CAM + GOOD_CAM, GOOD_IMG, r"cameras.txt:2: camera id 1 appears twice"),
    ("1 OPENCV 640 480 900 910 320 240 0.1 0 0 0\n", GOOD_IMG, r"distortion parameters \[0.1, 0.0, 0.0, 0.0\]"),
    ("1 OPENCV_FISHEYE 640 480 900 910 320 240 0 0 0 0\n", GOOD_IMG, r"OPENCV_FISHEYE is not a pinhole"),
    (GOOD_CAM, "1 1 0 0 0 0 0 5 1\n", r"images.txt:1: an image line needs IMAGE_ID .* got 9 fields"),
    (GOOD_CAM, "1 2 0 0 0 0 0 5 1 a.png\n\n", r"images.txt:1: image 1: quaternion .* unit norm"),
    (GOOD_CAM, "1 1 0 0 0 inf 0 5 1 a.png\n\n", r"images.txt:1: TX must be finite"),
    (GOOD_CAM, "1 1 0 0 0 0 0 5 7 a.png\n\n", r"image 1 \('a.png'\) refers to camera 7"),
    (GOOD_CAM, "1 1 0 0 0 0 0 5 1 a.png\n1.0 2.0\n", r"images.txt:2: the POINTS2D line of image 1"),
    (GOOD_CAM, GOOD_IMG + GOOD_IMG, r"images.txt:3: image id 1 appears twice"),
    (GOOD_CAM, "# nothing\n", r"images.txt has no images"),
    ("1 PINHOLE 6_40 480 900 910 320 240\n", GOOD_IMG, r"cameras.txt:1: WIDTH must be an integer, got '6_40'"),
    ("1 PINHOLE 640 480 9_00 910 320 240\n", GOOD_IMG, r"parameter 0 of camera 1 must be a number, got '9_00'"),
    ("1 PINHOLE \u0666\u0664\u0660 480 900 910 320 240\n", GOOD_IMG, r"WIDTH must be an integer"),
])
def test_hostile_text(tmp_path, cams, imgs, match):
    _text_model(tmp_path, cams, imgs)
    with pytest.raises(ValueError, match=match):
        read_colmap(tmp_path)


def test_zero_distortion_models_read_as_pinhole(tmp_path):
    _text_model(tmp_path, "3 OPENCV 640 480 900 910 320 240 0 0 0 0\n", "1 1 0 0 0 0 0 5 3 a.png\n")
    (rec,) = read_colmap(tmp_path)                                       # no POINTS2D line at the end: accepted
    np.testing.assert_array_equal(rec.camera.K, wc.K_from_params(900, 910, 320, 240))
    np.testing.assert_array_equal(rec.camera.C, [0, 0, -5])


def test_truncated_binary_every_length(tmp_path):
    src = tmp_path / "src"
    write_colmap(src, cameras(2), binary=True)
    for stem in ("cameras", "images"):
        data = (src / f"{stem}.bin").read_bytes()
        for cut in range(len(data)):
            d = tmp_path / f"{stem}{cut}"
            d.mkdir()
            for name in ("cameras.bin", "images.bin"):
                (d / name).write_bytes((src / name).read_bytes())
            (d / f"{stem}.bin").write_bytes(data[:cut])
            with pytest.raises(ValueError, match=rf"{stem}.bin: (truncated at byte \d+|byte \d+: .* cannot fit)"):
                read_colmap(d)
        (d / f"{stem}.bin").write_bytes(data + b"\0")
        with pytest.raises(ValueError, match=rf"{stem}.bin: 1 unexpected bytes after the last entry"):
            read_colmap(d)


def test_hostile_binary_values(tmp_path):
    write_colmap(tmp_path, cameras(1), binary=True)
    cams = bytearray((tmp_path / "cameras.bin").read_bytes())
    struct.pack_into("<i", cams, 12, 99)                                 # model id of camera 1
    (tmp_path / "cameras.bin").write_bytes(bytes(cams))
    with pytest.raises(ValueError, match=r"cameras.bin: camera 1: unknown camera model id 99"):
        read_colmap(tmp_path)
    write_colmap(tmp_path, cameras(1), binary=True)
    imgs = bytearray((tmp_path / "images.bin").read_bytes())
    struct.pack_into("<d", imgs, 12, float("nan"))                       # QW of image 1
    (tmp_path / "images.bin").write_bytes(bytes(imgs))
    with pytest.raises(ValueError, match=r"images.bin: image 1 \('img_000.png'\): pose must be finite"):
        read_colmap(tmp_path)


def test_not_a_model(tmp_path):
    with pytest.raises(ValueError, match="holds no COLMAP model"):
        read_colmap(tmp_path)
    (tmp_path / "cameras.txt").write_text(GOOD_CAM)
    with pytest.raises(ValueError, match=r"has no images\.txt"):
        read_colmap(tmp_path, binary=False)


def _fuzz_source(binary):
    import tempfile
    from pathlib import Path

    d = Path(tempfile.mkdtemp())
    write_colmap(d, cameras(2), binary=binary)
    ext = "bin" if binary else "txt"
    return {n: (d / f"{n}.{ext}").read_bytes() for n in ("cameras", "images")}


_FUZZ = {False: _fuzz_source(False), True: _fuzz_source(True)}


@given(st.data(), st.booleans(), st.sampled_from(["cameras", "images"]))
def test_fuzzed_models_raise_only_value_error(tmp_path_factory, data, binary, which):
    """Random edits of a valid model: it reads, or ValueError names the file — never another exception."""
    from camera_format_cases import mutations

    d = tmp_path_factory.mktemp("fuzz")
    ext = "bin" if binary else "txt"
    for name, content in _FUZZ[binary].items():
        (d / f"{name}.{ext}").write_bytes(data.draw(mutations(content)) if name == which else content)
    try:
        records = read_colmap(d, binary=binary)
    except ValueError as exc:
        assert str(d) in str(exc)
    else:
        assert all(np.all(np.isfinite(r.camera.P)) for r in records)
