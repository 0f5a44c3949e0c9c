"""Writing results: every file appears whole or not at all.

All files of one result are first written into a staging directory beside the
destination, then moved into place with ``os.replace`` (atomic on POSIX), so a
crash or an error never leaves a half-written file under the result directory.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import FtpError

__all__ = ["write_file", "write_files", "csv_bytes", "json_bytes", "npz_bytes"]


def write_files(out_dir: str | Path, files: dict[str, bytes]) -> list[Path]:
    """Write ``{name: content}`` into ``out_dir`` atomically, file by file.

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".ftp-staging-", dir=out))
    written = []
    try:
        for name, content in files.items():
            (staging / name).write_bytes(content)
        for name in files:
            os.replace(staging / name, out / name)
            written.append(out / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return written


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
