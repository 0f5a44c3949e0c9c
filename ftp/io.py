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

Inside a result directory nothing is followed: the lock file and every
file written or removed are named relative to the directory's descriptor
(``openat``, ``unlinkat``, ``renameat``), the lock file is opened with
``O_NOFOLLOW`` (created with ``O_EXCL``) and must be a regular file with one
link. Each set write leaves a marker while it runs: its staging directory
holds ``.ftp-names``, the names it removes and moves in, so the next writer
can tell what an interrupted write of ftp's own left (:func:`interrupted_names`)
and remove the staging directories ftp made (by name and owner, never
through a link).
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
import stat
import tempfile
import zipfile
import zlib
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .bounded import is_plain_name, parse_json, read_in_dir
from .exceptions import FtpError, ResultBusy

__all__ = [
    "LOCK_NAME",
    "STAGING_PREFIX",
    "STAGING_INDEX",
    "staging_dirs",
    "interrupted_names",
    "clean_staging",
    "check_out_dir",
    "check_out_file",
    "dir_lock",
    "sha256_hex",
    "write_file",
    "write_files",
    "csv_bytes",
    "json_bytes",
    "npz_bytes",
    "NPZ_SAMPLE_BYTES",
    "NPZ_STORE_ABOVE",
    "NPZ_LEVEL",
]

LOCK_NAME = ".ftp-lock"
#: Names of the staging directories :func:`write_files` makes inside a destination.
STAGING_PREFIX = ".ftp-staging-"
#: The marker inside a staging directory: the names its write removes and moves in.
STAGING_INDEX = ".ftp-names"
_STAGING_INDEX_MAX_BYTES = 1 << 20
#: Attempts at opening (or creating) the lock file while others create and remove it.
_LOCK_ATTEMPTS = 100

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


def _open_dir(path: Path) -> int:
    """A descriptor of the directory ``path`` (the path the user named: it is followed)."""
    return os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)


def _lstat_at(dir_fd: int, name: str) -> os.stat_result | None:
    """The entry ``name`` of the directory ``dir_fd``, not followed; ``None`` if missing."""
    try:
        return os.stat(name, dir_fd=dir_fd, follow_symlinks=False)
    except FileNotFoundError:
        return None


def _write_at(dir_fd: int, name: str, content: bytes) -> None:
    """Create the new file ``name`` in ``dir_fd`` (never through a link), write and sync it."""
    fd = os.open(
        name,
        os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC,
        0o666,
        dir_fd=dir_fd,
    )
    try:
        view = memoryview(content)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync(fd: int) -> None:
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a directory
        pass


def staging_dirs(out_dir: str | Path) -> list[str]:
    """The staging directories ftp left in ``out_dir``: by name, real directories, ours.

    An entry counts only if its name starts with :data:`STAGING_PREFIX`, it is
    a directory itself (not a link to one) and this user owns it.
    """
    try:
        entries = list(os.scandir(out_dir))
    except OSError:
        return []
    found = []
    for entry in entries:
        if not entry.name.startswith(STAGING_PREFIX):
            continue
        try:
            info = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if stat.S_ISDIR(info.st_mode) and info.st_uid == os.geteuid():
            found.append(entry.name)
    return sorted(found)


def interrupted_names(out_dir: str | Path) -> set[str]:
    """The names that writes of ftp's own interrupted in ``out_dir`` were removing or moving in.

    Read from the :data:`STAGING_INDEX` of each of :func:`staging_dirs` (a
    write killed before its index was whole had touched nothing). Only plain
    names are returned.
    """
    names: set[str] = set()
    for staging in staging_dirs(out_dir):
        try:
            index = parse_json(
                STAGING_INDEX,
                read_in_dir(
                    Path(out_dir) / staging, STAGING_INDEX, _STAGING_INDEX_MAX_BYTES, "an index"
                ),
            )
        except FtpError:
            continue
        if isinstance(index, dict):
            for key in ("remove", "files"):
                listed = index.get(key)
                if isinstance(listed, list):
                    names.update(n for n in listed if isinstance(n, str) and is_plain_name(n))
    return names


def _remove_staging(dir_fd: int, name: str) -> None:
    """Remove the staging directory ``name`` of ``dir_fd``: its files, then itself (best effort).

    A staging directory holds plain files only; every entry is removed
    relative to the staging directory's descriptor, a link as a link (never
    its target), and a directory inside (ftp makes none) is left, with the
    staging directory.
    """
    try:
        fd = os.open(
            name, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dir_fd
        )
    except OSError:
        return
    try:
        for entry in os.listdir(fd):
            with contextlib.suppress(OSError):
                info = _lstat_at(fd, entry)
                if info is not None and not stat.S_ISDIR(info.st_mode):
                    os.unlink(entry, dir_fd=fd)
    except OSError:
        pass
    finally:
        os.close(fd)
    with contextlib.suppress(OSError):
        os.rmdir(name, dir_fd=dir_fd)


def clean_staging(out_dir: str | Path) -> None:
    """Remove the staging directories ftp left in ``out_dir`` (:func:`staging_dirs`).

    Each is removed relative to the directory's descriptor, following no
    link (best effort).
    """
    try:
        dir_fd = _open_dir(Path(out_dir))
    except OSError:
        return
    try:
        for name in staging_dirs(out_dir):
            info = _lstat_at(dir_fd, name)
            if info is not None and stat.S_ISDIR(info.st_mode) and info.st_uid == os.geteuid():
                _remove_staging(dir_fd, name)
    finally:
        os.close(dir_fd)


def _check_names(out: Path, dir_fd: int, names: Sequence[str]) -> None:
    """Refuse, before anything is touched, names ftp may not write or that are directories."""
    for name in names:
        if not is_plain_name(name) or name.startswith(".ftp-"):
            raise FtpError(f"{out / name}: not a file name ftp writes (valid: a plain name)")
        info = _lstat_at(dir_fd, name)
        if info is not None and stat.S_ISDIR(info.st_mode):
            raise FtpError(
                f"{out / name}: is a directory; ftp replaces only files (move it away, or "
                "choose another directory)"
            )


def _holds_lock(out: Path) -> bool:
    """Whether this process holds :func:`dir_lock` on ``out``."""
    try:
        return out.resolve() in _held
    except OSError:
        return False


def write_files(
    out_dir: str | Path, files: dict[str, bytes], remove: Sequence[str] = ()
) -> list[Path]:
    """Write ``{name: content}`` into ``out_dir`` atomically, file by file.

    Every name is checked first (a plain name, not a directory there);
    every file is then staged (and synced) with the staging directory's index
    (:data:`STAGING_INDEX`) written before it; only then are the names in
    ``remove`` deleted, in that order, and the staged files moved in, in the
    order of ``files``. An error while checking or staging leaves
    ``out_dir`` untouched. Nothing is followed: names are removed and
    replaced relative to the directory, so a link there is removed or
    replaced itself, never its target. When this process holds the
    directory's lock, staging directories an earlier ftp left are removed
    first (:func:`clean_staging`).

    Args:
        out_dir: The destination directory (created if missing).
        files: File name -> content, in the order they are to appear.
        remove: Names deleted before the first file is moved in (missing ones
            are skipped).

    Returns:
        The paths written.

    Raises:
        FtpError: If a name is not a plain file name, or names a directory.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dir_fd = _open_dir(out)
    written = []
    try:
        _check_names(out, dir_fd, [*files, *remove])
        if _holds_lock(out):
            clean_staging(out)
        staging = Path(tempfile.mkdtemp(prefix=STAGING_PREFIX, dir=out)).name
        try:
            staging_fd = os.open(
                staging, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dir_fd
            )
            try:
                index = {"remove": list(remove), "files": list(files)}
                _write_at(staging_fd, STAGING_INDEX, json_bytes(index))
                for name, content in files.items():
                    _write_at(staging_fd, name, content)
                _fsync(staging_fd)
                for name in remove:
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(name, dir_fd=dir_fd)
                for name in files:
                    os.replace(name, name, src_dir_fd=staging_fd, dst_dir_fd=dir_fd)
                    written.append(out / name)
                _fsync(dir_fd)
            finally:
                os.close(staging_fd)
        finally:
            _remove_staging(dir_fd, staging)
    finally:
        os.close(dir_fd)
    return written


def _holder(fd: int) -> int | None:
    """The pid written in a lock file, if any."""
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _refuse_lock(path: Path, what: str) -> FtpError:
    return FtpError(
        f"{path}: the lock file {what}; ftp follows no link and writes no other file there "
        "(valid: a regular file ftp made, or none; remove it)"
    )


_LOCK_FLAGS = os.O_RDWR | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


def _open_lock(dir_fd: int, path: Path) -> int:
    """Open ``LOCK_NAME`` in ``dir_fd``, or create it (``O_EXCL``): never a link, a regular file.

    Raises:
        FtpError: If it is a symbolic link (dangling or not), not a regular
            file, or has other hard links.
        OSError: If it cannot be opened or created (permissions).
    """
    for _ in range(_LOCK_ATTEMPTS):
        found = _lstat_at(dir_fd, LOCK_NAME)  # nothing but a regular file is even opened
        if found is not None and stat.S_ISLNK(found.st_mode):
            raise _refuse_lock(path, "is a symbolic link")
        if found is not None and not stat.S_ISREG(found.st_mode):
            raise _refuse_lock(path, "is not a regular file")
        try:
            fd = os.open(LOCK_NAME, _LOCK_FLAGS, dir_fd=dir_fd)
        except FileNotFoundError:
            try:
                fd = os.open(LOCK_NAME, _LOCK_FLAGS | os.O_CREAT | os.O_EXCL, 0o644, dir_fd=dir_fd)
            except FileExistsError:  # made meanwhile, or a dangling link: look again
                continue
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise _refuse_lock(path, "is a symbolic link") from None
            if exc.errno in (errno.EISDIR, errno.ENXIO, errno.EOPNOTSUPP):
                raise _refuse_lock(path, "is not a regular file") from None
            raise
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode) or info.st_nlink != 1:
            os.close(fd)
            what = "has other hard links" if stat.S_ISREG(info.st_mode) else "is not a regular file"
            raise _refuse_lock(path, what)
        return fd
    raise ResultBusy(path.parent, None)


def _same_file(dir_fd: int, fd: int) -> bool:
    """Whether ``LOCK_NAME`` in ``dir_fd`` is still the file open as ``fd``."""
    try:
        named = _lstat_at(dir_fd, LOCK_NAME)
    except OSError:
        return False
    held = os.fstat(fd)
    return named is not None and (named.st_dev, named.st_ino) == (held.st_dev, held.st_ino)


@contextlib.contextmanager
def dir_lock(out_dir: str | Path, create: bool = True) -> Iterator[Path]:
    """Hold the advisory lock of a result directory for the ``with`` block.

    The lock is ``fcntl.flock`` on ``out_dir/.ftp-lock``, which holds the pid
    of its holder; the kernel releases it when the holder dies, however it
    dies. The lock file is opened relative to the directory with
    ``O_NOFOLLOW`` (created with ``O_EXCL``): a link there, dangling or
    not, is refused, and so is anything but a regular file with one link.
    The lock is reentrant within a process. On release the lock file is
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
        FtpError: If ``out_dir`` is missing and ``create`` is false, or its
            lock file is a link or not a regular file (naming it).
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
    dir_fd = _open_dir(out)
    try:
        while True:
            try:
                fd = _open_lock(dir_fd, path)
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
            if _same_file(dir_fd, fd):  # a holder releasing it may have removed the file we locked
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        _held[key] = [fd, 1]
        try:
            yield out
        finally:
            del _held[key]
            if _same_file(dir_fd, fd):
                with contextlib.suppress(OSError):
                    os.unlink(LOCK_NAME, dir_fd=dir_fd)  # still locked: a waiting opener re-checks
            os.close(fd)
            if created:
                with contextlib.suppress(OSError):
                    out.rmdir()  # only if nothing was written
    finally:
        os.close(dir_fd)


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


#: Members of at least this many bytes are deflated only if a sample of them shrinks.
NPZ_SAMPLE_BYTES = 1 << 16
#: A member whose sample deflates to more than this share of its size is stored as it is.
NPZ_STORE_ABOVE = 0.9
#: zlib's level for the members deflated: its fastest (what the slower levels save is small).
NPZ_LEVEL = 1


def npz_bytes(**arrays: np.ndarray) -> bytes:
    """An ``.npz`` archive in memory, as :func:`numpy.load` reads it, deflated where that pays.

    The archive :func:`numpy.savez_compressed` makes (a zip of ``<name>.npy``
    members, written by :func:`numpy.lib.format.write_array`), but each member
    deflated at zlib's fastest level (:data:`NPZ_LEVEL`) or, when the first
    :data:`NPZ_SAMPLE_BYTES` of a larger one deflate to more than
    :data:`NPZ_STORE_ABOVE` of their size, stored: floating-point samples
    (a plan's postures) hardly shrink, and deflating them was most of the
    time of writing a plan (on the planar example's plan, 11.2 MB: level 6
    0.58 s, level 1 0.37 s for 0.7 % more, this 0.05 s for 6 % more; see
    ``bench/postproc.py``).
    """
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, mode="w", allowZip64=True) as archive:
        for name, value in arrays.items():
            array = np.asanyarray(value)
            member = io.BytesIO()
            np.lib.format.write_array(member, array, allow_pickle=False)
            content = member.getvalue()
            method = zipfile.ZIP_DEFLATED
            if len(content) >= NPZ_SAMPLE_BYTES:
                sample = content[-NPZ_SAMPLE_BYTES:]  # the data's end: no header
                if len(zlib.compress(sample, NPZ_LEVEL)) > NPZ_STORE_ABOVE * len(sample):
                    method = zipfile.ZIP_STORED
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = method
            info.external_attr = 0o600 << 16  # as numpy's members
            archive.writestr(info, content, compress_type=method, compresslevel=NPZ_LEVEL)
    return buf.getvalue()
