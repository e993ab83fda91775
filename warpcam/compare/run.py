"""A render-check directory: what Blender wrote (renders + ``inputs.json``) in, the report files out.

The Blender side (``blender_addon/render_check.py``) renders and writes, into one directory::

    inputs.json    {"format": "warpcam.render_check/1", "blender_version": str, "blend": str | null,
                    "camera": <a warpcam.cameras/1 document with one camera>,
                    "dense_exr": "dense.exr",
                    "markers": null | {"exr": "markers.exr", "names": [str], "centers": [[x, y, z]], "radii": [r]},
                    "render_seconds": {"dense": s, "markers": s | null}}
    dense.exr      1 sample, box filter 0.01 px: Position, Depth, Combined
    markers.exr    (scenes with markers) many samples, box filter 1 px: Combined

:func:`compare_render_dir` reads it (pure: NumPy, OpenImageIO, Warp; no ``bpy``) and writes ``report.json``,
``error_heatmap.png`` and, with markers, ``markers.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry.camera import Camera, OrthographicCamera
from ..io.atomic import AtomicFileSet
from ..io.cameras_json import CameraRecord, cameras_from_dict, dict_from_cameras
from ..io.exr import read_render_passes
from ..io.jsonfile import read_json
from .dense import TOL_DEPTH_REL, TOL_PX, reprojection_check, resolve_backend
from .markers import intensity_from_rgba, marker_check
from .report import REPORT_FORMAT, write_error_heatmap, write_json, write_marker_overlay

INPUTS_FORMAT = "warpcam.render_check/1"
INPUTS_NAME = "inputs.json"
REPORT_NAME = "report.json"
HEATMAP_NAME = "error_heatmap.png"
MARKERS_NAME = "markers.png"


def inputs_document(record: CameraRecord, *, dense_exr: str = "dense.exr", markers: dict | None = None,
                    blender_version: str = "", blend: str | None = None, render_seconds: dict | None = None) -> dict:
    """The ``inputs.json`` document (see the module docstring) for one camera record."""
    return {"format": INPUTS_FORMAT, "blender_version": blender_version, "blend": blend,
            "camera": dict_from_cameras([record]), "dense_exr": dense_exr, "markers": markers,
            "render_seconds": render_seconds or {}}


def read_inputs(directory) -> tuple[dict, CameraRecord]:
    """Parse and validate ``directory/inputs.json``; returns the document and its camera record."""
    path = Path(directory) / INPUTS_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: not a render-check directory")
    doc = read_json(path, "render-check inputs file")
    if not isinstance(doc, dict) or doc.get("format") != INPUTS_FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise ValueError(f"{path}: format must be {INPUTS_FORMAT!r}, got {got!r}")
    for key in ("camera", "dense_exr", "markers"):
        if key not in doc:
            raise ValueError(f"{path} is missing key {key!r}")
    try:
        records = cameras_from_dict(doc["camera"])
    except ValueError as exc:
        raise ValueError(f"{path}: camera: {exc}") from None
    if len(records) != 1:
        raise ValueError(f"{path}: camera must hold exactly one camera, got {len(records)}")
    _member(path, directory, "dense_exr", doc["dense_exr"])
    markers = doc["markers"]
    if markers is not None:
        if not isinstance(markers, dict):
            raise ValueError(f"{path}: markers must be an object or null, got {type(markers).__name__}")
        if "centres" in markers and "centers" not in markers:  # the key's spelling before warpcam 0.1's rename
            markers["centers"] = markers.pop("centres")
        missing = [k for k in ("exr", "centers", "radii") if k not in markers]
        if missing:
            raise ValueError(f"{path}: markers is missing keys {missing}")
        _member(path, directory, "markers.exr", markers["exr"])
        _check_markers(path, markers)
    return doc, records[0]


def _check_markers(path: Path, markers: dict) -> None:
    """The marker spheres of ``inputs.json``: (K, 3) finite centers, K positive finite radii, K names if any."""
    try:
        centers = np.asarray(markers["centers"], dtype=np.float64)
        radii = np.asarray(markers["radii"], dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: markers.centers and markers.radii must be numbers") from None
    if centers.ndim != 2 or centers.shape[1] != 3 or len(centers) == 0:
        raise ValueError(f"{path}: markers.centers must be a non-empty list of [x, y, z], got shape {centers.shape}")
    if radii.shape != (len(centers),):
        raise ValueError(f"{path}: markers.radii must hold one radius per center ({len(centers)}), got shape "
                         f"{radii.shape}")
    if not (np.all(np.isfinite(centers)) and np.all(np.isfinite(radii)) and np.all(radii > 0)):
        raise ValueError(f"{path}: markers.centers must be finite and markers.radii finite and positive")
    names = markers.get("names")
    if names is not None and (not isinstance(names, list) or len(names) != len(centers)):
        raise ValueError(f"{path}: markers.names must list one name per center ({len(centers)}), got "
                         f"{len(names) if isinstance(names, list) else type(names).__name__}")


def _member(path: Path, directory, key: str, name) -> Path:
    """``directory / name`` for a file name of ``inputs.json``, which must stay inside ``directory``."""
    if not isinstance(name, str) or not name or "\0" in name:
        raise ValueError(f"{path}: {key} must be a file name, got {name!r}")
    directory = Path(directory)
    target = directory / name
    if Path(name).is_absolute() or ".." in Path(name).parts or not target.resolve().is_relative_to(
            directory.resolve()):
        raise ValueError(f"{path}: {key} {name!r} points outside the render-check directory {directory}")
    return target


def compare_render_dir(directory, out_dir=None, *, camera: Camera | OrthographicCamera | None = None,
                       device: str | None = None, tol_px: float = TOL_PX, tol_depth_rel: float = TOL_DEPTH_REL,
                       marker_threshold: float | None = None, pictures: bool = True, backend: str = "auto",
                       reader: str = "auto") -> dict:
    """Check the renders of a render-check directory against its camera; write the report.

    Parameters
    ----------
    directory : str or os.PathLike
        Holds ``inputs.json`` and the EXRs it names.
    out_dir : str or os.PathLike, optional
        Where the report files go (default: ``directory``).
    camera : Camera or OrthographicCamera, optional
        Check against this camera instead of the recorded one (e.g. a third-party conversion's K).
    device : {"cpu", "cuda", "cuda:N", None}
        Warp device for the projection (None: CUDA when present, else CPU, as :func:`warpcam.project`).
    tol_px, tol_depth_rel : float
        Dense-check bounds (:func:`~warpcam.compare.dense.reprojection_check`).
    marker_threshold : float, optional
        Blob threshold on the Combined intensity (:func:`~warpcam.compare.markers.detect_blobs`); default
        a quarter of the brightest pixel (markers should be the brightest things in view).
    pictures : bool
        Also write ``error_heatmap.png`` (and ``markers.png``; drawn with matplotlib, or NumPy without it).
    backend : {'auto', 'warp', 'numpy'}
        Projection (:func:`~warpcam.compare.dense.reprojection_check`); "auto": Warp when installed.
    reader : {'auto', 'oiio', 'numpy'}
        EXR reader (:func:`~warpcam.io.exr.read_render_passes`); "auto": OpenImageIO when installed.

    Returns
    -------
    dict
        The report written to ``report.json`` (format ``warpcam.render_check_report/1``).
    """
    directory = Path(directory)
    out_dir = directory if out_dir is None else Path(out_dir)
    doc, record = read_inputs(directory)
    inputs = [directory / INPUTS_NAME, directory / doc["dense_exr"]]
    if doc["markers"] is not None:
        inputs.append(directory / doc["markers"]["exr"])
    names = [REPORT_NAME, *([HEATMAP_NAME] if pictures else []),
             *([MARKERS_NAME] if pictures and doc["markers"] is not None else [])]
    # all report files are checked now and written together at the end (out_dir made only then)
    outputs = AtomicFileSet([out_dir / n for n in names], inputs, make_parents=True,
                            stale=[out_dir / n for n in (HEATMAP_NAME, MARKERS_NAME) if n not in names])
    cam = record.camera if camera is None else camera
    backend = resolve_backend(backend)
    passes = read_render_passes(directory / doc["dense_exr"], ("position", "depth"), reader=reader)
    dense = reprojection_check(passes, cam, device=device, tol_px=tol_px, tol_depth_rel=tol_depth_rel,
                               backend=backend)
    files = {"report": REPORT_NAME}
    if pictures:
        files["heatmap"] = HEATMAP_NAME
    markers = None
    if doc["markers"] is not None:
        m = doc["markers"]
        combined = read_render_passes(directory / m["exr"], ("combined",), reader=reader).combined
        threshold = marker_threshold
        if threshold is None:
            threshold = 0.25 * float(intensity_from_rgba(combined).max()) or 1.0
        markers = marker_check(combined, cam, m["centers"], m["radii"], threshold=threshold, depth=passes.depth)
        if pictures:
            files["markers"] = MARKERS_NAME
    marker_doc = None if markers is None else {**markers.to_dict(), "threshold": threshold}
    passed = dense.passed and (marker_doc is None or marker_doc["n_unmatched"] == 0)
    report = {"format": REPORT_FORMAT, "camera": cam.name, "frame": record.frame,
              "blender_version": doc.get("blender_version", ""), "blend": doc.get("blend"),
              "camera_overridden": camera is not None, "dense": dense.to_dict(), "markers": marker_doc,
              "passed": bool(passed), "render_seconds": doc.get("render_seconds", {}), "files": files}
    with outputs:
        if pictures:
            write_error_heatmap(outputs.path(out_dir / HEATMAP_NAME), dense.error_px,
                                title=f"{cam.name or 'camera'}: |P X − pixel center| (Cycles Position pass)")
        if pictures and markers is not None:
            write_marker_overlay(outputs.path(out_dir / MARKERS_NAME), combined, markers.expected_px,
                                 markers.detected_px,
                                 title=f"{cam.name or 'camera'}: analytic P X (+) and blob centroids (o)")
        write_json(outputs.path(out_dir / REPORT_NAME), report)
    return report


def summary_line(report: dict) -> str:
    """One line for a UI or a log: max / p99 reprojection error, depth error, markers, PASS/FAIL."""
    d = report["dense"]
    text = (f"max {d['reprojection_px']['max']:.3g} px, p99 {d['reprojection_px']['p99']:.3g} px, "
            f"depth {d['depth_rel']['max']:.2g} rel, coverage {d['coverage']:.0%}")
    m = report.get("markers")
    if m and m["error_px"]:
        text += f"; markers {m['n_matched']}/{m['n_markers_in_view']} max {m['error_px']['max']:.3g} px"
    return text + (" — PASS" if report["passed"] else " — FAIL")
