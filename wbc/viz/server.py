"""A meshcat server of our own: a child process serving the viewer page.

:meth:`MeshcatServer.start` runs meshcat's ZeroMQ-to-WebSocket bridge
(``python -m meshcat.servers.zmqserver``, the same as ``meshcat-server``) in a
new session, bound to 127.0.0.1 (ZeroMQ from port 6000, the web page from port
7000, the next free ones if taken), and reads its two addresses from its
output.  :meth:`MeshcatServer.stop` ends it (and only it).  A server is also
stopped when the Python process exits.
"""

from __future__ import annotations

import atexit
import os
import re
import subprocess
import sys
import threading
import time

from wbc.errors import WbcError


class ViewerError(WbcError):
    """The live view could not start or reach its meshcat server."""


class MeshcatServer:
    """A running meshcat server: ``zmq_url``, ``web_url`` and its process."""

    def __init__(self, proc: subprocess.Popen, zmq_url: str, web_url: str) -> None:
        self.proc = proc
        self.zmq_url = zmq_url
        self.web_url = web_url
        atexit.register(self.stop)

    @classmethod
    def start(cls, timeout: float = 20.0) -> MeshcatServer:
        """Start a server; raise :class:`ViewerError` if it does not come up."""
        env = dict(os.environ)
        env.pop("PYTHONSTARTUP", None)
        proc = subprocess.Popen(
            [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
            env=env, start_new_session=True, text=True)
        urls: dict[str, str] = {}

        def read() -> None:
            for line in proc.stdout:        # type: ignore[union-attr]
                m = re.match(r"^(zmq_url|web_url)=(.*)$", line.strip())
                if m:
                    urls[m.group(1)] = m.group(2)
                if len(urls) == 2:
                    break

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        reader.join(timeout)
        if len(urls) < 2:
            code = proc.poll()
            proc.kill()
            proc.wait()
            why = f"exited with code {code}" if code is not None else \
                f"gave no address within {timeout:g} s"
            raise ViewerError(f"the meshcat server {why}; try `meshcat-server` by hand, then "
                              "pass its zmq_url to --view")
        # keep draining its output so the pipe never fills
        threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()
        return cls(proc, urls["zmq_url"], urls["web_url"])

    @property
    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 5.0) -> None:
        """End the server process (idempotent)."""
        if self.proc.poll() is not None:
            return
        self.proc.terminate()
        t0 = time.monotonic()
        while self.proc.poll() is None and time.monotonic() - t0 < timeout:
            time.sleep(0.02)
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
