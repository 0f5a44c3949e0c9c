"""Progress: bars on a terminal; in CI logs, pipes and files a line every ~10 s of a long phase."""

from __future__ import annotations

import io
import os
import pty

from ftp.progress import progress_bar


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def run_phase(stream: io.StringIO, enabled: bool = True) -> str:
    progress, close = progress_bar(enabled, stream)
    for done in range(0, 11):
        progress("sweep", done, 10)
    close()
    return stream.getvalue()


def test_bars_on_a_terminal_and_not_elsewhere() -> None:
    assert "sweep" in run_phase(Terminal())  # the checker can see a bar
    assert run_phase(io.StringIO()) == ""  # not a terminal, a short phase: quiet
    assert run_phase(Terminal(), enabled=False) == ""  # -q


def test_a_real_pseudo_terminal_counts_as_one() -> None:
    leader, follower = pty.openpty()
    try:
        with os.fdopen(follower, "w", closefd=False) as stream:
            assert stream.isatty()
            progress, close = progress_bar(True, stream)  # type: ignore[arg-type]
            progress("verify", 5, 5)
            close()
        assert b"verify" in os.read(leader, 4096)
    finally:
        os.close(leader)
        os.close(follower)


class Clock:
    """A clock that advances by ``step_s`` each time it is read (no real time involved)."""

    def __init__(self, step_s: float) -> None:
        self.now, self.step_s = 0.0, step_s

    def __call__(self) -> float:
        self.now += self.step_s
        return self.now


def test_a_long_phase_logs_a_line_every_interval_when_not_a_terminal() -> None:
    stream = io.StringIO()
    # each call 3 s later: 10 calls span 30 s, so a line at most every 10 s
    progress, close = progress_bar(True, stream, interval_s=10.0, clock=Clock(3.0))
    for done in range(0, 11):
        progress("tolerant_sets", done, 10)
    close()
    lines = stream.getvalue().splitlines()
    assert 2 <= len(lines) <= 3, lines
    first = lines[0]
    assert first.startswith("ftp: tolerant_sets ") and " of 10 steps (" in first
    done = int(first.split()[2])
    # elapsed and time left from the fake clock: (done - 1) calls after the first at 3 s each
    elapsed = 3.0 * done  # the phase began at its first call (done = 0)
    assert f"{elapsed:.0f} s in this phase" in first
    assert f"about {elapsed * (10 - done) / done:.0f} s left" in first
    # quiet with -q, and a finished phase adds no line of its own
    quiet = io.StringIO()
    progress, close = progress_bar(False, quiet, interval_s=10.0, clock=Clock(3.0))
    for done in range(0, 11):
        progress("tolerant_sets", done, 10)
    assert quiet.getvalue() == ""
    # non-vacuity: a terminal gets a bar, not log lines
    terminal = Terminal()
    progress, close = progress_bar(True, terminal, interval_s=10.0, clock=Clock(3.0))
    for done in range(0, 11):
        progress("tolerant_sets", done, 10)
    close()
    assert (
        "ftp: tolerant_sets" not in terminal.getvalue() and "tolerant_sets" in terminal.getvalue()
    )
