"""Stale compiled kernels: numba's disk cache emptied when any kernel source changed.

numba keys each cached kernel on the file that defines it, not on the files
of the helpers it inlines from other modules (numba issue #1833): after an
edit of :func:`~ftp.kernels.chain.chain_one`, say, the cached
:func:`~ftp.kernels.alternate.alternate_kernel` would still run the old code.
So the package keeps one digest of all its sources beside numba's cache, and
before any kernel is loaded, :func:`refresh_stale_cache` deletes the cached
kernels (numba's ``*.nbi`` index and ``*.nbc`` data files, nothing else) when
the digest differs; they compile again on first use. Importing this module
does it for this package (``ftp.kernels`` imports it first). With
``NUMBA_CACHE_DIR`` set, numba keeps its cache elsewhere and this check is
not made.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

__all__ = ["DIGEST_NAME", "refresh_stale_cache", "sources_digest"]

#: The file, in the cache directory, holding the digest of the sources the cache was built from.
DIGEST_NAME = "ftp-kernels-sources.sha256"


def sources_digest(sources: Iterable[Path]) -> str:
    """SHA-256 over the names and contents of ``sources``, in sorted order."""
    digest = hashlib.sha256()
    for path in sorted(sources):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def refresh_stale_cache(package_dir: Path) -> bool:
    """Delete the cached kernels of ``package_dir`` when its sources changed since they were built.

    Args:
        package_dir: The kernels' package directory (its ``__pycache__`` is
            numba's default cache directory).

    Returns:
        Whether cached kernels were deleted.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return False
    cache = package_dir / "__pycache__"
    current = sources_digest(package_dir.glob("*.py"))
    stamp = cache / DIGEST_NAME
    try:
        if stamp.read_text() == current:
            return False
    except OSError:
        pass
    stale = [p for p in cache.glob("*.nb[ic]") if p.is_file() and not p.is_symlink()]
    for path in stale:
        try:
            path.unlink()
        except OSError:
            pass  # another process removed it, or the cache is read-only
    try:
        cache.mkdir(exist_ok=True)
        temporary = cache / f"{DIGEST_NAME}.{os.getpid()}"
        temporary.write_text(current)
        os.replace(temporary, stamp)
    except OSError:
        pass  # a read-only installation: numba cannot cache there either
    return bool(stale)


refresh_stale_cache(Path(__file__).resolve().parent)
