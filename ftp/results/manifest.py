"""``manifest.json``: the index of a result directory, each file's SHA-256 and size.

::

    {"format": "ftp-result/1",
     "files": {"plan.npz": {"sha256": "<64 hex>", "bytes": 12345}, ...}}

:func:`manifest_bytes` makes it for a set of files; :func:`read_manifest`
reads it back, checked, and :func:`read_listed` reads a file it lists,
bounded and checked against its size and digest.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple, cast

from ..bounded import parse_json, read_bounded
from ..exceptions import FtpError, ResultFileError
from ..io import json_bytes, sha256_hex
from .limits import MANIFEST_MAX_BYTES

__all__ = [
    "MANIFEST",
    "MANIFEST_FORMAT",
    "Manifest",
    "manifest_bytes",
    "listed_files",
    "read_manifest",
    "check_digest",
    "read_listed",
]

MANIFEST = "manifest.json"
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


def listed_files(out: Path) -> list[str]:
    """The plain file names an earlier manifest here lists (best effort)."""
    try:
        doc = parse_json(out / MANIFEST, read_bounded(out / MANIFEST, MANIFEST_MAX_BYTES, ""))
        listed = doc["files"]
        return [n for n in listed if isinstance(n, str) and n == Path(n).name]
    except (FtpError, KeyError, TypeError):
        return []


def read_manifest(out: Path) -> Manifest:
    """The files ``manifest.json`` lists and the manifest's own digest.

    Raises:
        FtpError: If the directory holds no plan, or its manifest is missing
            or malformed (a :class:`~ftp.exceptions.ResultFileError`).
    """
    path = out / MANIFEST
    if not path.is_file():
        if not (out / "plan.npz").is_file():
            raise FtpError(f"{out}: no plan.npz here (valid: a directory written by ftp plan)")
        raise ResultFileError(
            path,
            "missing: the directory was written by an older ftp or its writing was "
            "interrupted; plan again",
        )
    data = read_bounded(path, MANIFEST_MAX_BYTES, "a manifest")
    doc = parse_json(path, data)
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else None
        raise ResultFileError(path, f"format is {found!r}", [MANIFEST_FORMAT])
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

    Files larger than ``limit`` [bytes] are refused unread, whatever the
    manifest lists.

    Raises:
        ResultFileError: If the file is there but not listed, listed but
            missing, larger than ``limit`` or changed since planning.
    """
    path = out / name
    if name not in listed:
        if path.exists():
            raise ResultFileError(path, f"not listed in {MANIFEST}: not written with this plan")
        return None
    if not path.is_file():
        raise ResultFileError(path, f"missing (listed in {MANIFEST})")
    entry = listed[name]
    if entry["bytes"] > limit:
        raise ResultFileError(
            path, f"{MANIFEST} lists {entry['bytes']} bytes, more than the {limit} it may have"
        )
    size = path.stat().st_size
    if size != entry["bytes"]:
        raise ResultFileError(
            path,
            f"changed since it was planned ({size} bytes, {MANIFEST} lists {entry['bytes']}); "
            "plan again",
        )
    data = read_bounded(path, int(entry["bytes"]), f"size {MANIFEST} lists")
    check_digest(path, data, entry)
    return data
