"""A meshcat server that listens on the loopback interface only.

meshcat 0.3.2 binds its ZeroMQ socket to 127.0.0.1 but its web server (HTTP
and websockets) to every interface. This launcher runs the same server with
the web side bound to 127.0.0.1 too; :class:`~ftp.viz.viewer.Viewer` starts it
as a subprocess. Run as ``python -m ftp.viz.meshcat_server [--parent PID]``;
it prints ``zmq_url=...`` and ``web_url=...`` like ``meshcat-server``.

The server dies with the process that started it, however that one dies
(``SIGKILL`` included), so that no orphan keeps its ports: with ``--parent
PID`` it exits as soon as its parent is no longer ``PID``. On Linux the kernel
sends it ``SIGTERM`` when the parent dies (``PR_SET_PDEATHSIG``, set when the
starting thread is the main thread: the signal follows the *thread* that
forked), and a watchdog thread polling its parent pid covers the rest (other
systems, a server started from another thread).
"""

from __future__ import annotations

import argparse
import ctypes
import functools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from meshcat.servers.zmqserver import ZMQWebSocketBridge

__all__ = ["LOOPBACK", "WATCHDOG_PERIOD_S", "start_server", "main"]

LOOPBACK = "127.0.0.1"
WATCHDOG_PERIOD_S = 0.2  # how often the server checks that its parent lives
_PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>


def _die_with_parent(parent: int, kernel_signal: bool) -> None:
    """Exit when this process's parent is no longer ``parent``.

    Args:
        parent: The pid of the process that started this one.
        kernel_signal: Ask Linux for ``SIGTERM`` on the parent's death too
            (only right when the parent forked from its main thread).
    """
    if kernel_signal and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watchdog alone
            pass
    if os.getppid() != parent:  # died before the signal was asked for
        os._exit(0)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(WATCHDOG_PERIOD_S)
        os._exit(0)  # sockets close with the process: the ports are free again

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


class _LoopbackBridge(ZMQWebSocketBridge):
    def make_app(self) -> Any:
        app = super().make_app()
        app.listen = functools.partial(app.listen, address=LOOPBACK)
        return app


def start_server() -> tuple[subprocess.Popen[bytes], str]:
    """Start the server process; returns it and its ZeroMQ address.

    Raises:
        RuntimeError: If the process exits before announcing its address.
    """
    command = [sys.executable, "-u", "-m", "ftp.viz.meshcat_server", "--parent", str(os.getpid())]
    if threading.current_thread() is not threading.main_thread():
        command.append("--no-death-signal")  # it would fire when this thread ends
    proc = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    assert proc.stdout is not None
    line = ""
    while not line.startswith("zmq_url="):
        line = proc.stdout.readline().decode().strip()
        if proc.poll() is not None:
            raise RuntimeError(f"the meshcat server exited with code {proc.returncode}")
    return proc, line.split("=", 1)[1]


def main(argv: Sequence[str] | None = None) -> None:
    """Run the loopback-only server until interrupted (or its parent dies)."""
    parser = argparse.ArgumentParser(prog="python -m ftp.viz.meshcat_server")
    parser.add_argument("--parent", type=int, default=None, help="exit when this pid dies")
    parser.add_argument(
        "--no-death-signal", action="store_true", help="the watchdog only, no PR_SET_PDEATHSIG"
    )
    args = parser.parse_args(argv)
    if args.parent is not None:
        _die_with_parent(args.parent, not args.no_death_signal)
    bridge = _LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":  # pragma: no cover
    main()
