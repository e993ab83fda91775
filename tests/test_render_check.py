"""warpcam's camera model against Cycles itself: every pixel's world position (Position pass) through K[R|t].

Cycles shoots one ray per pixel (1 sample, 0.01 px box filter) through the pixel center ±0.005 px, so a
camera that *is* Blender's maps every Position back to its pixel center to < 0.01 px and reproduces the
Depth pass to < 1e-5 (measured: ~8e-4 px, a fixed sub-pixel offset of the single sample, and ~4e-7).
Renders are 160 × 120 px or smaller: ~0.05 s each on two CPU cores.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from blender_exe import blender, blender_env
from blender_setup import configure_camera

import warpcam as wc
from warpcam.compare import compare_render_dir, read_render_passes, reprojection_check
from warpcam.geometry.blender import blender_from_camera
from warpcam.io.cameras_json import read_cameras_json

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import blender_addon  # noqa: E402
from blender_addon import render_check, scene_io  # noqa: E402

pytestmark = pytest.mark.blender
TOL_PX, TOL_DEPTH = 0.01, 1e-5


def _scene_module():
    spec = importlib.util.spec_from_file_location("warpcam_scene_render_check", REPO / "scenes" / "render_check.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SCENE = _scene_module()


def configure(scene, obj, fit, res, shift, aspect, pct, kind):
    configure_camera(scene, obj, fit, res, shift, aspect, pct, kind, lens_mm=30.0, ortho_scale=14.0,
                     sensor_mm=(36.0, 24.0))


#: Every factor of tests/test_blender_bpy.py's matrix appears, in combinations that change K differently:
#: fit, orientation, shift, pixel aspect (2 : 1.5 and 1 : 2, where AUTO resolves vertical on a landscape
#: image), resolution percentage, orthographic.
CASES = {
    "auto-landscape": ("AUTO", (160, 120), (0.0, 0.0), (1.0, 1.0), 100, "PERSP"),
    "horizontal-portrait-shift": ("HORIZONTAL", (96, 128), (0.1, -0.07), (1.0, 1.0), 100, "PERSP"),
    "vertical-landscape-shift-aspect": ("VERTICAL", (160, 120), (0.1, -0.07), (2.0, 1.5), 100, "PERSP"),
    "auto-portrait-aspect-50pct": ("AUTO", (192, 256), (0.0, 0.05), (2.0, 1.5), 50, "PERSP"),
    "auto-aspect-resolves-vertical": ("AUTO", (120, 100), (-0.05, 0.0), (1.0, 2.0), 100, "PERSP"),
    "ortho-vertical-portrait-shift-50pct": ("VERTICAL", (192, 256), (0.1, -0.07), (1.0, 1.0), 50, "ORTHO"),
    "ortho-horizontal-aspect": ("HORIZONTAL", (160, 120), (0.0, 0.08), (2.0, 1.5), 100, "ORTHO"),
}


@pytest.fixture(scope="module")
def measured():
    """Numbers per case, printed at the end of the module (pytest -s) for the docs."""
    table = {}
    yield table
    for name, row in table.items():
        print(f"{name:40s} {row}")


@pytest.mark.parametrize("case", list(CASES))
def test_dense_check_matrix(case, tmp_path, measured):
    scene, obj = SCENE.build(markers=False)
    configure(scene, obj, *CASES[case])
    report = render_check.compare_camera(bpy.context, obj, tmp_path)
    dense = report["dense"]
    measured[case] = (f"max {dense['reprojection_px']['max']:.2e} p99 {dense['reprojection_px']['p99']:.2e} px, "
                      f"depth {dense['depth_rel']['max']:.1e}, coverage {dense['coverage']:.2f}, "
                      f"render {report['render_seconds']['dense']:.3f} s")
    cam = scene_io.camera_from_bpy(scene, obj)
    assert (dense["width"], dense["height"]) == (cam.width, cam.height)
    assert dense["coverage"] > 0.3 and dense["n_culled"] == 0
    assert dense["reprojection_px"]["max"] < TOL_PX
    assert dense["depth_rel"]["max"] < TOL_DEPTH
    assert report["passed"]


def _render(scene, obj, tmp_path):
    render_check.render_check_dir(bpy.context, obj, tmp_path, markers=False)
    return read_render_passes(tmp_path / "dense.exr")


def test_blender_nerf_recipe_reports_its_true_error(tmp_path):
    """A K with the principal point at the image center (BlenderNeRF ignores lens shift) is off by shift × W."""
    scene, obj = SCENE.build(markers=False)
    configure(scene, obj, "HORIZONTAL", (160, 120), (0.1, -0.07), (1.0, 1.0), 100, "PERSP")
    cam = scene_io.camera_from_bpy(scene, obj)
    K = cam.K.copy()
    K[0, 2], K[1, 2] = cam.width / 2, cam.height / 2
    passes = _render(scene, obj, tmp_path)
    wrong = reprojection_check(passes, wc.Camera(K, cam.R, cam.C, cam.width, cam.height))
    true_error = np.hypot(0.1 * 160, 0.07 * 160)                       # (shift_x W, shift_y W): 19.53 px
    assert not wrong.passed
    for key in ("mean", "max"):
        assert wrong.reprojection_px[key] == pytest.approx(true_error, abs=0.01)
    assert reprojection_check(passes, cam).passed


def _place(scene, cam):
    """Write a warpcam camera into the scene through blender_from_camera + scene_io; returns the object."""
    params, residual = blender_from_camera(cam)
    obj = scene.camera
    scene_io.params_to_bpy(params, scene, obj)
    bpy.context.view_layer.update()
    return obj, residual


def test_wilibus_camera_into_blender(tmp_path):
    """The seed's Wilibus P: K = [[4, 2, 3], [0, 5, 1], [0, 0, 1]] scaled ×25 to a 160 × 120 image.

    Blender has no skew: blender_from_camera drops it and reports the residual. The render then matches the
    skew-free camera exactly, and the skewed one by an error that the residual bounds.
    """
    P = np.array([[3, 2, 4, -2], [3, 4, -1, 3], [-1 / 3, 2 / 3, 2 / 3, 1]])
    K, R, C = wc.KRC_from_P(P)
    np.testing.assert_allclose(K, [[4, 2, 3], [0, 5, 1], [0, 0, 1]], atol=1e-12)
    K_img = np.diag([25.0, 25.0, 1.0]) @ K                                # fx 100, fy 125, skew 50, (75, 25)
    skewed = wc.Camera(K_img, R, C, 160, 120, "Wilibus")
    scene, _ = SCENE.build(markers=False, room=40.0)
    obj, residual = _place(scene, skewed)
    assert residual == pytest.approx(50 * (120 - 25) / 125)                # 38 px over the image
    passes = _render(scene, obj, tmp_path)
    K0 = K_img.copy()
    K0[0, 1] = 0.0
    exact = reprojection_check(passes, wc.Camera(K0, R, C, 160, 120))
    assert exact.coverage == 1.0                                            # inside the room
    assert exact.passed, exact.to_dict()
    off = reprojection_check(passes, skewed)
    assert 0.9 * residual < off.reprojection_px["max"] <= residual + TOL_PX
    assert np.abs(scene_io.camera_from_bpy(scene, obj).K - K0).max() < 1e-4


@pytest.mark.parametrize("seed", [1, 2])
def test_random_P_into_blender(seed, tmp_path):
    """A random finite P (fx ≠ fy, off-center principal point, any scale and sign) → Blender → render."""
    rng = np.random.default_rng(seed)
    fx = rng.uniform(80, 200)
    K = wc.K_from_params(fx, fx * rng.uniform(0.8, 1.25), rng.uniform(60, 100), rng.uniform(40, 80))
    R = wc.R_from_euler(rng.uniform(-np.pi, np.pi, 3) * [1, 0.5, 1], "ZYX")
    C = rng.uniform(-5, 5, 3)
    P = rng.choice([-1, 1]) * rng.uniform(0.1, 10) * (K @ R @ np.hstack([np.eye(3), -C[:, None]]))
    cam = wc.Camera.from_P(P, 160, 120, "Random")
    scene, _ = SCENE.build(markers=False, room=40.0)
    obj, residual = _place(scene, cam)
    assert residual < 1e-9
    report = reprojection_check(_render(scene, obj, tmp_path), cam)
    assert report.coverage == 1.0
    assert report.passed, report.to_dict()


def test_marker_scene_centroids(tmp_path):
    """Emissive spheres (radius 0.3 at 13–20 units: 2–3 px): blob centroids vs the analytic images.

    The centroid estimates the center of the sphere's image ellipse, which perspective moves by up to
    0.03 px from the image of the sphere's center (computed, ``ellipse_offset_px``). Measured with 64
    samples and a 1 px box filter: centroid − ellipse center ≤ 0.009 px (sampling noise on the rim pixels),
    centroid − P X ≤ 0.036 px (mostly that offset). The bounds leave ~2× margin.
    """
    _, obj = SCENE.build(markers=True)
    report = render_check.compare_camera(bpy.context, obj, tmp_path)
    markers = report["markers"]
    assert markers["n_markers_in_view"] == len(SCENE.MARKERS) == markers["n_matched"]
    assert markers["n_spurious"] == 0
    assert markers["error_ellipse_px"]["max"] < 0.025
    assert markers["ellipse_offset_px"]["max"] < 0.035
    assert markers["error_px"]["max"] < 0.06
    assert report["dense"]["reprojection_px"]["max"] < TOL_PX and report["passed"]
    assert {p.name for p in tmp_path.iterdir()} >= {"report.json", "error_heatmap.png", "markers.png", "dense.exr",
                                                    "markers.exr", "inputs.json"}
    # the same folder again, without markers: no file of the first run is left beside the second's
    render_check.render_check_dir(bpy.context, obj, tmp_path, markers=False)
    again = render_check.compare_module().compare_render_dir(tmp_path)
    assert again["markers"] is None and "markers" not in again["files"]
    assert {p.name for p in tmp_path.iterdir()} == {"report.json", "error_heatmap.png", "dense.exr", "inputs.json"}
    print("markers", json.dumps({k: markers[k] for k in ("error_px", "error_ellipse_px", "ellipse_offset_px")}),
          "render s", report["render_seconds"])


def test_operator_reports_and_restores_settings(tmp_path):
    scene, obj = SCENE.build(markers=False)
    render, ims = scene.render, scene.render.image_settings
    try:
        render.engine = "BLENDER_EEVEE"
    except TypeError:                                   # Blender 4.2–4.5 name it EEVEE Next
        render.engine = "BLENDER_EEVEE_NEXT"
    scene.cycles.samples, render.filepath = 77, "//frames/"
    render.resolution_x, render.resolution_y = 80, 60
    before = (render.engine, scene.cycles.samples, render.filepath, ims.file_format, ims.color_depth,
              scene.cycles.filter_width, obj.data.dof.use_dof, scene.view_layers[0].use_pass_position)
    blender_addon.register()
    try:
        bpy.context.view_layer.objects.active = obj
        with bpy.context.temp_override(object=obj):
            assert bpy.ops.warpcam.compare_render(directory=str(tmp_path)) == {"FINISHED"}
        summary = render_check.LAST_SUMMARY[obj.name]
        assert summary.startswith("max ") and summary.endswith("PASS")
        assert json.loads((tmp_path / "report.json").read_text())["passed"]
    finally:
        blender_addon.unregister()
    after = (render.engine, scene.cycles.samples, render.filepath, ims.file_format, ims.color_depth,
             scene.cycles.filter_width, obj.data.dof.use_dof, scene.view_layers[0].use_pass_position)
    assert after == before


def test_headless_compare_subcommand(tmp_path):
    scene, obj = SCENE.build(markers=False)
    configure(scene, obj, "VERTICAL", (160, 120), (0.1, -0.07), (2.0, 1.5), 50, "PERSP")
    obj.name = "Cam"
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    env = {**os.environ, "PYTHONWARNINGS": "error"}
    run = subprocess.run([sys.executable, str(REPO / "blender_addon" / "headless.py"), "compare", str(blend), "--out",
                          str(tmp_path / "report"), "--camera", "Cam", "--frame", "3"],
                         capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 0, run.stderr
    assert "Cam frame 3: max" in run.stdout and "PASS" in run.stdout
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert (report["camera"], report["frame"], report["dense"]["width"]) == ("Cam", 3, 80)
    run = subprocess.run([sys.executable, str(REPO / "blender_addon" / "headless.py"), "compare", str(blend), "--out",
                          str(tmp_path / "r2"), "--camera", "Nope"], capture_output=True, text=True, env=env,
                         check=False)
    assert run.returncode == 1 and "no camera object named 'Nope'" in run.stderr


@pytest.mark.blender_binary
def test_blender_binary_export_and_compare(tmp_path):
    """Debian's ``blender`` (3.4, system Python with NumPy only): build the scene, export, render for the check.

    The .blend is written by the binary (Blender 5.0 files do not open in 3.4). Its export must equal what
    the bpy module reads from the same file, and its render must pass the check run here.
    """
    blend = tmp_path / "scene34.blend"
    build = subprocess.run([blender(), "-b", "--python-exit-code", "1", "-P", str(REPO / "scenes" / "render_check.py"),
                            "--", "--out", str(blend)], capture_output=True, text=True, env=blender_env(), check=False)
    assert build.returncode == 0, build.stdout + build.stderr
    headless = str(REPO / "blender_addon" / "headless.py")
    base = [blender(), "-b", str(blend), "--python-exit-code", "1", "-P", headless, "--"]
    exp = subprocess.run([*base, "export", "--out", str(tmp_path / "cams.json"), "--cameras", "all"],
                         capture_output=True, text=True, env=blender_env(), check=False)
    assert exp.returncode == 0, exp.stdout + exp.stderr
    cmp = subprocess.run([*base, "compare", "--render-only", "--out", str(tmp_path / "r34")],
                         capture_output=True, text=True, env=blender_env(), check=False)
    assert cmp.returncode == 0, cmp.stdout + cmp.stderr
    version = bpy.app.version_string
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    (mine,) = scene_io.records_from_scene(bpy.context, [bpy.data.objects["Camera"]])
    (theirs,) = read_cameras_json(tmp_path / "cams.json")
    for a, b in ((mine.camera.K, theirs.camera.K), (mine.camera.R, theirs.camera.R), (mine.camera.C, theirs.camera.C)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    report34 = compare_render_dir(tmp_path / "r34")
    assert report34["blender_version"].startswith("3.4") and report34["blender_version"] != version
    assert report34["passed"], report34["dense"]
    assert report34["markers"]["n_matched"] == len(SCENE.MARKERS)
    report50 = render_check.compare_camera(bpy.context, bpy.data.objects["Camera"], tmp_path / "r50")
    assert report50["passed"]
    assert report34["dense"]["coverage"] == pytest.approx(report50["dense"]["coverage"], abs=0.01)


def test_layers_stereo_and_markers_not_rendered(tmp_path):
    """A second view layer (Blender writes every layer in use into the EXR), stereo (it writes dense_L/_R.exr) and
    markers that the render does not show — one in a collection hidden from renders, one behind a wall: the
    check renders the one layer, mono, passes with the hidden markers reported as hidden, and restores the
    scene's settings."""
    scene, obj = SCENE.build(markers=True)
    second = scene.view_layers.new("Second")
    second.use_pass_position = second.use_pass_z = True
    scene.render.use_multiview = True
    markers = sorted((o for o in scene.objects if render_check.MARKER_RADIUS_PROP in o.keys()), key=lambda o: o.name)
    hidden = bpy.data.collections.new("Hidden")
    scene.collection.children.link(hidden)
    for coll in list(markers[0].users_collection):
        coll.objects.unlink(markers[0])
    hidden.objects.link(markers[0])
    hidden.hide_render = True
    cam = scene_io.camera_from_bpy(scene, obj)
    target = np.array(markers[1].matrix_world.translation)
    wall = bpy.data.objects.new("Wall", SCENE.uv_sphere_mesh("Wall", 1.0, 16, 8))
    scene.collection.objects.link(wall)
    wall.location = (cam.C + 0.6 * (target - cam.C)).tolist()  # between the camera and marker 1
    wall.scale = (0.4, 0.4, 0.4)
    report = render_check.compare_camera(bpy.context, obj, tmp_path)
    m = report["markers"]
    assert report["passed"], report["dense"]
    assert m["n_unmatched"] == 0 and m["n_hidden"] == 1 and m["n_matched"] == m["n_markers_in_view"] >= 3
    assert m["n_markers_in_view"] + m["n_hidden"] == len(markers) - 1  # the render-hidden one is not a marker
    assert scene.render.use_multiview and second.use and scene.view_layers[0].use  # put back
