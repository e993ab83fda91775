"""The command line through subprocess: exit codes and outputs."""

import json
import subprocess
import sys

import numpy as np


def run(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "warpcam", *args], capture_output=True, text=True,
                          input=stdin, timeout=120)


def test_demo_prints_wilibus_and_focal_example():
    r = run("demo")
    assert r.returncode == 0, r.stderr
    assert "[ 1.033333 -1.416667  0.433333]" in r.stdout  # corrected centre 31/30, −17/12, 13/30
    assert "OUTSIDE the sensor" in r.stdout and r.stdout.count("inside") == 5


def test_decompose_json_from_stdin():
    P = np.array([[3, 2, 4, -2], [3, 4, -1, 3], [-1 / 3, 2 / 3, 2 / 3, 1]]) * -4
    r = run("decompose", "-", "--json", stdin=json.dumps({"P": P.tolist()}))
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    np.testing.assert_allclose(d["K"], [[4, 2, 3], [0, 5, 1], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(d["C"], [31 / 30, -17 / 12, 13 / 30], atol=1e-12)
    np.testing.assert_allclose(d["euler_xyz_extrinsic_deg"], [45, np.degrees(np.arcsin(1 / 3)), 45], atol=1e-9)


def test_decompose_bad_input_exits_2_with_message():
    r = run("decompose", "1 2 3")
    assert r.returncode == 2
    assert "shape (3, 4)" in r.stderr and r.stdout == ""
    r = run("decompose", "0 0 0 0 0 0 0 0 0 0 0 0")
    assert r.returncode == 2 and "rank 3" in r.stderr


def test_help_for_every_command():
    for cmd in ([], ["demo"], ["decompose"]):
        r = run(*cmd, "--help")
        assert r.returncode == 0 and "usage: warpcam" in r.stdout
