"""The example scenes (``scenes/star_dome.py``, ``scenes/terrain.py``) and the legacy add-on in Debian's Blender.

References are computed here, independently of the scene scripts: star directions from the catalog's
(RA, Dec) with proper motion applied linearly to J2000.0 (second-order difference < 1e-8 rad for these
stars), height maps from ``warpcam.terrain.lunar_heightmap``, the factory camera's K, R, C from its
published parameters. Blender stores locations and Euler angles in float32 (~6e-8 relative), hence 1e-6.
"""

import csv
import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest
from blender_exe import blender, blender_env
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

from warpcam.data import load_hipparcos
from warpcam.geometry.attitude import R_from_radec_roll
from warpcam.geometry.blender import BlenderCameraParams, camera_from_blender
from warpcam.io.cameras_json import read_cameras_json
from warpcam.terrain import lunar_heightmap

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from blender_addon import render_check, scene_io  # noqa: E402

MARKER = "warpcam_marker_radius"
MAS_RAD = math.radians(1.0 / 3.6e6)


def _scene_module(name):
    spec = importlib.util.spec_from_file_location(f"warpcam_scene_{name}", REPO / "scenes" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


STAR_DOME, TERRAIN = _scene_module("star_dome"), _scene_module("terrain")


def unit(ra_deg, dec_deg):
    a, d = np.radians(ra_deg), np.radians(dec_deg)
    return np.stack([np.cos(d) * np.cos(a), np.cos(d) * np.sin(a), np.sin(d)], axis=-1)


def markers(scene):
    return {o.name: o for o in scene.objects if MARKER in o.keys()}


def blender_binary(*args, env=None, cwd=None):
    run = subprocess.run([blender(), "-b", *args], capture_output=True, text=True, env=blender_env(env), cwd=cwd,
                         check=False)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    return run


# ----------------------------------------------------------------------------------------------------------
# bpy module


@pytest.mark.blender
def test_star_dome_hipparcos_directions_and_orion_in_view():
    scene, cam = STAR_DOME.build(mag_limit=2.5)
    assert scene["warpcam_star_source"] == "hipparcos"
    cat = load_hipparcos()
    cat = cat.select(cat.mag < 2.5)
    tau = 2000.0 - cat.epoch_jyear                                   # 8.75 years: linear (α, δ) is enough
    ra = np.degrees(cat.ra_rad + cat.pm_ra_mas_yr * MAS_RAD * tau / np.cos(cat.dec_rad))
    dec = np.degrees(cat.dec_rad + cat.pm_dec_mas_yr * MAS_RAD * tau)
    expected = dict(zip((f"Star.HIP{h}" for h in cat.ids), unit(ra, dec), strict=True))
    found = markers(scene)
    assert set(found) == set(expected) and len(found) == 89             # Hp < 2.5
    radius = found["Star.HIP26311"][MARKER]
    assert radius == pytest.approx(2.5 * 1000.0 / (50.0 / 36.0 * 1920))  # 2.5 px at the image center
    worst = 0.0
    for name, obj in found.items():
        loc = np.array(obj.matrix_world.translation)
        assert np.linalg.norm(loc) == pytest.approx(1000.0, rel=1e-6)
        worst = max(worst, np.abs(loc / np.linalg.norm(loc) - expected[name]).max())
        assert obj[MARKER] == radius
        mag = cat.mag[cat.ids == int(name.removeprefix("Star.HIP"))][0]
        strength = obj.material_slots[0].material.node_tree.nodes["Emission"].inputs["Strength"].default_value
        assert strength == pytest.approx(20.0 * 10 ** (-0.4 * mag), rel=1e-6)
    assert worst < 1e-6
    for hip in STAR_DOME.ORION_BELT_HIP:                                # Alnitak, Alnilam, Mintaka
        ndc = world_to_camera_view(scene, cam, found[f"Star.HIP{hip}"].matrix_world.translation)
        assert 0.4 < ndc.x < 0.6 and 0.4 < ndc.y < 0.6 and ndc.z > 0    # within ~4° of the boresight
    sirius = world_to_camera_view(scene, cam, found["Star.HIP32349"].matrix_world.translation)
    assert not (0 < sirius.x < 1 and 0 < sirius.y < 1)                  # 20° away: out of the 40° frame
    warp_cam = scene_io.camera_from_bpy(scene, cam)
    np.testing.assert_allclose(warp_cam.R, R_from_radec_roll(83.8, -1.2, 0.0), atol=1e-6)
    np.testing.assert_allclose(warp_cam.C, 0.0, atol=1e-9)


@pytest.mark.blender
def test_star_dome_marker_check_against_cycles(tmp_path):
    """Cycles renders the stars; their blob centroids match P X (the brightness spread needs a lower threshold:
    the default, a quarter of the brightest pixel, misses stars over 1.5 mag fainter than Rigel)."""
    scene, cam = STAR_DOME.build(resolution=(480, 270))
    ndc = {name: world_to_camera_view(scene, cam, o.matrix_world.translation) for name, o in markers(scene).items()}
    in_view = [scene.objects[n] for n, v in ndc.items() if 0 < v.x < 1 and 0 < v.y < 1 and v.z > 0]
    faintest = min(o.material_slots[0].material.node_tree.nodes["Emission"].inputs["Strength"].default_value
                   for o in in_view)
    report = render_check.compare_camera(bpy.context, cam, tmp_path, marker_threshold=0.5 * faintest)
    m = report["markers"]
    assert m["n_markers_in_view"] == len(in_view) == 7                  # Orion: Hp < 2.5
    assert m["n_matched"] == 7 and m["n_spurious"] == 0
    assert m["error_px"]["max"] < 0.05 and m["error_ellipse_px"]["max"] < 0.05
    assert report["dense"]["reprojection_px"]["max"] < 0.01 and report["passed"]
    print("star dome markers", json.dumps({k: m[k] for k in ("error_px", "error_ellipse_px")}),
          report["render_seconds"])


@pytest.mark.blender
def test_terrain_mesh_is_the_heightmap():
    size, seed, spacing = 64, 3, 0.5
    scene, cam, _ = TERRAIN.build(size=size, seed=seed, spacing=spacing)
    assert scene["warpcam_heightmap_source"] == "lunar"
    h = lunar_heightmap(size, seed=seed)                                 # the reference, made here
    mesh = bpy.data.objects["Terrain"].data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(size, size, 3).astype(np.float64)
    grid = (np.arange(size) - (size - 1) / 2) * spacing
    np.testing.assert_allclose(co[..., 2], h * spacing, rtol=1e-6, atol=1e-6 * np.abs(h).max() * spacing)
    np.testing.assert_allclose(co[..., 0], np.broadcast_to(grid, (size, size)), atol=1e-6)
    np.testing.assert_allclose(co[..., 1], np.broadcast_to(grid[:, None], (size, size)), atol=1e-6)
    assert len(mesh.polygons) == (size - 1) ** 2 and len(mesh.edges) == 2 * size * (size - 1)
    assert all(p.loop_total == 4 for p in mesh.polygons) and not mesh.validate(verbose=False)
    sun = bpy.data.objects["Sun"]
    towards_sun = -np.array(sun.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0)))
    assert math.degrees(math.asin(towards_sun[2])) == pytest.approx(8.0, abs=1e-4)
    assert math.degrees(math.atan2(towards_sun[1], towards_sun[0])) % 360 == pytest.approx(200.0, abs=1e-4)
    center = world_to_camera_view(scene, cam, Vector((0.0, 0.0, float(h[size // 2, size // 2]) * spacing)))
    assert 0 < center.x < 1 and 0 < center.y < 1 and center.z > 0
    assert cam.location.z > h.max() * spacing and cam.location.y < grid[0]    # above the −y edge


# ----------------------------------------------------------------------------------------------------------
# Debian's Blender 3.4.1 binary (system Python with NumPy only)

INSTALL_SCRIPT = r"""
import json, sys
import addon_utils
import bpy

zip_path, out_json, out_info, checkout = sys.argv[sys.argv.index("--") + 1:]
sys.path.insert(0, checkout)            # a warpcam package in Blender's Python, as a pip install would put it
import warpcam.geometry as pip_warpcam_geometry
assert bpy.ops.preferences.addon_install(filepath=zip_path) == {"FINISHED"}
assert bpy.ops.preferences.addon_enable(module="warpcam_blender") == {"FINISHED"}
assert bpy.ops.warpcam.export_cameras(filepath=out_json) == {"FINISHED"}
mod = sys.modules["warpcam_blender"]
assert sys.modules["warpcam.geometry"] is pip_warpcam_geometry and not hasattr(sys.modules["warpcam"], "register")
json.dump({"version": bpy.app.version_string, "addon_file": mod.__file__,
           "enabled": addon_utils.check("warpcam_blender"),
           "modules": sorted(m for m in sys.modules if "warpcam" in m),
           "ops": [hasattr(bpy.ops.warpcam, o) for o in ("export_cameras", "import_cameras", "compare_render")],
           "panel": hasattr(bpy.types, "WARPCAM_PT_camera_matrices")}, open(out_info, "w"))
"""


def euler_xyz(x, y, z):
    """Blender's XYZ Euler: R = Rz(z) Ry(y) Rx(x)."""
    cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


@pytest.mark.blender_binary
def test_legacy_zip_installs_and_exports_factory_camera(tmp_path):
    """build_zip --legacy → addon_install + addon_enable in 3.4.1 (throw-away user dirs) → export the factory camera."""
    zip_path = tmp_path / "warpcam-legacy.zip"
    build = subprocess.run([sys.executable, str(REPO / "blender_addon" / "build_zip.py"), "--legacy", "--out",
                            str(zip_path)], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    script = tmp_path / "install.py"
    script.write_text(INSTALL_SCRIPT)
    env = {**os.environ, "BLENDER_USER_CONFIG": str(tmp_path / "config"),
           "BLENDER_USER_SCRIPTS": str(tmp_path / "scripts")}
    blender_binary("--factory-startup", "--python-exit-code", "1", "-P", str(script), "--", str(zip_path),
                   str(tmp_path / "default.json"), str(tmp_path / "info.json"), str(REPO), env=env, cwd=tmp_path)
    info = json.loads((tmp_path / "info.json").read_text())
    assert info["version"].startswith("3.4")
    assert Path(info["addon_file"]) == tmp_path / "scripts" / "addons" / "warpcam_blender" / "__init__.py"
    assert info["enabled"] == [True, True] and info["ops"] == [True, True, True] and info["panel"]
    assert "warpcam_blender.vendor.warpcam.geometry.blender" in info["modules"]  # the vendored core

    (rec,) = read_cameras_json(tmp_path / "default.json")
    cam = rec.camera
    # the factory startup camera: 50 mm lens, 36 mm sensor (AUTO fit), 1920 × 1080 at 100 %
    loc = np.array([7.3589, -6.9258, 4.9583])
    rot = euler_xyz(1.1093, 0.0, 0.8149)                                 # (63.6°, 0°, 46.7°)
    mw = np.eye(4)
    mw[:3, :3], mw[:3, 3] = rot, loc
    ref = camera_from_blender(BlenderCameraParams(lens_mm=50.0, sensor_width_mm=36.0, sensor_height_mm=24.0,
                                                  sensor_fit="AUTO", resolution_x=1920, resolution_y=1080,
                                                  clip_start=0.1, clip_end=100.0, matrix_world=mw))
    f = 50.0 / 36.0 * 1920
    np.testing.assert_allclose(ref.K, [[f, 0, 960], [0, f, 540], [0, 0, 1]], rtol=1e-12)
    np.testing.assert_allclose(ref.R, np.diag([1, -1, -1]) @ rot.T, atol=1e-12)   # Blender camera: −Z forward, +Y up
    assert (cam.name, cam.width, cam.height, rec.frame) == ("Camera", 1920, 1080, 1)
    np.testing.assert_allclose(cam.K, ref.K, rtol=1e-6)
    np.testing.assert_allclose(cam.C, ref.C, rtol=1e-4)
    np.testing.assert_allclose(cam.R, ref.R, rtol=1e-4, atol=1e-4)      # the angles above are rounded to 1e-4
    np.testing.assert_allclose(cam.P / cam.P[2, 3], ref.P / ref.P[2, 3], rtol=1e-3, atol=1e-3)
    b = rec.blender
    assert (b.lens_mm, b.sensor_width_mm, b.sensor_fit, b.resolution_percentage) == (50.0, 36.0, "AUTO", 100)
    # the installed legacy add-on's own headless.py, run by path under blender -b
    headless = tmp_path / "scripts" / "addons" / "warpcam_blender" / "headless.py"
    blender_binary("--factory-startup", "--python-exit-code", "1", "-P", str(headless), "--", "export", "--out",
                   str(tmp_path / "h.json"), env=env, cwd=tmp_path)
    (again,) = read_cameras_json(tmp_path / "h.json")
    np.testing.assert_allclose(again.camera.P, cam.P, rtol=1e-12, atol=1e-9)


CSV_STARS = (("Vega", 279.2347, 38.7837, 0.03), ("Sheliak", 282.5200, 33.3627, 3.52),
             ("Sulafat", 284.7359, 32.6896, 3.25), ("Deneb", 310.3580, 45.2803, 1.25))


@pytest.mark.blender_binary
@pytest.mark.parametrize(("source", "ra", "dec", "roll"), [("builtin", 83.8, -1.2, 0.0),
                                                            ("csv", 279.2347, 38.7837, 30.0)])
def test_star_dome_built_by_blender_binary(tmp_path, source, ra, dec, roll):
    """Debian's Blender (no warpcam) builds the dome; headless.py exports its camera; bpy 5.0 reads the file."""
    blend, cams = tmp_path / "dome34.blend", tmp_path / "cams.json"
    extra = []
    if source == "csv":
        with (tmp_path / "stars.csv").open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["name", "ra_deg", "dec_deg", "mag"])
            writer.writerows(CSV_STARS)
        extra = ["--stars-csv", str(tmp_path / "stars.csv"), "--mag-limit", "6"]
    blender_binary("--factory-startup", "--python-exit-code", "1", "-P", str(REPO / "scenes" / "star_dome.py"), "--",
                   "--out", str(blend), "--ra", str(ra), "--dec", str(dec), "--roll", str(roll), *extra)
    blender_binary(str(blend), "--python-exit-code", "1", "-P", str(REPO / "blender_addon" / "headless.py"), "--",
                   "export", "--out", str(cams))
    (rec,) = read_cameras_json(cams)
    np.testing.assert_allclose(rec.camera.R[2], unit(ra, dec), atol=1e-6)       # the principal axis
    np.testing.assert_allclose(rec.camera.R, R_from_radec_roll(ra, dec, roll), atol=1e-6)
    np.testing.assert_allclose(rec.camera.C, 0.0, atol=1e-9)

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    assert scene["warpcam_star_source"] == source
    table = CSV_STARS if source == "csv" else [s for s in STAR_DOME.BRIGHT_STARS if s[3] < 2.5]
    found = markers(scene)
    assert set(found) == {f"Star.{s[0]}" for s in table}
    for name, s_ra, s_dec, _ in table:
        loc = np.array(found[f"Star.{name}"].matrix_world.translation)
        np.testing.assert_allclose(loc / np.linalg.norm(loc), unit(s_ra, s_dec), atol=1e-6)
    if source == "builtin":
        for name in STAR_DOME.ORION_BELT:
            ndc = world_to_camera_view(scene, scene.camera, found[f"Star.{name}"].matrix_world.translation)
            assert 0 < ndc.x < 1 and 0 < ndc.y < 1 and ndc.z > 0


@pytest.mark.blender_binary
def test_terrain_built_by_blender_binary_uses_the_numpy_fallback(tmp_path):
    blend = tmp_path / "terrain34.blend"
    blender_binary("--factory-startup", "--python-exit-code", "1", "-P", str(REPO / "scenes" / "terrain.py"), "--",
                   "--out", str(blend), "--size", "32", "--seed", "5", "--spacing", "2")
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    assert bpy.context.scene["warpcam_heightmap_source"] == "fractal"
    mesh = bpy.data.objects["Terrain"].data
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    h = TERRAIN.fractal_heightmap(32, 5)
    assert h.std() == pytest.approx(0.05 * 32)
    np.testing.assert_allclose(co.reshape(32, 32, 3)[..., 2], h * 2.0, rtol=1e-6, atol=1e-5)
    assert len(mesh.polygons) == 31 ** 2 and not mesh.validate(verbose=False)
