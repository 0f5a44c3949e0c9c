"""``manifest.json``: the index of a result directory, each file's SHA-256 and size.

::

    {"format": "ftp-result/1",
     "files": {"plan.npz": {"sha256": "<64 hex>", "bytes": 12345}, ...}}

:func:`manifest_bytes` makes it for a set of files; :func:`read_manifest`
reads it back, checked (every name one of :data:`ftp.results.names.LISTED_NAMES`),
and :func:`read_listed` reads a file it lists, bounded and checked against
its size and digest before anything parses it. Every file is read with
:func:`ftp.bounded.read_in_dir`: relative to the directory, no link followed,
regular files only.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple, cast

from ..bounded import entry_exists, open_in_dir, parse_json, read_in_dir, read_open
from ..exceptions import FtpError, ResultFileError
from ..io import json_bytes, sha256_hex
from ..tables import shown
from .limits import MANIFEST_MAX_BYTES
from .names import LISTED_NAMES, MANIFEST

__all__ = [
    "MANIFEST",
    "MANIFEST_FORMAT",
    "Manifest",
    "manifest_bytes",
    "read_manifest",
    "check_digest",
    "read_listed",
]

MANIFEST_FORMAT = "ftp-result/1"


class Manifest(NamedTuple):
    """A ``manifest.json`` read back.

    Attributes:
        files: File name -> ``{"sha256": hex, "bytes": size}``.
        sha256: SHA-256 of the manifest itself.
    """

    files: dict[str, dict[str, Any]]
    sha256: str


def manifest_bytes(files: Mapping[str, bytes]) -> bytes:
    """``manifest.json`` for a set of result files: each one's SHA-256 and size."""
    listed = {
        name: {"sha256": sha256_hex(content), "bytes": len(content)}
        for name, content in sorted(files.items())
    }
    return json_bytes({"format": MANIFEST_FORMAT, "files": listed})


def read_manifest(out: Path) -> Manifest:
    """The files ``manifest.json`` lists and the manifest's own digest.

    Raises:
        FtpError: If the directory holds no plan, or its manifest is missing,
            not a regular file, malformed or lists a name that is not a file
            of a plan (a :class:`~ftp.exceptions.ResultFileError`).
    """
    path = out / MANIFEST
    if not entry_exists(out, MANIFEST):
        if not entry_exists(out, "plan.npz"):
            raise FtpError(f"{out}: no plan.npz here (valid: a directory written by ftp plan)")
        raise ResultFileError(
            path,
            "missing: the directory was written by an older ftp or its writing was "
            "interrupted; plan again",
        )
    data = read_in_dir(out, MANIFEST, MANIFEST_MAX_BYTES, "a manifest")
    doc = parse_json(path, data)
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise ResultFileError(path, f"format is {shown(found)}", [MANIFEST_FORMAT])
    listed = doc.get("files")
    ok = isinstance(listed, dict) and all(
        isinstance(entry, dict)
        and isinstance(entry.get("sha256"), str)
        and type(entry.get("bytes")) is int
        and entry["bytes"] >= 0
        for entry in listed.values()
    )
    if not ok:
        raise ResultFileError(path, "files must map each name to {sha256, bytes}")
    assert isinstance(listed, dict)
    for name in listed:
        if name not in LISTED_NAMES:
            raise ResultFileError(
                path, f"lists {shown(name)}, not a file of a plan", sorted(LISTED_NAMES)
            )
    return Manifest(cast(dict[str, dict[str, Any]], listed), sha256_hex(data))


def check_digest(path: Path, data: bytes, entry: Mapping[str, Any]) -> str:
    """The SHA-256 of a file's bytes, which must be the one its manifest entry lists.

    Raises:
        ResultFileError: If the digests differ (the file changed since planning).
    """
    digest = sha256_hex(data)
    if digest != entry["sha256"]:
        raise ResultFileError(
            path,
            f"changed since it was planned (SHA-256 {digest[:12]}..., manifest.json lists "
            f"{str(entry['sha256'])[:12]}...); plan again",
        )
    return digest


def read_listed(
    out: Path, name: str, listed: Mapping[str, Mapping[str, Any]], limit: int
) -> bytes | None:
    """A file the manifest lists, checked against its digest; ``None`` if not listed.

    The file is opened relative to ``out`` (no link followed, a regular file
    only); files larger than ``limit`` [bytes] are refused unread, whatever
    the manifest lists, and so is a size other than the one it lists. The
    bytes returned have passed their digest: parse them only now.

    Raises:
        ResultFileError: If the file is there but not listed, listed but
            missing, a link or not a regular file, larger than ``limit`` or
            changed since planning.
    """
    path = out / name
    if name not in listed:
        if entry_exists(out, name):
            raise ResultFileError(path, f"not listed in {MANIFEST}: not written with this plan")
        return None
    entry = listed[name]
    if entry["bytes"] > limit:
        raise ResultFileError(
            path, f"{MANIFEST} lists {entry['bytes']} bytes, more than the {limit} it may have"
        )
    with open_in_dir(out, name, missing=f"missing (listed in {MANIFEST})") as file:
        if file.size != entry["bytes"]:
            raise ResultFileError(
                path,
                f"changed since it was planned ({file.size} bytes, {MANIFEST} lists "
                f"{entry['bytes']}); plan again",
            )
        data = read_open(file, int(entry["bytes"]), f"size {MANIFEST} lists")
    check_digest(path, data, entry)
    return data
