"""warpcam.compare without Blender: synthetic renders of analytic scenes, written as Blender lays them out.

The reference is float64 ray casting: each pixel center's ray meets the plane z = 0 at a known world point;
a camera that is the rendering camera must map it back to the center (~1e-4 px after float32 storage), and a
camera that is off by a known amount must be reported off by exactly that amount.
"""

import json
import os

import numpy as np
import OpenImageIO as oiio
import pytest
import scipy.ndimage
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import warpcam as wc
from warpcam.compare import (
    BACKGROUND_DEPTH,
    compare_render_dir,
    detect_blobs,
    inputs_document,
    label_components,
    marker_check,
    pixel_centers,
    read_inputs,
    read_render_passes,
    reprojection_check,
    sphere_image_center,
    write_error_heatmap,
    write_json,
    write_marker_overlay,
    write_render_passes,
)
from warpcam.compare.cli import main_compare
from warpcam.io.cameras_json import CameraRecord

W, H = 64, 48


def camera(ortho=False, name="Synth"):
    R = wc.R_from_euler([0.2, -0.1, 0.05], "ZYX") @ np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1.0]])  # looks down −z
    if ortho:
        return wc.OrthographicCamera(wc.K_from_params(5.0, 4.0, 30.0, 26.0), R, [0.5, -0.3, 10.0], W, H, name)
    return wc.Camera(wc.K_from_params(70.0, 64.0, 33.3, 22.2), R, [0.5, -0.3, 10.0], W, H, name)


def render_plane(cam, radius=6.0):
    """Float64 ray cast of the disc |(x, y)| < radius on z = 0 through every pixel center: position, depth."""
    uv = pixel_centers(H, W).reshape(-1, 2)
    K, R, C = cam.K, cam.R, cam.C
    y = (uv[:, 1] - K[1, 2]) / K[1, 1]
    x = (uv[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    if isinstance(cam, wc.OrthographicCamera):
        origin = C + np.column_stack([x, y, np.zeros_like(x)]) @ R
        direction = np.broadcast_to(R[2], origin.shape)
    else:
        origin = np.broadcast_to(C, (len(x), 3))
        direction = np.column_stack([x, y, np.ones_like(x)]) @ R
    t = -origin[:, 2] / direction[:, 2]
    X = origin + t[:, None] * direction
    depth = (X - C) @ R[2]
    hit = np.linalg.norm(X[:, :2], axis=1) < radius
    position = np.where(hit[:, None], X, 0.0).reshape(H, W, 3)
    depth = np.where(hit, depth, 1e10).reshape(H, W)
    return position, depth, hit.reshape(H, W)


@pytest.mark.parametrize("ortho", [False, True])
def test_true_camera_reports_zero_error(tmp_path, ortho):
    cam = camera(ortho)
    position, depth, hit = render_plane(cam)
    path = write_render_passes(tmp_path / "r.exr", position=position, depth=depth,
                               combined=np.ones((H, W, 4)))
    passes = read_render_passes(path)
    assert passes.layer == "ViewLayer" and passes.combined.shape == (H, W, 4)
    rep = reprojection_check(passes, cam)
    assert rep.passed and rep.n_culled == 0
    assert rep.coverage == pytest.approx(hit.mean())
    assert 0.2 < rep.coverage < 1.0                                  # background really is masked
    assert rep.reprojection_px["max"] < 1e-3                          # float32 positions: ~1e-4 px
    assert rep.depth_rel["max"] < 1e-6
    assert np.isnan(rep.error_px[~hit]).all() and np.isfinite(rep.error_px[hit]).all()


def test_shifted_camera_reports_its_true_error(tmp_path):
    cam = camera()
    position, depth, hit = render_plane(cam)
    passes = read_render_passes(write_render_passes(tmp_path / "r.exr", position=position, depth=depth))
    # principal point off by (3, −4) px: every pixel is off by exactly 5 px, depth unchanged
    K = cam.K.copy()
    K[0, 2] += 3.0
    K[1, 2] -= 4.0
    rep = reprojection_check(passes, wc.Camera(K, cam.R, cam.C, W, H))
    assert not rep.passed
    for key in ("mean", "p99", "max"):
        assert rep.reprojection_px[key] == pytest.approx(5.0, abs=1e-3)
    assert rep.depth_rel["max"] < 1e-6
    # center moved 0.2 units sideways: the error varies with depth; compare with float64 projection
    moved = wc.Camera(cam.K, cam.R, cam.C + 0.2 * cam.R[0], W, H)
    rep = reprojection_check(passes, moved)
    X = position[hit]
    truth = np.linalg.norm(wc.project_points(moved.P, X) - pixel_centers(H, W)[hit], axis=1)
    np.testing.assert_allclose(rep.error_px[hit], truth, rtol=1e-4, atol=1e-3)
    assert rep.reprojection_px["max"] == pytest.approx(truth.max(), rel=1e-4)
    assert rep.worst_pixel == tuple(int(v) for v in np.argwhere(np.where(hit, rep.error_px, -1) ==
                                                                 np.nanmax(rep.error_px))[0][::-1])
    assert not rep.passed


def _write_parts(path, parts):
    """A Blender-5.0-style EXR: one part (subimage) per pass; ``parts`` = [(name, channel names, (H, W, C))]."""
    specs = []
    for name, channels, _ in parts:
        spec = oiio.ImageSpec(W, H, len(channels), "float")
        spec.channelnames = tuple(channels)
        spec.attribute("name", name)
        specs.append(spec)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), specs), out.geterror()
    for i, (_, _, a) in enumerate(parts):
        if i:
            assert out.open(str(path), specs[i], "AppendSubimage"), out.geterror()
        assert out.write_image(np.ascontiguousarray(a, dtype=np.float32)), out.geterror()
    out.close()


def test_reads_one_part_per_pass(tmp_path):
    cam = camera()
    position, depth, _ = render_plane(cam)
    path = tmp_path / "parts.exr"
    _write_parts(path, [("ViewLayer.Combined", ["ViewLayer.Combined." + c for c in "RGBA"], np.ones((H, W, 4))),
                        ("ViewLayer.Depth", ["ViewLayer.Depth.Z"], depth[:, :, None]),
                        ("ViewLayer.Position", ["ViewLayer.Position." + c for c in "XYZ"], position)])
    passes = read_render_passes(path, ("position", "depth", "combined"))
    np.testing.assert_array_equal(passes.depth, depth.astype(np.float32))
    np.testing.assert_array_equal(passes.position, position.astype(np.float32))
    assert reprojection_check(passes, cam).passed


def test_hostile_files(tmp_path):
    cam = camera()
    position, depth, _ = render_plane(cam)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_render_passes(tmp_path / "missing.exr")
    junk = tmp_path / "junk.exr"
    junk.write_bytes(b"not an EXR at all" * 10)
    with pytest.raises(ValueError, match="not a readable image"):
        read_render_passes(junk)
    only_position = write_render_passes(tmp_path / "p.exr", position=position)
    with pytest.raises(ValueError, match=r"missing channels \['ViewLayer.Depth.Z'\] of the depth pass"):
        read_render_passes(only_position)
    only_depth = write_render_passes(tmp_path / "d.exr", depth=depth)
    with pytest.raises(ValueError, match=r"no layer with a Position\.X channel"):
        read_render_passes(only_depth)
    two = tmp_path / "two.exr"
    _write_parts(two, [("A.Position", ["A.Position." + c for c in "XYZ"], position),
                       ("B.Position", ["B.Position." + c for c in "XYZ"], position)])
    with pytest.raises(ValueError, match=r"layers \['A', 'B'\]"):
        read_render_passes(two)
    with pytest.raises(ValueError, match="missing channels"):
        read_render_passes(two, layer="A")
    with pytest.raises(ValueError, match="passes must be"):
        read_render_passes(only_position, ("normal",))
    passes = read_render_passes(write_render_passes(tmp_path / "r.exr", position=position, depth=depth))
    with pytest.raises(ValueError, match="camera is 32×48 px but the render is 64×48 px"):
        reprojection_check(passes, wc.Camera(cam.K, cam.R, cam.C, 32, H))
    empty = read_render_passes(write_render_passes(tmp_path / "e.exr", position=position,
                                                   depth=np.full((H, W), 1e10)))
    with pytest.raises(ValueError, match=r"no pixel .* sees geometry"):
        reprojection_check(empty, cam)
    with pytest.raises(ValueError, match="position must have shape"):
        write_render_passes(tmp_path / "bad.exr", position=depth)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.exr", "e.exr", "junk.exr", "p.exr", "r.exr", "two.exr"]


def disc_image(centers, radius, value=5.0, supersample=16):
    """Anti-aliased discs: each pixel is the mean over a supersample × supersample grid of sub-pixel points."""
    s = (np.arange(supersample) + 0.5) / supersample
    img = np.zeros((H, W))
    j, i = np.mgrid[0:H, 0:W]
    for dy in s:
        for dx in s:
            u, v = i + dx, j + dy
            inside = np.zeros((H, W), bool)
            for c in centers:
                inside |= (u - c[0]) ** 2 + (v - c[1]) ** 2 < radius**2
            img += inside
    return value * img / supersample**2


def test_detect_blobs_subpixel_centroids():
    centers = np.array([[10.3, 12.7], [40.55, 30.1], [55.9, 8.45]])
    blobs = detect_blobs(disc_image(centers, 2.5), threshold=0.5)
    order = np.argsort(blobs.centroids[:, 0])
    np.testing.assert_allclose(blobs.centroids[order], centers, atol=0.01)
    np.testing.assert_allclose(blobs.flux[order], 5.0 * np.pi * 2.5**2, rtol=0.01)
    no_rim = detect_blobs(disc_image(centers, 2.5), threshold=2.5, grow_px=0)   # threshold cuts the rim
    assert no_rim.flux.sum() < blobs.flux.sum()
    with pytest.raises(ValueError, match="threshold must be positive"):
        detect_blobs(np.zeros((4, 4)), 0.0)
    with pytest.raises(ValueError, match="2-D"):
        detect_blobs(np.zeros((4, 4, 3)), 0.5)


@given(arrays(bool, st.tuples(st.integers(1, 12), st.integers(1, 12))))
def test_label_components_matches_scipy(mask):
    labels, n = label_components(mask)
    ref, n_ref = scipy.ndimage.label(mask, structure=np.ones((3, 3)))
    assert n == n_ref
    assert ((labels > 0) == mask).all()
    pairs = set(zip(labels[mask].tolist(), ref[mask].tolist(), strict=True))
    assert len(pairs) == n                                               # a bijection between the labellings


def test_sphere_image_center_against_tangency_circle():
    cam = camera()
    c, r = np.array([1.5, -2.0, 1.0]), 0.8
    # the silhouette is the image of the circle where the tangent cone from C touches the sphere
    d = cam.C - c
    L = np.linalg.norm(d)
    center3 = c + (r**2 / L**2) * d
    rho = r * np.sqrt(1 - r**2 / L**2)
    e1 = np.cross(d, [0, 0, 1.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d / L, e1)
    t = np.linspace(0, 2 * np.pi, 20001)[:-1]
    rim = wc.project_points(cam.P, center3 + rho * (np.outer(np.cos(t), e1) + np.outer(np.sin(t), e2)))
    x, y = rim[:, 0], rim[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y                       # shoelace centroid of the ellipse
    area = cross.sum() / 2
    centroid = np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * area)
    got = sphere_image_center(cam, [c], [r])[0]
    np.testing.assert_allclose(got, centroid, atol=1e-6)
    assert np.linalg.norm(got - wc.project_points(cam.P, [c])[0]) > 0.05   # not the image of the center
    ortho = camera(ortho=True)
    np.testing.assert_allclose(sphere_image_center(ortho, [c], [r])[0], wc.project_points(ortho.P, [c])[0])


def test_marker_check_matches_and_counts(tmp_path):
    cam = camera()
    X = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.5], [-1.5, 1.0, 0.0], [50.0, 0.0, 0.0], [0.0, 0.0, 20.0]])
    uv = wc.project_points(cam.P, X[:3])
    img = disc_image(np.vstack([uv, [[5.0, 40.0]]]), 2.0)             # three markers and one stray blob
    rep = marker_check(img, cam, X)
    assert rep.index.tolist() == [0, 1, 2]                            # [3] is out of frame, [4] behind
    assert rep.n_blobs == 4 and rep.n_matched == 3
    assert np.nanmax(rep.error_px) < 0.02                             # 16 × 16 supersampled discs of radius 2
    doc = rep.to_dict()
    assert (doc["n_unmatched"], doc["n_spurious"]) == (0, 1)
    missing = marker_check(disc_image(uv[:2], 2.0), cam, X)
    assert missing.n_matched == 2 and missing.to_dict()["markers"][2]["detected_px"] is None
    with pytest.raises(ValueError, match="camera is 64×48 px but the image is 10×10 px"):
        marker_check(np.zeros((10, 10)), cam, X)
    path = write_marker_overlay(tmp_path / "m.png", np.dstack([img] * 3), rep.expected_px, rep.detected_px)
    assert oiio.ImageInput.open(str(path)).spec().width > W


def test_markers_the_render_does_not_show_are_not_checked():
    """The Depth pass at a marker's center shows what the render saw there: a marker behind geometry, or not
    rendered at all (background), is hidden, not an unmatched (failing) marker; one that the pass shows is
    checked as before."""
    cam = camera()
    X = np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.5], [-1.5, 1.0, 0.0]])
    r = np.full(3, 0.3)
    uv = wc.project_points(cam.P, X)
    z = (X - cam.C) @ cam.R[2]
    depth = np.full((H, W), BACKGROUND_DEPTH)
    for (u, v), shown in zip(uv, (z[0] - 0.25, None, z[2] - 2.0), strict=True):  # sphere, nothing, occluder
        if shown is not None:
            depth[int(v) - 2:int(v) + 3, int(u) - 2:int(u) + 3] = shown
    img = disc_image(uv[:1], 2.0)  # only the first marker is in the picture
    rep = marker_check(img, cam, X, r, depth=depth)
    assert rep.index.tolist() == [0] and rep.hidden.tolist() == [1, 2] and rep.n_matched == 1
    doc = rep.to_dict()
    assert (doc["n_markers_in_view"], doc["n_hidden"], doc["n_unmatched"]) == (1, 2, 0)
    assert marker_check(img, cam, X, r).to_dict()["n_unmatched"] == 2  # without the pass: both fail


def test_report_files_are_atomic(tmp_path):
    err = np.full((H, W), np.nan)
    err[10:20, 5:50] = np.linspace(0, 0.004, 45)
    path = write_error_heatmap(tmp_path / "heat.png", err)
    spec = oiio.ImageInput.open(str(path)).spec()
    assert (spec.width, spec.height) == (800, 590) and os.path.getsize(path) < 300_000
    write_json(tmp_path / "r.json", {"a": 1.0})
    with pytest.raises(ValueError, match="Out of range float values"):
        write_json(tmp_path / "r.json", {"a": float("nan")})
    assert json.loads((tmp_path / "r.json").read_text()) == {"a": 1.0}  # the old file survives a failed write
    assert sorted(p.name for p in tmp_path.iterdir()) == ["heat.png", "r.json"]


def _render_dir(tmp_path, cam, recorded):
    position, depth, _ = render_plane(cam)
    tmp_path.mkdir()
    write_render_passes(tmp_path / "dense.exr", position=position, depth=depth)
    write_json(tmp_path / "inputs.json", inputs_document(CameraRecord(recorded, 1)))
    return tmp_path


def test_compare_render_dir_and_cli(tmp_path, capsys):
    cam = camera()
    d = _render_dir(tmp_path / "ok", cam, cam)
    report = compare_render_dir(d)
    assert report["passed"] and report["markers"] is None and report["frame"] == 1
    assert json.loads((d / "report.json").read_text()) == report
    assert (d / "error_heatmap.png").is_file()
    assert main_compare(["--from-render", str(d), "--out", str(tmp_path / "copy")]) == 0
    assert "Synth frame 1:" in capsys.readouterr().out
    K = cam.K.copy()
    K[0, 2] += 1.0
    bad = _render_dir(tmp_path / "bad", cam, wc.Camera(K, cam.R, cam.C, W, H, "Off"))
    assert main_compare(["--from-render", str(bad)]) == 3
    assert "FAIL" in capsys.readouterr().out
    assert json.loads((bad / "report.json").read_text())["dense"]["reprojection_px"]["max"] == pytest.approx(1.0,
                                                                                                           abs=1e-3)
    capsys.readouterr()
    assert main_compare(["--from-render", str(tmp_path)]) == 2
    assert "not a render-check directory" in capsys.readouterr().err
    assert main_compare([str(tmp_path / "none.blend"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "o").exists()
    (tmp_path / "bad" / "inputs.json").write_text('{"format": "other"}')
    assert main_compare(["--from-render", str(bad)]) == 2
    assert "format must be 'warpcam.render_check/1'" in capsys.readouterr().err
    for extra in (["--frame", "3"], ["--camera", "x"], ["--blender", "blender"]):  # ignored before: frame 1 said
        assert main_compare(["--from-render", str(d), *extra]) == 2
        assert f"{extra[0]} choose what Blender renders" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # subprocess's timeout overflows beyond ~2.1e6 s: a traceback before
        main_compare([str(tmp_path / "none.blend"), "--out", str(tmp_path / "o"), "--timeout", "3e6"])
    assert "more than a week" in capsys.readouterr().err


def test_background_constant():
    assert BACKGROUND_DEPTH == 1e9


def test_inputs_markers_key_spelled_centres_is_still_read(tmp_path):
    # inputs.json files written before the spelling was unified name the marker centers "centres"
    cam = camera()
    d = _render_dir(tmp_path / "old", cam, cam)
    c = [[0.0, 0.0, 5.0], [1.0, -1.0, 6.0]]
    write_render_passes(d / "markers.exr", combined=np.zeros((cam.height, cam.width, 4), np.float32))
    for key in ("centres", "centers"):
        write_json(d / "inputs.json", inputs_document(CameraRecord(cam, 1), markers={
            "exr": "markers.exr", "names": ["a", "b"], key: c, "radii": [0.1, 0.1]}))
        doc, record = read_inputs(d)
        assert doc["markers"]["centers"] == c and "centres" not in doc["markers"]
        assert record.camera.name == cam.name


@pytest.mark.parametrize(("markers", "match"), [
    ({"names": ["a", "b"], "centers": [[0.0, 0.0, 5.0]], "radii": [0.1]}, r"one name per center \(1\), got 2"),
    ({"centers": [[0.0, 0.0, 5.0]], "radii": [-1.0]}, "radii finite and positive"),
    ({"centers": [[0.0, 0.0, 5.0]], "radii": [0.1, 0.2]}, r"one radius per center \(1\)"),
    ({"centers": [], "radii": []}, "non-empty list"),
    ({"centers": [[0.0, "x", 5.0]], "radii": [0.1]}, "must be numbers"),
    ({"centers": [[0.0, 0.0]], "radii": [0.1]}, r"\[x, y, z\]"),
])
def test_inputs_markers_are_checked_naming_the_file(tmp_path, markers, match):
    cam = camera()
    d = _render_dir(tmp_path / "m", cam, cam)
    write_json(d / "inputs.json", inputs_document(CameraRecord(cam, 1), markers={"exr": "markers.exr", **markers}))
    with pytest.raises(ValueError, match=match) as info:
        read_inputs(d)
    assert str(info.value).startswith(str(d / "inputs.json"))
