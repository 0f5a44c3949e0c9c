"""Reading files that may be hostile: sizes, nesting and arrays checked before they are read.

A result directory can be copied, edited or made by hand, and its
``manifest.json`` with it: digests say whether a file changed, not whether it
is safe to read. Everything here bounds what a file can cost before the cost
is paid:

* :func:`read_in_dir` is the one way a file of a result directory is read:
  opened relative to the directory with ``O_NOFOLLOW`` (a symbolic link is
  refused, never followed), a regular file only (a FIFO, device or directory
  is refused without blocking), its size checked before any byte is read, the
  read stopped after the limit all the same. Its name must be a plain name
  (:func:`is_plain_name`). :func:`entry_exists` says whether a name is there
  (a link counts, it is not followed).
* :func:`read_bounded` reads a file the user named (a link there is the
  user's own) with the same size and regular-file checks.
* :func:`parse_json` parses JSON and refuses nesting deeper than
  :data:`MAX_JSON_DEPTH` (and the parser's own ``RecursionError``).
* :func:`read_npz` opens an ``.npz`` archive with :mod:`zipfile` and, for
  every member, checks its declared uncompressed size and its ``.npy`` header
  (a plain numeric, bool or text dtype, never object or pickle; the shape
  against an :class:`ArraySpec`) before any data is inflated; the data is
  then read with a bounded reader, never by :func:`numpy.load`.

Every refusal is a :class:`~ftp.exceptions.ResultFileError` naming the file
(and the member).
"""

from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import stat
import zipfile
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .exceptions import ResultFileError
from .tables import nesting_depth

__all__ = [
    "MAX_JSON_DEPTH",
    "MAX_NPY_HEADER_BYTES",
    "MAX_NPZ_MEMBER_BYTES",
    "ArraySpec",
    "OpenFile",
    "is_plain_name",
    "entry_exists",
    "open_in_dir",
    "read_open",
    "read_in_dir",
    "read_bounded",
    "parse_json",
    "read_npz",
]

#: Deepest nesting of lists and objects :func:`parse_json` accepts.
MAX_JSON_DEPTH = 64
#: Largest ``.npy`` header accepted [bytes] (numpy writes 128 or so).
MAX_NPY_HEADER_BYTES = 4096
#: Absolute cap on one ``.npz`` member's uncompressed size [bytes], whatever its spec allows.
MAX_NPZ_MEMBER_BYTES = 1 << 30
_READ_CHUNK_BYTES = 1 << 20
_NPY_MAGIC = b"\x93NUMPY"


def is_plain_name(name: str) -> bool:
    """Whether ``name`` names an entry of a directory itself: no separator, not ``.`` or ``..``."""
    if not isinstance(name, str) or name in ("", ".", "..") or "/" in name or "\0" in name:
        return False
    try:
        return len(os.fsencode(name)) <= 255
    except UnicodeError:  # a lone surrogate: no file system name
        return False


def _kind(mode: int) -> str:
    """What a non-regular file is, for a message."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


class OpenFile(NamedTuple):
    """A regular file opened for reading (:func:`open_in_dir`).

    Attributes:
        path: Its path, for messages.
        fd: The open descriptor (closed when the ``with`` block ends).
        size: Its size when it was opened [bytes].
    """

    path: Path
    fd: int
    size: int


def _checked(fd: int, path: Path) -> OpenFile:
    """``fd`` as an :class:`OpenFile` if it is a regular file."""
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        raise ResultFileError(path, f"is {_kind(info.st_mode)}, not a regular file")
    return OpenFile(path, fd, info.st_size)


def read_open(file: OpenFile, limit: int, what: str) -> bytes:
    """At most ``limit`` bytes of an open regular file, its size checked before reading.

    Raises:
        ResultFileError: If it is (or grows) larger than ``limit``, or cannot be read.
    """
    if file.size > limit:
        raise ResultFileError(file.path, f"{file.size} bytes, more than the {limit} {what} allows")
    parts = []
    left = limit + 1
    try:
        while left > 0:
            chunk = os.read(file.fd, min(left, _READ_CHUNK_BYTES))
            if not chunk:
                break
            parts.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise ResultFileError(file.path, f"cannot read it: {exc.strerror or exc}") from None
    data = b"".join(parts)
    if len(data) > limit:
        raise ResultFileError(file.path, f"more than the {limit} bytes {what} allows")
    return data


_READ_FLAGS = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC


@contextlib.contextmanager
def open_in_dir(directory: str | Path, name: str, missing: str = "missing") -> Iterator[OpenFile]:
    """Open the regular file ``directory/name`` for the ``with`` block, never through a link.

    The file is opened relative to the directory (``openat``) with
    ``O_NOFOLLOW`` and ``O_NONBLOCK``: a link is refused, whatever it points
    to (a dangling one too); a FIFO, device, socket or directory is refused
    without waiting on it.

    Args:
        directory: The directory (the user named it: the path itself may be a link).
        name: A plain file name (:func:`is_plain_name`).
        missing: The reason given when there is no such entry.

    Raises:
        ResultFileError: Naming ``directory/name``: not a plain name, missing,
            a link, not a regular file, or unreadable. Nothing of the file's
            content is in the message.
    """
    path = Path(directory) / name
    if not is_plain_name(name):
        raise ResultFileError(path, "not a plain file name of this directory")
    try:
        dir_fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise ResultFileError(directory, f"cannot open the directory: {reason}") from None
    try:
        fd = os.open(name, _READ_FLAGS | os.O_NOFOLLOW, dir_fd=dir_fd)
    except FileNotFoundError:
        raise ResultFileError(path, missing) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise ResultFileError(
                path, "is a symbolic link; links in a result directory are not followed"
            ) from None
        raise ResultFileError(path, f"cannot read it: {exc.strerror or exc}") from None
    finally:
        os.close(dir_fd)
    try:
        yield _checked(fd, path)
    finally:
        os.close(fd)


def read_in_dir(
    directory: str | Path, name: str, limit: int, what: str, missing: str = "missing"
) -> bytes:
    """The bytes of the regular file ``directory/name`` (:func:`open_in_dir`), size-capped.

    The size is checked before reading and the read stops one byte past ``limit``.

    Args:
        directory: The directory.
        name: A plain file name.
        limit: Largest size accepted [bytes].
        what: What sets the limit, for the message.
        missing: The reason given when there is no such entry.

    Raises:
        ResultFileError: As :func:`open_in_dir`, or if the file is larger than ``limit``.
    """
    with open_in_dir(directory, name, missing) as file:
        return read_open(file, limit, what)


def entry_exists(directory: str | Path, name: str) -> bool:
    """Whether ``directory`` has an entry ``name`` of any kind (a link is not followed)."""
    try:
        os.lstat(Path(directory) / name)
    except (OSError, ValueError):
        return False
    return True


def read_bounded(path: str | Path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, refused when there are more than ``limit``.

    For a file the user named (a task's SRDF); a result directory's own files
    are read with :func:`read_in_dir`. The file is opened without blocking and
    must be a regular file; its size is checked before reading, and the read
    stops one byte past the limit (a file that grows meanwhile is refused too).

    Args:
        path: The file.
        limit: Largest size accepted [bytes].
        what: What sets the limit, for the message (``"a manifest"``).

    Raises:
        ResultFileError: If the file is larger, not a regular file, or cannot be read.
    """
    path = Path(path)
    try:
        fd = os.open(path, _READ_FLAGS)
    except OSError as exc:
        raise ResultFileError(path, f"cannot read it: {exc.strerror or exc}") from None
    try:
        return read_open(_checked(fd, path), limit, what)
    finally:
        os.close(fd)


def parse_json(path: str | Path, data: bytes) -> Any:
    """JSON of a file whose bytes were read (bounded) already.

    Raises:
        ResultFileError: If it is not UTF-8 JSON, or nests lists and objects
            deeper than :data:`MAX_JSON_DEPTH`.
    """
    try:
        doc = json.loads(data)
    except RecursionError:
        raise ResultFileError(path, f"nested deeper than {MAX_JSON_DEPTH} levels") from None
    except ValueError as exc:  # JSONDecodeError, UnicodeDecodeError, a too long integer
        raise ResultFileError(path, f"not JSON: {exc}") from None
    if nesting_depth(doc, MAX_JSON_DEPTH) > MAX_JSON_DEPTH:
        raise ResultFileError(path, f"nested deeper than {MAX_JSON_DEPTH} levels")
    return doc


@dataclass(frozen=True)
class ArraySpec:
    """What one member of an ``.npz`` archive may be.

    Attributes:
        kinds: The dtype kinds accepted (``"f"`` float, ``"iu"`` integers,
            ``"b"`` bool, ``"U"`` text).
        max_elements: Most elements (product of the shape) accepted.
        ndim: The number of dimensions, or ``None`` for any.
        columns: The size of the last axis, or ``None`` for any.
        max_itemsize: Largest item size [bytes] (for text: 4 per character).
    """

    kinds: str
    max_elements: int
    ndim: int | None = None
    columns: int | None = None
    max_itemsize: int = 8


def _header(fh: Any, declared: int) -> tuple[np.dtype[Any], tuple[int, ...], bool, int]:
    """dtype, shape, Fortran order and size [bytes] of the ``.npy`` header at ``fh``."""
    head = fh.read(10)
    if len(head) < 10 or head[:6] != _NPY_MAGIC:
        raise ValueError("not a .npy array")
    version = (head[6], head[7])
    if version == (1, 0):
        length = int.from_bytes(head[8:10], "little")
        prefix = head
    elif version in ((2, 0), (3, 0)):
        prefix = head + fh.read(2)
        length = int.from_bytes(prefix[8:12], "little")
    else:
        raise ValueError(f".npy format version {version[0]}.{version[1]} (valid: 1.0, 2.0, 3.0)")
    if length > MAX_NPY_HEADER_BYTES or len(prefix) + length > declared:
        raise ValueError(f"a .npy header of {length} bytes")
    text = fh.read(length)
    if len(text) != length:
        raise ValueError("the .npy header is cut short")
    buffer = io.BytesIO(prefix + text)
    np.lib.format.read_magic(buffer)
    reader = np.lib.format.read_array_header_1_0
    if version != (1, 0):
        reader = np.lib.format.read_array_header_2_0
    shape, fortran, dtype = reader(buffer, max_header_size=MAX_NPY_HEADER_BYTES)
    return dtype, tuple(shape), bool(fortran), len(prefix) + length


def _check_array(
    dtype: np.dtype[Any], shape: tuple[int, ...], spec: ArraySpec
) -> tuple[str | None, int]:
    """What is wrong with a header against its spec (or ``None``), and its data size [bytes]."""
    if dtype.hasobject or dtype.fields is not None or dtype.subdtype is not None:
        return f"dtype {dtype.str!r} (valid: plain {spec.kinds!r} kinds, no objects)", 0
    if dtype.kind not in spec.kinds or not 0 < dtype.itemsize <= spec.max_itemsize:
        return f"dtype {dtype.str!r} (valid kinds: {', '.join(spec.kinds)})", 0
    if not all(isinstance(s, int) and s >= 0 for s in shape):
        return f"shape {shape}", 0
    if spec.ndim is not None and len(shape) != spec.ndim:
        return f"shape {shape}, expected {spec.ndim} dimensions", 0
    if spec.columns is not None and (not shape or shape[-1] != spec.columns):
        return f"shape {shape}, expected {spec.columns} columns", 0
    elements = math.prod(shape)
    if elements > spec.max_elements:
        return f"shape {shape}: {elements} elements, more than the {spec.max_elements} allowed", 0
    return None, elements * dtype.itemsize


def _read_exactly(fh: Any, size: int) -> bytes:
    """``size`` bytes from ``fh`` in chunks; one byte more if the stream has more."""
    parts = []
    left = size + 1
    while left > 0:
        chunk = fh.read(min(left, _READ_CHUNK_BYTES))
        if not chunk:
            break
        parts.append(chunk)
        left -= len(chunk)
    return b"".join(parts)


def read_npz(
    path: str | Path,
    data: bytes,
    specs: Mapping[str, ArraySpec],
    required: Collection[str] = (),
    read: Collection[str] | None = None,
) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` archive (its bytes read already), checked member by member.

    Every member is checked before any of its data is inflated: its name
    must be ``<key>.npy`` for a key of ``specs``, its declared uncompressed
    size at most what its spec allows (and :data:`MAX_NPZ_MEMBER_BYTES`),
    its ``.npy`` header a plain dtype and shape the spec allows, and the
    declared size exactly the header's. The data of the members in ``read``
    is then read, never more than the header describes.

    Args:
        path: The archive's file, for messages.
        data: Its bytes.
        specs: Member key (no ``.npy``) -> what it may be.
        required: Keys that must be present.
        read: Keys whose data is returned (default: every member).

    Returns:
        Key -> array, for the members read.

    Raises:
        ResultFileError: Naming the file and member, if any check fails.
    """
    valid = ", ".join(sorted(specs))
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, ValueError, OSError, EOFError) as exc:
        raise ResultFileError(path, f"not an .npz archive: {exc}") from None
    out: dict[str, np.ndarray] = {}
    seen: set[str] = set()
    with archive:
        for info in archive.infolist():
            name = info.filename
            key = name.removesuffix(".npy")
            where = f"member {name!r}"
            if not name.endswith(".npy") or key not in specs:
                raise ResultFileError(path, f"unexpected {where}", sorted(specs))
            if key in seen:
                raise ResultFileError(path, f"{where} appears twice")
            seen.add(key)
            spec = specs[key]
            limit = min(
                MAX_NPZ_MEMBER_BYTES,
                MAX_NPY_HEADER_BYTES + 12 + spec.max_elements * spec.max_itemsize,
            )
            if info.file_size > limit:
                raise ResultFileError(
                    path,
                    f"{where} declares {info.file_size} bytes uncompressed, more than the "
                    f"{limit} this plan allows",
                )
            if info.flag_bits & 0x1:
                raise ResultFileError(path, f"{where} is encrypted")
            try:
                with archive.open(info) as fh:
                    dtype, shape, fortran, header_bytes = _header(fh, info.file_size)
                    wrong, size = _check_array(dtype, shape, spec)
                    if wrong is not None:
                        raise ResultFileError(path, f"{where}: {wrong}")
                    if info.file_size != header_bytes + size:
                        raise ResultFileError(
                            path,
                            f"{where} declares {info.file_size} bytes, its header describes "
                            f"{header_bytes + size}",
                        )
                    if read is not None and key not in read:
                        continue
                    body = _read_exactly(fh, size)
            except ResultFileError:
                raise
            except (
                ValueError,
                SyntaxError,
                TypeError,
                KeyError,
                OverflowError,
                MemoryError,
                RecursionError,
                EOFError,
                OSError,
                NotImplementedError,
                RuntimeError,
                zipfile.BadZipFile,
            ) as exc:
                raise ResultFileError(path, f"{where}: cannot read it: {exc}") from None
            if len(body) != size:
                raise ResultFileError(
                    path, f"{where}: {len(body)} bytes of data, its header describes {size}"
                )
            try:
                if dtype.kind == "b":
                    flat = np.frombuffer(body, dtype=np.uint8) != 0
                else:
                    flat = np.frombuffer(body, dtype=dtype).copy()
                out[key] = flat.reshape(shape, order="F" if fortran else "C")
            except (ValueError, TypeError) as exc:  # e.g. a zero item size, an empty shape
                raise ResultFileError(path, f"{where}: cannot read it: {exc}") from None
    missing = [k for k in required if k not in seen]
    if missing:
        raise ResultFileError(path, f"no member {missing[0] + '.npy'!r} (valid: {valid})")
    return out
