"""Durable writes, the one way robo writes a file or a folder others read.

A file is written to a hidden temporary sibling (`.<name>.<pid>.tmp`: no reader's glob matches
it), fsynced, renamed over the target and the directory fsynced: after a crash a reader sees
either the old file or the new one, never a torn one. A folder is filled under a temporary
name, every file and the folder fsynced, then swapped in the same way.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any


def fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: Path) -> None:
    fsync_file(path)  # a directory opened read-only fsyncs like a file on Linux


def tmp_path(path: Path) -> Path:
    """Hidden temporary sibling: not matched by LeRobot's `*.parquet` / `*.mp4` globs."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def commit(tmp: Path, path: Path) -> None:
    """fsync a finished temporary file, rename it over `path`, fsync the directory."""
    fsync_file(tmp)
    os.replace(tmp, path)
    fsync_dir(path.parent)


@contextlib.contextmanager
def writing(path: str | Path) -> Iterator[Path]:
    """`with writing(p) as tmp:` write `tmp` with any library; committed to `p` on success."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = tmp_path(path)
    try:
        yield tmp
        commit(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_bytes(path: str | Path, data: bytes) -> None:
    with writing(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)


def write_text(path: str | Path, text: str) -> None:
    write_bytes(path, text.encode())


def write_json(path: str | Path, obj: Any, indent: int | None = 2,
               default: Callable[[Any], Any] | None = None) -> None:
    write_text(path, json.dumps(obj, indent=indent, default=default) + "\n")


def fsync_tree(folder: Path) -> None:
    """fsync every file and directory below `folder`, then `folder` itself."""
    for dirpath, _, files in os.walk(folder):
        for name in files:
            fsync_file(Path(dirpath) / name)
        fsync_dir(Path(dirpath))


def replace_dir(tmp: Path, dst: Path) -> None:
    """Swap a finished folder into place durably; the older version is removed after the swap.
    Readers see the old folder or the new one: the two are exchanged in one step where Linux
    can, else renamed one after the other (a crash between leaves `.<name>.old`, see
    `restore_dir`)."""
    fsync_tree(tmp)
    dst.parent.mkdir(parents=True, exist_ok=True)
    restore_dir(dst)  # a crash in an earlier fallback left the only copy in .<name>.old
    if not dst.exists():
        os.replace(tmp, dst)
    elif exchange(tmp, dst):
        fsync_dir(dst.parent)
        shutil.rmtree(tmp)
    else:
        old = dst.with_name(f".{dst.name}.old")
        if old.exists():
            shutil.rmtree(old)
        os.replace(dst, old)
        os.replace(tmp, dst)
        fsync_dir(dst.parent)
        shutil.rmtree(old)
    fsync_dir(dst.parent)


def restore_dir(dst: Path) -> None:
    """After a crash inside replace_dir's two-rename fallback: put the old folder back (replace_dir
    and the dataset reader and writer call it before they touch `dst`)."""
    dst = Path(dst)
    old = dst.with_name(f".{dst.name}.old")
    if old.is_dir() and not dst.exists():
        os.replace(old, dst)
        fsync_dir(dst.parent)


def sibling(dst: Path, tag: str) -> Path:
    """The hidden folder beside `dst` that this process builds a new `dst` in: `.<name>.<tag>-<pid>`."""
    return Path(dst).with_name(f".{Path(dst).name}.{tag}-{os.getpid()}")


def clean_siblings(dst: Path, tag: str) -> list[Path]:
    """Remove the `sibling(dst, tag)` folders (and their lock files) that processes no longer running
    left behind (a kill, a crash); a live process's stays. Returns what was removed."""
    gone = []
    for path in Path(dst).parent.glob(f".{Path(dst).name}.{tag}-*"):
        pid = path.name.rsplit("-", 1)[-1]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
        path.with_name(f".{path.name}.lock").unlink(missing_ok=True)
        gone.append(path)
    return gone


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's: alive
        return True
    return True


def exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one atomic step (Linux renameat2 RENAME_EXCHANGE); False where the
    system or filesystem cannot, and nothing was changed."""
    import ctypes
    import errno

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
        return False
    raise OSError(err, f"cannot exchange {a} and {b}: {os.strerror(err)}")
