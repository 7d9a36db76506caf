"""Obstacle motion between frames: a constant-velocity tracker per cluster (docs/perception.md).

The camera gives a frame every 33 ms; the controller ticks every 10 ms.  Held
as it was seen, a moving obstacle's ``L`` lags the truth by up to ``v / 30 Hz``
(1-2 cm for the scenario's forearm at 0.3-0.7 m/s) and moves in steps at every
frame, with the fit's frame-to-frame noise (~5 mm) on top.  The repulsion is
steep near ``L_min``, and the arm turns those 30 Hz steps into force errors at
the grasp (measured with ground-truth pairs: held at 30 Hz 5.7 N, plus 4 mm of
noise per frame 5.3 N, against 1.8 N).  :class:`MotionFilter` tracks each
cluster across frames and shows, on every tick, its points and fitted solid
moved to the tick's time, smoothly:

- **measurement**: the cluster's solid's centre (mid-point of its axis; the
  centroid of its voxels when it has none), axis, half-length and radius;
- **association** (gating): a cluster continues the track whose *predicted*
  position is nearest, if within ``gate`` (m), greedily, nearest first;
  otherwise it starts a new track at rest; a track no cluster continues ends;
- **update**: an alpha-beta filter on the position (``alpha``, ``beta``; for
  the first frames of a track the least-squares line through them, so a new
  track has the obstacle's speed within ~3 frames), the speed capped at
  ``v_max``; the solid's axis, half-length and radius smoothed with
  ``shape_gain`` per frame;
- **shown at a tick** ``now``: the track predicted ``smooth`` s *ahead*
  (``x + v (now + smooth - t_frame)``, the time capped at ``horizon``) through
  a first-order low-pass of time constant ``smooth``, which removes the 30 Hz
  steps and the noise while the lead makes up its lag; the result is kept
  within ``max_lag`` (m) of the last measurement moved on to ``now`` (``z + v
  (now - t_frame)``), so that when the obstacle changes speed the smoothing
  lags by at most that much.  The cluster's points move with it.

Which way it errs: the velocity lags the true one.  When the obstacle
decelerates, stops or turns back, the prediction runs ahead towards the robot
(smaller ``L``: the safe side); when it starts moving towards the robot, the
track has no speed yet and ``L`` is too large by what holding the frame gives
(``v / 30 Hz``, unknowable before the camera sees it move) plus at most
``max_lag`` (tests/perception/test_motion.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from wbc.perception.pipeline import PerceptionResult
from wbc.perception.shape import Shape


@dataclass
class Track:
    """One obstacle's motion and shape.

    ``x`` (m, filtered position at the frame time ``t``), ``v`` (m/s), ``z`` (m,
    that frame's measurement); the smoothed solid: ``kind``, ``axis`` (unit),
    ``half`` (m, half its segment's length) and ``radius`` (m); ``shown``: the
    low-passed (centre, axis, half, radius) at time ``shown_t`` (s) the ticks
    see; ``frames`` seen.
    """

    x: np.ndarray
    v: np.ndarray
    z: np.ndarray
    t: float
    kind: str = "none"
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    half: float = 0.0
    radius: float = 0.0
    shown: tuple | None = None
    shown_t: float = -np.inf
    frames: int = 1


def measurement(result: PerceptionResult, k: int) -> tuple[np.ndarray, Shape | None]:
    """Position (m, world) of cluster ``k`` of ``result`` -- its solid's centre,
    else its centroid -- and the solid (None without one)."""
    for s in result.shapes:
        if s.label == k and s.kind != "none":
            return 0.5 * (s.a + s.b), s
    return np.asarray(result.clusters[k].centroid, float), None


def _geometry(shape: Shape | None, prev_axis: np.ndarray | None = None
              ) -> tuple[str, np.ndarray, float, float]:
    """(kind, unit axis, half-length, radius) of ``shape``, the axis signed like
    ``prev_axis``."""
    if shape is None:
        return "none", np.array([1.0, 0.0, 0.0]), 0.0, 0.0
    d = shape.b - shape.a
    n = float(np.linalg.norm(d))
    axis = d / n if n > 1e-9 else (np.array([1.0, 0.0, 0.0]) if prev_axis is None
                                   else prev_axis.copy())
    if prev_axis is not None and axis @ prev_axis < 0:
        axis = -axis
    return shape.kind, axis, 0.5 * n, float(shape.radius)


def _gains(n: int, alpha: float, beta: float) -> tuple[float, float]:
    """Alpha-beta gains for a track's ``n``-th frame: the least-squares line
    through the frames so far (expanding memory) until the fixed gains take
    over, so that a new track reaches the obstacle's speed within a few frames."""
    return (max(alpha, 2.0 * (2 * n - 1) / (n * (n + 1))), max(beta, 6.0 / (n * (n + 1))))


class MotionFilter:
    """Constant-velocity tracks of the clusters (module docstring).

    ``alpha``, ``beta``: the alpha-beta filter's gains (per frame); ``gate`` (m);
    ``v_max`` (m/s); ``horizon`` (s): longest prediction; ``shape_gain``: per
    frame smoothing gain of each solid's axis, length and radius; ``smooth``
    (s): time constant of the per-tick low-pass on what is shown, whose lag
    the prediction makes up (it predicts ``smooth`` s ahead); ``max_lag`` (m):
    the low-passed centre is kept within this of the prediction's, so that the
    smoothing adds at most this much lag when the obstacle changes speed.
    """

    def __init__(self, alpha: float = 0.5, beta: float = 0.2, gate: float = 0.15,
                 v_max: float = 1.5, horizon: float = 0.15, shape_gain: float = 0.3,
                 smooth: float = 0.05, max_lag: float = 0.01) -> None:
        if not (0.0 < alpha <= 1.0 and 0.0 <= beta <= 1.0 and 0.0 < shape_gain <= 1.0):
            raise ValueError(f"alpha, shape_gain in (0, 1] and beta in [0, 1], got "
                             f"{alpha}, {shape_gain}, {beta}")
        if not smooth >= 0.0:
            raise ValueError(f"smooth must be >= 0 s, got {smooth}")
        self.alpha, self.beta = float(alpha), float(beta)
        self.gate, self.v_max, self.horizon = float(gate), float(v_max), float(horizon)
        self.shape_gain, self.smooth = float(shape_gain), float(smooth)
        self.max_lag = float(max_lag)
        self.tracks: dict[int, Track] = {}          #: by cluster id of the last frame

    def reset(self) -> None:
        self.tracks = {}

    def update(self, result: PerceptionResult) -> None:
        """Take a new frame's clusters (``result.t`` later than the last)."""
        old = list(self.tracks.values())
        meas = [measurement(result, c.id) for c in result.clusters]
        cand = []
        for k, (z, _) in enumerate(meas):
            for j, tr in enumerate(old):
                d = float(np.linalg.norm(z - (tr.x + tr.v * max(result.t - tr.t, 0.0))))
                if d <= self.gate:
                    cand.append((d, k, j))
        cand.sort()                   # greedy: nearest prediction first
        new: dict[int, Track] = {}
        used: set[int] = set()
        g = self.shape_gain
        for _, k, j in cand:
            if k in new or j in used:
                continue
            used.add(j)
            tr = old[j]
            z, sh = meas[k]
            dt = result.t - tr.t
            n = tr.frames + 1
            if dt > 0:
                a, b = _gains(n, self.alpha, self.beta)
                xp = tr.x + tr.v * dt
                res = z - xp
                x = xp + a * res
                v = tr.v + (b / dt) * res
                sp = float(np.linalg.norm(v))
                if sp > self.v_max:
                    v *= self.v_max / sp
            else:
                x, v = z.copy(), tr.v.copy()
            kind, axis, half, radius = _geometry(sh, tr.axis)
            shown = tr.shown
            if kind == tr.kind and kind != "none":
                axis = tr.axis + g * (axis - tr.axis)
                axis /= np.linalg.norm(axis)
                half = tr.half + g * (half - tr.half)
                radius = tr.radius + g * (radius - tr.radius)
            elif kind != tr.kind:
                shown = None                  # another kind of solid: show it as it is
            new[k] = Track(x, v, z.copy(), result.t, kind, axis, half, radius, shown,
                           tr.shown_t, n)
        for k, (z, sh) in enumerate(meas):
            if k not in new:
                kind, axis, half, radius = _geometry(sh)
                new[k] = Track(z.copy(), np.zeros(3), z.copy(), result.t, kind, axis, half,
                               radius)
        self.tracks = {result.clusters[k].id: tr for k, tr in new.items()}

    def target(self, tr: Track, now: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        """Track ``tr`` predicted to ``now + smooth`` (s): (centre (m), axis,
        half-length (m), radius (m))."""
        dt = min(max(now + self.smooth - tr.t, 0.0), self.horizon)
        return tr.x + tr.v * dt, tr.axis, tr.half, tr.radius

    def shown(self, tr: Track, now: float) -> tuple[np.ndarray, np.ndarray, float, float]:
        """What track ``tr`` shows at ``now`` (s): its :meth:`target` through the
        first-order low-pass of time constant ``smooth`` (advanced to ``now``),
        its centre kept within ``max_lag`` of the last measurement moved on to ``now``."""
        c, axis, half, radius = self.target(tr, now)
        if tr.shown is not None and now < tr.shown_t - 1e-12:
            return tr.shown                         # asked for the past: hold
        if tr.shown is None or self.smooth <= 0.0:
            out = (c, axis, half, radius)
        else:
            w = 1.0 - np.exp(-(now - tr.shown_t) / self.smooth)
            pc, pa, ph, pr = tr.shown
            if pa @ axis < 0:
                pa = -pa
            ax = pa + w * (axis - pa)
            ax /= np.linalg.norm(ax)
            sc = pc + w * (c - pc)
            # the last measurement, moved on to now: never behind the frame as seen
            c_now = tr.z + tr.v * min(max(now - tr.t, 0.0), self.horizon)
            gap = sc - c_now
            ng = float(np.linalg.norm(gap))
            if ng > self.max_lag:                   # a manoeuvre: do not fall behind
                sc = c_now + gap * (self.max_lag / ng)
            out = (sc, ax, ph + w * (half - ph), pr + w * (radius - pr))
        tr.shown, tr.shown_t = out, max(now, tr.shown_t)
        return out

    def predict(self, result: PerceptionResult, now: float) -> PerceptionResult:
        """``result`` with each cluster's points and solid moved to ``now`` (s)
        (call it once per tick, in time order: it advances the low-pass)."""
        if not self.tracks or len(result.clusters) == 0:
            return result
        offs: dict[int, np.ndarray] = {}
        solids: dict[int, Shape] = {}
        for c in result.clusters:
            tr = self.tracks.get(c.id)
            if tr is None:
                continue
            centre, axis, half, radius = self.shown(tr, now)
            offs[c.id] = centre - tr.z
            if tr.kind != "none":
                solids[c.id] = Shape(c.id, tr.kind, centre - half * axis, centre + half * axis,
                                     radius)
        pts = np.array(result.points, float, copy=True)
        if len(pts):
            D = np.zeros((int(result.labels.max()) + 1, 3))
            for k, o in offs.items():
                if k < len(D):
                    D[k] = o
            pts += D[result.labels]
        shapes = [solids.get(s.label, s) for s in result.shapes]
        return replace(result, points=pts, shapes=shapes)
