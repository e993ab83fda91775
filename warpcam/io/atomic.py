"""Atomic file writes: readers see the old file or the whole new one, never a half-written file.

- :func:`atomic_path` / :func:`atomic_write`: one file, through a temporary file beside it and ``os.replace``.
- :class:`AtomicFileSet`: several files as one transaction. Outputs are checked before the work starts (a
  path that is also an input or another output is refused), every file is written to a temporary file, and
  the targets are replaced only once all exist; if one replacement fails the others are rolled back.
- Signals: while a write is in progress SIGTERM and SIGHUP raise :class:`Interrupted` (SIGINT raises
  ``KeyboardInterrupt`` as usual) instead of killing the process, temporary files are removed as the signal
  arrives, and the renames that commit a set run with these signals blocked. So an interrupted command
  leaves the old set or the new set, and no temporary file. (SIGKILL cannot be caught: it may leave a
  hidden ``.name.*`` temporary file, never a partial target.)
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import threading
from collections.abc import Iterable, Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any

#: The signals that interrupt a write cleanly.
SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))

_live: set[Path] = set()  # temporary files and directories that exist right now
_lock = threading.RLock()
_received: list[int] = []  # signals taken by the handler since the outermost signals_interrupt() began
_held: dict[str, Any] = {"depth": 0, "pending": None}  # inside _signals_blocked(): the handler only records the signal


class Interrupted(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived during a write (``signum`` says which); temporary files are already gone."""

    def __init__(self, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.signum = signum


def _remove(path: Path) -> None:
    try:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    except OSError:
        pass


def remove_temporaries() -> None:
    """Remove every temporary file or directory of a write in progress (the signal handler calls this)."""
    with _lock:
        for p in list(_live):
            _remove(p)
        _live.clear()


def received_signal() -> int | None:
    """The signal the handler took inside the current :func:`signals_interrupt` block, if any.

    Code that catches exceptions broadly (an extension module's import wrapping what it hit in an
    ImportError, say) may turn the :class:`Interrupted` into another error; callers check this to report the
    interruption as what it was.
    """
    return _received[-1] if _received else None


def _handler(signum, frame):
    _received.append(signum)
    if _held["depth"]:  # a critical section (create + register, rename + forget): act when it ends
        _held["pending"] = signum
        return
    _act_on(signum)


def _act_on(signum: int):
    remove_temporaries()
    if signum == getattr(signal, "SIGINT", None):
        raise KeyboardInterrupt
    raise Interrupted(signum)


@contextmanager
def signals_interrupt() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise (``KeyboardInterrupt`` / :class:`Interrupted`) inside the block.

    Only signals still at their default disposition are taken over (a handler the program installed is left
    alone), only in the main thread, and the previous handlers come back on exit. Nested use is fine.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    outermost = all(signal.getsignal(sig) is not _handler for sig in SIGNALS)
    if outermost:
        _received.clear()
    previous = {}
    for sig in SIGNALS:
        old = signal.getsignal(sig)
        if old in (signal.SIG_DFL, signal.default_int_handler):
            previous[sig] = old
            signal.signal(sig, _handler)
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@contextmanager
def _signals_blocked() -> Iterator[None]:
    """Hold SIGINT/SIGTERM/SIGHUP until the block ends, then act on them.

    The process may have other threads (Warp's CPU pool, OpenImageIO's) that the OS hands a signal to; its
    Python handler still runs in the main thread at the next bytecode, inside the block. So the handler only
    records a signal while a block is open, and the outermost block acts on it as it closes. (The thread's
    own mask is set too, where the OS allows it, so the signal also waits at the OS level.)
    """
    old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS) if hasattr(signal, "pthread_sigmask") else None
    _held["depth"] += 1
    try:
        yield
    finally:
        _held["depth"] -= 1
        pending = None
        if _held["depth"] == 0:
            pending, _held["pending"] = _held["pending"], None
        if old is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a signal the OS held is handled from here on
        if pending is not None:
            _act_on(pending)


def _register(path: Path) -> None:
    with _lock:
        _live.add(path)


def _forget(path: Path) -> None:
    with _lock:
        _live.discard(path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _mkstemp(directory: Path, stem: str, suffix: str) -> Path:
    """A registered, empty temporary file ``directory/.stem.XXXX suffix`` (created with signals held)."""
    with _signals_blocked():
        fd, name = tempfile.mkstemp(dir=directory, prefix=f".{stem}.", suffix=suffix)
        os.close(fd)
        tmp = Path(name)
        _register(tmp)
    return tmp


def temporary_directory(beside) -> Path:
    """A registered temporary directory beside ``beside`` (removed by a signal or :func:`discard_temporary`)."""
    beside = Path(beside)
    with _signals_blocked():
        tmp = Path(tempfile.mkdtemp(dir=beside.parent, prefix=f".{beside.name}."))
        _register(tmp)
    return tmp


def discard_temporary(path) -> None:
    """Remove a temporary file or directory made here and forget it."""
    path = Path(path)
    with _signals_blocked():
        _remove(path)
        _forget(path)


def publish_directory(tmp_dir, out_dir) -> Path:
    """Move the files of a temporary directory (:func:`temporary_directory`) to ``out_dir``, signals held.

    A missing ``out_dir`` is the temporary directory renamed (one atomic step); into an existing one each file
    is ``os.replace``-d, so it holds the old or the new version of each, never a partial file.
    """
    tmp_dir, out_dir = Path(tmp_dir), Path(out_dir)
    with _signals_blocked():
        if not out_dir.exists():
            os.chmod(tmp_dir, 0o777 & ~_umask())
            os.replace(tmp_dir, out_dir)
        else:
            umask = _umask()
            for f in sorted(tmp_dir.iterdir()):
                if f.is_file():
                    os.chmod(f, 0o666 & ~umask)
                    os.replace(f, out_dir / f.name)
            shutil.rmtree(tmp_dir, ignore_errors=True)
        _forget(tmp_dir)
    return out_dir


def _check_parent(path: Path, make_parents: bool) -> Path:
    """The nearest existing directory above ``path`` (its parent unless ``make_parents``); OSError if none."""
    parent = path.parent
    if not make_parents:
        if parent.exists() and not parent.is_dir():
            raise NotADirectoryError(f"{path}: {parent} is not a directory")
        if not parent.is_dir():
            raise FileNotFoundError(f"{path}: directory {parent} does not exist")
        return parent
    while not parent.exists():
        if parent.is_symlink():  # a dangling link
            raise FileNotFoundError(f"{path}: {parent} is a broken symbolic link")
        parent = parent.parent
    if not parent.is_dir():
        raise NotADirectoryError(f"{path}: {parent} is not a directory")
    return parent


def _same(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: Iterable, inputs: Iterable = (), *, make_parents: bool = False) -> list[Path]:
    """Validate the output paths of one command before any work starts.

    Parameters
    ----------
    outputs : iterable of str or os.PathLike
        Files the command will write.
    inputs : iterable of str or os.PathLike
        Files the command reads (None entries are skipped); an output may not be one of them.
    make_parents : bool
        Missing directories above an output will be created (at commit time); otherwise its directory must
        exist.

    Returns
    -------
    list of pathlib.Path
        ``outputs``.

    Raises
    ------
    ValueError
        Two outputs are the same file, or an output is an input.
    OSError
        An output is a directory, its directory does not exist (or is a file) or cannot be written.
    """
    outs = [Path(p) for p in outputs]
    ins = [Path(p) for p in inputs if p is not None]
    for i, p in enumerate(outs):
        if p.name in ("", ".", ".."):
            raise IsADirectoryError(f"{p}: an output file needs a file name")
        if p.is_dir():
            raise IsADirectoryError(f"{p} is a directory, not a file to write")
        parent = _check_parent(p, make_parents)
        if not os.access(parent, os.W_OK | os.X_OK):
            raise PermissionError(f"{p}: directory {parent} is not writable")
        for q in outs[:i]:
            if _same(p, q):
                raise ValueError(f"{p} is named twice as an output ({q})")
        for q in ins:
            if _same(p, q):
                raise ValueError(f"{p} is an input of this command and cannot also be an output")
    return outs


@contextmanager
def atomic_path(path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path`` to write to; on success it is ``os.replace``-d onto ``path``.

    On any error or signal the temporary file is removed and an existing ``path`` is left as it was. The file
    gets the usual permissions (0666 less the umask; ``mkstemp`` alone makes 0600). ``suffix`` (default: the
    extension of ``path``) lets writers that choose a format by extension, such as OpenImageIO, see it.
    """
    path = Path(path)
    _check_parent(path, make_parents=False)
    with signals_interrupt():
        tmp = _mkstemp(path.parent, path.stem, path.suffix if suffix is None else suffix)
        try:
            yield tmp
            with _signals_blocked():
                os.chmod(tmp, 0o666 & ~_umask())
                os.replace(tmp, path)
                _forget(tmp)
        except BaseException:
            discard_temporary(tmp)
            raise


def atomic_write(path, write) -> Path:
    """Call ``write(binary_file)`` on a temporary file beside ``path``, flush and fsync it, then move it onto
    ``path`` (see :func:`atomic_path`)."""
    path = Path(path)
    with atomic_path(path, suffix=".tmp") as tmp:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
    return path


class AtomicFileSet:
    """Several output files written as one: after the block all targets are new, or all are as before.

    Parameters
    ----------
    outputs : iterable of str or os.PathLike
        The files to write; validated at once by :func:`check_outputs` (so build the set before the work).
    inputs : iterable of str or os.PathLike
        Files the command reads; an output may not be one of them.
    make_parents : bool
        Create missing directories above the outputs when the set is committed (and only then).
    stale : iterable of str or os.PathLike
        Files of the same set that this run does not write (an earlier run's ``markers.png``): removed when
        the set is committed, so the folder never mixes two runs.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> files = AtomicFileSet([d / "a.txt", d / "b.txt"])
    >>> with files:
    ...     _ = files.path(d / "a.txt").write_text("A")
    ...     _ = files.path(d / "b.txt").write_text("B")
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.txt']

    Inside the ``with`` block, :meth:`path` gives the temporary file to write for each target (same
    extension). On leaving the block without an exception every target must have been written; the
    temporary files are then renamed onto the targets with SIGINT/SIGTERM/SIGHUP held, an existing target
    being kept as a hard-linked backup until all renames succeeded (and put back if one fails). On an
    exception or a signal the temporary files are removed and nothing changes.
    """

    def __init__(self, outputs, inputs=(), *, make_parents: bool = False, stale=()):
        self.targets = check_outputs(outputs, inputs, make_parents=make_parents)
        self.stale = [Path(p) for p in stale if Path(p) not in self.targets]
        self._make_parents = make_parents
        self._tmp: dict[Path, Path] = {}
        self._signals: AbstractContextManager[None] | None = None

    def path(self, target) -> Path:
        """The temporary file to write for ``target`` (one of the outputs)."""
        target = Path(target)
        if target not in self.targets:
            raise ValueError(f"{target} is not one of this set's outputs {[str(t) for t in self.targets]}")
        if self._signals is None:
            raise RuntimeError("AtomicFileSet.path is only valid inside its with block")
        if target not in self._tmp:
            where = _check_parent(target, self._make_parents)
            self._tmp[target] = _mkstemp(where, target.stem, target.suffix)
        return self._tmp[target]

    def __enter__(self) -> AtomicFileSet:
        self._signals = signals_interrupt()
        self._signals.__enter__()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self._commit()
        finally:
            for tmp in self._tmp.values():
                discard_temporary(tmp)
            self._tmp.clear()
            signals, self._signals = self._signals, None
            if signals is not None:
                signals.__exit__(None, None, None)

    def _commit(self) -> None:
        unwritten = [str(t) for t in self.targets if t not in self._tmp or not self._tmp[t].is_file()]
        if unwritten:
            raise RuntimeError(f"outputs not written: {', '.join(unwritten)}")
        for tmp in self._tmp.values():
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        with _signals_blocked():
            made: list[Path] = []
            backups: dict[Path, Path] = {}
            done: list[Path] = []
            try:
                for target in self.targets:
                    missing = []
                    d = target.parent
                    while not d.exists():
                        missing.append(d)
                        d = d.parent
                    for d in reversed(missing):
                        d.mkdir()
                        made.append(d)
                for target in self.targets:
                    if target.exists():
                        bak = Path(tempfile.mktemp(dir=target.parent, prefix=f".{target.stem}.", suffix=".bak"))
                        try:
                            os.link(target, bak)
                        except OSError:
                            continue  # no hard links here: this target cannot be rolled back
                        _register(bak)
                        backups[target] = bak
                umask = _umask()
                for target in self.targets:
                    tmp = self._tmp[target]
                    os.chmod(tmp, 0o666 & ~umask)
                    os.replace(tmp, target)
                    _forget(tmp)
                    done.append(target)
                for earlier in self.stale:
                    if earlier.is_file() or earlier.is_symlink():
                        earlier.unlink()
            except BaseException:
                for target in done:
                    if target in backups:
                        bak = backups.pop(target)
                        os.replace(bak, target)
                        _forget(bak)
                    else:
                        target.unlink(missing_ok=True)
                for d in reversed(made):
                    shutil.rmtree(d, ignore_errors=True)
                raise
            finally:
                for bak in backups.values():
                    discard_temporary(bak)
