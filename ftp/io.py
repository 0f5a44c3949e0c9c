"""Writing results: every file appears whole or not at all, one writer at a time.

All files of one result are first written into a staging directory inside the
destination, then moved into place with ``os.replace`` (atomic on POSIX), so a
crash or an error never leaves a half-written file under the result directory.
Files the new set replaces are removed first, in the caller's order, and the
new files are moved in in the caller's order: a caller that removes its index
file (``manifest.json``, ``verify.json``) first and moves it in last never
shows a reader an index beside files it does not describe.

:func:`dir_lock` is the advisory lock (``fcntl.flock`` on ``DIR/.ftp-lock``)
that keeps a second ``ftp`` process from writing the same directory; the
kernel releases it when its holder dies.

:func:`check_out_dir` and :func:`check_out_file` check a destination the user
named (``--out``, ``--html``) before any work starts: a command that would
fail to write its result after minutes of planning fails at once instead.
Symbolic links are refused, not followed: the destination is the path given.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import hashlib
import io
import json
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import FtpError, ResultBusy

__all__ = [
    "LOCK_NAME",
    "check_out_dir",
    "check_out_file",
    "dir_lock",
    "sha256_hex",
    "write_file",
    "write_files",
    "csv_bytes",
    "json_bytes",
    "npz_bytes",
]

LOCK_NAME = ".ftp-lock"

# directories this process holds the lock of: resolved path -> [descriptor, depth]
_held: dict[Path, list[int]] = {}


def sha256_hex(content: bytes) -> str:
    """The SHA-256 digest of ``content``, as 64 hex digits."""
    return hashlib.sha256(content).hexdigest()


def _check_destination(path: Path, option: str) -> None:
    """The checks a new or existing destination shares: no link, a writable place."""
    if path.is_symlink():
        target = os.readlink(path)
        what = "a symbolic link" if path.exists() else "a dangling symbolic link"
        raise FtpError(
            f"{option} {path}: is {what} (to {target}); symbolic links are not followed "
            "(valid: the real path, or a new name)"
        )
    if path.exists():
        return
    ancestor = path.parent
    while not ancestor.exists() and not ancestor.is_symlink() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise FtpError(f"{option} {path}: cannot create it, {ancestor} is not a directory")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise FtpError(f"{option} {path}: cannot create it, {ancestor} is not writable")


def check_out_dir(path: str | Path, option: str = "--out") -> Path:
    """Check that ``path`` can be a result directory, before any work is done.

    Valid: an existing directory this process may write, or a new name whose
    nearest existing ancestor is such a directory. Refused: a file, a
    symbolic link (dangling or not; links are not followed), a directory
    that is not writable, a parent that is not a directory.

    Args:
        path: The destination.
        option: The command-line option that named it, for the message.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        FtpError: Naming ``option``, the path and what is wrong.
    """
    path = Path(path)
    _check_destination(path, option)
    if path.exists():
        if not path.is_dir():
            raise FtpError(
                f"{option} {path}: exists and is not a directory (valid: a directory or a new name)"
            )
        if not os.access(path, os.W_OK | os.X_OK):
            raise FtpError(f"{option} {path}: the directory is not writable")
    return path


def check_out_file(path: str | Path, option: str) -> Path:
    """Check that ``path`` can be written as one file (see :func:`check_out_dir`).

    Raises:
        FtpError: If it is a directory, a symbolic link, a file this process
            may not replace, or its parent cannot be created or written.
    """
    path = Path(path)
    _check_destination(path, option)
    if path.is_dir():
        raise FtpError(f"{option} {path}: is a directory (valid: a file name)")
    if path.exists() and not os.access(path.parent, os.W_OK | os.X_OK):
        raise FtpError(f"{option} {path}: its directory is not writable")
    return path


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a directory
        pass
    finally:
        os.close(fd)


def write_files(
    out_dir: str | Path, files: dict[str, bytes], remove: Sequence[str] = ()
) -> list[Path]:
    """Write ``{name: content}`` into ``out_dir`` atomically, file by file.

    Every file is staged (and synced) first; only then are the names in
    ``remove`` deleted, in that order, and the staged files moved in, in the
    order of ``files``. An error while staging leaves ``out_dir`` untouched.

    Args:
        out_dir: The destination directory (created if missing).
        files: File name -> content, in the order they are to appear.
        remove: Names deleted before the first file is moved in (missing ones
            are skipped).

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".ftp-staging-", dir=out))
    written = []
    try:
        for name, content in files.items():
            with open(staging / name, "wb") as fh:
                fh.write(content)
                fh.flush()
                os.fsync(fh.fileno())
        for name in remove:
            (out / name).unlink(missing_ok=True)
        for name in files:
            os.replace(staging / name, out / name)
            written.append(out / name)
        _fsync_dir(out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return written


def _holder(fd: int) -> int | None:
    """The pid written in a lock file, if any."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


@contextlib.contextmanager
def dir_lock(out_dir: str | Path, create: bool = True) -> Iterator[Path]:
    """Hold the advisory lock of a result directory for the ``with`` block.

    The lock is ``fcntl.flock`` on ``out_dir/.ftp-lock``, which holds the pid
    of its holder; the kernel releases it when the holder dies, however it
    dies. The lock is reentrant within a process. On release the lock file is
    removed, and so is ``out_dir`` when this call created it and it is empty.
    A reader (``create=False``) of a directory it may not write goes on
    without the lock: the manifest's digests still catch a concurrent write.

    Args:
        out_dir: The result directory.
        create: Create ``out_dir`` when it is missing (writers); else a missing
            directory is an error.

    Yields:
        ``out_dir`` as a :class:`~pathlib.Path`.

    Raises:
        ResultBusy: If another process holds the lock (its pid in the message).
        FtpError: If ``out_dir`` is missing and ``create`` is false.
    """
    out = Path(out_dir)
    key = out.resolve()
    if key in _held:
        _held[key][1] += 1
        try:
            yield out
        finally:
            _held[key][1] -= 1
        return
    created = False
    if not out.is_dir():
        if not create or out.exists():
            raise FtpError(f"{out}: no such directory (valid: a directory written by ftp plan)")
        out.mkdir(parents=True)
        created = True
    path = out / LOCK_NAME
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            if create or exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS):
                raise
            yield out  # a read-only directory: nobody writes it through ftp either
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder(fd)
            os.close(fd)
            raise ResultBusy(out, pid) from None
        try:  # the file we locked may have been removed by a holder releasing it
            current = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _held[key] = [fd, 1]
    try:
        yield out
    finally:
        del _held[key]
        with contextlib.suppress(OSError):
            path.unlink()  # still locked: a waiting opener re-checks the inode
        os.close(fd)
        if created:
            with contextlib.suppress(OSError):
                out.rmdir()  # only if nothing was written


def _umask() -> int:
    """The process's file-creation mask (read by setting it and putting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_file(path: str | Path, content: bytes) -> Path:
    """Write one file atomically (a temporary file beside it, then ``os.replace``).

    Raises:
        FtpError: If ``path`` is a directory.
    """
    path = Path(path)
    if path.is_dir():
        raise FtpError(f"{path} is a directory (valid: a file name)")
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(content)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a written file is as open() makes
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def csv_bytes(header: list[str], rows: np.ndarray) -> bytes:
    """CSV text with a header row; numbers with full precision."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    for row in np.atleast_2d(rows):
        writer.writerow([repr(float(x)) for x in row])
    return buf.getvalue().encode()


def json_bytes(data: Any) -> bytes:
    """Indented JSON."""
    return (json.dumps(data, indent=2) + "\n").encode()


def npz_bytes(**arrays: np.ndarray) -> bytes:
    """A compressed ``.npz`` archive in memory."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()
