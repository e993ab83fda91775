"""Export or import camera matrices without the UI.

Inside Blender (the .blend is already open)::

    blender -b scene.blend --python-exit-code 1 -P blender_addon/headless.py -- export --out cams.json \
        [--frames 1-250] [--cameras all | active | selected | NAME ...] [--npz]
    blender -b scene.blend --python-exit-code 1 -P blender_addon/headless.py -- import cams.json --save out.blend

With the ``bpy`` module (the .blend is a positional argument; ``import`` without one starts empty)::

    python blender_addon/headless.py export scene.blend --out cams.json [--frames 1-250]
    python blender_addon/headless.py import cams.json [scene.blend] --save out.blend

Errors end the process with a message and exit status 1 (pass ``--python-exit-code 1`` to Blender,
which otherwise exits 0 after a Python error).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _addon():
    """The add-on package: relative when loaded as one, else the checkout's ``blender_addon``."""
    if __package__:
        from . import operators
    else:
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from blender_addon import operators
    return operators


def parse_frames(text: str | None) -> range | None:
    """``"A-B"`` → ``range(A, B + 1)``, ``"A"`` → ``range(A, A + 1)``, None → None (current frame)."""
    if text is None:
        return None
    start, sep, end = text.partition("-")
    try:
        first, last = int(start), int(end) if sep else int(start)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames must be A-B or A (integers), got {text!r}") from None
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
    return parser


def _export(bpy, operators, args) -> str:
    context = bpy.context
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
        records = operators.scene_io.records_from_scene(context, objects, args.frames)
        paths = [operators.cameras_json.write_cameras_json(args.out, records)]
        if args.npz:
            paths.append(operators.cameras_json.write_cameras_npz(Path(args.out).with_suffix(".npz"), records))
    return f"wrote {len(records)} camera matrices to {', '.join(map(str, paths))}"


def _import(bpy, operators, args) -> str:
    objects, residual, notes = operators.import_cameras(bpy.context, args.file, args.width, args.height, args.name)
    bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.save).resolve()))
    lines = [*notes, f"imported {len(objects)} camera(s), largest residual {residual:.3g} px; saved {args.save}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns 0, or raises SystemExit with the error message."""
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
        message = (_export if args.command == "export" else _import)(bpy, operators, args)
    except (ValueError, TypeError, OSError, RuntimeError) as exc:
        raise SystemExit(f"warpcam {args.command} failed: {exc}") from exc
    print(message)
    return 0


if __name__ == "__main__":
    sys.exit(main())
