"""A wheel is complete: ``pip install`` of the built wheel into a fresh venv gives a working ``warpcam compare``.

The wheel is built from this checkout and installed without dependencies into a new venv whose other
packages (NumPy, Warp, bpy) come from this test's environment through a ``.pth`` path entry — so the checkout
itself is not importable there (``warpcam`` must come from the wheel), and nothing is downloaded.
"""

import json
import site
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from blender_exe import blender, blender_env

REPO = Path(__file__).resolve().parents[1]


def _run(cmd, **kw):
    run = subprocess.run(cmd, capture_output=True, text=True, check=False, **kw)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-2000:]
    return run


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp / "dist"),
          str(REPO)], cwd=tmp)
    (wheel,) = (tmp / "dist").glob("warpcam-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    purelib = Path(_run([str(python), "-c", code]).stdout.strip())
    with zipfile.ZipFile(wheel) as z:                       # install = unpack (a pure-Python wheel)
        z.extractall(purelib)
        names = z.namelist()
    ours = [p for p in {*site.getsitepackages(), sysconfig.get_paths()["purelib"]} if Path(p).is_dir()]
    (purelib / "deps-from-test-env.pth").write_text("\n".join(ours) + "\n")
    entry = venv / "bin" / "warpcam"
    entry.write_text(f"#!{python}\nimport sys\nfrom warpcam.cli import main\nsys.exit(main())\n")
    entry.chmod(0o755)
    return {"python": python, "warpcam": entry, "purelib": purelib, "names": names, "tmp": tmp}


def test_wheel_holds_the_package_and_the_addon_scripts(wheel_venv):
    names = set(wheel_venv["names"])
    assert {"warpcam/__init__.py", "warpcam/py.typed", "warpcam/blender_addon/headless.py",
            "warpcam/blender_addon/render_check.py", "warpcam/blender_addon/blender_manifest.toml"} <= names
    assert not [n for n in names if n.split("/")[0] in ("blender_addon", "tests", "scenes", "benchmarks")]
    where = _run([str(wheel_venv["python"]), "-c", "import warpcam; print(warpcam.__file__)"],
                 cwd=wheel_venv["tmp"]).stdout.strip()
    assert Path(where).is_relative_to(wheel_venv["purelib"])          # the wheel's, not the checkout's


def _scene(tmp, python):
    blend = tmp / "scene.blend"
    if not blend.is_file():
        _run([str(python), str(REPO / "scenes" / "render_check.py"), "--out", str(blend)])
    return blend


@pytest.mark.blender
def test_wheel_compare_with_the_bpy_module(wheel_venv):
    blend = _scene(wheel_venv["tmp"], sys.executable)
    out = wheel_venv["tmp"] / "r-bpy"
    run = _run([str(wheel_venv["warpcam"]), "compare", str(blend), "--out", str(out)], cwd=wheel_venv["tmp"])
    assert "PASS" in run.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["passed"] and report["dense"]["reprojection_px"]["max"] < 0.01
    assert report["markers"]["n_matched"] == report["markers"]["n_markers_in_view"] == 5


@pytest.mark.blender_binary
def test_wheel_compare_with_a_blender_binary(wheel_venv, tmp_path):
    """No bpy in the venv: ``warpcam compare`` finds the binary itself and runs the wheel's headless.py there."""
    blend = tmp_path / "scene34.blend"
    _run([blender(), "-b", "--python-exit-code", "1", "-P", str(REPO / "scenes" / "render_check.py"), "--", "--out",
          str(blend)], env=blender_env())
    env = blender_env({"WARPCAM_BLENDER": blender()})
    code = ("import importlib.util, sys\n"                 # this venv sees the test env's bpy: hide it
            "real = importlib.util.find_spec\n"
            "importlib.util.find_spec = lambda n, *a: None if n == 'bpy' else real(n, *a)\n"
            "from warpcam.cli import main\nsys.exit(main())\n")
    out = tmp_path / "r"
    run = _run([str(wheel_venv["python"]), "-c", code, "compare", str(blend), "--out", str(out)], env=env,
               cwd=tmp_path)
    assert "PASS" in run.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["blender_version"].startswith(_run([blender(), "--version"], env=env).stdout.split()[1])
    assert report["passed"] and report["dense"]["reprojection_px"]["max"] < 0.01
