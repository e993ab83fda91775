"""Export or import camera matrices without the UI.

Inside Blender (the .blend is already open)::

    blender -b scene.blend --python-exit-code 1 -P blender_addon/headless.py -- export --out cams.json \
        [--frames 1-250] [--cameras all | active | selected | NAME ...] [--npz]
    blender -b scene.blend --python-exit-code 1 -P blender_addon/headless.py -- import cams.json --save out.blend
    blender -b scene.blend --python-exit-code 1 -P blender_addon/headless.py -- compare --out report/ \
        [--camera NAME] [--frame N] [--render-only] [--no-markers]

With the ``bpy`` module (the .blend is a positional argument; ``import`` without one starts empty)::

    python blender_addon/headless.py export scene.blend --out cams.json [--frames 1-250]
    python blender_addon/headless.py import cams.json [scene.blend] --save out.blend
    python blender_addon/headless.py compare scene.blend --out report/ [--camera NAME] [--frame N]

``compare`` renders the camera with Cycles (``render_check.py``) and checks it against the render
(``warpcam.compare``): report.json, error_heatmap.png, markers.png in ``--out``. It exits 0 when the check
passes and 3 when it fails. ``--render-only`` writes just the renders and ``inputs.json``, for a Blender whose
Python lacks Warp and OpenImageIO (Debian's ``blender``); compare them with
``warpcam compare --from-render report/``.

Errors end the process with a message and exit status 1 (pass ``--python-exit-code 1`` to Blender,
which otherwise exits 0 after a Python error).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import re
import sys
from pathlib import Path


def _addon():
    """The add-on's ``operators``, wherever this script is: inside the add-on package, in an installed extension
    or legacy add-on (run by path with ``-P``), in a checkout's ``blender_addon/`` or a wheel's
    ``warpcam/blender_addon/``."""
    if __package__:
        from . import operators
        return operators
    here = Path(__file__).resolve().parent
    for module in list(sys.modules.values()):          # this Blender already has the add-on enabled
        init = getattr(module, "__file__", None)
        if init and Path(init).resolve() == here / "__init__.py":
            return importlib.import_module(module.__name__ + ".operators")
    # Load the folder as a package of its own name; never as ``warpcam``, which would shadow the package.
    name = here.name if here.name.isidentifier() and here.name != "warpcam" else "warpcam_addon"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, here / "__init__.py",
                                                      submodule_search_locations=[str(here)])
        package = importlib.util.module_from_spec(spec)
        sys.modules[name] = package
        try:
            spec.loader.exec_module(package)
        except BaseException:
            del sys.modules[name]
            raise
    return importlib.import_module(name + ".operators")


def parse_frames(text: str | None) -> range | None:
    """``"A-B"`` → ``range(A, B + 1)``, ``"A"`` → ``range(A, A + 1)``, None → None (current frame)."""
    if text is None:
        return None
    m = re.fullmatch(r"\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*)?", text)  # negative frames too: -5--1 (--frames=-5--1)
    if m is None:
        raise argparse.ArgumentTypeError(f"--frames must be A-B or A (integers), got {text!r}")
    first = int(m.group(1))
    last = first if m.group(2) is None else int(m.group(2))
    if last < first:
        raise argparse.ArgumentTypeError(f"--frames {text!r} is an empty range")
    return range(first, last + 1)


def build_parser(in_blender: bool) -> argparse.ArgumentParser:
    blend_help = "the .blend to open" + (" (default: the one Blender opened)" if in_blender else "")
    parser = argparse.ArgumentParser(prog="headless.py", description="warpcam camera matrices, headless")
    sub = parser.add_subparsers(dest="command", required=True)
    exp = sub.add_parser("export", help="write a warpcam.cameras/1 JSON")
    exp.add_argument("blend", nargs="?" if in_blender else None, help=blend_help)
    exp.add_argument("--out", required=True, help="output .json")
    exp.add_argument("--frames", type=parse_frames, default=None, help="A-B or A (default: current frame)")
    exp.add_argument("--cameras", nargs="+", default=["active"],
                     help="'active', 'selected', 'all' or camera object names")
    exp.add_argument("--npz", action="store_true", help="also write stacked arrays to OUT with suffix .npz")
    imp = sub.add_parser("import", help="create/update cameras from a JSON or bare P, then save")
    imp.add_argument("file", help=".json, or a bare 3×4 P in .txt / .npy")
    imp.add_argument("blend", nargs="?", help=blend_help + " (default: an empty scene)")
    imp.add_argument("--save", required=True, help="the .blend to save")
    imp.add_argument("--width", type=int, default=1920, help="image width of a bare P")
    imp.add_argument("--height", type=int, default=1080, help="image height of a bare P")
    imp.add_argument("--name", default="Camera", help="camera name for a bare P")
    imp.add_argument("--max-skew-px", type=float, default=None,
                     help="largest pixel error accepted from dropping a camera's skew (Blender has none; default "
                          "0.01): more is refused")
    cmp = sub.add_parser("compare", help="render with Cycles and check the camera model against the render")
    cmp.add_argument("blend", nargs="?" if in_blender else None, help=blend_help)
    cmp.add_argument("--out", required=True, help="report directory (created)")
    cmp.add_argument("--camera", default=None, help="camera object name (default: the scene camera)")
    cmp.add_argument("--frame", type=int, default=None, help="frame to render (default: the current frame)")
    cmp.add_argument("--render-only", action="store_true",
                     help="write the renders and inputs.json only (compare later with warpcam compare --from-render)")
    cmp.add_argument("--no-markers", action="store_true", help="skip the marker render even if the scene has markers")
    return parser


def _export(bpy, operators, args) -> str:
    context = bpy.context
    lo, hi = operators.scene_io.FRAME_RANGE
    if args.frames is not None and not (lo <= args.frames.start and args.frames.stop - 1 <= hi):
        raise ValueError(f"--frames {args.frames.start}-{args.frames.stop - 1}: Blender's frames go from {lo} to {hi}"
                         " (it would show the last one for every frame beyond)")
    keyword = args.cameras[0].upper() if len(args.cameras) == 1 else None
    if keyword in ("ACTIVE", "SELECTED", "ALL"):
        records, paths = operators.export_cameras(context, args.out, keyword, args.frames, args.npz)
    else:
        objects = []
        for name in args.cameras:
            obj = context.scene.objects.get(name)
            if obj is None or obj.type != "CAMERA":
                raise ValueError(f"no camera object named {name!r} in scene {context.scene.name!r}")
            objects.append(obj)
        npz = operators.npz_beside(args.out) if args.npz else None
        records = operators.scene_io.records_from_scene(context, objects, args.frames)
        paths = [operators.cameras_json.write_cameras_json(args.out, records)]
        if npz is not None:
            paths.append(operators.cameras_json.write_cameras_npz(npz, records))
    return f"wrote {len(records)} camera matrices to {', '.join(map(str, paths))}"


def _import(bpy, operators, args) -> str:
    skew = operators.scene_io.IMPORT_SKEW_PX if args.max_skew_px is None else args.max_skew_px
    if not skew >= 0:
        raise ValueError(f"--max-skew-px must be ≥ 0, got {args.max_skew_px}")
    objects, residual, notes = operators.import_cameras(bpy.context, args.file, args.width, args.height, args.name,
                                                        skew)
    bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.save).resolve()))
    lines = [*notes, f"imported {len(objects)} camera(s), largest residual {residual:.3g} px; saved {args.save}"]
    return "\n".join(lines)


def _compare(bpy, operators, args) -> tuple[str, int]:
    render_check = operators.render_check
    scene = bpy.context.scene
    if args.camera is None:
        obj = scene.camera
        if obj is None:
            raise ValueError(f"scene {scene.name!r} has no camera; pass --camera NAME")
    else:
        obj = scene.objects.get(args.camera)
        if obj is None:
            raise ValueError(f"no camera object named {args.camera!r} in scene {scene.name!r}")
        if obj.type != "CAMERA":
            raise ValueError(f"{args.camera!r} in scene {scene.name!r} is a {obj.type.lower()} object, not a camera")
    if args.render_only:
        render_check.render_check_dir(bpy.context, obj, args.out, args.frame, markers=not args.no_markers)
        return f"wrote the renders of {obj.name!r} and inputs.json to {args.out}", 0
    compare, _ = render_check.preflight(args.out)
    render_check.render_check_dir(bpy.context, obj, args.out, args.frame, markers=not args.no_markers)
    report = compare.compare_render_dir(args.out)
    return f"{obj.name} frame {report['frame']}: {compare.summary_line(report)}", 0 if report["passed"] else 3


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns 0 (``compare``: 0 passed, 3 failed), or raises SystemExit with the error message."""
    import bpy

    in_blender = bool(bpy.app.binary_path) and "--" in sys.argv
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if in_blender else sys.argv[1:]
    args = build_parser(in_blender).parse_args(argv)
    operators = _addon()
    try:
        if args.blend:
            bpy.ops.wm.open_mainfile(filepath=str(Path(args.blend).resolve()))
        elif not in_blender:
            bpy.ops.wm.read_factory_settings(use_empty=True)
        if args.command == "compare":
            message, status = _compare(bpy, operators, args)
        else:
            message, status = (_export if args.command == "export" else _import)(bpy, operators, args), 0
    except (ValueError, TypeError, OSError, RuntimeError, ImportError) as exc:
        raise SystemExit(f"warpcam {args.command} failed: {exc}") from exc
    print(message)
    return status


if __name__ == "__main__":
    sys.exit(main())
