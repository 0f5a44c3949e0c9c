"""Progress reporting: a tqdm bar per planner phase, on standard error."""

from __future__ import annotations

from collections.abc import Callable

from tqdm import tqdm

__all__ = ["Progress", "progress_bar"]

#: A progress callback: ``progress(phase, done, total)``.
Progress = Callable[[str, int, int], None]

_UNITS = {"verify": "tick"}


def progress_bar(enabled: bool = True) -> tuple[Progress, Callable[[], None]]:
    """A ``progress(phase, done, total)`` callback and a ``close()`` function."""
    bars: dict[str, tqdm] = {}

    def progress(phase: str, done: int, total: int) -> None:
        if not enabled:
            return
        bar = bars.get(phase)
        if bar is None:
            unit = _UNITS.get(phase, "step")
            bar = bars[phase] = tqdm(total=total, desc=f"{phase:>14}", unit=unit, leave=True)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def close() -> None:
        for bar in bars.values():
            bar.close()

    return progress, close
