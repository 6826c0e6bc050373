"""One writer per dataset or checkpoint folder: an OS lock held while a stage writes it.

The lock is `fcntl.flock` on `.<name>.lock` beside the folder. Beside, not inside: datasets and
checkpoints are replaced as whole folders (a new version, a checkpoint save), which would swap a
lock inside away with the old folder. The file holds the holder's pid, host, command and start
time, so a second writer fails at once with one line naming it. A holder that dies releases the
lock with its file descriptor (the OS does it, SIGKILL included); the stale text left in the file
is overwritten by the next holder. Readers never take the lock, so they never wait.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

from robo.errors import RoboError


def lock_path(folder: str | Path) -> Path:
    folder = Path(folder).absolute()
    return folder.with_name(f".{folder.name}.lock")


def _command() -> str:
    """'robo record' for the CLI (run as `robo` or `python -m robo`), else the program and its first argument."""
    args = sys.argv or ["python"]
    name = Path(args[0]).name
    if name in ("robo", "__main__.py") and len(args) > 1:
        return f"robo {args[1]}"
    return " ".join([name, *args[1:2]])


def holder(folder: str | Path) -> dict | None:
    """Who holds the lock of `folder` (what its lock file says), or None if nobody does."""
    path = lock_path(folder)
    if not path.exists():
        return None
    with open(path, "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            try:
                return json.loads(f.read() or "{}")
            except ValueError:
                return {}
        fcntl.flock(f, fcntl.LOCK_UN)
    return None


# lock file -> [fd, depth, thread id]: the thread that holds a lock may re-enter it (a stage and the
# writer it opens); another thread of the process is refused as another process would be
_held: dict[Path, list] = {}
_guard = threading.Lock()


@contextlib.contextmanager
def writer_lock(folder: str | Path, what: str = "dataset") -> Iterator[Path]:
    """Hold the exclusive writer lock of `folder` for the block; RoboError at once if another
    process holds it. Re-entrant within a process (a stage and the writer it opens): the OS lock
    goes when the last holder in the process lets go."""
    path = acquire(folder, what)
    try:
        yield path
    finally:
        release(path)


def acquire(folder: str | Path, what: str = "dataset") -> Path:
    path = lock_path(folder)
    with _guard:
        entry = _held.get(path)
        if entry is not None:
            if entry[2] != threading.get_ident():
                raise RoboError(f"{what} {folder} is being written by another thread of this process "
                                f"(pid {os.getpid()}); one writer at a time")
            entry[1] += 1
            return path
        return _take(path, folder, what)


def _take(path: Path, folder: str | Path, what: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        message = _busy(folder, what, fd)
        os.close(fd)
        raise RoboError(message) from None
    doc = {"pid": os.getpid(), "host": socket.gethostname(), "command": _command(), "started": time.time()}
    os.ftruncate(fd, 0)
    os.pwrite(fd, json.dumps(doc).encode(), 0)
    _held[path] = [fd, 1, threading.get_ident()]
    return path


def release(path: Path) -> None:
    with _guard:
        entry = _held[path]
        entry[1] -= 1
        if entry[1] == 0:
            del _held[path]
            os.close(entry[0])  # releases the OS lock


def _busy(folder: str | Path, what: str, fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
    except ValueError:
        info = {}
    started = time.strftime("%H:%M:%S", time.localtime(info["started"])) if "started" in info else "?"
    where = f" on {info['host']}" if info.get("host") and info["host"] != socket.gethostname() else ""
    return (f"{what} {folder} is being written by pid {info.get('pid', '?')}{where} "
            f"({info.get('command', 'another process')}), started {started}; wait for it to finish or stop it")
