"""The extension's render check in a stock Blender: nothing in Blender's Python but what Blender ships.

A child process with the bpy module, where ``warp``, ``OpenImageIO`` and ``matplotlib`` cannot be imported
(a meta-path finder refuses them, as in a Blender whose Python lacks them) and the pip-installed warpcam is
hidden, installs the extension zip into a throw-away user directory, builds ``scenes/render_check.py``
(markers included) with a VERTICAL-fit camera with lens shift and pixel aspect, and runs the panel's operator
``warpcam.compare_render``. The report it writes (NumPy projection, NumPy EXR reader, NumPy PNGs) is checked
here against the full package on the same render directory: OpenImageIO reads the EXR, the Warp engine
projects, and the two reports agree.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from warpcam.compare import compare_render_dir

REPO = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.blender

STOCK_SCRIPT = REPO / "tools" / "stock_blender_check.py"


def test_panel_check_in_a_stock_blender(tmp_path):
    build = subprocess.run([sys.executable, str(REPO / "blender_addon" / "build_zip.py"), "--out",
                            str(tmp_path / "warpcam.zip")], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    script = STOCK_SCRIPT
    env = {**os.environ, "BLENDER_USER_RESOURCES": str(tmp_path / "user")}
    out = tmp_path / "report"
    run = subprocess.run([sys.executable, str(script), str(tmp_path / "warpcam.zip"),
                          str(REPO / "scenes" / "render_check.py"), str(out), str(tmp_path / "child.json")],
                         capture_output=True, text=True, env=env, check=False, cwd=tmp_path)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    child = json.loads((tmp_path / "child.json").read_text())
    assert child["result"] == ["FINISHED"]
    assert not [m for m in child["modules"] if m.split(".")[0] in ("warp", "OpenImageIO", "matplotlib", "warpcam")]
    stock = json.loads((out / "report.json").read_text())
    assert stock["dense"]["backend"] == "numpy" and stock["passed"]
    assert stock["dense"]["reprojection_px"]["max"] < 0.01
    assert stock["markers"]["n_matched"] == stock["markers"]["n_markers_in_view"] > 0
    # the same render directory through OpenImageIO + the Warp engine (float32 outputs) and matplotlib
    full = compare_render_dir(out, tmp_path / "full", backend="warp", reader="oiio")
    assert full["dense"]["backend"] == "warp"
    for key in ("mean", "p99", "max"):
        assert stock["dense"]["reprojection_px"][key] == pytest.approx(full["dense"]["reprojection_px"][key],
                                                                       abs=2e-4)
    assert stock["dense"]["coverage"] == full["dense"]["coverage"]
    np.testing.assert_allclose([m["detected_px"] for m in stock["markers"]["markers"]],
                               [m["detected_px"] for m in full["markers"]["markers"]], atol=1e-9)
    import OpenImageIO as oiio

    for name in ("error_heatmap.png", "markers.png"):
        img = oiio.ImageInput.open(str(out / name))
        assert img is not None, oiio.geterror()
        spec = img.spec()
        assert (spec.nchannels, spec.format.basetype) == (3, oiio.UINT8) and spec.width >= 160
        img.close()
