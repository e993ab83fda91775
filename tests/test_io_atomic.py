"""warpcam.io.atomic: output checks before the work, all-or-nothing sets, rollback, no temporary files left."""

from __future__ import annotations

import os

import pytest

from warpcam.io.atomic import (
    AtomicFileSet,
    atomic_write,
    check_outputs,
    discard_temporary,
    publish_directory,
    temporary_directory,
)


def everything(d) -> list[str]:
    return sorted(os.path.relpath(os.path.join(r, n), d) for r, ds, fs in os.walk(d) for n in ds + fs)


def test_check_outputs_refuses_clashes(tmp_path):
    (tmp_path / "in.csv").write_text("x")
    (tmp_path / "sub").mkdir()
    os.link(tmp_path / "in.csv", tmp_path / "hard.csv")
    (tmp_path / "soft.csv").symlink_to(tmp_path / "in.csv")
    with pytest.raises(ValueError, match="named twice"):
        check_outputs([tmp_path / "a.png", tmp_path / "sub" / ".." / "a.png"])
    for clash in ("in.csv", "hard.csv", "soft.csv"):
        with pytest.raises(ValueError, match="is an input of this command"):
            check_outputs([tmp_path / clash], inputs=[tmp_path / "in.csv"])
    with pytest.raises(IsADirectoryError):
        check_outputs([tmp_path / "sub"])
    with pytest.raises(FileNotFoundError, match="does not exist"):
        check_outputs([tmp_path / "none" / "a.png"])
    with pytest.raises(NotADirectoryError):
        check_outputs([tmp_path / "in.csv" / "a.png"], make_parents=True)
    assert check_outputs([tmp_path / "new" / "deep" / "a.png"], make_parents=True) == [tmp_path / "new" / "deep" /
                                                                                        "a.png"]
    assert everything(tmp_path) == ["hard.csv", "in.csv", "soft.csv", "sub"]


def test_set_is_all_or_nothing(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    b.write_text("old b")
    files = AtomicFileSet([a, b])
    with pytest.raises(RuntimeError, match="outputs not written"), files:
        files.path(a).write_text("new a")  # b never written
    assert (a.read_text(), b.read_text()) == ("old a", "old b") and everything(tmp_path) == ["a.txt", "b.txt"]
    with pytest.raises(ZeroDivisionError), files:
        files.path(a).write_text("new a")
        files.path(b).write_text("new b")
        _ = 1 / 0
    assert (a.read_text(), b.read_text()) == ("old a", "old b") and everything(tmp_path) == ["a.txt", "b.txt"]
    with files:
        files.path(a).write_text("new a")
        files.path(b).write_text("new b")
    assert (a.read_text(), b.read_text()) == ("new a", "new b") and everything(tmp_path) == ["a.txt", "b.txt"]
    assert oct(a.stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_failed_rename_rolls_back(tmp_path):
    """The second rename fails (its target became a directory after the checks): the first is undone."""
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    files = AtomicFileSet([a, b])
    with pytest.raises(OSError), files:
        files.path(a).write_text("new a")
        files.path(b).write_text("new b")
        b.mkdir()
        (b / "keep").write_text("x")
    assert a.read_text() == "old a" and everything(tmp_path) == ["a.txt", "b.txt", "b.txt/keep"]


def test_directories_made_only_on_commit(tmp_path):
    out = tmp_path / "new" / "deeper"
    files = AtomicFileSet([out / "a.png", out / "b.exr"], make_parents=True)
    with pytest.raises(KeyError), files:
        files.path(out / "a.png").write_bytes(b"a")
        raise KeyError("boom")
    assert everything(tmp_path) == []
    with files:
        files.path(out / "a.png").write_bytes(b"a")
        files.path(out / "b.exr").write_bytes(b"b")
    assert everything(tmp_path) == ["new", "new/deeper", "new/deeper/a.png", "new/deeper/b.exr"]


def test_path_outside_the_set_or_block(tmp_path):
    files = AtomicFileSet([tmp_path / "a.txt"])
    with pytest.raises(RuntimeError, match="inside its with block"):
        files.path(tmp_path / "a.txt")
    with pytest.raises(ValueError, match="not one of this set's outputs"), files:
        files.path(tmp_path / "b.txt")
    assert everything(tmp_path) == []


def test_atomic_write_failure_keeps_the_old_file(tmp_path):
    p = tmp_path / "f.bin"
    p.write_bytes(b"old")

    def bad(f):
        f.write(b"partial")
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, bad)
    assert p.read_bytes() == b"old" and everything(tmp_path) == ["f.bin"]


def test_publish_directory(tmp_path):
    out = tmp_path / "report"
    work = temporary_directory(out)
    (work / "r.json").write_text("new")
    publish_directory(work, out)
    discard_temporary(work)
    assert everything(tmp_path) == ["report", "report/r.json"]
    (out / "old.txt").write_text("kept")
    work = temporary_directory(out)
    (work / "r.json").write_text("newer")
    publish_directory(work, out)
    assert (out / "r.json").read_text() == "newer" and everything(tmp_path) == ["report", "report/old.txt",
                                                                                "report/r.json"]
