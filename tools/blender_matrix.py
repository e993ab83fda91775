"""``make blender-matrix``: the Blender tests against several bpy releases, each in its own cached venv.

For every bpy version in :data:`VERSIONS` (Python 3.11 for 4.2–5.0, Python 3.13 for 5.1 and later) this
creates ``.blender-matrix/bpy-<version>/`` once (``pip install -e ".[test,io,bench,catalogs]" bpy==<version>``
in one resolve), runs the Blender test files there, and runs ``tools/blender_probe.py`` for three numbers:
the export → import round trip, exported P against Blender's own ``world_to_camera_view`` and the Cycles
render comparison. The table goes to stdout (Markdown) and ``.blender-matrix/matrix.json``.

Usage::

    python tools/blender_matrix.py [--versions 4.2.23 5.3.1] [--no-tests]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CACHE = REPO / ".blender-matrix"
VERSIONS = ("4.2.23", "4.5.17", "5.0.1", "5.2.4", "5.3.1")
TEST_FILES = ("tests/test_blender_bpy.py", "tests/test_render_check.py", "tests/test_scenes.py",
              "tests/test_blender_conversion.py", "tests/test_stock_blender.py", "tests/test_blender_camera_formats.py",
              "tests/test_wheel.py")


def python_for(version: str) -> str:
    """The interpreter bpy ``version`` has wheels for (3.11 up to 5.0, 3.13 from 5.1), found on this machine."""
    major, minor = (int(x) for x in version.split(".")[:2])
    wanted = "3.13" if (major, minor) >= (5, 1) else "3.11"
    found = subprocess.run(["bash", str(REPO / "tools" / "find_python.sh"), wanted], capture_output=True, text=True,
                           check=False)
    if found.returncode != 0 or not found.stdout.strip():
        raise SystemExit(f"bpy {version} needs Python {wanted}, which this machine does not have")
    return found.stdout.strip()


def ensure_venv(version: str, extras: str = "test,io,bench,catalogs") -> Path:
    """Create (once) and return the venv for bpy ``version``; the checkout is installed editable into it."""
    venv = CACHE / f"bpy-{version}"
    python = venv / "bin" / "python"
    stamp = venv / ".installed"
    wanted = f"{version} {extras} {hashlib.sha256((REPO / 'pyproject.toml').read_bytes()).hexdigest()}\n"
    if not stamp.is_file() or stamp.read_text() != wanted:
        if not python.is_file():
            subprocess.run([python_for(version), "-m", "venv", str(venv)], check=True)
            subprocess.run([str(python), "-m", "pip", "install", "-q", "--upgrade", "pip"], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", "-e", f"{REPO}[{extras}]", f"bpy=={version}"],
                       check=True, cwd=REPO)
        stamp.write_text(wanted)
    return python


def ensure_stock_venv(version: str) -> Path:
    """A venv holding bpy ``version`` and its own dependencies only (no warpcam, Warp, OpenImageIO, matplotlib)."""
    venv = CACHE / f"stock-bpy-{version}"
    python = venv / "bin" / "python"
    if not (venv / ".installed").is_file():
        subprocess.run([python_for(version), "-m", "venv", "--clear", str(venv)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", f"bpy=={version}"], check=True)
        (venv / ".installed").write_text(version + "\n")
    return python


def run_stock(python: Path, version: str) -> dict:
    """tools/stock_blender_check.py in the bare venv: the extension zip, the panel's operator, the report."""
    work = Path(tempfile.mkdtemp(prefix=f"warpcam-stock-{version}-"))
    zip_path = work / "warpcam.zip"
    subprocess.run([sys.executable, str(REPO / "blender_addon" / "build_zip.py"), "--out", str(zip_path)],
                   check=True, capture_output=True)
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(work / "user")}
    run = subprocess.run([str(python), str(REPO / "tools" / "stock_blender_check.py"), str(zip_path),
                          str(REPO / "scenes" / "render_check.py"), str(work / "report"), str(work / "out.json")],
                         capture_output=True, text=True, env=env, cwd=work, check=False)
    if run.returncode != 0:
        return {"error": (run.stderr or run.stdout)[-500:]}
    installed = subprocess.run([str(python), "-m", "pip", "list", "--format=freeze"], capture_output=True,
                               text=True, check=False).stdout.split()
    return {**json.loads((work / "out.json").read_text()), "packages": installed}


def run_tests(python: Path, version: str) -> dict:
    junit = CACHE / f"bpy-{version}" / "junit.xml"
    files = [f for f in TEST_FILES if (REPO / f).is_file()]
    start = time.perf_counter()
    # without the interpreter folders `pyenv exec` puts first on PATH: a Blender binary built against the system
    # Python (Debian's) takes its prefix from the first python3.X there, and would miss the system's NumPy
    path = os.pathsep.join(p for p in os.environ.get("PATH", "").split(os.pathsep) if "/.pyenv/versions/" not in p)
    run = subprocess.run([str(python), "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={junit}", *files],
                         capture_output=True, text=True, cwd=REPO, check=False, env={**os.environ, "PATH": path})
    tail = run.stdout.strip().splitlines()[-1] if run.stdout.strip() else run.stderr[-300:]
    return {"exit": run.returncode, "summary": tail, "seconds": round(time.perf_counter() - start, 1)}


def run_probe(python: Path) -> dict:
    run = subprocess.run([str(python), str(REPO / "tools" / "blender_probe.py")], capture_output=True, text=True,
                         cwd=REPO, check=False)
    if run.returncode != 0:
        return {"error": (run.stderr or run.stdout)[-500:]}
    return json.loads(run.stdout.strip().splitlines()[-1])


def table(rows: list[dict]) -> str:
    lines = ["| bpy | Python | NumPy | export → import round trip (max \\|ΔP\\| rel) | exported P vs "
             "`world_to_camera_view` (96 cases, max px) | Cycles render check (max px) | Blender tests |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        p = r.get("probe", {})
        if "error" in p:
            cells = ["error"] * 3
        else:
            cells = [f"{p['round_trip_rel']:.1e}", f"{p['world_to_camera_view_px']:.1e}", f"{p['render_px']:.1e}"]
        tests = r.get("tests", {}).get("summary", "not run")
        lines.append(f"| {r['bpy']} | {p.get('python', '?')} | {p.get('numpy', '?')} | " + " | ".join(cells)
                     + f" | {tests} |")
    stock = [r for r in rows if "stock" in r]
    if stock:
        lines += ["", "| bpy (venv with bpy only) | panel's check | backend | max reprojection (px) | files written |",
                  "| --- | --- | --- | --- | --- |"]
        for r in stock:
            s = r["stock"]
            if "error" in s:
                lines.append(f"| {r['bpy']} | error: {s['error'][-120:]!r} | | | |")
            else:
                verdict, files = "PASS" if s["passed"] else "FAIL", ", ".join(s["files"])
                lines.append(f"| {r['bpy']} | {verdict} | {s['backend']} | {s['max_px']:.1e} | {files} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--versions", nargs="+", default=list(VERSIONS), help="bpy versions (default: %(default)s)")
    parser.add_argument("--no-tests", action="store_true", help="only the probe numbers, not the test files")
    parser.add_argument("--install-only", action="store_true", help="create the venvs and stop")
    parser.add_argument("--stock", nargs="*", default=["4.2.23", "5.3.1"], metavar="VERSION",
                        help="also run the panel's check in venvs holding only bpy (default: %(default)s)")
    args = parser.parse_args(argv)
    CACHE.mkdir(exist_ok=True)
    rows = []
    for version in args.versions:
        python = ensure_venv(version)
        stock = ensure_stock_venv(version) if version in args.stock else None
        if args.install_only:
            continue
        row = {"bpy": version, "probe": run_probe(python)}
        if stock is not None:
            row["stock"] = run_stock(stock, version)
        if not args.no_tests:
            row["tests"] = run_tests(python, version)
        rows.append(row)
        print(f"bpy {version}: {json.dumps(row)}", file=sys.stderr, flush=True)
    if rows:
        (CACHE / "matrix.json").write_text(json.dumps(rows, indent=2) + "\n")
        print(table(rows))
    failed = [r["bpy"] for r in rows if "error" in r["probe"] or r.get("tests", {}).get("exit", 0) != 0
              or "error" in r.get("stock", {}) or r.get("stock", {}).get("passed") is False]
    return 1 if failed else 0


if __name__ == "__main__":
    os.environ.pop("PYTHONPATH", None)
    sys.exit(main())
