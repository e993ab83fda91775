"""BOP scene_camera.json against the BOP format's own definition (``bop_datasets_format.md``):
``s · p_i = K [R_w2c | t_w2c] p_w`` with t in millimetres and OpenCV's integer pixel centers."""

import json

import numpy as np
import pytest
from camera_format_cases import assert_same_P, pinhole_cameras, points_in_front, random_camera
from hypothesis import given
from hypothesis import strategies as st

import warpcam as wc
from warpcam.io import CameraRecord
from warpcam.io.bop import read_bop, write_bop

TOL_PX = 1e-6


def test_bop_formula_in_millimetres(tmp_path):
    """Projecting with the file's numbers as BOP defines them (world in mm) gives P's pixels − 0.5."""
    rng = np.random.default_rng(21)
    cams = [random_camera(rng, f"c{i}", width=640, height=480) for i in range(4)]
    path = write_bop(tmp_path / "scene_camera.json", [CameraRecord(c, 10 * i) for i, c in enumerate(cams)])
    doc = json.loads(path.read_text())
    assert sorted(doc, key=int) == ["0", "10", "20", "30"]
    worst = 0.0
    for i, cam in enumerate(cams):
        e = doc[str(10 * i)]
        K, R, t = np.reshape(e["cam_K"], (3, 3)), np.reshape(e["cam_R_w2c"], (3, 3)), np.array(e["cam_t_w2c"])
        X_m = points_in_front(cam, 100, rng)
        x = (K @ (R @ (1000.0 * X_m).T + t[:, None])).T                 # P_w2i p_w, p_w in mm
        uv_bop = x[:, :2] / x[:, 2:]
        worst = max(worst, np.abs(uv_bop + 0.5 - wc.project_points(cam.P, X_m)).max())
        assert e["depth_scale"] == 1.0 and (e["width"], e["height"]) == (640, 480)
    assert worst < TOL_PX


def test_blenderproc_style_centered_K(tmp_path):
    """BlenderProc writes cx = (W − 1)/2 for an unshifted camera: that is warpcam's W/2."""
    doc = {"0": {"cam_K": [600.0, 0.0, 319.5, 0.0, 600.0, 239.5, 0.0, 0.0, 1.0],
                 "cam_R_w2c": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "cam_t_w2c": [0.0, 0.0, 500.0],
                 "depth_scale": 0.1}}
    (tmp_path / "camera.json").write_text(json.dumps({"cx": 319.5, "cy": 239.5, "depth_scale": 0.1, "fx": 600.0,
                                                      "fy": 600.0, "height": 480, "width": 640}))
    scene = tmp_path / "test" / "000001"
    scene.mkdir(parents=True)
    (scene / "scene_camera.json").write_text(json.dumps(doc))
    (rec,) = read_bop(scene / "scene_camera.json")                      # size from DATASET/camera.json
    assert (rec.camera.width, rec.camera.height, rec.camera.name, rec.frame) == (640, 480, "000000", 0)
    np.testing.assert_array_equal(rec.camera.K[:2, 2], [320.0, 240.0])
    np.testing.assert_allclose(rec.camera.C, [0.0, 0.0, -0.5], atol=1e-15)   # 500 mm behind the origin, in m
    (rec,) = read_bop(scene / "scene_camera.json", world_unit_mm=1.0, width_px=320, height_px=240)
    np.testing.assert_allclose(rec.camera.C, [0.0, 0.0, -500.0], atol=1e-12)
    assert (rec.camera.width, rec.camera.height) == (320, 240)


def test_rounded_rotation_accepted(tmp_path):
    """BOP files store ~8 digits: R is accepted to 1e-6 and made orthonormal."""
    R = wc.R_from_euler([0.3, -0.2, 1.0], "xyz")
    doc = {"5": {"cam_K": [600.0, 0, 320, 0, 600, 240, 0, 0, 1], "cam_R_w2c": [float(f"{v:.8g}") for v in R.ravel()],
                 "cam_t_w2c": [1.0, 2.0, 3.0], "width": 640, "height": 480}}
    (tmp_path / "scene_camera.json").write_text(json.dumps(doc))
    (rec,) = read_bop(tmp_path / "scene_camera.json")
    np.testing.assert_allclose(rec.camera.R, R, atol=1e-8)
    assert rec.frame == 5


@given(st.lists(pinhole_cameras(), min_size=1, max_size=4), st.floats(-3.0, 3.0), st.sampled_from([1.0, 1000.0]))
def test_round_trip(tmp_path_factory, cams, skew, unit_mm):
    K = cams[0].K.copy()
    K[0, 1] = skew                                                       # cam_K is a full 3×3: skew is kept
    cams[0] = wc.Camera(K, cams[0].R, cams[0].C, cams[0].width, cams[0].height)
    path = write_bop(tmp_path_factory.mktemp("b") / "scene_camera.json", cams, world_unit_mm=unit_mm)
    back = read_bop(path, world_unit_mm=unit_mm)
    assert [r.frame for r in back] == list(range(len(cams)))
    for rec, cam in zip(back, cams, strict=True):
        assert_same_P(rec.camera, cam, rtol=1e-12)


def test_refuses_orthographic(tmp_path):
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0), np.eye(3), [0, 0, 0], 64, 64, "o")
    with pytest.raises(ValueError, match=r"BOP scene_camera.json holds only perspective .* is orthographic"):
        write_bop(tmp_path / "scene_camera.json", ortho)


GOOD = {"cam_K": [600.0, 0, 320, 0, 600, 240, 0, 0, 1], "cam_R_w2c": [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
        "cam_t_w2c": [0.0, 0, 500], "depth_scale": 1.0, "width": 640, "height": 480}


def _without(key):
    return {k: v for k, v in GOOD.items() if k != key}


@pytest.mark.parametrize(("doc", "match"), [
    ({"0": _without("cam_R_w2c")}, r"\['0'\] is missing key 'cam_R_w2c' \(optional in BOP, but warpcam needs"),
    ({"0": {**GOOD, "cam_K": GOOD["cam_K"][:8]}}, r"\['0'\].cam_K must hold 9 numbers, got 8"),
    ({"0": {**GOOD, "cam_t_w2c": [0, 0, "5"]}}, r"\['0'\].cam_t_w2c\[2\] must be a number, got '5'"),
    ({"0": {**GOOD, "cam_R_w2c": [1.0, 0, 0, 0, 1, 0, 0, 0, 1.1]}}, r"\['0'\].cam_R_w2c must be a rotation"),
    ({"0": {**GOOD, "depth_scale": -1}}, r"\['0'\].depth_scale must be positive"),
    ({"0": _without("height")}, r"\['0'\] has one of width / height but is missing key 'height'"),
    ({"0": {k: v for k, v in GOOD.items() if k not in ("width", "height")}}, r"\['0'\] has no image size"),
    ({"x": GOOD}, r"key 'x' is not an image id"),
    ({"0": {**GOOD, "cam_model": {}}}, r"BOP24 'cam_model'"),
    ({}, r"non-empty JSON object keyed by image id"),
    ({"0": {**GOOD, "cam_K": [0.0, 0, 320, 0, 600, 240, 0, 0, 1]}}, r"\['0'\]: K must have positive focal"),
    ({"0": {**GOOD, "cam_K": [[600, 0], [0, 600], [320, 240, 0, 0, 1]]}},
     r"\['0'\].cam_K must be rows of 3 numbers each, got rows of \[2, 2, 5\]"),
    ({"0": {**GOOD, "cam_K": [[600, 0, 320], 0, 600, 240, 0, 0, 1]}}, r"cam_K must be a list of numbers or of rows"),
])
def test_hostile(tmp_path, doc, match):
    path = tmp_path / "scene_camera.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=match) as info:
        read_bop(path)
    assert str(info.value).startswith(str(path))


def test_nan_and_truncation(tmp_path):
    path = tmp_path / "scene_camera.json"
    text = json.dumps({"0": GOOD})
    path.write_text(text.replace("500", "NaN"))
    with pytest.raises(ValueError, match=r"scene_camera\.json: 0\.cam_(K|t_w2c)\[\d\] is NaN, not a finite number"):
        read_bop(path)
    for cut in range(1, len(text) - 1, 5):
        path.write_text(text[:cut])
        with pytest.raises(ValueError, match=r"scene_camera\.json"):
            read_bop(path)


@given(st.data())
def test_fuzzed_files_raise_only_value_error(tmp_path_factory, data):
    """Random edits of a valid scene_camera.json: it reads, or ValueError names the file — nothing else."""
    from camera_format_cases import mutations

    path = tmp_path_factory.mktemp("fuzz") / "scene_camera.json"
    path.write_bytes(data.draw(mutations(json.dumps({"0": GOOD, "7": GOOD}).encode())))
    try:
        records = read_bop(path, width_px=64, height_px=48)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert all(np.all(np.isfinite(r.camera.P)) for r in records)


def test_depth_scale_per_image_kept_bop_to_bop(tmp_path):
    """Each image's depth_scale describes its depth image: BOP → BOP (API and `warpcam convert`) keeps it per
    image id, other sources write 1."""
    from warpcam.cli import main
    from warpcam.io.bop import depth_scales

    rng = np.random.default_rng(8)
    records = [CameraRecord(random_camera(rng, f"{k:06d}"), k) for k in (3, 7, 9)]
    write_bop(tmp_path / "scene_camera.json", records, depth_scale=[0.1, 1.0, 0.25])
    doc = json.loads((tmp_path / "scene_camera.json").read_text())
    assert [doc[k]["depth_scale"] for k in ("3", "7", "9")] == [0.1, 1.0, 0.25]
    (tmp_path / "out").mkdir()
    assert main(["convert", str(tmp_path / "scene_camera.json"), str(tmp_path / "out" / "scene_camera.json"),
                 "--camera", "000009", "--camera", "000003"]) == 0
    out = json.loads((tmp_path / "out" / "scene_camera.json").read_text())
    assert {k: v["depth_scale"] for k, v in out.items()} == {"3": 0.1, "9": 0.25}
    assert depth_scales(tmp_path / "out" / "scene_camera.json", read_bop(tmp_path / "out" / "scene_camera.json")) \
        == [0.1, 0.25]
    with pytest.raises(ValueError, match=r"depth_scale must be one number or 3 \(one per camera\), got 2"):
        write_bop(tmp_path / "x.json", records, depth_scale=[1.0, 2.0])
