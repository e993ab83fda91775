"""The warpcam.cameras/1 JSON file and its .npz twin: round trips, hostile files, atomic writes."""

import json
import os

import numpy as np
import pytest
from hypothesis import given
from strategies import centers, intrinsics, rotations

import warpcam as wc
from warpcam.geometry.blender import BlenderCameraParams, blender_from_camera, camera_from_blender
from warpcam.io.cameras_json import (
    CAMERAS_FORMAT,
    PIXEL_CONVENTION,
    CameraRecord,
    P_from_file,
    cameras_from_dict,
    dict_from_cameras,
    read_cameras_json,
    write_cameras_json,
    write_cameras_npz,
)


def records():
    params = BlenderCameraParams(sensor_fit="VERTICAL", shift_x=0.1, shift_y=-0.07, resolution_percentage=50,
                                 pixel_aspect_x=2.0, pixel_aspect_y=1.5,
                                 matrix_world=[[1, 0, 0, 1], [0, 0, -1, -9], [0, 1, 0, 2], [0, 0, 0, 1]])
    ortho = BlenderCameraParams(type="ORTHO", ortho_scale=7.5, resolution_x=640, resolution_y=960)
    skewed = wc.Camera(wc.K_from_params(900.0, 800.0, 310.0, 250.0, skew_px=3.0), np.eye(3), [0, 0, -5], 640, 480)
    return [
        CameraRecord(camera_from_blender(params, "Cam.001"), 7, params),
        CameraRecord(camera_from_blender(ortho, "Ortho"), None, ortho),
        CameraRecord(skewed, 3),
    ]


def assert_same_records(a, b):
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert type(ra.camera) is type(rb.camera)
        assert (ra.camera.name, ra.camera.width, ra.camera.height, ra.frame) == (
            rb.camera.name, rb.camera.width, rb.camera.height, rb.frame)
        for key in "KRCP":
            np.testing.assert_array_equal(getattr(ra.camera, key), getattr(rb.camera, key))
        assert (ra.blender is None) == (rb.blender is None)
        if ra.blender is not None:
            np.testing.assert_array_equal(ra.blender.matrix_world, rb.blender.matrix_world)
            assert ra.blender.sensor_fit == rb.blender.sensor_fit and ra.blender.lens_mm == rb.blender.lens_mm


def test_round_trip_is_exact(tmp_path):
    recs = records()
    path = write_cameras_json(tmp_path / "cams.json", recs)
    assert_same_records(recs, read_cameras_json(path))
    doc = json.loads(path.read_text())
    assert doc["format"] == "warpcam.cameras/1"
    assert doc["pixel_convention"] == "top-left corner origin, pixel centres at +0.5"
    assert [c["type"] for c in doc["cameras"]] == ["perspective", "orthographic", "perspective"]
    assert doc["cameras"][2]["blender"] is None
    assert set(doc["cameras"][0]) == {"name", "frame", "width", "height", "type", "K", "R", "C", "P", "blender"}
    assert [p.name for p in tmp_path.iterdir()] == ["cams.json"]      # no temporary left behind


@given(intrinsics(), rotations(), centers)
def test_round_trip_random_cameras(K, R, C):
    recs = [CameraRecord(wc.Camera(K, R, C, 1280, 720, "c"), 1)]
    assert_same_records(recs, cameras_from_dict(json.loads(json.dumps(dict_from_cameras(recs)))))


def test_projection_from_file_matches_camera(tmp_path):
    """A reader using only the stored P gets the camera's pixels."""
    recs = records()
    doc = json.loads(write_cameras_json(tmp_path / "c.json", recs).read_text())
    X = np.random.default_rng(1).uniform(-3, 3, (20, 3)) + [0, 0, 5]
    for rec, entry in zip(recs, doc["cameras"], strict=True):
        np.testing.assert_array_equal(wc.project_points(np.array(entry["P"]), X), wc.project_points(rec.camera.P, X))


def test_npz(tmp_path):
    recs = records()
    path = write_cameras_npz(tmp_path / "cams.npz", recs)
    with np.load(path, allow_pickle=False) as z:
        assert str(z["format"]) == CAMERAS_FORMAT
        assert z["K"].shape == (3, 3, 3) and z["P"].shape == (3, 3, 4) and z["C"].shape == (3, 3)
        np.testing.assert_array_equal(z["P"][0], recs[0].camera.P)
        np.testing.assert_array_equal(z["frame"], [7, -1, 3])
        np.testing.assert_array_equal(z["has_frame"], [True, False, True])  # frame −1 is a frame too
        np.testing.assert_array_equal(z["orthographic"], [False, True, False])
        assert z["name"].tolist() == ["Cam.001", "Ortho", ""]
        np.testing.assert_array_equal(z["width"], [960, 640, 640])


# -- hostile files ---------------------------------------------------------------------------------

def good_doc():
    return json.loads(json.dumps(dict_from_cameras(records())))


def mutate(fn):
    doc = good_doc()
    fn(doc)
    return doc


def _not_rotation(d):
    d["cameras"][0]["R"][0][0] = 1.1


@pytest.mark.parametrize(("doc", "match"), [
    ([], "must be a JSON object"),
    (mutate(lambda d: d.pop("format")), "missing key 'format'"),
    (mutate(lambda d: d.update(format="warpcam.cameras/2")),
     "format must be 'warpcam.cameras/1', got 'warpcam.cameras/2'"),
    (mutate(lambda d: d.update(pixel_convention="opencv")), "pixel_convention must be"),
    (mutate(lambda d: d.update(cameras={})), "cameras must be a list"),
    (mutate(lambda d: d["cameras"].append(5)), r"cameras\[3\] must be an object"),
    (mutate(lambda d: d["cameras"][1].pop("K")), r"cameras\[1\] is missing keys \['K'\]"),
    (mutate(lambda d: d["cameras"][0]["K"].pop()), r"cameras\[0\].K must have shape \(3, 3\), got \(2, 3\)"),
    (mutate(lambda d: d["cameras"][0]["K"][0].__setitem__(0, float("nan"))),
     r"cameras\[0\].K(\[0\]\[0\] is NaN| must be finite)"),
    (mutate(lambda d: d["cameras"][0]["C"].__setitem__(1, "x")), r"cameras\[0\].C must have a real numeric"),
    (mutate(_not_rotation), r"cameras\[0\].R must be a rotation matrix"),
    (mutate(lambda d: d["cameras"][0].update(R=(-np.eye(3)).tolist())), r"cameras\[0\].R must be a rotation.*det"),
    (mutate(lambda d: d["cameras"][0]["P"][0].__setitem__(3, 1e6)), r"cameras\[0\].P disagrees with K, R, C"),
    (mutate(lambda d: d["cameras"][0].update(width=0)), r"cameras\[0\]: width must be a positive"),
    (mutate(lambda d: d["cameras"][0].update(height=480.0)), r"cameras\[0\]: height must be a positive integer"),
    (mutate(lambda d: d["cameras"][0].update(type="fisheye")), r"cameras\[0\].type must be one of"),
    (mutate(lambda d: d["cameras"][0].update(frame=1.5)), r"cameras\[0\].frame must be an integer"),
    (mutate(lambda d: d["cameras"][0].update(name=3)), r"cameras\[0\].name must be a string"),
    (mutate(lambda d: d["cameras"][0]["blender"].update(lens_mm=0.2)), r"cameras\[0\].blender: lens_mm must be ≥ 1"),
    (mutate(lambda d: d["cameras"][0]["blender"].pop("shift_x")), r"cameras\[0\].blender: .*missing keys"),
    (mutate(lambda d: d["cameras"][0]["blender"].update(shift_x=0.2)), r"cameras\[0\].blender disagrees with K"),
    (mutate(lambda d: d["cameras"][1]["blender"].update(type="PERSP")), r"cameras\[1\].blender describes a Camera"),
    (mutate(lambda d: d["cameras"][0].update(blendr=d["cameras"][0].pop("blender"))),
     r"cameras\[0\] has unknown keys \['blendr'\]"),
    (mutate(lambda d: d.update(comment="x")), r"camera file has unknown keys \['comment'\]"),
    (mutate(lambda d: d["cameras"][0]["C"].__setitem__(0, True)), r"cameras\[0\].C must be numbers, got a boolean"),
])
def test_hostile_documents(tmp_path, doc, match):
    with pytest.raises(ValueError, match=match):
        cameras_from_dict(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=match):
        read_cameras_json(path)


@pytest.mark.parametrize("text", ["", "{", "not json", '{"format": NaN'])
def test_not_json(tmp_path, text):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=r"bad\.json is not a JSON file"):
        read_cameras_json(path)


def test_binary_garbage(tmp_path):
    path = tmp_path / "bad.json"
    path.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match="not a JSON file"):
        read_cameras_json(path)


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_cameras_json(tmp_path / "none.json")


def test_bad_records():
    with pytest.raises(TypeError, match=r"records\[0\] must be a CameraRecord"):
        dict_from_cameras([np.eye(3, 4)])
    with pytest.raises(TypeError, match="camera must be a Camera"):
        CameraRecord(np.eye(3, 4))
    with pytest.raises(TypeError, match="frame must be an int"):
        CameraRecord(records()[0].camera, frame=2.0)
    with pytest.raises(TypeError, match="blender must be BlenderCameraParams"):
        CameraRecord(records()[0].camera, blender={})


# -- atomic writes ------------------------------------------------------------------------------------

def test_unwritable_paths(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(NotADirectoryError):
        write_cameras_json(blocker / "cams.json", records())
    with pytest.raises(FileNotFoundError):
        write_cameras_json(tmp_path / "missing" / "cams.json", records())
    with pytest.raises(IsADirectoryError):
        write_cameras_json(tmp_path, records())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_failed_write_keeps_old_file(tmp_path, monkeypatch):
    path = write_cameras_json(tmp_path / "cams.json", records()[:1])
    before = path.read_bytes()
    with pytest.raises(TypeError):
        write_cameras_json(path, [*records(), "junk"])

    def fail(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="disk full"):
        write_cameras_json(path, records())
    with pytest.raises(OSError, match="disk full"):
        write_cameras_npz(tmp_path / "cams.npz", records())
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["cams.json"]


# -- bare P files ---------------------------------------------------------------------------------------

def test_bare_P_files(tmp_path):
    P = records()[0].camera.P * -3.0
    np.save(tmp_path / "p.npy", P)
    np.savetxt(tmp_path / "p.txt", P)
    np.savetxt(tmp_path / "pc.txt", P, delimiter=",")
    for name in ("p.npy", "p.txt", "pc.txt"):
        np.testing.assert_allclose(P_from_file(tmp_path / name), P, rtol=1e-15)
    cam = wc.Camera.from_P(P_from_file(tmp_path / "p.txt"), 960, 540)
    _, residual = blender_from_camera(cam)
    assert residual < 1e-9


@pytest.mark.parametrize(("name", "content", "match"), [
    ("p.csv", "1 2 3 4", "must be a .npy or .txt file"),
    ("p.txt", "1 2 3\n4 5 6\n7 8 9", r"shape \(3, 4\), got \(3, 3\)"),
    ("p.txt", "1 2 3 4\n2 4 6 8\n0 0 0 1", "rank 3"),
    ("p.txt", "1 2 3 nan\n0 1 0 0\n0 0 1 0", "finite"),
    ("p.txt", "a b c d", "cannot read a 3×4 P"),
    ("p.npy", "not an npy", "cannot read a 3×4 P"),
])
def test_bad_P_files(tmp_path, name, content, match):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(ValueError, match=match):
        P_from_file(path)


def test_pixel_convention_string_is_the_readme_one():
    assert PIXEL_CONVENTION == "top-left corner origin, pixel centres at +0.5"


def test_blender_enum_type_values_are_read_as_their_classes():
    # the format's documentation once showed Blender's "PERSP" / "ORTHO" for "type": such files still read
    doc = dict_from_cameras(records())
    doc["cameras"][0]["type"], doc["cameras"][1]["type"] = "PERSP", "ORTHO"
    got = cameras_from_dict(doc)
    assert [type(r.camera) for r in got] == [wc.Camera, wc.OrthographicCamera, wc.Camera]
    assert_same_records(records(), got)


@pytest.mark.parametrize("ortho", [True, False])
def test_P_contradicting_K_far_from_the_origin_is_refused(tmp_path, ortho):
    """6,400 km from the origin P's entries are ~f·|C|: a P made with cx 5 px off, or (orthographic) a focal
    length 5 % off, was within 1e-9 of them relative and read. Refused now by its disagreement in pixels over
    the image (the file's own P, written by warpcam, still reads: exact to 1e-12)."""
    cls = wc.OrthographicCamera if ortho else wc.Camera
    R = wc.Camera.look_at([0, 0, 0], [1, 0.2, 0.1], [0, 0, 1], wc.K_from_params(1000.0), 640, 480).R
    C = np.array([6.4e6, 1.0e6, 2.0e6])
    cam = cls(wc.K_from_params(1000.0, 1000.0, 320.0, 240.0), R, C, 640, 480, "far")
    write_cameras_json(tmp_path / "c.json", [CameraRecord(cam)])
    np.testing.assert_allclose(read_cameras_json(tmp_path / "c.json")[0].camera.P, cam.P, rtol=1e-12)
    for K_other in (wc.K_from_params(1000.0, 1000.0, 325.0, 240.0), wc.K_from_params(1050.0, 1050.0, 320.0, 240.0)):
        doc = json.loads((tmp_path / "c.json").read_text())
        doc["cameras"][0]["P"] = cls(K_other, R, C, 640, 480).P.tolist()
        (tmp_path / "bad.json").write_text(json.dumps(doc))
        with pytest.raises(ValueError, match=r"cameras\[0\].P disagrees with K, R, C .* px over the image"):
            read_cameras_json(tmp_path / "bad.json")
    doc["cameras"][0]["type"] = ["perspective"]
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"cameras\[0\].type must be one of"):  # "unhashable type" before
        read_cameras_json(tmp_path / "bad.json")
