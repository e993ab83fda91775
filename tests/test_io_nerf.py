"""transforms.json against nerfstudio's own camera model: its rays through pixel centers land where P puts them.

``nerfstudio_rays`` is a float64 NumPy port of nerfstudio's ray generation for its PERSPECTIVE camera
without distortion (``nerfstudio/cameras/cameras.py``: ``Cameras.get_image_coords(pixel_offset=0.5)``
gives pixel (row i, column j) the coordinates (y, x) = (i + 0.5, j + 0.5); ``_generate_rays_from_coords``
takes ``((x − cx)/fx, −(y − cy)/fy, −1)``, rotates it by ``camera_to_worlds[:3, :3]`` and starts it at
``camera_to_worlds[:3, 3]``), reading the intrinsics the way ``nerfstudio_dataparser.py`` does (top-level
keys when present, else the frame's).
"""

import json

import numpy as np
import pytest
from camera_format_cases import assert_same_P, pinhole_cameras, points_in_front, random_camera
from hypothesis import given
from hypothesis import strategies as st

import warpcam as wc
from warpcam.io import CameraRecord
from warpcam.io.nerf import read_nerf, write_nerf

TOL_PX = 1e-6


def nerfstudio_rays(doc, index, rows, cols):
    """Origins and unit directions (N, 3) of the rays of pixels (rows, cols) of frame ``index``."""
    frame = doc["frames"][index]
    fx, fy, cx, cy = (float(doc[k]) if k in doc else float(frame[k]) for k in ("fl_x", "fl_y", "cx", "cy"))
    c2w = np.array(frame["transform_matrix"], dtype=np.float64)[:3, :4]
    y, x = rows + 0.5, cols + 0.5                                        # get_image_coords, pixel_offset=0.5
    coord = np.stack([(x - cx) / fx, (y - cy) / fy], -1)
    coord[..., 1] *= -1                                                   # coord_stack[..., 1] *= -1
    d_cam = np.concatenate([coord, -np.ones((len(coord), 1))], -1)       # PERSPECTIVE: z = −1
    d = d_cam @ c2w[:3, :3].T
    return np.broadcast_to(c2w[:3, 3], d.shape), d / np.linalg.norm(d, axis=1, keepdims=True)


def check_against_nerfstudio(path, cams, rng):
    doc = json.loads(path.read_text())
    worst = 0.0
    for i, cam in enumerate(cams):
        rows = rng.integers(0, cam.height, 300).astype(float)
        cols = rng.integers(0, cam.width, 300).astype(float)
        o, d = nerfstudio_rays(doc, i, rows, cols)
        X = o + d * rng.uniform(0.1, 500.0, (len(rows), 1))
        uv = wc.project_points(cam.P, X)
        worst = max(worst, np.abs(uv - np.column_stack([cols + 0.5, rows + 0.5])).max())
    return worst


def test_nerfstudio_rays_hit_the_pixel_centers(tmp_path):
    rng = np.random.default_rng(5)
    cams = [random_camera(rng, f"c{i}", width=800, height=600) for i in range(6)]
    path = write_nerf(tmp_path / "transforms.json", cams)
    doc = json.loads(path.read_text())
    assert "fl_x" not in doc and all("fl_x" in f for f in doc["frames"])  # intrinsics differ: per frame
    assert check_against_nerfstudio(path, cams, rng) < TOL_PX


def test_shared_intrinsics_written_once(tmp_path):
    rng = np.random.default_rng(6)
    base = random_camera(rng, "a")
    cams = [wc.Camera(base.K, wc.R_from_euler(rng.uniform(-3, 3, 3), "xyz"), rng.normal(0, 5, 3), base.width,
                      base.height, f"v{i}") for i in range(4)]
    path = write_nerf(tmp_path / "transforms.json", cams, file_paths=[f"./images/{i:04d}.png" for i in range(4)])
    doc = json.loads(path.read_text())
    assert doc["camera_model"] == "OPENCV"
    assert (doc["fl_x"], doc["fl_y"], doc["cx"], doc["cy"], doc["w"], doc["h"]) == (
        base.K[0, 0], base.K[1, 1], base.K[0, 2], base.K[1, 2], base.width, base.height)
    assert [f["file_path"] for f in doc["frames"]] == [f"./images/{i:04d}.png" for i in range(4)]
    assert all(set(f) == {"file_path", "transform_matrix", "warpcam"} for f in doc["frames"])
    assert check_against_nerfstudio(path, cams, rng) < TOL_PX


def test_opengl_axes():
    """The camera → world matrix's columns are the camera's +x right, +y up, +z backwards, in world axes."""
    cam = wc.Camera.look_at([0, -5, 0], [0, 0, 0], [0, 0, 1], wc.K_from_params(500.0), 64, 64)
    from warpcam.io.nerf import transforms_from_records

    T = np.array(transforms_from_records([cam])["frames"][0]["transform_matrix"])
    np.testing.assert_allclose(T, [[1, 0, 0, 0], [0, 0, -1, -5], [0, 1, 0, 0], [0, 0, 0, 1]], atol=1e-15)


def test_reads_nerfstudios_colmap_conversion(tmp_path):
    """transforms.json built the way nerfstudio's ``colmap_to_json`` does (``c2w = inv(w2c)``, then
    ``c2w[0:3, 1:3] *= -1``; original world coordinates kept) reads back into the COLMAP camera."""
    rng = np.random.default_rng(8)
    cams = [random_camera(rng, f"frame_{i:05d}.jpg", width=1296, height=968) for i in range(4)]
    frames = []
    for cam in cams:
        w2c = np.vstack([np.hstack([cam.R, cam.t[:, None]]), [0, 0, 0, 1]])
        c2w = np.linalg.inv(w2c)
        c2w[0:3, 1:3] *= -1
        K = cam.K
        frames.append({"file_path": f"images/{cam.name}", "transform_matrix": c2w.tolist(), "fl_x": K[0, 0],
                       "fl_y": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "w": cam.width, "h": cam.height})
    (tmp_path / "transforms.json").write_text(json.dumps({"camera_model": "OPENCV", "frames": frames}))
    records = read_nerf(tmp_path / "transforms.json")
    assert [r.camera.name for r in records] == [f"images/{c.name}" for c in cams]
    for rec, cam in zip(records, cams, strict=True):
        assert_same_P(rec.camera, cam, rtol=1e-12)


def test_original_nerf_camera_angle_x(tmp_path):
    """The NeRF synthetic files give only camera_angle_x: fl = w / (2 tan(angle / 2)), centered, square pixels."""
    T = np.eye(4).tolist()
    doc = {"camera_angle_x": 0.6911112070083618, "w": 800, "h": 800, "frames": [{"file_path": "./r_0",
                                                                                   "transform_matrix": T}]}
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    (rec,) = read_nerf(tmp_path / "transforms.json")
    f = 400 / np.tan(0.6911112070083618 / 2)
    np.testing.assert_allclose(rec.camera.K, [[f, 0, 400], [0, f, 400], [0, 0, 1]], rtol=1e-15)
    np.testing.assert_allclose(rec.camera.fov_deg.horizontal, np.degrees(0.6911112070083618), rtol=1e-12)


def test_focal_length_and_its_field_angle_both_given(tmp_path):
    """Both keys, as instant-ngp's own writer and many converters emit: the focal length is used; the angle,
    rounded as files round it, agrees with it to 1e-3 (else the file is refused, above)."""
    a = 2 * np.arctan(32 / 500.0)
    (tmp_path / "transforms.json").write_text(json.dumps(_doc(camera_angle_x=round(a, 4), camera_angle_y=a)))
    (rec,) = read_nerf(tmp_path / "transforms.json")
    np.testing.assert_allclose(rec.camera.K, [[500, 0, 32], [0, 500, 32], [0, 0, 1]], rtol=1e-15)


@given(st.lists(pinhole_cameras(), min_size=1, max_size=4), st.lists(st.integers(-5, 500), min_size=4,
                                                                      max_size=4))
def test_round_trip(tmp_path_factory, cams, frames):
    records = [CameraRecord(c, f) for c, f in zip(cams, frames, strict=False)]
    path = write_nerf(tmp_path_factory.mktemp("n") / "transforms.json", records)
    back = read_nerf(path)
    assert [(r.camera.name, r.frame) for r in back] == [(r.camera.name, r.frame) for r in records]
    for a, b in zip(back, records, strict=True):
        assert_same_P(a.camera, b.camera, rtol=1e-12)


def test_refuses_what_nerf_cannot_hold(tmp_path):
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0), np.eye(3), [0, 0, 0], 64, 64, "o")
    with pytest.raises(ValueError, match=r"NeRF transforms.json holds only perspective .* \('o'\) is orthographic"):
        write_nerf(tmp_path / "transforms.json", [ortho])
    skewed = wc.Camera(wc.K_from_params(500.0, 500.0, 32, 32, skew_px=1.0), np.eye(3), [0, 0, 0], 64, 64, "s")
    with pytest.raises(ValueError, match=r"has no skew"):
        write_nerf(tmp_path / "transforms.json", [skewed])
    assert not (tmp_path / "transforms.json").exists()


def _doc(**top):
    frame = {"file_path": "a.png", "transform_matrix": np.eye(4).tolist()}
    return {"fl_x": 500.0, "fl_y": 500.0, "cx": 32.0, "cy": 32.0, "w": 64, "h": 64, **top, "frames": [frame]}


def _frame(doc, **kw):
    doc["frames"][0].update(kw)
    return doc


@pytest.mark.parametrize(("doc", "match"), [
    ({k: v for k, v in _doc().items() if k != "w"}, r"frames\[0\] has no image size: key 'w' is missing"),
    ({k: v for k, v in _doc().items() if k not in ("fl_x",)},
     r"key 'fl_x' \(or 'camera_angle_x', 'x_fov'\) is missing"),
    (_doc(fl_x="500"), r"fl_x must be a number, got '500'"),
    (_doc(h=64.5), r"h must be an integer, got 64.5"),
    (_doc(k1=0.01), r"k1 = 0.01: warpcam cameras have no distortion"),
    (_doc(camera_model="OPENCV_FISHEYE"), r"camera_model 'OPENCV_FISHEYE' is not a pinhole"),
    (_frame(_doc(), w=65), r"frames\[0\].w = 65 contradicts the top-level w = 64"),
    (_frame(_doc(), transform_matrix=[[1, 0, 0], [0, 1, 0]]), r"frames\[0\].transform_matrix must be a 4×4"),
    (_frame(_doc(), transform_matrix=(2 * np.eye(4)).tolist()), r"must have the last row \[0, 0, 0, 1\]"),
    (_frame(_doc(), transform_matrix=np.diag([2.0, 1, 1, 1]).tolist()), r"column lengths \[2.0, 1.0, 1.0\]"),
    (_frame(_doc(), transform_matrix=np.diag([1.0, 1, -1, 1]).tolist()), r"mirrors"),
    ({**_doc(), "frames": []}, r"key 'frames' must be a non-empty list"),
    ({**_doc(), "frames": [{"file_path": "a.png"}]}, r"frames\[0\] is missing key 'transform_matrix'"),
    (_frame(_doc(), warpcam={"frame": "x"}), r"frames\[0\].warpcam.frame must be an integer"),
    (_doc(camera_angle_x=1.0), r"fl_x = 500.0 px contradicts camera_angle_x = 1.0 rad: focal lengths 500 and 58.5"),
    (_frame(_doc(), camera_angle_y=0.2), r"fl_y = 500.0 px contradicts frames\[0\].camera_angle_y = 0.2 rad"),
    (_doc(x_fov=90.0), r"fl_x = 500.0 px contradicts x_fov = 90.0°: focal lengths 500 and 32 px"),
    (_doc(y_fov=180.0), r"y_fov must lie in \(0, 180\)°"),
    (_doc(is_fisheye=True), r"is_fisheye = True: a fisheye lens is not a pinhole"),
    (_frame(_doc(), ftheta_p1=0.002), r"frames\[0\].ftheta_p1 = 0.002: an f-theta lens"),
    (_doc(ftheta_p0=0.0), r"ftheta_p0 = 0.0: an f-theta lens \(instant-ngp reads the key as one\)"),
    (_doc(rolling_shutter=[0.0, 0.0, 1e-3, 0.0]), r"rolling_shutter .* moves during the exposure"),
    (_frame(_doc(), transform_matrix_end=np.diag([1.0, -1, -1, 1]).tolist()),
     r"frames\[0\].transform_matrix_end differs from its transform_matrix"),
    (_frame(_doc(), transform_matrix=[[1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0, 0], [0, 0, 0, 1]]),
     r"transform_matrix must be rows of 4 numbers each, got rows of \[3, 4, 5, 4\]"),
    (_frame(_doc(), transform_matrix=[[[1], 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
     r"transform_matrix must be a list of numbers or of rows of numbers, not nested deeper"),
])
def test_hostile(tmp_path, doc, match):
    path = tmp_path / "transforms.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=match):
        read_nerf(path)


def test_hostile_json_text(tmp_path):
    path = tmp_path / "transforms.json"
    path.write_text(json.dumps(_doc()).replace("500.0", "NaN", 1))
    with pytest.raises(ValueError, match=r"transforms\.json: fl_x is NaN, not a finite number"):
        read_nerf(path)
    path.write_text(json.dumps(_doc())[:-10])
    with pytest.raises(ValueError, match=r"transforms.json: line 1 column \d+: not valid JSON"):
        read_nerf(path)


def test_many_points_per_camera_through_points_in_front(tmp_path):
    """Writing and reading keeps P to rounding for points far outside the image too."""
    rng = np.random.default_rng(9)
    cam = random_camera(rng, "far")
    (back,) = read_nerf(write_nerf(tmp_path / "transforms.json", [cam]))
    X = points_in_front(cam, 500, rng)
    np.testing.assert_allclose(wc.project_points(back.camera.P, X), wc.project_points(cam.P, X), rtol=0, atol=1e-6)


_SOURCE = json.dumps({**_doc(k1=0.0), "frames": [_doc()["frames"][0], {"file_path": "b.png", "fl_x": 500.0,
                      "transform_matrix": np.eye(4).tolist(), "warpcam": {"camera": "b", "frame": 3}}]}).encode()


@given(st.data())
def test_fuzzed_files_raise_only_value_error(tmp_path_factory, data):
    """Random edits of a valid transforms.json: it reads, or ValueError names the file — nothing else."""
    from camera_format_cases import mutations

    path = tmp_path_factory.mktemp("fuzz") / "transforms.json"
    path.write_bytes(data.draw(mutations(_SOURCE)))
    try:
        records = read_nerf(path)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert all(np.all(np.isfinite(r.camera.P)) for r in records)


def test_instant_ngp_field_angles_in_degrees(tmp_path):
    """instant-ngp's x_fov / y_fov are degrees: fl = side / (2 tan(fov / 2)) (its fov_to_focal_length); alone
    they give the focal lengths, beside fl_x / fl_y they must agree; zero-valued lens keys are a pinhole."""
    doc = _doc(x_fov=70.0, y_fov=50.0, is_fisheye=False, rolling_shutter=[0, 0, 0, 0])
    for key in ("fl_x", "fl_y"):
        del doc[key]
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    (rec,) = read_nerf(tmp_path / "transforms.json")
    fx, fy = 32 / np.tan(np.radians(35.0)), 32 / np.tan(np.radians(25.0))
    np.testing.assert_allclose(rec.camera.K, [[fx, 0, 32], [0, fy, 32], [0, 0, 1]], rtol=1e-14)
    doc = _doc(x_fov=float(np.degrees(2 * np.arctan(32 / 500.0))))
    doc["frames"][0]["transform_matrix_start"] = doc["frames"][0]["transform_matrix"]  # no motion: one pose
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    (rec,) = read_nerf(tmp_path / "transforms.json")
    np.testing.assert_allclose(rec.camera.K, [[500, 0, 32], [0, 500, 32], [0, 0, 1]], rtol=1e-15)


def test_file_paths_written_back_unchanged(tmp_path):
    """A frame's file_path is the image the trainer loads: NeRF → NeRF and NeRF → COLMAP → NeRF keep it (the
    original NeRF's extension-less ./train/r_1 too); a bare camera name gets images/<name>.png."""
    from warpcam.io.colmap import read_colmap, write_colmap

    doc = _doc()
    doc["frames"] = [{"file_path": p, "transform_matrix": np.eye(4).tolist()}
                     for p in ("images/frame_00001.jpg", "./train/r_1", "sub\\win.png")]
    (tmp_path / "transforms.json").write_text(json.dumps(doc))
    records = read_nerf(tmp_path / "transforms.json")
    want = ["images/frame_00001.jpg", "./train/r_1", "sub\\win.png"]
    out = json.loads(write_nerf(tmp_path / "again.json", records).read_text())
    assert [f["file_path"] for f in out["frames"]] == want
    write_colmap(tmp_path / "model", records)
    out = json.loads(write_nerf(tmp_path / "third.json", read_colmap(tmp_path / "model")).read_text())
    assert [f["file_path"] for f in out["frames"]] == want
    cams = [wc.Camera(wc.K_from_params(500.0, 500.0, 32, 32), np.eye(3), [0, 0, k], 64, 64, n)
            for k, n in enumerate(("Camera.001", "left", "left", "rig/right"))]
    out = json.loads(write_nerf(tmp_path / "named.json", cams).read_text())
    assert [f["file_path"] for f in out["frames"]] == ["images/Camera.001.png", "images/left_0001.png",
                                                       "images/left_0002.png", "images/rig/right.png"]


def test_original_nerf_files_take_the_size_from_the_images(tmp_path):
    """The NeRF synthetic sets give camera_angle_x and `./train/r_0` (the loader adds .png), no w / h: the
    size comes from each frame's image header (against cv2.imread of the same files), also a JPEG."""
    import cv2

    (tmp_path / "train").mkdir()
    cv2.imwrite(str(tmp_path / "train" / "r_0.png"), np.zeros((300, 400, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "train" / "r_1.jpg"), np.full((301, 401, 3), 128, np.uint8),
                [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])
    a = 0.6911112070083618
    doc = {"camera_angle_x": a, "frames": [{"file_path": p, "transform_matrix": np.eye(4).tolist()}
                                           for p in ("./train/r_0", "train/r_1.jpg")]}
    (tmp_path / "transforms_train.json").write_text(json.dumps(doc))
    records = read_nerf(tmp_path / "transforms_train.json")
    for rec, name in zip(records, ("r_0.png", "r_1.jpg"), strict=True):
        h, w = cv2.imread(str(tmp_path / "train" / name)).shape[:2]
        f = w / 2 / np.tan(a / 2)
        assert (rec.camera.width, rec.camera.height) == (w, h)
        np.testing.assert_allclose(rec.camera.K, [[f, 0, w / 2], [0, f, h / 2], [0, 0, 1]], rtol=1e-15)
    doc["frames"].append({"file_path": "./train/missing", "transform_matrix": np.eye(4).tolist()})
    (tmp_path / "transforms_train.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"frames\[2\] has no image size: .* its file_path is no image to read"):
        read_nerf(tmp_path / "transforms_train.json")
    (tmp_path / "train" / "missing.png").write_bytes(b"\x89PNG\r\n\x1a\n\x00")
    with pytest.raises(ValueError, match=r"frames\[2\]: the image size is neither given .* without its IHDR"):
        read_nerf(tmp_path / "transforms_train.json")
