"""OpenCV calibration files in ``cv2.FileStorage``'s YAML and JSON (read and written without OpenCV).

Keys (those of OpenCV's ``calibration.cpp`` sample and ROS ``camera_info`` files): ``image_width``,
``image_height``, ``camera_matrix`` (3×3, last row 0 0 1), ``distortion_coefficients`` (1×N, all zero:
warpcam has no distortion; the other names of :data:`DISTORTION_KEYS` are checked too, and a fisheye model
is refused even with zero coefficients) and the pose, world → camera, as ``R`` (3×3) and ``t`` (3×1) or
``rvec`` / ``tvec`` (``x_cam = R X + t``). Matrices are ``!!opencv-matrix`` (YAML) /
``"type_id": "opencv-matrix"`` (JSON) maps of ``rows, cols, dt, data`` (row-major); a plain
``{rows, cols, data}`` map or a nested list is read too, and in JSON the whole-line ``//`` comments that
``FileStorage.writeComment`` writes.

Conversion (``docs/formats.md``, *OpenCV*): OpenCV puts integer coordinates at pixel centers, so
``cx_opencv = cx − 0.5``, ``cy_opencv = cy − 0.5`` (:func:`~warpcam.geometry.camera.K_from_K_pixel_convention`);
``t = −R C``; the camera axes are warpcam's. A file without a pose is a camera at the world origin
(``R = I``, ``C = 0``: the world frame is the camera frame). One camera per file. OpenCV's camera model
has no skew (``cv2.projectPoints`` ignores ``camera_matrix[0, 1]``), so a skewed K is refused both ways, as
are orthographic cameras.

Only the subset of YAML that FileStorage writes is parsed: ``%YAML:1.0`` / ``---`` headers (optional: ROS
``camera_info`` files have none), block maps
by indentation, ``- `` sequences, flow ``[...]`` / ``{...}`` (over several lines) and plain or quoted scalars.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..geometry.camera import Camera, K_from_K_pixel_convention
from ..geometry.checks import as_size
from ..geometry.rotation_formats import C_from_Rt, R_from_rotvec, R_from_rounded
from ._records import as_records, integer, number, parse_json, require_pinhole
from .atomic import atomic_write
from .cameras_json import CameraRecord

YAML_HEADER = "%YAML:1.0\n---\n"
_DT = {"d": "float64", "f": "float32", "i": "int32", "s": "int16", "w": "uint16", "u": "uint8", "c": "int8"}
#: Rotation accuracy accepted from a file (``%.8g`` files); R is then made orthonormal.
ROTATION_ATOL = 1e-6


# -- writing ----------------------------------------------------------------------------------------------------

def _fmt(x: float) -> str:
    """Shortest float64 repr, always with a '.' or exponent so FileStorage reads a real."""
    s = repr(float(x))
    return s if any(c in s for c in ".en") else s + "."


def calibration_from_record(rec: CameraRecord) -> dict:
    """The file's fields: ``image_width``, ``image_height``, ``camera_matrix`` (OpenCV pixel convention),
    ``distortion_coefficients`` (five zeros), ``R``, ``t`` (3×1), plus ``camera_name`` when named."""
    cam = rec.camera
    if not isinstance(cam, Camera):
        raise ValueError(f"OpenCV's camera model is a pinhole: {type(cam).__name__} {cam.name!r} has no OpenCV form")
    K_cv = K_from_K_pixel_convention(cam.K, "corner", "opencv")
    K_cv[0, 1] = 0.0  # what is left of skew here is below SKEW_TOL_PX (callers refuse more: require_pinhole)
    out = {"image_width": cam.width, "image_height": cam.height, "camera_matrix": K_cv,
           "distortion_coefficients": np.zeros((1, 5)), "R": cam.R.copy(), "t": cam.t.reshape(3, 1)}
    if cam.name is not None:
        out["camera_name"] = cam.name
    return out


def yaml_text(fields: dict) -> str:
    """``cv2.FileStorage`` YAML of scalar, string and 2-D float64 matrix fields."""
    lines = [YAML_HEADER.rstrip("\n")]
    for key, value in fields.items():
        if isinstance(value, np.ndarray):
            lines += [f"{key}: !!opencv-matrix", f"   rows: {value.shape[0]}", f"   cols: {value.shape[1]}",
                      "   dt: d", f"   data: [ {', '.join(_fmt(v) for v in value.ravel())} ]"]
        elif isinstance(value, str):
            lines.append(f"{key}: {json.dumps(value, ensure_ascii=False)}")  # UTF-8 as is (no \u escapes)
        else:
            lines.append(f"{key}: {int(value)}")
    return "\n".join(lines) + "\n"


def json_document(fields: dict) -> dict:
    """``cv2.FileStorage`` JSON document of the same fields."""
    doc = {}
    for key, value in fields.items():
        if isinstance(value, np.ndarray):
            doc[key] = {"type_id": "opencv-matrix", "rows": value.shape[0], "cols": value.shape[1], "dt": "d",
                        "data": [float(v) for v in value.ravel()]}
        else:
            doc[key] = value
    return doc


def write_opencv(path, records, fmt: str | None = None) -> Path:
    """Write one camera as an OpenCV calibration file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        ``.yml`` / ``.yaml`` (YAML) or ``.json``.
    records : CameraRecord, Camera, or a sequence holding exactly one
    fmt : {"yaml", "json"}, optional
        Overrides the suffix.
    """
    records = as_records(records)
    if len(records) != 1:
        raise ValueError(f"an OpenCV calibration file holds one camera, got {len(records)} "
                         "(choose one, e.g. warpcam convert --camera NAME)")
    require_pinhole(records, "OpenCV's camera model")
    fmt = fmt or ("json" if Path(path).suffix.lower() == ".json" else "yaml")
    if fmt not in ("yaml", "json"):
        raise ValueError(f"fmt must be 'yaml' or 'json', got {fmt!r}")
    fields = calibration_from_record(records[0])
    if fmt == "yaml":
        text = yaml_text(fields)
    else:  # names in UTF-8 as they are: FileStorage reads no \u escapes
        text = json.dumps(json_document(fields), indent=4, allow_nan=False, ensure_ascii=False) + "\n"
    data = text.encode("utf-8")
    return atomic_write(path, lambda f: f.write(data))


# -- the FileStorage YAML subset --------------------------------------------------------------------------------

class _Lines:
    def __init__(self, path: Path, text: str):
        self.path = path
        self.items = []
        for n, raw in enumerate(text.splitlines(), start=1):
            body = raw.rstrip()
            stripped = body.lstrip()
            if not stripped or stripped.startswith("#") or (n <= 2 and stripped.startswith(("%YAML", "---"))):
                continue
            if "\t" in body[: len(body) - len(stripped)]:
                raise ValueError(f"{path}:{n}: tabs are not allowed in YAML indentation")
            self.items.append((n, len(body) - len(stripped), stripped))
        self.i = 0

    def peek(self):
        return self.items[self.i] if self.i < len(self.items) else None

    def error(self, n, msg):
        return ValueError(f"{self.path}:{n}: {msg}")


#: Deepest nesting of maps and sequences read (FileStorage writes three levels; deeper is not a calibration file).
MAX_NESTING = 64
_NUMBER = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def _scalar(text: str, lines: _Lines, n: int):
    text = text.strip()
    if text[:1] in "\"'":
        if len(text) < 2 or text[-1] != text[0]:
            raise lines.error(n, f"unterminated string {text!r}")
        if text[0] == "'":
            return text[1:-1]
        try:  # cv2.FileStorage escapes ' as \' inside double quotes, which JSON has not
            return json.loads(re.sub(r"(?<!\\)((?:\\\\)*)\\'", r"\1'", text))
        except json.JSONDecodeError as exc:
            raise lines.error(n, f"bad string {text!r}: {exc.msg}") from None
    if re.fullmatch(r"[-+]?\d+", text):
        return int(text)
    if _NUMBER.match(text):
        return float(text)
    if text.lower() in (".nan", "nan", ".inf", "-.inf", "+.inf", "inf", "-inf"):
        return float(text.lower().replace(".", ""))
    return text


def _flow(text: str, lines: _Lines, n: int):
    """Parse a flow value ``[...]`` / ``{...}`` (already joined over lines)."""
    pos = 0

    def skip():
        nonlocal pos
        while pos < len(text) and text[pos] in " \t\n":
            pos += 1

    def value(depth=1):
        nonlocal pos
        skip()
        if pos >= len(text):
            raise lines.error(n, "unexpected end of a [ ] / { } value")
        ch = text[pos]
        if ch in "[{":
            if depth > MAX_NESTING:
                raise lines.error(n, f"values nested deeper than {MAX_NESTING} levels")
            close = "]" if ch == "[" else "}"
            pos += 1
            out = [] if ch == "[" else {}
            skip()
            if pos < len(text) and text[pos] == close:
                pos += 1
                return out
            while True:
                if ch == "[":
                    out.append(value(depth + 1))
                else:
                    skip()
                    colon = text.find(":", pos)
                    if colon < 0:
                        raise lines.error(n, f"expected 'key: value' in {{...}} at {text[pos:pos + 20]!r}")
                    key = text[pos:colon].strip()
                    if key[:1] in "\"'":  # a quoted key ('no': PyYAML quotes YAML 1.1's booleans)
                        key = str(_scalar(key, lines, n))
                    pos = colon + 1
                    out[key] = value(depth + 1)
                skip()
                if pos < len(text) and text[pos] == ",":
                    pos += 1
                    continue
                if pos < len(text) and text[pos] == close:
                    pos += 1
                    return out
                raise lines.error(n, f"expected ',' or '{close}' at {text[pos:pos + 20]!r}")
        end = pos
        while end < len(text) and text[end] not in ",]}":
            end += 1
        token, pos = text[pos:end], end
        return _scalar(token, lines, n)

    out = value()
    skip()
    if pos != len(text):
        raise lines.error(n, f"unexpected text after a [ ] / {{ }} value: {text[pos:pos + 20]!r}")
    return out


def _join_flow(first: str, lines: _Lines, n: int) -> str:
    """Collect a flow value that may continue on the following lines until its brackets balance."""
    text = first
    while text.count("[") + text.count("{") > text.count("]") + text.count("}"):
        nxt = lines.peek()
        if nxt is None:
            raise lines.error(n, "unterminated [ ] / { } value (file truncated?)")
        lines.i += 1
        text += " " + nxt[2]
    return text


def _value(rest: str, lines: _Lines, n: int, indent: int, depth: int, in_map: bool = False):
    tag = None
    if rest.startswith("!!"):
        tag, _, rest = rest.partition(" ")
        rest = rest.strip()
    if rest.startswith(("[", "{")):
        value = _flow(_join_flow(rest, lines, n), lines, n)
    elif rest:
        value = _scalar(rest, lines, n)
    else:
        nxt = lines.peek()
        # a block below, or (a map's key only) a "- " sequence at the key's own indentation, as PyYAML writes
        nested = nxt is not None and (nxt[1] > indent or (in_map and nxt[1] == indent and _is_item(nxt[2])))
        if nested and depth >= MAX_NESTING:
            raise lines.error(nxt[0], f"values nested deeper than {MAX_NESTING} levels")
        value = _block(lines, nxt[1], depth + 1) if nested else None
    if tag == "!!opencv-matrix" and isinstance(value, dict):
        value = {"type_id": "opencv-matrix", **value}
    return value


#: A ``key: value`` (or ``key:``) line: a plain key, or a quoted one.
_MAP_ITEM = re.compile(r"""^(?:'[^']*'|"(?:[^"\\]|\\.)*"|[^\s'"\[{#][^:]*?)\s*:(?:\s|$)""")


def _is_item(text: str) -> bool:
    """A block sequence's ``- `` item line (``-5`` or ``-b: 1`` are not)."""
    return text == "-" or text.startswith("- ")


def _block(lines: _Lines, indent: int, depth: int = 1):
    first = lines.peek()
    if _is_item(first[2]):
        seq = []
        while (item := lines.peek()) is not None and item[1] == indent and _is_item(item[2]):
            n, _, text = item
            rest = text[1:].lstrip()
            column = indent + len(text) - len(rest)
            if _is_item(rest) or _MAP_ITEM.match(rest):
                # "- - 1.0" (PyYAML's nested lists) or "- key: value": a block starting on this line, at its column
                if depth >= MAX_NESTING:
                    raise lines.error(n, f"values nested deeper than {MAX_NESTING} levels")
                lines.items[lines.i] = (n, column, rest)
                seq.append(_block(lines, column, depth + 1))
                continue
            lines.i += 1
            seq.append(_value(rest, lines, n, indent, depth))
        return seq
    out = {}
    while (item := lines.peek()) is not None and item[1] >= indent:
        n, ind, text = item
        if ind != indent:
            raise lines.error(n, f"unexpected indentation ({ind} spaces, expected {indent})")
        key, colon, rest = text.partition(":")
        if not colon or not key.strip():
            raise lines.error(n, f"expected 'key: value', got {text!r}")
        lines.i += 1
        key = key.strip().strip("\"'")
        if key in out:
            raise lines.error(n, f"key {key!r} appears twice")
        out[key] = _value(rest.strip(), lines, n, indent, depth, in_map=True)
    return out


def parse_filestorage_yaml(path, text: str) -> dict:
    """The top-level map of a ``cv2.FileStorage`` YAML text (or a ROS ``camera_info`` file: the same subset
    without the ``%YAML:1.0`` header); ``ValueError`` names ``file:line``."""
    path = Path(path)
    lines = _Lines(path, text)  # the %YAML:1.0 header is optional (ROS camera_info files have none)
    if lines.peek() is None:
        raise ValueError(f"{path}: the file holds no keys")
    n, _, first = lines.peek()
    if first.startswith(("{", "[")):  # one flow value (PyYAML's default_flow_style=True)
        lines.i += 1
        doc = _flow(_join_flow(first, lines, n), lines, n)
    else:
        doc = _block(lines, lines.peek()[1])
    if lines.peek() is not None:
        n = lines.peek()[0]
        raise lines.error(n, "unexpected indentation")
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: the top level must be a map of keys")
    return doc


# -- reading ----------------------------------------------------------------------------------------------------

def _flat(key: str, value) -> tuple[np.ndarray, tuple[int, int] | None]:
    """Numbers of an opencv-matrix map or ``{rows, cols, data}`` map (with its shape), or of a (nested) list."""
    if isinstance(value, dict):
        for k in ("rows", "cols", "data"):
            if k not in value:
                raise ValueError(f"{key} is missing key {k!r}")
        rows, cols = integer(f"{key}.rows", value["rows"]), integer(f"{key}.cols", value["cols"])
        if "dt" in value and value["dt"] not in _DT:
            raise ValueError(f"{key}.dt must be one of {sorted(_DT)}, got {value['dt']!r}")
        data = value["data"]
        if not isinstance(data, list) or len(data) != rows * cols:
            count = len(data) if isinstance(data, list) else type(data).__name__
            raise ValueError(f"{key}.data must hold rows × cols = {rows * cols} numbers, got {count}")
        return np.array([number(f"{key}.data[{i}]", v) for i, v in enumerate(data)]), (rows, cols)
    if isinstance(value, list):
        flat: list = []
        stack = [value]
        while stack:
            item = stack.pop()
            if isinstance(item, list):
                stack.extend(reversed(item))
            else:
                flat.append(item)
        return np.array([number(f"{key}[{i}]", v) for i, v in enumerate(flat)]), None
    raise ValueError(f"{key} must be a matrix (opencv-matrix map or list), got {value!r:.60}")


def _matrix(key: str, value, shape: tuple[int, int]) -> np.ndarray:
    """A float64 matrix of ``shape`` (a vector may be stored as a row or a column)."""
    arr, stored = _flat(key, value)
    vector = 1 in shape
    ok = arr.size == shape[0] * shape[1] and (stored is None or stored == shape or (vector and 1 in stored))
    if not ok:
        got = f"{stored[0]}×{stored[1]}" if stored else f"{arr.size} numbers"
        raise ValueError(f"{key} must be {shape[0]}×{shape[1]}, got {got}")
    return arr.reshape(shape)


#: Keys that hold distortion coefficients in calibration files (OpenCV's samples, ROS, common scripts).
DISTORTION_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "dist_coeff", "distortion_coeffs",
                   "distortion", "dist", "D")
#: ROS ``distortion_model`` values whose coefficients, when all zero, leave a pinhole camera.
PINHOLE_DISTORTION_MODELS = ("plumb_bob", "rational_polynomial", "none", "")


def _check_pinhole_lens(doc: dict) -> None:
    """Refuse a lens warpcam cannot hold: non-zero distortion under any of :data:`DISTORTION_KEYS`, and a
    fisheye model (ROS ``distortion_model: equidistant``, OpenCV's ``fisheye_model: 1``) even with zero
    coefficients (a fisheye maps angles, not tangents, to pixels)."""
    model = doc.get("distortion_model")
    if model is not None and (not isinstance(model, str) or model.lower() not in PINHOLE_DISTORTION_MODELS):
        raise ValueError(f"distortion_model {model!r} is not a pinhole lens (warpcam reads "
                         f"{list(PINHOLE_DISTORTION_MODELS[:2])} with zero coefficients)")
    fisheye = doc.get("fisheye_model")
    if fisheye is not None and fisheye not in (0, 0.0, False, "0", "false"):
        raise ValueError(f"fisheye_model = {fisheye!r}: a fisheye lens is not a pinhole camera (warpcam has no "
                         "fisheye model; undistort first, cv2.fisheye.undistortImage)")
    for key in DISTORTION_KEYS:
        if key in doc:
            d, _ = _flat(key, doc[key])
            if np.any(d != 0.0):
                raise ValueError(f"{key} {d.ravel().tolist()} are not zero: warpcam cameras have no "
                                 "distortion (undistort first, cv2.undistort / getOptimalNewCameraMatrix)")


def record_from_calibration(doc: dict) -> CameraRecord:
    """The camera of a parsed calibration file (see the module docstring for keys and conventions)."""
    for key in ("image_width", "image_height", "camera_matrix"):
        if key not in doc:
            raise ValueError(f"missing key {key!r} (an OpenCV calibration file needs image_width, image_height, "
                             "camera_matrix)")
    w, h = integer("image_width", doc["image_width"]), integer("image_height", doc["image_height"])
    w, h = as_size("image_width", w), as_size("image_height", h)
    K_cv = _matrix("camera_matrix", doc["camera_matrix"], (3, 3))
    if K_cv[0, 1] != 0.0:
        raise ValueError(f"camera_matrix has skew {float(K_cv[0, 1])!r} at [0, 1], which OpenCV's camera model ignores "
                         "(cv2.projectPoints uses fx, fy, cx, cy only)")
    if K_cv[1, 0] != 0.0 or K_cv[2, 0] != 0.0 or K_cv[2, 1] != 0.0 or K_cv[2, 2] != 1.0:
        raise ValueError(f"camera_matrix must have the rows [fx, 0, cx], [0, fy, cy], [0, 0, 1] (OpenCV reads fx, fy, "
                         f"cx, cy and ignores the rest), got {K_cv.tolist()}")
    _check_pinhole_lens(doc)
    have_R, have_rvec = "R" in doc, "rvec" in doc
    if have_R and have_rvec:
        raise ValueError("give the pose as R, t or as rvec, tvec, not both")
    if have_R or have_rvec:
        t_key = "t" if have_R else "tvec"
        if t_key not in doc:
            raise ValueError(f"missing key {t_key!r} (the translation that goes with {'R' if have_R else 'rvec'})")
        if have_R:
            R = R_from_rounded("R", _matrix("R", doc["R"], (3, 3)), ROTATION_ATOL)
        else:
            R = R_from_rotvec(_matrix("rvec", doc["rvec"], (3, 1)).ravel())
        C = C_from_Rt(R, _matrix(t_key, doc[t_key], (3, 1)).ravel())
    else:
        if "t" in doc or "tvec" in doc:
            raise ValueError("a translation t / tvec needs its rotation R / rvec")
        R, C = np.eye(3), np.zeros(3)
    name = doc.get("camera_name")
    if name is not None and not isinstance(name, str):
        raise ValueError(f"camera_name must be a string, got {name!r}")
    try:
        K = K_from_K_pixel_convention(K_cv, "opencv", "corner")
        return CameraRecord(Camera(K, R, C, w, h, name))
    except ValueError as exc:
        raise ValueError(f"camera_matrix: {exc}") from exc


def read_opencv(path) -> list[CameraRecord]:
    """Read an OpenCV calibration file (YAML or JSON by content); ``ValueError`` names file and line or key."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path} is not UTF-8 text: {exc}") from exc
    if text.lstrip().startswith("{"):  # FileStorage.writeComment puts whole-line // comments in its JSON
        try:
            doc = parse_json(path, re.sub(r"(?m)^[ \t]*//.*$", "", text))  # blanked: line numbers kept
        except ValueError as json_error:
            try:  # YAML in flow style ({image_width: 640, ...}); else the JSON error
                doc = parse_filestorage_yaml(path, text)
            except ValueError:
                raise json_error from None
    else:
        doc = parse_filestorage_yaml(path, text)
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: the top level must be a map of keys")
    try:
        return [record_from_calibration(doc)]
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from exc
