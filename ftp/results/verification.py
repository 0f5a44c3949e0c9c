"""The verification files of a result directory: ``verify.json`` and its figures.

:func:`save_verification` writes ``verify.json`` (last) with the digests of
the manifest and of the trajectory verified, so :func:`load_verification` can
tell a verification of another plan; a reader of the plan removes such a
stale one (:func:`remove_stale_verification`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..bounded import entry_exists, parse_json, read_in_dir
from ..exceptions import FtpError, ResultFileError
from ..io import dir_lock, json_bytes, sha256_hex, write_files
from .limits import VERIFY_MAX_BYTES
from .manifest import read_manifest
from .names import MANIFEST, VERIFY_FILES

__all__ = [
    "VERIFY_FILES",
    "verification_of",
    "remove_stale_verification",
    "load_verification",
    "save_verification",
]


def verification_of(out: Path, manifest_digest: str) -> dict[str, Any] | None:
    """``verify.json`` if it verified the plan with this manifest and its figures are whole."""
    path = out / "verify.json"
    try:
        doc = parse_json(path, read_in_dir(out, "verify.json", VERIFY_MAX_BYTES, "a verification"))
    except FtpError:
        return None
    if not isinstance(doc, dict) or doc.get("manifest_sha256") != manifest_digest:
        return None
    figures = doc.get("figures")
    if not isinstance(figures, dict):
        return None
    for name, digest in figures.items():
        try:
            if name not in VERIFY_FILES or name == "verify.json":
                return None
            figure = read_in_dir(out, name, VERIFY_MAX_BYTES, "a verification figure")
            if sha256_hex(figure) != digest:
                return None
        except FtpError:
            return None
    return doc


def remove_stale_verification(out: Path, manifest_digest: str) -> None:
    """Remove the verification files if ``verify.json`` verified another plan (best effort)."""
    if entry_exists(out, "verify.json") and verification_of(out, manifest_digest) is None:
        for name in VERIFY_FILES:
            try:
                (out / name).unlink(missing_ok=True)
            except OSError:  # a directory we may only read: ignored all the same
                break


def load_verification(out_dir: str | Path) -> dict[str, Any] | None:
    """``verify.json`` of a result directory, if it verified the plan there now.

    Returns:
        The verification summary, or ``None`` when there is none, or it was
        written for another plan (its ``manifest_sha256`` or
        ``trajectory_sha256`` does not match), or a figure it lists changed.
    """
    out = Path(out_dir)
    try:
        listed, manifest_digest = read_manifest(out)
    except FtpError:
        return None
    doc = verification_of(out, manifest_digest)
    if doc is None:
        return None
    entry = listed.get("trajectory.csv")
    if entry is None or doc.get("trajectory_sha256") != entry["sha256"]:
        return None
    return doc


def save_verification(
    out_dir: str | Path,
    summary: Mapping[str, Any],
    figures: Mapping[str, bytes] | None = None,
    manifest_sha256: str | None = None,
) -> list[Path]:
    """Write ``verify.json`` and the verification figures as one set.

    ``verify.json`` gets ``manifest_sha256`` and ``trajectory_sha256`` (the
    digests of the plan and of the trajectory that was verified) and
    ``figures`` (name -> SHA-256); the earlier verification files are removed
    first and ``verify.json`` is moved in last.

    Args:
        out_dir: The result directory.
        summary: :meth:`ftp.execution.verification.Verification.summary`.
        figures: Figure name (one of :data:`VERIFY_FILES`) -> PNG bytes.
        manifest_sha256: The manifest digest of the plan that was verified
            (:attr:`ftp.results.SavedPlan.manifest_sha256`); ``None`` takes the one there.

    Raises:
        FtpError: If the directory holds no trajectory, or its plan changed
            since ``manifest_sha256`` was read.
        ResultBusy: If another process is writing the directory.
    """
    figures = dict(figures or {})
    unknown = [name for name in figures if name not in VERIFY_FILES[1:]]
    if unknown:
        raise FtpError(
            f"unknown verification figure {unknown[0]!r} (valid: {', '.join(VERIFY_FILES[1:])})"
        )
    with dir_lock(out_dir, create=False) as out:
        listed, digest = read_manifest(out)
        if manifest_sha256 is not None and digest != manifest_sha256:
            raise ResultFileError(
                out / MANIFEST, "changed while the plan was verified (planned again?); verify again"
            )
        if "trajectory.csv" not in listed:
            raise FtpError(f"{out}: the plan found no fault-tolerant trajectory to verify")
        doc = {
            **summary,
            "manifest_sha256": digest,
            "trajectory_sha256": listed["trajectory.csv"]["sha256"],
            "figures": {name: sha256_hex(content) for name, content in figures.items()},
        }
        files = {**figures, "verify.json": json_bytes(doc)}
        return write_files(out, files, remove=list(VERIFY_FILES))
