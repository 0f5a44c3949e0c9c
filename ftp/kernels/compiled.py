"""What numba compiled in this process (rather than loading it from its disk cache), and how long.

The first run after an installation, or after a kernel source changed,
compiles the kernels the task uses; later runs load them from the cache. A
listener on numba's ``"numba:compile"`` event (sent only when a function is
really compiled, not when its cache is loaded) adds up the wall time of each
outermost compilation of a function of this package, so that ``ftp plan``
can report the planning time without it and say once what was compiled.
Compilations nested in another (a called helper) count in the outer one.
"""

from __future__ import annotations

import threading
import time
from typing import Any, NamedTuple

from numba.core import event

__all__ = ["Compiled", "compiled_so_far"]


class Compiled(NamedTuple):
    """Compilations of this package's kernels so far in this process.

    Attributes:
        kernels: Names of the kernels compiled (outermost compilations), in order.
        seconds: Wall time spent compiling them [s].
    """

    kernels: tuple[str, ...]
    seconds: float


class _Listener(event.Listener):
    """Times outermost ``numba:compile`` events of ``ftp.kernels`` functions."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.local = threading.local()
        self.kernels: list[str] = []
        self.seconds = 0.0

    def on_start(self, ev: Any) -> None:
        depth = getattr(self.local, "depth", 0)
        self.local.depth = depth + 1
        if depth == 0:
            self.local.start = time.perf_counter()

    def on_end(self, ev: Any) -> None:
        self.local.depth -= 1
        if self.local.depth:
            return
        function = getattr(ev.data.get("dispatcher"), "py_func", None)
        module = str(getattr(function, "__module__", ""))
        if module.startswith(__package__ or "ftp.kernels"):
            with self.lock:
                self.kernels.append(str(getattr(function, "__name__", "?")))
                self.seconds += time.perf_counter() - self.local.start


_listener = _Listener()
event.register("numba:compile", _listener)


def compiled_so_far() -> Compiled:
    """The kernels compiled (not loaded from the cache) in this process so far, and the time."""
    with _listener.lock:
        return Compiled(tuple(_listener.kernels), _listener.seconds)
