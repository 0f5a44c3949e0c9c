"""Writing a plan's result files into a directory as one set, over nothing ftp did not write.

:func:`save_plan` writes the files of :func:`ftp.results.plan_files` with
:func:`write_plan_files`: under :func:`ftp.io.dir_lock`, it removes
``verify.json`` and then ``manifest.json`` before it moves any new file in,
and moves the new manifest in last; a reader that finds a manifest therefore
finds the files it describes (or a digest that does not match).

What it may remove or replace is decided first, from ftp's own index files
(:func:`ownership`), and everything is checked before anything is removed:

* a directory that is not empty (beside ftp's lock and staging directories)
  and holds no ftp result is refused;
* in one that does, the writer removes or replaces only the names its
  ``manifest.json`` lists (names of a plan only, :data:`~ftp.results.names.LISTED_NAMES`),
  the verification files, and the names an interrupted write of ftp's own
  was writing (:func:`ftp.io.interrupted_names`); a file of another name, or
  one of a plan's names that no index lists, is left alone, and a new file
  that would replace such a file is refused.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

from ..bounded import entry_exists
from ..exceptions import FtpError
from ..io import LOCK_NAME, check_out_dir, dir_lock, interrupted_names, staging_dirs, write_files
from ..planner import Plan
from ..tables import shown
from .document import plan_files
from .manifest import read_manifest
from .names import MANIFEST, RESULT_NAMES, VERIFY_FILES

__all__ = ["Ownership", "ownership", "check_result_dir", "save_plan", "write_plan_files"]


class Ownership(NamedTuple):
    """What of a directory ftp wrote, by its own index files.

    Attributes:
        holds_result: It holds an ftp result: a ``manifest.json`` or
            ``verify.json``, or what an interrupted write of ftp's left.
        owned: Names ftp may remove or replace there.
        entries: Every entry but ftp's lock file and staging directories, sorted.
        manifest_error: Why the ``manifest.json`` there cannot be read, or
            ``None`` (none there, or a valid one).
    """

    holds_result: bool
    owned: frozenset[str]
    entries: tuple[str, ...]
    manifest_error: str | None = None


def _entries(out: Path) -> tuple[str, ...]:
    """The names in ``out`` but ftp's lock file and staging directories (none if missing)."""
    try:
        names = os.listdir(out)
    except FileNotFoundError:
        return ()
    except OSError as exc:
        raise FtpError(f"{out}: cannot list the directory: {exc.strerror or exc}") from None
    ftp_own = {LOCK_NAME, *staging_dirs(out)}
    return tuple(sorted(n for n in names if n not in ftp_own))


def ownership(out: str | Path) -> Ownership:
    """What ftp wrote in ``out``: from its manifest, its verification and its staging markers.

    A manifest that cannot be read (malformed, a link, a name outside a
    plan's) lists nothing: the files it would list are not taken for ftp's,
    and why is kept (:attr:`Ownership.manifest_error`).
    """
    out = Path(out)
    entries = _entries(out)
    owned: set[str] = set()
    interrupted = interrupted_names(out) & RESULT_NAMES
    owned |= interrupted
    holds = bool(interrupted) or any(entry_exists(out, n) for n in (MANIFEST, "verify.json"))
    error = None
    if holds:
        owned |= {MANIFEST, *VERIFY_FILES}  # the index files and the verification's own
    if entry_exists(out, MANIFEST):
        try:
            owned |= set(read_manifest(out).files)
        except FtpError as exc:
            error = str(exc)
    return Ownership(holds, frozenset(owned), entries, error)


def _check_writable(out: Path, found: Ownership, option: str) -> None:
    """Refuse a directory that is not empty and holds no ftp result, or whose manifest is bad."""
    if found.entries and not found.holds_result:
        raise FtpError(
            f"{option}{out}: is not empty and holds no ftp result (it has "
            f"{shown(found.entries[0])}{' and more' if len(found.entries) > 1 else ''}); "
            "ftp writes a result only into a new or empty directory or over its own result "
            "(valid: a new directory)"
        )
    if found.manifest_error is not None:
        raise FtpError(
            f"{option}{out}: holds a result whose index cannot be read, so ftp cannot tell "
            f"which files it wrote ({found.manifest_error}); nothing was removed (valid: a new "
            "directory, or this one emptied)"
        )


def check_result_dir(path: str | Path, option: str = "--out") -> Path:
    """Check that ``path`` can take a plan's result, before any work (``ftp plan --out``).

    :func:`ftp.io.check_out_dir`, and the directory, if it exists, is empty or
    holds an ftp result (:func:`ownership`).

    Raises:
        FtpError: Naming ``option`` and the path.
    """
    path = check_out_dir(path, option)
    _check_writable(path, ownership(path), f"{option} ")
    return path


def write_plan_files(files: dict[str, bytes], out_dir: str | Path) -> list[Path]:
    """Write the files of a plan (:func:`ftp.results.plan_files`) into ``out_dir`` as one set.

    The verification files of an earlier plan and the files its manifest
    lists that this set does not hold are removed before the first new file
    is moved in; the files are moved in in their order (``manifest.json``
    last). Everything is checked before anything is removed (see the module).

    Returns:
        The files written.

    Raises:
        FtpError: If ``out_dir`` is not empty and holds no ftp result, or a
            new file would replace one ftp did not write (or a directory).
        ResultBusy: If another process is writing ``out_dir``.
    """
    with dir_lock(out_dir) as out:
        found = ownership(out)
        _check_writable(out, found, "")
        present = set(found.entries)
        for name in files:
            if name in present and name not in found.owned:
                raise FtpError(
                    f"{out / name}: was not written by ftp ({MANIFEST} does not list it); "
                    "ftp replaces only its own files (move it away, or choose another directory)"
                )
        stale = sorted(
            name
            for name in found.owned & present
            if name not in files and name not in ("verify.json", MANIFEST)
        )
        first = [name for name in ("verify.json", MANIFEST) if name in present]
        # the certificate first, then the index: no reader sees either beside new files
        return write_files(out, files, remove=[*first, *stale])


def save_plan(plan: Plan, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write the plan's result files into ``out_dir`` as one set.

    Files: ``trajectory.csv`` (when one was found), ``summary.json``,
    ``plan.npz``, ``task.json``, ``robot.urdf``, the PNG figures and, last,
    ``manifest.json`` with the digest of each (:func:`ftp.results.plan_files`).
    The verification files of an earlier plan and its files this plan does
    not write are removed before the first new file is moved in.

    Returns:
        The files written.

    Raises:
        FtpError: As :func:`write_plan_files`.
        ResultBusy: If another process is writing ``out_dir``.
    """
    return write_plan_files(plan_files(plan, figures=figures), out_dir)
