"""``warpcam compare``: render a .blend camera with Cycles and check warpcam's camera model against it.

::

    warpcam compare scene.blend [--camera NAME] [--frame N] --out report/            # bpy module
    warpcam compare scene.blend --blender /usr/bin/blender [...] --out report/       # a Blender binary
    warpcam compare --from-render report/ [--out other/]                             # files already rendered

Blender only renders, in a child process (``python blender_addon/headless.py compare --render-only`` with
the bpy module, which keeps Blender's global state and log out of the caller; with ``--blender`` the binary
runs ``headless.py -- compare --render-only``: its Python needs nothing but NumPy), and the comparison runs
here. Exit status: 0 passed, 3 failed, 2 bad input or a failed render (the message carries Blender's own
error). Blender renders into a temporary directory beside ``--out``, which becomes ``--out`` (or whose files
replace those in it) only once the comparison has run: a failure creates nothing.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..io.atomic import discard_temporary, publish_directory, temporary_directory
from .run import compare_render_dir, summary_line


def headless_script() -> Path:
    """The add-on's ``headless.py``: in the wheel ``warpcam/blender_addon/``, in a checkout ``blender_addon/``.

    Found without importing the add-on (its modules import ``bpy``).
    """
    spec = importlib.util.find_spec("warpcam.blender_addon")
    if spec is not None and spec.submodule_search_locations:
        for folder in spec.submodule_search_locations:
            if (Path(folder) / "headless.py").is_file():
                return Path(folder) / "headless.py"
    return Path(__file__).resolve().parents[2] / "blender_addon" / "headless.py"


HEADLESS = headless_script()
EXIT_FAILED = 3
EXIT_ERROR = 2


class CompareError(Exception):
    """A ``warpcam compare`` failure with its message (exit status 2)."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warpcam compare", description="Render a .blend camera with Cycles and "
                                     "check warpcam's camera model against it, pixel by pixel.")
    parser.add_argument("blend", nargs="?", help="the .blend to render")
    parser.add_argument("--out", help="report directory (created, in an existing folder; default with "
                                      "--from-render: that directory)")
    parser.add_argument("--camera", default=None, help="camera object name (default: the scene camera)")
    parser.add_argument("--frame", type=_frame, default=None,
                        help="frame to render (default: the file's current frame)")
    parser.add_argument("--blender", default=None,
                        help="render with this Blender executable (default: the bpy module if installed, else "
                        "WARPCAM_BLENDER or blender on PATH)")
    parser.add_argument("--from-render", default=None, metavar="DIR",
                        help="compare an existing render-check directory (inputs.json + EXRs); renders nothing")
    parser.add_argument("--no-markers", action="store_true", help="skip the marker render")
    parser.add_argument("--device", default=None, help="cpu, cuda, cuda:N (default: CUDA when present, else CPU)")
    parser.add_argument("--timeout", type=_timeout_s, default=600.0,
                        help=f"seconds allowed for Blender (default 600, at most {MAX_TIMEOUT_S:g})")
    parser.add_argument("--marker-threshold", type=_positive_float, default=None,
                        help="blob threshold in Combined-pass units (default: a quarter of the brightest pixel; "
                        "lower it for markers of very different brightness, e.g. stars)")
    return parser


def _positive_float(text: str) -> float:
    """argparse type: a finite positive number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite positive number")
    return v


#: Longest --timeout (a week): beyond about 2.1e6 s Python's subprocess timeout overflows.
MAX_TIMEOUT_S = 604800.0


def _timeout_s(text: str) -> float:
    """argparse type: a positive number of seconds, at most :data:`MAX_TIMEOUT_S`."""
    v = _positive_float(text)
    if v > MAX_TIMEOUT_S:
        raise argparse.ArgumentTypeError(f"{text!r} s is more than a week ({MAX_TIMEOUT_S:g} s)")
    return v


def _frame(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer frame number") from None


def _headless_args(args, out: Path) -> list[str]:
    extra = ["--out", str(out.resolve())]
    if args.camera is not None:
        extra += ["--camera", args.camera]
    if args.frame is not None:
        extra += ["--frame", str(args.frame)]
    if args.no_markers:
        extra.append("--no-markers")
    return extra


def renderer(blender: str | None) -> str | None:
    """The Blender executable to render with, or None for the bpy module in a child process of this Python.

    ``--blender`` first; else the bpy module when it is installed here; else ``WARPCAM_BLENDER`` or ``blender``
    on PATH. Without any of them, exits with a message naming the three ways.
    """
    if blender is not None:
        return blender
    if importlib.util.find_spec("bpy") is not None:
        return None
    found = os.environ.get("WARPCAM_BLENDER") or shutil.which("blender")
    if found:
        return found
    raise CompareError("warpcam compare needs Blender to render: the bpy module (pip install 'warpcam[blender]'), "
                     "or a Blender executable (--blender BIN, WARPCAM_BLENDER, or `blender` on PATH)")


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess:
    try:
        # env: Python's view of the environment, not the C one a bpy module in this process may have changed
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False, env=dict(os.environ))
    except FileNotFoundError as exc:
        raise CompareError(f"warpcam compare failed: cannot run {cmd[0]!r}: {exc}") from exc
    except subprocess.TimeoutExpired as exc:
        raise CompareError(f"warpcam compare failed: Blender took longer than {timeout:g} s") from exc


def _tail(text: str, lines: int = 15) -> str:
    return "\n".join(text.strip().splitlines()[-lines:])


def main_compare(argv: list[str] | None = None) -> int:
    """Run ``warpcam compare``; returns 0 (passed), 3 (failed) or 2 (an error, its message on stderr)."""
    args = build_parser().parse_args(argv)
    try:
        report = _compare(args)
    except CompareError as exc:
        message = str(exc).removeprefix("warpcam compare failed: ").removeprefix("warpcam compare: ")
        print(f"warpcam compare: error: {message}", file=sys.stderr)
        return EXIT_ERROR
    print(f"{report['camera']} frame {report['frame']}: {summary_line(report)}")
    return 0 if report["passed"] else EXIT_FAILED


def _compare(args) -> dict:
    if args.from_render is not None:
        if args.blend is not None:
            raise CompareError("warpcam compare: give a .blend or --from-render DIR, not both")
        given = [o for o, v in (("--camera", args.camera), ("--frame", args.frame), ("--blender", args.blender),
                                ("--no-markers", args.no_markers or None)) if v is not None]
        if given:
            raise CompareError(f"warpcam compare: {', '.join(given)} choose what Blender renders; --from-render "
                               "compares a render already made (its camera and frame are in its inputs.json)")
        if args.out == "":
            raise CompareError("warpcam compare: --out is empty")
        out = args.out or args.from_render
        try:
            report = compare_render_dir(args.from_render, out, device=args.device,
                                        marker_threshold=args.marker_threshold)
        except (ValueError, OSError, ImportError, MemoryError) as exc:
            raise CompareError(f"warpcam compare failed: {exc}") from exc
    else:
        if args.blend is None or not args.out:
            raise CompareError("warpcam compare: needs a .blend and --out DIR (or --from-render DIR)")
        blend = Path(args.blend)
        if not blend.is_file():
            raise CompareError(f"warpcam compare failed: {blend} does not exist")
        if not HEADLESS.is_file():
            raise CompareError(f"warpcam compare needs the add-on's headless.py (shipped in the wheel as "
                               f"warpcam/blender_addon/headless.py), not found at {HEADLESS}")
        # Blender (the binary, or the bpy module in a child process) only renders; the comparison runs here
        blender = renderer(args.blender)
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise CompareError(f"warpcam compare: --out {out} is a file, not a directory")
        if not out.parent.is_dir():
            raise CompareError(f"warpcam compare: --out {out}: directory {out.parent} does not exist")
        work = temporary_directory(out)  # Blender renders here; it becomes (or fills) --out on success
        if blender is not None:
            cmd = [blender, "-b", str(blend.resolve()), "--python-exit-code", "1", "-P", str(HEADLESS), "--",
                   "compare", "--render-only", *_headless_args(args, work)]
        else:
            cmd = [sys.executable, str(HEADLESS), "compare", str(blend.resolve()), "--render-only",
                   *_headless_args(args, work)]
        try:
            run = _run(cmd, args.timeout)
            if run.returncode != 0:
                raise CompareError(f"warpcam compare failed: Blender exited with status {run.returncode}:\n"
                                   f"{_tail(run.stderr + run.stdout)}")
            try:
                report = compare_render_dir(work, device=args.device, marker_threshold=args.marker_threshold)
            except (ValueError, OSError, ImportError, MemoryError) as exc:
                raise CompareError(f"warpcam compare failed: {exc}") from exc
            publish_directory(work, out)
        finally:
            discard_temporary(work)
    return report


if __name__ == "__main__":
    sys.exit(main_compare())
