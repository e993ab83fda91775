"""Build the installable extension zip: the add-on files plus the bpy-free ``warpcam`` core vendored.

Usage::

    python blender_addon/build_zip.py [--out dist/warpcam-<version>.zip] [--legacy]

The zip holds ``blender_manifest.toml`` and the add-on modules at its root and ``vendor/warpcam/``
(``__init__.py``, ``geometry/``, ``io/``, ``data/``, ``compare/``: NumPy only at import, which Blender bundles)
in the zip only. The Warp engine is not vendored: the render check's comparison needs a full warpcam
install in Blender's Python (its render stage does not). ``--legacy`` puts everything under a top-level
``warpcam/`` folder, the layout Blender 3.4–4.1's "Install add-on from file" expects.
"""

from __future__ import annotations

import argparse
import sys
import tomllib
import zipfile
from pathlib import Path

ADDON = Path(__file__).resolve().parent
REPO = ADDON.parent
ADDON_FILES = ("blender_manifest.toml", "__init__.py", "_deps.py", "operators.py", "panel.py", "scene_io.py",
               "headless.py", "render_check.py")
VENDORED = ("__init__.py", "geometry", "io", "data", "compare")


def _vendored_files(package: Path):
    for entry in VENDORED:
        path = package / entry
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            if "__pycache__" not in file.parts:
                yield file, Path("vendor") / "warpcam" / file.relative_to(package)


def build_zip(out: Path | None = None, legacy: bool = False) -> Path:
    """Write the extension zip (or, with ``legacy``, the legacy add-on zip) atomically; return its path."""
    version = tomllib.loads((ADDON / "blender_manifest.toml").read_text(encoding="utf-8"))["version"]
    suffix = "-legacy" if legacy else ""
    out = Path(out) if out is not None else REPO / "dist" / f"warpcam-{version}{suffix}.zip"
    root = "warpcam/" if legacy else ""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        for name in ADDON_FILES:
            z.write(ADDON / name, root + name)
        z.writestr(root + "vendor/__init__.py", '"""Packages vendored into the extension (see build_zip.py)."""\n')
        for src, arc in _vendored_files(REPO / "warpcam"):
            z.write(src, root + arc.as_posix())
    tmp.replace(out)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="zip to write (default dist/warpcam-<version>.zip)")
    parser.add_argument("--legacy", action="store_true", help="legacy add-on layout (Blender 3.4–4.1)")
    args = parser.parse_args(argv)
    print(build_zip(args.out, args.legacy))
    return 0


if __name__ == "__main__":
    sys.exit(main())
