"""Progress reporting: a tqdm bar per planner phase, on standard error when it is a terminal."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress", "progress_bar"]

#: A progress callback: ``progress(phase, done, total)``.
Progress = Callable[[str, int, int], None]

_UNITS = {"verify": "tick", "points": "point"}


def progress_bar(
    enabled: bool = True, stream: TextIO | None = None
) -> tuple[Progress, Callable[[], None]]:
    """A ``progress(phase, done, total)`` callback and a ``close()`` function.

    Args:
        enabled: Draw bars at all (``-q`` turns them off).
        stream: Where to draw them; standard error by default. Nothing is
            drawn when it is not a terminal (CI logs, pipes, files).
    """
    stream = sys.stderr if stream is None else stream
    enabled = enabled and stream.isatty()
    bars: dict[str, tqdm] = {}

    def progress(phase: str, done: int, total: int) -> None:
        if not enabled:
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
