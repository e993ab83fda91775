"""The command line through subprocess: exit codes and outputs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest


def run(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "warpcam", *args], capture_output=True, text=True,
                          input=stdin, timeout=120)


def test_demo_prints_wilibus_and_focal_example():
    r = run("demo", "--quick")
    assert r.returncode == 0, r.stderr
    assert "[ 1.033333 -1.416667  0.433333]" in r.stdout  # corrected center 31/30, −17/12, 13/30
    assert "OUTSIDE the sensor" in r.stdout and r.stdout.count("inside") == 5


def test_decompose_json_from_stdin():
    P = np.array([[3, 2, 4, -2], [3, 4, -1, 3], [-1 / 3, 2 / 3, 2 / 3, 1]]) * -4
    r = run("decompose", "-", "--json", stdin=json.dumps({"P": P.tolist()}))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    np.testing.assert_allclose(d["K"], [[4, 2, 3], [0, 5, 1], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(d["C"], [31 / 30, -17 / 12, 13 / 30], atol=1e-12)
    np.testing.assert_allclose(d["euler_xyz_extrinsic_deg"], [45, np.degrees(np.arcsin(1 / 3)), 45], atol=1e-9)


def test_decompose_bad_input_exits_2_with_message():
    r = run("decompose", "1 2 3")
    assert r.returncode == 2
    assert "shape (3, 4)" in r.stderr and r.stdout == ""
    r = run("decompose", "0 0 0 0 0 0 0 0 0 0 0 0")
    assert r.returncode == 2 and "rank 3" in r.stderr


def test_help_for_every_command():
    for cmd in ([], ["demo"], ["decompose"], ["stars"], ["terrain"], ["project"]):
        r = run(*cmd, "--help")
        assert r.returncode == 0 and "usage: warpcam" in r.stdout


def test_stars_writes_image_and_truth(tmp_path):
    out, truth = tmp_path / "s.png", tmp_path / "t.csv"
    r = run("stars", "--catalog", "synthetic", "--synthetic-n", "20000", "--width", "256", "--height", "192",
            "--out", str(out), "--truth", str(truth), "--device", "cpu", "--read-noise-e", "0", "--no-shot-noise",
            "--dark-current-e-s", "0")
    assert r.returncode == 0, r.stderr
    img = oiio_read(out)
    assert img.shape == (192, 256) and img.dtype == np.uint8
    rows = np.loadtxt(truth, delimiter=",", skiprows=1, ndmin=2)
    assert len(rows) > 5 and str(len(rows)) in r.stdout
    # every true centroid of a star whose brightest pixel (≥ 5 % of its flux for σ = 1.1 px) reaches one ADU
    # (full well 20,000 e over 255 codes) sits on a lit pixel of the noise-free image
    x, y = rows[:, 0].astype(int), rows[:, 1].astype(int)
    bright = 0.05 * rows[:, 4] > 20_000 / 255
    assert bright.sum() > 3 and np.all(img[y[bright], x[bright]] > 0)


def test_stars_truth_keeps_ids_beyond_2_to_the_53(tmp_path):
    """Gaia DR3 source_ids are int64 above 2⁵³: the truth CSV writes them exactly (they went through float64)."""
    ids = [5853498713190525696, 4472832130942575872, 9007199254740993, 12345]
    cat = tmp_path / "gaia.csv"
    cat.write_text("ra_deg,dec_deg,mag,id\n" + "".join(f"{83.8 + 0.2 * i},{-1.2},5.0,{n}\n"
                                                      for i, n in enumerate(ids)))
    truth = tmp_path / "t.csv"
    r = run("stars", "--catalog", str(cat), "--out", str(tmp_path / "s.png"), "--truth", str(truth), "--device",
            "cpu", "--width", "256", "--height", "256")
    assert r.returncode == 0, r.stderr
    rows = [line.split(",") for line in truth.read_text().splitlines()[1:]]
    assert sorted(int(row[3]) for row in rows) == sorted(ids)


def test_stars_bad_catalog_path_writes_nothing(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("ra_deg,dec_deg\n1,2\n")  # no mag column
    out = tmp_path / "s.png"
    r = run("stars", "--catalog", str(bad), "--out", str(out), "--device", "cpu")
    assert r.returncode == 2 and "mag" in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [bad]


def test_terrain_writes_png_and_depth(tmp_path):
    r = run("terrain", "--size", "256", "--width", "160", "--height", "90", "--out", str(tmp_path), "--device", "cpu")
    assert r.returncode == 0, r.stderr
    png, depth = oiio_read(tmp_path / "moon.png"), oiio_read(tmp_path / "moon_depth.exr")
    assert png.shape == (90, 160) and depth.shape == (90, 160) and depth.dtype == np.float32
    ground = np.isfinite(depth)
    assert 0.2 < ground.mean() < 0.9  # sky above the limb, terrain below
    assert np.all(depth[ground] > 90e3)  # nothing closer than the 100 km altitude
    assert ground[-1].all() and not ground[0].any()


def test_project_command_matches_engine(tmp_path):
    import warpcam as wc
    from warpcam.io.cameras_json import CameraRecord, write_cameras_json

    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 3))
    np.save(tmp_path / "pts.npy", X)
    cams = [wc.Camera.look_at([0, -6, 1], [0, 0, 0], [0, 0, 1], wc.K_from_fov(50, 64, 48), 64, 48, name="a"),
            wc.Camera.look_at([5, 0, 0], [0, 0, 0], [0, 0, 1], wc.K_from_fov(40, 32, 32), 32, 32, name="b")]
    write_cameras_json(tmp_path / "cams.json", [CameraRecord(c) for c in cams])
    r = run("project", str(tmp_path / "pts.npy"), str(tmp_path / "cams.json"), "--out", str(tmp_path / "v.npz"),
            "--device", "cpu")
    assert r.returncode == 0, r.stderr
    got = np.load(tmp_path / "v.npz")
    for m, cam in enumerate(cams):
        uv = wc.project_points(cam.P, X)
        d = wc.depth_from_P(cam.P, X)
        vis = (d > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < cam.width) & (uv[:, 1] >= 0) & (uv[:, 1] < cam.height)
        sel = got["camera_index"] == m
        np.testing.assert_array_equal(got["point_index"][sel], np.nonzero(vis)[0])
        np.testing.assert_allclose(got["uv"][sel], uv[vis], atol=1e-3)
    r = run("project", str(tmp_path / "pts.npy"), str(tmp_path / "cams.json"), "--out", str(tmp_path / "v.csv"),
            "--camera", "b", "--device", "cpu")
    assert r.returncode == 0, r.stderr
    rows = np.loadtxt(tmp_path / "v.csv", delimiter=",", skiprows=1, ndmin=2)
    assert set(rows[:, 0].astype(int)) <= {0} and len(rows) == (got["camera_index"] == 1).sum()


def test_project_bad_inputs(tmp_path):
    (tmp_path / "cams.json").write_text('{"format": "other", "pixel_convention": "x", "cameras": []}')
    np.save(tmp_path / "pts.npy", np.zeros((3, 3)))
    r = run("project", str(tmp_path / "pts.npy"), str(tmp_path / "cams.json"), "--out", str(tmp_path / "v.npz"))
    assert r.returncode == 2 and "format" in r.stderr and not (tmp_path / "v.npz").exists()
    r = run("project", str(tmp_path / "pts.txt"), str(tmp_path / "cams.json"), "--out", str(tmp_path / "v.npz"))
    assert r.returncode == 2 and "error" in r.stderr


def oiio_read(path):
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    a = inp.read_image(inp.spec().format)
    inp.close()
    return a[..., 0] if a.ndim == 3 and a.shape[2] == 1 else a


@pytest.mark.blender
def test_compare_command_renders_and_passes(tmp_path):
    repo = Path(__file__).resolve().parents[1]
    blend = tmp_path / "scene.blend"
    build = subprocess.run([sys.executable, str(repo / "scenes" / "render_check.py"), "--out", str(blend),
                            "--no-markers"], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    r = run("compare", str(blend), "--no-markers", "--out", str(tmp_path / "report"))
    assert r.returncode == 0, r.stdout + r.stderr
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["passed"] and report["dense"]["reprojection_px"]["max"] < 0.01
    assert (tmp_path / "report" / "error_heatmap.png").exists()
    r = run("compare", str(tmp_path / "missing.blend"), "--out", str(tmp_path / "r2"))
    assert r.returncode == 2 and "missing.blend does not exist" in r.stderr and not (tmp_path / "r2").exists()


def test_terrain_from_a_16bit_heightmap_and_a_bad_one(tmp_path):
    import OpenImageIO as oiio

    yy, xx = np.mgrid[0:128, 0:128]
    data = (32767 + 30000 * np.sin(xx / 9.0) * np.cos(yy / 7.0)).astype(np.uint16)
    png = tmp_path / "h.png"
    out = oiio.ImageOutput.create(str(png))
    out.open(str(png), oiio.ImageSpec(128, 128, 1, "uint16"))
    out.write_image(data[..., None])
    out.close()
    r = run("terrain", "--heightmap", str(png), "--height-scale-m", "2000", "--width", "96", "--height", "54",
            "--out", str(tmp_path / "o"), "--device", "cpu")
    assert r.returncode == 0, r.stderr
    depth = oiio_read(tmp_path / "o" / "moon_depth.exr")
    assert np.isfinite(depth).any() and np.all(depth[np.isfinite(depth)] > 90e3)
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"\x89PNG broken")
    r = run("terrain", "--heightmap", str(bad), "--out", str(tmp_path / "o2"), "--device", "cpu")
    assert r.returncode == 2 and "cannot read height map" in r.stderr
    assert not (tmp_path / "o2").exists()
