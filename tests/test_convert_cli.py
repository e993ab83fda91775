"""``warpcam convert`` between every pair of formats, ``warpcam project`` on any camera file, and bad input."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest
from camera_format_cases import assert_same_P, random_camera

import warpcam as wc
from warpcam.cli import main
from warpcam.io import CameraRecord, read_cameras, read_cameras_json, write_cameras_json

TARGETS = {  # format → output name
    "warpcam": "out.json", "colmap": "sparse_txt", "colmap-bin": "sparse_bin", "nerf": "transforms.json",
    "bop": "scene_camera.json",
}


def _records(n=3, seed=31):
    rng = np.random.default_rng(seed)
    return [CameraRecord(random_camera(rng, f"cam{i}.png", width=800, height=600), frame=i + 1) for i in range(n)]


def _run(capfd, *argv):
    rc = main([str(a) for a in argv])
    out, err = capfd.readouterr()
    return rc, out, err


@pytest.mark.parametrize("fmt", sorted(TARGETS))
def test_convert_to_and_back(tmp_path, capfd, fmt):
    records = _records()
    src = write_cameras_json(tmp_path / "cams.json", records)
    out = tmp_path / TARGETS[fmt]
    extra = ["--to", fmt] if fmt.startswith("colmap") else []
    rc, _, err = _run(capfd, "convert", src, out, *extra)
    assert rc == 0, err
    back = tmp_path / "back.json"
    rc, _, err = _run(capfd, "convert", out, back)                      # the input format is guessed
    assert rc == 0, err
    for a, b in zip(read_cameras_json(back), records, strict=True):
        assert_same_P(a.camera, b.camera, rtol=1e-12)


def test_chain_through_every_format(tmp_path, capfd):
    """warpcam → COLMAP text → COLMAP binary → NeRF → BOP → OpenCV (one camera) → warpcam: the same P."""
    (rec,) = _records(1, seed=32)
    path = write_cameras_json(tmp_path / "a.json", [rec])
    chain = [("m1", "colmap"), ("m2", "colmap-bin"), ("transforms.json", None), ("scene_camera.json", None),
             ("calib.yml", None), ("calib.json", "opencv"), ("z.json", "warpcam")]
    for name, fmt in chain:
        nxt = tmp_path / name
        rc, _, err = _run(capfd, "convert", path, nxt, *(["--to", fmt] if fmt else []))
        assert rc == 0, err
        path = nxt
    (back,) = read_cameras(path)
    assert_same_P(back.camera, rec.camera, rtol=1e-12)


def test_camera_selection_and_opencv_single(tmp_path, capfd):
    src = write_cameras_json(tmp_path / "cams.json", _records())
    rc, _, err = _run(capfd, "convert", src, tmp_path / "calib.yml")
    assert rc == 2 and "holds one camera, got 3" in err
    assert not (tmp_path / "calib.yml").exists()
    rc, _, err = _run(capfd, "convert", src, tmp_path / "calib.yml", "--camera", "cam1.png")
    assert rc == 0, err
    assert read_cameras(tmp_path / "calib.yml")[0].camera.name == "cam1.png"
    rc, _, err = _run(capfd, "convert", src, tmp_path / "x.yml", "--camera", "nope")
    assert rc == 2 and "no camera named 'nope'" in err and "'cam1.png'" in err
    rc, _, err = _run(capfd, "convert", src, tmp_path / "x.json", "--camera", "cam1.png", "--camera", "nope")
    assert rc == 2 and "no camera named 'nope'" in err  # one unknown name among known ones is not dropped
    assert not (tmp_path / "x.json").exists()
    rc, _, err = _run(capfd, "convert", src, tmp_path / "t.json", "--to", "nerf", "--world-unit-mm", "5")
    assert rc == 2 and "--world-unit-mm applies to BOP" in err and not (tmp_path / "t.json").exists()


def test_bop_world_unit(tmp_path, capfd):
    src = write_cameras_json(tmp_path / "cams.json", _records(1))
    rc, _, err = _run(capfd, "convert", src, tmp_path / "scene_camera.json", "--world-unit-mm", "1")
    assert rc == 0, err
    C = read_cameras_json(src)[0].camera.C
    t_mm = np.array(json.loads((tmp_path / "scene_camera.json").read_text())["1"]["cam_t_w2c"])
    R = read_cameras_json(src)[0].camera.R
    np.testing.assert_allclose(t_mm, -R @ C, rtol=1e-12)                  # 1 mm per world unit: t unscaled
    rc, _, err = _run(capfd, "convert", tmp_path / "scene_camera.json", tmp_path / "b.json", "--world-unit-mm", "1")
    assert rc == 0, err
    np.testing.assert_allclose(read_cameras_json(tmp_path / "b.json")[0].camera.C, C, rtol=1e-12)


def test_project_reads_any_format(tmp_path, capfd):
    """`warpcam project` gives the same visible set from the warpcam JSON, a COLMAP model and transforms.json."""
    records = _records(2, seed=33)
    src = write_cameras_json(tmp_path / "cams.json", records)
    rng = np.random.default_rng(0)
    from camera_format_cases import points_in_front

    pts = np.vstack([points_in_front(r.camera, 500, rng) for r in records])
    np.save(tmp_path / "pts.npy", pts)
    assert _run(capfd, "convert", src, tmp_path / "sparse", "--to", "colmap-bin")[0] == 0
    assert _run(capfd, "convert", src, tmp_path / "transforms.json")[0] == 0
    results = []
    for cams in (src, tmp_path / "sparse", tmp_path / "transforms.json"):
        out = tmp_path / f"vis_{cams.stem}.npz"
        rc, _, err = _run(capfd, "project", tmp_path / "pts.npy", cams, "--out", out, "--device", "cpu")
        assert rc == 0, err
        with np.load(out) as z:
            results.append({k: z[k] for k in ("camera_index", "point_index", "uv")})
    for other in results[1:]:
        np.testing.assert_array_equal(other["point_index"], results[0]["point_index"])
        np.testing.assert_allclose(other["uv"], results[0]["uv"], atol=1e-5)   # float32 engine output
    assert len(results[0]["point_index"]) > 100


IDENTITY = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"


@pytest.mark.parametrize(("files", "src", "match"), [
    ({"sparse/cameras.txt": "1 PINHOLE 64 64 1 1 1 1\n", "sparse/images.txt": "# x\n1 1 0 0 0 0 0 1 1\n"}, "sparse",
     r"images\.txt:2: an image line needs"),
    ({"transforms.json": '{"w": 64, "h": 64, "fl_x": 50, "frames": [{"file_path": "a"}]}'}, "transforms.json",
     r"transforms\.json: frames\[0\] is missing key 'transform_matrix'"),
    ({"transforms.json": '{"w": 64, "frames": [{"file_path": "a", "transform_matrix": ' + IDENTITY + '}]}'},
     "transforms.json", r"transforms\.json: frames\[0\] has no image size: key 'h' is missing"),
    ({"calib.yml": "%YAML:1.0\n---\nimage_width: 64\nimage_height: 64\ncamera_matrix: [ 1, 0, 1, 0, 1, 1, 0, 0 ]\n"},
     "calib.yml", r"calib\.yml: camera_matrix must be 3×3, got 8 numbers"),
    ({"scene_camera.json": '{"0": {"cam_K": [1, 0, 1, 0, 1, 1, 0, 0, 1], "cam_R_w2c": [1, 0, 0, 0, 1, 0, 0, 0, NaN]}}'},
     "scene_camera.json", r"scene_camera\.json: 0\.cam_R_w2c\[8\] is NaN, not a finite number"),
    ({"cams.json": '{"cameras": []'}, "cams.json", r"cams\.json: line 1 column \d+: not valid JSON"),
    ({"cams.json": '{"something": 1}'}, "cams.json", r"cams\.json: not a camera file warpcam knows"),
    ({"empty/": None}, "empty", r"empty is a directory without a COLMAP model"),
])
def test_bad_input_exits_2_naming_file_and_place(tmp_path, capfd, files, src, match):
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        if text is not None:
            (tmp_path / name).write_text(text)
        else:
            (tmp_path / name).mkdir(exist_ok=True)
    rc, _, err = _run(capfd, "convert", tmp_path / src, tmp_path / "out.json")
    assert rc == 2
    assert err.startswith("warpcam convert: error: ") and "Traceback" not in err
    assert re.search(match, err), err
    assert not (tmp_path / "out.json").exists()


def test_refusals_write_nothing(tmp_path, capfd):
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0), np.eye(3), [0, 0, 0], 64, 64, "o")
    src = write_cameras_json(tmp_path / "o.json", [CameraRecord(ortho)])
    for out, extra in ((tmp_path / "sparse", ["--to", "colmap"]), (tmp_path / "transforms.json", []),
                       (tmp_path / "scene_camera.json", [])):
        rc, _, err = _run(capfd, "convert", src, out, *extra)
        assert rc == 2 and "is orthographic" in err
        assert not out.exists()
    rc, _, err = _run(capfd, "convert", src, tmp_path / "sparse")
    assert rc == 2 and "give one of" in err and "colmap or colmap-bin" in err
    rc, _, err = _run(capfd, "convert", src, src)
    assert rc == 2 and "is the input" in err
    rc, _, err = _run(capfd, "convert", tmp_path / "missing.json", tmp_path / "x.json")
    assert rc == 2 and "missing.json does not exist" in err


def test_subprocess_exit_code(tmp_path):
    (tmp_path / "transforms.json").write_text('{"frames": 3}')
    run = subprocess.run([sys.executable, "-m", "warpcam", "convert", str(tmp_path / "transforms.json"),
                          str(tmp_path / "o.json")], capture_output=True, text=True, check=False)
    assert run.returncode == 2
    assert "transforms.json: key 'frames' must be a non-empty list, got 3" in run.stderr
    assert "Traceback" not in run.stderr
