"""The add-on's COLMAP / transforms.json / OpenCV / BOP export and import, driven through its operators on a
camera with lens shift, non-square pixels and a VERTICAL sensor fit, animated over frames."""

import json
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from blender_setup import configure_camera
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import warpcam as wc
from warpcam.io import read_cameras

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import blender_addon  # noqa: E402
from blender_addon import camera_formats_ops, scene_io  # noqa: E402

pytestmark = pytest.mark.blender
FRAMES = range(1, 6)
TOL_PX = 0.02                                                             # mathutils is float32 (see test_blender_bpy)
#: What survives a re-import into Blender: it keeps an object's location and Euler rotation (and keyframes) in
#: float32, so setting matrix_world back moves P by ~4e-7 relative (measured), for warpcam.cameras/1 too.
FLOAT32_RTOL = 1e-6


@pytest.fixture
def addon():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    blender_addon.register()
    yield bpy.context.scene
    blender_addon.unregister()


def make_camera(scene, tmp_path):
    obj = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(obj)
    configure_camera(scene, obj, "VERTICAL", (1080, 1920), (0.1, -0.07), (2.0, 1.5), 50, "PERSP", lens_mm=35.0,
                     ortho_scale=7.0, sensor_mm=(36.0, 20.0))
    for frame, (loc, rot, lens) in {1: ((0.0, -10.0, 2.0), (1.4, 0.0, 0.0), 30.0),
                                    5: ((7.0, -7.0, 4.0), (1.2, 0.1, 0.8), 55.0)}.items():
        obj.location, obj.rotation_euler, obj.data.lens = loc, rot, lens
        obj.keyframe_insert("location", frame=frame)
        obj.keyframe_insert("rotation_euler", frame=frame)
        obj.data.keyframe_insert("lens", frame=frame)
    scene.camera = obj
    scene.render.filepath = str(tmp_path / "render" / "frame_####")
    scene.frame_set(1)
    return obj


def rel_err(a, b):
    return np.abs(a.P - b.P).max() / np.abs(b.P).max()


def oracle_error(scene, obj, cam, n=30):
    """Largest pixel distance between P and Blender's own world_to_camera_view (the frame must be set)."""
    rng = np.random.default_rng(0)
    uv = rng.uniform(0, 1, (n, 2)) * [cam.width, cam.height]
    X = (np.linalg.solve(cam.K, np.column_stack([uv, np.ones(n)]).T).T * rng.uniform(2, 30, (n, 1))) @ cam.R + cam.C
    ndc = np.array([world_to_camera_view(scene, obj, Vector(x.tolist()))[:2] for x in X])
    ref = np.column_stack([ndc[:, 0] * cam.width, (1 - ndc[:, 1]) * cam.height])
    return np.abs(wc.project_points(cam.P, X) - ref).max()


@pytest.mark.parametrize(("item", "name"), [("COLMAP", "sparse"), ("COLMAP_BIN", "sparse"),
                                            ("NERF", "transforms.json")])
def test_export_and_import_back(addon, tmp_path, item, name):
    scene = addon
    obj = make_camera(scene, tmp_path)
    truth = scene_io.records_from_scene(bpy.context, [obj], FRAMES)
    out = tmp_path / name
    assert bpy.ops.warpcam.export_camera_format(filepath=str(out), camera_format=item, cameras="ALL",
                                                frames="RANGE", use_scene_range=False, frame_start=1,
                                                frame_end=5) == {"FINISHED"}
    records = read_cameras(out)
    assert len(records) == len(FRAMES)
    errors = [rel_err(r.camera, t.camera) for r, t in zip(records, truth, strict=True)]
    assert max(errors) < 1e-9                                              # the file holds the scene's P
    for rec, t in zip(records, truth, strict=True):
        scene.frame_set(t.frame)
        assert oracle_error(scene, obj, rec.camera) < TOL_PX
    if item == "NERF":                                                    # file_path: the render output pattern
        doc = json.loads(out.read_text())
        assert [f["file_path"] for f in doc["frames"]] == [f"render/frame_{f:04d}.png" for f in FRAMES]
        assert [(r.camera.name, r.frame) for r in records] == [("Cam", f) for f in FRAMES]
    else:
        assert [r.camera.name for r in records] == [f"frame_{f:04d}.png" for f in FRAMES]

    bpy.ops.wm.read_factory_settings(use_empty=True)                      # and back in, into an empty scene
    scene = bpy.context.scene
    assert bpy.ops.warpcam.import_camera_format(filepath=str(out / "images.txt" if item == "COLMAP" else out),
                                                guess=True) == {"FINISHED"}
    cams = [o for o in scene.objects if o.type == "CAMERA"]
    assert len(cams) == (1 if item == "NERF" else len(FRAMES))          # NeRF: one animated camera again
    if item == "NERF":                                                    # its Blender settings came along
        assert (cams[0].data.sensor_fit, scene.render.pixel_aspect_x, scene.render.resolution_percentage) == (
            "VERTICAL", 2.0, 50)
    worst = 0.0
    for rec, t in zip(records, truth, strict=True):
        scene.frame_set(t.frame)
        back_obj = bpy.data.objects["Cam" if item == "NERF" else rec.camera.name]
        back = scene_io.camera_from_bpy(scene, back_obj)
        worst = max(worst, rel_err(back, t.camera))
        assert oracle_error(scene, back_obj, t.camera) < TOL_PX
    assert worst < FLOAT32_RTOL


def test_opencv_and_bop_export(addon, tmp_path):
    scene = addon
    obj = make_camera(scene, tmp_path)
    (truth,) = scene_io.records_from_scene(bpy.context, [obj])
    for item, name in (("OPENCV", "calib.yml"), ("BOP", "scene_camera.json")):
        assert bpy.ops.warpcam.export_camera_format(filepath=str(tmp_path / name), camera_format=item) == {"FINISHED"}
        (rec,) = read_cameras(tmp_path / name)
        assert rel_err(rec.camera, truth.camera) < 1e-9
    assert bpy.ops.warpcam.export_camera_format(filepath=str(tmp_path / "calib"), camera_format="OPENCV") == {
        "FINISHED"}
    assert (tmp_path / "calib.yml").is_file()                              # the format's suffix is added


def test_refusals_leave_nothing(addon, tmp_path):
    scene = addon
    obj = make_camera(scene, tmp_path)
    obj.data.type = "ORTHO"
    with pytest.raises(RuntimeError, match=r"nothing written: .*orthographic"):
        bpy.ops.warpcam.export_camera_format(filepath=str(tmp_path / "sparse"), camera_format="COLMAP")
    assert not (tmp_path / "sparse").exists()
    (tmp_path / "transforms.json").write_text('{"frames": [{"file_path": "a"}]}')
    before = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match=r"scene unchanged: .*frames\[0\] is missing key 'transform_matrix'"):
        bpy.ops.warpcam.import_camera_format(filepath=str(tmp_path / "transforms.json"), guess=True)
    assert len(bpy.data.objects) == before


def test_several_cameras_name_their_renders(addon, tmp_path):
    scene = addon
    make_camera(scene, tmp_path)
    other = bpy.data.objects.new("Side", bpy.data.cameras.new("Side"))
    scene.collection.objects.link(other)
    other.location = (3.0, -6.0, 1.0)
    bpy.context.view_layer.update()
    records = scene_io.records_from_scene(bpy.context, [bpy.data.objects["Cam"], other], [2])
    paths = camera_formats_ops.render_file_paths(scene, records, tmp_path, multiple_cameras=True)
    assert paths == ["render/frame_0002_Cam.png", "render/frame_0002_Side.png"]


def test_zip_vendors_the_format_modules(tmp_path):
    sys.path.insert(0, str(REPO / "blender_addon"))
    import zipfile

    from build_zip import build_zip

    names = set(zipfile.ZipFile(build_zip(tmp_path / "w.zip")).namelist())
    assert "camera_formats_ops.py" in names
    for module in ("camera_formats", "colmap", "nerf", "opencv_calib", "bop", "_records"):
        assert f"vendor/warpcam/io/{module}.py" in names
    assert "vendor/warpcam/geometry/rotation_formats.py" in names
