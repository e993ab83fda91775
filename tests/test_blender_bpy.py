"""The add-on against Blender itself: every camera is checked with Blender's own ``world_to_camera_view``.

``world_to_camera_view`` (bpy_extras) gives normalised (x, y) with the origin bottom-left; in warpcam's
pixels ``u = x·W``, ``v = (1 − y)·H``. mathutils works in float32, hence the 0.02 px tolerance (the
measured errors are below 1e-3 px).
"""

import importlib.util
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from blender_setup import configure_camera
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import warpcam as wc
from warpcam.geometry.blender import BlenderCameraParams, blender_from_camera, camera_from_blender
from warpcam.io.cameras_json import CameraRecord, read_cameras_json

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import blender_addon  # noqa: E402
from blender_addon import operators, scene_io  # noqa: E402

pytestmark = pytest.mark.blender
TOL_PX = 0.02


@pytest.fixture
def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def add_camera(scene, name="Cam", location=(1.0, -8.0, 2.0), rotation=(1.3, 0.1, 0.3), scale=(2.0, 2.0, 2.0)):
    obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    scene.collection.objects.link(obj)
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    bpy.context.view_layer.update()
    return obj


def points_in_front(cam, n=40, seed=0):
    """World points spread over (and beyond) the view, 2–30 units in front (depth along +z_cam)."""
    rng = np.random.default_rng(seed)
    uv = rng.uniform(-0.2, 1.2, (n, 2)) * [cam.width, cam.height]
    depth = rng.uniform(2.0, 30.0, n)
    if isinstance(cam, wc.OrthographicCamera):
        K = cam.K
        y = (uv[:, 1] - K[1, 2]) / K[1, 1]
        xc = np.column_stack([(uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0], y, depth])
    else:
        rays = np.linalg.solve(cam.K, np.column_stack([uv, np.ones(n)]).T).T
        xc = rays * depth[:, None]
    return xc @ cam.R + cam.C


def project(cam, X):
    """warpcam pixels: P X for a finite camera, the affine P for an orthographic one."""
    return wc.project_points(cam.P, X)


def oracle(scene, obj, X, width, height):
    """Blender's pixels of world points X (N, 3) through camera object ``obj``."""
    out = []
    for x in X:
        ndc = world_to_camera_view(scene, obj, Vector(x.tolist()))
        assert ndc.z > 0
        out.append((ndc.x * width, (1.0 - ndc.y) * height))
    return np.array(out)


def max_error(scene, obj, cam, seed=0):
    X = points_in_front(cam, seed=seed)
    return np.abs(project(cam, X) - oracle(scene, obj, X, cam.width, cam.height)).max()


MATRIX = list(itertools.product(
    ["AUTO", "HORIZONTAL", "VERTICAL"],
    [(1920, 1080), (1080, 1920)],
    [(0.0, 0.0), (0.1, -0.07)],
    [(1.0, 1.0), (2.0, 1.5)],
    [100, 50],
    ["PERSP", "ORTHO"],
))


def configure(scene, obj, fit, res, shift, aspect, pct, kind):
    configure_camera(scene, obj, fit, res, shift, aspect, pct, kind, lens_mm=35.0, ortho_scale=7.0,
                     sensor_mm=(36.0, 20.0))


@pytest.mark.parametrize(("fit", "res", "shift", "aspect", "pct", "kind"), MATRIX,
                         ids=["-".join(map(str, m)).replace(" ", "") for m in MATRIX])
def test_matrix_against_world_to_camera_view(scene, fit, res, shift, aspect, pct, kind):
    obj = add_camera(scene)
    configure(scene, obj, fit, res, shift, aspect, pct, kind)
    cam = scene_io.camera_from_bpy(scene, obj)
    assert isinstance(cam, wc.OrthographicCamera if kind == "ORTHO" else wc.Camera)
    assert (cam.width, cam.height) == (res[0] * pct // 100, res[1] * pct // 100)
    assert max_error(scene, obj, cam) < TOL_PX


def test_params_read_from_bpy(scene):
    obj = add_camera(scene)
    configure(scene, obj, "VERTICAL", (1080, 1920), (0.1, -0.07), (2.0, 1.5), 50, "PERSP")
    p = scene_io.params_from_bpy(scene, obj)
    assert (p.sensor_fit, p.type, p.resolution_x, p.resolution_y, p.resolution_percentage) == (
        "VERTICAL", "PERSP", 1080, 1920, 50)
    assert (p.lens_mm, p.sensor_height_mm, p.pixel_aspect_x, p.pixel_aspect_y) == (35.0, 20.0, 2.0, 1.5)
    np.testing.assert_allclose(p.matrix_world, np.array(obj.matrix_world), rtol=0, atol=0)
    cam = camera_from_blender(p)
    R, C = cam.R, cam.C
    np.testing.assert_allclose(C, obj.location, atol=1e-6)
    # the principal axis is the object's local −Z in the world
    minus_z = np.array(obj.matrix_world.to_3x3().normalized() @ Vector((0, 0, -1)))
    np.testing.assert_allclose(R[2], minus_z, atol=1e-6)


def test_not_a_camera(scene):
    empty = bpy.data.objects.new("Empty", None)
    scene.collection.objects.link(empty)
    with pytest.raises(ValueError, match="'Empty' is not a camera object"):
        scene_io.params_from_bpy(scene, empty)
    pano = add_camera(scene, "Pano")
    pano.data.type = "PANO"
    with pytest.raises(ValueError, match="panoramic camera has no K"):
        scene_io.params_from_bpy(scene, pano)


def animate(scene, obj):
    """Keyframed orbit: location, rotation, lens and shift change over frames 1–50."""
    for frame, (loc, rot, lens, shift) in {
        1: ((0.0, -10.0, 2.0), (1.4, 0.0, 0.0), 30.0, 0.0),
        25: ((7.0, -7.0, 4.0), (1.2, 0.1, 0.8), 55.0, 0.12),
        50: ((10.0, 0.0, 3.0), (1.3, -0.1, 1.57), 80.0, -0.05),
    }.items():
        obj.location, obj.rotation_euler, obj.data.lens, obj.data.shift_x = loc, rot, lens, shift
        obj.keyframe_insert("location", frame=frame)
        obj.keyframe_insert("rotation_euler", frame=frame)
        obj.data.keyframe_insert("lens", frame=frame)
        obj.data.keyframe_insert("shift_x", frame=frame)
    scene.frame_start, scene.frame_end = 1, 50
    scene.frame_set(10)


def test_animated_camera_50_frames(scene):
    obj = add_camera(scene, scale=(1.0, 1.0, 1.0))
    configure(scene, obj, "AUTO", (1280, 720), (0.0, 0.03), (1.0, 1.0), 100, "PERSP")
    animate(scene, obj)
    records = scene_io.records_from_scene(bpy.context, [obj], range(1, 51))
    assert scene.frame_current == 10                                        # restored
    assert [r.frame for r in records] == list(range(1, 51))
    assert len({round(r.camera.K[0, 0], 6) for r in records}) == 50         # lens animated every frame
    assert len({tuple(np.round(r.camera.C, 6)) for r in records}) == 50
    for rec in records:
        scene.frame_set(rec.frame)
        assert max_error(scene, obj, rec.camera, seed=rec.frame) < TOL_PX
    scene.frame_set(10)


def test_import_round_trip_matrix(scene):
    """Params read from Blender → a new Blender camera (apply_import) → the same pixels."""
    src = add_camera(scene, "Src")
    for case in MATRIX[::5]:
        configure(scene, src, *case)
        params = scene_io.params_from_bpy(scene, src)
        cam = camera_from_blender(params, "Copy")
        plan, residual, _ = scene_io.plan_import([CameraRecord(cam, None, params)])
        (obj,), notes = scene_io.apply_import(scene, plan)
        assert obj.name == "Copy" and residual == 0.0 and notes == []
        assert max_error(scene, obj, cam) < TOL_PX
        assert max_error(scene, obj, scene_io.camera_from_bpy(scene, obj)) < TOL_PX


@pytest.mark.parametrize("orthographic", [False, True])
def test_warpcam_camera_into_blender(scene, orthographic):
    """A K Blender's UI never makes directly (fx ≠ fy, off-center, portrait) goes in through blender_from_camera."""
    K = wc.K_from_params(2100.0, 1700.0, 333.0, 1111.0) if not orthographic else wc.K_from_params(90, 120, 250, 700)
    cls = wc.OrthographicCamera if orthographic else wc.Camera
    cam = cls(K, wc.R_from_euler([0.4, -0.3, 1.2], "ZYX"), [3.0, -2.0, 5.0], 720, 1280, "W")
    plan, residual, _ = scene_io.plan_import([CameraRecord(cam)])
    (obj,), _ = scene_io.apply_import(scene, plan)
    assert residual == 0.0
    assert max_error(scene, obj, cam) < TOL_PX


def test_skewed_camera_residual_bounds_blender_error(scene):
    K = wc.K_from_params(1500.0, 1500.0, 640.0, 360.0, skew_px=2.0)
    cam = wc.Camera(K, np.eye(3), [0.0, 0.0, -10.0], 1280, 720, "S")
    plan, residual, _ = scene_io.plan_import([CameraRecord(cam)], max_residual_px=1.0)
    (obj,), _ = scene_io.apply_import(scene, plan)
    assert residual == pytest.approx(2.0 * 360 / 1500)
    X = points_in_front(cam)
    inside = np.all((project(cam, X) >= 0) & (project(cam, X) <= [1280, 720]), axis=1)
    err = np.abs(project(cam, X[inside]) - oracle(scene, obj, X[inside], 1280, 720)).max()
    assert 0.1 * residual < err <= residual + TOL_PX


def test_operators_export_import(scene, tmp_path):
    blender_addon.register()
    try:
        a = add_camera(scene, "A")
        b = add_camera(scene, "B", location=(0.0, 5.0, 1.0), rotation=(1.5, 0.0, 3.1))
        configure(scene, a, "HORIZONTAL", (800, 600), (0.1, -0.07), (2.0, 1.5), 50, "PERSP")
        b.data.type, b.data.ortho_scale = "ORTHO", 4.0
        animate(scene, a)
        out = tmp_path / "cams.json"
        assert bpy.ops.warpcam.export_cameras(filepath=str(out), cameras="ALL", frames="RANGE",
                                              use_scene_range=False, frame_start=3, frame_end=7,
                                              write_npz=True) == {"FINISHED"}
        records = read_cameras_json(out)
        assert [(r.camera.name, r.frame) for r in records] == [(n, f) for f in range(3, 8) for n in "AB"]
        with np.load(tmp_path / "cams.npz") as z:
            np.testing.assert_array_equal(z["P"], [r.camera.P for r in records])
        for rec in records:
            scene.frame_set(rec.frame)
            assert max_error(scene, bpy.data.objects[rec.camera.name], rec.camera) < TOL_PX

        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        assert bpy.ops.warpcam.import_cameras(filepath=str(out)) == {"FINISHED"}
        new_a, new_b = bpy.data.objects["A"], bpy.data.objects["B"]
        assert new_a.animation_data.action is not None
        for rec in records:                                               # keyframes reproduce every frame
            scene.frame_set(rec.frame)
            assert max_error(scene, bpy.data.objects[rec.camera.name], rec.camera) < TOL_PX
        assert new_b.data.type == "ORTHO"

        bad = tmp_path / "bad.json"
        doc = json.loads(out.read_text())
        doc["cameras"][-1]["R"][0][0] = 2.0                              # the last entry spoils the file
        bad.write_text(json.dumps(doc))
        before = (len(bpy.data.objects), new_a.data.lens, tuple(new_a.location))
        with pytest.raises(RuntimeError, match=r"scene unchanged.*cameras\[9\].R must be a rotation"):
            bpy.ops.warpcam.import_cameras(filepath=str(bad))
        assert (len(bpy.data.objects), new_a.data.lens, tuple(new_a.location)) == before

        with pytest.raises(RuntimeError, match="no camera to export"):
            bpy.ops.wm.read_factory_settings(use_empty=True)
            bpy.ops.warpcam.export_cameras(filepath=str(tmp_path / "none.json"))
    finally:
        blender_addon.unregister()


def test_import_bare_P(scene, tmp_path):
    cam = wc.Camera(wc.K_from_params(1000.0, 900.0, 300.0, 200.0), wc.R_from_euler([0.2, 0.1, -0.3], "ZYX"),
                    [1.0, 2.0, -6.0], 640, 480, "Bare")
    np.savetxt(tmp_path / "p.txt", cam.P * 7.0)
    objects, residual, _ = operators.import_cameras(bpy.context, tmp_path / "p.txt", 640, 480, "Bare")
    assert residual < 1e-9
    assert max_error(scene, objects[0], cam) < TOL_PX


def test_headless_python_export_and_import(scene, tmp_path):
    obj = add_camera(scene, "H")
    configure(scene, obj, "VERTICAL", (1080, 1920), (0.1, -0.07), (2.0, 1.5), 50, "PERSP")
    animate(scene, obj)
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    script = REPO / "blender_addon" / "headless.py"
    env = {**os.environ, "PYTHONWARNINGS": "error"}
    out = tmp_path / "cams.json"
    run = subprocess.run([sys.executable, str(script), "export", str(blend), "--out", str(out), "--frames", "1-50",
                          "--cameras", "H"], capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 0, run.stderr
    records = read_cameras_json(out)
    assert [r.frame for r in records] == list(range(1, 51))
    for rec in records[::7]:
        scene.frame_set(rec.frame)
        assert max_error(scene, obj, rec.camera) < TOL_PX

    saved = tmp_path / "imported.blend"
    run = subprocess.run([sys.executable, str(script), "import", str(out), "--save", str(saved)],
                         capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 0, run.stderr
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    scene = bpy.context.scene
    for rec in records[::7]:
        scene.frame_set(rec.frame)
        assert max_error(scene, bpy.data.objects["H"], rec.camera) < TOL_PX

    run = subprocess.run([sys.executable, str(script), "import", str(tmp_path / "missing.json"), "--save",
                          str(saved)], capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 1 and "warpcam import failed" in run.stderr

    # negative frames (a frame range before 0), and frames Blender cannot show (it clamped them to 1,048,574
    # and wrote that frame again for each): exported, refused
    run = subprocess.run([sys.executable, str(script), "export", str(blend), "--out", str(out), "--frames=-3--1",
                          "--cameras", "H"], capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 0, run.stderr
    assert [r.frame for r in read_cameras_json(out)] == [-3, -2, -1]
    run = subprocess.run([sys.executable, str(script), "export", str(blend), "--out", str(tmp_path / "x.json"),
                          "--frames", "1048570-1048580", "--cameras", "H"], capture_output=True, text=True, env=env,
                         check=False)
    assert run.returncode == 1 and "Blender's frames go from -1048574 to 1048574" in run.stderr
    assert not (tmp_path / "x.json").exists()
    run = subprocess.run([sys.executable, str(script), "export", str(blend), "--out", str(tmp_path / "a.npz"),
                          "--npz", "--cameras", "H"], capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 1 and "would be one file" in run.stderr and not (tmp_path / "a.npz").exists()


def test_blender_from_camera_params_written_exactly(scene):
    """Params from blender_from_camera survive bpy's float32 storage to well under the tolerance."""
    cam = wc.Camera(wc.K_from_params(3000.0, 2500.0, 1000.0, 700.0), np.eye(3), [0, 0, -3], 1920, 1080)
    params, _ = blender_from_camera(cam)
    obj = add_camera(scene, "F")
    scene_io.params_to_bpy(params, scene, obj)
    back = scene_io.params_from_bpy(scene, obj)
    assert isinstance(back, BlenderCameraParams)
    np.testing.assert_allclose(camera_from_blender(back).K, cam.K, rtol=1e-6)


def _load_scene_builder(name):
    spec = importlib.util.spec_from_file_location(f"warpcam_scene_{name}", REPO / "scenes" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_orbit_scene_uses_evaluated_depsgraph():
    """The orbit camera moves only through its parent and a Track To constraint, and zooms by keyframes."""
    scene, obj = _load_scene_builder("orbit").build(frames=40)
    records = scene_io.records_from_scene(bpy.context, [obj], range(1, 41, 3))
    centers = np.array([r.camera.C for r in records])
    np.testing.assert_allclose(np.linalg.norm(centers[:, :2], axis=1), 10.0, rtol=1e-6)
    assert np.ptp(centers[:, 0]) > 10.0                                   # it really orbits
    for rec in records:
        scene.frame_set(rec.frame)
        np.testing.assert_allclose(rec.camera.R[2], -rec.camera.C / np.linalg.norm(rec.camera.C), atol=1e-6)
        assert max_error(scene, obj, rec.camera, seed=rec.frame) < TOL_PX


def test_checkerboard_scene_camera():
    scene, obj = _load_scene_builder("checkerboard").build()
    cam = scene_io.camera_from_bpy(scene, obj)
    uv = project(cam, [[0.0, 0.0, 0.0]])[0]
    assert 0 < uv[0] < cam.width and 0 < uv[1] < cam.height              # the board is in view
    assert max_error(scene, obj, cam) < TOL_PX


INSTALL_SCRIPT = r"""
import json, sys
import bpy
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import warpcam.geometry as pip_warpcam_geometry    # the venv's warpcam, imported before the extension

zip_path, out_json, out_oracle = sys.argv[1:4]
bpy.ops.wm.read_factory_settings(use_empty=True)
assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                enable_on_install=True) == {"FINISHED"}
scene = bpy.context.scene
obj = bpy.data.objects.new("Z", bpy.data.cameras.new("Z"))
scene.collection.objects.link(obj)
obj.location, obj.rotation_euler = (2.0, -7.0, 3.0), (1.2, 0.05, 0.25)
obj.data.sensor_fit, obj.data.shift_x, obj.data.shift_y = "VERTICAL", 0.1, -0.07
scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 1080, 1920, 50
scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = 2.0, 1.5
bpy.context.view_layer.update()
assert bpy.ops.warpcam.export_cameras(filepath=out_json, cameras="ALL") == {"FINISHED"}
X = [[2.0 + 0.3 * i, 0.0 + 0.2 * i, 1.0 - 0.1 * i] for i in range(10)]
ndc = [list(world_to_camera_view(scene, obj, Vector(x))) for x in X]
assert sys.modules["warpcam.geometry"] is pip_warpcam_geometry
mods = sorted(m for m in sys.modules if "warpcam" in m and "finder" not in m)
json.dump({"X": X, "ndc": ndc, "modules": mods}, open(out_oracle, "w"))
bpy.ops.wm.save_as_mainfile(filepath=out_json[:-5] + ".blend")
"""


def test_extension_zip_installs_and_exports(tmp_path):
    """build_zip's zip installs as an extension into a throw-away user dir; its operator matches Blender."""
    build = subprocess.run([sys.executable, str(REPO / "blender_addon" / "build_zip.py"), "--out",
                            str(tmp_path / "warpcam.zip")], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user")}
    run = subprocess.run([sys.executable, str(script), str(tmp_path / "warpcam.zip"), str(tmp_path / "z.json"),
                          str(tmp_path / "oracle.json")], capture_output=True, text=True, env=env, check=False)
    assert run.returncode == 0, run.stderr
    oracle_doc = json.loads((tmp_path / "oracle.json").read_text())
    assert "bl_ext.user_default.warpcam.vendor.warpcam.geometry.blender" in oracle_doc["modules"]
    assert (tmp_path / "user" / "extensions" / "user_default" / "warpcam" / "blender_manifest.toml").is_file()
    (rec,) = read_cameras_json(tmp_path / "z.json")
    ndc = np.array(oracle_doc["ndc"])
    ref = np.column_stack([ndc[:, 0] * rec.camera.width, (1 - ndc[:, 1]) * rec.camera.height])
    assert (rec.camera.width, rec.camera.height) == (540, 960)
    assert np.abs(project(rec.camera, np.array(oracle_doc["X"])) - ref).max() < TOL_PX
    # the installed extension's own headless.py, run by path with the bpy module
    headless = tmp_path / "user" / "extensions" / "user_default" / "warpcam" / "headless.py"
    run = subprocess.run([sys.executable, str(headless), "export", str(tmp_path / "z.blend"), "--out",
                          str(tmp_path / "h.json"), "--cameras", "all"], capture_output=True, text=True, env=env,
                         check=False, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    (again,) = read_cameras_json(tmp_path / "h.json")
    np.testing.assert_allclose(again.camera.P, rec.camera.P, rtol=1e-12, atol=1e-9)


def test_panel_items_show_the_camera():
    from blender_addon import panel

    cam = wc.Camera(wc.K_from_params(1200.0, 1100.0, 640.5, 360.25), wc.R_from_euler([10, 20, 30], "xyz", degrees=True),
                    [1.0, -2.0, 3.5], 1280, 720)
    items = panel.panel_items(cam)
    rows = [t for k, t in items if k == "row"]
    assert [t for k, t in items if k == "box"] == ["K", "R (world → camera)", "C (center)", "P"]
    assert rows[:3] == panel.format_rows(cam.K) and rows[6] == panel.format_rows(cam.C)[0]
    parsed = np.array([[float(x) for x in r.split()] for r in rows[:3]])
    np.testing.assert_allclose(parsed, cam.K, rtol=1e-5)
    assert ("label", "principal point (640.5000, 360.2500) px") in items
    fov = next(t for _, t in items if t.startswith("FOV"))
    assert f"{cam.fov_deg.horizontal:.4f}" in fov
    ortho = wc.OrthographicCamera(wc.K_from_params(50.0, 40.0, 10, 10), np.eye(3), [0, 0, 0], 20, 20)
    assert any(t.startswith("orthographic: 50 px per unit") for _, t in panel.panel_items(ortho))


def _emissive_spheres(scene, n=40, seed=0):
    """Small emissive spheres in front of the camera (a render with sharp, varied pixels)."""
    from scenes._common import material, uv_sphere_mesh

    rng = np.random.default_rng(seed)
    mat = material("emit", emission=1.0)
    for i in range(n):
        obj = bpy.data.objects.new(f"s{i}", uv_sphere_mesh(f"s{i}", 0.15, 12, 6))
        scene.collection.objects.link(obj)
        obj.location = (rng.uniform(-2, 2), rng.uniform(-1, 1), rng.uniform(-1.5, 1.5))
        obj.data.materials.append(mat)


def _render_png(scene, path):
    """Blender's own render of the scene camera, as (H, W, 4) floats with row 0 at the top."""
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(path))
    try:
        return np.array(image.pixels[:]).reshape(image.size[1], image.size[0], 4)[::-1]
    finally:
        bpy.data.images.remove(image)


@pytest.mark.parametrize(("res", "border"), [((67, 53), (0.123, 0.877, 0.31, 0.79)),
                                             ((64, 48), (0.5, 1.0, 0.0, 0.5)),
                                             ((41, 60), (0.0, 0.333, 0.251, 1.0))])
def test_crop_to_render_region_is_the_rendered_image(scene, tmp_path, res, border):
    """Crop to Render Region: Cycles renders the region, and the exported camera is that image's — the same
    pixels as the whole frame's render at the exported crop, and world_to_camera_view's frame coordinates less
    the crop's corner. Export → JSON → import restores the crop."""
    cam_obj = add_camera(scene, "Crop", location=(0.3, -6.0, 0.4), rotation=(1.5, 0.02, 0.05), scale=(1, 1, 1))
    scene.camera = cam_obj
    _emissive_spheres(scene)
    r = scene.render
    r.engine, r.dither_intensity = "CYCLES", 0.0
    scene.cycles.samples, scene.cycles.device, scene.cycles.use_denoising = 1, "CPU", False
    r.resolution_x, r.resolution_y, r.resolution_percentage = *res, 100
    r.image_settings.file_format, scene.view_settings.view_transform = "PNG", "Standard"
    whole = _render_png(scene, tmp_path / "whole.png")
    r.use_border = r.use_crop_to_border = True
    r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = border
    cropped = _render_png(scene, tmp_path / "crop.png")
    (rec,) = scene_io.records_from_scene(bpy.context, [cam_obj])
    cam = rec.camera
    assert cropped.shape[:2] == (cam.height, cam.width)
    full = scene_io.whole_frame(rec).camera
    x0, y0 = np.round(full.K[:2, 2] - cam.K[:2, 2]).astype(int)
    np.testing.assert_allclose(whole[y0:y0 + cam.height, x0:x0 + cam.width], cropped, atol=1.5 / 255)
    assert np.abs(whole).max() > 0.5  # the spheres are in the picture
    X = points_in_front(cam)
    frame_px = oracle(scene, cam_obj, X, full.width, full.height)
    assert np.abs(project(cam, X) - (frame_px - [x0, y0])).max() < TOL_PX
    path = tmp_path / "crop.json"
    wc.io.write_cameras(path, [rec])
    (back,) = read_cameras_json(path)
    assert back.blender.crop_border == pytest.approx(border, abs=1e-7)
    r.use_border = r.use_crop_to_border = False
    plan, _, _ = scene_io.plan_import([CameraRecord(back.camera, None, back.blender)])
    (obj,), notes = scene_io.apply_import(scene, plan)
    assert notes == [] and r.use_crop_to_border
    again = scene_io.camera_from_bpy(scene, obj)
    assert (again.width, again.height) == (cam.width, cam.height)
    np.testing.assert_allclose(again.P / np.abs(again.P).max(), cam.P / np.abs(cam.P).max(), atol=1e-6)


@pytest.mark.parametrize("hidden", ["hide_viewport", "exclude"])
def test_cameras_the_view_layer_does_not_evaluate_export_their_pose(scene, hidden):
    """A camera disabled in viewports or in an excluded collection (with an animated parent and lens): its
    export at each frame is what Blender evaluates when the camera is visible; the scene camera and the frame
    are put back."""
    other = add_camera(scene, "Other")
    scene.camera = other
    coll = bpy.data.collections.new("Cams")
    scene.collection.children.link(coll)
    parent = bpy.data.objects.new("Rig", None)
    coll.objects.link(parent)
    cam_obj = bpy.data.objects.new("Hidden", bpy.data.cameras.new("Hidden"))
    coll.objects.link(cam_obj)
    cam_obj.parent = parent
    animate(scene, cam_obj)
    for frame, z in ((1, 0.0), (50, 5.0)):
        parent.location = (0.0, 0.0, z)
        parent.keyframe_insert("location", frame=frame)
    scene.frame_set(10)
    visible = scene_io.records_from_scene(bpy.context, [cam_obj], [1, 10, 17, 33, 50])
    if hidden == "hide_viewport":
        cam_obj.hide_viewport = parent.hide_viewport = True
    else:
        bpy.context.view_layer.layer_collection.children["Cams"].exclude = True
    assert not cam_obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).is_evaluated
    got = scene_io.records_from_scene(bpy.context, [cam_obj], [1, 10, 17, 33, 50])
    assert scene.camera is other and scene.frame_current == 10
    assert len({tuple(r.camera.C) for r in got}) == 5
    for a, b in zip(got, visible, strict=True):
        assert a.frame == b.frame
        np.testing.assert_allclose(a.camera.P, b.camera.P, rtol=0, atol=1e-9 * np.abs(b.camera.P).max())
    (now,) = scene_io.records_from_scene(bpy.context, [cam_obj])  # the current frame, no frame list
    (want,) = [r for r in visible if r.frame == 10]
    np.testing.assert_allclose(now.camera.P, want.camera.P, rtol=0, atol=1e-9 * np.abs(want.camera.P).max())
    assert now.frame == 10 and scene.camera is other


@pytest.mark.parametrize("mode", ["XYZ", "ZXY", "QUATERNION", "AXIS_ANGLE"])
def test_import_into_a_camera_of_any_rotation_mode_keys_its_rotation(scene, mode):
    """Two frames of one camera into an existing camera whose rotation lives in rotation_quaternion or
    rotation_axis_angle: each frame is Blender's world_to_camera_view of the file's camera."""
    obj = add_camera(scene, "Cam", scale=(1, 1, 1))
    obj.rotation_mode = mode
    K = wc.K_from_fov(50, 640, 480)
    cams = [wc.Camera.look_at(eye, [0, 0, 0], [0, 0, 1], K, 640, 480, "Cam")
            for eye in ([3.0, -9.0, 2.0], [-6.0, 4.0, 5.0])]
    plan, _, _ = scene_io.plan_import([CameraRecord(c, f) for c, f in zip(cams, (1, 10), strict=True)])
    (obj,), notes = scene_io.apply_import(scene, plan)
    assert notes == [] and obj.rotation_mode == mode
    for cam, frame in zip(cams, (1, 10), strict=True):
        scene.frame_set(frame)
        assert max_error(scene, obj, cam) < TOL_PX


def test_import_into_an_animated_camera_holds_at_its_frame(scene):
    """One camera into a camera with object and lens keys: keyed at the current frame (else the keys would
    undo it when the frame is evaluated), its other keys kept."""
    obj = add_camera(scene, "Cam", scale=(1, 1, 1))
    animate(scene, obj)
    scene.frame_set(30)
    K = wc.K_from_fov(40, 640, 480)
    cam = wc.Camera.look_at([8.0, -6.0, 3.0], [0, 0, 0], [0, 0, 1], K, 640, 480, "Cam")
    plan, _, _ = scene_io.plan_import([CameraRecord(cam)])
    (obj,), notes = scene_io.apply_import(scene, plan)
    assert notes == [] and scene.frame_current == 30
    scene.frame_set(31)
    scene.frame_set(30)
    assert max_error(scene, obj, cam) < TOL_PX
    scene.frame_set(1)
    np.testing.assert_allclose(obj.location, (0.0, -10.0, 2.0), atol=1e-6)  # the earlier key is kept


def test_import_reports_what_blender_overrides(scene):
    """A Track To constraint aims the camera elsewhere: the import says by how many pixels Blender's camera
    misses the file's (measured against world_to_camera_view)."""
    target = bpy.data.objects.new("Target", None)
    scene.collection.objects.link(target)
    target.location = (5.0, 5.0, 0.0)
    obj = add_camera(scene, "Cam", scale=(1, 1, 1))
    con = obj.constraints.new("TRACK_TO")
    con.target = target
    K = wc.K_from_fov(40, 640, 480)
    cam = wc.Camera.look_at([0.0, -8.0, 1.0], [0, 0, 0], [0, 0, 1], K, 640, 480, "Cam")
    plan, _, _ = scene_io.plan_import([CameraRecord(cam)])
    _, notes = scene_io.apply_import(scene, plan)
    assert len(notes) == 1 and "'Cam'" in notes[0] and "override the import" in notes[0]
    reported = float(notes[0].split("evaluates it ")[1].split(" px")[0])
    u, v = np.meshgrid(np.linspace(0, 640, 5), np.linspace(0, 480, 5))
    rays = np.linalg.solve(K, np.column_stack([u.ravel(), v.ravel(), np.ones(25)]).T).T
    X = np.concatenate([rays * d for d in (1.0, 100.0)]) @ cam.R + cam.C
    measured = np.abs(oracle_any(scene, obj, X, 640, 480) - project(cam, X)).max()
    assert reported == pytest.approx(measured, rel=1e-3, abs=0.05)


def oracle_any(scene, obj, X, width, height):
    """:func:`oracle` for points on either side of the camera (world_to_camera_view's x, y divide by depth)."""
    out = []
    for x in X:
        ndc = world_to_camera_view(scene, obj, Vector(x.tolist()))
        out.append((ndc.x * width, (1.0 - ndc.y) * height))
    return np.array(out)


def test_import_of_cameras_of_two_sizes_says_so_once(scene):
    """Blender has one render size a scene: the last camera's is set, one note says so, and the check of the
    evaluated cameras does not report the other camera as off by an infinite number of pixels."""
    K1, K2 = wc.K_from_fov(50, 640, 480), wc.K_from_fov(40, 800, 600)
    cams = [wc.Camera.look_at([3.0, -9.0, 2.0], [0, 0, 0], [0, 0, 1], K1, 640, 480, "A"),
            wc.Camera.look_at([-6.0, 4.0, 5.0], [0, 0, 0], [0, 0, 1], K2, 800, 600, "B")]
    plan, _, _ = scene_io.plan_import([CameraRecord(c) for c in cams])
    (_, b), notes = scene_io.apply_import(scene, plan)
    assert len(notes) == 1 and "2 different render resolutions" in notes[0]
    assert (scene.render.resolution_x, scene.render.resolution_y) == (800, 600)
    assert max_error(scene, b, cams[1]) < TOL_PX


def test_import_notes_only_what_blender_changed(scene):
    """Two cameras of one size but other pixel aspects: one note (the scene's one pixel aspect), none saying the
    first is overridden; several unnamed records without frames are as many cameras (one was made before, at
    the last record's pose), each as Blender's world_to_camera_view shows it, found again by a second import."""
    K1, K2 = wc.K_from_params(800, 800, 320, 240), wc.K_from_params(800, 400, 320, 240)
    a = wc.Camera.look_at([3.0, -9.0, 2.0], [0, 0, 0], [0, 0, 1], K1, 640, 480, "A")
    b = wc.Camera.look_at([-6.0, 4.0, 5.0], [0, 0, 0], [0, 0, 1], K2, 640, 480, "B")
    plan, _, _ = scene_io.plan_import([CameraRecord(a), CameraRecord(b)])
    _, notes = scene_io.apply_import(scene, plan)
    assert len(notes) == 1 and "different render resolutions / pixel aspects" in notes[0]
    unnamed = [wc.Camera.look_at(eye, [0, 0, 0], [0, 0, 1], K1, 640, 480) for eye in ([4.0, -8.0, 1.0],
                                                                                       [-5.0, -7.0, 3.0])]
    plan, _, notes = scene_io.plan_import([CameraRecord(c) for c in unnamed])
    assert len(notes) == 1 and "2 cameras named 'Camera' without distinct frames" in notes[0]
    objs, notes = scene_io.apply_import(scene, plan)
    assert notes == [] and [o.name for o in objs] == ["Camera_0000", "Camera_0001"]
    for obj, cam in zip(objs, unnamed, strict=True):
        assert obj.animation_data is None and max_error(scene, obj, cam) < TOL_PX
    n_objects = len(bpy.data.objects)
    scene_io.apply_import(scene, scene_io.plan_import([CameraRecord(c) for c in unnamed])[0])
    assert len(bpy.data.objects) == n_objects


def test_import_check_runs_for_non_square_pixels(scene):
    """The import check compared Blender's float32 pixel aspect with the file's float64 one and skipped most
    cameras; a Track To constraint overriding a non-square camera is now reported (its error measured here
    with world_to_camera_view), and a long telephoto of a 65536² image, off by Blender's float32 storage
    alone, is not."""
    K = wc.K_from_params(1000.0, 1100.0, 500.0, 350.0)
    cam = wc.Camera.look_at([3.0, -9.0, 2.0], [0, 0, 0], [0, 0, 1], K, 1000, 700, "Imp")
    obj = add_camera(scene, "Imp", scale=(1, 1, 1))
    target = bpy.data.objects.new("T", None)
    scene.collection.objects.link(target)
    target.location = (5.0, 5.0, 5.0)
    obj.constraints.new("TRACK_TO").target = target
    plan, _, _ = scene_io.plan_import([CameraRecord(cam)])
    _, notes = scene_io.apply_import(scene, plan)
    err = max_error(scene, obj, cam)
    assert err > 100 and len(notes) == 1 and "Blender evaluates it" in notes[0]
    assert float(notes[0].split("evaluates it ")[1].split(" px")[0]) > 100  # over the image, 1–100 deep
    W = 65536
    tele = wc.Camera.look_at([1.0, -8.0, 2.0], [0, 0, 0], [0, 0, 1], wc.K_from_params(50.0 * W, 50.0 * W, W / 2,
                                                                                       W / 2), W, W, "Tele")
    plan, _, _ = scene_io.plan_import([CameraRecord(tele)])
    _, notes = scene_io.apply_import(scene, plan)
    assert notes == []


def test_import_refuses_what_blender_cannot_hold_before_touching_the_scene(scene):
    """A skew moving pixels by more than max_residual_px (0.01 by default: dropped with a warning before), a
    frame beyond Blender's ±1,048,574: refused naming the camera and frame, nothing created; a larger
    max_residual_px imports the skewed camera without its skew."""
    K = wc.K_from_params(1500.0, 1500.0, 900.0, 600.0, skew_px=30.0)
    cam = wc.Camera.look_at([3.0, -9.0, 2.0], [0, 0, 0], [0, 0, 1], K, 1800, 1200, "Skewed")
    with pytest.raises(ValueError, match=r"camera 'Skewed': Blender has no skew: dropping K's skew 30 moves pixels "
                                         r"by up to 12 px > max_residual_px = 0.01"):
        scene_io.plan_import([CameraRecord(cam)])
    plain = wc.Camera(wc.K_from_params(1500.0, 1500.0, 900.0, 600.0), cam.R, cam.C, 1800, 1200, "Late")
    with pytest.raises(ValueError, match=r"camera 'Late' at frame 2000000: Blender's frames go from -1048574"):
        scene_io.plan_import([CameraRecord(plain, 1), CameraRecord(plain, 2_000_000)])
    assert len(bpy.data.objects) == 0
    plan, residual, _ = scene_io.plan_import([CameraRecord(cam)], max_residual_px=20.0)
    (obj,), _ = scene_io.apply_import(scene, plan)
    X = points_in_front(cam)
    unskewed = wc.Camera(wc.K_from_params(1500.0, 1500.0, 900.0, 600.0), cam.R, cam.C, 1800, 1200)
    assert np.abs(project(unskewed, X) - oracle(scene, obj, X, 1800, 1200)).max() < TOL_PX
    assert abs(residual - 30.0 * 600.0 / 1500.0) < 1e-9


def test_import_under_a_sheared_parent_is_a_note(scene):
    """An existing camera under a parent of non-uniform scale and rotation: Blender renders a sheared camera
    that K, R, C cannot hold; the import says so for that camera instead of failing after changing the scene."""
    obj = add_camera(scene, "Imp", rotation=(0, 0, 0), scale=(1, 1, 1))
    parent = bpy.data.objects.new("Par", None)
    scene.collection.objects.link(parent)
    parent.rotation_euler, parent.scale = (0.1, 0.7, 0.3), (1.0, 1.0, 3.0)
    obj.parent = parent
    cam = wc.Camera.look_at([3.0, -9.0, 2.0], [0, 0, 0], [0, 0, 1], wc.K_from_params(1500.0, 1500.0, 500, 350),
                            1000, 700, "Imp")
    _, notes = scene_io.apply_import(scene, scene_io.plan_import([CameraRecord(cam)])[0])
    assert len(notes) == 1 and notes[0].startswith("camera 'Imp': as Blender evaluates it, matrix_world is sheared")


def test_import_of_names_longer_than_blender_allows_finds_its_cameras_again(scene):
    """Blender cuts ID names (63 bytes before 5.0, 255 from 5.0): a second import of the same file updates the
    cameras the first made (it made new ones before); names alike up to the cut are told apart."""
    limit = 255 if bpy.app.version >= (5, 0, 0) else 63
    K = wc.K_from_params(800.0, 800.0, 320.0, 240.0)
    stem = "images/" + "é" * limit
    cams = [wc.Camera.look_at([3.0 + k, -9.0, 2.0], [0, 0, 0], [0, 0, 1], K, 640, 480, f"{stem}{k}.png")
            for k in range(2)]
    for _ in range(2):
        plan, _, notes = scene_io.plan_import([CameraRecord(c) for c in cams])
        objs, _ = scene_io.apply_import(scene, plan)
        assert len(bpy.data.objects) == 2 and len(notes) == 1 and "alike within Blender's name length" in notes[0]
    for obj, cam in zip(objs, cams, strict=True):
        assert len(obj.name.encode()) <= limit and max_error(scene, obj, cam) < TOL_PX


def test_export_of_a_hidden_camera_keeps_other_cameras_unkeyed_edits(scene):
    """Exporting a camera the view layer does not evaluate re-evaluated the whole frame, which reset other
    animated cameras' unkeyed edits, so the export depended on the cameras' names. Now only the hidden camera's
    own animation is evaluated: the visible camera's unkeyed edit is exported and kept, whatever the names, and
    the hidden one is exported at its keyed pose (a visible twin's, through world_to_camera_view)."""
    for hidden_name in ("A_hidden", "Z_hidden"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = 640, 480
        objs = {}
        for name in (hidden_name, "Twin", "M_edited"):
            obj = add_camera(scene, name, rotation=(1.3, 0.0, 0.2), scale=(1, 1, 1))
            obj.location = (0, -5, 0)
            obj.keyframe_insert("location", frame=1)
            obj.location = (0, -5, 4)
            obj.keyframe_insert("location", frame=11)
            objs[name] = obj
        objs[hidden_name].hide_viewport = True
        scene.camera = objs["Twin"]
        scene.frame_set(6)
        objs["M_edited"].location = (1.0, -6.0, 3.0)  # not keyed
        bpy.context.view_layer.update()
        recs = scene_io.records_from_scene(bpy.context, [objs[n] for n in sorted(objs)])
        by_name = {r.camera.name: r.camera for r in recs}
        np.testing.assert_allclose(by_name["M_edited"].C, [1.0, -6.0, 3.0], atol=1e-6)
        assert tuple(objs["M_edited"].location) == pytest.approx((1.0, -6.0, 3.0))
        assert max_error(scene, objs["Twin"], by_name[hidden_name]) < TOL_PX
        np.testing.assert_allclose(by_name[hidden_name].C, [0, -5, 2], atol=1e-6)


def test_export_errors_name_the_camera_and_frame(scene):
    obj = add_camera(scene, "Pano")
    obj.data.type = "PANO"
    with pytest.raises(ValueError, match=r"camera 'Pano' at frame 1: type must be one of .* a panoramic camera"):
        scene_io.records_from_scene(bpy.context, [obj])


def test_import_names_never_put_two_cameras_on_one_object(scene):
    """Made names (``a_0001`` for the second unnamed-frame ``a``) that equal a given one, and animated cameras
    whose long names are alike within Blender's length: one object per camera of the file, each camera's
    frames on its own object (world_to_camera_view at each frame), given names kept."""
    K = wc.K_from_params(800.0, 800.0, 320.0, 240.0)

    def cam(name, x):
        return wc.Camera.look_at([x, -9.0, 2.0], [0, 0, 0], [0, 0, 1], K, 640, 480, name)

    stem = "z" * 300
    records = [CameraRecord(cam("a", 1.0)), CameraRecord(cam("a", 2.0)), CameraRecord(cam("a_0001", 3.0), 3),
               CameraRecord(cam(stem + "1", 4.0), 1), CameraRecord(cam(stem + "1", 5.0), 2),
               CameraRecord(cam(stem + "2", 6.0), 1), CameraRecord(cam(stem + "2", 7.0), 2)]
    plan, _, _ = scene_io.plan_import(records)
    names = [name for name, _, _ in plan]
    assert names[2] == "a_0001" and len(set(names)) == 5 and names[3] == names[4] and names[5] == names[6]
    objs, _ = scene_io.apply_import(scene, plan)
    assert len(objs) == 5
    for (name, frame, _), rec in zip(plan, records, strict=True):
        if frame is not None:
            scene.frame_set(frame)
        assert max_error(scene, bpy.data.objects[name], rec.camera) < TOL_PX
