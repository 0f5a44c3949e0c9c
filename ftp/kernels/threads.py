"""Threads for the kernels: how many, and a batch split into blocks of rows.

The number of threads is ``FTP_THREADS`` when set (``1`` runs everything on
the calling thread), else the cores this process may use.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any

import numpy as np

from ..exceptions import InvalidSetting

__all__ = ["PARALLEL_ROWS", "thread_count", "run_rows"]

#: Rows below which a batch stays on the calling thread.
PARALLEL_ROWS = 256

_PREFIX = "ftp-kernel"
_pool: ThreadPoolExecutor | None = None
_pool_pid = -1


def thread_count() -> int:
    """Threads the kernels use: ``FTP_THREADS``, else the usable cores.

    Raises:
        InvalidSetting: If ``FTP_THREADS`` is not a positive integer.
    """
    text = os.environ.get("FTP_THREADS")
    if text is None or text == "":
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # pragma: no cover - not Linux
            return max(1, os.cpu_count() or 1)
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise InvalidSetting("FTP_THREADS", text, "must be a positive integer (1: no threads)")
    return value


def run_rows(
    kernel: Callable[..., None], rows: int, *arrays: Any, parallel_rows: int = PARALLEL_ROWS
) -> None:
    """Run ``kernel(start, stop, *arrays)`` over ``range(rows)`` in contiguous blocks.

    One block per thread (:func:`thread_count`), the first on the calling
    thread and the others on a pool of ``threads - 1``, each of at least
    ``parallel_rows`` rows (:data:`PARALLEL_ROWS` by default; fewer for
    kernels whose rows are long), else one call on this thread. The kernels
    write disjoint rows of their outputs, so the blocks do not interact.
    """
    least = max(1, int(parallel_rows))
    threads = 1 if rows < 2 * least else min(thread_count(), rows // least)
    if threading.current_thread().name.startswith(_PREFIX):
        threads = 1  # called from a pool thread: the pool may have no thread to spare
    if threads <= 1:
        kernel(0, rows, *arrays)
        return
    global _pool, _pool_pid
    # a forked child inherits the pool but not its threads: it makes its own
    if _pool is None or _pool_pid != os.getpid() or _pool._max_workers < threads - 1:  # noqa: SLF001
        _pool = ThreadPoolExecutor(max_workers=threads - 1, thread_name_prefix=_PREFIX)
        _pool_pid = os.getpid()
    bounds = np.linspace(0, rows, threads + 1).astype(int)
    # the pool runs every block but the first, this thread the first: one hand-off fewer
    futures = [
        _pool.submit(kernel, int(a), int(b), *arrays) for a, b in zip(bounds[1:-1], bounds[2:])
    ]
    try:
        kernel(0, int(bounds[1]), *arrays)
    finally:
        wait(futures)  # every block ends before the arrays are read (or an error raised)
    for future in futures:
        future.result()
