"""OpenCV calibration files against OpenCV itself: cv2.FileStorage reads ours, we read its, and
cv2.projectPoints with the parameters read agrees with P (after OpenCV's −0.5 px pixel-center shift)."""

import json

import cv2
import numpy as np
import pytest
from camera_format_cases import assert_same_P, pinhole_cameras, points_in_front, random_camera
from hypothesis import given
from hypothesis import strategies as st
from strategies import rotations

import warpcam as wc
from warpcam.geometry.rotation_formats import R_from_rotvec, rotvec_from_R
from warpcam.io.opencv_calib import read_opencv, write_opencv

TOL_PX = 1e-6


def cv2_project(path, X):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    try:
        K = fs.getNode("camera_matrix").mat()
        dist = fs.getNode("distortion_coefficients").mat()
        R, t = fs.getNode("R").mat(), fs.getNode("t").mat()
        size = (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real()))
    finally:
        fs.release()
    uv, _ = cv2.projectPoints(X, cv2.Rodrigues(R)[0], t, K, dist)
    return uv[:, 0] + 0.5, size                                          # OpenCV pixel centers → warpcam's


@pytest.mark.parametrize("suffix", [".yml", ".yaml", ".json"])
def test_filestorage_reads_ours_and_projects_like_P(tmp_path, suffix):
    rng = np.random.default_rng(11)
    worst = 0.0
    for i in range(5):
        cam = random_camera(rng, f"cam{i}")
        path = write_opencv(tmp_path / f"c{i}{suffix}", [cam])
        X = points_in_front(cam, 200, rng)
        uv, size = cv2_project(path, X)
        assert size == (cam.width, cam.height)
        worst = max(worst, np.abs(uv - wc.project_points(cam.P, X)).max())
        assert_same_P(read_opencv(path)[0].camera, cam, rtol=1e-12)
    assert worst < TOL_PX


def _cv2_write(path, K_cv, size, pose, extra=True):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if extra:
        fs.write("calibration_time", "Tue Dec 15 05:00:00 2026")
        fs.write("nr_of_frames", 25)
    fs.write("image_width", size[0])
    fs.write("image_height", size[1])
    if extra:
        fs.write("flags", 0)
    fs.write("camera_matrix", K_cv)
    fs.write("distortion_coefficients", np.zeros((5, 1)))
    for key, value in pose.items():
        fs.write(key, value)
    if extra:
        fs.write("avg_reprojection_error", 0.25)
        fs.write("per_view_reprojection_errors", np.array([[0.2], [0.3]]))
        fs.startWriteStruct("board", cv2.FileNode_MAP)
        fs.write("width", 9)
        fs.write("square_size", 0.025)
        fs.endWriteStruct()
        fs.startWriteStruct("tags", cv2.FileNode_SEQ)
        for v in (1, 2, 3):
            fs.write("", v)
        fs.endWriteStruct()
    fs.release()


@pytest.mark.parametrize("suffix", [".yml", ".json"])
@pytest.mark.parametrize("pose_kind", ["R_t", "rvec_tvec"])
def test_reads_files_written_by_filestorage(tmp_path, suffix, pose_kind):
    rng = np.random.default_rng(12)
    cam = random_camera(rng, None)
    K_cv = cam.K.copy()
    K_cv[:2, 2] -= 0.5
    pose = ({"R": cam.R, "t": cam.t.reshape(3, 1)} if pose_kind == "R_t"
            else {"rvec": cv2.Rodrigues(cam.R)[0], "tvec": cam.t.reshape(3, 1)})
    path = tmp_path / f"calib{suffix}"
    _cv2_write(path, K_cv, (cam.width, cam.height), pose)
    (rec,) = read_opencv(path)
    assert_same_P(rec.camera, cam, rtol=1e-9 if pose_kind == "rvec_tvec" else 1e-12)
    X = points_in_front(cam, 100, rng)
    uv, _ = cv2.projectPoints(X, cv2.Rodrigues(cam.R)[0], cam.t, K_cv, None)
    assert np.abs(wc.project_points(rec.camera.P, X) - (uv[:, 0] + 0.5)).max() < TOL_PX


def test_pixel_convention_shift():
    """A centered OpenCV principal point ((W − 1)/2, (H − 1)/2) is warpcam's (W/2, H/2)."""
    from warpcam.io.opencv_calib import calibration_from_record

    cam = wc.Camera(wc.K_from_params(800.0, 800.0, 320.0, 240.0), np.eye(3), [0, 0, 0], 640, 480)
    fields = calibration_from_record(wc.io.CameraRecord(cam))
    np.testing.assert_array_equal(fields["camera_matrix"][:2, 2], [319.5, 239.5])


def test_no_pose_is_the_camera_frame(tmp_path):
    path = tmp_path / "intrinsics.yml"
    _cv2_write(path, np.array([[800.0, 0, 319.5], [0, 800, 239.5], [0, 0, 1]]), (640, 480), {}, extra=False)
    (rec,) = read_opencv(path)
    np.testing.assert_array_equal(rec.camera.R, np.eye(3))
    np.testing.assert_array_equal(rec.camera.C, np.zeros(3))
    np.testing.assert_array_equal(rec.camera.K[:2, 2], [320.0, 240.0])


@given(rotations())
def test_rotvec_matches_cv2_rodrigues(R):
    r = rotvec_from_R(R)
    np.testing.assert_allclose(R_from_rotvec(r), R, atol=1e-13)
    np.testing.assert_allclose(R_from_rotvec(r), cv2.Rodrigues(r)[0], atol=1e-13)
    assert np.linalg.norm(r) <= np.pi + 1e-12


@given(pinhole_cameras(), st.sampled_from([".yml", ".json"]))
def test_round_trip(tmp_path_factory, cam, suffix):
    (back,) = read_opencv(write_opencv(tmp_path_factory.mktemp("o") / f"c{suffix}", cam))
    assert back.camera.name == cam.name
    assert_same_P(back.camera, cam, rtol=1e-12)


@given(pinhole_cameras(), st.floats(-1.0, 1.0), st.sampled_from([".yml", ".json"]))
def test_sub_tolerance_skew_is_written_as_none(tmp_path_factory, cam, skew, suffix):
    """A rounding skew (``Camera.from_P`` of a decomposed P leaves ~1e-14) is below what moves a pixel: the
    writer drops it, so OpenCV and warpcam's reader (which refuses any skew) read the file back."""
    K = cam.K.copy()
    K[0, 1] = skew * 0.5e-9 * K[1, 1] / max(abs(K[1, 2]), abs(cam.height - K[1, 2]), 1.0)  # ≤ 0.5e-9 px
    skewed = wc.Camera(K, cam.R, cam.C, cam.width, cam.height, name=cam.name)
    path = write_opencv(tmp_path_factory.mktemp("o") / f"c{suffix}", skewed)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("camera_matrix").mat()[0, 1] == 0.0
    fs.release()
    (back,) = read_opencv(path)
    assert_same_P(back.camera, skewed, rtol=1e-9)


def test_refusals(tmp_path):
    rng = np.random.default_rng(13)
    with pytest.raises(ValueError, match="holds one camera, got 2"):
        write_opencv(tmp_path / "c.yml", [random_camera(rng), random_camera(rng)])
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0), np.eye(3), [0, 0, 0], 64, 64, "o")
    with pytest.raises(ValueError, match="orthographic"):
        write_opencv(tmp_path / "c.yml", ortho)
    skewed = wc.Camera(wc.K_from_params(1500.0, 1400.0, 700.0, 500.0, skew_px=3.0), np.eye(3), [0, 0, 0], 64, 64)
    with pytest.raises(ValueError, match=r"OpenCV's camera model has no skew; camera 0 \(None\) has K\[0, 1\] = 3"):
        write_opencv(tmp_path / "c.yml", skewed)
    assert not (tmp_path / "c.yml").exists()


GOOD = """%YAML:1.0
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 800., 0., 319.5, 0., 800.,
       239.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
"""


@pytest.mark.parametrize(("text", "match"), [
    (GOOD.replace("image_width: 640\n", ""), r"missing key 'image_width'"),
    (GOOD.replace("319.5", ".nan"), r"camera_matrix.data\[2\] must be finite"),
    (GOOD.replace("319.5, ", ""), r"camera_matrix.data must hold rows × cols = 9 numbers, got 8"),
    (GOOD.replace("rows: 3", "rows: 2"), r"camera_matrix.data must hold rows × cols = 6 numbers, got 9"),
    (GOOD.replace("data: [ 0., 0., 0.,", "data: [ 0.1, 0., 0.,"), r"distortion_coefficients \[0.1, 0.0, .* not zero"),
    (GOOD.replace("data: [ 800., 0.,", "data: [ 800., 2.,"), r"camera_matrix has skew 2.0 at \[0, 1\]"),
    (GOOD.replace("image_height: 480", "image_height: 480.5"), r"image_height must be an integer"),
    (GOOD.replace("image_height: 480", "image_height: tall"), r"image_height must be an integer, got 'tall'"),
    (GOOD.replace("   dt: d\n   data: [ 800.", "   dt: d\n  data: [ 800."), r":9: unexpected indentation"),
    (GOOD.replace("data: [ 0., 0., 0., 0., 0. ]", "data: [ 0., 0., 0., 0., 0."), r"unterminated \[ \]"),
    (GOOD + "R: [ 1, 0, 0, 0, 1, 0, 0, 0, 2 ]\nt: [ 0, 0, 0 ]\n", r"R must be a rotation matrix"),
    (GOOD + "R: [ 1, 0, 0, 0, 1, 0, 0, 0, 1 ]\n", r"missing key 't'"),
    (GOOD + "tvec: [ 0, 0, 1 ]\n", r"translation t / tvec needs its rotation"),
    (GOOD + "image_width: 3\n", r":16: key 'image_width' appears twice"),
    (GOOD.replace("%YAML:1.0", "%YAML 1.2"), None),
    ("image_width: 3\n", r"missing key 'image_height'"),  # no %YAML header (ROS camera_info): the same keys
    (GOOD + 'camera_name: "a\\qb"\n', r":16: bad string .*Invalid \\escape"),
    (GOOD.replace("0., 0., 1. ]", "0., 0., 2. ]"), r"camera_matrix must have the rows .*\[0, 0, 1\]"),
    (GOOD.replace("0., 0., 1. ]", "0., 1e-3, 1. ]"), r"camera_matrix must have the rows"),
    (GOOD + "distortion_model: equidistant\n", r"distortion_model 'equidistant' is not a pinhole lens"),
    (GOOD + "fisheye_model: 1\n", r"fisheye_model = 1: a fisheye lens is not a pinhole camera"),
    (GOOD + "D: [ -0.2, 0.05, 0, 0, 0 ]\n", r"D \[-0.2, 0.05, 0.0, 0.0, 0.0\] are not zero"),
    (GOOD + "key: " + "[" * 200 + "]" * 200 + "\n", r":16: values nested deeper than 64 levels"),
    (GOOD + "".join(f"{' ' * k}k{k}:\n" for k in range(100)) + " " * 100 + "x: 1\n", r"nested deeper than 64"),
])
def test_hostile_yaml(tmp_path, text, match):
    path = tmp_path / "calib.yml"
    path.write_text(text)
    if match is None:                                                    # other YAML headers FileStorage writes
        assert read_opencv(path)[0].camera.K[0, 2] == 320.0
        return
    with pytest.raises(ValueError, match=match) as info:
        read_opencv(path)
    assert str(info.value).startswith(str(path))


ROS_CAMERA_INFO = """image_width: 640
image_height: 480
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [430.15, 0.0, 311.71, 0.0, 430.5, 221.84, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [430.15, 0.0, 311.71, 0.0, 0.0, 430.5, 221.84, 0.0, 0.0, 0.0, 1.0, 0.0]
"""


def test_ros_camera_info(tmp_path):
    """camera_calibration_parsers' YAML (no %YAML header, plain rows/cols/data maps): ROS image_geometry puts
    integer coordinates at pixel centres as OpenCV does, so its projection is cv2.projectPoints' + 0.5."""
    path = tmp_path / "camera_info.yaml"
    path.write_text(ROS_CAMERA_INFO)
    (rec,) = wc.io.read_cameras(path)
    K_ros = np.array([[430.15, 0.0, 311.71], [0.0, 430.5, 221.84], [0.0, 0.0, 1.0]])
    X = np.random.default_rng(4).uniform([-1, -1, 2], [1, 1, 5], (50, 3))
    ref = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K_ros, np.zeros(5))[0].reshape(-1, 2) + 0.5
    np.testing.assert_allclose(wc.project_points(rec.camera.P, X), ref, atol=1e-9)
    assert (rec.camera.width, rec.camera.height, rec.camera.name) == (640, 480, "narrow_stereo")


@pytest.mark.parametrize("suffix", [".yml", ".json"])
def test_names_beyond_ascii_read_by_filestorage(tmp_path, suffix):
    name = 'Kamera_Süd_日本 "a\\b"'
    cam = random_camera(np.random.default_rng(2), name)
    path = write_opencv(tmp_path / f"c{suffix}", cam)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("camera_name").string() == name
    fs.release()
    assert read_opencv(path)[0].camera.name == name


def test_filestorage_json_comments(tmp_path):
    """FileStorage.writeComment (OpenCV's calibration sample writes its flags so) in JSON: read as cv2 reads it."""
    path = str(tmp_path / "calib.json")
    K_cv = np.array([[1000.0, 0, 639.5], [0, 1010.0, 359.5], [0, 0, 1]])
    fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1280)
    fs.write("image_height", 720)
    fs.writeComment("flags: +fix_principal_point")
    fs.write("camera_matrix", K_cv)
    fs.writeComment("no distortion // here")
    fs.write("distortion_coefficients", np.zeros((5, 1)))
    fs.release()
    assert "// flags" in (tmp_path / "calib.json").read_text()
    (rec,) = read_opencv(path)
    np.testing.assert_array_equal(rec.camera.K, K_cv + [[0, 0, 0.5], [0, 0, 0.5], [0, 0, 0]])



def test_truncated_files_raise_value_error(tmp_path):
    rng = np.random.default_rng(14)
    for suffix in (".yml", ".json"):
        src = write_opencv(tmp_path / f"src{suffix}", random_camera(rng, "t")).read_text()
        for cut in range(0, len(src) - 1, 7):
            path = tmp_path / f"cut{suffix}"
            path.write_text(src[:cut])
            with pytest.raises(ValueError, match="cut"):
                read_opencv(path)


def test_hostile_json(tmp_path):
    rng = np.random.default_rng(15)
    path = write_opencv(tmp_path / "c.json", random_camera(rng, "j"))
    doc = json.loads(path.read_text())
    doc["camera_matrix"]["data"][0] = "800"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"c.json: camera_matrix.data\[0\] must be a number, got '800'"):
        read_opencv(path)
    del doc["camera_matrix"]["rows"]
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"camera_matrix is missing key 'rows'"):
        read_opencv(path)


_YAML_SOURCE = (GOOD + "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., "
                "0., 1. ]\nt: [ 0.5, 0., 2. ]\ncamera_name: \"left\"\nboard: { width: 9, size: [ 1, 2 ] }\n"
                "tags:\n   - 1\n   - two\n").encode()


@given(st.data(), st.sampled_from(["yml", "json"]))
def test_fuzzed_files_raise_only_value_error(tmp_path_factory, data, kind):
    """Random edits of valid YAML / JSON calibration files: they read, or ValueError names the file."""
    from camera_format_cases import mutations

    d = tmp_path_factory.mktemp("fuzz")
    source = _YAML_SOURCE
    if kind == "json":
        source = write_opencv(d / "src.json", random_camera(np.random.default_rng(1), "j")).read_bytes()
    path = d / f"calib.{kind}"
    path.write_bytes(data.draw(mutations(source)))
    try:
        (rec,) = read_opencv(path)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert np.all(np.isfinite(rec.camera.P))


def test_source_of_the_fuzz_reads(tmp_path):
    path = tmp_path / "calib.yml"
    path.write_bytes(_YAML_SOURCE)
    (rec,) = read_opencv(path)
    assert rec.camera.name == "left"
    np.testing.assert_array_equal(rec.camera.C, [-0.5, 0.0, -2.0])


@pytest.mark.parametrize("key", ["dist_coeffs", "distCoeffs", "D", "distortion"])
def test_distortion_under_other_keys(tmp_path, key):
    """Calibration scripts store the coefficients under other names than OpenCV's sample: non-zero ones are
    refused there too, zero ones read as the pinhole that cv2.projectPoints (+0.5 px) agrees with."""
    K = np.array([[600.0, 0, 319.5], [0, 610.0, 239.5], [0, 0, 1]])
    for dist, ok in ((np.array([[-0.3, 0.1, 1e-3, -2e-3, 0.0]]), False), (np.zeros((1, 5)), True)):
        fs = cv2.FileStorage(str(tmp_path / "c.yml"), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", K)
        fs.write(key, dist)
        fs.release()
        if not ok:
            with pytest.raises(ValueError, match=rf"{key} \[-0.3, 0.1, .* are not zero"):
                read_opencv(tmp_path / "c.yml")
            continue
        (rec,) = read_opencv(tmp_path / "c.yml")
        X = np.random.default_rng(5).uniform([-1, -1, 2], [1, 1, 5], (20, 3))
        ref = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K, dist)[0].reshape(-1, 2) + 0.5
        np.testing.assert_allclose(wc.project_points(rec.camera.P, X), ref, atol=1e-9)


def test_ros_camera_info_written_by_pyyaml(tmp_path):
    """PyYAML's block style puts a map's "- " items at the key's own indentation (yaml.safe_dump of a ROS
    CameraInfo dict): read as the same camera as the flow style."""
    yaml = pytest.importorskip("yaml")
    doc = {"image_width": 640, "image_height": 480, "camera_name": "cam",
           "camera_matrix": {"rows": 3, "cols": 3, "data": [430.15, 0.0, 311.71, 0.0, 430.5, 221.84, 0.0, 0.0, 1.0]},
           "distortion_model": "plumb_bob", "distortion_coefficients": {"rows": 1, "cols": 5, "data": [0.0] * 5}}
    path = tmp_path / "camera_info.yaml"
    path.write_text(yaml.safe_dump(doc, default_flow_style=False))
    assert "\n  - 430.15\n" in path.read_text()
    (rec,) = read_opencv(path)
    K_ros = np.array(doc["camera_matrix"]["data"]).reshape(3, 3)
    X = np.random.default_rng(4).uniform([-1, -1, 2], [1, 1, 5], (20, 3))
    ref = cv2.projectPoints(X, np.zeros(3), np.zeros(3), K_ros, np.zeros(5))[0].reshape(-1, 2) + 0.5
    np.testing.assert_allclose(wc.project_points(rec.camera.P, X), ref, atol=1e-9)


def test_filestorage_escaped_quote_in_a_name(tmp_path):
    """cv2.FileStorage writes ' as \\' inside a double-quoted YAML string; read back as written."""
    name = "Bob's camera \\ 'left'"
    fs = cv2.FileStorage(str(tmp_path / "c.yml"), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 64)
    fs.write("image_height", 48)
    fs.write("camera_matrix", np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]))
    fs.write("camera_name", name)
    fs.release()
    fs = cv2.FileStorage(str(tmp_path / "c.yml"), cv2.FILE_STORAGE_READ)
    assert fs.getNode("camera_name").string() == name
    fs.release()
    assert read_opencv(tmp_path / "c.yml")[0].camera.name == name


def _yaml_docs():
    from hypothesis import strategies as st

    keys = st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True)
    scalars = st.integers(-1000, 1000) | st.floats(-1e6, 1e6, allow_nan=False).map(lambda v: round(v, 6))
    values = st.recursive(scalars, lambda inner: st.lists(inner, min_size=1, max_size=4)
                          | st.dictionaries(keys, inner, min_size=1, max_size=4), max_leaves=20)
    return st.dictionaries(keys, values, min_size=1, max_size=5)


@given(_yaml_docs(), st.booleans())
def test_block_yaml_reads_as_pyyaml_does(tmp_path_factory, doc, flow_leaves):
    """Maps and sequences nested any way, as PyYAML writes them (sequences of sequences ``- - 1``, maps in
    sequences ``- key: 1``, items at their key's indentation): read as yaml.safe_load reads them."""
    yaml = pytest.importorskip("yaml")
    from warpcam.io.opencv_calib import parse_filestorage_yaml

    text = yaml.safe_dump(doc, default_flow_style=None if flow_leaves else False, sort_keys=False)
    path = tmp_path_factory.mktemp("y") / "d.yml"
    assert parse_filestorage_yaml(path, text) == yaml.safe_load(text)
