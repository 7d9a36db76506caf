"""The live view: a meshcat page that follows the run without ever slowing it.

:class:`LiveView` starts a meshcat server (or connects to one given by its
ZeroMQ address) and a :mod:`drawing process <wbc.viz.drawer>` that draws the
:class:`~wbc.viz.scene.Scene` in it.  The control loop only calls
:meth:`LiveView.wants` (a clock comparison) and, when it says yes,
:meth:`LiveView.show`, which pickles the snapshot and hands it to a socket
that never blocks and keeps only the newest message: the drawing process takes
the latest snapshot whenever it is ready, so frames it has no time for are
dropped, never queued, and nothing the control loop does waits for the
drawing, the server or the browser.  A frame-rate cap (``fps``, wall clock)
bounds the capture cost; a server that stops answering only stops the drawing
(:attr:`LiveView.error`).  The drawing runs in its own process so that it does
not compete with the control loop for Python's interpreter lock either;
``process=False`` draws from a thread instead (the robot must then be given as
a built model or drawing, not only a file).

Example::

    view = LiveView(load_robot("robots/baxter.yaml"))
    print("open", view.url)
    view.begin_run(info)
    for ...:                               # the control loop
        if view.wants(t):
            view.show(snapshot)
    view.close()
"""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
import threading
import time
from pathlib import Path

import meshcat

from wbc.robot.model import RobotModel
from wbc.viz.robot import FACES_MOVING, FACES_STATIC, RobotDrawing
from wbc.viz.scene import ROOT
from wbc.viz.server import MeshcatServer, ViewerError
from wbc.viz.snapshot import RunInfo, Snapshot
from wbc.viz.window import ViewerDisconnected, ZmqWindow


class LiveView:
    """A live meshcat view of the runs (see the module docstring).

    Args:
        robot: the robot: its description file, a :class:`RobotModel` or a
            :class:`RobotDrawing` (the drawing process loads the model's ``source``
            file; ``process=False`` also takes models built without one).
        zmq_url: a running meshcat server's ZeroMQ address (``tcp://127.0.0.1:6000``);
            None starts a server of our own, stopped by :meth:`close`.
        fps: at most this many frames per second of wall-clock time.
        cloud_hz: at most this many point-cloud updates per second.
        teaching: also show the teaching demonstrations.
        timeout: seconds to wait for the server before giving up on it.
        process: draw in a separate process (default) or in a thread.
    """

    def __init__(self, robot: RobotModel | RobotDrawing | str | os.PathLike,
                 zmq_url: str | None = None, *, fps: float = 25.0, cloud_hz: float = 4.0,
                 teaching: bool = True, timeout: float = 3.0, process: bool = True) -> None:
        if isinstance(robot, (str, os.PathLike)):
            source = robot
        else:
            source = (robot.robot if isinstance(robot, RobotDrawing) else robot).source
        if process and source is None:
            raise ViewerError("a live view in its own process needs the robot's description "
                              "file (load it with load_robot), or pass process=False")
        self.server: MeshcatServer | None = None
        if zmq_url is None:
            self.server = MeshcatServer.start()
            zmq_url = self.server.zmq_url
        self.zmq_url = zmq_url
        probe = ZmqWindow(zmq_url, timeout=timeout)
        try:
            self.url = self.server.web_url if self.server else probe.request("url")
        except ViewerDisconnected as exc:
            raise ViewerError(f"{exc}: is `meshcat-server` running there?") from None
        finally:
            probe.close()
        self.timeout = float(timeout)
        self.period = 1.0 / fps if fps > 0 else 0.0
        self.error: str | None = None
        self.frames_shown = 0          #: frames drawn (known at flush / close)
        self.frames_sent = 0           #: snapshots handed over
        self._next = 0.0
        self._run = -1
        self._closed = False
        if process:
            self._impl: _Process | _Thread = _Process(self, str(source), cloud_hz, teaching)
        else:
            drawing = robot if isinstance(robot, RobotDrawing) else RobotDrawing(
                robot if isinstance(robot, RobotModel) else _load(source))
            self._impl = _Thread(self, drawing, cloud_hz, teaching)

    # ------------------------------------------------------ the control thread
    def wants(self, t: float) -> bool:
        """True when a snapshot would be drawn now (cheap: a clock comparison)."""
        now = time.perf_counter()
        if self._closed or now < self._next:
            return False
        self._impl.poll()
        return self.error is None

    def begin_run(self, info: RunInfo) -> None:
        """A new run starts (its objects are drawn before its first frame)."""
        self._run += 1
        self._impl.begin(self._run, info)

    def show(self, snap: Snapshot) -> None:
        """Hand over the newest snapshot; returns at once (never waits)."""
        self._next = time.perf_counter() + self.period
        if self._run < 0 or self._closed:
            return
        self.frames_sent += 1
        self._impl.show(self._run, self.frames_sent, snap)

    @property
    def frames_dropped(self) -> int:
        """Snapshots handed over but never drawn (known at flush / close)."""
        return max(self.frames_sent - self.frames_shown, 0)

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until the last snapshot handed over is drawn (for tests and the end
        of a run, never from the control loop); False on timeout."""
        return self._impl.flush(timeout)

    # ------------------------------------------------------------- the end
    def stop_drawing(self) -> None:
        """Draw the last snapshot and end the drawing (idempotent)."""
        if not self._closed:
            self._closed = True
            self._impl.stop(max(2.0, 2 * self.timeout))

    def replay(self, recorder) -> bool:
        """After the runs: replace the live drawing by ``recorder``'s animation (a
        :class:`~wbc.viz.record.Recorder`), to replay and scrub in the open page
        (meshcat's *Animations* controls).  False if the server did not take it."""
        self.stop_drawing()
        if self.error is not None or not recorder.n_frames:
            return False
        win = ZmqWindow(self.zmq_url, timeout=max(self.timeout, 10.0))
        try:
            vis = meshcat.Visualizer(window=win)
            vis[ROOT].delete()
            recorder.build(vis)
            return True
        except ViewerDisconnected as exc:
            self.error = str(exc)
            return False
        finally:
            win.close()

    def close(self, stop_server: bool = True) -> None:
        """Draw the last snapshot, end the drawing and (ours only) the server."""
        self.stop_drawing()
        if stop_server and self.server is not None:
            self.server.stop()


def _load(source) -> RobotModel:
    from wbc.robot.model import load_robot

    return load_robot(source)


class _Process:
    """The drawing process and its three sockets (see :mod:`wbc.viz.drawer`)."""

    def __init__(self, view: LiveView, source: str, cloud_hz: float, teaching: bool) -> None:
        import zmq

        self.view = view
        self.zmq = zmq
        ctx = zmq.Context.instance()
        self.frames = ctx.socket(zmq.PUSH)
        self.frames.setsockopt(zmq.CONFLATE, 1)
        self.frames.setsockopt(zmq.LINGER, 0)
        self.control = ctx.socket(zmq.PUSH)
        self.control.setsockopt(zmq.LINGER, 0)
        self.status = ctx.socket(zmq.PULL)
        self.status.setsockopt(zmq.LINGER, 0)
        addr = "tcp://127.0.0.1"
        ports = [s.bind_to_random_port(addr) for s in (self.frames, self.control, self.status)]
        cfg = {"robot": source, "faces": [FACES_MOVING, FACES_STATIC], "zmq_url": view.zmq_url,
               "timeout": view.timeout, "cloud_hz": cloud_hz, "teaching": teaching,
               "frames": f"{addr}:{ports[0]}", "control": f"{addr}:{ports[1]}",
               "status": f"{addr}:{ports[2]}"}
        env = dict(os.environ)
        env.pop("PYTHONSTARTUP", None)
        here = str(Path(__file__).resolve().parents[2])      # wbc importable from a checkout
        env["PYTHONPATH"] = os.pathsep.join(p for p in (here, env.get("PYTHONPATH")) if p)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "wbc.viz.drawer", json.dumps(cfg)],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            env=env, start_new_session=True)
        self._token = 0
        self._t_poll = 0.0
        self._pending: list[tuple] = []      # control messages not taken yet
        self._last: tuple | None = None      # the newest frame

    def _handle(self, msg: tuple) -> tuple:
        v = self.view
        kind = msg[0]
        if kind in ("ready", "error") and msg[1]:
            v.error = v.error or msg[1]
        if kind == "ready":
            # what was handed over before the drawer was connected, again
            self._send_control()
            if self._last is not None:
                self._send(self.frames, self._last)
        elif kind == "flushed":
            v.frames_shown = msg[2]
            v.error = v.error or msg[3]
        elif kind == "stopped":
            v.frames_shown = msg[1]
            v.error = v.error or msg[2]
        return msg

    def poll(self) -> None:
        """Read the drawer's reports without waiting (at most twice a second)."""
        now = time.perf_counter()
        if now - self._t_poll < 0.5:
            return
        self._t_poll = now
        self._send_control()
        while self.status.poll(0):
            self._handle(pickle.loads(self.status.recv()))
        if self.proc.poll() is not None and self.view.error is None:
            self.view.error = f"the drawing process exited (code {self.proc.returncode})"

    def _send(self, sock, msg: tuple) -> bool:
        try:
            sock.send(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL), self.zmq.NOBLOCK)
            return True
        except self.zmq.Again:
            return False

    def _send_control(self, msg: tuple | None = None) -> None:
        """Send control messages in order; keep those the drawer cannot take yet
        (before it has connected)."""
        if msg is not None:
            self._pending.append(msg)
        while self._pending and self._send(self.control, self._pending[0]):
            self._pending.pop(0)

    def begin(self, run: int, info: RunInfo) -> None:
        self._send_control(("run", run, info))

    def show(self, run: int, seq: int, snap: Snapshot) -> None:
        self._last = (run, seq, snap)
        self._send(self.frames, self._last)

    def _wait(self, want: str, timeout: float, token: int | None = None) -> bool:
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            self._send_control()
            if self.status.poll(50):
                msg = self._handle(pickle.loads(self.status.recv()))
                if msg[0] == want and (token is None or msg[1] == token):
                    return True
            elif self.proc.poll() is not None:
                return False
        return False

    def flush(self, timeout: float) -> bool:
        if self._last is not None:       # dropped if the drawer was not connected yet
            self._send(self.frames, self._last)
        self._token += 1
        self._send_control(("flush", self._token, timeout, self.view.frames_sent))
        return self._wait("flushed", timeout + 1.0, self._token)

    def stop(self, timeout: float) -> None:
        self.flush(timeout)
        self._send_control(("stop",))
        self._wait("stopped", timeout)
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for s in (self.frames, self.control, self.status):
            s.close(linger=0)


class _Thread:
    """The drawing in a thread of this process, with a one-snapshot slot."""

    def __init__(self, view: LiveView, drawing: RobotDrawing, cloud_hz: float,
                 teaching: bool) -> None:
        self.view = view
        self.drawing, self.cloud_hz, self.teaching = drawing, cloud_hz, teaching
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.idle = threading.Event()
        self.slot: tuple | None = None
        self.runs: list[tuple[int, RunInfo]] = []
        self.done = False
        self.drawn_seq = 0
        self.thread = threading.Thread(target=self._work, name="wbc-live-view", daemon=True)
        self.thread.start()

    def poll(self) -> None:
        pass

    def begin(self, run: int, info: RunInfo) -> None:
        with self.lock:
            self.runs.append((run, info))
        self.wake.set()

    def show(self, run: int, seq: int, snap: Snapshot) -> None:
        with self.lock:
            self.slot = (run, seq, snap)
        self.wake.set()

    def flush(self, timeout: float) -> bool:
        target = self.view.frames_sent
        t_end = time.monotonic() + timeout
        while time.monotonic() < t_end:
            if (self.drawn_seq >= target or self.view.error is not None
                    or not self.thread.is_alive()):
                return True
            self.wake.set()
            time.sleep(0.01)
        return False

    def stop(self, timeout: float) -> None:
        self.flush(timeout)
        self.done = True
        self.wake.set()
        self.thread.join(timeout)

    def _work(self) -> None:
        from wbc.viz.drawer import Drawer

        v = self.view
        try:
            d = Drawer(self.drawing, v.zmq_url, v.timeout, self.cloud_hz, self.teaching)
            d.setup()
        except Exception as exc:
            v.error = str(exc)
            return
        try:
            while not self.done:
                self.wake.wait(0.1)
                self.wake.clear()
                with self.lock:
                    runs, self.runs = self.runs, []
                    item, self.slot = self.slot, None
                for _, info in runs:
                    d.begin(info)
                if item is not None:
                    d.draw(item[2])
                    self.drawn_seq = item[1]
                    v.frames_shown = d.frames
        except ViewerDisconnected as exc:
            v.error = str(exc)
        except Exception as exc:  # pragma: no cover - a drawing bug must not kill the run
            v.error = f"{type(exc).__name__}: {exc}"
        finally:
            d.close()
