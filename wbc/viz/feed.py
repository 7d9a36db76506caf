"""Feeding the views from a running carry: the controller's log, the world's truth.

:class:`Watch` turns a running :class:`~wbc.transport.loop.CarryController`
into snapshots for its *sinks* (a :class:`~wbc.viz.live.LiveView`, a
:class:`~wbc.viz.record.Recorder`, or anything with ``begin_run(info)``,
``wants(t)`` and ``show(snapshot)``):

- :meth:`Watch.attach` ``(controller, world)`` makes a :class:`CarryFeed`, an
  observer of the controller's runs (:class:`wbc.transport.loop.LoopObserver`),
  and adds it to the controller (``controller.observe``).  When a run starts it
  describes the run to the sinks; after each tick it asks the sinks whether
  they want a snapshot (a clock comparison); only then does it read the
  controller's last log row (target, offset, forces, β), the controller's
  obstacle source (the pairs it used; a perception source's cloud and obstacle
  voxels) and, from the simulator, the true joint angles and the poses of the
  box, the partner's hands and the obstacles.  The controller never reads any
  of this: the view may look at the simulator, the controller may not.
- ``Watch.attach`` is also the ``hook(controller, world)`` that code building
  its controllers itself calls before each run (``run_experiment``,
  ``teach_carry``, ``run_demo``): nothing is wrapped or patched.

``realtime=True`` paces the simulation to the wall clock (so a person can
watch it live); it is off by default, as the view never slows the loop.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from wbc.transport.tick import Tick
from wbc.viz.snapshot import BodySpec, Pair, RunInfo, Snapshot

#: the box is drawn translucent so the force arrow inside it shows
BOX_ALPHA = 0.45
#: the floor is drawn at most this large (half-size, m)
FLOOR_HALF = 1.5


class Sink(Protocol):
    """Where snapshots go (a live view, a recorder)."""

    def begin_run(self, info: RunInfo) -> None: ...

    def wants(self, t: float) -> bool: ...

    def show(self, snap: Snapshot) -> None: ...


# ------------------------------------------------------------- from the world
_KINDS = {0: "plane", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box",
          7: "mesh"}


def world_bodies(world) -> tuple[list[BodySpec], np.ndarray]:
    """The world's shapes other than the robot's own (box, hands, obstacles, pad,
    stand, floor) and their MuJoCo geom ids."""
    import mujoco

    m = world.model
    specs, ids = [], []
    for g in range(m.ngeom):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        if name.startswith(("visual/", "capsule/")):
            continue            # the robot: drawn from its URDF
        kind = _KINDS.get(int(m.geom_type[g]))
        if kind is None:
            continue
        size = tuple(float(x) for x in m.geom_size[g])
        rgba = tuple(float(x) for x in m.geom_rgba[g])
        V = F = None
        if kind == "plane":
            size = (min(size[0] or FLOOR_HALF, FLOOR_HALF), min(size[1] or FLOOR_HALF,
                                                                FLOOR_HALF), 0.0)
            rgba = (0.82, 0.83, 0.85, 1.0)
        elif kind == "mesh":
            k = int(m.geom_dataid[g])
            va, vn = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
            fa, fn = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
            V = m.mesh_vert[va:va + vn].astype(float).copy()
            F = m.mesh_face[fa:fa + fn].astype(np.int64).copy()
        if name == "box":
            rgba = (*rgba[:3], BOX_ALPHA)
        specs.append(BodySpec(name, kind, size, rgba, V, F))
        ids.append(g)
    return specs, np.asarray(ids, dtype=int)


def planned_path(stage, dt: float = 0.02) -> np.ndarray | None:
    """The stage's EE path from its start to its goal (N, 3), without disturbing it."""
    if hasattr(stage, "rollout"):
        try:
            return np.asarray(stage.rollout(dt).position, float)
        except Exception:
            return None
    try:
        s = copy.deepcopy(stage)
        pts = []
        for _ in range(5000):
            smp = s.step(dt)
            pts.append(np.asarray(smp.position, float))
            if getattr(smp, "finished", False):
                break
        return np.asarray(pts) if pts else None
    except Exception:
        return None


def _pairs(src: Sequence[Any]) -> list[Pair]:
    out = [Pair(np.asarray(p.p_robot, float).copy(), np.asarray(p.p_obstacle, float).copy(),
                float(p.distance), getattr(p, "link", "")) for p in src]
    out.sort(key=lambda p: p.distance)
    return out


class CarryFeed:
    """Snapshots of one controller's runs, as its observer
    (:class:`wbc.transport.loop.LoopObserver`; made by :meth:`Watch.feed`)."""

    def __init__(self, ctrl, world, sinks: Sequence[Sink], info: RunInfo,
                 realtime: bool = False,
                 progress: Callable[[str, int, int], None] | None = None) -> None:
        self.ctrl = ctrl
        self.progress = progress
        self.world = world
        self.sinks = list(sinks)
        self.info = info
        self.realtime = realtime
        self._wall0: float | None = None
        self._t0 = 0.0
        self._geom_ids = np.zeros(0, dtype=int)
        self._names: list[str] = []
        self._pad_body: int | None = None
        if world is not None:
            import mujoco

            self._geom_ids = np.array([mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_GEOM,
                                                         b.name) for b in info.bodies], int)
            self._names = [b.name for b in info.bodies]
            pad = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, "ee_pad")
            self._pad_body = pad if pad >= 0 else None

    def run_started(self, ctrl, n: int) -> None:
        """Describe the run to the sinks."""
        self._wall0 = None
        for s in self.sinks:
            s.begin_run(self.info)

    def tick_done(self, ctrl, tick: Tick) -> None:
        """Report progress; give the sinks that want one the tick's snapshot."""
        if self.progress is not None:
            self.progress(self.info.label, tick.k, tick.n)
        t = tick.t
        if self.realtime:
            self._pace(t)
        want = [s for s in self.sinks if s.wants(t)]
        if not want:
            return
        snap = self.snapshot(t)
        for s in want:
            s.show(snap)

    def run_ended(self, ctrl) -> None:
        return None

    def _pace(self, t: float) -> None:
        now = time.perf_counter()
        if self._wall0 is None:
            self._wall0, self._t0 = now, t
            return
        ahead = (t - self._t0) - (now - self._wall0)
        if ahead > 0:
            time.sleep(ahead)

    def snapshot(self, t: float) -> Snapshot:
        """The instant's snapshot (reads the log, the source and the world)."""
        ctrl, world, log = self.ctrl, self.world, self.ctrl.log
        q = np.asarray(log.q[-1], float)
        s = Snapshot(t=t, q=q, x_d=np.asarray(log.x_d[-1], float),
                     offset=np.asarray(log.offset[-1], float), ee=np.asarray(log.ee[-1], float),
                     f_d=float(log.f_d[-1]), f_meas=float(log.f_raw[-1]),
                     beta=float(log.beta[-1]), status=log.force_status[-1])
        src = ctrl.obstacles
        state = getattr(src, "state", None)
        if state is not None:                       # a perception source: what it saw
            s.pairs = _pairs(state.pairs)
            res = getattr(state, "result", None)
            frame = ctrl.robot.depth_frame() if hasattr(ctrl.robot, "depth_frame") else None
            if frame is not None:
                s.cloud = frame.points_world(stride=2)
                s.cloud_seq = int(frame.seq)
            if res is not None and len(res.points):
                s.voxels = np.asarray(res.points, float).copy()
        if world is not None:
            d = world.data
            s.q = np.asarray(world.truth.joint_positions(), float)
            ids = self._geom_ids
            P = d.geom_xpos[ids]
            R = d.geom_xmat[ids].reshape(-1, 3, 3)
            for name, p, r in zip(self._names, P, R, strict=True):
                T = np.eye(4)
                T[:3, :3] = r
                T[:3, 3] = p
                s.bodies[name] = T
            if self._pad_body is not None:
                T = np.eye(4)
                T[:3, :3] = d.xmat[self._pad_body].reshape(3, 3)
                T[:3, 3] = d.xpos[self._pad_body]
                s.pad = T
            if state is None and world.obstacles.names:
                # the controller's own source (ground truth here), or the truth
                s.pairs = _pairs(world.truth.closest_pairs(1.0))
        else:
            model = ctrl.model
            s.pad = model.ee_pose().homogeneous.copy()
        return s


class Watch:
    """Feeds every carry it is attached to into ``sinks`` (see the module docstring).

    ``label``: what the runs are called (e.g. the experiment's name); carries
    are labelled ``"<label>, partner <seed>"``, teaching runs
    ``"teaching, demonstration <k>"``.  ``progress(label, k, n)``, if given, is
    called every tick (e.g. a progress bar).
    """

    def __init__(self, sinks: Sequence[Sink], label: str = "", realtime: bool = False,
                 progress: Callable[[str, int, int], None] | None = None) -> None:
        self.sinks = [s for s in sinks if s is not None]
        self.label = label
        self.realtime = realtime
        self.progress = progress
        self.runs = 0
        self._teaching = 0

    def feed(self, ctrl, world=None, label: str | None = None, kind: str | None = None
             ) -> CarryFeed:
        """The observer that feeds ``ctrl``'s runs (in ``world``, if given) to the
        sinks, not yet added to ``ctrl`` (:meth:`attach` adds it).

        ``kind``: ``carry`` or ``teaching`` (default: teaching when the stage is
        the teacher's)."""
        if kind is None:
            kind = "teaching" if type(ctrl.stage).__name__ == "TeacherStage" else "carry"
        if label is None:
            if kind == "teaching":
                self._teaching += 1
                label = f"teaching, demonstration {self._teaching}"
            else:
                seed = getattr(getattr(getattr(world, "scenario", None), "partner", None),
                               "seed", None)
                parts = [p for p in (self.label, f"partner {seed}" if seed is not None else "")
                         if p]
                label = ", ".join(parts) or f"run {self.runs + 1}"
        bodies = world_bodies(world)[0] if world is not None else []
        rep = getattr(ctrl.stack, "repulsion", None)
        info = RunInfo(label=label, kind=kind, bodies=bodies, path=planned_path(ctrl.stage),
                       L_min=float(getattr(rep, "L_min", 0.1)),
                       L_max=float(getattr(rep, "L_max", 0.3)))
        self.runs += 1
        return CarryFeed(ctrl, world, self.sinks, info, realtime=self.realtime,
                         progress=self.progress)

    def attach(self, ctrl, world=None, label: str | None = None, kind: str | None = None
               ) -> CarryFeed:
        """Feed ``ctrl``'s runs to the sinks: :meth:`feed`, added to ``ctrl`` as an
        observer; returns it.  This is the ``hook(controller, world)`` that
        ``run_experiment``, ``teach_carry`` and ``run_demo`` call before each run."""
        return ctrl.observe(self.feed(ctrl, world, label, kind))
