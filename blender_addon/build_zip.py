"""Build the installable extension zip: the add-on files plus the bpy-free ``warpcam`` core vendored.

Usage (any Python ≥ 3.8, standard library only: no venv needed)::

    python blender_addon/build_zip.py [--out dist/warpcam-<version>.zip] [--legacy]

The zip holds ``blender_manifest.toml`` and the add-on modules at its root and ``vendor/warpcam/``
(``__init__.py``, ``geometry/``, ``io/``, ``data/``, ``compare/``: NumPy only, which Blender bundles) in the
zip only. The Warp engine is not vendored: the render check projects with the float64 geometry core and reads
the EXR with NumPy in a stock Blender, and uses Warp and OpenImageIO where Blender's Python has a full warpcam.
``--legacy`` puts everything under a top-level ``warpcam_blender/`` folder, the layout Blender 3.4–4.1's
"Install add-on from file" expects; the module name is not ``warpcam``, so it cannot shadow a pip-installed
warpcam in the same Python.
"""

from __future__ import annotations

import argparse
import re
import sys
import zipfile
from pathlib import Path

ADDON = Path(__file__).resolve().parent
#: The ``warpcam`` package beside this folder: the checkout's, or the installed wheel's (this folder is then
#: ``warpcam/blender_addon/`` inside it).
PACKAGE = ADDON.parent if ADDON.parent.name == "warpcam" and (ADDON.parent / "geometry").is_dir() else \
    ADDON.parent / "warpcam"
VENDORED = ("__init__.py", "resources.py", "geometry", "io", "data", "compare")
#: Top-level folder (and so Python module name) of the legacy add-on.
LEGACY_MODULE = "warpcam_blender"


def addon_files() -> list[str]:
    """The manifest and every add-on module (this build script excepted)."""
    return ["blender_manifest.toml", *sorted(p.name for p in ADDON.glob("*.py") if p.name != "build_zip.py")]


def manifest_version() -> str:
    """``version`` of ``blender_manifest.toml`` (read with a regular expression: no tomllib before 3.11)."""
    text = (ADDON / "blender_manifest.toml").read_text(encoding="utf-8")
    match = re.search(r'^version\s*=\s*"([^"]+)"', text, flags=re.MULTILINE)
    if match is None:
        raise SystemExit(f"{ADDON / 'blender_manifest.toml'} has no version = \"...\" line")
    return match.group(1)


def _vendored_files(package: Path):
    for entry in VENDORED:
        path = package / entry
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            if "__pycache__" not in file.parts:
                yield file, Path("vendor") / "warpcam" / file.relative_to(package)


def build_zip(out: Path | None = None, legacy: bool = False) -> Path:
    """Write the extension zip (or, with ``legacy``, the legacy add-on zip) atomically; return its path."""
    version = manifest_version()
    suffix = "-legacy" if legacy else ""
    out = Path(out) if out is not None else Path.cwd() / "dist" / f"warpcam-{version}{suffix}.zip"
    root = LEGACY_MODULE + "/" if legacy else ""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name in addon_files():
            z.write(ADDON / name, root + name)
        z.writestr(root + "vendor/__init__.py", '"""Packages vendored into the extension (see build_zip.py)."""\n')
        for src, arc in _vendored_files(PACKAGE):
            z.write(src, root + arc.as_posix())
    tmp.replace(out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None,
                        help="zip to write (default ./dist/warpcam-<version>[-legacy].zip)")
    parser.add_argument("--legacy", action="store_true", help="legacy add-on layout (Blender 3.4–4.1)")
    args = parser.parse_args(argv)
    print(build_zip(args.out, args.legacy))
    return 0


if __name__ == "__main__":
    sys.exit(main())
