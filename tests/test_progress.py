"""Progress bars: drawn on a terminal, quiet in CI logs, pipes and files."""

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
    assert run_phase(io.StringIO()) == ""  # not a terminal: quiet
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
