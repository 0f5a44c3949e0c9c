"""Progress reporting: a tqdm bar per planner phase on a terminal, a line every ~10 s in a log.

On standard error when it is a terminal, each phase draws a bar. When it is
not (a CI log, a pipe, a file) no bar is drawn, but a long phase still says
how far it is: one line at most every :data:`LOG_INTERVAL_S` seconds, e.g.
``ftp: tolerant_sets 120 of 200 steps (60%), 31 s in this phase, about 21 s left``
(the time left assumes the remaining items take as long as the ones done).
A phase shorter than the interval prints nothing. ``-q`` turns both off.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

__all__ = ["LOG_INTERVAL_S", "Progress", "progress_bar"]

#: A progress callback: ``progress(phase, done, total)``.
Progress = Callable[[str, int, int], None]
#: Seconds between two progress lines in a log (not a terminal).
LOG_INTERVAL_S = 10.0

_UNITS = {"verify": "tick", "points": "point", "tasks": "task", "methods": "method"}


def progress_bar(
    enabled: bool = True,
    stream: TextIO | None = None,
    interval_s: float = LOG_INTERVAL_S,
    clock: Callable[[], float] = time.monotonic,
) -> tuple[Progress, Callable[[], None]]:
    """A ``progress(phase, done, total)`` callback and a ``close()`` function.

    Args:
        enabled: Report at all (``-q`` turns it off).
        stream: Where to report; standard error by default. A terminal gets
            bars; anything else (CI logs, pipes, files) a line at most every
            ``interval_s`` seconds.
        interval_s: Seconds between two lines in a log [s].
        clock: The time [s] (monotonic); for tests.
    """
    stream = sys.stderr if stream is None else stream
    terminal = stream.isatty()
    bars: dict[str, tqdm] = {}
    started: dict[str, float] = {}
    last_line = [clock()]

    def log(phase: str, done: int, total: int) -> None:
        now = clock()
        begun = started.setdefault(phase, now)
        if now - last_line[0] < interval_s or done >= total or done <= 0:
            return
        last_line[0] = now
        elapsed = now - begun
        unit = _UNITS.get(phase, "step")
        share = 100.0 * done / total if total else 100.0
        left = elapsed * (total - done) / done
        stream.write(
            f"ftp: {phase} {done} of {total} {unit}s ({share:.0f}%), {elapsed:.0f} s in this "
            f"phase, about {left:.0f} s left\n"
        )
        stream.flush()

    def progress(phase: str, done: int, total: int) -> None:
        if not enabled:
            return
        if not terminal:
            log(phase, done, total)
            return
        bar = bars.get(phase)
        if bar is None:
            unit = _UNITS.get(phase, "step")
            bar = bars[phase] = tqdm(
                total=total, desc=f"{phase:>14}", unit=unit, leave=True, file=stream
            )
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def close() -> None:
        for bar in bars.values():
            bar.close()

    return progress, close
