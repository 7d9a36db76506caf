"""Headless Chromium: screenshots of the live page and of recorded replays.

For tests and CI: :func:`find_chromium` finds the browser (Debian's
``chromium``, installed by ``tools/browser-deps.sh``; or ``$WBC_CHROMIUM``),
:func:`screenshot` loads a page headless with WebGL on the CPU (SwiftShader
through ANGLE) and saves a PNG once the page shows what is asked, and
:func:`pixel_stats` tells from a screenshot whether the robot was drawn:
Baxter's links are dark red, and nothing else in the scene is, so a page that
failed (a blank canvas, no WebGL, no data from the server) has no red pixels.
Only loopback and ``file://`` addresses are meant to be opened.
"""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wbc.errors import WbcError

#: the browser's command-line switches: headless, no network beyond the page,
#: no first-run or background services, software WebGL
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-default-apps", "--disable-extensions", "--hide-scrollbars",
         "--use-angle=swiftshader", "--enable-unsafe-swiftshader")

#: an exec shim that puts the DevTools pipe on descriptors 3 (commands in) and 4
#: (replies out), where ``--remote-debugging-pipe`` expects them
_SHIM = ("import os, sys; os.dup2(int(sys.argv[1]), 3); os.dup2(int(sys.argv[2]), 4); "
         "os.execv(sys.argv[3], sys.argv[3:])")


class BrowserError(WbcError):
    """The browser is missing, exited, or the page did not show what was asked."""


class _Refused(BrowserError):
    """The browser answered a DevTools command with an error."""


def find_chromium() -> str | None:
    """The Chromium executable (``$WBC_CHROMIUM``, else on the PATH), or None."""
    env = os.environ.get("WBC_CHROMIUM")
    if env:
        return env if Path(env).is_file() or shutil.which(env) else None
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(url: str, out: str | Path, done: Callable[[Path], bool] | None = None,
               size: tuple[int, int] = (1024, 768), timeout: float = 60.0,
               every: float = 0.5, offline: bool = False) -> Path:
    """Load ``url`` headless and save shots to ``out`` until ``done(out)`` holds.

    The browser is driven through the Chrome DevTools protocol on a pipe
    (``--remote-debugging-pipe``: JSON messages ending in NUL; no network
    port, no extra package): a page is opened on ``url``
    (``Target.createTarget``), then a PNG is captured
    (``Page.captureScreenshot``) every ``every`` s of wall clock and written to
    ``out`` until ``done(out)`` is true (``None``: the first shot).  Returns
    ``out``, the shot that satisfied ``done``.  ``offline``: every request goes
    to a proxy that is not there, so a page that needs the network fails (for
    the self-contained replays).

    Raises :class:`BrowserError` if the browser is missing, exits, or ``done``
    has not held within ``timeout`` s (the last shot is then left in ``out``).
    The browser runs in its own process group, killed as a whole at the end
    either way, so nothing is left running.

    Chromium's own ``--screenshot --virtual-time-budget`` is not used: on the
    live page (its WebSocket open) the virtual-time budget sometimes never runs
    out, and on CI three launches in a row hung that way."""
    exe = find_chromium()
    if exe is None:
        raise BrowserError("chromium is not installed (run tools/browser-deps.sh as root)")
    if not timeout > 0 or not every > 0:
        raise ValueError(f"need timeout > 0 s and every > 0 s, got {timeout}, {every}")
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    deadline = time.monotonic() + timeout
    failed = f"the page {url} did not show what was asked within {timeout:g} s"
    with tempfile.TemporaryDirectory(prefix="wbc-chromium-",
                                     ignore_cleanup_errors=True) as profile:
        args = [*FLAGS, f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
                "--remote-debugging-pipe", "about:blank"]
        if offline:
            args += ["--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]
        with _DevTools(exe, args) as browser:
            target = browser.call("Target.createTarget", {"url": url}, deadline, failed)
            session = browser.call("Target.attachToTarget",
                                   {"targetId": target["targetId"], "flatten": True},
                                   deadline, failed)["sessionId"]
            last = "no shot yet"
            while True:
                try:         # refused while the page is still being set up: try again
                    shot = browser.call("Page.captureScreenshot", {"format": "png"},
                                        deadline, failed, session)
                except _Refused as e:
                    last = str(e)
                else:
                    out.write_bytes(base64.b64decode(shot["data"]))
                    if done is None or done(out):
                        return out
                    last = f"last shot: {out}"
                if time.monotonic() + every > deadline:
                    raise BrowserError(f"{failed} ({last})")
                time.sleep(every)


class _DevTools:
    """A browser process and its DevTools pipe (a context manager: the exit
    kills the browser's whole process group and closes the pipe)."""

    def __init__(self, exe: str, args: list[str]) -> None:
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        # both >= 10, so that the shim's dup2 onto 3 and 4 cannot overwrite one
        ends = [_above(fd, 10) for fd in (to_child_r, from_child_w)]
        self._proc = subprocess.Popen(
            [sys.executable, "-c", _SHIM, *map(str, ends), exe, *args],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            pass_fds=tuple(ends), start_new_session=True)
        for fd in ends:
            os.close(fd)
        self._buf = bytearray()
        self._next_id = 0

    def __enter__(self) -> _DevTools:
        return self

    def __exit__(self, *exc: object) -> None:
        for fd in (self._to_child, self._from_child):
            os.close(fd)
        try:
            os.killpg(self._proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self._proc.wait()

    def call(self, method: str, params: dict, deadline: float, failed: str,
             session: str | None = None) -> dict:
        """Send one command and wait for its reply (before ``deadline``, a
        :func:`time.monotonic` time; else :class:`BrowserError` ``failed``)."""
        self._next_id += 1
        msg: dict = {"id": self._next_id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        try:
            os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        except BrokenPipeError:
            raise BrowserError(f"chromium exited (code {self._proc.poll()})") from None
        while True:
            while b"\0" in self._buf:
                raw, _, rest = bytes(self._buf).partition(b"\0")
                self._buf[:] = rest
                reply = json.loads(raw)
                if reply.get("id") == self._next_id:
                    if "error" in reply:
                        raise _Refused(f"chromium refused {method}: {reply['error']}")
                    return reply.get("result", {})
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"{failed} (chromium did not answer {method})")
            ready, _, _ = select.select([self._from_child], [], [], left)
            if ready:
                chunk = os.read(self._from_child, 1 << 20)
                if not chunk:
                    raise BrowserError(f"chromium exited (code {self._proc.poll()})")
                self._buf.extend(chunk)


def _above(fd: int, low: int) -> int:
    """A copy of descriptor ``fd`` numbered ``low`` or more (the original is closed)."""
    import fcntl

    moved = fcntl.fcntl(fd, fcntl.F_DUPFD, low)
    os.close(fd)
    return moved


@dataclass(frozen=True)
class PixelStats:
    """What a screenshot shows: ``robot`` pixels (Baxter's dark red), ``yellow``
    ones (an elbow coloured by a low β), ``colored`` pixels (not near-grey:
    anything drawn with a colour) and the ``total``."""

    robot: int
    yellow: int
    colored: int
    total: int

    @property
    def robot_fraction(self) -> float:
        return self.robot / max(self.total, 1)


def pixel_stats(png: str | Path) -> PixelStats:
    """Count the robot's pixels in a screenshot (see the module docstring)."""
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB"), dtype=np.int32)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    robot = (r > 50) & (r > 2 * g) & (r > 2 * b)
    yellow = (r > 150) & (g > 120) & (b < 0.45 * g) & (r - g < 70)
    colored = (a.max(axis=2) - a.min(axis=2)) > 40
    return PixelStats(int(robot.sum()), int(yellow.sum()), int(colored.sum()), int(r.size))
