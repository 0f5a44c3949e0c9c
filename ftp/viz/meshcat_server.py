"""A meshcat server that listens on the loopback interface only.

meshcat 0.3.2 binds its ZeroMQ socket to 127.0.0.1 but its web server (HTTP
and websockets) to every interface. This launcher runs the same server with
the web side bound to 127.0.0.1 too; :class:`~ftp.viz.viewer.Viewer` starts it
as a subprocess. Run as ``python -m ftp.viz.meshcat_server``; it prints
``zmq_url=...`` and ``web_url=...`` like ``meshcat-server``.
"""

from __future__ import annotations

import functools
import subprocess
import sys
from typing import Any

from meshcat.servers.zmqserver import ZMQWebSocketBridge

__all__ = ["LOOPBACK", "start_server", "main"]

LOOPBACK = "127.0.0.1"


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
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "ftp.viz.meshcat_server"],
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


def main() -> None:
    """Run the loopback-only server until interrupted."""
    bridge = _LoopbackBridge(host=LOOPBACK)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":  # pragma: no cover
    main()
