"""`warpcam solve-attitude` and `warpcam solve-position` through subprocess, on files the other commands write."""

import json
import subprocess
import sys

import numpy as np
import pytest

from warpcam.geometry import Camera, K_from_params, R_from_radec_roll
from warpcam.io.cameras_json import CameraRecord, write_cameras_json
from warpcam.io.images import write_image
from warpcam.nav.wahba import attitude_error_rad

ARCSEC = np.pi / 180 / 3600


def run(*args):
    return subprocess.run([sys.executable, "-m", "warpcam", *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def star_image(tmp_path_factory):
    d = tmp_path_factory.mktemp("stars")
    r = run("stars", "--out", str(d / "s.png"), "--truth", str(d / "t.csv"), "--ra", "250", "--dec", "-40",
            "--roll", "-35", "--device", "cpu")
    assert r.returncode == 0, r.stderr
    return d


def test_solve_attitude_lost_in_space_then_tracking(star_image):
    db, out = star_image / "db.npz", star_image / "r.json"
    r = run("solve-attitude", str(star_image / "s.png"), "--mag-limit", "5.5", "--database", str(db), "--out",
            str(out), "--gain-e-per-adu", str(20000 / 255))
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert doc["status"] == "solved" and doc["mode"] == "lost-in-space" and doc["fov_deg"] == 20.0
    e = attitude_error_rad(np.array(doc["R"]), R_from_radec_roll(250, -40, -35))
    assert np.hypot(e[0], e[1]) < 5 * ARCSEC and abs(e[2]) < 30 * ARCSEC
    assert db.is_file() and len(doc["matches"]) >= 10
    out2 = star_image / "r2.json"
    r = run("solve-attitude", str(star_image / "s.png"), "--mag-limit", "5.5", "--database", str(db),
            "--prior", "250.6", "-40.5", "-34.2", "--out", str(out2))
    assert r.returncode == 0, r.stderr
    doc2 = json.loads(out2.read_text())
    assert doc2["mode"] == "tracking"
    e = attitude_error_rad(np.array(doc2["R"]), R_from_radec_roll(250, -40, -35))
    assert np.hypot(e[0], e[1]) < 5 * ARCSEC
    for prior in (("256", "-30", "-5"), ("70", "40", "145")):  # 11° off and rolled; the opposite sky
        out3 = star_image / "r3.json"
        r = run("solve-attitude", str(star_image / "s.png"), "--mag-limit", "5.5", "--database", str(db),
                "--prior", *prior, "--out", str(out3))
        assert r.returncode == 3, (prior, r.stdout, r.stderr)
        doc3 = json.loads(out3.read_text())
        assert doc3["status"] == "no match" and "R" not in doc3
    for prior, sigma, code in ((("280", "-10", "20"), "30", 0), (("70", "40", "145"), "15", 3)):
        # a loose prior (47 GB of tracking's vote at 90°): lost in space, kept only within the prior's 3σ
        out5 = star_image / "r5.json"
        r = run("solve-attitude", str(star_image / "s.png"), "--mag-limit", "5.5", "--database", str(db),
                "--prior", *prior, "--prior-sigma-deg", sigma, "--out", str(out5))
        assert r.returncode == code, (prior, r.stdout, r.stderr)
        doc5 = json.loads(out5.read_text())
        assert doc5["mode"] == "tracking (lost in space within the prior)"
        if code == 0:
            e = attitude_error_rad(np.array(doc5["R"]), R_from_radec_roll(250, -40, -35))
            assert np.hypot(e[0], e[1]) < 5 * ARCSEC
        else:
            assert doc5["status"] == "no match" and "R" not in doc5
    (star_image / "one.csv").write_text("ra_deg,dec_deg,mag\n10,20,1.0\n11,20,1.5\n12,21,2.0\n13,19,2.5\n")
    for extra, match in ((["--epoch", "2100"], "is for epoch 2026.0, not 2100.0"),
                         (["--catalog", str(star_image / "one.csv")], "built from another catalog")):
        r = run("solve-attitude", str(star_image / "s.png"), "--mag-limit", "5.5", "--database", str(db), *extra,
                "--out", str(star_image / "r6.json"))  # the saved database is not another catalog's or epoch's
        assert r.returncode == 2 and match in r.stderr and not (star_image / "r6.json").exists(), r.stderr
    r = run("solve-attitude", str(star_image / "s.png"), "--database", str(star_image / "s.png"), "--out",
            str(star_image / "r4.json"))
    assert r.returncode == 2 and "not an .npz (zip) archive" in r.stderr and "Traceback" not in r.stderr


def test_help():
    for cmd in ("solve-attitude", "solve-position"):
        r = run(cmd, "--help")
        assert r.returncode == 0 and f"usage: warpcam {cmd}" in r.stdout and "--out" in r.stdout


def test_solve_attitude_too_few_stars_exits_2(tmp_path):
    img = tmp_path / "dark.png"
    write_image(img, np.zeros((256, 256), np.uint8))
    out = tmp_path / "r.json"
    r = run("solve-attitude", str(img), "--fov", "20", "--out", str(out))
    assert r.returncode == 2
    assert "0 star(s) detected" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()
    r = run("solve-attitude", str(img), "--out", str(out))  # no FOV in a foreign image's header
    assert r.returncode == 2 and "--fov" in r.stderr
    r = run("solve-attitude", str(img), "--fov", "20", "--out", str(tmp_path / "r.txt"))
    assert r.returncode == 2 and ".json" in r.stderr
    (tmp_path / "dir.npz").mkdir()
    for bad, match in ((["--prior-sigma-deg", "-1", "--prior", "1", "2", "3"], "must be positive"),
                       (["--prior-sigma-deg", "2"], "applies to tracking"),
                       (["--prior-sigma-deg", "500", "--prior", "1", "2", "3"], "at most 180"),
                       (["--saturation", "0"], "must be positive"), (["--timeout-s", "-1"], "must be positive"),
                       (["--database", str(tmp_path)], "must be an .npz"),
                       (["--database", str(tmp_path / "dir.npz")], "is a directory"),
                       (["--database", str(tmp_path / "db.txt")], "must be an .npz")):
        r = run("solve-attitude", str(img), "--fov", "20", "--out", str(out), *bad)
        assert r.returncode == 2 and match in r.stderr and "Traceback" not in r.stderr, (bad, r.stderr)
        assert not out.exists()


def test_solve_position_from_landmarks(tmp_path):
    rng = np.random.default_rng(0)
    K = K_from_params(1200.0, cx_px=640.0, cy_px=480.0)
    C = np.array([1000.0, -2000.0, 7000.0])
    cam = Camera.look_at(C, [0, 0, 0], [0, 0, 1], K, 1280, 960)
    X = rng.normal(scale=800.0, size=(12, 3))
    p = (X - C) @ cam.R.T @ K.T
    x = p[:, :2] / p[:, 2:]
    cams = tmp_path / "cam.json"
    write_cameras_json(cams, [CameraRecord(Camera(K, cam.R, np.zeros(3), 1280, 960))])  # C unknown
    lm = tmp_path / "lm.csv"
    rows = [",".join(f"{v:.12g}" for v in (*a, *b)) for a, b in zip(x, X, strict=True)]
    lm.write_text("x_px,y_px,X,Y,Z\n" + "\n".join(rows) + "\n")
    out = tmp_path / "pos.json"
    r = run("solve-position", "--camera", str(cams), "--landmarks", str(lm), "--out", str(out))
    assert r.returncode == 0, r.stderr
    np.testing.assert_allclose(json.loads(out.read_text())["C"], C, atol=1e-5)
    bad = tmp_path / "bad.csv"
    bad.write_text("x_px,y_px,X,Y,Z\n1,2,3,4,5\n1,2,x,4,5\n")
    r = run("solve-position", "--camera", str(cams), "--landmarks", str(bad), "--out", str(tmp_path / "p2.json"))
    assert r.returncode == 2 and "line 3" in r.stderr and not (tmp_path / "p2.json").exists()
    for extra, match in ((["--sun", "1", "0", "0"], "apply to --limb"), (["--body", "moon"], "apply to --limb"),
                         (["--max-phase-deg", "90"], "apply to --limb"),
                         (["--sigma-px", "-1"], "must be positive"), (["--sigma-px", "0"], "must be positive")):
        r = run("solve-position", "--camera", str(cams), "--landmarks", str(lm), "--out", str(tmp_path / "p3.json"),
                *extra)
        assert r.returncode == 2 and match in r.stderr and "Traceback" not in r.stderr, (extra, r.stderr)
        assert not (tmp_path / "p3.json").exists()
    r = run("solve-position", "--camera", str(cams), "--limb", str(lm), "--sun", "0", "0", "0", "--out",
            str(tmp_path / "p3.json"))
    assert r.returncode == 2 and "--sun must be a direction" in r.stderr


def test_solve_position_from_a_limb_image(tmp_path):
    from limb_scene import render_ellipsoid
    from scipy.spatial.transform import Rotation

    from warpcam.geometry import WGS84, K_from_fov

    C = np.array([0.6, -0.5, 0.4])
    C *= (WGS84.radii[0] + 7.0e6) / np.linalg.norm(C)
    K = K_from_fov(70.0, 384, 384)
    cam = Camera.look_at(C, [0, 0, 0], [0, 0, 1], K, 384, 384)
    view = -C / np.linalg.norm(C)
    ax = np.cross(view, [0, 0, 1.0])
    sun = Rotation.from_rotvec(ax / np.linalg.norm(ax) * np.radians(50)).apply(-view)
    img = render_ellipsoid(K, cam.R, C, WGS84, sun, 384, 384, supersample=3).astype(np.float32)
    write_image(tmp_path / "earth.exr", img)
    cams = tmp_path / "cam.json"
    write_cameras_json(cams, [CameraRecord(cam)])
    out = tmp_path / "pos.json"
    r = run("solve-position", "--camera", str(cams), "--limb", str(tmp_path / "earth.exr"), "--body", "wgs84",
            "--sun", *(f"{v:.6e}" for v in sun), "--out", str(out))  # -3.861000e-02: a number, not an option
    assert r.returncode == 0, r.stderr
    got = np.array(json.loads(out.read_text())["C"])
    assert np.linalg.norm(got - C) / np.linalg.norm(C) < 1e-3
    r = run("solve-position", "--camera", str(cams), "--limb", str(tmp_path / "earth.exr"), "--sun",
            *map(str, sun), "--max-phase-deg", "30", "--out", str(tmp_path / "p3.json"))
    assert r.returncode == 2 and "phase angle of 50° (> --max-phase-deg 30)" in r.stderr
    assert not (tmp_path / "p3.json").exists()
    r = run("solve-position", "--camera", str(cams), "--limb", str(tmp_path / "earth.exr"), "--out",
            str(tmp_path / "p2.json"))
    assert r.returncode == 2 and "--sun" in r.stderr


def test_solve_attitude_bad_description_fov_names_the_image(tmp_path):
    """An image description's FOV that is no number, or out of range, is blamed on the image (a bare
    "could not convert string to float" before, or on a --fov never given)."""
    img = np.zeros((64, 64), np.uint8)
    for desc, match in (("FOV . deg", "the image description's FOV '.' is not a number"),
                        ("FOV -20 deg", "the image description's FOV is -20.0°, outside [0.5, 90]")):
        write_image(tmp_path / "s.png", img, attributes={"ImageDescription": desc})
        r = run("solve-attitude", str(tmp_path / "s.png"), "--out", str(tmp_path / "a.json"))
        assert r.returncode == 2 and match in r.stderr and "s.png" in r.stderr and "--fov DEG" in r.stderr, r.stderr
    (tmp_path / "lm.csv").write_bytes(b"x_px,y_px,X,Y,Z\n1,2,3,4,\xff\n")
    cam = Camera(K_from_params(500.0), np.eye(3), [0, 0, 0], 64, 64)
    write_cameras_json(tmp_path / "cam.json", [CameraRecord(cam)])
    r = run("solve-position", "--camera", str(tmp_path / "cam.json"), "--landmarks", str(tmp_path / "lm.csv"),
            "--out", str(tmp_path / "p.json"))
    assert r.returncode == 2 and "lm.csv is not UTF-8 text" in r.stderr
