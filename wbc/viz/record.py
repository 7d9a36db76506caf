"""The replay: a run recorded as a meshcat animation in one self-contained HTML file.

:class:`Recorder` keeps snapshots at a fixed rate of *simulated* time (``fps``,
default 20 per simulated second) and the depth camera's cloud at ``cloud_hz``;
:meth:`Recorder.save` turns them into a meshcat scene and animation (the same
drawing as the live view, :class:`~wbc.viz.scene.Scene`) and writes a page that
opens in any browser, offline: meshcat's viewer script and every mesh are
inlined, nothing is fetched.  Runs follow each other on one timeline (the four
partners of an experiment, one after the other).

On the page: a play/pause button, a time slider, the run and the instant's
numbers (t, β, the squeeze against the expected one, the closest distance)
and a legend.  ``FILE.html#t=4.5`` opens paused at 4.5 s of the timeline.

Only what moves is animated (the robot's link groups, the box, the hands, the
obstacles and the markers); positions, rotations and scales are tracks only
where they change.  A 10 s carry is about 2-3 MB, mostly meshes.
"""

from __future__ import annotations

import html as _html
from dataclasses import dataclass, field
from pathlib import Path

import meshcat
import numpy as np

from wbc.robot.model import RobotModel
from wbc.viz.robot import RobotDrawing
from wbc.viz.scene import FORCE_SCALE, OFFSET_GAIN, ROOT, Frame, Scene, camera_setup
from wbc.viz.shapes import FORCE_BANDS, GREY, ORANGE
from wbc.viz.snapshot import RunInfo, Snapshot
from wbc.viz.window import PageWindow

#: cloud points kept per recorded camera frame
CLOUD_POINTS = 4000


@dataclass
class _Run:
    info: RunInfo
    snaps: list[Snapshot] = field(default_factory=list)
    clouds: list[tuple[float, np.ndarray, np.ndarray | None]] = field(default_factory=list)
    next_t: float = -np.inf
    next_cloud: float = -np.inf


class Recorder:
    """Records runs for :meth:`save` (see the module docstring).

    Args:
        robot: the robot description (or a :class:`RobotDrawing`).
        fps: snapshots per second of simulated time.
        cloud_hz: depth-camera clouds kept per simulated second.
        teaching: also record the teaching demonstrations.
        title: the page title.
    """

    def __init__(self, robot: RobotModel | RobotDrawing, *, fps: float = 20.0,
                 cloud_hz: float = 2.0, teaching: bool = False, title: str = "wbc replay"
                 ) -> None:
        self.drawing = robot if isinstance(robot, RobotDrawing) else RobotDrawing(robot)
        self.fps = float(fps)
        self.cloud_period = 1.0 / cloud_hz if cloud_hz > 0 else float("inf")
        self.teaching = teaching
        self.title = title
        self.runs: list[_Run] = []

    # ------------------------------------------------------------ recording
    def begin_run(self, info: RunInfo) -> None:
        """A new run starts; teaching runs are skipped unless ``teaching``."""
        if info.kind == "teaching" and not self.teaching:
            self.runs.append(_Run(info, next_t=np.inf))   # ignored: wants() stays False
            return
        self.runs.append(_Run(info))

    def wants(self, t: float) -> bool:
        """True when a snapshot at simulated time ``t`` (s) is due."""
        return bool(self.runs) and t + 1e-9 >= self.runs[-1].next_t

    def show(self, snap: Snapshot) -> None:
        """Keep ``snap`` (call when :meth:`wants` says so)."""
        run = self.runs[-1]
        if run.next_t == np.inf:              # a run left out (teaching)
            return
        run.snaps.append(snap)
        run.next_t = snap.t + 1.0 / self.fps - 1e-9
        if snap.cloud is not None and snap.t + 1e-9 >= run.next_cloud:
            P = np.asarray(snap.cloud, np.float32)
            if len(P) > CLOUD_POINTS:
                P = P[:: int(np.ceil(len(P) / CLOUD_POINTS))]
            V = None if snap.voxels is None else np.asarray(snap.voxels, np.float32)
            run.clouds.append((snap.t, P, V))
            run.next_cloud = snap.t + self.cloud_period - 1e-9

    @property
    def n_frames(self) -> int:
        return sum(len(r.snaps) for r in self.runs)

    # --------------------------------------------------------------- output
    def save(self, path: str | Path, autoplay: bool = True) -> Path:
        """Write the recording as a self-contained HTML page; return its path."""
        path = Path(path)
        check_html_path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        win = PageWindow()
        data = self.build(meshcat.Visualizer(window=win), autoplay)
        path.write_text(win.html(self.title, head=_STYLE, body=_hud_html(self.title) + _SCRIPT,
                                 data=data), encoding="utf-8")
        return path

    def build(self, vis, autoplay: bool = True) -> dict:
        """Send the whole recording (scene, initial state, animation) to ``vis``;
        return the page's data (timeline, runs, per-frame numbers)."""
        from wbc.errors import WbcError

        camera_setup(vis)
        scene = Scene(self.drawing)
        for p, obj in scene.static_objects().items():
            vis[p].set_object(obj)
        for v in self.drawing.visuals:
            vis[f"{ROOT}/robot/{v.link}/{v.index}"].set_transform(v.origin)
        frames: list[tuple[float, Frame]] = []
        hud_runs, hud = [], {k: [] for k in ("tau", "t", "beta", "f", "fd", "L", "run")}
        clouds: list[tuple[float, np.ndarray, np.ndarray | None]] = []
        tau0 = 0.0
        dt = 1.0 / self.fps
        for r in (r for r in self.runs if r.snaps):
            for p, obj in scene.begin_run(r.info).items():
                vis[p].set_object(obj)
            t0 = r.snaps[0].t
            for s in r.snaps:
                tau = tau0 + s.t - t0
                frames.append((tau, scene.frame(s)))
                hud["tau"].append(round(tau, 3))
                hud["t"].append(round(s.t, 3))
                hud["beta"].append(_num(s.beta, 3))
                hud["f"].append(_num(s.f_meas, 2))
                hud["fd"].append(_num(s.f_d, 2))
                hud["L"].append(_num(s.min_distance, 4))
                hud["run"].append(len(hud_runs))
            clouds.extend((tau0 + t - t0, P, V) for t, P, V in r.clouds)
            end = tau0 + r.snaps[-1].t - t0
            hud_runs.append({"label": r.info.label, "start": round(tau0, 3),
                             "end": round(end, 3)})
            tau0 = end + dt
        if not frames:
            raise WbcError("nothing was recorded (no run reached the recorder)")
        tracks = _tracks(frames, vis)
        # the depth camera's clouds, each shown until the next one
        for k, (tau, P, V) in enumerate(clouds):
            end = clouds[k + 1][0] if k + 1 < len(clouds) else frames[-1][0] + dt
            for name, pts, color, size in (("cloud", P, GREY, 0.006), ("voxels", V, ORANGE, 0.02)):
                if pts is None or not len(pts):
                    continue
                node = f"{ROOT}/{name}/{k}"
                vis[node].set_object(Scene.cloud_object(pts, color, size))
                vis[node].set_property("visible", tau <= 0.0)
                keys = [(0.0, tau <= 0.0), (tau, True), (end, False)]
                tracks.setdefault(node, []).append(_track("visible", "boolean", keys))
        duration = frames[-1][0]
        vis.window.send({"type": "set_animation", "path": "",
                         "options": {"play": bool(autoplay), "repetitions": 1},
                         "animations": [{"path": p, "clip": {"fps": 1.0, "name": "default",
                                                             "tracks": ts}}
                                        for p, ts in tracks.items()]})
        return {"duration": round(duration, 3), "runs": hud_runs, "frames": hud,
                "bands": list(FORCE_BANDS)}


def check_html_path(path: str | Path) -> Path:
    """Refuse a recording file name that is not ``*.html`` (before a long run)."""
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        from wbc.errors import WbcError

        raise WbcError(f"a recording is an HTML page: give a file name ending in .html "
                       f"(got {str(path)!r})")
    return path


def _num(x: float, nd: int) -> float | None:
    x = float(x)
    return round(x, nd) if np.isfinite(x) else None


def _track(name: str, kind: str, keys: list[tuple[float, object]]) -> dict:
    return {"name": "." + name, "type": kind,
            "keys": [{"time": float(t), "value": v} for t, v in keys]}


def _tracks(frames: list[tuple[float, Frame]], vis) -> dict[str, list[dict]]:
    """Initial node states (sent to ``vis``) and the tracks of what changes."""
    from scipy.spatial.transform import Rotation

    tracks: dict[str, list[dict]] = {}
    # transforms: position / quaternion / scale tracks where they vary
    seen: dict[str, list[tuple[float, np.ndarray]]] = {}
    for tau, fr in frames:
        for p, T in fr.transforms.items():
            seen.setdefault(p, []).append((tau, T))
    for p, items in seen.items():
        vis[p].set_transform(items[0][1])
        if len(items) < 2:
            continue
        times = np.array([t for t, _ in items])
        M = np.stack([T for _, T in items])
        pos = M[:, :3, 3]
        scale = np.linalg.norm(M[:, :3, :3], axis=1)            # column norms
        R = M[:, :3, :3] / scale[:, None, :]
        quat = Rotation.from_matrix(R).as_quat()                # x, y, z, w: three.js order
        # keep successive quaternions in one hemisphere (smooth interpolation)
        for i in range(1, len(quat)):
            if quat[i] @ quat[i - 1] < 0:
                quat[i] = -quat[i]
        ts = []
        if np.ptp(pos, axis=0).max() > 1e-5:
            ts.append(_track("position", "vector3", list(zip(times, pos.round(5).tolist(),
                                                             strict=True))))
        if np.ptp(quat, axis=0).max() > 1e-5:
            ts.append(_track("quaternion", "quaternion",
                             list(zip(times, quat.round(5).tolist(), strict=True))))
        if np.ptp(scale, axis=0).max() > 1e-6:
            ts.append(_track("scale", "vector3", list(zip(times, scale.round(5).tolist(),
                                                          strict=True))))
        if ts:
            tracks[p] = ts
    # visibility: discrete keys where it changes
    vis_seen: dict[str, list[tuple[float, bool]]] = {}
    for tau, fr in frames:
        for p, v in fr.visible.items():
            lst = vis_seen.setdefault(p, [])
            if not lst or lst[-1][1] != v:
                lst.append((tau, bool(v)))
    for p, keys in vis_seen.items():
        vis[p].set_property("visible", keys[0][1])
        if len(keys) > 1:
            tracks.setdefault(p, []).append(_track("visible", "boolean", keys))
    # colours: on the mesh itself (its <object> node), every frame where it varies
    col_seen: dict[str, list[tuple[float, tuple]]] = {}
    for tau, fr in frames:
        for p, c in fr.colors.items():
            col_seen.setdefault(p, []).append((tau, c))
    for p, keys in col_seen.items():
        vis[p].set_property("color", list(keys[0][1]))
        arr = np.array([c[:3] for _, c in keys])
        if len(keys) > 1 and np.ptp(arr, axis=0).max() > 1e-3:
            tracks.setdefault(p + "/<object>", []).append(_track(
                "material.color", "color", [(t, [round(x, 3) for x in c[:3]]) for t, c in keys]))
    return tracks


_STYLE = """<style>
  #wbc-hud { position: absolute; left: 10px; bottom: 10px; max-width: 640px;
             background: rgba(255,255,255,0.88); border-radius: 6px; padding: 8px 10px;
             box-shadow: 0 1px 4px rgba(0,0,0,0.25); color: #222; }
  #wbc-hud .row { display: flex; align-items: center; gap: 8px; }
  #wbc-hud input[type=range] { flex: 1; min-width: 240px; }
  #wbc-hud button { min-width: 56px; }
  #wbc-status { margin-top: 4px; font-variant-numeric: tabular-nums; }
  #wbc-hud details { margin-top: 4px; }
  #wbc-hud ul { margin: 4px 0 0 0; padding-left: 18px; }
  .sw { display: inline-block; width: 10px; height: 10px; border-radius: 2px;
        vertical-align: middle; margin-right: 3px; }
</style>"""


def _hud_html(title: str) -> str:
    return f"""<div id="wbc-hud">
  <div class="row"><strong>{_html.escape(title)}</strong></div>
  <div class="row">
    <button id="wbc-play" type="button">pause</button>
    <input id="wbc-time" type="range" min="0" max="1" step="0.01" value="0">
    <span id="wbc-clock">0.00 s</span>
  </div>
  <div id="wbc-status"></div>
  <details><summary>Legend</summary><ul>
    <li><span class="sw" style="background:#26bf40"></span><span class="sw"
      style="background:#ff9e00"></span><span class="sw" style="background:#e61f1a"></span>
      force arrow at the pad: measured squeeze ({FORCE_SCALE * 100:g} cm per N), green within
      ±{FORCE_BANDS[0]:g} N of the expected force, amber within ±{FORCE_BANDS[1]:g} N, red
      beyond; the white disc marks the expected force</li>
    <li><span class="sw" style="background:#ffdb1a"></span>elbow colour: β (the link's own
      colour at β = 1, posture in charge; yellow at β = 0, repulsion in charge)</li>
    <li><span class="sw" style="background:#0d7326"></span>planned DMP path;
      <span class="sw" style="background:#eee;border:1px solid #999"></span>DMP target;
      <span class="sw" style="background:#2673f2"></span>commanded target (DMP + offset);
      <span class="sw" style="background:#9933d9"></span>admittance offset (×{OFFSET_GAIN:g})</li>
    <li><span class="sw" style="background:#e61f1a"></span><span class="sw"
      style="background:#ff7300"></span><span class="sw" style="background:#8c8c99"></span>
      closest robot-obstacle segment: below L<sub>min</sub>, below L<sub>max</sub>, beyond</li>
    <li><span class="sw" style="background:#8c8c99"></span>depth camera points;
      <span class="sw" style="background:#ff7300"></span>obstacle voxels</li>
  </ul></details>
</div>
"""


_SCRIPT = """<script>
(function () {
  var a = viewer.animator, D = WBC.duration, F = WBC.frames, R = WBC.runs;
  var play = document.getElementById("wbc-play"), slider = document.getElementById("wbc-time");
  var clock = document.getElementById("wbc-clock"), status = document.getElementById("wbc-status");
  slider.max = D;
  var dragging = false;
  function idx(tau) {
    var lo = 0, hi = F.tau.length - 1;
    while (lo < hi) {
      var m = (lo + hi + 1) >> 1;
      if (F.tau[m] <= tau + 1e-6) lo = m; else hi = m - 1;
    }
    return lo;
  }
  function fmt(x, d) {
    return (x === null || x === undefined || !isFinite(x)) ? "\\u2013" : x.toFixed(d);
  }
  function update() {
    var tau = a.time || 0;
    if (!dragging) slider.value = tau;
    clock.textContent = fmt(tau, 2) + " / " + fmt(D, 2) + " s";
    play.textContent = a.playing ? "pause" : "play";
    var i = idx(tau), run = R[F.run[i]] || {label: ""};
    var f = F.f[i], fd = F.fd[i], L = F.L[i], err = (f === null || fd === null) ? null : f - fd;
    var c = err === null ? "#666" : Math.abs(err) <= WBC.bands[0] ? "#1a8f30" :
            Math.abs(err) <= WBC.bands[1] ? "#c77800" : "#c61a14";
    status.innerHTML = "<b>" + run.label + "</b> &middot; t = " + fmt(F.t[i], 2) + " s" +
      " &middot; \\u03b2 = " + fmt(F.beta[i], 2) +
      " &middot; squeeze <span style='color:" + c + "'>" + fmt(f, 1) + " N</span>" +
      " (expected " + fmt(fd, 1) + " N)" +
      " &middot; closest " + (L === null ? "\\u2013" : fmt(100 * L, 1) + " cm");
  }
  function seek(v) { a.seek(v); a.display_progress(v); update(); }
  play.onclick = function () {
    if (a.playing) { a.pause(); }
    else {
      if ((a.time || 0) >= D - 1e-3) { a.reset(); }
      var t = a.time || 0; a.play(); a.seek(t);
    }
    update();
  };
  slider.addEventListener("input", function () {
    dragging = true; seek(parseFloat(slider.value));
  });
  slider.addEventListener("change", function () { dragging = false; });
  var m = /[#&]t=([0-9.]+)/.exec(location.hash);
  if (m) { a.pause(); seek(Math.min(parseFloat(m[1]), D)); }
  setInterval(update, 100);
  update();
})();
</script>
"""
