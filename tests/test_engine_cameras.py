"""The engine's camera layouts (one CameraData definition, row columns derived from it) and the compact result's
DataFrame."""

import sys

import numpy as np
import pytest
import warp as wp

import warpcam as wc
from warpcam.engine.cameras import (
    CAMERA_DTYPE,
    ROW32,
    CameraData,
    camera_data,
    camera_rows,
    camera_specs,
    camera_struct,
)
from warpcam.engine.kernels import body_from_row, camera_from_row


@wp.kernel
def _struct_from_rows_kernel(rows: wp.array2d(dtype=wp.float64), rows32: wp.array2d(dtype=wp.float32),
                             out: wp.array(dtype=CameraData)):
    m = wp.tid()
    cam = camera_from_row(rows, rows32, m)
    if rows32[m, wp.static(ROW32.has_body)] != 0.0:  # as the table kernel's body step reads them
        cam = body_from_row(cam, rows, m)
    out[m] = cam


@wp.kernel
def _struct_by_value_kernel(cam: CameraData, out: wp.array(dtype=CameraData)):
    out[0] = cam


def _table(with_body: bool = True):
    rng = np.random.default_rng(21)
    cams = [wc.Camera(wc.K_from_params(700 + 10 * k, 650, 3.5, 320 + k, 240),
                      wc.R_from_euler(rng.uniform(-3, 3, 3), "xyz"), rng.normal(size=3) * 100, 640 + k, 480)
            for k in range(3)]
    cams.append(wc.OrthographicCamera(wc.K_from_params(2, 2, 0, 5, 5), np.eye(3), [0, 0, 0], 10, 10))
    body = wc.Ellipsoid([1.0, -2.0, 0.5], [3.0, 2.0, 1.0], wc.R_from_euler([10, 20, 30], "xyz", degrees=True))
    table = camera_data(camera_specs(cams), [0.1, 0.2, 0.3, 0.4], 1e4, [0.0, 1.5, 2.0, 0.0],
                        body if with_body else None, None)
    return table, cams, body


def _assert_table_equal(got: np.ndarray, want: np.ndarray) -> None:
    for name in CAMERA_DTYPE.names:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


def test_table_holds_the_cameras_fields():
    """The NumPy table against the cameras it was built from (K, R, C, size, margin, body frame in float64)."""
    table, cams, body = _table()
    for m, cam in enumerate(cams):
        row = table[m]
        np.testing.assert_array_equal(row["R"], cam.R)
        np.testing.assert_array_equal(row["C"], cam.C)
        np.testing.assert_array_equal([row["fx"], row["fy"], row["skew"], row["cx"], row["cy"]],
                                      np.float32([cam.K[0, 0], cam.K[1, 1], cam.K[0, 1], cam.K[0, 2], cam.K[1, 2]]))
        assert row["affine"] == int(isinstance(cam, wc.OrthographicCamera))
        margin = [0.0, 1.5, 2.0, 0.0][m]
        assert (row["u_lo"], row["u_hi"], row["v_hi"]) == (-margin, cam.width + margin, cam.height + margin)
        c = (cam.C - body.center) @ body.S.T
        np.testing.assert_allclose(row["body_c"], c, rtol=1e-15)
        assert row["body_cc1"] == pytest.approx(c @ c - 1.0, rel=1e-15)


@pytest.mark.parametrize("with_body", [True, False])
def test_row_columns_read_back_every_field(device, with_body):
    """The CUDA table kernels' reader (float64 columns from ROW, 32-bit ones from ROW32) rebuilds each camera of the
    rows exactly, with and without a body (without one, no body field is read: they stay zero, as in the table)."""
    table, _, _ = _table(with_body)
    assert bool(table["has_body"].all()) == with_body
    rows, rows32 = camera_rows(table)
    assert (rows.dtype, rows32.dtype) == (np.float64, np.float32)
    out = wp.zeros(len(table), dtype=CameraData, device=device)
    wp.launch(_struct_from_rows_kernel, dim=len(table), inputs=[wp.array(rows, device=device),
                                                                wp.array(rows32, device=device)], outputs=[out],
              device=device)
    _assert_table_equal(out.numpy(), table)


def test_camera_struct_by_value_is_the_row(device):
    """The one-camera CUDA kernel's by-value struct (the row's bytes) holds every field of the table."""
    table, _, _ = _table()
    for m in range(len(table)):
        out = wp.zeros(1, dtype=CameraData, device=device)
        wp.launch(_struct_by_value_kernel, dim=1, inputs=[camera_struct(table[m])], outputs=[out], device=device)
        _assert_table_equal(out.numpy(), table[m:m + 1])


def _compact_scene():
    rng = np.random.default_rng(22)
    cams = [wc.Camera.look_at(rng.normal(size=3) * 5, [0, 0, 0], [0, 0, 1], wc.K_from_fov(70, 200, 100), 200, 100)
            for _ in range(3)]
    return rng.normal(size=(5000, 3)), cams


def test_compact_to_dataframe_matches_the_arrays():
    pytest.importorskip("pandas")
    X, cams = _compact_scene()
    c = wc.project(X, cams, device="cpu", compact=True)
    df = c.to_dataframe()
    assert list(df.columns) == ["camera_index", "point_index", "u", "v", "depth"]
    assert len(df) == int(c.offsets[-1]) > 0
    np.testing.assert_array_equal(df["camera_index"].to_numpy(), c.camera_index)
    np.testing.assert_array_equal(df["point_index"].to_numpy(), c.point_index)
    np.testing.assert_array_equal(df[["u", "v"]].to_numpy(), c.uv)
    np.testing.assert_array_equal(df["depth"].to_numpy(), c.depth)
    assert df["u"].dtype == np.float32 and df["point_index"].dtype == np.int64
    np.testing.assert_array_equal(df.groupby("camera_index").size().to_numpy(), c.counts[c.counts > 0])
    # against the dense result: the same points, in np.nonzero order
    dense = wc.project(X, cams, device="cpu")
    cam_i, pt_i = np.nonzero(dense.culled == 0)
    np.testing.assert_array_equal(df["point_index"].to_numpy(), pt_i)
    np.testing.assert_array_equal(df["u"].to_numpy(), dense.uv[cam_i, pt_i, 0])


def test_to_dataframe_of_warp_arrays_on_their_device(device):
    """Warp result arrays (on CUDA: device memory) come to the host, column for column."""
    pytest.importorskip("pandas")
    X, cams = _compact_scene()
    c = wc.project(wp.array(X, dtype=wp.float64, device=device), cams, compact=True)
    assert isinstance(c.uv, wp.array) and str(c.uv.device) == str(wp.get_device(device))
    df = c.to_dataframe()
    assert len(df) == int(c.offsets[-1]) > 0
    np.testing.assert_array_equal(df["camera_index"].to_numpy(), c.camera_index.numpy())
    np.testing.assert_array_equal(df["point_index"].to_numpy(), c.point_index.numpy())
    np.testing.assert_array_equal(df[["u", "v"]].to_numpy(), c.uv.numpy())
    np.testing.assert_array_equal(df["depth"].to_numpy(), c.depth.numpy())


def test_to_dataframe_without_pandas_names_the_install(monkeypatch):
    X, cams = _compact_scene()
    c = wc.project(X[:100], cams, device="cpu", compact=True)
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match="pip install pandas"):
        c.to_dataframe()
