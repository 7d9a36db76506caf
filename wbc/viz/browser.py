"""Headless Chromium: screenshots of the live page and of recorded replays.

For tests and CI: :func:`find_chromium` finds the browser (Debian's
``chromium``, installed by ``tools/browser-deps.sh``; or ``$WBC_CHROMIUM``),
:func:`screenshot` loads a page headless with WebGL on the CPU (SwiftShader
through ANGLE) and saves a PNG, and :func:`pixel_stats` tells from a screenshot
whether the robot was drawn: Baxter's links are dark red, and nothing else in
the scene is, so a page that failed (a blank canvas, no WebGL, no data from the
server) has no red pixels.  Only loopback and ``file://`` addresses are meant to
be opened.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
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


class BrowserError(WbcError):
    """The browser is missing, or did not produce a screenshot."""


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


def screenshot(url: str, out: str | Path, size: tuple[int, int] = (1024, 768),
               budget_ms: int = 4000, timeout: float = 30.0, attempts: int = 3,
               offline: bool = False) -> Path:
    """Load ``url`` headless and save a PNG of the window to ``out``.

    ``budget_ms``: how long the page may run (virtual time: loading, the
    WebSocket's messages, rendering) before the shot.  ``offline``: send every
    request to a proxy that is not there, so a page that needs the network fails
    (for the self-contained replays).

    A launch that has not written its shot within ``timeout`` s (wall clock) is
    killed with its child processes and the browser is launched again, up to
    ``attempts`` times.  Headless Chromium's virtual-time budget sometimes never
    runs out on the live page (its WebSocket open): measured on this machine with
    two simulations beside it, 2 of the first 6 launches on a fresh server hung
    without writing the shot, after the page had received all its data; the
    next launch on the same page took 3-6 s.  On a quiet machine a shot takes
    2-3 s."""
    exe = find_chromium()
    if exe is None:
        raise BrowserError("chromium is not installed (run tools/browser-deps.sh as root)")
    if attempts < 1 or not timeout > 0:
        raise ValueError(f"need attempts >= 1 and timeout > 0 s, got {attempts}, {timeout}")
    out = Path(out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(attempts):
        out.unlink(missing_ok=True)
        with tempfile.TemporaryDirectory(prefix="wbc-chromium-",
                                         ignore_cleanup_errors=True) as profile:
            cmd = [exe, *FLAGS, f"--user-data-dir={profile}",
                   f"--window-size={size[0]},{size[1]}",
                   f"--virtual-time-budget={int(budget_ms)}", f"--screenshot={out}"]
            if offline:
                cmd += ["--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]
            cmd.append(url)
            code, err = _run(cmd, timeout)
        if code is not None:
            break
    else:
        raise BrowserError(f"chromium did not finish a shot of {url} within {timeout:g} s, "
                           f"{attempts} times")
    if not out.is_file():
        tail = " | ".join(err.strip().splitlines()[-3:])
        raise BrowserError(f"chromium wrote no screenshot of {url} (exit {code}): {tail}")
    return out


def _run(cmd: list[str], timeout: float) -> tuple[int | None, str]:
    """Run the browser in its own process group; ``(exit code, stderr)``, or
    ``(None, stderr)`` if it was still running after ``timeout`` s (then the whole
    group, the renderer and GPU processes too, is killed)."""
    import signal

    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=timeout)
        return proc.returncode, err or ""
    except subprocess.TimeoutExpired:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:                     # a child that left the group may still hold the pipe
            _, err = proc.communicate(timeout=5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            err = ""
        return None, err or ""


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
