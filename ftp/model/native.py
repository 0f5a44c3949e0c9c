"""What native (C++) code prints: captured from file descriptor 2 and folded into messages."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from collections.abc import Iterator

__all__ = ["NativeStderr", "captured_stderr"]


class NativeStderr:
    """What native code printed inside :func:`captured_stderr` (set when the block ends)."""

    text = ""


@contextlib.contextmanager
def captured_stderr() -> Iterator[NativeStderr]:
    """Capture what C++ code (urdfdom) writes to file descriptor 2.

    The URDF parser prints its own errors straight to the process's standard
    error; they are captured here and folded into the one-line FtpError.
    """
    captured = NativeStderr()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield captured
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            captured.text = sink.read().decode(errors="replace")
