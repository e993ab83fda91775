"""The engine's camera representation: :class:`CameraSpec` in, one :class:`CameraData` per camera out.

:class:`CameraData` is the one definition of what a kernel knows about a camera. Every other layout is derived
from its field list: the NumPy structured table :data:`CAMERA_DTYPE` that :func:`camera_data` fills on the host,
the rows of :func:`camera_rows` — float64 fields in one array, 32-bit fields in another — with their column
offsets :data:`ROW` and :data:`ROW32` (which the CUDA table kernels read through ``wp.static(ROW.<field>)``, never a
literal index), and the by-value struct of :func:`camera_struct`.
"""

from __future__ import annotations

import ctypes
import types
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..geometry.bodies import Ellipsoid
from ..geometry.camera import Camera, OrthographicCamera
from ..geometry.checks import as_float_array, as_P, as_size
from ..geometry.decompose import KRC_from_P


@wp.struct
class CameraData:
    """One camera, prepared on the host in float64. The body fields come last (from ``has_body`` on): a kernel
    without a body stages only the fields before them."""

    R: wp.mat33d  # world → camera rotation
    C: wp.vec3d  # camera center (perspective) or a point on the camera plane (affine)
    fx: wp.float32
    fy: wp.float32
    skew: wp.float32
    cx: wp.float32
    cy: wp.float32
    affine: wp.int32  # 0: perspective u = K (x/z); 1: affine u = K (x, y, 1) with depth z
    u_lo: wp.float32  # −margin
    u_hi: wp.float32  # width + margin
    v_lo: wp.float32
    v_hi: wp.float32
    near: wp.float32
    far: wp.float32
    has_body: wp.int32
    body_c: wp.vec3d  # camera center in the body's unit-sphere frame
    body_S: wp.mat33d  # world vector → body unit-sphere frame: diag(1/radii) R_body
    body_cc1: wp.float64  # |body_c|² − 1
    body_tol: wp.float64  # world units


#: NumPy layout of :class:`CameraData` (``wp.array(table, dtype=CameraData)`` takes it), fields in its order
CAMERA_DTYPE = np.dtype(CameraData.numpy_dtype())


def _wide(name: str) -> bool:
    """Whether field ``name`` of CameraData is float64 (a column of the float64 rows), else 32-bit."""
    return CAMERA_DTYPE[name].base == np.float64


def _row_offsets(wide: bool) -> dict[str, int]:
    """Column of each field's first value in a row of the float64 fields (``wide``) or of the 32-bit ones: fields
    in order, matrices row-major (as NumPy)."""
    offsets, column = {}, 0
    for name in CAMERA_DTYPE.names:
        if _wide(name) == wide:
            offsets[name] = column
            column += int(np.prod(CAMERA_DTYPE[name].shape, dtype=np.int64))  # mat33d 9, vec3d 3, a scalar 1
    offsets["end"] = column
    return offsets


#: Column offsets of the float64 rows of :func:`camera_rows`, by field name (``ROW.R`` = 0, ``ROW.C`` = 9, then
#: the body's float64 fields; ``ROW.end``: used)
ROW = types.SimpleNamespace(**_row_offsets(True))
#: Column offsets of the 32-bit rows of :func:`camera_rows` (``ROW32.fx`` = 0, …, ``ROW32.has_body``), float32
#: values: the float32 fields as they are, the int32 flags as 0.0 / 1.0. A kernel reads them without the float64 →
#: float32 conversion that a float64 column would cost in its camera loop (on the H100/H200, 16 conversions a
#: clock per multiprocessor against 64 float64 or 128 float32 operations).
ROW32 = types.SimpleNamespace(**_row_offsets(False))
#: float64 columns per camera row: the float64 fields, padded to an even count (16-byte rows)
TABLE_FIELDS = ROW.end + ROW.end % 2
#: the leading float64 columns that the projection needs (the body's follow): the no-body kernel stages only these
TABLE_FIELDS_NO_BODY = ROW.body_c
#: float32 columns per camera row: the 32-bit fields, padded to a multiple of four (16-byte rows)
TABLE_FIELDS32 = ROW32.end + (-ROW32.end) % 4
#: Cameras per launch of the CUDA table kernels (their shared-memory tiles: TABLE_CAMERAS × TABLE_FIELDS float64
#: and TABLE_CAMERAS × TABLE_FIELDS32 float32)
TABLE_CAMERAS = 64
_BODY_FIELDS = ("has_body", "body_c", "body_S", "body_cc1", "body_tol")
if CAMERA_DTYPE.names[-len(_BODY_FIELDS):] != _BODY_FIELDS or ROW.body_c != 12:
    raise RuntimeError("CameraData's body fields must come last and R, C be its only other float64 fields "
                       "(TABLE_FIELDS_NO_BODY stages those)")


@dataclass(frozen=True)
class CameraSpec:
    """A camera as the engine sees it: K, R, C in float64, size, and whether it is affine."""

    K: np.ndarray
    R: np.ndarray
    C: np.ndarray
    width: int
    height: int
    affine: bool
    name: str | None = None


def camera_specs(cameras, image_size=None) -> list[CameraSpec]:
    """Normalise ``cameras``: a Camera or OrthographicCamera, a sequence of them, or a (3, 4) / (M, 3, 4)
    stack of finite P with ``image_size`` (W, H) or (M, 2)."""
    if isinstance(cameras, (Camera, OrthographicCamera)):
        cameras = [cameras]
    if isinstance(cameras, (list, tuple)) and all(isinstance(c, (Camera, OrthographicCamera)) for c in cameras):
        if image_size is not None:
            raise ValueError("image_size is only for stacks of P; Camera objects carry their own size")
        return [CameraSpec(c.K, c.R, c.C, c.width, c.height, isinstance(c, OrthographicCamera), c.name)
                for c in cameras]
    Ps = as_float_array("cameras", cameras)
    if Ps.ndim == 2:
        Ps = Ps[None]
    if Ps.ndim != 3 or Ps.shape[1:] != (3, 4):
        raise ValueError(f"cameras must be a Camera, a list of cameras, or P of shape (3, 4) or (M, 3, 4), "
                         f"got shape {Ps.shape}")
    if image_size is None:
        raise ValueError("a stack of P needs image_size=(width, height) or an (M, 2) array of sizes")
    sizes = np.asarray(image_size)
    if sizes.shape == (2,):
        sizes = np.broadcast_to(sizes, (len(Ps), 2))
    if sizes.shape != (len(Ps), 2):
        raise ValueError(f"image_size must be (width, height) or shape ({len(Ps)}, 2), got shape {sizes.shape}")
    specs = []
    for m, P in enumerate(Ps):
        P = as_P(f"cameras[{m}]", P)
        try:  # after as_P, KRC_from_P refuses only a singular M: the geometry core's affine test
            K, R, C = KRC_from_P(P)
        except ValueError as err:
            raise ValueError(f"cameras[{m}] is an affine P (M singular): a P at infinity does not say which "
                             "way the camera looks; pass an OrthographicCamera(K, R, C, width, height)") from err
        specs.append(CameraSpec(K, R, C, as_size("width", sizes[m, 0]), as_size("height", sizes[m, 1]), False))
    return specs


def _per_camera(name: str, value, m: int, default: float):
    """A per-camera setting as a float (the same for every camera) or an (m,) float64 array."""
    if value is None:
        return default
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = float(value)
        if value != value:
            raise ValueError(f"{name} must not be NaN")
        return value
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ValueError(f"{name} must be a number or one per camera ({m},), got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ValueError(f"{name} must not be NaN")
    return arr


_BIG = float(np.finfo(np.float32).max)


_TABLES: OrderedDict = OrderedDict()  # recent tables of read-only cameras: key → (the keyed arrays, table)
_TABLES_KEPT = 32
_KEPT: dict = {}  # id(table) → table, for the tables in _TABLES
_DEVICE_CAMS: dict = {}  # (id(table), device) → the cameras as that device's kernels take them (tables in _KEPT)


def _table_key(specs: list[CameraSpec], near, far, margin_px, body, body_tol):
    """A cache key for a call whose cameras are read-only arrays (``Camera`` objects) and whose settings are
    scalars; None otherwise. The cache holds the arrays, so their ids cannot be reused while the key lives."""
    if body is not None or len(specs) > 8:
        return None
    for v in (near, far, margin_px, body_tol):
        if not (v is None or type(v) in (int, float)):
            return None
    arrays = [a for sp in specs for a in (sp.K, sp.R, sp.C)]
    if any(a.flags.writeable for a in arrays):
        return None
    return (tuple(id(a) for a in arrays), tuple((sp.width, sp.height, sp.affine) for sp in specs), near, far,
            margin_px, body_tol), arrays


def camera_data(specs: list[CameraSpec], near, far, margin_px, body: Ellipsoid | None, body_tol) -> np.ndarray:
    """The kernels' camera table: an (M,) structured array of :data:`CAMERA_DTYPE` (host side, float64).

    Tables of up to 8 read-only cameras (``Camera`` objects) with scalar settings and no body are kept (the last
    32): the next call with the same cameras gets the same read-only table back, and with it the cameras
    already prepared for its device (:func:`device_cameras`)."""
    keyed = _table_key(specs, near, far, margin_px, body, body_tol)
    if keyed is not None:
        hit = _TABLES.get(keyed[0])
        if hit is not None:
            _TABLES.move_to_end(keyed[0])
            return hit[1]
    table = _camera_table(specs, near, far, margin_px, body, body_tol)
    if keyed is not None:
        table.flags.writeable = False
        _TABLES[keyed[0]] = (keyed[1], table)
        _KEPT[id(table)] = table
        while len(_TABLES) > _TABLES_KEPT:
            _, (_, old) = _TABLES.popitem(last=False)
            _KEPT.pop(id(old), None)
            for key in [k for k in _DEVICE_CAMS if k[0] == id(old)]:
                del _DEVICE_CAMS[key]
    return table


def _camera_table(specs: list[CameraSpec], near, far, margin_px, body: Ellipsoid | None, body_tol) -> np.ndarray:
    m = len(specs)
    near = _per_camera("near", near, m, -np.inf)
    far = _per_camera("far", far, m, np.inf)
    margin = _per_camera("margin_px", margin_px, m, 0.0)
    if np.any(np.greater(near, far)):
        raise ValueError(f"near must not exceed far, got near={near}, far={far}")
    if np.any(np.less(margin, 0)) or not np.all(np.isfinite(margin)):
        raise ValueError(f"margin_px must be finite and non-negative, got {margin}")
    if body is not None and not isinstance(body, Ellipsoid):
        raise TypeError(f"body must be a warpcam Ellipsoid (e.g. wc.WGS84, wc.MOON), got {type(body).__name__}")
    if body is not None:
        body_tol = 1e-7 * float(body.radii.max()) if body_tol is None else float(body_tol)
        if not body_tol >= 0:
            raise ValueError(f"body_tol must be non-negative, got {body_tol}")
    t = np.zeros(m, dtype=CAMERA_DTYPE)
    if m == 0:
        return t
    if m == 1:  # the common small call: no stacking
        s = specs[0]
        K = s.K[None]
        C = s.C[None]
        t["R"][0] = s.R
        t["C"][0] = s.C
        widths, heights = s.width, s.height
    else:
        K = np.array([s.K for s in specs])  # (np.array stacks small arrays twice as fast as np.stack)
        C = np.array([s.C for s in specs])
        t["R"] = np.array([s.R for s in specs])
        t["C"] = C
        widths, heights = [s.width for s in specs], [s.height for s in specs]
    if np.abs(K).max() >= _BIG:
        raise ValueError(f"K has entries up to {np.abs(K).max():.3g} px, beyond the kernels' float32 range "
                         f"({_BIG:.3g}): the field of view or pixel size is out of range")
    t["fx"], t["fy"], t["skew"], t["cx"], t["cy"] = K[:, 0, 0], K[:, 1, 1], K[:, 0, 1], K[:, 0, 2], K[:, 1, 2]
    t["affine"] = [int(s.affine) for s in specs]
    t["u_lo"], t["v_lo"] = np.negative(margin), np.negative(margin)
    t["u_hi"] = np.add(widths, margin)
    t["v_hi"] = np.add(heights, margin)
    t["near"], t["far"] = np.clip(near, -_BIG, _BIG), np.clip(far, -_BIG, _BIG)
    if body is not None:
        c = (C - body.center) @ body.S.T
        t["has_body"] = 1
        t["body_c"] = c
        t["body_S"] = body.S
        t["body_cc1"] = np.einsum("ij,ij->i", c, c) - 1.0
        t["body_tol"] = body_tol
    return t


def camera_rows(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of a :func:`camera_data` table for the CUDA table kernels' shared-memory tiles: (M, TABLE_FIELDS)
    float64, columns at :data:`ROW`, and (M, TABLE_FIELDS32) float32, columns at :data:`ROW32` (its int32 fields
    are small flags, exact in float32)."""
    m = len(table)
    rows, rows32 = np.zeros((m, TABLE_FIELDS)), np.zeros((m, TABLE_FIELDS32), np.float32)
    for name in CAMERA_DTYPE.names:
        dest, col = (rows, getattr(ROW, name)) if _wide(name) else (rows32, getattr(ROW32, name))
        vals = np.asarray(table[name], dest.dtype).reshape(m, -1)
        dest[:, col:col + vals.shape[1]] = vals
    return rows, rows32


def camera_struct(row: np.ndarray):
    """One row of a :func:`camera_data` table as a CameraData value (for kernels that take one camera by value:
    its fields then sit in the GPU's constant bank instead of registers). The row's bytes are copied into the
    struct's ctypes buffer, which is what a launch reads (the instance's Python attributes are not refreshed)."""
    cam = CameraData()
    ctypes.memmove(ctypes.addressof(cam.__ctype__()), np.ascontiguousarray(row).ctypes.data, CAMERA_DTYPE.itemsize)
    return cam


def device_cameras(table: np.ndarray, dev: str):
    """:func:`prepare_device_cameras`, kept for the tables :func:`camera_data` keeps."""
    if _KEPT.get(id(table)) is table:  # a table camera_data keeps
        key = (id(table), dev)
        cams = _DEVICE_CAMS.get(key)
        if cams is None:
            cams = _DEVICE_CAMS[key] = prepare_device_cameras(table, dev)
        return cams
    return prepare_device_cameras(table, dev)


def prepare_device_cameras(table: np.ndarray, dev: str):
    """The cameras as the launch device's kernel takes them. CPU: the table as a Warp array. CUDA, one camera:
    a CameraData value (kernel parameters live in the constant bank: 32 registers, full occupancy). CUDA, M
    cameras: [(m0, m1, rows, rows32, has_body)] groups of up to TABLE_CAMERAS rows of :func:`camera_rows`, uploaded
    once, that the table kernels stage in shared memory."""
    if dev == "cpu":  # a zero-copy view (wp.array(table, dtype=...) converts field by field: ~80 us a call)
        cams = wp.array(ptr=table.ctypes.data, dtype=CameraData, shape=(len(table),), device="cpu")
        cams._ref = table
        return cams
    if len(table) == 1:
        return camera_struct(table[0])
    rows, rows32 = camera_rows(table)
    g = TABLE_CAMERAS
    return [(m0, min(m0 + g, len(rows)), wp.array(rows[m0:m0 + g], dtype=wp.float64, device=dev),
             wp.array(rows32[m0:m0 + g], dtype=wp.float32, device=dev), bool(table["has_body"][m0:m0 + g].any()))
            for m0 in range(0, len(rows), g)]
