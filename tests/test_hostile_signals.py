"""SIGINT, SIGTERM and SIGHUP sent mid-write: the old set of files or the new set, and no temporary file.

The mechanism (``warpcam.io.atomic``) is driven by a child that stops at a chosen phase of a two-file
transaction and tells the test when to signal; the commands (``stars``, ``terrain``, ``project``) are signalled
the moment their first temporary file appears.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import warpcam.io.atomic as atomic_module

SIGNALS = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]

CHILD = r"""
import importlib.util, os, sys, time
from pathlib import Path

spec = importlib.util.spec_from_file_location("atomic", sys.argv[1])
atomic = importlib.util.module_from_spec(spec)
spec.loader.exec_module(atomic)  # the module alone (stdlib only): a fast child
d, phase = Path(sys.argv[2]), sys.argv[3]


def ready():
    print("ready", flush=True)
    time.sleep(20)


if phase == "single":
    def slow(f):
        f.write(b"new-a" * 1000)
        f.flush()
        ready()
    atomic.atomic_write(d / "a.bin", slow)
    sys.exit(0)
if phase == "rename":  # the signal arrives between the two renames that commit the set
    real = os.replace
    calls = []

    def replace(src, dst):
        real(src, dst)
        calls.append(dst)
        if len(calls) == 1:
            print("ready", flush=True)
            time.sleep(1.0)
    atomic.os.replace = replace
files = atomic.AtomicFileSet([d / "a.bin", d / "b.bin"])
with files:
    with open(files.path(d / "a.bin"), "wb") as f:
        f.write(b"new-a" * 1000)
        if phase == "a":
            f.flush()
            ready()
    with open(files.path(d / "b.bin"), "wb") as f:
        f.write(b"new-b" * 1000)
        if phase == "b":
            f.flush()
            ready()
    if phase == "commit":
        ready()
print("done", flush=True)
"""


def _default_signals():
    for sig in SIGNALS:  # a child of a background job would otherwise inherit SIGINT ignored
        signal.signal(sig, signal.SIG_DFL)


def hidden(d: Path) -> list[str]:
    return sorted(n for n in os.listdir(d) if n.startswith("."))


@pytest.mark.parametrize("sig", SIGNALS, ids=lambda s: s.name)
@pytest.mark.parametrize(("phase", "expect"), [("a", "old"), ("b", "old"), ("commit", "old"), ("rename", "new"),
                                               ("single", "old")])
def test_transaction_signalled_mid_write(tmp_path, sig, phase, expect):
    (tmp_path / "a.bin").write_bytes(b"old-a")
    (tmp_path / "b.bin").write_bytes(b"old-b")
    script = tmp_path.parent / f"child_{tmp_path.name}.py"
    script.write_text(CHILD)
    child = subprocess.Popen([sys.executable, str(script), atomic_module.__file__, str(tmp_path), phase],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_signals)
    assert child.stdout.readline().strip() == "ready"
    child.send_signal(sig)
    _, err = child.communicate(timeout=30)
    assert child.returncode != 0, err  # interrupted: KeyboardInterrupt / Interrupted
    assert "Interrupted" in err or "KeyboardInterrupt" in err or child.returncode == -sig
    a, b = (tmp_path / "a.bin").read_bytes(), (tmp_path / "b.bin").read_bytes()
    if expect == "old":
        assert (a, b) == (b"old-a", b"old-b")
    else:
        assert (a, b) == (b"new-a" * 1000, b"new-b" * 1000)
    assert hidden(tmp_path) == []


def _signal_at_first_temporary(cmd, d: Path, sig, timeout=120.0):
    """Run ``cmd``, send ``sig`` as soon as a hidden temporary file appears in ``d``; (returncode, stderr, hit)."""
    child = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                             preexec_fn=_default_signals)
    t0, hit = time.monotonic(), False
    while child.poll() is None and time.monotonic() - t0 < timeout:
        if any(n.startswith(".") for n in os.listdir(d)):
            child.send_signal(sig)
            hit = True
            break
        time.sleep(0.0005)
    _, err = child.communicate(timeout=timeout)
    return child.returncode, err, hit


def _old_set(d: Path, names):
    for n in names:
        (d / n).write_bytes(b"old " + n.encode())
    return {n: b"old " + n.encode() for n in names}


def _assert_old_or_new(d: Path, old: dict, code: int, err: str, sig):
    now = {n: (d / n).read_bytes() for n in old}
    assert hidden(d) == [], hidden(d)
    if code == 0:
        assert all(now[n] != old[n] for n in old)  # finished before the signal: the new set
    else:
        assert code == 128 + sig, err
        assert "interrupted by " + signal.Signals(sig).name in err and "Traceback" not in err
        assert now == old or all(now[n] != old[n] for n in old), "a mixed set"


def test_stars_signalled_mid_write(tmp_path):
    names = ["s.exr", "t.csv"]
    old = _old_set(tmp_path, names)
    cmd = [sys.executable, "-m", "warpcam", "stars", "--catalog", "synthetic", "--synthetic-n", "200000",
           "--width", "2048", "--height", "2048", "--out", str(tmp_path / "s.exr"), "--truth", str(tmp_path / "t.csv"),
           "--device", "cpu"]
    code, err, hit = _signal_at_first_temporary(cmd, tmp_path, signal.SIGTERM)
    assert hit, err
    _assert_old_or_new(tmp_path, old, code, err, signal.SIGTERM)


def test_terrain_signalled_mid_write(tmp_path):
    names = ["moon.png", "moon_depth.exr"]
    old = _old_set(tmp_path, names)
    cmd = [sys.executable, "-m", "warpcam", "terrain", "--size", "128", "--width", "2048", "--height", "1536",
           "--out", str(tmp_path), "--device", "cpu"]
    code, err, hit = _signal_at_first_temporary(cmd, tmp_path, signal.SIGHUP)
    assert hit, err
    _assert_old_or_new(tmp_path, old, code, err, signal.SIGHUP)


def test_project_signalled_mid_write(tmp_path):
    import warpcam as wc
    from warpcam.io.cameras_json import CameraRecord, write_cameras_json

    src = tmp_path / "in"
    src.mkdir()
    np.save(src / "p.npy", np.random.default_rng(0).normal(size=(300_000, 3)))
    cam = wc.Camera.look_at([0, -6, 1], [0, 0, 0], [0, 0, 1], wc.K_from_fov(60, 640, 480), 640, 480, name="a")
    write_cameras_json(src / "c.json", [CameraRecord(cam)])
    out = tmp_path / "out"
    out.mkdir()
    old = _old_set(out, ["v.csv"])
    cmd = [sys.executable, "-m", "warpcam", "project", str(src / "p.npy"), str(src / "c.json"), "--out",
           str(out / "v.csv"), "--device", "cpu"]
    code, err, hit = _signal_at_first_temporary(cmd, out, signal.SIGINT)
    assert hit, err
    _assert_old_or_new(out, old, code, err, signal.SIGINT)


def test_no_warp_cuda_warning_on_cpu_runs(tmp_path):
    r = subprocess.run([sys.executable, "-m", "warpcam", "stars", "--catalog", "synthetic", "--synthetic-n", "100",
                        "--width", "32", "--height", "32", "--out", str(tmp_path / "s.png")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "Warp CUDA warning" not in r.stderr and r.stderr == ""
    r = subprocess.run([sys.executable, "-m", "warpcam", "compare", "--from-render", str(tmp_path)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.splitlines() == [f"warpcam compare: error: {tmp_path / 'inputs.json'} does not exist: not a "
                                     "render-check directory"]
