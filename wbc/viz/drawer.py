"""The live view's drawing side: snapshots in, meshcat commands out.

:class:`Drawer` keeps a :class:`~wbc.viz.scene.Scene` in a meshcat server and
sends, for each snapshot, only what changed since the last frame (moved nodes,
toggled visibilities, new colours, at most ``cloud_hz`` new point clouds).

It runs out of the control loop's way, in one of two places:

- a **drawing process** (the default of :class:`~wbc.viz.live.LiveView`):
  ``python -m wbc.viz.drawer CONFIG`` (:func:`serve`).  It receives pickled
  snapshots on a ZeroMQ socket that keeps only the newest one (``CONFLATE``:
  frames the drawer had no time for are dropped by the socket itself), and run
  descriptions and flush requests on a second, reliable socket; it reports on a
  third.  It exits when told to, or when its parent process is gone.
- a thread of the calling process (:class:`~wbc.viz.live.LiveView` with
  ``process=False``), for robots built without a description file.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import time

import meshcat
import numpy as np

from wbc.viz.robot import RobotDrawing
from wbc.viz.scene import ROOT, Frame, Scene, camera_setup
from wbc.viz.shapes import GREY, ORANGE
from wbc.viz.snapshot import RunInfo, Snapshot
from wbc.viz.window import ZmqWindow


class Drawer:
    """Draws runs into the meshcat server at ``zmq_url`` (see the module docstring).

    Every method may raise :class:`~wbc.viz.window.ViewerDisconnected`."""

    def __init__(self, drawing: RobotDrawing, zmq_url: str, timeout: float = 3.0,
                 cloud_hz: float = 4.0, teaching: bool = True) -> None:
        self.window = ZmqWindow(zmq_url, timeout=timeout)
        self.vis = meshcat.Visualizer(window=self.window)
        self.drawing = drawing
        self.scene = Scene(drawing)
        self.cloud_period = 1.0 / cloud_hz if cloud_hz > 0 else float("inf")
        self.teaching = teaching
        self.frames = 0
        self._sent: dict[str, np.ndarray] = {}
        self._shown: dict[str, bool] = {}
        self._colors: dict[str, tuple] = {}
        self._cloud_seq: int | None = None
        self._t_cloud = 0.0
        self._drawing_run = True

    def setup(self) -> None:
        """Clear our part of the scene; the camera, the robot's meshes, the markers."""
        vis = self.vis
        vis[ROOT].delete()
        camera_setup(vis)
        for path, obj in self.scene.static_objects().items():
            vis[path].set_object(obj)
        for v in self.drawing.visuals:
            vis[f"{ROOT}/robot/{v.link}/{v.index}"].set_transform(v.origin)
        self._apply(self.scene.idle_frame())

    def begin(self, info: RunInfo) -> None:
        """A new run: create its objects (teaching runs only if ``teaching``)."""
        self._drawing_run = self.teaching or info.kind != "teaching"
        if not self._drawing_run:
            return
        for path, obj in self.scene.begin_run(info).items():
            self.vis[path].set_object(obj)
        for name in ("cloud", "voxels"):
            self._set_visible(f"{ROOT}/{name}", False)
        self._cloud_seq = None

    def draw(self, snap: Snapshot) -> None:
        """Send what changed since the last frame."""
        if not self._drawing_run or not self.scene.runs:
            return
        self._apply(self.scene.frame(snap))
        vis = self.vis
        now = time.monotonic()
        if (snap.cloud is not None and snap.cloud_seq != self._cloud_seq
                and now - self._t_cloud >= self.cloud_period):
            self._t_cloud = now
            self._cloud_seq = snap.cloud_seq
            vis[f"{ROOT}/cloud"].set_object(Scene.cloud_object(snap.cloud, GREY, 0.006))
            has_vox = snap.voxels is not None and len(snap.voxels) > 0
            if has_vox:
                vis[f"{ROOT}/voxels"].set_object(Scene.cloud_object(snap.voxels, ORANGE, 0.02))
            self._set_visible(f"{ROOT}/cloud", True)
            self._set_visible(f"{ROOT}/voxels", has_vox)
        self.frames += 1

    def _apply(self, fr: Frame) -> None:
        """Send the frame's changes: visibilities, moved nodes, new colours."""
        vis = self.vis
        for path, shown in fr.visible.items():
            self._set_visible(path, shown)
        for path, T in fr.transforms.items():
            old = self._sent.get(path)
            if old is None or not np.allclose(old, T, atol=2e-4):
                vis[path].set_transform(T)
                self._sent[path] = T
        for path, c in fr.colors.items():
            q = tuple(round(float(x), 2) for x in c)
            if self._colors.get(path) != q:
                vis[path].set_property("color", list(q))
                self._colors[path] = q

    def _set_visible(self, path: str, shown) -> None:
        shown = bool(shown)
        if self._shown.get(path) != shown:
            self.vis[path].set_property("visible", shown)
            self._shown[path] = shown

    def close(self) -> None:
        self.window.close()


# ------------------------------------------------------------ drawing process
def serve(cfg: dict) -> int:
    """The drawing process (module docstring); ``cfg`` from :class:`LiveView`."""
    import zmq

    from wbc.robot.model import load_robot
    from wbc.viz.window import ViewerDisconnected

    ctx = zmq.Context.instance()
    frames = ctx.socket(zmq.PULL)
    frames.setsockopt(zmq.CONFLATE, 1)
    frames.connect(cfg["frames"])
    ctl = ctx.socket(zmq.PULL)
    ctl.connect(cfg["control"])
    status = ctx.socket(zmq.PUSH)
    status.setsockopt(zmq.LINGER, 1000)
    status.connect(cfg["status"])
    parent = os.getppid()

    def report(*msg) -> None:
        status.send(pickle.dumps(msg))

    drawer = None
    error = None
    try:
        drawing = RobotDrawing(load_robot(cfg["robot"]), tuple(cfg["faces"]))
        drawer = Drawer(drawing, cfg["zmq_url"], cfg["timeout"], cfg["cloud_hz"],
                        cfg["teaching"])
        drawer.setup()
    except ViewerDisconnected as exc:
        error = str(exc)
    except Exception as exc:
        error = f"the drawing process failed: {type(exc).__name__}: {exc}"
    report("ready", error)
    poller = zmq.Poller()
    poller.register(frames, zmq.POLLIN)
    poller.register(ctl, zmq.POLLIN)
    runs_seen, drawn_seq = -1, 0           # frame numbers start at 1
    pending: tuple | None = None          # a frame of a run not announced yet
    flush_wait: list[tuple[int, float, int]] = []

    def draw(run: int, seq: int, snap: Snapshot) -> None:
        nonlocal error, drawn_seq
        drawn_seq = max(drawn_seq, seq)
        if error is not None or drawer is None:
            return
        try:
            drawer.draw(snap)
        except ViewerDisconnected as exc:
            error = str(exc)
            report("error", error)
        except Exception as exc:  # a drawing bug must not end the view silently
            error = f"{type(exc).__name__}: {exc}"
            report("error", error)

    while True:
        events = dict(poller.poll(200))
        if os.getppid() != parent:
            break                                    # the run's process is gone
        stop = False
        while ctl.poll(0):
            msg = pickle.loads(ctl.recv())
            if msg[0] == "run":
                runs_seen = msg[1]
                if drawer is not None and error is None:
                    try:
                        drawer.begin(msg[2])
                    except ViewerDisconnected as exc:
                        error = str(exc)
                        report("error", error)
            elif msg[0] == "flush":
                flush_wait.append((msg[1], time.monotonic() + msg[2], msg[3]))
            elif msg[0] == "stop":
                stop = True
        if pending is not None and pending[0] <= runs_seen:
            draw(*pending)
            pending = None
        if frames in events or frames.poll(0):
            run, seq, snap = pickle.loads(frames.recv())
            if run <= runs_seen:
                draw(run, seq, snap)
            else:
                pending = (run, seq, snap)
        now = time.monotonic()
        for item in list(flush_wait):
            token, deadline, seq = item
            if drawn_seq >= seq or now >= deadline:
                report("flushed", token, drawer.frames if drawer else 0, error)
                flush_wait.remove(item)
        if stop:
            break
    if drawer is not None:
        drawer.close()
    report("stopped", drawer.frames if drawer else 0, error)
    status.close()
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m wbc.viz.drawer CONFIG_JSON``."""
    args = sys.argv[1:] if argv is None else argv
    return serve(json.loads(args[0]))


if __name__ == "__main__":
    sys.exit(main())
