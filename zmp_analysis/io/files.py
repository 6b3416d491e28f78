"""Atomic file and directory writes shared by every writer of the toolkit.

Everything is first written under a hidden temporary name beside its target,
``.<target name>.tmp-<32 hex digits>``, and renamed into place only when
complete. While a writer works on a temporary it holds an exclusive
``flock`` on it, so a later run can tell the leftovers of a killed writer
(unlocked: the kernel drops the lock when a process dies) from the work in
progress of a concurrent one (locked), and :func:`clean_stale` removes only
the former. A directory replaces an existing one in a single atomic step
(Linux ``renameat2(RENAME_EXCHANGE)``); where that is unavailable, the old
directory is first moved aside to ``.<name>.old-<same digits>``, and if the
writer dies between the two renames, :func:`clean_stale` puts the old
directory back.

It also holds what worker processes need to end with their parent
(:func:`init_worker`, :func:`stop_processes`) and the termination signals
turned into an exception (:class:`Interrupted`, :func:`interruptible`): a
process ending on a signal removes the temporaries it was writing.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import functools
import os
import re
import shutil
import signal
import sys
import threading
import time
import uuid
from pathlib import Path

try:
    import fcntl
except ImportError:  # not POSIX: no locks, and nothing is ever taken for stale
    fcntl = None

__all__ = ["TEMP_PATTERN", "Interrupted", "atomic_dir", "clean_stale", "init_worker", "interruptible",
           "raise_if_interrupted", "replace_dir", "stop_processes", "write_atomic", "write_synced"]

#: Names of temporary entries: ``.<name>.tmp-<token>`` (work in progress, or
#: the previous version after a swap) and ``.<name>.old-<token>`` (the
#: previous version moved aside, where no atomic swap is available).
TEMP_PATTERN = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<token>[0-9a-f]{32})$", re.DOTALL)

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


# Temporaries this process is writing, each with the pid that created it (a
# forked child inherits the dict but must not remove its parent's entries).
_OWN_TEMPS: dict[str, int] = {}


def _forget(path: Path) -> None:
    _OWN_TEMPS.pop(str(path), None)


def remove_own_temporaries() -> None:
    """Remove the temporaries this process created and has not finished (on a signal)."""
    pid = os.getpid()
    for path, owner in list(_OWN_TEMPS.items()):
        if owner == pid:
            _remove(Path(path))
            _OWN_TEMPS.pop(path, None)


def _temp_path(parent: Path, name: str, kind: str = "tmp", token: str | None = None) -> Path:
    return parent / f".{name}.{kind}-{token or uuid.uuid4().hex}"


def _lock(fd: int, wait: bool) -> bool:
    """Take an exclusive flock on ``fd``; False if it is held elsewhere or locks are unsupported."""
    if fcntl is None:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True


def _same_inode(path: Path, fd: int) -> bool:
    try:
        st, fst = os.stat(path, follow_symlinks=False), os.fstat(fd)
    except OSError:
        return False
    return (st.st_dev, st.st_ino) == (fst.st_dev, fst.st_ino)


def _new_temp(parent: Path, name: str, directory: bool) -> tuple[Path, int]:
    """Create a locked temporary file (open for writing) or directory (open read-only)."""
    while True:
        path = _temp_path(parent, name)
        if directory:
            os.mkdir(path, 0o700)
            fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
        else:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
        _OWN_TEMPS[str(path)] = os.getpid()
        _lock(fd, wait=True)
        # A cleaner may have claimed and removed the entry before the lock was taken.
        if _same_inode(path, fd):
            return path, fd
        _forget(path)
        os.close(fd)


def _claim(path: Path) -> int | None:
    """An fd holding the lock of an abandoned temporary ``path``, or None if it is in use."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    if _lock(fd, wait=False) and _same_inode(path, fd):
        return fd
    os.close(fd)
    return None


def _remove(path: Path) -> None:
    """Remove a file, a symlink (not what it points to) or a directory tree."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            os.unlink(path)


def clean_stale(directory: str | os.PathLike, name: str | None = None) -> list[str]:
    """Remove what killed writers left in ``directory``; restore a directory moved aside.

    Only entries matching :data:`TEMP_PATTERN` whose lock nobody holds are
    touched, so the temporaries of writers still at work are left alone.

    Parameters
    ----------
    directory : path-like
    name : str, optional
        Only the leftovers of this target name (default: all).

    Returns
    -------
    list of str
        Names of the entries removed or restored.
    """
    directory = Path(directory)
    try:
        entries = [e.name for e in os.scandir(directory) if e.name.startswith(".")]
    except OSError:
        return []
    done = []
    for entry in sorted(entries):
        m = TEMP_PATTERN.match(entry)
        if m is None or (name is not None and m["name"] != name):
            continue
        path = directory / entry
        if m["kind"] == "tmp" and path.is_symlink():
            # A symlinked report directory swapped out of place by a writer
            # killed before removing it; nobody locks a link.
            _remove(path)
            done.append(entry)
            continue
        if m["kind"] == "tmp":
            fd = _claim(path)
            if fd is None:
                continue
            try:
                _remove(path)
            finally:
                os.close(fd)
            done.append(entry)
            continue
        # ``old``: the writer moved the previous version aside; it is alive
        # while it holds the lock of its temporary (same token).
        partner = _temp_path(directory, m["name"], "tmp", m["token"])
        fd = _claim(partner)
        if fd is None and os.path.lexists(partner):
            continue
        try:
            target = directory / m["name"]
            restored = False
            if not os.path.lexists(target):
                with contextlib.suppress(OSError):
                    os.rename(path, target)
                    restored = True
            if not restored:
                _remove(path)
        finally:
            if fd is not None:
                os.close(fd)
        done.append(entry)
    return done


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@functools.cache
def _renameat2():
    """libc's ``renameat2``, or None where there is none."""
    try:
        func = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError, TypeError):
        return None
    func.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    func.restype = ctypes.c_int
    return func


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically; False if the system cannot.

    Raises FileNotFoundError if one of them does not exist.
    """
    renameat2 = _renameat2()
    if renameat2 is None:
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a), None, str(b))


def replace_dir(new: str | os.PathLike, target: str | os.PathLike) -> Path:
    """Move the complete directory ``new`` to ``target``, replacing a previous ``target``.

    A reader sees the previous directory or the new one, never a mix and (where
    ``RENAME_EXCHANGE`` is available) never nothing. ``new`` must be a
    temporary of this module (``.<target name>.tmp-<token>``) when the
    fallback may be taken, so that :func:`clean_stale` can pair the two.
    On failure the previous ``target`` is left in place and ``new`` is not
    removed.
    """
    new, target = Path(new), Path(target)
    while True:
        if os.path.lexists(target) and not target.is_symlink() and not target.is_dir():
            raise FileExistsError(errno.EEXIST, "exists and is not a directory, not replaced", str(target))
        if not os.path.lexists(target):
            try:
                os.rename(new, target)
            except OSError as exc:
                if exc.errno in (errno.EEXIST, errno.ENOTEMPTY) and os.path.lexists(target):
                    continue  # created meanwhile by another writer
                raise
            break
        try:
            swapped = _exchange(new, target)
        except FileNotFoundError:
            if os.path.lexists(new):
                continue  # the target went away meanwhile
            raise
        if swapped:
            _remove(new)  # now the previous version (a symlink is unlinked, not followed)
            break
        m = TEMP_PATTERN.match(new.name)
        old = _temp_path(target.parent, target.name, "old", m["token"] if m else None)
        os.rename(target, old)
        try:
            os.rename(new, target)
        except BaseException:
            os.rename(old, target)
            raise
        _remove(old)
        break
    _fsync_dir(target.parent)
    return target


@contextlib.contextmanager
def atomic_dir(target: str | os.PathLike, mode: int = 0o755):
    """Build a directory that appears at ``target`` only once complete.

    Yields a locked temporary directory beside ``target``; when the block
    ends without error it is synced and swapped in with :func:`replace_dir`.
    If the block raises (KeyboardInterrupt included) it is removed and a
    previous ``target`` is left untouched. Leftovers of killed writers of the
    same target are cleaned first (:func:`clean_stale`).
    """
    target = Path(target)
    clean_stale(target.parent, target.name)
    tmp, fd = _new_temp(target.parent, target.name, directory=True)
    try:
        os.chmod(tmp, mode)
        yield tmp
        os.fsync(fd)
        replace_dir(tmp, target)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise _naming_target(exc, tmp, target) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    finally:
        os.close(fd)
        _forget(tmp)


def write_synced(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` and flush it to disk (not atomic: for files
    inside an :func:`atomic_dir`)."""
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with open(path, "wb") as fh:
        fh.write(payload)
        fh.flush()
        os.fsync(fh.fileno())
    return Path(path)


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write ``data`` to ``path`` so that a reader never sees a partial file.

    The data go to a locked temporary file in the target directory
    (``.<name>.tmp-<token>``), are flushed to disk and renamed over ``path``
    (``os.replace``). On any error, including KeyboardInterrupt, the
    temporary file is removed and an existing ``path`` is left untouched; the
    temporary of a killed writer is removed by the next write of ``path``
    (:func:`clean_stale`). A replaced file keeps its permission bits; a new
    file gets mode 0o644.

    Parameters
    ----------
    path : path-like
        Target file; its directory must exist.
    data : bytes or str
        Content; text is encoded as UTF-8 with no newline translation.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    target = Path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    mode = 0o644
    try:
        mode = target.stat().st_mode & 0o7777
    except OSError:
        pass
    clean_stale(target.parent, target.name)
    tmp, fd = _new_temp(target.parent, target.name, directory=False)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
            os.chmod(tmp, mode)
            os.replace(tmp, target)  # still locked, so no cleaner takes it meanwhile
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise _naming_target(exc, tmp, target) from None
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    finally:
        _forget(tmp)
    return target


def _naming_target(exc: OSError, tmp: Path, target: Path) -> OSError:
    """``exc`` with the final path in place of the hidden temporary (or of no name).

    A full disk (ENOSPC from a write or fsync) names no file, and a refused
    rename names the temporary; the user knows only the target.
    """
    if exc.errno is None:
        return exc
    name = exc.filename
    if name is None:
        name = str(target)
    else:
        text, prefix = os.fsdecode(name), str(tmp)
        if text == prefix or text.startswith(prefix + os.sep):
            name = str(target) + text[len(prefix):]
    return OSError(exc.errno, exc.strerror, name)  # the errno's subclass (PermissionError, ...)


# --- ending with the parent -------------------------------------------------


class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP received by the main process.

    A :class:`KeyboardInterrupt`, so every cleanup that runs on Ctrl-C runs
    on the other signals too. ``signum`` gives the exit status ``128 + signum``.
    """

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)


#: Signals that end a run: Ctrl-C, ``kill``, a closed terminal.
TERMINATING_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


# The signal received under interruptible(), kept in case library code
# swallows the exception (scipy's import-time docstring processing catches
# everything): raise_if_interrupted() raises it again at the next checkpoint.
_RECEIVED: int | None = None


def _raise_interrupted(signum, frame):
    global _RECEIVED
    # Further signals while the run winds down are ignored: the cleanup is
    # bounded, and a second Ctrl-C must not cut it short with a traceback.
    for sig in TERMINATING_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)
    _RECEIVED = signum
    raise Interrupted(signum)


def raise_if_interrupted() -> None:
    """Raise :class:`Interrupted` if a signal was received under :func:`interruptible`
    (a checkpoint for loops, in case the first exception was swallowed)."""
    if _RECEIVED is not None:
        raise Interrupted(_RECEIVED)


@contextlib.contextmanager
def interruptible():
    """While the block runs, SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted`.

    Only in the main thread (elsewhere signals cannot be handled); the
    previous handlers are restored afterwards.
    """
    global _RECEIVED
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in TERMINATING_SIGNALS}
    _RECEIVED = None
    try:
        for sig in TERMINATING_SIGNALS:
            if previous[sig] is not signal.SIG_IGN:  # e.g. SIGHUP under nohup stays ignored
                signal.signal(sig, _raise_interrupted)
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        _RECEIVED = None


_PR_SET_PDEATHSIG = 1

#: Seconds between a worker's checks that its parent is alive.
PARENT_CHECK_S = 0.25


def _worker_exit(signum, frame):
    remove_own_temporaries()
    os._exit(128 + signum)


def _set_parent_death_signal(signum: int) -> None:
    """Linux: have the kernel send ``signum`` to this process when its parent thread dies."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError, TypeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signum, 0, 0, 0)


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(PARENT_CHECK_S)
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def init_worker(parent_pid: int) -> None:
    """Set up a worker process so that it ends with its parent ``parent_pid``.

    SIGINT is ignored (a Ctrl-C reaches the whole process group; the parent
    decides, and stops its workers). SIGTERM and SIGHUP remove the
    temporaries the worker is writing and exit ``128 + signum`` at once,
    without a traceback. The worker gets SIGTERM when its parent dies, even
    of SIGKILL: from the kernel on Linux (``PR_SET_PDEATHSIG``), and from a
    watcher thread that sees ``os.getppid()`` change (other systems, and a
    parent that died before this call).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _worker_exit)
    # Started under forking(): what arrived since the fork is handled now.
    signal.pthread_sigmask(signal.SIG_UNBLOCK, TERMINATING_SIGNALS)
    _set_parent_death_signal(signal.SIGTERM)
    if os.getppid() != parent_pid:
        _worker_exit(signal.SIGTERM, None)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="zmp-parent-watch", daemon=True).start()


@contextlib.contextmanager
def forking():
    """Block SIGINT, SIGTERM and SIGHUP while worker processes are started.

    A child forked meanwhile would otherwise run the parent's handlers (and
    print a traceback of its own) until :func:`init_worker` replaces them;
    it inherits the blocked mask and :func:`init_worker` unblocks it. In the
    parent, a signal that arrived is delivered when the block ends.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, TERMINATING_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def stop_processes(processes, grace_s: float = 1.0) -> None:
    """Terminate ``processes`` (``multiprocessing`` processes) and reap them.

    SIGTERM first, so that each removes its temporaries; SIGKILL for any
    still alive after ``grace_s`` [s].
    """
    processes = [p for p in processes if p is not None]
    for p in processes:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.terminate()
    deadline = time.monotonic() + grace_s
    for p in processes:
        with contextlib.suppress(Exception):
            p.join(max(0.0, deadline - time.monotonic()))
    for p in processes:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.kill()
            p.join(1.0)
