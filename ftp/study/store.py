"""The resume store: which points of a study are done, by a content hash.

A point is done when ``DIR/<id>/point.json`` exists and holds the point's
key: the SHA-256 of its task document (:func:`ftp.results.task_document`:
robot file named absolutely, every setting filled in), of its robot as URDF
text (a xacro file expanded with its includes and arguments) and of the
planner version (:data:`PLANNER_VERSION`), and when the files it lists are
the ones present: it records the digest of the point's ``manifest.json``
(a result another ``ftp plan --out DIR/<id>`` wrote there since is not the
point's). ``point.json`` is written last, in the same atomic set as the
point's result files (:func:`ftp.io.write_files`), so a point whose files
are not all there is not done, and a changed task, robot or planner is
planned again.

The store deletes and overwrites only what ``ftp`` wrote: the names its own
records list (``point.json``'s ``files``, the point's ``manifest.json``)
and the index files of a result. Before a new set is written, a pending
``point.json`` lists the old files and the new, so that a run killed half
way leaves a record of every file it may have moved in. A point's
directory is refused (:class:`~ftp.exceptions.FtpError`, before any work)
when it is a symbolic link or not a directory, when it holds files but no
record of ``ftp``'s, when a result file's name there is not listed by one,
or when one of ``ftp``'s names is not a regular file (a FIFO, a link: ``ftp``
writes none). Records are read with :func:`read_regular`: no link followed,
never blocking, regular files only, the size capped before reading, JSON
nesting bounded; a damaged ``point.json`` (too large, not JSON, too deep,
not a record) counts as not done, as an interrupted write does, and is
replaced.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

from ..bounded import parse_json
from ..exceptions import FtpError, ResultFileError
from ..io import LOCK_NAME, dir_lock, json_bytes, sha256_hex, write_file, write_files
from ..task import Task
from .point import PointOutcome, PointRow

__all__ = [
    "MAX_POINT_BYTES",
    "PLANNER_VERSION",
    "POINT_DIR",
    "POINT_FILE",
    "PointDir",
    "PointStore",
    "is_temporary",
    "point_key",
    "read_regular",
]

#: Part of every point's key: bump the suffix when the planner's results change
#: without a version change, so that old points are planned again.
PLANNER_VERSION = f"ftp {version('ftp')} / study 1"
#: A point's completion record, written last into its directory.
POINT_FILE = "point.json"
#: Largest ``point.json`` read [bytes] (a record is a few hundred).
MAX_POINT_BYTES = 1 << 20
#: The name of a point's directory (``p007``).
POINT_DIR = re.compile(r"p[0-9]+")
_READ_CHUNK_BYTES = 1 << 20
#: Prefixes of the temporary names ftp's writers use (:mod:`ftp.io`): left by a kill.
_TEMPORARY_PREFIXES = (".ftp-staging-", f".{POINT_FILE}.", ".sweep.csv.", ".map.png.")


def is_temporary(name: str) -> bool:
    """Whether ``name`` is a temporary file or directory of ftp's writers."""
    return name.startswith(_TEMPORARY_PREFIXES)


def _kind(mode: int) -> str:
    """What kind of file ``mode`` (``lstat``'s) says, for a message."""
    kinds = (
        (stat.S_ISREG, "a regular file"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISSOCK, "a socket"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
    )
    return next((what for test, what in kinds if test(mode)), "of an unknown kind")


def read_regular(path: str | Path, limit: int, follow: bool = False, head: bool = False) -> bytes:
    """The bytes of a regular file, read without blocking and at most ``limit`` of them.

    The file is opened with ``O_NONBLOCK`` (a FIFO cannot hang the open)
    and, unless ``follow``, ``O_NOFOLLOW`` (a symbolic link is refused); what
    was opened must be a regular file (``fstat``), and its size is checked
    before it is read.

    Args:
        path: The file.
        limit: Largest size accepted [bytes].
        follow: Follow a symbolic link (a file the user named).
        head: Return the first ``limit`` bytes of a larger file instead of
            refusing it.

    Raises:
        ResultFileError: If it is a link, not a regular file, larger than
            ``limit`` (unless ``head``), or cannot be read.
    """
    flags = os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC | (0 if follow else os.O_NOFOLLOW)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if exc.errno == errno.ELOOP and not follow:
            raise ResultFileError(path, "is a symbolic link (not followed)") from None
        raise ResultFileError(path, f"cannot read it: {exc.strerror or exc}") from None
    try:
        status = os.fstat(fd)
        mode, size = status.st_mode, status.st_size
        if not stat.S_ISREG(mode):
            raise ResultFileError(path, f"is {_kind(mode)}, not a regular file")
        if size > limit and not head:
            raise ResultFileError(path, f"{size} bytes, more than the {limit} allowed")
        chunks = []
        left = limit if head else limit + 1
        while left > 0:
            chunk = os.read(fd, min(left, _READ_CHUNK_BYTES))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise ResultFileError(path, f"cannot read it: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > limit:  # it grew since fstat
        raise ResultFileError(path, f"more than the {limit} bytes allowed")
    return data


def point_key(task: Task, urdf_text: str | None) -> str:
    """The content hash of a point: task document, robot as URDF text, planner version.

    Args:
        task: The point's task.
        urdf_text: Its robot as URDF text (:func:`ftp.model.task_robot.robot_text`:
            a xacro file's includes and arguments expanded), or ``None`` for
            an example-robot-data model (named by the task document).
    """
    from ..results import task_document

    robot_digest = None if urdf_text is None else sha256_hex(urdf_text.encode())
    text = json.dumps(
        {"task": task_document(task), "robot": robot_digest, "planner": PLANNER_VERSION},
        sort_keys=True,
        default=str,
    )
    return sha256_hex(text.encode())


@dataclass(frozen=True)
class PointDir:
    """What a point's directory holds, as the store sees it.

    Attributes:
        entries: The names in it (ftp's lock and temporary names left out).
        owned: The names ftp wrote there (or may have): its index files and
            what ``point.json`` and ``manifest.json`` list.
        record: ``point.json`` parsed, or ``None`` (absent or damaged).
        manifest: The SHA-256 of ``manifest.json``; ``None`` when there is
            none, ``""`` when it cannot be read.
    """

    entries: frozenset[str] = frozenset()
    owned: frozenset[str] = frozenset()
    record: dict[str, Any] | None = None
    manifest: str | None = None


def _mode(path: Path) -> int:
    """``lstat``'s mode of ``path`` (0 when it has gone meanwhile)."""
    try:
        return os.lstat(path).st_mode
    except FileNotFoundError:
        return 0


def _listed(value: Any) -> set[str]:
    """The plain file names of a record's list (or a manifest's table) of files."""
    if not isinstance(value, (list, dict)):
        return set()
    return {n for n in value if isinstance(n, str) and n == Path(n).name and n not in ("", "..")}


class PointStore:
    """The point directories of a study's result directory.

    Args:
        out: The study's result directory (``DIR``).
    """

    def __init__(self, out: str | Path) -> None:
        self.out = Path(out)

    def inspect(self, point_id: str) -> PointDir:
        """What ``DIR/<point_id>`` holds; refused when ftp may not write it.

        Raises:
            FtpError: Naming the directory or file: a symbolic link, not a
                directory, files but no record of ftp's, a result file's
                name no record lists, one of ftp's names that is not a
                regular file.
        """
        from ..results import MANIFEST, MANIFEST_MAX_BYTES, PLAN_FILES, VERIFY_FILES

        directory = self.out / point_id
        try:
            mode = os.lstat(directory).st_mode
        except FileNotFoundError:
            return PointDir()
        except OSError as exc:
            raise FtpError(f"{directory}: cannot be read ({exc.strerror or exc})") from None
        if not stat.S_ISDIR(mode):
            target = f" (to {os.readlink(directory)})" if stat.S_ISLNK(mode) else ""
            raise FtpError(
                f"{directory}: is {_kind(mode)}{target}, not a point's directory; ftp follows no "
                "link out of its result directory (valid: remove it, or another --out)"
            )
        entries = frozenset(
            n for n in os.listdir(directory) if n != LOCK_NAME and not is_temporary(n)
        )
        if not entries:
            return PointDir()
        index = (POINT_FILE, MANIFEST, *VERIFY_FILES)
        for name in sorted(entries & {*index, *PLAN_FILES}):
            name_mode = _mode(directory / name)
            if not stat.S_ISREG(name_mode):
                raise FtpError(
                    f"{directory / name}: is {_kind(name_mode)}; ftp writes only regular files "
                    "and replaces none of another kind (valid: remove it)"
                )
        if POINT_FILE not in entries and MANIFEST not in entries:
            shown = ", ".join(sorted(entries)[:3]) + (", ..." if len(entries) > 3 else "")
            raise FtpError(
                f"{directory}: holds files ftp did not write ({shown}) and no {POINT_FILE} or "
                f"{MANIFEST} of its own (valid: an empty directory, or one ftp wrote)"
            )
        record = None
        if POINT_FILE in entries:
            try:
                doc = parse_json(
                    directory / POINT_FILE, read_regular(directory / POINT_FILE, MAX_POINT_BYTES)
                )
                record = doc if isinstance(doc, dict) else None
            except ResultFileError:  # damaged: not done, replaced
                record = None
        manifest = None
        listed: set[str] = set()
        if MANIFEST in entries:
            try:
                data = read_regular(directory / MANIFEST, MANIFEST_MAX_BYTES)
                manifest = sha256_hex(data)
                doc = parse_json(directory / MANIFEST, data)
                listed = _listed(doc.get("files")) if isinstance(doc, dict) else set()
            except ResultFileError:
                manifest = ""
        owned = frozenset({*index, *listed, *_listed((record or {}).get("files"))})
        foreign = sorted(entries & set(PLAN_FILES) - owned)
        if foreign:
            raise FtpError(
                f"{directory / foreign[0]}: not written by ftp (neither {POINT_FILE} nor "
                f"{MANIFEST} lists it), and a point's result would replace it (valid: move it away)"
            )
        return PointDir(entries, owned, record, manifest)

    def done(self, point_id: str, key: str) -> PointRow | None:
        """The row recorded for ``point_id`` if it was planned with ``key``, else ``None``.

        The record must be complete (not pending), of this key, of the
        ``manifest.json`` present (or of none), and every file it lists
        present.

        Raises:
            FtpError: If the point's directory is refused (:meth:`inspect`).
        """
        state = self.inspect(point_id)
        record = state.record
        if record is None or record.get("key") != key or record.get("pending", False):
            return None
        files = record.get("files")
        if (
            "manifest" not in record
            or record["manifest"] != state.manifest
            or not isinstance(files, list)
            or not set(files) <= state.entries
        ):
            return None
        try:
            return PointRow.from_record(record.get("row"))
        except ValueError:  # not done: planned again
            return None

    def record(
        self, point_id: str, key: str, values: dict[str, Any], outcome: PointOutcome
    ) -> None:
        """Write the point's files, then its completion record, as one atomic set.

        Files of an earlier result here that the new set does not hold are
        removed first (the old index first of all), but only those ftp
        wrote (:meth:`inspect`); a pending record listing the old and the
        new names is written before anything is replaced.

        Raises:
            FtpError: If the point's directory is refused (:meth:`inspect`).
        """
        from ..results import MANIFEST

        self.inspect(point_id)  # no link followed by the lock, nothing created through one
        directory = self.out / point_id
        with dir_lock(directory):
            state = self.inspect(point_id)  # as it is now that no other writer is in
            new = [*outcome.files, POINT_FILE]
            present = state.entries & state.owned
            stale = sorted(
                n
                for n in present
                if n not in new
                and n not in ("verify.json", MANIFEST)
                and stat.S_ISREG(_mode(directory / n))  # never a directory a record names
            )
            write_file(
                directory / POINT_FILE,
                json_bytes({"pending": True, "files": sorted({*present, *new})}),
            )
            manifest = outcome.files.get(MANIFEST)
            record = {
                "key": key,
                "planner": PLANNER_VERSION,
                "values": values,
                "files": new,
                "manifest": None if manifest is None else sha256_hex(manifest),
                "row": outcome.row.record(),
            }
            files = {**outcome.files, POINT_FILE: json_bytes(record)}
            write_files(directory, files, remove=["verify.json", MANIFEST, *stale])
